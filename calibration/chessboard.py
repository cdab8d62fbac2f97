"""Chessboards: OpenCV's sector-based detector (exhaustive, accurate) on the
pre-processed frame, else the classic detector with ``cornerSubPix``; a board partly out
of view as the largest grid of corners in view; corners refined by the blurred-corner
model."""
from __future__ import annotations

import cv2
import numpy as np

from .preprocess import preprocess
from .subpixel import refine_corners
from .target import Detection, TargetSpec

__all__ = ["detect_chessboard"]


def detect_chessboard(image, spec, *, refine=True, partial=False):
    """Find a chessboard of ``spec.cols`` x ``spec.rows`` inner corners in one image;
    ``None`` when it is not found.

    OpenCV's sector-based detector on the pre-processed image, else the classic detector
    with ``cornerSubPix``; with ``partial``, a board partly out of view (or hidden) is
    taken as the largest grid of at least 3x3 corners that the sector-based detector
    finds, numbered from its own first corner (enough for the intrinsics, not for a
    turntable). A chessboard's polarity does not matter: one pass is enough.
    """
    shape = (spec.cols, spec.rows)
    img = preprocess(image)
    ok = False
    # the sector-based detector's image normalisation sometimes hides a small,
    # oblique board (a box face): without it next
    for flags in (cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY | cv2.CALIB_CB_NORMALIZE_IMAGE, cv2.CALIB_CB_EXHAUSTIVE):
        ok, corners = cv2.findChessboardCornersSB(img, shape, flags=flags)
        if ok:
            break
    if not ok:
        ok, corners = cv2.findChessboardCorners(img, shape, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if ok and refine:
            corners = cv2.cornerSubPix(img, corners, (5, 5), (-1, -1), (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-4))
    if ok:
        pts = _orient(img, corners.reshape(-1, 2).astype(np.float64), spec)
        if refine:
            pts = refine_corners(image, pts, spec)
        return Detection(pts, spec.object_points(), False)
    if partial:
        return _partial_chessboard(image, img, spec, refine)
    return None


def _partial_chessboard(image, img, spec, refine, min_side=3):
    """The largest grid of the board's corners in view (``None`` below ``min_side`` x
    ``min_side``): OpenCV's sector-based detector allowed to find more than the smallest
    pattern asked for; its meta data give the grid found."""

    best = None
    for shape in ((min_side + 1, min_side), (min_side, min_side + 1)):
        try:
            ok, corners, meta = cv2.findChessboardCornersSBWithMeta(img, shape, flags=cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_LARGER)
        except cv2.error:
            continue
        if not ok or corners is None or meta is None:
            continue
        rows, cols = meta.shape[:2]
        if rows * cols != len(corners) or min(rows, cols) < min_side or max(rows, cols) > max(spec.cols, spec.rows) or min(rows, cols) > min(spec.cols, spec.rows):
            continue
        if best is None or rows * cols > best[0] * best[1]:
            best = (rows, cols, corners.reshape(-1, 2).astype(np.float64))
    if best is None:
        return None
    rows, cols, pts = best
    sub = TargetSpec("chessboard", cols, rows, spec.size)
    if refine:
        pts = refine_corners(image, pts, sub)
    return Detection(pts, sub.object_points(), False, {"partial": [cols, rows]})


def _orient(img, pts, spec):
    """Give every image the same board labelling. OpenCV may number a chessboard's corners
    from either end; when the board is not symmetric under a half turn (cols + rows odd,
    so the squares beyond the first and the last corner differ in colour), the labelling
    whose first square (between corners 0, 1, cols and cols+1) is the darker one is kept."""

    if (spec.cols + spec.rows) % 2 == 0:
        return pts
    obj = spec.object_points()[:, :2]
    Hm, _ = cv2.findHomography(obj, pts)
    if Hm is None:
        return pts
    s = spec.size
    probes = np.array([[0.5 * s, 0.5 * s], [(spec.cols - 1.5) * s, (spec.rows - 1.5) * s]])
    q = cv2.perspectiveTransform(probes.reshape(-1, 1, 2), Hm).reshape(-1, 2)
    h, w = img.shape
    vals = []
    for u, v in q:
        iu, iv = int(round(u)), int(round(v))
        if not (1 <= iu < w - 1 and 1 <= iv < h - 1):
            return pts
        vals.append(float(img[iv - 1 : iv + 2, iu - 1 : iu + 2].mean()))
    return pts if vals[0] <= vals[1] else pts[::-1].copy()
