"""Diagnosis (core, no VTK): hot and cold spots, symmetry deviation and abnormal
regions on a triangle mesh (thesis 2.1, Fig. 2.2).

Regions are connected sets of vertices (edges of the triangles) where a condition
holds; each is described by its area (a third of each adjacent triangle's area per
vertex), peak and mean value, area-weighted centroid and angle around the part's axis.
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..errors import ComparisonError

__all__ = ["vertex_areas", "connected_regions", "describe_regions", "abnormal_regions", "hot_spots", "symmetry_deviation", "part_angle",
           "find_axis", "mirror_plane", "diagnose_surface"]


def vertex_areas(points, triangles):
    a, b, c = (points[triangles[:, k]] for k in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    out = np.zeros(len(points))
    for k in range(3):
        np.add.at(out, triangles[:, k], area / 3.0)
    return out


def connected_regions(selected, triangles):
    """Labels (N,) of the connected components of the selected vertices (-1 elsewhere)."""

    selected = np.asarray(selected, dtype=bool)
    n = len(selected)
    labels = np.full(n, -1, dtype=np.int64)
    if not selected.any():
        return labels
    e = np.vstack([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    keep = selected[e[:, 0]] & selected[e[:, 1]]
    e = e[keep]
    graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, comp = connected_components(graph, directed=False)
    idx = np.nonzero(selected)[0]
    _, relabel = np.unique(comp[idx], return_inverse=True)
    labels[idx] = relabel
    return labels


def part_angle(points, axis_point, axis):
    """Angle (degrees, 0..360) of points around the axis, measured from the FEA frame's
    x axis projected onto the plane normal to the axis (or y when x is the axis)."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    ref = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = ref - axis * (ref @ axis)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    q = np.asarray(points, dtype=float) - axis_point
    return np.degrees(np.arctan2(q @ e2, q @ e1)) % 360.0


def describe_regions(labels, values, points, areas, *, axis_point=None, axis=None, min_area=0.0, sign=1.0, kind=None):
    """A list of region dicts (``area``, ``peak``, ``mean``, ``centroid``, ``angle_deg``,
    ``n_points``, ``id``) for labels >= 0, largest |peak| first; smaller than
    ``min_area`` are dropped."""
    out = []
    for lab in range(labels.max() + 1 if labels.size and labels.max() >= 0 else 0):
        sel = labels == lab
        area = float(areas[sel].sum())
        if area < min_area:
            continue
        v = values[sel]
        w = areas[sel]
        centroid = (points[sel] * w[:, None]).sum(axis=0) / max(w.sum(), 1e-300)
        peak = float(v.max() if sign > 0 else v.min())
        region = {
            "label": int(lab),
            "n_points": int(sel.sum()),
            "area": area,
            "peak": peak,
            "mean": float(np.average(v, weights=w)) if w.sum() > 0 else float(v.mean()),
            "centroid": centroid.tolist(),
        }
        if axis is not None:
            region["angle_deg"] = float(part_angle(centroid[None], axis_point, axis)[0])
        if kind is not None:
            region["class"] = kind
        out.append(region)
    out.sort(key=lambda r: -abs(r["peak"]))
    return out


def abnormal_regions(points, triangles, difference, *, tolerance=3.0, min_area=20.0, remove_offset=True, axis_point=None, axis=None):
    """Regions where measured and predicted differ by more than ``tolerance`` (°C).

    ``difference`` is measured - predicted (NaN where undefined). With ``remove_offset``
    the median difference (a global level from cooling or ambient) is removed first.
    Returns ``(regions, region_id (N,) int, -1 outside any region, offset)``; each region
    has ``class`` "hotter" (more deformation or friction than designed) or "colder"
    (less), ``mean_difference`` and ``peak_difference``.
    """
    d = np.asarray(difference, dtype=float)
    ok = np.isfinite(d)
    offset = float(np.median(d[ok])) if remove_offset and ok.any() else 0.0
    dd = np.where(ok, d - offset, 0.0)
    areas = vertex_areas(points, triangles)
    region_id = np.full(len(d), -1, dtype=np.int64)
    regions = []
    for kind, sel, sign in (("hotter", ok & (dd > tolerance), 1.0), ("colder", ok & (dd < -tolerance), -1.0)):
        labels = connected_regions(sel, triangles)
        found = describe_regions(labels, dd, points, areas, axis_point=axis_point, axis=axis, min_area=min_area, sign=sign, kind=kind)
        for r in found:
            r["peak_difference"] = r.pop("peak")
            r["mean_difference"] = r.pop("mean")
            r["id"] = len(regions)
            region_id[labels == r.pop("label")] = r["id"]
            regions.append(r)
    return regions, region_id, offset


def hot_spots(points, triangles, values, *, threshold=None, quantile=0.97, min_area=20.0, cold=False, axis_point=None, axis=None):
    """Extreme-temperature regions: connected regions above ``threshold`` (default: the
    ``quantile`` of the observed values), or below it with ``cold``."""
    v = np.asarray(values, dtype=float)
    ok = np.isfinite(v)
    if not ok.any():
        return []
    if threshold is None:
        threshold = float(np.quantile(v[ok], 1.0 - quantile if cold else quantile))
    sel = ok & ((v < threshold) if cold else (v > threshold))
    labels = connected_regions(sel, triangles)
    areas = vertex_areas(points, triangles)
    found = describe_regions(labels, np.where(ok, v, 0.0), points, areas, axis_point=axis_point, axis=axis, min_area=min_area,
                             sign=-1.0 if cold else 1.0, kind="cold" if cold else "hot")
    for r in found:
        r.pop("label")
        r["threshold"] = threshold
    return found


def symmetry_deviation(points, values, *, mode="axial", axis_point=None, axis=None, plane_normal=None, bin_size=2.0):
    """Each point against its symmetric counterparts.

    ``axial``: the deviation from the median of all points at the same distance from the
    axis and height along it (bins of ``bin_size``); ``mirror``: the difference from the
    value at the nearest point of the mirror image across the plane through
    ``axis_point`` with ``plane_normal``. NaN where there is no counterpart.
    """
    v = np.asarray(values, dtype=float)
    p = np.asarray(points, dtype=float)
    out = np.full(len(v), np.nan)
    if mode == "axial":
        axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
        q = p - axis_point
        h = q @ axis
        r = np.linalg.norm(q - np.outer(h, axis), axis=1)
        keys = np.column_stack([np.round(r / bin_size), np.round(h / bin_size)]).astype(np.int64)
        ok = np.isfinite(v)
        _, inverse = np.unique(keys, axis=0, return_inverse=True)
        inverse = inverse.ravel()
        order = np.argsort(inverse, kind="stable")
        groups = np.split(order, np.flatnonzero(np.diff(inverse[order])) + 1)
        for g in groups:
            gv = g[ok[g]]
            if len(gv) >= 3:
                out[gv] = v[gv] - np.median(v[gv])
        return out
    if mode == "mirror":
        n = np.asarray(plane_normal, dtype=float) / np.linalg.norm(plane_normal)
        mirrored = p - 2.0 * np.outer((p - axis_point) @ n, n)
        ok = np.isfinite(v)
        tree = cKDTree(p[ok])
        dist, j = tree.query(mirrored)
        counterpart = v[ok][j]
        spacing = np.median(tree.query(p[ok], k=2)[0][:, 1])
        good = ok & (dist < 3 * spacing)
        out[good] = v[good] - counterpart[good]
        return out
    msg = f"mode must be 'axial' or 'mirror', got {mode!r}"
    raise ComparisonError(msg)


ROUND_PART_SPREAD = 0.05  # a part is round when its radius varies by less than this at each height


def find_axis(points, *, slices=30):
    """The part's symmetry axis from its shape: of the principal directions, the one
    about which the points' distance varies least at each height (circles fitted per
    slice), refined by a line through the slices' centres. Returns ``(axis_point (3,),
    axis (3,), spread)``: ``spread`` is the median over the slices of the radius' std
    over its mean (about 0 for a round part)."""
    p = np.asarray(points, dtype=float)
    centre = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - centre, full_matrices=False)

    def score(axis):
        axis = axis / np.linalg.norm(axis)
        ref = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        e1 = ref - axis * (ref @ axis)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(axis, e1)
        q = p - centre
        h, x, y = q @ axis, q @ e1, q @ e2
        edges = np.linspace(h.min(), h.max() + 1e-9, slices + 1)
        idx = np.digitize(h, edges) - 1
        centres, spreads, heights = [], [], []
        for k in range(slices):
            m = idx == k
            if m.sum() < 20:
                continue
            A = np.column_stack([2 * x[m], 2 * y[m], np.ones(m.sum())])
            sol, *_ = np.linalg.lstsq(A, x[m] ** 2 + y[m] ** 2, rcond=None)
            r = np.hypot(x[m] - sol[0], y[m] - sol[1])
            if r.mean() <= 0:
                continue
            height = 0.5 * (edges[k] + edges[k + 1])
            centres.append(centre + height * axis + sol[0] * e1 + sol[1] * e2)
            spreads.append(r.std() / r.mean())
            heights.append(height)
        if len(centres) < 3:
            return np.inf, centre, axis
        c = np.array(centres)
        # the line through the centres of the slices that are clean circles (the wall; not
        # the slices that cut a flange or a bottom at a slant)
        sp = np.array(spreads)
        clean = sp <= 2.0 * np.median(sp)
        if clean.sum() >= 3:
            c = c[clean]
        cm = c.mean(axis=0)
        _, _, v = np.linalg.svd(c - cm)
        direction = v[0] if np.ptp(np.array(heights)) > 0 else axis
        direction = direction if direction @ axis >= 0 else -direction
        # for a tilted guess the slices' centres lie along the true axis: follow them
        return float(np.median(spreads)), cm, direction

    best = min((score(v) for v in vt), key=lambda s: s[0])
    for _ in range(2):
        candidate = score(best[2])
        if candidate[0] < best[0]:
            best = candidate
        else:
            break
    spread, point, axis = best
    axis = axis / np.linalg.norm(axis)
    # the sign: up the frame's y (a turntable's axis in a ThermoCarve scan), else its z
    up = 1 if abs(axis[1]) >= abs(axis[2]) else 2
    if axis[up] < 0:
        axis = -axis
    return point, axis, spread


def mirror_plane(points, axis_point, axis, *, round_part):
    """A mirror plane's unit normal: for a round part, the principal direction normal to
    the axis; otherwise the principal direction whose mirror image of the points lies
    closest to the points."""
    p = np.asarray(points, dtype=float)
    c = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - c, full_matrices=False)
    if round_part:
        v = [d for d in vt if abs(d @ axis) < 0.9][0]
        n = v - axis * (v @ axis)
        return n / np.linalg.norm(n)
    tree = cKDTree(p)
    costs = []
    for n in vt:
        mirrored = p - 2.0 * np.outer((p - c) @ n, n)
        costs.append(float(np.median(tree.query(mirrored)[0])))
    return vt[int(np.argmin(costs))]


def diagnose_surface(points, triangles, temperature, *, tolerance=3.0, min_area=20.0, hot_quantile=0.97, bin_size=None):
    """Diagnosis without an FEA (the thesis' quickest use): hot spots, the symmetry axis
    found from the shape, the axial symmetry deviation (round parts) and the mirror
    symmetry deviation about the plane found, and abnormal regions where a point departs
    from the part's own symmetric expectation by more than ``tolerance`` °C.

    Returns ``(arrays, summary)``: arrays ``AxialDeviation``, ``MirrorDeviation``,
    ``RegionId`` (N,); summary ``axis`` (point, direction, spread, round), ``mirror``
    (plane normal, RMS deviation), ``regions``, ``hot_spots``, ``symmetry``.
    """
    p = np.asarray(points, dtype=float)
    tris = np.asarray(triangles, dtype=np.int64)
    t = np.asarray(temperature, dtype=float)
    if np.isfinite(t).sum() < 10:
        msg = "fewer than 10 points carry a temperature: nothing to diagnose"
        raise ComparisonError(msg)
    axis_point, axis, spread = find_axis(p)
    round_part = bool(spread < ROUND_PART_SPREAD)
    edge = float(np.median(np.linalg.norm(p[tris[:, 0]] - p[tris[:, 1]], axis=1))) if len(tris) else 1.0
    bin_size = bin_size or max(2.0 * edge, 1e-9)
    axial = symmetry_deviation(p, t, mode="axial", axis_point=axis_point, axis=axis, bin_size=bin_size) if round_part else np.full(len(p), np.nan)
    normal = mirror_plane(p, axis_point, axis, round_part=round_part)
    mirror = symmetry_deviation(p, t, mode="mirror", axis_point=axis_point if round_part else p.mean(axis=0), plane_normal=normal)
    expectation = axial if round_part else mirror
    regions, region_id, _ = abnormal_regions(p, tris, expectation, tolerance=tolerance, min_area=min_area, remove_offset=False,
                                             axis_point=axis_point, axis=axis)
    spots = hot_spots(p, tris, t, quantile=hot_quantile, min_area=min_area, axis_point=axis_point, axis=axis)
    symmetry = {}
    for name, dev in (("axial", axial), ("mirror", mirror)):
        if np.isfinite(dev).any():
            k = int(np.nanargmax(np.abs(dev)))
            symmetry[name] = {"max_deviation": float(dev[k]), "at": p[k].tolist(), "rms_deviation": float(np.sqrt(np.nanmean(dev**2))),
                              "angle_deg": float(part_angle(p[k][None], axis_point, axis)[0])}
    summary = {"axis": {"point": axis_point.tolist(), "direction": axis.tolist(), "radius_spread": spread, "round_part": round_part},
               "mirror": {"plane_normal": normal.tolist(), "plane_point": (axis_point if round_part else p.mean(axis=0)).tolist()},
               "expectation": "axial symmetry (each point against its ring)" if round_part else "mirror symmetry (each point against its mirror image)",
               "tolerance": tolerance, "min_region_area": min_area, "regions": regions, "hot_spots": spots, "symmetry": symmetry}
    return {"AxialDeviation": axial, "MirrorDeviation": mirror, "RegionId": region_id}, summary
