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

__all__ = ["detect_chessboard", "contrast_normalised", "lattice_consistent", "MIN_PARTIAL_FRACTION", "MIN_PARTIAL_SIDE"]


MIN_PARTIAL_FRACTION = 0.25  # a partial board: at least this share of the board's corners...
MIN_PARTIAL_SIDE = 3  # ...and this many along each direction


def contrast_normalised(image, sigma):
    """A frame's local contrast made even: less the local mean, over the local standard
    deviation (Gaussian windows of ``sigma`` px, the deviation floored at its median so
    that flat background is not raised to noise), as 8 bits. A weak board in front of a
    warm body and a hand, under vignetting, then stands out like a printed one."""
    f = np.asarray(image, dtype=np.float64)
    if f.ndim == 3:
        f = f.mean(axis=2)
    if not np.isfinite(f).all():
        f = np.where(np.isfinite(f), f, np.nanmedian(f))
    d = f - cv2.GaussianBlur(f, (0, 0), sigma)
    sd = np.sqrt(cv2.GaussianBlur(d * d, (0, 0), sigma))
    z = d / np.maximum(sd, max(float(np.median(sd)), 1e-12))
    return np.clip(127.5 + 45.0 * z, 0, 255).astype(np.uint8)


def _candidates(image):
    """The frames the sector-based detector is tried on, in order of cost: the
    pre-processed frame, the contrast-normalised one at two scales, and the latter
    upsampled 2x (a small board's corners). ``(name, 8-bit image, scale)``."""
    yield "preprocessed", preprocess(image, reduced_blur=True), 1
    for sigma in (3.0, 6.0):
        yield f"contrast-normalised {sigma:g} px", contrast_normalised(image, sigma), 1
    up = cv2.resize(contrast_normalised(image, 3.0), None, fx=2, fy=2, interpolation=cv2.INTER_CUBIC)
    yield "contrast-normalised, upsampled 2x", up, 2


QUICK_MIN_SPACING = 8.0  # px at the reduced scale: a board's corners closer than this are left to the full frames


def _reduced(image):
    """The frame averaged over 2 x 2 pixels (float32): the quick pass's frame. A reduced
    pixel ``(i, j)`` is centred on the frame's ``(2 i + 0.5, 2 j + 0.5)``."""
    f = np.asarray(image, dtype=np.float32)
    if f.ndim == 3:
        f = f.mean(axis=2)
    if not np.isfinite(f).all():
        f = np.where(np.isfinite(f), f, np.nanmedian(f)).astype(np.float32)
    return cv2.resize(f, (f.shape[1] // 2, f.shape[0] // 2), interpolation=cv2.INTER_AREA)


def _quick_candidates(image):
    """The frames of the quick pass: the pre-processed frame and the contrast-normalised
    one (at 6 and 3 full-resolution px), all on the frame reduced by two (:func:`_reduced`),
    where the sector-based detector costs a quarter. ``(name, 8-bit image)``."""
    if min(np.shape(image)[:2]) < 64:
        return
    half = _reduced(image)
    yield "preprocessed, reduced 2x", preprocess(half, reduced_blur=True)
    for sigma in (3.0, 1.5):
        yield f"contrast-normalised {2 * sigma:g} px, reduced 2x", contrast_normalised(half, sigma)


def _quick_chessboard(image, spec):
    """The whole board by the quick pass, or ``None``: the sector-based detector without
    its exhaustive search and its upsampling (the corners are refined on the full frame
    afterwards) on :func:`_quick_candidates`; a grid found is kept when it is a
    consistent lattice with corners at least :data:`QUICK_MIN_SPACING` apart there. Its
    corners in full-resolution pixels, labelled by :func:`_orient`: ``(name, points)``."""
    for name, img in _quick_candidates(image):
        cv2.setRNGSeed(0)
        ok, corners = cv2.findChessboardCornersSB(img, (spec.cols, spec.rows), flags=0)
        if not ok:
            continue
        pts = corners.reshape(-1, 2).astype(np.float64)
        grid = pts.reshape(spec.rows, spec.cols, 2)
        near = min(np.linalg.norm(np.diff(grid, axis=1), axis=2).min(), np.linalg.norm(np.diff(grid, axis=0), axis=2).min())
        if near < QUICK_MIN_SPACING or not lattice_consistent(pts, spec.cols, spec.rows, max_homography=1.5)[0]:
            continue
        pts = _orient(img, pts, spec)
        return name, 2.0 * pts + 0.5
    return None


def _clean_lattice(pts, spec):
    """Whether refined corners are a board's lattice with no corner astray
    (:func:`lattice_consistent` with ``max_corner=3``: a corner under a hand that the quick
    pass's coarse start let the fit take elsewhere)."""
    return lattice_consistent(pts, spec.cols, spec.rows, max_corner=3.0)[0]


def lattice_consistent(pts, cols, rows, *, max_homography=0.75, max_second_difference=0.2, max_corner=None):
    """Whether ``pts`` (rows x cols corners, row by row) form a board's lattice: a
    homography of the square grid explains them (RMS within ``max_homography`` px or 4 %
    of the spacing: lens distortion bends a real board a little; with ``max_corner``, no
    corner farther from it than that many times this RMS bound), and every corner lies
    near the middle of its two neighbours along each direction (second differences within
    ``max_second_difference`` of the spacing). Returns ``(ok, homography RMS px)``."""
    g = np.asarray(pts, dtype=np.float64).reshape(rows, cols, 2)
    spacing = float(np.median(np.concatenate([np.linalg.norm(np.diff(g, axis=1), axis=2).ravel(), np.linalg.norm(np.diff(g, axis=0), axis=2).ravel()])))
    if not spacing > 1.0:
        return False, float("inf")
    grid = np.array([(j, i) for i in range(rows) for j in range(cols)], dtype=np.float64)
    Hm, _ = cv2.findHomography(grid, g.reshape(-1, 2), 0)
    if Hm is None:
        return False, float("inf")
    res = np.sum((cv2.perspectiveTransform(grid.reshape(-1, 1, 2), Hm).reshape(-1, 2) - g.reshape(-1, 2)) ** 2, axis=1)
    rms = float(np.sqrt(np.mean(res)))
    bound = max(max_homography, 0.04 * spacing)
    second = []
    if cols >= 3:
        second.append(np.linalg.norm(g[:, 2:] - 2 * g[:, 1:-1] + g[:, :-2], axis=2).ravel())
    if rows >= 3:
        second.append(np.linalg.norm(g[2:] - 2 * g[1:-1] + g[:-2], axis=2).ravel())
    worst = max((float(x.max()) for x in second), default=0.0)
    astray = max_corner is not None and float(np.sqrt(res.max())) > max_corner * bound
    return rms <= bound and worst <= max_second_difference * spacing and not astray, rms


def detect_chessboard(image, spec, *, refine=True, partial=False, quick=True):
    """Find a chessboard of ``spec.cols`` x ``spec.rows`` inner corners in one image;
    ``None`` when it is not found.

    OpenCV's sector-based detector on several versions of the frame (:func:`_candidates`:
    pre-processed, contrast-normalised, upsampled), else the classic detector with
    ``cornerSubPix``; the whole board is preferred. With ``partial``, a board partly out
    of view or hidden (a hand) is taken as the largest grid the sector-based detector
    finds that is a consistent lattice (:func:`lattice_consistent`) of at least
    :data:`MIN_PARTIAL_FRACTION` of the board's corners and :data:`MIN_PARTIAL_SIDE`
    along each side, numbered from its own first corner (enough for the intrinsics, not
    for a turntable). A chessboard's polarity (warm light or warm dark squares) does not
    matter to the detector. Corners are refined on the frame's own values by the
    blurred-corner model. With ``quick`` (and ``refine``) a quick pass comes first
    (:func:`_quick_chessboard`: the frame reduced by two, no exhaustive search), its
    refined corners kept when they are a clean lattice (:func:`_clean_lattice`; else the
    search above runs as without it).
    """
    if refine and quick:
        found = _quick_chessboard(image, spec)
        if found is not None:
            name, pts = found
            pts = refine_corners(image, pts, spec)
            if _clean_lattice(pts, spec):
                return Detection(pts, spec.object_points(), False, {"detector": name})
    shape = (spec.cols, spec.rows)
    found = None
    tried = []
    for name, img, scale in _candidates(image):
        tried.append((name, img, scale))
        # the sector-based detector's image normalisation sometimes hides a small,
        # oblique board (a box face): without it next
        for flags in (cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY | cv2.CALIB_CB_NORMALIZE_IMAGE, cv2.CALIB_CB_EXHAUSTIVE):
            cv2.setRNGSeed(0)  # the sector-based detector draws from OpenCV's global generator
            ok, corners = cv2.findChessboardCornersSB(img, shape, flags=flags)
            if ok and lattice_consistent(corners.reshape(-1, 2) / scale, spec.cols, spec.rows, max_homography=3.0)[0]:
                found = (name, img, corners.reshape(-1, 2).astype(np.float64) / scale)
                break
            if scale > 1:
                break  # the upsampled frame: one try (four times the pixels)
        if found:
            break
    if found is None:
        img = tried[0][1]
        ok, corners = cv2.findChessboardCorners(img, shape, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if ok and refine:
            corners = cv2.cornerSubPix(img, corners, (5, 5), (-1, -1), (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-4))
        if ok:
            found = ("classic", img, corners.reshape(-1, 2).astype(np.float64))
    if found is not None:
        name, img, pts = found
        pts = _orient(tried[0][1], pts, spec)
        if refine:
            pts = refine_corners(image, pts, spec)
        return Detection(pts, spec.object_points(), False, {"detector": name})
    if partial:
        return _partial_chessboard(image, tried, spec, refine)
    return None


def _partial_chessboard(image, candidates, spec, refine):
    """The largest consistent grid of the board's corners in view (``None`` when none
    reaches the minimum size): OpenCV's sector-based detector allowed to find more than
    the smallest pattern asked for; its meta data give the grid found."""

    need = max(MIN_PARTIAL_SIDE**2, int(np.ceil(MIN_PARTIAL_FRACTION * spec.cols * spec.rows)))
    a, b = max(spec.cols, spec.rows), min(spec.cols, spec.rows)
    best = None
    for name, img, scale in candidates:
        for shape in ((MIN_PARTIAL_SIDE + 1, MIN_PARTIAL_SIDE), (MIN_PARTIAL_SIDE, MIN_PARTIAL_SIDE + 1)):
            try:
                cv2.setRNGSeed(0)
                ok, corners, meta = cv2.findChessboardCornersSBWithMeta(img, shape, flags=cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_LARGER)
            except cv2.error:
                continue
            if not ok or corners is None or meta is None:
                continue
            rows, cols = meta.shape[:2]
            if rows * cols != len(corners) or min(rows, cols) < MIN_PARTIAL_SIDE or max(rows, cols) > a or min(rows, cols) > b or rows * cols < need:
                continue
            pts = corners.reshape(-1, 2).astype(np.float64) / scale
            if not lattice_consistent(pts, cols, rows)[0]:
                continue
            if best is None or rows * cols > best[0] * best[1]:
                best = (rows, cols, pts, name)
    if best is None:
        return None
    rows, cols, pts, name = best
    sub = TargetSpec("chessboard", cols, rows, spec.size)
    if refine:
        pts = refine_corners(image, pts, sub)
    if not lattice_consistent(pts, cols, rows)[0]:
        return None
    return Detection(pts, sub.object_points(), False, {"partial": [cols, rows], "detector": name})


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
