"""Registration of the measured mesh onto the FEA mesh: unit detection, an automatic
initial alignment (centroids, principal axes, their sign flips and, for round parts,
turns about the symmetry axis) and VTK's ICP (its loop and landmark transform, on the
closest points of :mod:`.nearest`), keeping the start with the smallest residual.

The result maps measured (scan) coordinates into the FEA file's frame and length
unit: ``x_fea = T @ [x_measured, 1]`` with ``T`` a 4x4 similarity (rotation, the unit
scale, translation).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk
from vtkmodules.vtkCommonCore import vtkPoints
from vtkmodules.vtkCommonDataModel import vtkIterativeClosestPointTransform
from vtkmodules.vtkCommonMath import vtkMatrix4x4
from vtkmodules.vtkCommonTransforms import vtkLandmarkTransform

from ..camera import axis_angle_matrix
from ..errors import ComparisonError
from ..vtkglue.arrays import cell_array, polydata
from .nearest import TriangleLocator

__all__ = ["RegistrationResult", "register_meshes", "detect_unit_scale", "closest_point_distances", "RegistrationWarning"]


class RegistrationWarning(UserWarning):
    """The registration is ambiguous (a round part's turn) or its residual is large."""


@dataclass
class RegistrationResult:
    transform: np.ndarray  # 4x4, measured -> FEA
    rms: float  # RMS closest-point distance after ICP, FEA units
    scale: float  # unit scale measured -> FEA (1, 1000, 0.001, ...)
    starts: int  # initial alignments tried
    round_part: bool  # two principal moments nearly equal: the turn about the axis is not fixed by geometry
    axis: np.ndarray = field(default_factory=lambda: np.zeros(3))  # the part's symmetry axis in the FEA frame
    axis_point: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def to_dict(self):
        return {
            "transform": self.transform.tolist(),
            "rms": self.rms,
            "unit_scale": self.scale,
            "starts": self.starts,
            "round_part": self.round_part,
            "axis": self.axis.tolist(),
            "axis_point": self.axis_point.tolist(),
            "rms_all_points": getattr(self, "rms_all", self.rms),
            "inlier_fraction": getattr(self, "inlier_fraction", 1.0),
            "ambiguity": getattr(self, "ambiguity", None),
        }


AMBIGUOUS_RMS_RATIO = 1.25  # another orientation fitting within this factor of the best one's residual
AMBIGUOUS_ANGLE_DEG = 30.0


def _ambiguity(tried, best, axis):
    """Another orientation (more than 30° from the best, not a turn about a round part's
    axis: an upside-down or flipped fit) whose residual is within 25 % of the best's:
    ``{"rms", "best_rms", "angle_deg"}``, else ``None``."""
    rms0, T0 = best
    R0 = T0[:3, :3] / np.cbrt(max(abs(np.linalg.det(T0[:3, :3])), 1e-300))
    found = None
    for rms, T in tried:
        R = T[:3, :3] / np.cbrt(max(abs(np.linalg.det(T[:3, :3])), 1e-300))
        rel = R @ R0.T
        if axis is not None:
            # a turn about the round part's axis is no other orientation: compare where the axis goes
            angle = float(np.degrees(np.arccos(np.clip((rel @ axis) @ axis, -1.0, 1.0))))
        else:
            angle = float(np.degrees(np.arccos(np.clip((np.trace(rel) - 1.0) / 2.0, -1.0, 1.0))))
        if angle > AMBIGUOUS_ANGLE_DEG and rms <= AMBIGUOUS_RMS_RATIO * max(rms0, 1e-12) and (found is None or rms < found["rms"]):
            found = {"rms": rms, "best_rms": rms0, "angle_deg": angle}
    return found


def detect_unit_scale(source_points, target_points):
    """The power of ten (1e-3 .. 1e3) that brings the source's size to the target's, when
    their sizes differ by more than a factor 3 (e.g. a scan in mm, an FEA in m)."""
    s = np.linalg.norm(np.ptp(source_points, axis=0))
    t = np.linalg.norm(np.ptp(target_points, axis=0))
    if not (s > 0 and t > 0):
        msg = "cannot register an empty or degenerate mesh"
        raise ComparisonError(msg)
    ratio = t / s
    if 1 / 3 <= ratio <= 3:
        return 1.0
    exponent = round(np.log10(ratio))
    if exponent == 0 or abs(exponent) > 3:
        return 1.0
    return float(10.0**exponent)


def _principal_axes(points):
    centre = points.mean(axis=0)
    cov = np.cov((points - centre).T)
    values, vectors = np.linalg.eigh(cov)
    order = np.argsort(values)[::-1]
    vectors = vectors[:, order]
    if np.linalg.det(vectors) < 0:
        vectors[:, 2] *= -1
    return centre, values[order], vectors


def _polydata(points, triangles=None):
    if triangles is None:
        poly = polydata(points)

        poly.SetVerts(cell_array(np.arange(len(points))[:, None]))
        return poly
    return polydata(points, triangles)


def closest_point_distances(points, target_points, target_triangles, *, locator=None, within=None):
    """Distances (N,), closest points (N, 3) and cell ids (N,) from points to a triangle mesh
    (:class:`~.nearest.TriangleLocator`; ``locator``: one already built for the mesh).

    ``within``: only a closest point at most this far is looked for (a point with none so
    near has distance ``inf``, closest point NaN and cell id -1)."""
    if locator is None:
        locator = TriangleLocator(target_points, target_triangles)
    return locator.query(points, within=within)


ICP_LANDMARKS = 1000
ICP_MEAN_DISTANCE = 1e-7


def _icp(source_points, locator, initial, iterations):
    """VTK's rigid ICP (vtkIterativeClosestPointTransform: the landmarks every
    ``len // 1000``-th point, the mean distance in RMS mode, stopping below 1e-7 or after
    ``iterations``) from ``initial`` onto the mesh of ``locator`` (a
    :class:`~.nearest.TriangleLocator`). With the compiled kernels the closest points come from the
    locator in one call a step and VTK's vtkLandmarkTransform fits each step (VTK 9.2's
    ICP takes 4-5x the time, in its cell locator); else VTK's ICP itself."""
    moved = source_points @ initial[:3, :3].T + initial[:3, 3]
    if locator.compiled:
        return _icp_steps(moved, locator, iterations) @ initial
    icp = vtkIterativeClosestPointTransform()
    icp.SetSource(_polydata(moved))
    icp.SetTarget(_polydata(locator.points, locator.triangles))
    icp.GetLandmarkTransform().SetModeToRigidBody()
    icp.SetMaximumNumberOfIterations(int(iterations))
    icp.SetMaximumNumberOfLandmarks(min(len(moved), ICP_LANDMARKS))
    icp.StartByMatchingCentroidsOff()
    icp.CheckMeanDistanceOn()
    icp.SetMeanDistanceModeToRMS()
    icp.SetMaximumMeanDistance(ICP_MEAN_DISTANCE)
    icp.Modified()
    icp.Update()
    m = vtkMatrix4x4()
    icp.GetMatrix(m)
    return _matrix(m) @ initial


def _matrix(m):
    return np.array([[m.GetElement(i, j) for j in range(4)] for i in range(4)])


def _icp_steps(source, locator, iterations):
    """vtkIterativeClosestPointTransform's loop (its InternalUpdate: the landmarks, each
    step's closest points and landmark transform, the accumulated matrix, the RMS of the
    landmarks' moves as the stop; its landmarks and closest points kept in float, as its
    vtkPoints keep them) with the closest points of ``locator``."""
    step = len(source) // ICP_LANDMARKS if len(source) > ICP_LANDMARKS else 1
    n = len(source) // step  # (VTK's count: up to twice the maximum, every step-th point)
    a = np.ascontiguousarray(source[: n * step : step], dtype=np.float32)
    landmark = vtkLandmarkTransform()
    landmark.SetModeToRigidBody()
    src, dst = vtkPoints(), vtkPoints()
    accumulated = np.eye(4)
    done = 0
    while True:
        _, closest, _ = locator.query(a)
        src.SetData(numpy_to_vtk(a, deep=True))
        dst.SetData(numpy_to_vtk(np.ascontiguousarray(closest, dtype=np.float32), deep=True))
        landmark.SetSourceLandmarks(src)
        landmark.SetTargetLandmarks(dst)
        landmark.Modified()
        landmark.Update()
        L = _matrix(landmark.GetMatrix())
        accumulated = L @ accumulated
        done += 1
        if done >= iterations:
            break
        a64 = a.astype(np.float64)
        b = a64 @ L[:3, :3].T + L[:3, 3]
        mean = float(np.sqrt(np.sum((b - a64) ** 2) / n))
        a = b.astype(np.float32)
        if mean <= ICP_MEAN_DISTANCE:
            break
    return accumulated


def register_meshes(
    source_points,
    target_points,
    target_triangles,
    *,
    initial=None,
    scale=None,
    round_steps=12,
    iterations=60,
    max_points=4000,
    seed=0,
    trim_rounds=3,
    trim_factor=2.5,
    lock_axial=False,
    keep_starts=4,
):
    """Register measured points onto the FEA surface.

    Parameters
    ----------
    source_points : (N, 3) measured vertices (use the observed ones: a visual hull's
        unobserved parts have no FEA counterpart).
    target_points, target_triangles : the FEA surface (M, 3), (K, 3).
    initial : optional 4x4 measured -> FEA start (then only ICP refines it).
    scale : unit scale measured -> FEA; detected when None.
    round_steps : turns about the symmetry axis tried for round parts.
    keep_starts : how many of the initial alignments (ranked by their starting residual)
        ICP refines.
    trim_rounds, trim_factor : rounds of trimmed ICP that drop points farther than
        ``trim_factor`` x the median distance (``rms`` is over the kept points).
    lock_axial : keep the ``initial`` position along a round part's axis (a part resting
        on the turntable: its height is known, while silhouettes of a cylindrical wall
        do not fix it).

    Returns
    -------
    :class:`RegistrationResult`. Warns :class:`RegistrationWarning` for a round part
    with no ``initial`` (its turn about the axis is not fixed by its shape).
    """

    src = np.asarray(source_points, dtype=float)
    tgt = np.asarray(target_points, dtype=float)
    if len(src) < 10 or len(tgt) < 3:
        msg = f"registration needs at least 10 source points and a target mesh; got {len(src)} and {len(tgt)}"
        raise ComparisonError(msg)
    rng = np.random.default_rng(seed)
    if len(src) > max_points:
        src = src[rng.choice(len(src), max_points, replace=False)]
    if scale is None:
        # also with a start: a placement recorded in the scan's unit says nothing of the FEA's
        scale = detect_unit_scale(src, tgt)
    locator = TriangleLocator(tgt, target_triangles)
    tc, tvals, tvecs = _principal_axes(tgt)
    # a round part: two of three principal moments (nearly) equal; the odd one is its axis
    rel = np.abs(np.diff(tvals)) / max(tvals.max(), 1e-300)
    round_part = bool(min(rel) < 0.05)
    axis_index = 2 if rel[0] <= rel[1] else 0
    axis = tvecs[:, axis_index].copy()
    if axis[np.argmax(np.abs(axis))] < 0:  # a fixed sign: angles about it must not depend on LAPACK
        axis = -axis
    S = np.eye(4)
    S[:3, :3] *= scale
    starts = []
    group = []  # which flip each start comes from: every flip is refined (an upside-down fit must be seen to be ruled out)
    if initial is not None:
        starts.append(S @ np.asarray(initial, dtype=float))
        group.append(0)
    else:
        sc, _, svecs = _principal_axes(src * scale)
        flips = [np.diag(d) for d in ([1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1])]
        if round_part:  # in-plane flips of a round part are turns about its axis
            flips = [flips[0], flips[3]] if axis_index == 0 else [flips[0], flips[2]]
        turns = [np.deg2rad(360.0 * k / round_steps) for k in range(round_steps)] if round_part else [0.0]
        for g, F in enumerate(flips):
            for a in turns:
                group.append(g)
                R = axis_angle_matrix(axis, a) @ tvecs @ F @ svecs.T
                T = np.eye(4)
                T[:3, :3] = R
                T[:3, 3] = tc - R @ sc
                starts.append(T @ S)
    if len(starts) > keep_starts:
        # rank the starts by the residual they begin with; ICP refines the best few
        probe = src[rng.choice(len(src), min(300, len(src)), replace=False)]
        scores = []
        for T0 in starts:
            d, _, _ = closest_point_distances(probe @ T0[:3, :3].T + T0[:3, 3], None, None, locator=locator)
            scores.append(float(np.mean(d**2)))
        groups = sorted(set(group))
        per_group = max(1, keep_starts // len(groups))
        order = [i for g in groups for i in sorted((i for i in range(len(starts)) if group[i] == g), key=lambda i: scores[i])[:per_group]]
        candidates = [starts[i] for i in order]
    else:
        candidates = starts
    best = None
    tried = []
    for T0 in candidates:
        T = _icp(src, locator, T0, iterations)
        moved = src @ T[:3, :3].T + T[:3, 3]
        d, _, _ = closest_point_distances(moved[:: max(1, len(moved) // 1000)], None, None, locator=locator)
        rms = float(np.sqrt(np.mean(d**2)))
        tried.append((rms, T))
        if best is None or rms < best[0]:
            best = (rms, T)
    ambiguity = _ambiguity(tried, best, axis if round_part else None)
    # trimmed refinement: points far from the target (a visual hull's fill of concavities,
    # parts the FEA does not model) are dropped and ICP runs again on the rest
    T = best[1]
    inliers = np.ones(len(src), dtype=bool)
    for _ in range(trim_rounds):
        moved = src @ T[:3, :3].T + T[:3, 3]
        d, _, _ = closest_point_distances(moved, None, None, locator=locator)
        limit = max(trim_factor * float(np.median(d)), 1e-12)
        inliers = d <= limit
        if inliers.sum() < 10:
            break
        T = _icp(src[inliers], locator, T, iterations)
    if lock_axial and initial is not None and round_part:
        # undo the correction's shift along the axis, measured at the axis point
        C = T @ np.linalg.inv(starts[0])
        shift = C[:3, :3] @ tc + C[:3, 3] - tc
        L = np.eye(4)
        L[:3, 3] = -axis * float(shift @ axis)
        T = L @ T
    moved = src @ T[:3, :3].T + T[:3, 3]
    d, _, _ = closest_point_distances(moved, None, None, locator=locator)
    limit = max(trim_factor * float(np.median(d)), 1e-12)
    inliers = d <= limit
    rms = float(np.sqrt(np.mean(d[inliers] ** 2)))
    rms_all = float(np.sqrt(np.mean(d**2)))
    if round_part and initial is None:
        warnings.warn(
            "the part is round: its turn about the symmetry axis is not fixed by its shape; "
            "give the part's placement (an initial transform) for angles that mean something",
            RegistrationWarning,
            stacklevel=2,
        )
    result = RegistrationResult(T, rms, float(scale), len(starts), round_part, axis, tc)
    result.ambiguity = ambiguity
    result.rms_all = rms_all
    result.inlier_fraction = float(inliers.mean())
    return result
