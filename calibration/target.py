"""Calibration targets: what a target is (:class:`TargetSpec`, parsed from ``KIND:COLSxROWS:SIZE_MM``),
its points in its own frame (a 3-D box's faces included), and what a detector returns
(:class:`Detection`). The bottom of the calibration chain: it imports no other module of it.

The box frame has its origin at the shared corner; face 0 lies in z = 0 (its pattern
along x, then y), face 1 in x = 0 (along y, then z), face 2 in y = 0 (along z, then
x). On each face the pattern starts ``margin`` mm inside the two edges through the
corner: a chessboard's outer squares begin there (its first inner corner one square
further in), a net's first crossing is there.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from ..errors import CalibrationError

__all__ = ["KINDS", "BOX_KINDS", "TargetSpec", "Detection", "parse_target", "face_frames", "box_points"]


KINDS = ("chessboard", "circles", "acircles", "net", "box", "netbox")


BOX_KINDS = ("box", "netbox")


@dataclass(frozen=True)
class TargetSpec:
    """A calibration target.

    ``kind``: ``chessboard`` (``cols`` x ``rows`` inner corners, ``size`` = square side),
    ``circles`` / ``acircles`` (dots, ``size`` = spacing), ``net`` (the thesis' heated net:
    thin wires whose ``cols`` x ``rows`` crossings are the points, ``size`` = pitch), or a
    3-D box whose two or three faces (``faces``) each carry a chessboard (``box``) or a
    net (``netbox``) of that layout, the pattern ``margin`` mm (default one square or
    pitch) inside the edges it shares with the other faces. ``dot_diameter`` (mm) of a
    circle grid lets the calibration correct the dots' centroids for perspective and
    distortion (a circle's image is not centred on the image of its centre).
    """

    kind: str
    cols: int
    rows: int
    size: float
    faces: int = 3
    margin: float | None = None
    dot_diameter: float | None = None  # mm, circle grids: corrects the dots' centroids for perspective

    def __post_init__(self):
        if self.margin is None:
            object.__setattr__(self, "margin", float(self.size))

    @property
    def is_box(self):
        return self.kind in BOX_KINDS

    @property
    def face_kind(self):
        """The pattern of one face (of a box) or of the board."""
        return {"box": "chessboard", "netbox": "net"}.get(self.kind, self.kind)

    def planar(self):
        """The spec of one face's pattern (the board itself for a planar target)."""
        return TargetSpec(self.face_kind, self.cols, self.rows, self.size) if self.is_box else self

    def object_points(self):
        """(N, 3) target coordinates (mm) in OpenCV's order: z = 0 for a planar target; for a
        box the points of face 0, then 1, then 2 (see :func:`~.box_target.face_frames`)."""
        if self.is_box:
            return np.vstack(box_points(self))
        if self.kind == "acircles":
            pts = [((2 * j + i % 2) * self.size, i * self.size, 0.0) for i in range(self.rows) for j in range(self.cols)]
        else:
            pts = [(j * self.size, i * self.size, 0.0) for i in range(self.rows) for j in range(self.cols)]
        return np.array(pts, dtype=np.float64)


def parse_target(text):
    """``KIND:COLSxROWS:SIZE_MM`` (a box: ``box:COLSxROWS:SIZE_MM[:FACES]``) to a
    :class:`TargetSpec`."""
    m = re.fullmatch(r"\s*(\w+)\s*:\s*(\d+)\s*[xX]\s*(\d+)\s*:\s*([0-9.]+)\s*(?::\s*(\d+)\s*)?", str(text))
    if not m:
        msg = f"target {text!r} does not parse: use KIND:COLSxROWS:SIZE_MM, e.g. chessboard:9x6:25 (a box: box:7x5:20:3)"
        raise CalibrationError(msg)
    kind, cols, rows = m.group(1).lower(), int(m.group(2)), int(m.group(3))
    try:
        size = float(m.group(4))
    except ValueError:
        size = float("nan")
    if kind not in KINDS:
        msg = f"target kind {kind!r} is not supported; use one of {KINDS}"
        raise CalibrationError(msg)
    if cols < 2 or rows < 2 or not size > 0:
        msg = f"target {text!r}: needs at least 2x2 points and a positive size"
        raise CalibrationError(msg)
    faces = m.group(5)
    if faces is not None and kind not in BOX_KINDS:
        msg = f"target {text!r}: only a box ({', '.join(BOX_KINDS)}) takes a number of faces"
        raise CalibrationError(msg)
    faces = int(faces) if faces is not None else 3
    if faces not in (2, 3):
        msg = f"target {text!r}: a box shows 2 or 3 faces, not {faces}"
        raise CalibrationError(msg)
    return TargetSpec(kind, cols, rows, size, faces)


@dataclass
class Detection:
    image_points: np.ndarray  # (N, 2) px
    object_points: np.ndarray  # (N, 3) mm, board frame
    inverted: bool = False
    extra: dict = field(default_factory=dict)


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
