"""Plain reference implementations for the tests, written independently of the code
under test (no import from thermocarve.filters)."""
import numpy as np


def carve_grid_centres(bounds, level):
    """Voxel-centre coordinates of the carving grid (the documented contract: a cube of
    the bounds' largest extent, centred on the bounds' centre, 2**level cells a side)."""
    b = np.asarray(bounds, dtype=float).reshape(3, 2)
    side = (b[:, 1] - b[:, 0]).max()
    origin = b.mean(axis=1) - side / 2
    n = 2**level
    axis = (np.arange(n) + 0.5) * side / n
    return [origin[a] + axis for a in range(3)], side / n


def dense_carve(masks, cameras, bounds, level, *, tolerance=1, keep_outside=None):
    """Dense centre-test visual hull: a voxel stays unless `tolerance` views see its
    centre outside the silhouette. Points outside an image count as outside unless that
    view's keep_outside is True."""
    (xs, ys, zs), h = carve_grid_centres(bounds, level)
    b = np.asarray(bounds, dtype=float).reshape(3, 2)
    n = len(xs)
    keep_outside = keep_outside or [False] * len(masks)
    occ = np.zeros((n, n, n), dtype=bool)
    Y, Z = np.meshgrid(ys, zs, indexing="ij")
    in_yz = ((Y >= b[1, 0]) & (Y <= b[1, 1]) & (Z >= b[2, 0]) & (Z <= b[2, 1])).ravel()
    rows = [i for i, x in enumerate(xs) if b[0, 0] <= x <= b[0, 1]]
    step = max(1, 2**19 // Y.size)  # a few x-slabs at a time keeps memory small
    for first in range(0, len(rows), step):
        slabs = rows[first : first + step]
        X = np.column_stack([np.repeat(xs[slabs], Y.size), np.tile(Y.ravel(), len(slabs)), np.tile(Z.ravel(), len(slabs))])
        alive = np.flatnonzero(np.tile(in_yz, len(slabs)))  # the centres no `tolerance` views have ruled out yet
        outs = np.zeros(len(X), dtype=int)
        for mask, cam, keep in zip(masks, cameras, keep_outside):
            uv = cam.project(X[alive])
            u = np.floor(uv[:, 0] + 0.5)
            v = np.floor(uv[:, 1] + 0.5)
            ok = np.isfinite(u) & (u >= 0) & (u < mask.shape[1]) & (v >= 0) & (v < mask.shape[0])
            out = np.full(len(alive), not keep)
            out[ok] = ~mask[v[ok].astype(int), u[ok].astype(int)]
            outs[alive] += out
            alive = alive[outs[alive] < tolerance]
        kept = np.zeros(len(X), dtype=bool)
        kept[alive] = True
        occ[slabs] = kept.reshape(len(slabs), n, n)
    return occ, h


def monte_carlo_hull_volume(masks, cameras, bounds, n_points, rng):
    """Volume of the pixel-exact visual hull by uniform sampling of the bounds."""
    b = np.asarray(bounds, dtype=float).reshape(3, 2)
    X = rng.uniform(b[:, 0], b[:, 1], size=(n_points, 3))
    keep = np.ones(n_points, dtype=bool)
    for mask, cam in zip(masks, cameras):
        uv = cam.project(X)
        u, v = np.floor(uv[:, 0] + 0.5), np.floor(uv[:, 1] + 0.5)
        ok = np.isfinite(u) & (u >= 0) & (u < mask.shape[1]) & (v >= 0) & (v < mask.shape[0])
        inside = np.zeros(n_points, dtype=bool)
        inside[ok] = mask[v[ok].astype(int), u[ok].astype(int)]
        keep &= inside
    box = np.prod(b[:, 1] - b[:, 0])
    p = keep.mean()
    return box * p, box * np.sqrt(p * (1 - p) / n_points)


def saddle_point(img, u, v, radius, iterations=4):
    """One corner refined by the saddle of a Gaussian-weighted quadratic fitted (numpy's
    lstsq, coordinates about the current point) to the image around it, moved there up to
    ``iterations`` times; ``None`` where the window leaves the image, the quadratic has no
    saddle or the step is longer than ``radius``."""
    h, w = img.shape
    r = int(radius)
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    weight = np.exp(-(xx**2 + yy**2) / (2 * (0.6 * r) ** 2)).ravel()
    for _ in range(iterations):
        iu, iv = int(round(u)), int(round(v))
        if not (r <= iu < w - r and r <= iv < h - r):
            return None
        patch = img[iv - r : iv + r + 1, iu - r : iu + r + 1].ravel()
        X, Y = xx.ravel() + (iu - u), yy.ravel() + (iv - v)
        A = np.column_stack([X * X, X * Y, Y * Y, X, Y, np.ones_like(X)]) * weight[:, None]
        a, b, c, d, e, _ = np.linalg.lstsq(A, patch * weight, rcond=None)[0]
        M = np.array([[2 * a, b], [b, 2 * c]])
        if np.linalg.det(M) >= 0:
            return None
        dx, dy = np.linalg.solve(M, [-d, -e])
        if abs(dx) > r or abs(dy) > r:
            return None
        u, v = u + dx, v + dy
        if abs(dx) < 1e-3 and abs(dy) < 1e-3:
            break
    return u, v
