"""3-D box targets: a chessboard or a net on two or three faces of a box, meeting at one
corner of it. Their points are not coplanar, so one image calibrates the camera.

The box frame has its origin at the shared corner; face 0 lies in z = 0 (its pattern
along x, then y), face 1 in x = 0 (along y, then z), face 2 in y = 0 (along z, then
x). On each face the pattern starts ``margin`` mm inside the two edges through the
corner: a chessboard's outer squares begin there (its first inner corner one square
further in), a net's first crossing is there.
"""
from __future__ import annotations

import numpy as np

__all__ = ["face_frames", "box_points"]

_AXES = np.eye(3)
# (u axis, v axis, normal) of each face
_FACES = ((0, 1, 2), (1, 2, 0), (2, 0, 1))


def _pattern_offset(spec):
    """Distance from a face's edges to the pattern's first point (mm)."""
    return spec.margin + (spec.size if spec.face_kind == "chessboard" else 0.0)


def face_frames(spec):
    """For each face: (origin, u axis, v axis, normal, (u extent, v extent)) in mm."""
    span = spec.cols + 1 if spec.face_kind == "chessboard" else spec.cols - 1
    span_v = spec.rows + 1 if spec.face_kind == "chessboard" else spec.rows - 1
    extent = (2 * spec.margin + span * spec.size, 2 * spec.margin + span_v * spec.size)
    return [(np.zeros(3), _AXES[u], _AXES[v], _AXES[n], extent) for u, v, n in _FACES[: spec.faces]]


def box_points(spec):
    """A list of (cols*rows, 3) arrays: each face's points in OpenCV's order (along u first)."""
    off = _pattern_offset(spec)
    j, i = np.meshgrid(np.arange(spec.cols), np.arange(spec.rows))
    uu = off + j.ravel() * spec.size
    vv = off + i.ravel() * spec.size
    return [origin + uu[:, None] * eu + vv[:, None] * ev for origin, eu, ev, _, _ in face_frames(spec)]
