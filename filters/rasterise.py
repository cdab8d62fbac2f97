"""The one triangle rasteriser (core, no VTK): a depth buffer of a mesh seen by a camera,
and optionally an attribute of the nearest triangle at each pixel, interpolated
perspective-correctly. Fusion uses it for visibility, the 2-D comparison to render the
FEA's predicted temperature into the camera.
"""
from __future__ import annotations

import ctypes

import numpy as np

from ..kernels import column_pointers, library, pointer

__all__ = ["rasterise"]


def rasterise(u, v, z, triangles, width, height, *, values=None, cull_backfaces=False, max_pixels_per_triangle=4096, checked=False):
    """Rasterise triangles at the pixel centres.

    Parameters
    ----------
    u, v : (N,) pixel coordinates of the vertices; z : (N,) camera depth.
    triangles : (M, 3) vertex ids.
    values : (N,) an attribute per vertex, or ``None``.
    cull_backfaces : skip triangles facing away from the camera (outward-oriented
        triangles wind negatively in the image: u right, v down).
    max_pixels_per_triangle : triangles covering more pixels (close to the camera) are
        rasterised one by one, so that memory stays bounded.
    checked : the caller has made sure that the triangles index the vertices (fusion
        checks its mesh once, not in each of its views: the test reads the triangles
        twice, about a fifth of the rasteriser's time on a 640x480 view).

    Returns
    -------
    ``depth`` (height, width) float64, the depth of the nearest triangle at each pixel
    centre (``inf`` where none covers it), and, with ``values``, the attribute (height,
    width) of that triangle there (NaN where none); else ``None``.
    """
    u, v, z = (np.asarray(a, dtype=np.float64).reshape(-1) for a in (u, v, z))  # (columns of one array stay views)
    tri = np.ascontiguousarray(triangles, dtype=np.int64).reshape(-1, 3)
    if len(u) != len(z) or len(v) != len(z) or (len(tri) and not checked and (tri.min() < 0 or tri.max() >= len(z))):
        msg = "triangles must index u, v and z, which must have one length"
        raise ValueError(msg)
    lib = library()
    if lib is not None:
        return _rasterise_compiled(lib, u, v, z, tri, width, height, values, cull_backfaces, max_pixels_per_triangle)
    return _rasterise_numpy(u, v, z, tri, width, height, values, cull_backfaces, max_pixels_per_triangle)


def _rasterise_compiled(lib, u, v, z, tri, width, height, values, cull_backfaces, max_pixels_per_triangle):
    """:func:`rasterise` by the compiled kernel: the same arithmetic and order, the same bits."""
    depth = np.full(height * width, np.inf)
    value = None
    if values is not None:
        values = np.ascontiguousarray(values, dtype=np.float64).reshape(-1)
        if len(values) != len(z):
            msg = "values must have one entry per vertex"
            raise ValueError(msg)
        value = np.full(height * width, np.nan)
    dp = ctypes.c_double
    (pu, pv, pz), stride, _keep = column_pointers(u, v, z)
    lib.tc_rasterise(pu, pv, pz, stride, pointer(tri, ctypes.c_int64), len(tri), int(width), int(height),
                     pointer(values, dp), int(bool(cull_backfaces)), int(max_pixels_per_triangle), pointer(depth, dp), pointer(value, dp))
    return depth.reshape(height, width), None if value is None else value.reshape(height, width)


def _rasterise_numpy(u, v, z, tri, width, height, values, cull_backfaces, max_pixels_per_triangle):
    """:func:`rasterise` in numpy: the reference of the compiled kernel."""
    t0, t1, t2 = tri[:, 0], tri[:, 1], tri[:, 2]
    za, zb, zc = z[t0], z[t1], z[t2]
    ua, ub, uc = u[t0], u[t1], u[t2]
    va, vb, vc = v[t0], v[t1], v[t2]
    keep = (za > 1e-9) & (zb > 1e-9) & (zc > 1e-9) & np.isfinite(ua) & np.isfinite(ub) & np.isfinite(uc)
    keep &= np.isfinite(va) & np.isfinite(vb) & np.isfinite(vc)
    if cull_backfaces:
        with np.errstate(invalid="ignore", over="ignore"):  # (a vertex at infinity: not kept anyway)
            keep &= (ub - ua) * (vc - va) - (vb - va) * (uc - ua) < 0
    sel = np.nonzero(keep)[0]
    depth = np.full(height * width, np.inf)
    value = None if values is None else np.full(height * width, np.nan)
    vals = None if values is None else np.asarray(values, dtype=np.float64)[tri[sel]]
    if len(sel):
        ua, ub, uc, va, vb, vc = ua[sel], ub[sel], uc[sel], va[sel], vb[sel], vc[sel]
        zt = np.column_stack([za[sel], zb[sel], zc[sel]])
        u0 = np.maximum(np.ceil(np.minimum(np.minimum(ua, ub), uc)), 0).astype(np.int64)
        u1 = np.minimum(np.floor(np.maximum(np.maximum(ua, ub), uc)), width - 1).astype(np.int64)
        v0 = np.maximum(np.ceil(np.minimum(np.minimum(va, vb), vc)), 0).astype(np.int64)
        v1 = np.minimum(np.floor(np.maximum(np.maximum(va, vb), vc)), height - 1).astype(np.int64)
        w = u1 - u0 + 1
        counts = np.where((w > 0) & (v1 >= v0), w * (v1 - v0 + 1), 0)
        big = counts > max_pixels_per_triangle
        groups = [np.nonzero(~big & (counts > 0))[0]] + [np.array([t]) for t in np.nonzero(big)[0]]
        for group in groups:
            if len(group):
                _fill(depth, value, group, counts, u0, v0, w, (ua, ub, uc), (va, vb, vc), zt, vals, width)
    return depth.reshape(height, width), None if value is None else value.reshape(height, width)


def _fill(depth, value, group, counts, u0, v0, w, us, vs, zt, vals, width):
    """Rasterise the triangles ``group`` (indices into the kept triangles) into the buffers."""
    c = counts[group]
    total = int(c.sum())
    tid = np.repeat(group, c)
    local = np.arange(total) - np.repeat(np.cumsum(c) - c, c)
    wt = w[tid]
    px = (u0[tid] + local % wt).astype(np.float64)
    py = (v0[tid] + local // wt).astype(np.float64)
    ax, bx, cx = us[0][tid], us[1][tid], us[2][tid]
    ay, by, cy = vs[0][tid], vs[1][tid], vs[2][tid]
    area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / area
        l0 = ((bx - px) * (cy - py) - (by - py) * (cx - px)) * inv
        l1 = ((cx - px) * (ay - py) - (cy - py) * (ax - px)) * inv
        l2 = 1.0 - l0 - l1  # (inf - inf where a triangle is degenerate: left out below)
    eps = -1e-9
    inside = np.nonzero((np.abs(area) > 1e-12) & (l0 >= eps) & (l1 >= eps) & (l2 >= eps))[0]
    t = tid[inside]
    b0, b1, b2 = l0[inside], l1[inside], l2[inside]
    with np.errstate(divide="ignore", invalid="ignore"):
        # perspective-correct: 1/z and value/z are linear in the image
        iz = b0 / zt[t, 0] + b1 / zt[t, 1] + b2 / zt[t, 2]
        d = 1.0 / iz
    pix = py[inside].astype(np.int64) * width + px[inside].astype(np.int64)
    if value is None:
        np.minimum.at(depth, pix, d)
        return
    val = d * (b0 * vals[t, 0] / zt[t, 0] + b1 * vals[t, 1] / zt[t, 1] + b2 * vals[t, 2] / zt[t, 2])
    # the nearest fragment of each pixel, against what the buffer already holds
    order = np.lexsort((d, pix))
    first = np.concatenate([[True], pix[order][1:] != pix[order][:-1]]) if len(order) else np.zeros(0, bool)
    keep = order[first]
    nearer = d[keep] < depth[pix[keep]]
    keep = keep[nearer]
    depth[pix[keep]] = d[keep]
    value[pix[keep]] = val[keep]
