"""Vertex thermal fusion (core, no VTK): the thesis' eq. (13).

Each vertex takes the weighted mean of the frames' temperatures at its projection
(bilinear), over the views that see it, with weight ``ω_i = -n · v_i`` (``n`` the
outward unit normal, ``v_i`` the unit direction from camera i to the vertex) where
visible and 0 elsewhere. Visibility is decided by a per-view depth buffer of the
mesh's triangles (rasterised here, perspective-correct), with a depth tolerance;
grazing views, the image border and a band along the silhouette's outline (where
pixels mix object and background) can be excluded. A vertex no view sees gets NaN.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["FusionView", "depth_buffer", "fuse_temperatures", "FUSION_ARRAYS"]

FUSION_ARRAYS = ("Temperature", "TemperatureStd", "ViewCount", "WeightSum", "MeanTime", "Observed")


@dataclass
class FusionView:
    """One view for fusion: ``frame`` (H, W) °C, its ``camera``, capture ``time`` (s) and
    optionally its silhouette ``mask`` (H, W) bool."""

    frame: np.ndarray
    camera: object
    time: float = 0.0
    mask: np.ndarray | None = None


def depth_buffer(u, v, z, triangles, width, height, *, cull_backfaces=False, max_pixels_per_triangle=4096):
    """Rasterise triangles into a depth buffer.

    Parameters
    ----------
    u, v : (N,) pixel coordinates of the vertices; z : (N,) camera depth.
    triangles : (M, 3) vertex ids.
    cull_backfaces : skip triangles facing away from the camera (outward-oriented
        triangles: they wind negatively in the image).

    Returns
    -------
    (height, width) float64 depth of the nearest triangle at each pixel centre; ``inf``
    where no triangle covers it.
    """
    tri = np.asarray(triangles, dtype=np.int64)
    t0, t1, t2 = tri[:, 0], tri[:, 1], tri[:, 2]
    za, zb, zc = z[t0], z[t1], z[t2]
    keep = (za > 1e-9) & (zb > 1e-9) & (zc > 1e-9)
    ua, ub, uc = u[t0], u[t1], u[t2]
    va, vb, vc = v[t0], v[t1], v[t2]
    keep &= np.isfinite(ua) & np.isfinite(ub) & np.isfinite(uc)
    if cull_backfaces:
        # a triangle that faces the camera winds negatively in the image (u right, v down)
        keep &= (ub - ua) * (vc - va) - (vb - va) * (uc - ua) < 0
    sel = np.nonzero(keep)[0]
    zbuf = np.full(height * width, np.inf)
    if len(sel) == 0:
        return zbuf.reshape(height, width)
    ua, ub, uc, va, vb, vc = ua[sel], ub[sel], uc[sel], va[sel], vb[sel], vc[sel]
    za, zb, zc = za[sel], zb[sel], zc[sel]
    u0 = np.maximum(np.ceil(np.minimum(np.minimum(ua, ub), uc)), 0).astype(np.int64)
    u1 = np.minimum(np.floor(np.maximum(np.maximum(ua, ub), uc)), width - 1).astype(np.int64)
    v0 = np.maximum(np.ceil(np.minimum(np.minimum(va, vb), vc)), 0).astype(np.int64)
    v1 = np.minimum(np.floor(np.maximum(np.maximum(va, vb), vc)), height - 1).astype(np.int64)
    w = u1 - u0 + 1
    h = v1 - v0 + 1
    counts = np.where((w > 0) & (h > 0), w * h, 0)
    big = counts > max_pixels_per_triangle
    if big.any():  # huge triangles (close to the camera): rasterised alone
        for t in np.nonzero(big)[0]:
            _raster_one(zbuf, (ua[t], ub[t], uc[t]), (va[t], vb[t], vc[t]), (za[t], zb[t], zc[t]), u0[t], u1[t], v0[t], v1[t], width)
        counts = np.where(big, 0, counts)
    nz = np.nonzero(counts)[0]
    counts = counts[nz]
    total = int(counts.sum())
    if total == 0:
        return zbuf.reshape(height, width)
    tid = np.repeat(nz, counts)
    start = np.cumsum(counts) - counts
    local = np.arange(total) - np.repeat(start, counts)
    wt = w[tid]
    px = (u0[tid] + local % wt).astype(np.float64)
    py = (v0[tid] + local // wt).astype(np.float64)
    ax, ay = ua[tid], va[tid]
    bx, by = ub[tid], vb[tid]
    cx, cy = uc[tid], vc[tid]
    area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    ok = np.abs(area) > 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / area
        l0 = ((bx - px) * (cy - py) - (by - py) * (cx - px)) * inv
        l1 = ((cx - px) * (ay - py) - (cy - py) * (ax - px)) * inv
    l2 = 1.0 - l0 - l1
    eps = -1e-9
    inside = np.nonzero(ok & (l0 >= eps) & (l1 >= eps) & (l2 >= eps))[0]
    ti = tid[inside]
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = 1.0 / (l0[inside] / za[ti] + l1[inside] / zb[ti] + l2[inside] / zc[ti])
    pix = py[inside].astype(np.int64) * width + px[inside].astype(np.int64)
    np.minimum.at(zbuf, pix, depth)
    return zbuf.reshape(height, width)


def _raster_one(zbuf, ut, vt, zt, u0, u1, v0, v1, width):
    ys, xs = np.mgrid[v0 : v1 + 1, u0 : u1 + 1]
    px, py = xs.ravel().astype(float), ys.ravel().astype(float)
    (ax, bx, cx), (ay, by, cy) = ut, vt
    area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    if abs(area) < 1e-12:
        return
    l0 = ((bx - px) * (cy - py) - (by - py) * (cx - px)) / area
    l1 = ((cx - px) * (ay - py) - (cy - py) * (ax - px)) / area
    l2 = 1.0 - l0 - l1
    inside = (l0 >= -1e-9) & (l1 >= -1e-9) & (l2 >= -1e-9)
    depth = 1.0 / (l0 / zt[0] + l1 / zt[1] + l2 / zt[2])
    pix = ys.ravel()[inside] * width + xs.ravel()[inside]
    np.minimum.at(zbuf, pix, depth[inside])


def _depth_edges(zbuf, focal, radius, jump=8.0):
    """Pixels within ``radius`` of a depth step: neighbours whose depths differ by more than
    ``jump`` pixel footprints, or of which one is empty."""
    import cv2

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
    if radius > 0:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
        edges = cv2.dilate(edges.astype(np.uint8), k).astype(bool)
    return edges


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


def fuse_temperatures(
    points,
    triangles,
    normals,
    views,
    *,
    min_cosine=0.1,
    border_margin=2.0,
    silhouette_margin=1.5,
    depth_tolerance=None,
    cull_backfaces=False,
    two_sided=False,
    occlusion_margin=1.5,
    progress=None,
):
    """Fuse thermal frames onto a triangle mesh's vertices (thesis eq. 13).

    Parameters
    ----------
    points : (N, 3) vertices (world units); triangles : (M, 3); normals : (N, 3)
        outward unit normals.
    views : sequence of :class:`FusionView`.
    min_cosine : drop views with ``-n·v`` below this (grazing views); >= 0.
    border_margin : pixels along the image border that are not used.
    silhouette_margin : a vertex must project at least this many pixels inside the
        view's silhouette (0: the silhouette is not used).
    depth_tolerance : how far (world units) behind the depth buffer a vertex may lie and
        still count as visible; default ``2 x`` the median edge length plus 1.5 pixel
        footprints divided by the cosine (a slanted surface's depth changes across a pixel).
    cull_backfaces : skip back faces when rasterising (outward-oriented closed meshes).
    two_sided : a shell (an FEA mid-surface) seen from either side: ``ω = |n·v|``.
    occlusion_margin : also drop vertices within this many pixels of a depth step of the
        depth buffer (an occluding rim or the mesh's outline), where pixels mix surfaces.
    progress : callable ``progress(done, total)``.

    Returns
    -------
    dict of (N,) arrays: ``Temperature`` (°C, NaN where unseen), ``TemperatureStd``
    (weighted spread across views), ``ViewCount``, ``WeightSum``, ``MeanTime``
    (weighted capture time), ``Observed`` (bool).
    """
    points = np.asarray(points, dtype=np.float64)
    triangles = np.asarray(triangles, dtype=np.int64)
    normals = np.asarray(normals, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        msg = f"points must be (N, 3), got {points.shape}"
        raise ValueError(msg)
    if normals.shape != points.shape:
        msg = f"normals must match points {points.shape}, got {normals.shape}"
        raise ValueError(msg)
    if triangles.ndim != 2 or triangles.shape[1] != 3 or (len(triangles) and (triangles.max() >= len(points) or triangles.min() < 0)):
        msg = "triangles must be (M, 3) indices into points"
        raise ValueError(msg)
    if not 0 <= min_cosine < 1:
        msg = f"min_cosine must be within [0, 1), got {min_cosine}"
        raise ValueError(msg)
    views = list(views)
    if not views:
        msg = "fusion needs at least one view"
        raise ValueError(msg)
    n = len(points)
    wsum = np.zeros(n)
    wt = np.zeros(n)
    wt2 = np.zeros(n)
    wtime = np.zeros(n)
    count = np.zeros(n, dtype=np.int32)
    edge = _median_edge(points, triangles)
    import cv2

    for index, view in enumerate(views):
        cam = view.camera
        frame = np.asarray(view.frame)
        H, W = frame.shape[:2]
        if frame.ndim != 2:
            msg = f"view {index}: fusion needs a thermal (H, W) frame, got shape {frame.shape}"
            raise ValueError(msg)
        if cam.width is not None and (W, H) != (cam.width, cam.height):
            msg = f"view {index}: frame is {W}x{H} but the camera's image is {cam.width}x{cam.height}"
            raise ValueError(msg)
        uv, z = cam.project(points, return_depth=True)
        u, v = uv[:, 0], uv[:, 1]
        zbuf = depth_buffer(u, v, z, triangles, W, H, cull_backfaces=cull_backfaces)
        direction = points - cam.center
        cosine = -np.einsum("ij,ij->i", normals, direction) / np.sqrt(np.einsum("ij,ij->i", direction, direction))
        if two_sided:
            cosine = np.abs(cosine)
        m = float(border_margin)
        ok = (z > 0) & np.isfinite(u) & (u >= m) & (u <= W - 1 - m) & (v >= m) & (v <= H - 1 - m) & (cosine >= max(min_cosine, 1e-6))
        idx = np.nonzero(ok)[0]
        iu = np.clip(np.floor(u[idx] + 0.5).astype(np.int64), 0, W - 1)
        iv = np.clip(np.floor(v[idx] + 0.5).astype(np.int64), 0, H - 1)
        footprint = z[idx] / cam.K[0, 0]
        tol = depth_tolerance if depth_tolerance is not None else 2.0 * edge + 1.5 * footprint / np.maximum(cosine[idx], 0.1)
        visible = z[idx] <= zbuf[iv, iu] + tol
        if occlusion_margin and occlusion_margin > 0:
            # pixels near a depth step (an occluding rim in front of the cup's bottom, or the
            # outline) mix two surfaces: a vertex that samples them is not used
            edges = _depth_edges(zbuf, cam.K[0, 0], int(np.ceil(occlusion_margin)))
            visible &= ~edges[iv, iu]
        if view.mask is not None and silhouette_margin and silhouette_margin > 0:
            dist = cv2.distanceTransform(np.asarray(view.mask, dtype=np.uint8), cv2.DIST_L2, 3)
            visible &= dist[iv, iu] > silhouette_margin
        idx = idx[visible]
        if idx.size:
            temps = _bilinear(frame, u[idx], v[idx])
            finite = np.isfinite(temps)
            idx, temps = idx[finite], temps[finite]
            w = cosine[idx]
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
