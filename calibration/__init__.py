"""Calibration of infrared cameras with heated targets (the thesis' net-and-board box,
3.4 and 6.1) and of the turntable.

A chain of modules, each importing only those below it:

- :mod:`.target` — target specs (``KIND:COLSxROWS:SIZE_MM``) and :class:`Detection`;
- :mod:`.preprocess` — infrared frames made ready for detection;
- :mod:`.projective`, :mod:`.lattice` — homographies, lattice labelling, neighbour checks;
- :mod:`.subpixel` — the blurred-corner, dot-centroid and wire-crossing models;
- :mod:`.chessboard`, :mod:`.circles`, :mod:`.coded`, :mod:`.net`, :mod:`.box` — one
  detector per target kind;
- :mod:`.detect` — :func:`detect_target`, the dispatch by kind;
- :mod:`.intrinsics` — :func:`calibrate` (Zhang with rejection);
- :mod:`.turntable` — :func:`calibrate_turntable` (the axis and the ring's pose);
- :mod:`.report` — the calibration report figure.
"""
from ..errors import CalibrationError
from .detect import detect_target
from .intrinsics import calibrate
from .preprocess import preprocess
from .target import BOX_KINDS, KINDS, Detection, TargetSpec, parse_target
from .turntable import calibrate_turntable

__all__ = ["CalibrationError", "KINDS", "BOX_KINDS", "TargetSpec", "Detection", "parse_target", "preprocess", "detect_target",
           "calibrate", "calibrate_turntable"]
