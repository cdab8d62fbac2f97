"""2-D mode for shallow parts (thesis 2.1, Fig. 2.2): one top-view frame against the FEA
projected into that camera, with the same hot-spot and abnormal-region analysis on the
image. Core, no VTK.

The FEA surface (in its own frame) is moved into the scan frame by ``fea_to_world``,
rasterised into the camera with a depth buffer, and its ``PredictedTemperature``
interpolated per pixel (perspective-correct barycentrics of the nearest triangle).
"""
from __future__ import annotations

import numpy as np

__all__ = ["render_attribute", "compare_frame"]


def render_attribute(camera, points, triangles, values):
    """Per-pixel depth (H, W) and interpolated ``values`` (H, W) of the nearest triangle;
    NaN (values) and inf (depth) where no triangle covers a pixel centre."""
    W, H = camera.width, camera.height
    uv, z = camera.project(points, return_depth=True)
    u, v = uv[:, 0], uv[:, 1]
    tri = np.asarray(triangles, dtype=np.int64)
    ok = np.all(z[tri] > 1e-9, axis=1) & np.all(np.isfinite(u[tri]), axis=1)
    tri = tri[ok]
    ut, vt, zt, vals = u[tri], v[tri], z[tri], np.asarray(values, dtype=float)[tri]
    u0 = np.maximum(np.ceil(ut.min(axis=1)), 0).astype(np.int64)
    u1 = np.minimum(np.floor(ut.max(axis=1)), W - 1).astype(np.int64)
    v0 = np.maximum(np.ceil(vt.min(axis=1)), 0).astype(np.int64)
    v1 = np.minimum(np.floor(vt.max(axis=1)), H - 1).astype(np.int64)
    w = u1 - u0 + 1
    h = v1 - v0 + 1
    counts = np.where((w > 0) & (h > 0), w * h, 0)
    depth = np.full(H * W, np.inf)
    value = np.full(H * W, np.nan)
    total = int(counts.sum())
    if total == 0:
        return depth.reshape(H, W), value.reshape(H, W)
    tid = np.repeat(np.arange(len(tri)), counts)
    local = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    px = (u0[tid] + local % w[tid]).astype(float)
    py = (v0[tid] + local // w[tid]).astype(float)
    ax, bx, cx = ut[tid, 0], ut[tid, 1], ut[tid, 2]
    ay, by, cy = vt[tid, 0], vt[tid, 1], vt[tid, 2]
    area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    with np.errstate(divide="ignore", invalid="ignore"):
        l0 = ((bx - px) * (cy - py) - (by - py) * (cx - px)) / area
        l1 = ((cx - px) * (ay - py) - (cy - py) * (ax - px)) / area
    l2 = 1.0 - l0 - l1
    inside = (np.abs(area) > 1e-12) & (l0 >= -1e-9) & (l1 >= -1e-9) & (l2 >= -1e-9)
    sel = np.nonzero(inside)[0]
    t = tid[sel]
    # perspective-correct: interpolate 1/z and value/z in the image
    iz = l0[sel] / zt[t, 0] + l1[sel] / zt[t, 1] + l2[sel] / zt[t, 2]
    d = 1.0 / iz
    val = d * (l0[sel] * vals[t, 0] / zt[t, 0] + l1[sel] * vals[t, 1] / zt[t, 1] + l2[sel] * vals[t, 2] / zt[t, 2])
    pix = py[sel].astype(np.int64) * W + px[sel].astype(np.int64)
    order = np.lexsort((d, pix))
    first = np.concatenate([[True], pix[order][1:] != pix[order][:-1]])
    keep = order[first]
    depth[pix[keep]] = d[keep]
    value[pix[keep]] = val[keep]
    return depth.reshape(H, W), value.reshape(H, W)


def _regions(mask, values, depth, camera, to_part, sign, min_pixels, kind):
    import cv2

    n, labels, stats, centroids = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    out = []
    for k in range(1, n):
        area = int(stats[k, cv2.CC_STAT_AREA])
        if area < min_pixels:
            continue
        sel = labels == k
        vs, us = np.nonzero(sel)
        vals = values[sel]
        peak_i = int(np.argmax(vals) if sign > 0 else np.argmin(vals))
        region = {
            "class": kind,
            "area_px": area,
            "centroid_px": [float(us.mean()), float(vs.mean())],
            "peak": float(vals[peak_i]),
            "mean": float(vals.mean()),
        }
        # back-project the pixel centroid onto the FEA surface (through the depth buffer)
        cu, cv = int(round(us.mean())), int(round(vs.mean()))
        z = depth[cv, cu] if np.isfinite(depth[cv, cu]) else np.median(depth[sel][np.isfinite(depth[sel])]) if np.isfinite(depth[sel]).any() else np.nan
        if np.isfinite(z):
            o, d = camera.backproject(np.array([[float(us.mean()), float(vs.mean())]]))
            # the ray's point at camera depth z
            s = z / float(d[0] @ camera.viewing_direction)
            world = o[0] + s * d[0]
            region["centroid"] = (to_part[:3, :3] @ world + to_part[:3, 3]).tolist()
        out.append(region)
    out.sort(key=lambda r: -abs(r["peak"]))
    return out, labels


def compare_frame(frame, camera, fea_points, fea_triangles, predicted, fea_to_world, *, tolerance=3.0, min_pixels=20,
                  remove_offset=True, hot_quantile=0.97, erode=2):
    """One frame against the FEA seen by the same camera.

    Parameters
    ----------
    frame : (H, W) °C. camera : its :class:`~thermocarve.camera.Camera`.
    fea_points, fea_triangles, predicted : the FEA surface (its frame) and its
        ``PredictedTemperature`` per point.
    fea_to_world : 4x4 from the FEA frame to the scan (camera world) frame.
    tolerance : °C beyond which a pixel differs abnormally (after the median offset).
    erode : pixels removed along the FEA's outline (mixed pixels).

    Returns
    -------
    dict with ``predicted`` (H, W), ``difference`` (H, W, NaN outside the part),
    ``region_labels`` (H, W, -1 outside any region), ``regions`` (abnormal: ``class``
    hotter/colder, ``area_px``, ``centroid_px``, ``peak``, ``mean``, ``centroid`` in the
    FEA frame), ``hot_spots`` and ``offset``.
    """
    import cv2

    frame = np.asarray(frame, dtype=float)
    if frame.shape != (camera.height, camera.width):
        msg = f"frame is {frame.shape[1]}x{frame.shape[0]} but the camera's image is {camera.width}x{camera.height}"
        raise ValueError(msg)
    T = np.asarray(fea_to_world, dtype=float)
    world = np.asarray(fea_points, dtype=float) @ T[:3, :3].T + T[:3, 3]
    depth, pred = render_attribute(camera, world, fea_triangles, predicted)
    covered = np.isfinite(pred)
    if erode > 0:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * erode + 1, 2 * erode + 1))
        covered &= cv2.erode(covered.astype(np.uint8), k).astype(bool)
    if covered.sum() < 10:
        msg = "the FEA surface does not appear in this camera's image (check the transform)"
        raise ValueError(msg)
    diff = np.where(covered, frame - pred, np.nan)
    offset = float(np.nanmedian(diff)) if remove_offset else 0.0
    dd = diff - offset
    to_part = np.linalg.inv(T)
    regions = []
    labels_all = np.full(frame.shape, -1, dtype=np.int64)
    for kind, sign in (("hotter", 1.0), ("colder", -1.0)):
        mask = covered & (sign * np.nan_to_num(dd) > tolerance)
        found, labels = _regions(mask, np.nan_to_num(dd), depth, camera, to_part, sign, min_pixels, kind)
        for r in found:
            r["peak_difference"] = r.pop("peak")
            r["mean_difference"] = r.pop("mean")
            r["id"] = len(regions)
            # relabel: the component's pixels
            cu, cv = (int(round(c)) for c in r["centroid_px"])
            lab = labels[cv, cu]
            if lab > 0:
                labels_all[labels == lab] = r["id"]
            regions.append(r)
    threshold = float(np.quantile(frame[covered], hot_quantile))
    spots, _ = _regions(covered & (frame > threshold), frame, depth, camera, to_part, 1.0, min_pixels, "hot")
    for s in spots:
        s["threshold"] = threshold
    return {"predicted": pred, "difference": diff, "region_labels": labels_all, "regions": regions, "hot_spots": spots, "offset": offset}
