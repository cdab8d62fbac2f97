"""One entry for every target kind: :func:`detect_target` dispatches to the detector of
the spec's kind."""
from __future__ import annotations

from .box import detect_box
from .chessboard import detect_chessboard
from .circles import detect_circles
from .net import detect_net

__all__ = ["detect_target"]


def detect_target(image, spec, *, refine=True, partial=False):
    """Find the target in one image; ``None`` when it is not found.

    Chessboards: :func:`~.chessboard.detect_chessboard`; circle grids:
    :func:`~.circles.detect_circles`; nets: :func:`~.net.detect_net`; with ``partial`` a
    target partly out of view is taken as what is in view (enough for the intrinsics,
    not for a turntable). Boxes: :func:`~.box.detect_box` (the points of every face found).
    """
    if spec.is_box:
        return detect_box(image, spec, refine=refine)
    detector = {"chessboard": detect_chessboard, "circles": detect_circles, "acircles": detect_circles, "net": detect_net}[spec.kind]
    return detector(image, spec, refine=refine, partial=partial)
