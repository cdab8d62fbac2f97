"""Coded chessboards: a chessboard with an ArUco-style marker over its centre (the MRT
coded target). OpenCV's chessboard detectors fail on these infrared images (the marker
hides squares, the blur merges them); the marker is found instead and anchors the grid:
a homography from the marker's corners predicts every corner, each is refined by fitting
a saddle (a quadratic surface) to the smoothed image around it, the homography is
re-fitted to the refined corners and the prediction repeated over the whole board.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import CalibrationError
from ..images import read_image
from .preprocess import local_contrast, preprocess
from .subpixel import fit_blurred_corner
from .target import Detection

__all__ = ["CodedTarget", "coded_target_from_image", "detect_coded"]


@dataclass
class CodedTarget:
    cols: int
    rows: int
    square: float  # mm
    bits: np.ndarray  # (n, n) marker bits, 1 = white
    marker_corners: np.ndarray  # (4, 2) mm, the marker's top-left, top-right, bottom-right, bottom-left
    valid: np.ndarray  # (rows, cols) bool: the corner is a real checker corner (not under the marker)

    def object_points(self):
        j, i = np.meshgrid(np.arange(self.cols), np.arange(self.rows))
        return np.column_stack([j.ravel() * self.square, i.ravel() * self.square, np.zeros(j.size)])


def coded_target_from_image(path, square_mm, *, cols=None, rows=None):
    """Measure a coded target from its printable image: square size in pixels from the
    checker edges, the marker's bits and box, and which inner corners are real."""

    t = read_image(path, mode="gray", error=CalibrationError, what="target image")
    dark = t < 128
    n, lab, stats, _ = cv2.connectedComponentsWithStats(dark.astype(np.uint8), connectivity=4)
    big = int(np.argmax(stats[1:, cv2.CC_STAT_AREA])) + 1
    x, y, w, h = (int(v) for v in stats[big, :4])
    # checker edges along a row and a column away from the marker
    row = dark[max(1, y // 4)]
    col = dark[:, max(1, x // 4)]
    xe = np.nonzero(np.diff(row.astype(int)))[0] + 0.5  # edge positions (pixel-centre coordinates)
    ye = np.nonzero(np.diff(col.astype(int)))[0] + 0.5
    px = float(np.median(np.diff(xe)))
    cols = cols or len(xe)
    rows = rows or len(ye)
    x0, y0 = xe[0], ye[0]
    to_mm = square_mm / px
    cell = w / (3 + 2)  # a 3x3 marker inside a one-cell black border
    bits = np.zeros((3, 3), np.uint8)
    for i in range(3):
        for j in range(3):
            bits[i, j] = t[int(y + (i + 1.5) * cell), int(x + (j + 1.5) * cell)] > 128
    box = np.array([[x - 0.5, y - 0.5], [x + w - 0.5, y - 0.5], [x + w - 0.5, y + h - 0.5], [x - 0.5, y + h - 0.5]])
    marker = (box - [x0, y0]) * to_mm
    valid = np.zeros((rows, cols), bool)
    q = px / 4
    for i in range(rows):
        for j in range(cols):
            cx, cy = x0 + j * px, y0 + i * px
            s = [t[int(cy + dy * q), int(cx + dx * q)] > 128 for dy, dx in ((-1, -1), (-1, 1), (1, 1), (1, -1))]
            valid[i, j] = s[0] == s[2] and s[1] == s[3] and s[0] != s[1]
    return CodedTarget(cols, rows, float(square_mm), bits, marker, valid)


def _dictionary(bits):
    n = bits.shape[0]
    return cv2.aruco.Dictionary(cv2.aruco.Dictionary.getByteListFromBits(bits.astype(np.uint8)), n, 0)


def _saddles(img, starts, radius, iterations=4):
    """Refine corners (``starts``, (K, 2)) by the saddle point of a quadratic fitted (Gaussian
    weights) to the image around each, moved there and fitted again up to ``iterations``
    times: ``(uv (K, 2), ok (K,))``, ``ok`` false where the window left the image, the
    quadratic had no saddle or its saddle lay farther than ``radius`` (their ``uv`` NaN).
    The quadratic is fitted on the window's pixel grid (one pseudo-inverse for all
    windows); its saddle does not depend on where the grid's origin lies."""
    h, w = img.shape
    r = int(radius)
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    X, Y = xx.ravel(), yy.ravel()
    weight = np.exp(-(X**2 + Y**2) / (2 * (0.6 * r) ** 2))
    A = np.column_stack([X * X, X * Y, Y * Y, X, Y, np.ones_like(X)]) * weight[:, None]
    fit = (np.linalg.pinv(A) * weight).T  # (n, 6): a window's values -> its quadratic's coefficients
    uv = np.array(starts, dtype=np.float64).reshape(-1, 2).copy()
    ok = np.ones(len(uv), dtype=bool)
    active = np.arange(len(uv))
    for _ in range(iterations):
        if not active.size:
            break
        u, v = uv[active, 0], uv[active, 1]
        iu, iv = np.round(u).astype(np.int64), np.round(v).astype(np.int64)
        inside = (r <= iu) & (iu < w - r) & (r <= iv) & (iv < h - r)
        iu, iv = np.where(inside, iu, r), np.where(inside, iv, r)
        a, b, c, d, e, _ = (img[iv[:, None] + Y, iu[:, None] + X] @ fit).T
        det = 4.0 * a * c - b * b  # of [[2a, b], [b, 2c]]
        with np.errstate(divide="ignore", invalid="ignore"):
            dx = iu + (b * e - 2.0 * c * d) / det - u
            dy = iv + (b * d - 2.0 * a * e) / det - v
        good = inside & (det < 0) & (np.abs(dx) <= r) & (np.abs(dy) <= r)
        ok[active[~good]] = False
        uv[active, 0] += np.where(good, dx, 0.0)
        uv[active, 1] += np.where(good, dy, 0.0)
        active = active[good & ~((np.abs(dx) < 1e-3) & (np.abs(dy) < 1e-3))]
    uv[~ok] = np.nan
    return uv, ok


def detect_coded(image, target, *, min_corners=12, model_fit=True):
    """The coded target in one image (a :class:`~thermocarve.calibration.Detection`
    of the corners found, with their board coordinates), or ``None``."""

    found = None
    flat = preprocess(image, clahe=False)  # (normalised and flattened once: the marker's frames and the saddles')
    contrast = local_contrast(flat)
    for invert in (False, True):
        img8 = 255 - contrast if invert else contrast  # preprocess(image, invert=invert)
        det = cv2.aruco.ArucoDetector(_dictionary(target.bits), cv2.aruco.DetectorParameters())
        corners, ids, _ = det.detectMarkers(img8)
        if ids is not None and len(ids):
            found = corners[0].reshape(4, 2).astype(np.float64)
            break
    if found is None:
        return None
    smooth = cv2.GaussianBlur(flat.astype(np.float64), (0, 0), 1.0)
    obj = target.object_points()
    valid = target.valid.ravel()
    Hm, _ = cv2.findHomography(target.marker_corners, found)
    if Hm is None:
        return None
    centre = target.marker_corners.mean(axis=0)
    dist = np.linalg.norm(obj[:, :2] - centre, axis=1)
    # grow outwards from the marker: nearer corners first, the homography refitted each time
    good = {}
    for limit in np.quantile(dist[valid], [0.35, 0.6, 0.8, 1.0]):
        pred = cv2.perspectiveTransform(obj[:, :2].reshape(-1, 1, 2), Hm).reshape(-1, 2)
        step = np.linalg.norm(cv2.perspectiveTransform(np.array([[[0.0, 0.0]], [[target.square, 0.0]]]), Hm).reshape(2, 2)[1]
                              - cv2.perspectiveTransform(np.array([[[0.0, 0.0]], [[target.square, 0.0]]]), Hm).reshape(2, 2)[0])
        radius = max(2, int(0.3 * step))
        near = np.nonzero(valid & (dist <= limit + 1e-9))[0]
        uv, ok = _saddles(smooth, pred[near], radius)
        for k, res, found_k in zip(near, uv, ok):
            if found_k and np.hypot(res[0] - pred[k, 0], res[1] - pred[k, 1]) < 0.4 * step:
                good[k] = (float(res[0]), float(res[1]))
        if len(good) >= 6:
            idx = np.array(sorted(good))
            Hm2, inl = cv2.findHomography(obj[idx, :2], np.array([good[k] for k in idx]), cv2.RANSAC, 2.0)
            if Hm2 is not None:
                Hm = Hm2
                for k, ok in zip(idx, inl.ravel()):
                    if not ok:
                        good.pop(k)
    if len(good) < min_corners:
        return None
    idx = np.array(sorted(good))
    pts = np.array([good[k] for k in idx])
    if model_fit:
        raw = preprocess(image, clahe=False, flatten_sigma=0).astype(np.float64)
        refined, keep = [], []
        for k, (u, v) in zip(idx, pts):
            o = obj[k, :2]
            ends = cv2.perspectiveTransform(np.array([[o], [o + [target.square, 0]], [o + [0, target.square]]]), Hm).reshape(3, 2)
            res = fit_blurred_corner(raw, u, v, radius, ends[1] - ends[0], ends[2] - ends[0])
            if res is not None:
                refined.append(res)
                keep.append(k)
        if len(keep) < min_corners:
            return None
        idx, pts = np.array(keep), np.array(refined)
    return Detection(pts, obj[idx], False, {"marker": found})
