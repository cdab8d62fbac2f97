"""The 2-D comparison run (shallow parts seen from above, thesis 2.1): one view of a scan
against the FEA rendered into the same camera; writes ``difference-2d.png`` (the
difference in the report's diverging colour map, regions circled) and
``summary-2d.json``."""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError
from ..filters.comparison import KELVIN_SUSPECTED_C
from ..filters.frame_comparison import compare_frame
from ..filters.strain_heat import predicted_temperature_of
from ..jsonio import write_json
from ..readers.fea import read_fea
from ..scan import load_scan
from ..vtkglue.arrays import outer_surface, polydata_arrays

__all__ = ["run_compare_2d", "transform_from_file"]


def transform_from_file(path, *, inverse=False):
    """A 4x4 from a JSON file: a bare matrix, ``{"transform": M}``, or a ``compare``
    ``summary.json`` (its ``registration.transform``); ``inverse`` inverts it."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        msg = f"{path}: not valid JSON: {exc}"
        raise InputError(msg) from exc
    if isinstance(data, dict):
        data = (data.get("registration") or data).get("transform", data)
    try:
        T = np.asarray(data, dtype=float)
    except (TypeError, ValueError) as exc:
        msg = f"{path}: the transform must be a 4x4 matrix of numbers"
        raise InputError(msg) from exc
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        msg = f"{path}: the transform must be a finite 4x4 matrix"
        raise InputError(msg)
    # a rigid motion, optionally scaled by a unit (mm to m): s R with R a rotation, last row 0 0 0 1
    scale = np.cbrt(np.linalg.det(T[:3, :3])) if np.linalg.det(T[:3, :3]) > 0 else 0.0
    if not (scale > 0 and np.abs((T[:3, :3] / scale).T @ (T[:3, :3] / scale) - np.eye(3)).max() < 1e-3 and np.allclose(T[3], [0, 0, 0, 1])):
        msg = f"{path}: the transform must be a rigid motion (a rotation, optionally scaled by a unit, and a translation; last row 0 0 0 1)"
        raise InputError(msg)
    return np.linalg.inv(T) if inverse else T


def _colour(difference, regions):
    """The difference (°C) as a BGR picture in matplotlib's coolwarm, symmetric about 0,
    grey where the part is not; regions circled and numbered."""
    from matplotlib import colormaps

    finite = np.isfinite(difference)
    m = float(np.nanmax(np.abs(difference))) if finite.any() else 1.0
    x = np.clip(0.5 + 0.5 * np.nan_to_num(difference) / max(m, 1e-9), 0.0, 1.0)
    rgb = (colormaps["coolwarm"](x)[..., :3] * 255.0).round().astype(np.uint8)
    img = np.ascontiguousarray(rgb[..., ::-1])
    img[~finite] = 128
    for r in regions:
        cu, cv = (int(round(c)) for c in r["centroid_px"])
        cv2.circle(img, (cu, cv), 12, (0, 0, 0), 1)
        cv2.putText(img, f"R{r['id'] + 1}", (cu + 14, cv), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
    return img


MIN_PIXELS_2D = 100  # the FEA must cover at least this many pixels of the frame
MIN_IOU_2D = 0.7  # and the part's silhouette this well


def verdict_2d(compared, silhouette, predicted):
    """Whether a 2-D comparison supports a verdict: enough pixels compared, the FEA
    projected onto the part's silhouette (a wrong placement or transform shows as a poor
    overlap), finite predictions in °C. ``{"given", "reasons", "iou"}``."""
    reasons = []
    n = int(np.count_nonzero(compared))
    if n < MIN_PIXELS_2D:
        reasons.append(f"only {n} pixels were compared; at least {MIN_PIXELS_2D} are needed (is the part in this view?)")
    iou = None
    if silhouette is not None and np.asarray(silhouette).any():
        sil = np.asarray(silhouette, dtype=bool)
        iou = float(np.count_nonzero(sil & compared) / max(np.count_nonzero(sil | compared), 1))
        if iou < MIN_IOU_2D:
            reasons.append(f"the FEA projected into the view covers the part's silhouette with IoU {iou:.2f} (below {MIN_IOU_2D}): "
                           "the placement or the transform may be wrong")
    p = np.asarray(predicted, dtype=float)
    finite = np.isfinite(p)
    if finite.mean() < 0.5:
        reasons.append(f"the FEA's predicted temperature is finite at only {100 * finite.mean():.0f} % of its points")
    elif np.median(p[finite]) > KELVIN_SUSPECTED_C:
        reasons.append(f"the FEA's predicted temperature has a median of {np.median(p[finite]):.0f}: kelvin, not °C?")
    return {"given": not reasons, "reasons": reasons, "iou": iou}


def run_compare_2d(scan_dir, fea_path, out_dir, *, view=None, transform=None, material="DC04", tolerance=3.0, min_pixels=20):
    """Compare one view (its id, default the first) with the FEA. ``transform`` is the
    4x4 FEA frame -> scan frame (default: the scan's recorded part placement). Returns
    the summary written to ``summary-2d.json``, with its ``verdict`` (:func:`verdict_2d`)."""
    if not (np.isfinite(tolerance) and tolerance > 0):
        msg = f"the tolerance must be a positive number of °C, got {tolerance}"
        raise InputError(msg)
    scan = load_scan(scan_dir)
    ids = [v.id for v in scan.views]
    chosen = scan.views[0] if view is None else next((v for v in scan.views if v.id == view), None)
    if chosen is None:
        msg = f"no view {view!r} in the scan; views are {ids[:10]}{' ...' if len(ids) > 10 else ''}"
        raise InputError(msg)
    if transform is None:
        placement = (scan.extra.get("part_placement") or {}).get("to_world")
        if placement is None:
            msg = "the scan records no part placement: give the transform (FEA frame -> scan frame, 4x4 JSON)"
            raise InputError(msg)
        transform = np.asarray(placement, dtype=float)
    surface = outer_surface(read_fea(fea_path))
    pts, tris = polydata_arrays(surface)
    pred, _ = predicted_temperature_of(surface, material=material, ambient=scan.environment.get("ambient", 22.0))
    result = compare_frame(scan.frame(chosen), scan.camera(chosen), pts, tris, pred, transform, tolerance=tolerance, min_pixels=min_pixels)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    d = result["difference"]
    cv2.imwrite(str(out / "difference-2d.png"), _colour(d, result["regions"]))
    finite = np.isfinite(d)
    summary = {"view": chosen.id, "regions": result["regions"], "hot_spots": result["hot_spots"], "offset_removed": result["offset"],
               "difference_range": [float(d[finite].min()), float(d[finite].max())] if finite.any() else None, "tolerance": tolerance,
               "fea_to_world": np.asarray(transform).tolist()}
    summary["verdict"] = verdict_2d(finite, scan.mask(chosen), pred)
    write_json(out / "summary-2d.json", summary)
    return summary
