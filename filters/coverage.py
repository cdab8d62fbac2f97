"""Coverage and camera placement (the thesis' future work): which points of a part's
surface the views see, and the rings of views to add until a target share is seen.

A point counts as seen by a view as the comparison's fusion onto the FEA surface has it
(:func:`~.comparison.fuse_onto_reference`): a two-sided shell, the view's depth buffer,
a cosine of at least 0.25, away from the image border and from depth steps. The planner
is greedy: of the candidate rings (elevations of the rig's camera about the turntable's
target point, the rig's number of views), it adds the one that raises the seen share
most, until the target is reached, no ring adds 0.5 %, or ``max_rings`` are added.
"""
from __future__ import annotations

import numpy as np

from ..camera import Ring, TurntableRig, look_at
from ..errors import InputError
from .comparison import vertex_normals
from .fusion import FusionOptions, FusionView, _visible_samples

__all__ = ["coverage", "ring_at_elevation", "plan_rings", "rig_of_scan", "COVERAGE_MIN_COSINE"]

COVERAGE_MIN_COSINE = 0.25  # as the comparison's fusion onto the FEA surface


def coverage(points, triangles, cameras, *, min_cosine=COVERAGE_MIN_COSINE):
    """Per point of a surface (world frame): ``ViewCount`` (views that see it),
    ``BestCosine`` (of the most frontal of them, 0 where unseen) and ``Footprint`` (the
    finest pixel's size there, world units; NaN where unseen)."""
    points = np.asarray(points, dtype=np.float64)
    triangles = np.asarray(triangles, dtype=np.int64)
    normals = vertex_normals(points, triangles)
    count = np.zeros(len(points), dtype=np.int32)
    best = np.zeros(len(points))
    footprint = np.full(len(points), np.inf)
    options = FusionOptions(min_cosine=min_cosine, two_sided=True, silhouette_margin=0.0)
    # blank frames: only which vertices each view accepts matters here (the fusion's own visibility)
    views = [FusionView(np.zeros((cam.height, cam.width), np.float32), cam) for cam in cameras]
    for _, view, idx, w, _ in _visible_samples(points, triangles, normals, views, options, 1):
        cam = view.camera
        count[idx] += 1
        best[idx] = np.maximum(best[idx], w)
        depth = (points[idx] - cam.center) @ cam.R[2]
        footprint[idx] = np.minimum(footprint[idx], depth / cam.K[0, 0])
    footprint[~np.isfinite(footprint)] = np.nan
    return {"ViewCount": count, "BestCosine": best, "Footprint": footprint}


def _ring_geometry(rig, ring):
    """The target point on the turntable axis the ring's camera looks at, its distance,
    the horizontal unit direction to the camera and the ring's elevation (degrees)."""
    a0 = np.asarray(rig.axis_point, float)
    d = np.asarray(rig.axis_direction, float)
    d = d / np.linalg.norm(d)
    R, t = np.asarray(ring.R, float), np.asarray(ring.t, float)
    C = -R.T @ t
    v = R[2]  # the viewing direction
    # the point a0 + s d of the axis nearest the camera's principal ray C + u v
    w0 = a0 - C
    b = float(v @ d)
    denom = 1.0 - b * b
    s = (b * float(v @ w0) - float(d @ w0)) / denom if denom > 1e-9 else -float(d @ w0)
    target = a0 + s * d
    off = C - target
    height = off @ d
    horizontal = off - height * d
    norm = np.linalg.norm(horizontal)
    if norm < 1e-9:
        msg = "the ring's camera is on the turntable's axis: no elevation to change"
        raise InputError(msg)
    return target, float(np.linalg.norm(off)), horizontal / norm, float(np.degrees(np.arctan2(height, norm))), d


def ring_at_elevation(rig, elevation_deg, *, like=0, name=None, n_views=None):
    """A ring of the rig's camera raised (or lowered) to ``elevation_deg`` about the
    turntable's target point of ring ``like``, at the same distance, looking at it, with
    that ring's views and step."""
    base = rig.rings[like]
    target, distance, horizontal, _, d = _ring_geometry(rig, base)
    e = np.deg2rad(elevation_deg)
    eye = target + distance * (np.cos(e) * horizontal + np.sin(e) * d)
    up = d if abs(np.cos(e)) > 1e-3 else horizontal
    R, t = look_at(eye, target, up=tuple(up))
    n = int(n_views or base.n_views)
    return Ring(name=name or f"elev{elevation_deg:+.0f}", R=R, t=t, n_views=n, step_deg=360.0 / n if n_views else base.step_deg)


def _cameras(rig, rings):
    probe = TurntableRig(K=rig.K, distortion=rig.distortion, width=rig.width, height=rig.height, axis_point=rig.axis_point,
                         axis_direction=rig.axis_direction, rings=list(rings))
    return [cam for _, _, cam in probe.cameras()]


def plan_rings(points, triangles, rig, *, target=0.95, elevations=range(-30, 90, 5), max_rings=3, min_gain=0.005, progress=None):
    """The greedy plan: ``{"base": share seen by the rig, "steps": [{"elevation_deg",
    "share"}], "rig": the rig with the rings added, "coverage": the final per-point
    arrays, "base_coverage"}``. ``target`` is a share in (0, 1]."""
    if not 0 < target <= 1:
        msg = f"the target coverage must be a share within (0, 1], got {target!r}"
        raise InputError(msg)
    if rig.width is None or rig.height is None:
        msg = "the rig needs its image size (width, height) to plan views"
        raise InputError(msg)
    seen_by = {}

    def seen(rings_key, rings):
        if rings_key not in seen_by:
            seen_by[rings_key] = coverage(points, triangles, _cameras(rig, rings))["ViewCount"] > 0
        return seen_by[rings_key]

    base_cov = coverage(points, triangles, _cameras(rig, rig.rings))
    current = base_cov["ViewCount"] > 0
    share = float(current.mean())
    candidates = {float(e): ring_at_elevation(rig, float(e)) for e in elevations}
    existing = [_ring_geometry(rig, r)[3] for r in rig.rings]
    candidates = {e: r for e, r in candidates.items() if min(abs(e - x) for x in existing) >= 2.5}
    rings = list(rig.rings)
    steps = []
    while share < target and len(steps) < max_rings and candidates:
        gains = {}
        for e, ring in candidates.items():
            gains[e] = float((current | seen(("ring", e), [ring])).mean())
            if progress is not None:
                progress(len(gains), len(candidates))
        e = max(gains, key=lambda k: (gains[k], -abs(k)))
        if gains[e] - share < min_gain:
            break
        rings.append(candidates.pop(e))
        current = current | seen(("ring", e), [rings[-1]])
        share = float(current.mean())
        steps.append({"elevation_deg": e, "share": share, "views": rings[-1].n_views})
    planned = TurntableRig(K=rig.K, distortion=rig.distortion, width=rig.width, height=rig.height, axis_point=rig.axis_point,
                           axis_direction=rig.axis_direction, rings=rings)
    final = coverage(points, triangles, _cameras(planned, rings)) if steps else base_cov
    return {"base": float((base_cov["ViewCount"] > 0).mean()), "steps": steps, "share": share, "target": target,
            "existing_elevations_deg": existing, "rig": planned, "coverage": final, "base_coverage": base_cov}


def rig_of_scan(scan):
    """The turntable rig a scan records (its ``rig``'s axis and rings, its first view's
    camera), or ``None`` when it records no rings."""
    rig = scan.rig or {}
    if not isinstance(rig, dict) or not rig.get("rings"):
        return None
    cam = scan.camera(scan.views[0])
    return TurntableRig.from_dict({"K": cam.K.tolist(), "distortion": cam.distortion.tolist(), "width": cam.width, "height": cam.height,
                                   "turntable_axis": rig.get("turntable_axis") or {}, "rings": rig["rings"]})
