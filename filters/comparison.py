"""Same-grid fields: the measured temperature on the FEA surface (and the prediction on
the measured mesh), their difference, a normalised difference and the statistics.

Mapping uses VTK's cell locator: each target point takes the field at the closest
point of the source surface (barycentric in its triangle); a point farther than
``max_distance`` from the source, or whose source triangle is not fully observed, has
no counterpart (``Valid`` = 0, NaN fields).
"""
from __future__ import annotations

import numpy as np

from ..geometry import interpolate_in_triangles
from .registration import closest_point_distances

__all__ = ["map_field", "difference_fields", "field_statistics", "apply_transform"]


def apply_transform(points, T):
    points = np.asarray(points, dtype=float)
    return points @ T[:3, :3].T + T[:3, 3]


def map_field(target_points, source_points, source_triangles, source_values, *, max_distance):
    """Values (N,) of ``source_values`` (per source point) at the closest source-surface
    point of each target point; NaN where the distance exceeds ``max_distance`` or a
    vertex of the source triangle is NaN. Also returns the distances (N,)."""
    values = np.asarray(source_values, dtype=float)
    dist, closest, cells = closest_point_distances(target_points, source_points, source_triangles)
    out = interpolate_in_triangles(closest, source_points, np.asarray(source_triangles)[cells], values)
    out[dist > max_distance] = np.nan
    return out, dist


def field_statistics(measured, predicted):
    """Statistics of two fields on the same points (NaN-aware): difference mean, std,
    RMS, Pearson and Spearman correlation, count."""
    from scipy.stats import spearmanr

    measured = np.asarray(measured, dtype=float)
    predicted = np.asarray(predicted, dtype=float)
    ok = np.isfinite(measured) & np.isfinite(predicted)
    n = int(ok.sum())
    if n < 3:
        return {"valid_points": n}
    m, p = measured[ok], predicted[ok]
    d = m - p
    pearson = float(np.corrcoef(m, p)[0, 1]) if m.std() > 0 and p.std() > 0 else float("nan")
    spearman = float(spearmanr(m, p).statistic) if m.std() > 0 and p.std() > 0 else float("nan")
    return {
        "valid_points": n,
        "valid_fraction": n / len(ok),
        "difference_mean": float(d.mean()),
        "difference_median": float(np.median(d)),
        "difference_std": float(d.std()),
        "difference_rms": float(np.sqrt(np.mean(d * d))),
        "difference_min": float(d.min()),
        "difference_max": float(d.max()),
        "pearson": pearson,
        "spearman": spearman,
        "measured_mean": float(m.mean()),
        "predicted_mean": float(p.mean()),
    }


def difference_fields(measured, predicted):
    """``TemperatureDifference`` (measured - predicted) and ``NormalizedDifference``
    (each field standardised over the points where both exist, then subtracted: blind
    to a global offset and scale, as cooling and ambient change the absolute level)."""
    measured = np.asarray(measured, dtype=float)
    predicted = np.asarray(predicted, dtype=float)
    ok = np.isfinite(measured) & np.isfinite(predicted)
    diff = measured - predicted
    norm = np.full(len(measured), np.nan)
    if ok.sum() >= 2:
        zm = (measured - measured[ok].mean()) / (measured[ok].std() or 1.0)
        zp = (predicted - predicted[ok].mean()) / (predicted[ok].std() or 1.0)
        norm[ok] = (zm - zp)[ok]
    diff[~ok] = np.nan
    return diff, norm, ok
