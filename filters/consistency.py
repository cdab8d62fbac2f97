"""View consistency (core, numpy; no VTK): every view against the consensus of the
others on the same surface points (thesis chapter 4, generalised).

For each view: its ``bias`` and ``scatter`` (a trimmed mean and the robust spread of its
samples minus the leave-one-out weighted mean of the other views at the same points,
after the prediction at its own time is taken out, so that the cooling does not count;
only at points where the other views agree with the prediction, so that a real defect,
which fades between the views' times, does not count either),
and the reconstruction's reprojection IoU on its silhouette. A view out of line with
the others is flagged with the reason: a bias (a reflection, a wrong emissivity), a
scatter (a moved part, a wrong pose) or a poor IoU (a wrong pose, a bad silhouette).
"""
from __future__ import annotations

import numpy as np

from .rasterise import rasterise

__all__ = ["view_consistency", "reprojection_iou", "MIN_FLAG_BIAS_C", "MIN_FLAG_SCATTER_C"]

MIN_FLAG_BIAS_C = 0.3  # a view's bias must also exceed this (°C) to be flagged
CONSENSUS_LIMIT_C = 0.5  # points where the other views' residual exceeds this are a feature of the part, not of one view
MIN_FLAG_SCATTER_C = 0.3
ROBUST_Z = 5.0


def reprojection_iou(points, triangles, camera, mask):
    """Intersection over union of the mesh rendered into the camera and the silhouette."""
    mask = np.asarray(mask, dtype=bool)
    H, W = mask.shape
    uv, z = camera.project(points, return_depth=True)
    zbuf, _ = rasterise(uv[:, 0], uv[:, 1], z, triangles, W, H)
    hull = np.isfinite(zbuf)
    union = np.count_nonzero(hull | mask)
    return float(np.count_nonzero(hull & mask) / union) if union else float("nan")


def _robust(values):
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    if v.size == 0:
        return float("nan"), float("nan")
    med = float(np.median(v))
    return med, float(1.4826 * np.median(np.abs(v - med)))


def view_consistency(obs, predicted, n, *, ids=None, ious=None):
    """Bias, scatter and IoU of every view against the others, and the flags.

    Parameters
    ----------
    obs : :class:`~.cooling.Observations` (node indices, values, weights per view).
    predicted : per view, the prediction at its samples (same shapes), or ``None`` (0).
    n : number of surface points.
    ids : view names; ious : per-view reprojection IoU (or ``None``).

    Returns a dict: ``views`` (id, time, samples, bias, scatter, iou, flagged, reasons)
    and ``flagged`` (the ids).
    """
    residuals = [v - (p if p is not None else 0.0) for v, p in zip(obs.values, predicted or [None] * len(obs.values))]
    num = np.zeros(n)
    den = np.zeros(n)
    for nodes, r, w in zip(obs.nodes, residuals, obs.weights):
        np.add.at(num, nodes, w * r)
        np.add.at(den, nodes, w)
    rows = []
    for i, (nodes, r, w) in enumerate(zip(obs.nodes, residuals, obs.weights)):
        others = den[nodes] - w
        ok = others > 1e-9
        consensus = np.full(len(nodes), np.nan)
        consensus[ok] = (num[nodes][ok] - w[ok] * r[ok]) / others[ok]
        # where the other views agree that the part departs from the prediction (a defect,
        # which fades between the views' times), the point says nothing of this view
        ok &= np.abs(np.nan_to_num(consensus, nan=np.inf)) <= CONSENSUS_LIMIT_C
        row = {"id": ids[i] if ids else str(i), "time_s": float(obs.times[i]), "samples": int(ok.sum()), "bias": float("nan"),
               "scatter": float("nan"), "iou": None if ious is None else float(ious[i])}
        if ok.sum() >= 20:
            d = r[ok] - consensus[ok]
            # the bias: a mean trimmed by a tenth each side (a reflection on part of the
            # view moves it, a few stray samples do not); the scatter: robust, about the median
            lo, hi = np.quantile(d, [0.1, 0.9])
            row["bias"] = float(np.mean(d[(d >= lo) & (d <= hi)]))
            med = np.median(d)
            row["scatter"] = float(1.4826 * np.median(np.abs(d - med)))
        rows.append(row)
    b_med, b_mad = _robust([r["bias"] for r in rows])
    s_med, s_mad = _robust([r["scatter"] for r in rows])
    i_med, i_mad = _robust([r["iou"] for r in rows if r["iou"] is not None])
    for row in rows:
        reasons = []
        b, s, iou = row["bias"], row["scatter"], row["iou"]
        if np.isfinite(b) and abs(b - b_med) > max(MIN_FLAG_BIAS_C, ROBUST_Z * b_mad):
            reasons.append(f"reads {b - b_med:+.2f} °C against the other views on the same points (a reflection or a wrong emissivity?)")
        if np.isfinite(s) and s - s_med > max(MIN_FLAG_SCATTER_C, ROBUST_Z * s_mad, s_med):
            reasons.append(f"scatters {s:.2f} °C against the other views (typical {s_med:.2f}): a moved part or a wrong pose?")
        if iou is not None and np.isfinite(iou) and np.isfinite(i_med) and i_med - iou > max(0.01, ROBUST_Z * i_mad):
            reasons.append(f"the reconstruction covers its silhouette with IoU {iou:.3f} (typical {i_med:.3f}): a wrong pose or a bad silhouette?")
        row["flagged"] = bool(reasons)
        row["reasons"] = reasons
    return {"views": rows, "flagged": [r["id"] for r in rows if r["flagged"]],
            "typical": {"bias": b_med, "scatter": s_med, "iou": i_med}}
