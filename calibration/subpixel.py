"""Sub-pixel models: the blurred corner (two straight edges under a Gaussian blur) for
chessboards, the background-corrected intensity centroid for dots (with the
projected-circle correction), and the wire crossing (ridge centres across each wire,
quadratic wires, their intersection) for nets."""
from __future__ import annotations

import ctypes

import cv2
import numpy as np
from scipy.ndimage import map_coordinates
from scipy.optimize import leastsq
from scipy.spatial import cKDTree
from scipy.special import erf

from ..kernels import library, pointer
from .preprocess import preprocess, wide_blur

__all__ = ["fit_blurred_corner", "fit_blurred_corners", "refine_corners", "refine_dots", "circle_centroid_bias", "refine_crossings"]


FIT_TOLERANCE = 1e-8  # the fits stop when a step moves no parameter by more than this (relative) and the cost by no more
FIT_EVALUATIONS = 200  # at most this many model evaluations a fit


def fit_blurred_corner(img, u, v, radius, e1, e2, *, return_cost=False):
    """Refine a corner by fitting a blurred-corner model: two straight edges through the
    corner (directions ``e1``, ``e2`` in the image), blurred by a Gaussian, in a
    checker pattern, over a linear background (uneven heating):
    ``I = a + g . (x - x0) + b erf(d1 / (sqrt(2) s)) erf(d2 / (sqrt(2) s))``, by MINPACK's
    Levenberg-Marquardt (scipy's ``leastsq``) on the compiled model where there is one (the
    same to rounding: libm's erf), else numpy's. ``(cx, cy)`` (and the mean squared residual with
    ``return_cost``), or ``None`` where the window leaves the image or the fit runs off.
    (:func:`fit_blurred_corners` fits many corners at once.)"""

    h, w = img.shape
    r = int(radius)
    iu, iv = int(round(u)), int(round(v))
    if not (r <= iu < w - r and r <= iv < h - r):
        return None
    yy, xx = np.mgrid[iv - r : iv + r + 1, iu - r : iu + r + 1]
    x, y = xx.reshape(1, -1).astype(float), yy.reshape(1, -1).astype(float)
    z = img[iv - r : iv + r + 1, iu - r : iu + r + 1].ravel().astype(float)
    at = np.array([u]), np.array([v])
    p0 = _corner_start(x, y, z[None], *at, np.asarray(e1, dtype=float).reshape(1, 2), np.asarray(e2, dtype=float).reshape(1, 2))[0]
    residuals, jacobian = _corner_callbacks(library(), x, y, z, u, v)
    # MINPACK's lmder as least_squares(method="lm", max_nfev=200) calls it (tolerances 1e-8,
    # step bound 100, MINPACK's own scaling of the parameters), without its wrappers' cost
    px, _, info, _, _ = leastsq(residuals, p0, Dfun=jacobian, col_deriv=True, full_output=True,
                                ftol=1e-8, xtol=1e-8, gtol=1e-8, maxfev=200, factor=100.0, diag=None)
    cx, cy = px[0], px[1]
    if not np.isfinite(cx) or np.hypot(cx - u, cy - v) > 0.5 * r:
        return None
    return (cx, cy, float(np.mean(info["fvec"] ** 2))) if return_cost else (cx, cy)


def _corner_callbacks(lib, x, y, z, u, v):
    """MINPACK's two callbacks of one corner's fit (pixels ``x, y`` (1, n) of values ``z``
    (n,) about the start ``u, v``): the residuals (n,) and their derivatives (9, n), by the
    compiled model (``lib``: one call each, libm's erf), else :func:`_corner_model`."""
    if lib is None:
        at = np.array([u]), np.array([v])
        return (lambda p: _corner_model(p[None], x, y, *at, jacobian=False)[0][0] - z,
                lambda p: _corner_model(p[None], x, y, *at)[1][0])
    n = z.size
    x, y, z = (np.ascontiguousarray(a, dtype=np.float64).reshape(-1) for a in (x, y, z))
    p, f, J = np.empty(9), np.empty(n), np.empty((9, n))  # MINPACK copies what the callbacks return
    ax, ay, az, ap, af, aJ, u, v = x.ctypes.data, y.ctypes.data, z.ctypes.data, p.ctypes.data, f.ctypes.data, J.ctypes.data, float(u), float(v)
    model = lib.tc_corner_model

    def residuals(q):
        p[:] = q
        model(n, ap, ax, ay, az, u, v, af, None)
        return f

    def jacobian(q):
        p[:] = q
        model(n, ap, ax, ay, az, u, v, af, aJ)
        return J

    residuals.keep = (x, y, z, p, f, J)  # the arrays the kernel reads and writes
    return residuals, jacobian


def _corner_start(x, y, z, u, v, e1, e2):
    """The model's starting parameters (P, 9) for pixels ``x, y`` (P, n) of values ``z``
    about the starts ``u, v`` (P,) with edge directions ``e1, e2`` (P, 2): the corner at
    the start, the edges' normals, 1.2 px of blur, the mean, the checker's amplitude."""
    t1 = np.arctan2(e1[:, 1], e1[:, 0]) + np.pi / 2  # normal angles of the two edges
    t2 = np.arctan2(e2[:, 1], e2[:, 0]) + np.pi / 2
    xu, yv = x - u[:, None], y - v[:, None]
    side = np.sign((xu * np.cos(t1)[:, None] + yv * np.sin(t1)[:, None]) * (xu * np.cos(t2)[:, None] + yv * np.sin(t2)[:, None]))
    b0 = np.where(np.any(side != 0, axis=1), np.mean(z * side, axis=1), 1.0)
    n = len(u)
    return np.column_stack([u, v, t1, t2, np.full(n, 1.2), z.mean(axis=1), b0, np.zeros(n), np.zeros(n)])


def _corner_model(p, x, y, u, v, *, jacobian=True):
    """The blurred-corner model of problems ``p`` (P, 9: cx, cy, a1, a2, sig, a, b, gx, gy) at
    their pixels ``x, y`` (P, n) about their starts ``u, v`` (P,): values (P, n) and the
    derivatives (P, 9, n) in closed form (erf' = 2/sqrt(pi) exp(-t^2))."""
    cx, cy, a1, a2, sig, a, b, gx, gy = (p[:, i : i + 1] for i in range(9))
    c1, s1, c2, s2 = np.cos(a1), np.sin(a1), np.cos(a2), np.sin(a2)
    dx, dy = x - cx, y - cy
    d1, d2 = dx * c1 + dy * s1, dx * c2 + dy * s2
    k = 1.0 / (np.sqrt(2.0) * np.maximum(np.abs(sig), 0.2))
    t1, t2 = d1 * k, d2 * k
    e1, e2 = erf(t1), erf(t2)
    xu, yv = x - u[:, None], y - v[:, None]
    value = a + gx * xu + gy * yv + b * e1 * e2
    if not jacobian:
        return value, None
    g1 = b * e2 * (2.0 / np.sqrt(np.pi)) * np.exp(-(t1 * t1))  # d(b e1 e2)/d(d1 k)
    g2 = b * e1 * (2.0 / np.sqrt(np.pi)) * np.exp(-(t2 * t2))
    dk = np.where(np.abs(sig) > 0.2, -k / np.where(sig == 0, 1.0, sig), 0.0)
    J = np.empty((x.shape[0], 9, x.shape[1]))
    J[:, 0] = -(g1 * c1 + g2 * c2) * k
    J[:, 1] = -(g1 * s1 + g2 * s2) * k
    J[:, 2] = g1 * k * (-dx * s1 + dy * c1)
    J[:, 3] = g2 * k * (-dx * s2 + dy * c2)
    J[:, 4] = (g1 * d1 + g2 * d2) * dk
    J[:, 5] = 1.0
    J[:, 6] = e1 * e2
    J[:, 7] = xu
    J[:, 8] = yv
    return value, J


def _normal_equations(lib, p, x, y, z, u, v):
    """The Levenberg-Marquardt fit's ``(cost (P,), J J^T (P, 9, 9), J f (P, 9, 1))`` of problems
    ``p`` (:func:`_corner_model`'s arguments; ``f`` the model less ``z``): by the compiled
    kernel (``lib``; the same to rounding: libm's erf, sums pixel by pixel), else numpy."""
    if lib is None:
        value, J = _corner_model(p, x, y, u, v)
        f = value - z
        return np.einsum("pn,pn->p", f, f), np.matmul(J, J.transpose(0, 2, 1)), np.matmul(J, f[:, :, None])
    P, n = x.shape
    p, x, y, z, u, v = (np.ascontiguousarray(a, dtype=np.float64) for a in (p, x, y, z, u, v))
    cost, A, g = np.empty(P), np.empty((P, 9, 9)), np.empty((P, 9, 1))
    dp = ctypes.c_double
    lib.tc_corner_normal(P, n, *(pointer(a, dp) for a in (p, x, y, z, u, v, cost, A, g)))
    return cost, A, g


def fit_blurred_corners(img, starts, radius, e1, e2):
    """:func:`fit_blurred_corner`'s model fitted to many corners at once: ``starts`` (P, 2),
    the edge directions ``e1``, ``e2`` (P, 2), one window radius. A Levenberg-Marquardt
    fit (Marquardt's damping of the normal equations' diagonal, each corner its own) of
    all of them side by side, one numpy pass an iteration, to a relative step and cost
    change of :data:`FIT_TOLERANCE`; on a chessboard's windows it reaches MINPACK's
    minima (within 1e-4 px on the real drone frames), on tiny windows (a few pixels) it
    may take another. Returns (P, 3): ``cx, cy`` and the mean squared residual, NaN
    where the window leaves the image or the fit runs more than half the radius off."""
    starts = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
    e1, e2 = np.asarray(e1, dtype=np.float64).reshape(-1, 2), np.asarray(e2, dtype=np.float64).reshape(-1, 2)
    out = np.full((len(starts), 3), np.nan)
    h, w = img.shape
    r = int(radius)
    iu, iv = np.round(starts[:, 0]).astype(np.int64), np.round(starts[:, 1]).astype(np.int64)
    inside = np.nonzero((r <= iu) & (iu < w - r) & (r <= iv) & (iv < h - r))[0]
    if not len(inside):
        return out
    u, v = starts[inside, 0], starts[inside, 1]
    oy, ox = np.mgrid[-r : r + 1, -r : r + 1]
    ox, oy = ox.ravel(), oy.ravel()
    x = (iu[inside, None] + ox[None]).astype(np.float64)
    y = (iv[inside, None] + oy[None]).astype(np.float64)
    z = np.asarray(img, dtype=np.float64)[y.astype(np.int64), x.astype(np.int64)]
    p = _corner_start(x, y, z, u, v, e1[inside], e2[inside])
    lib = library()
    cost, A, g = _normal_equations(lib, p, x, y, z, u, v)
    # the corners still iterating, their arrays compacted as corners finish
    idx, lam = np.arange(len(u)), np.full(len(u), 1e-3)
    work = [x, y, z, u, v, p, A, g, cost, lam]
    eye = np.eye(9)[None]
    evaluations = 1
    while len(idx) and evaluations < FIT_EVALUATIONS:
        xa, ya, za, ua, va, pa, Aa, ga, ca, la = work
        diag = np.maximum(np.diagonal(Aa, axis1=1, axis2=2), 1e-12)
        step = np.linalg.solve(Aa + (la[:, None] * diag)[:, :, None] * eye, -ga)[..., 0]
        trial = pa + step
        new_cost, new_A, new_g = _normal_equations(lib, trial, xa, ya, za, ua, va)  # (kept where the step is taken)
        evaluations += 1
        better = np.isfinite(new_cost) & (new_cost <= ca)
        small = np.all(np.abs(step) <= FIT_TOLERANCE * (np.abs(pa) + FIT_TOLERANCE), axis=1)
        flat = better & (ca - new_cost <= FIT_TOLERANCE * ca)
        if better.all():
            pa, Aa, ga, ca = trial, new_A, new_g, new_cost
        else:
            pa[better], Aa[better], ga[better], ca[better] = trial[better], new_A[better], new_g[better], new_cost[better]
        la = np.where(better, np.maximum(la * 0.1, 1e-12), la * 10.0)
        done = small | flat | (la > 1e12)
        p[idx], cost[idx] = pa, ca
        work = [xa, ya, za, ua, va, pa, Aa, ga, ca, la]
        if done.any():
            keep = ~done
            idx = idx[keep]
            work = [w_[keep] for w_ in work]
    cx, cy = p[:, 0], p[:, 1]
    ok = np.isfinite(cx) & np.isfinite(cy) & (np.hypot(cx - u, cy - v) <= 0.5 * r)
    out[inside[ok]] = np.column_stack([cx, cy, cost / x.shape[1]])[ok]
    return out


def _linear(image, *, flatten=False):
    """The frame's own values (16-bit counts or °C, not quantised to 8 bits: a hand-held
    board's contrast may be a few counts of an 8-bit picture), scaled to about 0..255 by
    robust percentiles; ``flatten``: less a large-scale blur (uneven heating)."""
    f = np.asarray(image, dtype=np.float64)
    if f.ndim == 3:
        f = f.mean(axis=2)
    if not np.isfinite(f).all():
        f = np.where(np.isfinite(f), f, np.nanmedian(f))
    if flatten:
        f = f - cv2.GaussianBlur(f, (0, 0), max(f.shape) / 10.0)
    lo, hi = np.percentile(f, [0.5, 99.5])
    return (f - lo) * (255.0 / max(hi - lo, 1e-12))


def refine_corners(image, pts, spec, *, model_fit=True):
    """Sub-pixel corners on the frame's own values, linearly scaled (contrast equalisation
    would bias them, 8 bits would quantise a weak board): a blurred-corner model (two
    straight edges, Gaussian blur, a linear background) fitted to the image around each
    corner, as for the coded target, from the detector's corner and from OpenCV's
    cornerSubPix's (a window of about a third of the spacing), the better fit kept; a
    corner the model cannot fit (at the image's border) keeps cornerSubPix's. ``model_fit=False``:
    cornerSubPix's corners."""

    grid = pts.reshape(spec.rows, spec.cols, 2)
    spacing = min(np.median(np.linalg.norm(np.diff(grid, axis=1), axis=2)), np.median(np.linalg.norm(np.diff(grid, axis=0), axis=2)))
    raw = _linear(image)
    start = pts.reshape(-1, 2).astype(np.float64)
    # the local mean (a square's scale) taken out: a warm body's edge, a hand or
    # vignetting would otherwise pull cornerSubPix's gradients off the corner
    lin = (raw - wide_blur(raw, max(1.0, float(spacing)))).astype(np.float32)  # (cornerSubPix works in float32)
    half = int(np.clip(round(spacing / 3.0), 2, 15))
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 200, 1e-5)
    refined = cv2.cornerSubPix(lin, start.reshape(-1, 1, 2).astype(np.float32).copy(), (half, half), (-1, -1), criteria)
    refined = refined.reshape(-1, 2).astype(np.float64)
    drifted = np.linalg.norm(refined - start, axis=1) > 0.25 * spacing
    refined[drifted] = start[drifted]  # a corner cornerSubPix lost keeps the detector's place
    if not model_fit:
        return refined
    # the model is fitted from both the detector's corner and cornerSubPix's (on a weak,
    # noisy board cornerSubPix's gradients may wander by a pixel, on a clean one the
    # detector's corner may be the coarser): the better fit is kept
    g = start.reshape(spec.rows, spec.cols, 2)
    du = np.gradient(g, axis=1)
    dv = np.gradient(g, axis=0)
    out = refined.copy()
    radius = max(2, int(0.3 * spacing))
    # every corner fitted from both starts (one start where they coincide), all at once
    problems = [(k, tuple(s)) for k in range(len(start)) for s in dict.fromkeys([tuple(start[k]), tuple(refined[k])])]
    ks = np.array([k for k, _ in problems])
    rows_, cols_ = np.divmod(ks, spec.cols)
    fits = fit_blurred_corners(raw, [s for _, s in problems], radius, du[rows_, cols_], dv[rows_, cols_])
    best = np.full(len(start), np.inf)
    for m, k in enumerate(ks):
        cx, cy, cost = fits[m]
        if np.isfinite(cx) and np.hypot(cx - start[k, 0], cy - start[k, 1]) < 0.25 * spacing and cost < best[k]:
            best[k] = cost
            out[k] = (cx, cy)
    return out


def refine_dots(image, centres, invert):
    """Dot centres as intensity centroids on the linearly scaled frame (blur and pixel
    integration keep a dot's centroid where the dot's own area centroid is), above a
    plane fitted to a ring just outside each dot (uneven heating). Returns the centres
    and which of them were measured."""

    # OpenCV found the dots dark in the image inverted as ``invert`` says: bright in the other
    lin = preprocess(image, clahe=False, flatten_sigma=0, invert=not invert).astype(np.float64)
    H, W = lin.shape
    nn = cKDTree(centres).query(centres, k=2)[0][:, 1]
    out = centres.copy()
    ok = np.zeros(len(centres), bool)
    for k, ((u, v), d) in enumerate(zip(centres, nn)):
        # the dot's own extent first (its pixels above half its height), then the window:
        # the dot and its blurred rim, the background ring just outside it, clear of neighbours
        r_out = 0.45 * d
        x0, x1 = int(np.floor(u - 0.75 * d)), int(np.ceil(u + 0.75 * d)) + 1
        y0, y1 = int(np.floor(v - 0.75 * d)), int(np.ceil(v + 0.75 * d)) + 1
        if x0 < 0 or y0 < 0 or x1 > W or y1 > H or d < 5:
            continue
        yy, xx = np.mgrid[y0:y1, x0:x1]
        patch = lin[y0:y1, x0:x1]
        rr = np.hypot(xx - u, yy - v)
        near = rr <= r_out
        bg = np.median(patch[(rr > 0.4 * d) & near])
        top = patch[near].max()
        if not top > bg:
            continue
        above = near & (patch > bg + 0.5 * (top - bg))
        r_dot = rr[above].max() if above.any() else 0.3 * d
        r_in = min(r_dot + 3.0, 0.62 * d)
        ring = (rr > r_in) & (rr <= min(r_in + 2.5, 0.72 * d))
        if ring.sum() < 8:
            continue
        A = np.column_stack([np.ones(ring.sum()), xx[ring], yy[ring]])
        coef, *_ = np.linalg.lstsq(A, patch[ring], rcond=None)
        w = patch - (coef[0] + coef[1] * xx + coef[2] * yy)
        w = np.where(rr <= r_in, w, 0.0)
        tot = w.sum()
        if tot <= 0:
            continue
        cu, cv = (w * xx).sum() / tot, (w * yy).sum() / tot
        if np.hypot(cu - u, cv - v) < 0.2 * d:
            out[k] = (cu, cv)
            ok[k] = True
    return out, ok


def circle_centroid_bias(obj, rvec, tvec, K, dist, radius, n=96):
    """Per dot (image px): the centroid of the projected circle of ``radius`` (mm) about
    each board point minus the projection of the point itself."""

    obj = np.asarray(obj, dtype=np.float64).reshape(-1, 3)
    a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    ring = np.column_stack([np.cos(a), np.sin(a), np.zeros(n)]) * radius
    pts = (obj[:, None, :] + ring[None, :, :]).reshape(-1, 3)
    rim, _ = cv2.projectPoints(pts, rvec, tvec, K, dist)
    rim = rim.reshape(len(obj), n, 2)
    x, y = rim[..., 0], rim[..., 1]
    x1, y1 = np.roll(x, -1, axis=1), np.roll(y, -1, axis=1)
    cross = x * y1 - x1 * y
    area = 0.5 * cross.sum(axis=1)
    cx = ((x + x1) * cross).sum(axis=1) / (6.0 * area)
    cy = ((y + y1) * cross).sum(axis=1) / (6.0 * area)
    centre, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
    return np.column_stack([cx, cy]) - centre.reshape(-1, 2)


def _ridge_offsets(img, centres, across, half_width):
    """Sub-pixel offset (px, along ``across``) of a bright ridge at each of ``centres``
    (M, 2), sampled over +-``half_width`` px (one value, or one per centre); NaN where
    no clear ridge is there."""

    half = np.broadcast_to(np.asarray(half_width, dtype=np.float64), (len(centres),))
    n = max(9, int(np.ceil(2 * half.max())) * 2 + 1)
    o = np.linspace(-1.0, 1.0, n)[None, :] * half[:, None]
    p = centres[:, None, :] + o[:, :, None] * across[:, None, :]
    prof = map_coordinates(img, [p[..., 1].ravel(), p[..., 0].ravel()], order=1, mode="constant", cval=np.nan).reshape(p.shape[:2])
    # linear baseline through the two ends (uneven heating), then the centroid above half height
    k = max(2, n // 8)
    left, right = prof[:, :k].mean(axis=1), prof[:, -k:].mean(axis=1)
    base = left[:, None] + (right - left)[:, None] * np.linspace(0.0, 1.0, n)[None, :]
    r = prof - base
    peak = r.max(axis=1)
    noise = np.std(np.diff(prof[:, :k], axis=1), axis=1) + 1e-6
    w = np.clip(r - 0.5 * peak[:, None], 0.0, None)
    # only the connected run around the maximum counts (not a neighbouring wire)
    imax = np.argmax(r, axis=1)
    idx = np.arange(n)[None, :]
    above = r > 0.5 * peak[:, None]
    run = np.ones_like(above)
    for side in (1, -1):
        reach = np.full(len(r), n, dtype=int)
        for step in range(1, n):
            j = imax + side * step
            inside = (j >= 0) & (j < n)
            jj = np.clip(j, 0, n - 1)
            stop = inside & ~above[np.arange(len(r)), jj] & (reach == n)
            reach[stop] = step
        lim = imax[:, None] + side * reach[:, None]
        run &= (idx < lim) if side == 1 else (idx > lim)
    w = w * run
    tot = w.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        off = (w * o).sum(axis=1) / tot
    clear = np.isfinite(prof).all(axis=1) & (peak > 6 * noise) & (tot > 0) & (imax > 0) & (imax < n - 1)
    off[~clear] = np.nan
    return off


def _fit_wire(ts, offs, tol=0.25):
    """Quadratic ``offset(t)`` through the ridge points of one wire (t along ``direction``
    from ``q``); returns its coefficients (c0, c1, c2) or None. Points further off the
    curve than ``tol`` px, or 3.5 robust standard deviations of the first fit's residuals
    when that is more (noise), are dropped one at a time, worst first: a wire's blurred
    end, the crossing wire too near."""
    good = np.isfinite(offs)
    limit = None
    while good.sum() >= 3:
        t, d = ts[good], offs[good]
        has_both_arms = (t < 0).any() and (t > 0).any()
        deg = 2 if has_both_arms and good.sum() >= 5 else 1
        c = np.polyfit(t, d, deg)
        res = np.abs(np.polyval(c, t) - d)
        if limit is None:  # noisy frames scatter the ridge points more
            limit = max(tol, 3.5 * 1.4826 * float(np.median(res)))
        if res.max() <= limit:
            c = c[::-1]
            return np.r_[c, np.zeros(3 - len(c))]
        good[np.flatnonzero(good)[np.argmax(res)]] = False
    return None


def refine_crossings(img, pred, cols, rows, *, passes=2):
    """Sub-pixel wire crossings from predicted positions ``pred`` ((cols*rows, 2), board
    order) on a linearly normalised image with bright wires. Returns (points, ok)."""
    pts = pred.reshape(rows, cols, 2).astype(np.float64).copy()
    ok = np.ones((rows, cols), bool)
    for _ in range(passes):
        # local grid directions: one pitch along each wire, from neighbouring crossings
        du = np.zeros_like(pts)
        dv = np.zeros_like(pts)
        du[:, 1:-1] = 0.5 * (pts[:, 2:] - pts[:, :-2])
        du[:, 0] = pts[:, 1] - pts[:, 0]
        du[:, -1] = pts[:, -1] - pts[:, -2]
        dv[1:-1] = 0.5 * (pts[2:] - pts[:-2])
        dv[0] = pts[1] - pts[0]
        dv[-1] = pts[-1] - pts[-2]
        q = pts.reshape(-1, 2)
        new = q.copy()
        good = np.ones(len(q), bool)
        fits = []
        for d_along, d_across in ((du.reshape(-1, 2), dv.reshape(-1, 2)), (dv.reshape(-1, 2), du.reshape(-1, 2))):
            pitch = np.linalg.norm(d_along, axis=1)
            t_hat = d_along / pitch[:, None]
            n_hat = np.c_[-t_hat[:, 1], t_hat[:, 0]]
            ts = np.r_[-np.linspace(0.44, 0.24, 6), np.linspace(0.24, 0.44, 6)]  # in pitches, both arms (clear of the crossing wire)
            centres = q[:, None, :] + (ts[None, :, None] * pitch[:, None, None]) * t_hat[:, None, :]
            # across a wire, the next parallel one is a pitch of the other direction away
            half = np.clip(0.3 * np.linalg.norm(d_across, axis=1), 3.0, 40.0)
            offs = np.column_stack([_ridge_offsets(img, centres[:, k], n_hat, half) for k in range(len(ts))])
            coeffs = [_fit_wire(ts * pitch[m], offs[m]) for m in range(len(q))]
            fits.append((t_hat, n_hat, coeffs))
        for m in range(len(q)):
            (tu, nu, cu), (tv, nv, cv) = fits[0], fits[1]
            a, b = cu[m], cv[m]
            if a is None or b is None:
                good[m] = False
                continue
            # crossing of  q + s tu + a(s) nu  and  q + r tv + b(r) nv : Newton on (s, r)
            s_, r_ = 0.0, 0.0
            for _ in range(8):
                pa = s_ * tu[m] + (a[0] + a[1] * s_ + a[2] * s_ * s_) * nu[m]
                pb = r_ * tv[m] + (b[0] + b[1] * r_ + b[2] * r_ * r_) * nv[m]
                J = np.column_stack([tu[m] + (a[1] + 2 * a[2] * s_) * nu[m], -(tv[m] + (b[1] + 2 * b[2] * r_) * nv[m])])
                try:
                    step = np.linalg.solve(J, -(pa - pb))
                except np.linalg.LinAlgError:
                    good[m] = False
                    break
                s_, r_ = s_ + step[0], r_ + step[1]
                if np.abs(step).max() < 1e-6:
                    break
            shift = s_ * tu[m] + (a[0] + a[1] * s_ + a[2] * s_ * s_) * nu[m]
            if not np.all(np.isfinite(shift)) or np.linalg.norm(shift) > 0.3 * np.linalg.norm(du.reshape(-1, 2)[m]):
                good[m] = False
                continue
            new[m] = q[m] + shift
        pts = new.reshape(rows, cols, 2)
        ok &= good.reshape(rows, cols)
    return pts.reshape(-1, 2), ok.ravel()
