"""The comparison core (arrays in, arrays and a summary out): :func:`compare_fields`
registers the measured mesh to the FEA surface, brings the measured temperature onto the
FEA's points (and the prediction onto the measured mesh), differences them (plain and
normalised), and diagnoses (regions, hot spots, symmetry).

Mapping: each target point takes the field at the closest point of the source surface
(:class:`~.nearest.TriangleLocator`; barycentric in its triangle); a point farther than
``max_distance`` from the source, or whose source triangle is not fully observed, has
no counterpart (``Valid`` = 0, NaN fields).
"""
from __future__ import annotations

import time

import numpy as np

from ..errors import ComparisonError
from ..geometry import interpolate_in_triangles
from ..heat import ShellHeat
from .consistency import reprojection_iou, view_consistency
from .cooling import COOLING_MIN_SPAN_S, CoolingFit, Observations, fit_cooling, fit_series, fused_residual
from .diagnosis import abnormal_regions, hot_spots, part_angle, symmetry_deviation
from .fusion import FusionOptions, FusionView, fuse_temperatures
from .registration import closest_point_distances, register_meshes

__all__ = ["map_field", "difference_fields", "field_statistics", "apply_transform", "compare_fields", "fuse_onto_reference", "vertex_normals", "verdict"]


def apply_transform(points, T):
    points = np.asarray(points, dtype=float)
    return points @ T[:3, :3].T + T[:3, 3]


def map_field(target_points, source_points, source_triangles, source_values, *, max_distance, distances=True):
    """Values (N,) of ``source_values`` (per source point) at the closest source-surface
    point of each target point; NaN where the distance exceeds ``max_distance`` or a
    vertex of the source triangle is NaN. Also returns the distances (N,); with
    ``distances=False`` only those up to ``max_distance`` are worked out (the others
    ``inf``; the values the same, found without the far search)."""
    values = np.asarray(source_values, dtype=float)
    dist, closest, cells = closest_point_distances(target_points, source_points, source_triangles, within=None if distances else max_distance)
    out = np.full(len(dist), np.nan)
    near = dist <= max_distance
    out[near] = interpolate_in_triangles(closest[near], source_points, np.asarray(source_triangles)[cells[near]], values)
    return out, dist


def average_ranks(x):
    """Ranks 1..n of ``x``, ties given the mean of their ranks (scipy.stats.rankdata's
    "average"; a few lines of numpy, so that a comparison does not load scipy.stats)."""
    x = np.asarray(x, dtype=float)
    order = np.argsort(x, kind="stable")
    xs = x[order]
    first = np.flatnonzero(np.r_[True, xs[1:] != xs[:-1]])  # where each run of equal values starts
    counts = np.diff(np.r_[first, len(x)])
    ranks = np.empty(len(x))
    ranks[order] = np.repeat(first + (counts + 1) / 2.0, counts)
    return ranks


def field_statistics(measured, predicted):
    """Statistics of two fields on the same points (NaN-aware): difference mean, std,
    RMS, Pearson and Spearman correlation, count."""

    measured = np.asarray(measured, dtype=float)
    predicted = np.asarray(predicted, dtype=float)
    ok = np.isfinite(measured) & np.isfinite(predicted)
    n = int(ok.sum())
    if n < 3:
        return {"valid_points": n}
    m, p = measured[ok], predicted[ok]
    d = m - p
    pearson = float(np.corrcoef(m, p)[0, 1]) if m.std() > 0 and p.std() > 0 else float("nan")
    spearman = float(np.corrcoef(average_ranks(m), average_ranks(p))[0, 1]) if m.std() > 0 and p.std() > 0 else float("nan")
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


def fuse_onto_reference(points, triangles, transform, views, *, min_cosine=0.25, **options):
    """Fuse thermal views onto a reference surface (FEA or CAD) given in its own frame;
    ``transform`` maps scan (world) coordinates into that frame. The surface is treated
    as a two-sided shell (grazing views below ``min_cosine`` dropped; other
    :class:`~.fusion.FusionOptions` as keywords). Returns ``(Temperature (N,), all fusion
    arrays)``."""
    inv = np.linalg.inv(transform)
    world = apply_transform(points, inv)
    normals = vertex_normals(world, triangles)
    thermal = [v for v in views if v.modality == "thermal"]
    if not thermal:
        msg = "fusion onto the reference needs thermal views"
        raise ComparisonError(msg)
    fviews = [FusionView(v.frame, v.camera, v.time, v.mask) for v in thermal]
    out = fuse_temperatures(world, triangles, normals, fviews, FusionOptions(min_cosine=min_cosine, two_sided=True), **options)
    return out["Temperature"], out


def vertex_normals(points, triangles):
    """Area-weighted unit vertex normals (N, 3) of a triangle mesh."""
    a, b, c = (points[triangles[:, k]] for k in range(3))
    fn = np.cross(b - a, c - a)
    n = np.zeros_like(points)
    for k in range(3):
        np.add.at(n, triangles[:, k], fn)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(norm > 0, norm, 1.0)


def compare_fields(m_pts, m_tris, m_temp, observed, f_pts, f_tris, predicted, *, tolerance=3.0, min_region_area=20.0, initial=None,
                   lock_axial=False, max_distance=None, remove_offset=True, hot_quantile=0.97, views=None, fusion_options=None, cooling=None):
    """The comparison on arrays: register the measured mesh to the FEA surface, bring the
    measured temperature onto the FEA's points, difference, diagnose.

    Parameters
    ----------
    m_pts (N, 3), m_tris (M, 3), m_temp (N,) °C, observed (N,) bool : the fused mesh (scan frame).
    f_pts (P, 3), f_tris (Q, 3), predicted (P,) °C : the FEA surface (its frame and unit).
    initial : 4x4 measured -> FEA start (``None``: automatic); ``lock_axial`` keeps the
        start's position along a round part's axis (a recorded placement).
    max_distance : farther than this (FEA units) a point has no counterpart; default
        2.5 x the measured mesh's median edge length.
    views : the scan's thermal views (:class:`~thermocarve.vtkglue.views.ViewData`): the
        frames are then fused directly onto the registered FEA surface.
    cooling : with ``views``, the comparison in time (:mod:`.cooling`): a dict with
        ``mode`` (``"auto"``: fitted when the views span a noticeable time and the cooling
        explains them better than one instant; ``"off"``; or a time constant in s, the
        delay still fitted), ``material`` (rho, c, conductivity), ``emissivity``,
        ``ambient`` (°C; the frames' background when ``None``), ``thickness`` (FEA
        units, per FEA point or one value; default 1 mm) and ``delay_s`` (given, or
        ``None`` to fit). ``predicted`` is then the field at the press opening, and the
        result's ``PredictedTemperature`` the field at the first shot.

    Returns
    -------
    dict: ``transform`` (4x4 measured -> FEA), ``registration`` (the
    :class:`~.registration.RegistrationResult`), ``fea`` (arrays on the FEA points:
    ``MeasuredTemperature``, ``TemperatureDifference``, ``NormalizedDifference``,
    ``Valid``, ``RegionId``, ``SymmetryDeviation``, ``DistanceToMeasured``,
    ``MappedTemperature`` and, with ``views``, the fusion's arrays), ``measured`` (the
    measured points in the FEA frame and ``PredictedTemperature`` on them), ``edge``
    (the measured mesh's median edge, FEA units) and ``summary`` (statistics, regions,
    hot spots, symmetry; JSON-able).
    """
    reg = register_meshes(m_pts[observed], f_pts, f_tris, initial=initial, lock_axial=lock_axial)
    T = reg.transform
    # the smallest region is given in the scan's unit (mm² by default); areas are the FEA's
    min_area_fea = min_region_area * reg.scale**2
    m_fea = apply_transform(m_pts, T)
    edge = float(np.median(np.linalg.norm(m_fea[m_tris[:, 0]] - m_fea[m_tris[:, 1]], axis=1)))
    if max_distance is None:
        max_distance = max(2.5 * edge, 1e-9)
    masked = np.where(observed, m_temp, np.nan)
    mapped, dist = map_field(f_pts, m_fea, m_tris, masked, max_distance=max_distance)
    method = "mapped from the fused mesh"
    fusion = None
    cooling_fit = None
    consistency = None
    if views:
        obs = Observations()
        measured_on_fea, fusion = fuse_onto_reference(f_pts, f_tris, T, views, observations=obs, **(fusion_options or {}))
        method = "fused onto the registered FEA surface"
        per_view = [predicted[nodes] for nodes in obs.nodes]
        if cooling is not None and cooling.get("mode", "auto") != "off":
            cooling_fit, reference, residual, in_time = _in_time(cooling, obs, f_pts, f_tris, predicted, reg.scale)
            if residual is not None:
                measured_on_fea = np.where(np.isfinite(measured_on_fea), reference + residual, np.nan)
                predicted = reference
                per_view = in_time
                method += ", each view against the prediction at its own time"
        thermal = [v for v in views if v.modality == "thermal"]
        ious = [reprojection_iou(m_pts, m_tris, v.camera, v.mask) if v.mask is not None else float("nan") for v in thermal]
        consistency = view_consistency(obs, per_view, len(f_pts), ids=[v.id for v in thermal], ious=ious)
    else:
        measured_on_fea = mapped
        if cooling is not None and cooling.get("from_mesh"):
            # a fused mesh brought to its reference time: the FEA run forward to the same
            # time (the time constant the fusion found, the delay fitted to the field)
            obs = Observations()
            seen = np.nonzero(np.isfinite(mapped))[0]
            obs.add(0.0, seen, mapped[seen], np.ones(len(seen)))
            cooling_fit, reference, _, _ = _in_time(cooling, obs, f_pts, f_tris, predicted, reg.scale, single=True)
            if reference is not None:
                predicted = reference
                method += ", against the FEA run forward to the mesh's reference time"
    predicted_on_measured, _ = map_field(m_fea, f_pts, f_tris, predicted, max_distance=max_distance, distances=False)
    diff, norm, valid = difference_fields(measured_on_fea, predicted)
    stats = field_statistics(measured_on_fea, predicted)
    regions, region_id, offset = abnormal_regions(
        f_pts, f_tris, diff, tolerance=tolerance, min_area=min_area_fea, remove_offset=remove_offset, axis_point=reg.axis_point, axis=reg.axis
    )
    spots = hot_spots(f_pts, f_tris, measured_on_fea, quantile=hot_quantile, min_area=min_area_fea, axis_point=reg.axis_point, axis=reg.axis)
    if reg.round_part:
        sym = symmetry_deviation(f_pts, measured_on_fea, mode="axial", axis_point=reg.axis_point, axis=reg.axis, bin_size=max(2.0 * edge, 1e-9))
    else:
        sym = np.full(len(f_pts), np.nan)
    symmetry = {}
    if np.isfinite(sym).any():
        k = int(np.nanargmax(sym))
        symmetry = {"max_deviation": float(sym[k]), "at": f_pts[k].tolist(), "angle_deg": float(part_angle(f_pts[k][None], reg.axis_point, reg.axis)[0]),
                    "rms_deviation": float(np.sqrt(np.nanmean(sym**2)))}
    fea = {"MeasuredTemperature": measured_on_fea, "TemperatureDifference": diff, "NormalizedDifference": norm, "Valid": valid,
           "RegionId": region_id, "SymmetryDeviation": sym, "DistanceToMeasured": dist, "MappedTemperature": mapped}
    if fusion is not None:
        fea.update({name: fusion[name] for name in ("ViewCount", "WeightSum", "MeanTime", "TemperatureStd")})
    summary = {
        "statistics": stats,
        "offset_removed": offset,
        "tolerance": tolerance,
        "min_region_area": min_region_area,
        "min_region_area_fea_units": float(min_area_fea),
        "max_distance": float(max_distance),
        "regions": regions,
        "hot_spots": spots,
        "symmetry": symmetry,
        "measured_on_fea": method,
        "cooling": None if cooling_fit is None else cooling_fit.to_dict(),
        "consistency": consistency,
    }
    return {"predicted": predicted, "transform": T, "registration": reg, "fea": fea, "measured": {"points": m_fea, "PredictedTemperature": predicted_on_measured},
            "edge": edge, "summary": summary}


AUTO_COOLING_GAIN = 0.8  # "auto" follows the cooling when it brings the residual below this fraction of one instant's


def _in_time(cooling, obs, f_pts, f_tris, predicted, scale, single=False):
    """The cooling fit of :func:`compare_fields`: ``(CoolingFit, predicted at the first
    shot or None, fused residual or None, per-view predictions or None)``. ``single``: one set of observations at the
    reference time (a compensated fused mesh), the time constant given."""
    mode = cooling.get("mode", "auto")
    series = cooling.get("series")
    if series is not None and not single:
        # a thermal FEA with its own time steps: those, interpolated; only the delay fitted
        t0 = time.perf_counter()
        fit, per_view, reference = fit_series(series[0], series[1], obs, ambient=cooling["ambient"], delay_s=cooling.get("delay_s"))
        fit.fit_s = time.perf_counter() - t0
        return fit, reference, fused_residual(obs, per_view, len(f_pts)), per_view
    if not single and obs.span() < COOLING_MIN_SPAN_S:
        return CoolingFit("off", f"off: the views span {obs.span():.3g} s, one instant"), None, None, None
    material = cooling["material"]
    thickness = cooling.get("thickness")
    thickness = 1.0 * scale if thickness is None else thickness
    heat = ShellHeat(f_pts, f_tris, thickness, rho=material.rho, c=material.c, conductivity=material.conductivity,
                     emissivity=cooling.get("emissivity", 0.95), length_scale=cooling.get("length_unit_m", 1e-3) / scale)
    tau = None if mode in ("auto", "fit") else float(mode)
    t0 = time.perf_counter()
    try:
        fit, per_view, reference = fit_cooling(heat, predicted, obs, ambient=cooling["ambient"], emissivity=heat.emissivity, tau_s=tau,
                                               delay_s=cooling.get("delay_s"), only_if_better=AUTO_COOLING_GAIN if mode == "auto" else None)
    except ComparisonError as exc:
        if not single:
            raise
        return CoolingFit("off", f"off: {exc}"), None, None, None
    fit.fit_s = time.perf_counter() - t0
    if single and fit.model != "off":
        # one time only: the time constant and the delay trade off against each other
        fit.source = "fitted to the fused mesh at its reference time (the time constant and the delay are not separately known)"
        fit.tau_s_std = fit.delay_s_std = float("nan")
    if fit.model == "off":
        return fit, None, None, None
    return fit, reference, fused_residual(obs, per_view, len(f_pts)), per_view


# when a comparison supports a verdict (docs/reliability.md)
MIN_COMPARED_FRACTION = 0.2  # of the FEA surface's points with both fields (the demo's single ring: 0.47)
MIN_COMPARED_POINTS = 50
MAX_RESIDUAL_FRACTION = 0.02  # registration RMS, of the FEA surface's bounding-box diagonal (the demo: 1.1 mm of 200 mm)
MIN_INLIER_FRACTION = 0.5
KELVIN_SUSPECTED_C = 200.0  # a freshly stamped part is tens of degrees above ambient, not hundreds


def verdict(summary, fea_points, predicted, transform):
    """Whether a comparison's findings can be trusted, and why not: ``{"given": bool,
    "reasons": [...]}``. Refused: too little compared, a registration residual too large
    for the part's size (or too few inliers), a transform that is not a finite rigid
    motion (a mirror, a shear, NaN) once the unit scale is taken out, an FEA field with
    few finite values, or temperatures that look like kelvin."""
    reasons = []
    stats, reg = summary.get("statistics", {}), summary.get("registration", {})
    fraction, points = stats.get("valid_fraction", 0.0), stats.get("valid_points", 0)
    if not (fraction >= MIN_COMPARED_FRACTION and points >= MIN_COMPARED_POINTS):
        reasons.append(f"only {100 * fraction:.1f} % of the FEA surface ({points} points) was compared; at least "
                       f"{100 * MIN_COMPARED_FRACTION:.0f} % and {MIN_COMPARED_POINTS} points are needed (add views or rings)")
    diag = float(np.linalg.norm(np.ptp(np.asarray(fea_points, dtype=float), axis=0))) if len(fea_points) else 0.0
    rms = reg.get("rms", float("nan"))
    if not (np.isfinite(rms) and rms <= MAX_RESIDUAL_FRACTION * diag):
        reasons.append(f"the registration residual ({rms:.3g}) exceeds {100 * MAX_RESIDUAL_FRACTION:.0f} % of the part's size ({diag:.3g}): "
                       "the measured part may not be this FEA's, or not placed as recorded")
    amb = reg.get("ambiguity")
    if amb and reg.get("initial") == "automatic":
        reasons.append(f"the registration is ambiguous: an orientation {amb['angle_deg']:.0f}° away (upside down or flipped) fits almost as well "
                       f"(residual {amb['rms']:.3g} against {amb['best_rms']:.3g}); give the part's placement or an initial transform")
    if reg.get("inlier_fraction", 1.0) < MIN_INLIER_FRACTION:
        reasons.append(f"only {100 * reg['inlier_fraction']:.0f} % of the measured points lie near the FEA surface after registration")
    T = np.asarray(transform, dtype=float)
    scale = reg.get("unit_scale", 1.0) or 1.0
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        reasons.append("the registration is not a finite 4x4 transform")
    else:
        R = T[:3, :3] / scale
        if np.abs(R.T @ R - np.eye(3)).max() > 1e-3 or np.linalg.det(R) < 0:
            reasons.append("the registration is not a rigid motion (a mirror, a shear or a wrong scale): the part may be mirrored or upside down")
    p = np.asarray(predicted, dtype=float)
    finite = np.isfinite(p)
    if finite.mean() < 0.5:
        reasons.append(f"the FEA's predicted temperature is finite at only {100 * finite.mean():.0f} % of its points")
    elif np.median(p[finite]) > KELVIN_SUSPECTED_C:
        reasons.append(f"the FEA's predicted temperature has a median of {np.median(p[finite]):.0f}: kelvin, not °C? "
                       "(give temperature_unit=K to the reader)")
    return {"given": not reasons, "reasons": reasons}
