"""2-D mode for shallow parts (thesis 2.1, Fig. 2.2): one top-view frame against the FEA
projected into that camera, with the same hot-spot and abnormal-region analysis on the
image. Core, no VTK.

The FEA surface (in its own frame) is moved into the scan frame by ``fea_to_world``,
rasterised into the camera with a depth buffer, and its ``PredictedTemperature``
interpolated per pixel (perspective-correct barycentrics of the nearest triangle).
"""
from __future__ import annotations

import cv2
import numpy as np

from ..errors import ComparisonError
from .rasterise import rasterise

__all__ = ["render_attribute", "compare_frame"]


def render_attribute(camera, points, triangles, values):
    """Per-pixel depth (H, W) and interpolated ``values`` (H, W) of the nearest triangle;
    NaN (values) and inf (depth) where no triangle covers a pixel centre."""
    uv, z = camera.project(points, return_depth=True)
    return rasterise(uv[:, 0], uv[:, 1], z, triangles, camera.width, camera.height, values=values)


def _regions(mask, values, depth, camera, to_part, sign, min_pixels, kind):
    """Connected regions of ``mask`` (at least ``min_pixels``), each with its own pixels'
    label (``label``), and its centroid on the FEA surface: the mean of its pixels
    back-projected through the depth buffer (a ring- or C-shaped region's pixel centroid
    may lie off the region, and off the part)."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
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
            "label": k,
        }
        z = depth[vs, us]
        seen = np.isfinite(z)
        if seen.any():
            o, d = camera.backproject(np.column_stack([us[seen], vs[seen]]).astype(np.float64))
            # each ray's point at its pixel's camera depth
            s = z[seen] / (d @ camera.viewing_direction)
            world = (o + s[:, None] * d).mean(axis=0)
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

    frame = np.asarray(frame, dtype=float)
    if frame.shape != (camera.height, camera.width):
        msg = f"frame is {frame.shape[1]}x{frame.shape[0]} but the camera's image is {camera.width}x{camera.height}"
        raise ComparisonError(msg)
    T = np.asarray(fea_to_world, dtype=float)
    world = np.asarray(fea_points, dtype=float) @ T[:3, :3].T + T[:3, 3]
    depth, pred = render_attribute(camera, world, fea_triangles, predicted)
    covered = np.isfinite(pred)
    if erode > 0:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * erode + 1, 2 * erode + 1))
        covered &= cv2.erode(covered.astype(np.uint8), k).astype(bool)
    if covered.sum() < 10:
        msg = "the FEA surface does not appear in this camera's image (check the transform)"
        raise ComparisonError(msg)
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
            labels_all[labels == r.pop("label")] = r["id"]
            regions.append(r)
    threshold = float(np.quantile(frame[covered], hot_quantile))
    spots, _ = _regions(covered & (frame > threshold), frame, depth, camera, to_part, 1.0, min_pixels, "hot")
    for s in spots:
        s["threshold"] = threshold
        s.pop("label")
    return {"predicted": pred, "difference": diff, "region_labels": labels_all, "regions": regions, "hot_spots": spots, "offset": offset}
