"""Vertex thermal fusion (core, no VTK): the thesis' eq. (13).

Each vertex takes the weighted mean of the frames' temperatures at its projection
(bilinear), over the views that see it, with weight ``ω_i = -n · v_i`` (``n`` the
outward unit normal, ``v_i`` the unit direction from camera i to the vertex) where
visible and 0 elsewhere. Visibility is decided by a per-view depth buffer of the
mesh's triangles (:func:`~.rasterise.rasterise`, perspective-correct), with a depth tolerance;
grazing views, the image border and a band along the silhouette's outline (where
pixels mix object and background) can be excluded. A vertex no view sees gets NaN.
"""
from __future__ import annotations

import ctypes
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

import cv2
import numpy as np

from ..errors import InputError
from ..images import box_slices, pixel_box
from ..kernels import column_pointers, library, pointer
from ..radiometry import SURFACES, correct_directional
from ..threads import worker_count
from .rasterise import rasterise

__all__ = ["FusionView", "FusionOptions", "fuse_temperatures", "fuse_colours", "FUSION_ARRAYS", "COLOUR_ARRAYS"]

FUSION_ARRAYS = ("Temperature", "TemperatureStd", "ViewCount", "WeightSum", "MeanTime", "Observed")
COLOUR_ARRAYS = ("Color", "ColorStd", "ViewCount", "Observed")


@dataclass(frozen=True)
class FusionOptions:
    """How :func:`fuse_temperatures` weighs and rejects observations (one set of defaults
    for the API, the VTK filter, the ParaView plugin and the command line).

    min_cosine : drop views with ``-n·v`` below this (grazing views); in [0, 1).
    border_margin : pixels along the image border that are not used.
    silhouette_margin : a vertex must project at least this many pixels inside the
        view's silhouette (0: the silhouette is not used).
    depth_tolerance : how far (world units) behind the depth buffer a vertex may lie and
        still count as visible; ``None``: ``2 x`` the median edge length plus 1.5 pixel
        footprints divided by the cosine (a slanted surface's depth changes across a pixel).
    cull_backfaces : skip back faces when rasterising (right for the reconstruction's
        closed, outward-oriented meshes; a two-sided shell never culls).
    two_sided : a shell (an FEA mid-surface) seen from either side: ``ω = |n·v|``.
    occlusion_margin : also drop vertices within this many pixels of a depth step of the
        depth buffer (an occluding rim or the mesh's outline), where pixels mix surfaces.
    surface : the directional emissivity's class (:data:`~thermocarve.radiometry.SURFACES`):
        each observation is corrected for its viewing angle; ``"none"`` (default): not.
    reflected : the reflected temperature (°C) for that correction.
    """

    min_cosine: float = 0.1
    border_margin: float = 2.0
    silhouette_margin: float = 1.5
    depth_tolerance: float | None = None
    cull_backfaces: bool = True
    two_sided: bool = False
    occlusion_margin: float = 1.5
    surface: str = "none"
    reflected: float | None = None

    def __post_init__(self):
        if not 0 <= self.min_cosine < 1:
            msg = f"min_cosine must be within [0, 1), got {self.min_cosine}"
            raise InputError(msg)
        for name in ("border_margin", "silhouette_margin", "occlusion_margin"):
            if not getattr(self, name) >= 0:
                msg = f"{name} must be >= 0, got {getattr(self, name)}"
                raise InputError(msg)
        if self.surface not in SURFACES:
            msg = f"surface must be one of {sorted(SURFACES)}, got {self.surface!r}"
            raise InputError(msg)
        if self.surface != "none" and not (self.reflected is not None and np.isfinite(self.reflected)):
            msg = "the directional emissivity correction needs the reflected temperature"
            raise InputError(msg)
        if self.depth_tolerance is not None and not self.depth_tolerance > 0:
            msg = f"depth_tolerance must be positive (or None for the default), got {self.depth_tolerance}"
            raise InputError(msg)


@dataclass
class FusionView:
    """One view for fusion: ``frame`` (H, W) °C, its ``camera``, capture ``time`` (s) and
    optionally its silhouette ``mask`` (H, W) bool."""

    frame: np.ndarray
    camera: object
    time: float = 0.0
    mask: np.ndarray | None = None


def _depth_edges(zbuf, focal, radius, jump=8.0, *, crop=True):
    """Pixels within ``radius`` of a depth step: neighbours whose depths differ by more than
    ``jump`` pixel footprints, or of which one is empty. ``crop``: worked out on the box of
    the covered pixels grown by ``radius + 2`` only (outside it every pixel is empty and
    none is within ``radius`` of a step: the same pixels)."""
    if crop:
        _, box = pixel_box(np.isfinite(zbuf))
        edges = np.zeros(zbuf.shape, dtype=bool)
        if box is not None:
            sl = box_slices(box, radius + 2, zbuf.shape)
            edges[sl] = _depth_edges(np.ascontiguousarray(zbuf[sl]), focal, radius, jump, crop=False)
        return edges
    lib = library()
    if lib is not None:
        edges = _depth_steps_compiled(lib, zbuf, focal, jump)
    else:
        edges = _depth_steps_numpy(zbuf, focal, jump)
    if radius > 0:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
        edges = cv2.dilate(edges.astype(np.uint8), k).astype(bool)
    return edges


def _depth_steps_compiled(lib, zbuf, focal, jump):
    """The pixels on either side of a depth step, by the compiled kernel (the numpy bits)."""
    z = np.ascontiguousarray(zbuf, dtype=np.float64)
    edges = np.zeros(z.shape, dtype=np.uint8)
    lib.tc_depth_steps(pointer(z, ctypes.c_double), z.shape[0], z.shape[1], float(focal), float(jump), pointer(edges, ctypes.c_uint8))
    return edges.view(bool)


def _depth_steps_numpy(zbuf, focal, jump):
    """The pixels on either side of a depth step: the compiled kernel's reference."""
    finite = np.isfinite(zbuf)
    z = np.where(finite, zbuf, 0.0)
    edges = np.zeros(zbuf.shape, dtype=bool)
    for a, b, fa, fb in ((z[:, 1:], z[:, :-1], finite[:, 1:], finite[:, :-1]), (z[1:, :], z[:-1, :], finite[1:, :], finite[:-1, :])):
        both = fa & fb
        step = (fa != fb) | (both & (np.abs(a - b) > jump * np.minimum(a, b) / focal))
        if a.shape[1] != zbuf.shape[1]:
            edges[:, 1:] |= step
            edges[:, :-1] |= step
        else:
            edges[1:, :] |= step
            edges[:-1, :] |= step
    return edges


def _silhouette_distance(mask):
    """OpenCV's 3x3 L2 distance (float32 px) of each pixel to the nearest one outside the
    silhouette ``mask`` (H, W), 0 outside it: worked out on the silhouette's box grown by
    one pixel only (every pixel around the box is outside, so no nearest one lies beyond
    that ring), its columns widened to multiples of 16 from the frame's left edge (OpenCV
    converts a row's distances to float 4-16 at a time, the rest one by one, which rounds
    a few of them differently: aligned so, each pixel is worked out as in the whole
    frame, and the distances are the same to the bit). A 640x480 frame's silhouette of
    240x240 px: 0.4 ms against 0.7 ms."""
    m = np.asarray(mask, dtype=np.uint8)
    dist = np.zeros(m.shape, dtype=np.float32)
    _, box = pixel_box(m)
    if box is not None:
        rows, cols = box_slices(box, 1, m.shape)
        c0 = cols.start - cols.start % 16
        c1 = min(c0 + -(-(cols.stop - c0) // 16) * 16, m.shape[1])
        dist[rows, c0:c1] = cv2.distanceTransform(np.ascontiguousarray(m[rows, c0:c1]), cv2.DIST_L2, 3)
    return dist


def _bilinear(image, u, v):
    H, W = image.shape
    x0 = np.clip(np.floor(u).astype(np.int64), 0, W - 2)
    y0 = np.clip(np.floor(v).astype(np.int64), 0, H - 2)
    fx = np.clip(u - x0, 0.0, 1.0)
    fy = np.clip(v - y0, 0.0, 1.0)
    img = image.astype(np.float64, copy=False)
    top = img[y0, x0] * (1 - fx) + img[y0, x0 + 1] * fx
    bottom = img[y0 + 1, x0] * (1 - fx) + img[y0 + 1, x0 + 1] * fx
    return top * (1 - fy) + bottom * fy


def _median_edge(points, triangles):
    if len(triangles) == 0:
        return 0.0
    sample = triangles[:: max(1, len(triangles) // 20000)]
    e = np.linalg.norm(points[sample[:, 0]] - points[sample[:, 1]], axis=1)
    return float(np.median(e))


def _prepare(points, triangles, normals, views, options, overrides):
    try:
        options = replace(options or FusionOptions(), **overrides)
    except TypeError as exc:
        msg = f"unknown fusion option: {exc}"
        raise InputError(msg) from exc
    points = np.asarray(points, dtype=np.float64)
    triangles = np.asarray(triangles, dtype=np.int64)
    normals = np.asarray(normals, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        msg = f"points must be (N, 3), got {points.shape}"
        raise InputError(msg)
    if normals.shape != points.shape:
        msg = f"normals must match points {points.shape}, got {normals.shape}"
        raise InputError(msg)
    if triangles.ndim != 2 or triangles.shape[1] != 3 or (len(triangles) and (triangles.max() >= len(points) or triangles.min() < 0)):
        msg = "triangles must be (M, 3) indices into points"
        raise InputError(msg)
    views = list(views)
    if not views:
        msg = "fusion needs at least one view"
        raise InputError(msg)
    return options, points, triangles, normals, views


def fusion_workers(n_views):
    """Views whose visibility is worked out side by side: numpy and the compiled
    rasteriser release Python's lock, so a few threads use the machine's cores
    (:func:`thermocarve.threads.worker_count`; ``THERMOCARVE_THREADS=1``: one view at a
    time). The results are accumulated in view order, so they do not depend on it."""
    return worker_count(n_views)


def _visible_samples(points, triangles, normals, views, options, channels, share=None):
    """Per view: ``(index, view, vertex ids, weights, sampled frame values)`` of the
    vertices the view sees (depth buffer, grazing angle, border, silhouette band, depth
    steps), the frame sampled bilinearly at their projections (``channels`` 1: (k,),
    3: (k, 3)); samples that are not finite are dropped. Views are worked out a few at
    a time (:func:`fusion_workers`) and yielded in order. ``share``: ``(mine, exchange)``
    of :func:`thermocarve.parallel.samples_exchange`: this rank works out its views only
    and the ranks exchange their samples."""
    if len(triangles) and (triangles.min() < 0 or triangles.max() >= len(points)):  # once here, not in each view's rasteriser
        msg = "triangles must be (M, 3) indices into points"
        raise InputError(msg)
    edge = _median_edge(points, triangles)
    workers = fusion_workers(len(views))

    def one(index):
        return _view_samples(index, views[index], points, triangles, normals, options, channels, edge)

    if share is not None:
        mine, exchange = share
        own = {}
        for index in (i for i in range(len(views)) if mine(i)):
            _, _, idx, w, values = one(index)
            own[index] = (idx, w, values)
        everyone = exchange(own)
        for index in range(len(views)):
            idx, w, values = everyone[index]
            yield index, views[index], idx, w, values
        return

    if workers == 1:
        for index in range(len(views)):
            yield one(index)
        return
    with ThreadPoolExecutor(max_workers=workers) as pool:
        # at most ``workers`` views ahead of the one yielded: their temporaries stay bounded
        pending = [pool.submit(one, i) for i in range(min(workers, len(views)))]
        for index in range(len(views)):
            result = pending.pop(0).result()
            if index + workers < len(views):
                pending.append(pool.submit(one, index + workers))
            yield result


def _view_samples(index, view, points, triangles, normals, options, channels, edge):
    silhouette_margin, two_sided, occlusion_margin = options.silhouette_margin, options.two_sided, options.occlusion_margin
    cull_backfaces = options.cull_backfaces and not two_sided  # a two-sided shell has no back faces
    cam = view.camera
    frame = np.asarray(view.frame)
    H, W = frame.shape[:2]
    if (channels == 1 and frame.ndim != 2) or (channels == 3 and (frame.ndim != 3 or frame.shape[2] != 3)):
        what = "a thermal (H, W)" if channels == 1 else "a colour (H, W, 3)"
        msg = f"view {index}: this fusion needs {what} frame, got shape {frame.shape}"
        raise InputError(msg)
    if cam.width is not None and (W, H) != (cam.width, cam.height):
        msg = f"view {index}: frame is {W}x{H} but the camera's image is {cam.width}x{cam.height}"
        raise InputError(msg)
    if view.mask is not None and np.shape(view.mask) != (H, W):
        msg = f"view {index}: the mask is {np.shape(view.mask)[::-1]} but the frame is {W}x{H}"
        raise InputError(msg)
    u, v, z = _project(cam, points)
    zbuf, _ = rasterise(u, v, z, triangles, W, H, cull_backfaces=cull_backfaces, checked=True)  # (_visible_samples checked the triangles)
    # pixels near a depth step (an occluding rim in front of the cup's bottom, or the
    # outline) mix two surfaces: a vertex that samples them is not used
    edges = _depth_edges(zbuf, cam.K[0, 0], int(np.ceil(occlusion_margin))) if occlusion_margin and occlusion_margin > 0 else None
    use_mask = view.mask is not None and silhouette_margin and silhouette_margin > 0
    dist = _silhouette_distance(view.mask) if use_mask else None
    test = (points, normals, cam, u, v, z, zbuf, edges, dist, options, edge)
    lib = library()
    idx, weights = _visible_compiled(lib, *test) if lib is not None else _visible_numpy(*test)
    if channels == 1:
        values = (_bilinear_compiled(lib, frame, u, v, idx) if lib is not None else _bilinear(frame, u[idx], v[idx])) if idx.size else np.zeros(0)
        finite = np.isfinite(values)
    else:
        values = np.column_stack([_bilinear(frame[..., c], u[idx], v[idx]) for c in range(3)]) if idx.size else np.zeros((0, 3))
        finite = np.isfinite(values).all(axis=1)
    return index, view, idx[finite], weights[finite], values[finite]


def _project(cam, points):
    """``(u, v, z)``: :meth:`~thermocarve.camera.Camera.project` with depth; for an
    undistorted camera the camera frame's coordinates summed term by term (the compiled
    kernel's order, to the bit), the three the columns of one ``(n, 3)`` array."""
    if cam.has_distortion:
        uv, z = cam.project(points, return_depth=True)
        return np.ascontiguousarray(uv[:, 0]), np.ascontiguousarray(uv[:, 1]), np.ascontiguousarray(z)
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    R, t, K = np.ascontiguousarray(cam.R, dtype=np.float64), np.ascontiguousarray(cam.t, dtype=np.float64).reshape(3), cam.K
    k = np.array([K[0, 0], K[0, 1], K[0, 2], K[1, 1], K[1, 2]], dtype=np.float64)
    uvz = np.empty((len(points), 3))
    lib = library()
    if lib is not None:
        dp = ctypes.c_double
        lib.tc_project_pinhole(len(points), pointer(points, dp), pointer(R, dp), pointer(t, dp), pointer(k, dp), pointer(uvz, dp))
    else:
        x, y, zw = points[:, 0], points[:, 1], points[:, 2]
        xc, yc, z = (R[a, 0] * x + R[a, 1] * y + R[a, 2] * zw + t[a] for a in range(3))
        with np.errstate(divide="ignore", invalid="ignore"):
            xn = np.where(z > 0, xc / z, np.nan)
            yn = np.where(z > 0, yc / z, np.nan)
        uvz[:, 0] = k[0] * xn + k[1] * yn + k[2]
        uvz[:, 1] = k[3] * yn + k[4]
        uvz[:, 2] = z
    return uvz[:, 0], uvz[:, 1], uvz[:, 2]


def _visible_numpy(points, normals, cam, u, v, z, zbuf, edges, dist, options, edge):
    """The vertices a view sees (index order) and their cosines: the compiled kernel's reference."""
    H, W = zbuf.shape
    d = points - cam.center
    # the dot products summed x, y, z in that order (the compiled kernel's order; einsum's is its own)
    dot = normals[:, 0] * d[:, 0] + normals[:, 1] * d[:, 1] + normals[:, 2] * d[:, 2]
    cosine = -dot / np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])
    if options.two_sided:
        cosine = np.abs(cosine)
    m = float(options.border_margin)
    ok = (z > 0) & np.isfinite(u) & (u >= m) & (u <= W - 1 - m) & (v >= m) & (v <= H - 1 - m) & (cosine >= max(options.min_cosine, 1e-6))
    idx = np.nonzero(ok)[0]
    iu = np.clip(np.floor(u[idx] + 0.5).astype(np.int64), 0, W - 1)
    iv = np.clip(np.floor(v[idx] + 0.5).astype(np.int64), 0, H - 1)
    footprint = z[idx] / cam.K[0, 0]
    tol = options.depth_tolerance if options.depth_tolerance is not None else 2.0 * edge + 1.5 * footprint / np.maximum(cosine[idx], 0.1)
    visible = z[idx] <= zbuf[iv, iu] + tol
    if edges is not None:
        visible &= ~edges[iv, iu]
    if dist is not None:
        visible &= dist[iv, iu] > options.silhouette_margin
    idx = idx[visible]
    return idx, cosine[idx]


def _visible_compiled(lib, points, normals, cam, u, v, z, zbuf, edges, dist, options, edge):
    """:func:`_visible_numpy` by the compiled kernel, to the bit."""
    H, W = zbuf.shape
    points = np.ascontiguousarray(points, dtype=np.float64)
    normals = np.ascontiguousarray(normals, dtype=np.float64)
    centre = np.ascontiguousarray(cam.center, dtype=np.float64)
    (pu, pv, pz), stride, _keep = column_pointers(u, v, z)
    zb = np.ascontiguousarray(zbuf, dtype=np.float64)
    ed = None if edges is None else np.ascontiguousarray(edges).view(np.uint8)
    di = None if dist is None else np.ascontiguousarray(dist, dtype=np.float32)
    n = len(points)
    idx = np.empty(n, dtype=np.int64)
    w = np.empty(n)
    dp = ctypes.c_double
    k = lib.tc_visible(n, pointer(points, dp), pointer(normals, dp), pointer(centre, dp), pu, pv, pz, stride, W, H,
                       float(options.border_margin), float(max(options.min_cosine, 1e-6)), int(bool(options.two_sided)), float(cam.K[0, 0]), float(edge),
                       float(options.depth_tolerance or 0.0), pointer(zb, dp), pointer(ed, ctypes.c_uint8), pointer(di, ctypes.c_float),
                       float(options.silhouette_margin), pointer(idx, ctypes.c_int64), pointer(w, dp))
    return idx[:k].copy(), w[:k].copy()


def _bilinear_compiled(lib, frame, u, v, idx):
    """:func:`_bilinear` of a (H, W) frame at the vertices ``idx`` by the compiled kernel."""
    uu, vv = np.ascontiguousarray(u[idx]), np.ascontiguousarray(v[idx])
    out = np.empty(len(idx))
    dp = ctypes.c_double
    if frame.dtype == np.float32:  # (read as it is: each pixel the double it is)
        img = np.ascontiguousarray(frame)
        lib.tc_bilinear_f32(pointer(img, ctypes.c_float), img.shape[0], img.shape[1], pointer(uu, dp), pointer(vv, dp), len(idx), pointer(out, dp))
        return out
    img = np.ascontiguousarray(frame, dtype=np.float64)
    lib.tc_bilinear(pointer(img, dp), img.shape[0], img.shape[1], pointer(uu, dp), pointer(vv, dp), len(idx), pointer(out, dp))
    return out


def _accumulate_compiled(lib, idx, w, temps, time, wsum, wt, wt2, wtime, count):
    """fuse_temperatures()'s ``a[idx] += ...`` of one view by the compiled kernel (the same bits)."""
    idx = np.ascontiguousarray(idx, dtype=np.int64)
    w = np.ascontiguousarray(w, dtype=np.float64)
    temps = np.ascontiguousarray(temps, dtype=np.float64)
    dp = ctypes.c_double
    lib.tc_accumulate(len(idx), pointer(idx, ctypes.c_int64), pointer(w, dp), pointer(temps, dp), time, pointer(wsum, dp), pointer(wt, dp),
                      pointer(wt2, dp), pointer(wtime, dp), pointer(count, ctypes.c_int32))


def fuse_colours(points, triangles, normals, views, options=None, *, progress=None, share=None, **overrides):
    """Fuse colour frames onto a mesh's vertices with the thermal fusion's visibility and
    weights (thesis chapter 5): ``views`` are :class:`FusionView` with (H, W, 3) RGB
    frames (0-255). Returns ``Color`` (N, 3) uint8 (0 where unseen), ``ColorStd`` (N,)
    (the weighted spread across views, RMS over the channels), ``ViewCount`` and
    ``Observed``."""
    options, points, triangles, normals, views = _prepare(points, triangles, normals, views, options, overrides)
    n = len(points)
    wsum, wc, wc2 = np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3))
    count = np.zeros(n, dtype=np.int32)
    for index, _, idx, w, rgb in _visible_samples(points, triangles, normals, views, options, 3, share):
        wsum[idx] += w
        wc[idx] += w[:, None] * rgb
        wc2[idx] += w[:, None] * rgb * rgb
        count[idx] += 1
        if progress is not None:
            progress(index + 1, len(views))
    observed = wsum > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        mean = np.where(observed[:, None], wc / wsum[:, None], 0.0)
        var = np.where(observed[:, None], wc2 / wsum[:, None] - mean * mean, np.nan)
    std = np.full(n, np.nan)
    std[observed] = np.sqrt(np.maximum(var[observed].mean(axis=1), 0.0))
    return {
        "Color": np.clip(np.round(mean), 0, 255).astype(np.uint8),
        "ColorStd": std,
        "ViewCount": count,
        "Observed": observed,
    }


def fuse_temperatures(points, triangles, normals, views, options=None, *, progress=None, observations=None, share=None, **overrides):
    """Fuse thermal frames onto a triangle mesh's vertices (thesis eq. 13).

    Parameters
    ----------
    points : (N, 3) vertices (world units); triangles : (M, 3); normals : (N, 3)
        outward unit normals.
    views : sequence of :class:`FusionView`.
    options : :class:`FusionOptions` (default ``FusionOptions()``); any of its fields may
        also be given as a keyword (``min_cosine=0.25``), overriding ``options``.
    progress : callable ``progress(done, total)``.
    observations : optional :class:`~.cooling.Observations`: every view's accepted samples
        (vertex indices, temperatures, weights, time) are added to it, for the comparison
        in time.
    share : ``(mine, exchange)`` to split the views across MPI ranks
        (:func:`thermocarve.parallel.samples_exchange`); the result is the one-rank result.

    Returns
    -------
    dict of (N,) arrays: ``Temperature`` (°C, NaN where unseen), ``TemperatureStd``
    (weighted spread across views), ``ViewCount``, ``WeightSum``, ``MeanTime``
    (weighted capture time), ``Observed`` (bool).
    """
    options, points, triangles, normals, views = _prepare(points, triangles, normals, views, options, overrides)
    n = len(points)
    wsum = np.zeros(n)
    wt = np.zeros(n)
    wt2 = np.zeros(n)
    wtime = np.zeros(n)
    count = np.zeros(n, dtype=np.int32)
    lib = library()
    for index, view, idx, w, temps in _visible_samples(points, triangles, normals, views, options, 1, share):
        if idx.size:
            if options.surface != "none":
                temps = correct_directional(temps, w, options.surface, options.reflected)
            if observations is not None:
                observations.add(float(view.time), idx, temps, w)
            if lib is not None:
                _accumulate_compiled(lib, idx, w, temps, float(view.time), wsum, wt, wt2, wtime, count)
            else:
                wsum[idx] += w
                wt[idx] += w * temps
                wt2[idx] += w * temps * temps
                wtime[idx] += w * float(view.time)
                count[idx] += 1
        if progress is not None:
            progress(index + 1, len(views))
    observed = wsum > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        mean = np.where(observed, wt / wsum, np.nan)
        var = np.where(observed, wt2 / wsum - mean * mean, np.nan)
        mean_time = np.where(observed, wtime / wsum, np.nan)
    std = np.sqrt(np.maximum(var, 0.0))
    std[~observed] = np.nan
    return {
        "Temperature": mean,
        "TemperatureStd": std,
        "ViewCount": count,
        "WeightSum": wsum,
        "MeanTime": mean_time,
        "Observed": observed,
    }
