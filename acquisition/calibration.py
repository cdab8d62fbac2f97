"""Infrared camera calibration with heated targets (core, OpenCV).

A plain checkerboard is invisible to an infrared camera, so the target is heated (the
thesis' net-and-board box, 3.4 and 6.1). Its images have weak, uneven contrast and
blur; :func:`preprocess` normalises them (16-bit, float or 8-bit), flattens uneven
heating by subtracting a large-scale blur, raises local contrast (CLAHE) and takes
either polarity. :func:`detect_target` finds chessboards, symmetric/asymmetric circle grids, the
thesis' wire nets (:mod:`.net_target`) and 3-D boxes with a pattern on two or three
faces (:mod:`.box_target`), with sub-pixel points carrying their target coordinates;
:func:`calibrate` runs Zhang's method (OpenCV) with iterative rejection of bad images
(one image of a box is enough); and
:func:`calibrate_turntable` estimates the turntable axis from target poses at known
steps and refines all poses jointly under that constraint.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

__all__ = ["TargetSpec", "Detection", "CalibrationError", "preprocess", "detect_target", "calibrate", "calibrate_turntable", "parse_target"]

KINDS = ("chessboard", "circles", "acircles", "net", "box", "netbox")
BOX_KINDS = ("box", "netbox")


class CalibrationError(ValueError):
    """Calibration cannot proceed: no target found, too few images, sizes that differ, a
    target spec that does not parse."""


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
            from .box_target import box_points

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


def preprocess(image, *, flatten_sigma=None, clahe=True, invert=False):
    """An 8-bit image with usable contrast from any infrared frame (uint8/uint16/float).

    Robust normalisation (0.5 and 99.5 percentiles), flattening of uneven heating
    (subtract a Gaussian blur of ``flatten_sigma`` px, default a tenth of the image),
    CLAHE, optional inversion (polarity).
    """
    import cv2

    img = np.asarray(image)
    if img.ndim == 3:
        img = img.mean(axis=2)
    f = img.astype(np.float64)
    if not np.isfinite(f).all():
        f = np.where(np.isfinite(f), f, np.nanmedian(f))
    sigma = flatten_sigma if flatten_sigma is not None else max(img.shape) / 10.0
    if sigma and sigma > 0:
        f = f - cv2.GaussianBlur(f, (0, 0), sigma) + f.mean()
    lo, hi = np.percentile(f, [0.5, 99.5])
    u8 = np.clip((f - lo) / max(hi - lo, 1e-12) * 255.0, 0, 255).astype(np.uint8)
    if clahe:
        u8 = cv2.createCLAHE(clipLimit=2.0, tileGridSize=(8, 8)).apply(u8)
    if invert:
        u8 = 255 - u8
    return u8


def detect_target(image, spec, *, refine=True, partial=False):
    """Find the target in one image; ``None`` when it is not found.

    Chessboards: OpenCV's sector-based detector (exhaustive, accurate) on the
    pre-processed image, else the classic detector with ``cornerSubPix``; with
    ``partial``, a board partly out of view (or hidden) is taken as the largest grid of
    at least 3x3 corners that the sector-based detector finds, numbered from its own
    first corner (enough for the intrinsics, not for a turntable). Circle grids:
    ``findCirclesGrid`` on both polarities (with ``partial``, the dots in view). Nets:
    :func:`~.net_target.detect_net` (with ``partial``, the crossings around the cells in
    view). Boxes:
    :func:`~.box_target.detect_box` (the points of every face found).
    """
    import cv2

    if spec.kind == "net":
        from .net_target import detect_net

        return detect_net(image, spec, refine=refine, partial=partial)
    if spec.is_box:
        from .box_target import detect_box

        return detect_box(image, spec, refine=refine)
    shape = (spec.cols, spec.rows)
    for invert in (False, True):
        img = preprocess(image, invert=invert)
        if spec.kind == "chessboard":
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
                    pts = _refine_corners(image, pts, spec)
                return Detection(pts, spec.object_points(), invert)
            if partial:
                return _partial_chessboard(image, img, spec, refine)
            # a chessboard's polarity does not matter: one pass is enough
            break
        flags = cv2.CALIB_CB_SYMMETRIC_GRID if spec.kind == "circles" else cv2.CALIB_CB_ASYMMETRIC_GRID
        ok, centres = cv2.findCirclesGrid(img, shape, flags=flags)
        if ok:
            centres = centres.reshape(-1, 2).astype(np.float64)
            if spec.kind == "circles":
                centres = front_numbering(centres, spec.cols, spec.rows)
            obj = spec.object_points()
            if refine:
                # dots too close to the image's edge to be measured are left out
                centres, ok = _refine_dots(image, centres, invert)
                centres, obj = centres[ok], obj[ok]
                if len(centres) < 6:
                    continue
            return Detection(centres, obj, invert)
    if partial and spec.kind in ("circles", "acircles"):
        return _partial_circles(image, spec, refine)
    return None


def _partial_circles(image, spec, refine, min_dots=9):
    """A circle grid partly out of view: the dots in view (at least 3x3 of a symmetric
    grid, 9 of an asymmetric one) placed on the board by growing their lattice from the
    middle (:func:`~.net_target.label_lattice`), as seen from the front, and numbered
    from their own first dot."""
    import cv2

    from .net_target import label_lattice, similar_sized

    blobs = cv2.SimpleBlobDetector_create(cv2.SimpleBlobDetector_Params())  # findCirclesGrid's own
    for invert in (False, True):
        kp = blobs.detect(preprocess(image, invert=invert))
        if len(kp) < min_dots:
            continue
        P = np.array([k.pt for k in kp], dtype=np.float64)
        P = P[similar_sized(np.array([k.size for k in kp], dtype=np.float64))]
        label = label_lattice(P)
        if not min_dots <= len(label) <= spec.cols * spec.rows:
            continue
        idx = np.array(list(label))
        ab = np.array([label[k] for k in idx], dtype=np.float64)
        if spec.kind == "circles":
            if min(len(np.unique(ab[:, 0])), len(np.unique(ab[:, 1]))) < 3:
                continue
            xy = ab * spec.size
        else:  # an asymmetric grid's nearest dots are diagonal neighbours: (s, s) and (s, -s) apart
            xy = np.column_stack([ab[:, 0] + ab[:, 1], ab[:, 0] - ab[:, 1]]) * spec.size
        extent = np.ptp(xy, axis=0)
        board = np.ptp(spec.object_points()[:, :2], axis=0)
        if not (np.all(extent <= board + 1e-6) or np.all(extent[::-1] <= board + 1e-6)):
            continue  # more than the grid has: other things taken for dots
        centres = P[idx]
        H, _ = cv2.findHomography(xy, centres)
        if H is None:
            continue
        if not seen_from_front(H, xy.mean(axis=0)):
            xy[:, 1] = -xy[:, 1]
        xy -= xy.min(axis=0)
        order = np.lexsort((xy[:, 0], xy[:, 1]))
        centres, obj = centres[order], np.column_stack([xy[order], np.zeros(len(order))])
        if refine:
            centres, ok = _refine_dots(image, centres, invert)
            centres, obj = centres[ok], obj[ok]
            if len(centres) < min_dots:
                continue
        return Detection(centres, obj, invert, {"partial": True})
    return None


def seen_from_front(H, at):
    """Whether the board-to-image homography ``H`` keeps the board's handedness at board
    point ``at`` (x to the right of y, seen from the front, where the camera is)."""
    import cv2

    p = cv2.perspectiveTransform(np.array([[at, at + [1.0, 0.0], at + [0.0, 1.0]]], dtype=np.float64), H)[0]
    return float(np.linalg.det(np.column_stack([p[1] - p[0], p[2] - p[0]]))) > 0


def front_numbering(pts, cols, rows):
    """The points (cols*rows, 2) of a symmetric grid, numbered row by row, as seen from
    its front: the grid search may number it as in a mirror, which a turntable or a box
    face cannot take."""
    import cv2

    j, i = np.meshgrid(np.arange(cols, dtype=np.float64), np.arange(rows, dtype=np.float64))
    obj = np.column_stack([j.ravel(), i.ravel()])
    H, _ = cv2.findHomography(obj, pts)
    if H is None or seen_from_front(H, obj.mean(axis=0)):
        return pts
    return pts.reshape(rows, cols, 2)[:, ::-1].reshape(-1, 2)


def _partial_chessboard(image, img, spec, refine, min_side=3):
    """The largest grid of the board's corners in view (``None`` below ``min_side`` x
    ``min_side``): OpenCV's sector-based detector allowed to find more than the smallest
    pattern asked for; its meta data give the grid found."""
    import cv2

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
        pts = _refine_corners(image, pts, sub)
    return Detection(pts, sub.object_points(), False, {"partial": [cols, rows]})


def _orient(img, pts, spec):
    """Give every image the same board labelling. OpenCV may number a chessboard's corners
    from either end; when the board is not symmetric under a half turn (cols + rows odd,
    so the squares beyond the first and the last corner differ in colour), the labelling
    whose first square (between corners 0, 1, cols and cols+1) is the darker one is kept."""
    import cv2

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


def _refine_dots(image, centres, invert):
    """Dot centres as intensity centroids on the linearly scaled frame (blur and pixel
    integration keep a dot's centroid where the dot's own area centroid is), above a
    plane fitted to a ring just outside each dot (uneven heating). Returns the centres
    and which of them were measured."""
    from scipy.spatial import cKDTree

    # OpenCV found the dots dark in the image inverted as ``invert`` says: bright in the other
    lin = preprocess(image, clahe=False, flatten_sigma=0, invert=not invert).astype(np.float64)
    H, W = lin.shape
    nn = cKDTree(centres).query(centres, k=2)[0][:, 1]
    out = centres.copy()
    ok = np.zeros(len(centres), bool)
    for k, ((u, v), d) in enumerate(zip(centres, nn)):
        # the dot's own extent first (its pixels above half its height), then the window:
        # the dot and its blurred rim, the background ring just outside it, clear of neighbours
        r_out = 0.45 * d
        x0, x1 = int(np.floor(u - 0.75 * d)), int(np.ceil(u + 0.75 * d)) + 1
        y0, y1 = int(np.floor(v - 0.75 * d)), int(np.ceil(v + 0.75 * d)) + 1
        if x0 < 0 or y0 < 0 or x1 > W or y1 > H or d < 5:
            continue
        yy, xx = np.mgrid[y0:y1, x0:x1]
        patch = lin[y0:y1, x0:x1]
        rr = np.hypot(xx - u, yy - v)
        near = rr <= r_out
        bg = np.median(patch[(rr > 0.4 * d) & near])
        top = patch[near].max()
        if not top > bg:
            continue
        above = near & (patch > bg + 0.5 * (top - bg))
        r_dot = rr[above].max() if above.any() else 0.3 * d
        r_in = min(r_dot + 3.0, 0.62 * d)
        ring = (rr > r_in) & (rr <= min(r_in + 2.5, 0.72 * d))
        if ring.sum() < 8:
            continue
        A = np.column_stack([np.ones(ring.sum()), xx[ring], yy[ring]])
        coef, *_ = np.linalg.lstsq(A, patch[ring], rcond=None)
        w = patch - (coef[0] + coef[1] * xx + coef[2] * yy)
        w = np.where(rr <= r_in, w, 0.0)
        tot = w.sum()
        if tot <= 0:
            continue
        cu, cv = (w * xx).sum() / tot, (w * yy).sum() / tot
        if np.hypot(cu - u, cv - v) < 0.2 * d:
            out[k] = (cu, cv)
            ok[k] = True
    return out, ok


def _refine_corners(image, pts, spec, *, model_fit=True):
    """Sub-pixel corners on the linearly normalised image (contrast equalisation would
    bias them): OpenCV's cornerSubPix with a window of about a third of the spacing, then
    a blurred-corner model (two straight edges, Gaussian blur) fitted to the image around
    each corner, as for the coded target. Corners the model cannot fit keep cornerSubPix's."""
    import cv2

    lin = preprocess(image, clahe=False).astype(np.float32)
    grid = pts.reshape(spec.rows, spec.cols, 2)
    spacing = min(np.median(np.linalg.norm(np.diff(grid, axis=1), axis=2)), np.median(np.linalg.norm(np.diff(grid, axis=0), axis=2)))
    half = int(np.clip(round(spacing / 3.0), 2, 15))
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 200, 1e-5)
    refined = cv2.cornerSubPix(lin, pts.reshape(-1, 1, 2).astype(np.float32).copy(), (half, half), (-1, -1), criteria)
    refined = refined.reshape(-1, 2).astype(np.float64)
    if not model_fit:
        return refined
    from .coded_target import _fit_corner

    raw = preprocess(image, clahe=False, flatten_sigma=0).astype(np.float64)
    g = refined.reshape(spec.rows, spec.cols, 2)
    du = np.gradient(g, axis=1)
    dv = np.gradient(g, axis=0)
    out = refined.copy()
    radius = max(2, int(0.3 * spacing))
    for k, (u, v) in enumerate(refined):
        i, j = divmod(k, spec.cols)
        res = _fit_corner(raw, u, v, radius, du[i, j], dv[i, j])
        if res is not None and np.hypot(res[0] - u, res[1] - v) < 0.25 * spacing:
            out[k] = res
    return out


def _intrinsics_guess(obj, img):
    """K from the direct linear transform of each image of a 3-D target (the median)."""
    from ..camera import decompose_projection
    from .box_target import dlt

    Ks = []
    for o, p in zip(obj, img):
        K, _, _ = decompose_projection(dlt(o.reshape(-1, 3), p.reshape(-1, 2)))
        Ks.append(K)
    K = np.median(np.array(Ks), axis=0)
    K[0, 1] = 0.0
    K[1, 0] = K[2, 0] = K[2, 1] = 0.0
    K[2, 2] = 1.0
    return K


def _circle_bias(obj, rvec, tvec, K, dist, radius, n=96):
    """Per dot (image px): the centroid of the projected circle of ``radius`` (mm) about
    each board point minus the projection of the point itself."""
    import cv2

    obj = np.asarray(obj, dtype=np.float64).reshape(-1, 3)
    a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    ring = np.column_stack([np.cos(a), np.sin(a), np.zeros(n)]) * radius
    pts = (obj[:, None, :] + ring[None, :, :]).reshape(-1, 3)
    rim, _ = cv2.projectPoints(pts, rvec, tvec, K, dist)
    rim = rim.reshape(len(obj), n, 2)
    x, y = rim[..., 0], rim[..., 1]
    x1, y1 = np.roll(x, -1, axis=1), np.roll(y, -1, axis=1)
    cross = x * y1 - x1 * y
    area = 0.5 * cross.sum(axis=1)
    cx = ((x + x1) * cross).sum(axis=1) / (6.0 * area)
    cy = ((y + y1) * cross).sum(axis=1) / (6.0 * area)
    centre, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
    return np.column_stack([cx, cy]) - centre.reshape(-1, 2)


def _per_image_errors(obj, img, rvecs, tvecs, K, dist):
    import cv2

    out = []
    for o, p, r, t in zip(obj, img, rvecs, tvecs):
        proj, _ = cv2.projectPoints(o, r, t, K, dist)
        out.append(proj.reshape(-1, 2) - p.reshape(-1, 2))
    return out


def calibrate(images, spec, *, names=None, min_images=None, reject_factor=3.0, reject_min_px=0.5, fix_k3=True, flags=0, progress=None,
              detector=None, reject_corners=True, corner_sigmas=3.0, corner_min_px=0.3):
    """Zhang calibration from target images.

    Parameters
    ----------
    images : sequence of 2-D arrays (all the same size).
    spec : :class:`TargetSpec`.
    min_images : default 3 for a planar target, 1 for a box (its points are not coplanar:
        the intrinsics start from a direct linear transform of each image).
    reject_factor, reject_min_px : an image whose RMS exceeds both ``reject_factor`` x the
        median image RMS and ``reject_min_px`` is dropped, and the calibration repeated.
    fix_k3 : keep k3 at 0 (the sixth-order term is rarely identifiable for an infrared
        lens and trades off against k2).
    detector : ``detector(image) -> Detection or None``; default :func:`detect_target`
        with ``spec`` (e.g. :func:`~thermocarve.acquisition.coded_target.detect_coded`).
    reject_corners : drop single corners whose residual exceeds ``corner_sigmas`` robust
        standard deviations (1.4826 x the median residual, at least ``corner_min_px``),
        then calibrate again; the count is reported.

    Returns
    -------
    dict: ``K``, ``distortion`` (5), ``rms``, ``mean_abs_dx``, ``mean_abs_dy``,
    ``image_size``, ``images_used``, ``images_rejected`` (name and reason),
    ``per_image`` (name, rms, n_points, rvec, tvec) and the detections.

    Raises
    ------
    CalibrationError
        too few images, images of different sizes, no target found anywhere.
    """
    import cv2

    images = list(images)
    names = list(names) if names is not None else [f"image-{i}" for i in range(len(images))]
    if min_images is None:
        min_images = 1 if spec.is_box else 3
    if len(images) < min_images:
        what = "of a planar target" if not spec.is_box else "of the box"
        msg = f"calibration needs at least {min_images} images {what}, got {len(images)}"
        raise CalibrationError(msg)
    sizes = {np.asarray(im).shape[:2] for im in images}
    if len(sizes) != 1:
        msg = f"the images differ in size: {sorted(sizes)}"
        raise CalibrationError(msg)
    H, W = sizes.pop()
    rejected = []
    found = []
    for i, (name, im) in enumerate(zip(names, images)):
        det = detector(im) if detector is not None else detect_target(im, spec, partial=True)
        if det is None:
            rejected.append({"image": name, "reason": "target not found"})
        else:
            found.append((name, det))
        if progress is not None:
            progress(i + 1, len(images))
    if len(found) < min_images:
        if not found:
            msg = f"the {spec.kind} {spec.cols}x{spec.rows} was not found in any of the {len(images)} images"
        else:
            msg = f"the target was found in only {len(found)} images; at least {min_images} are needed"
        raise CalibrationError(msg)
    corners_dropped = 0
    while True:
        obj = [d.object_points.astype(np.float32) for _, d in found]
        img = [d.image_points.astype(np.float32) for _, d in found]
        use = flags | (cv2.CALIB_FIX_K3 if fix_k3 else 0)
        K0 = None
        if spec.is_box:
            # non-coplanar points: OpenCV needs a first guess of K, the DLT's of each image
            K0 = _intrinsics_guess(obj, img)
            use |= cv2.CALIB_USE_INTRINSIC_GUESS
        rms, K, dist, rvecs, tvecs, std_intr, _, _ = cv2.calibrateCameraExtended(obj, img, (W, H), K0, None, flags=use)
        errors = _per_image_errors(obj, img, rvecs, tvecs, K, dist)
        per_rms = np.array([np.sqrt(np.mean(np.sum(e**2, axis=1))) for e in errors])
        worst = int(np.argmax(per_rms))
        median = float(np.median(per_rms))
        if len(found) > min_images and per_rms[worst] > max(reject_factor * median, reject_min_px):
            rejected.append({"image": found[worst][0], "reason": f"reprojection RMS {per_rms[worst]:.3f} px (median {median:.3f})"})
            found.pop(worst)
            continue
        if reject_corners:
            norms = [np.linalg.norm(e, axis=1) for e in errors]
            limit = max(corner_sigmas * 1.4826 * float(np.median(np.concatenate(norms))), corner_min_px)
            bad = sum(int((nrm > limit).sum()) for nrm in norms)
            if bad:
                corners_dropped += bad
                found = [(name, Detection(d.image_points[nrm <= limit], d.object_points[nrm <= limit], d.inverted, d.extra))
                         for (name, d), nrm in zip(found, norms)]
                found = [(name, d) for name, d in found if len(d.image_points) >= 6]
                continue
        break
    bias_passes = 0
    if spec.kind in ("circles", "acircles") and spec.dot_diameter:
        # a circle's image is not centred on the image of its centre (perspective and
        # distortion): the dots' centroids are corrected by the centroid the current
        # calibration predicts for each projected circle, and the calibration repeated
        measured = [d.image_points.astype(np.float64) for _, d in found]
        for _ in range(4):
            img = [(m - _circle_bias(o, rv, tv, K, dist, 0.5 * spec.dot_diameter)).astype(np.float32)
                   for m, o, rv, tv in zip(measured, obj, rvecs, tvecs)]
            rms, K, dist, rvecs, tvecs, std_intr, _, _ = cv2.calibrateCameraExtended(obj, img, (W, H), K, dist, flags=use | cv2.CALIB_USE_INTRINSIC_GUESS)
            bias_passes += 1
        errors = _per_image_errors(obj, img, rvecs, tvecs, K, dist)
        per_rms = np.array([np.sqrt(np.mean(np.sum(e**2, axis=1))) for e in errors])
    all_err = np.vstack(errors)
    return {
        "K": K.tolist(),
        "distortion": np.ravel(dist)[:5].tolist() + [0.0] * max(0, 5 - np.ravel(dist).size),
        "rms": float(np.sqrt(np.mean(np.sum(all_err**2, axis=1)))),
        "K_std": [float(x) for x in np.ravel(std_intr)[:4]],  # fx, fy, cx, cy (1 sigma)
        "distortion_std": [float(x) for x in np.ravel(std_intr)[4:9]],
        "opencv_rms": float(rms),
        "mean_abs_dx": float(np.mean(np.abs(all_err[:, 0]))),
        "mean_abs_dy": float(np.mean(np.abs(all_err[:, 1]))),
        "image_size": [int(W), int(H)],
        "images_used": len(found),
        "images_rejected": rejected,
        "corners_used": int(sum(len(d.image_points) for _, d in found)),
        "corners_rejected": corners_dropped,
        "per_image": [
            {"image": name, "rms": float(r), "n_points": int(len(d.image_points)), "rvec": np.ravel(rv).tolist(), "tvec": np.ravel(tv).tolist()}
            for (name, d), r, rv, tv in zip(found, per_rms, rvecs, tvecs)
        ],
        "target": {"kind": spec.kind, "cols": spec.cols, "rows": spec.rows, "size_mm": spec.size, "faces": spec.faces if spec.is_box else None,
                   "dot_diameter_mm": spec.dot_diameter},
        "circle_centre_correction_passes": bias_passes,
        "_detections": [(name, d) for name, d in found],
        "_errors": errors,
    }


def symmetric_labellings(spec, object_points):
    """The object points of one detection under each numbering that the target's own
    symmetry allows (the first is the detection's): a half turn of a symmetric planar
    grid (a chessboard with cols + rows even, a symmetric circle grid, a net), quarter
    turns as well when it is square, the three-fold turn about a three-faced box's
    diagonal."""
    out = [object_points]
    if spec.is_box:
        if spec.faces == 3:
            out += [np.roll(object_points, k, axis=1) for k in (1, 2)]
        return out
    symmetric = spec.kind in ("circles", "net") or (spec.kind == "chessboard" and (spec.cols + spec.rows) % 2 == 0)
    if symmetric:
        far = np.array([(spec.cols - 1) * spec.size, (spec.rows - 1) * spec.size])
        turned = object_points.copy()
        turned[:, :2] = far - object_points[:, :2]
        out.append(turned)
        if spec.cols == spec.rows:  # a square grid: quarter turns as well
            for q in (object_points, turned):
                quarter = q.copy()
                quarter[:, 0], quarter[:, 1] = q[:, 1], far[0] - q[:, 0]
                out.append(quarter)
    return out


def _rot(rvec):
    import cv2

    return cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3, 1))[0]


def calibrate_turntable(images, steps, spec, K, distortion, *, names=None, axis=None):
    """Turntable axis and poses from target images at known turntable angles.

    Parameters
    ----------
    images : the target on the turntable, seen by the fixed camera.
    steps : turntable angle of each image, degrees (e.g. ``[0, 20, 40, 60]``).
    K, distortion : the camera's intrinsics (from :func:`calibrate`).
    axis : ``(direction, point)`` of an axis already known in the world frame (a rig's
        first ring): only this camera's pose is fitted, so that a further ring (an
        inclined one from a robot arm) shares the rig's axis and world. The target must
        have stayed where it was on the turntable.

    Returns
    -------
    dict: ``axis_direction`` and ``axis_point`` in the world frame, which is the target's
    frame with the turntable at angle 0; ``R``/``t``, the camera's pose in it (world ->
    camera; view i sees the target turned by ``steps[i]`` about the axis, as
    :class:`~thermocarve.camera.TurntableRig` models a ring with ``start_deg`` 0);
    ``rms`` (px) of the joint fit, the images used and their angles. The fit is robust
    (soft-L1 loss, 0.3 px scale): a few poorly measured points (a steep face of a box)
    do not pull the axis.
    """
    import cv2
    from scipy.optimize import least_squares

    from ..camera import axis_angle_matrix

    images = list(images)
    steps = np.asarray(steps, dtype=float)
    if len(images) != len(steps):
        msg = f"{len(images)} images but {len(steps)} turntable angles"
        raise CalibrationError(msg)
    K = np.asarray(K, dtype=float)
    dist = np.asarray(distortion, dtype=float).ravel()
    names = list(names) if names is not None else [f"image-{i}" for i in range(len(images))]
    dets, angles, used = [], [], []
    for name, im, a in zip(names, images, steps):
        d = detect_target(im, spec)
        if d is not None:
            dets.append(d)
            angles.append(float(a))
            used.append(name)
    need = 1 if axis is not None else 2
    if len(dets) < need:
        msg = (f"the turntable needs the target in at least {need} image(s)" + ("" if axis is not None else " at different angles")
               + f"; found in {len(dets)}")
        raise CalibrationError(msg)

    def pose(obj, img):
        ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_ITERATIVE)
        if not ok:
            msg = "a target pose could not be estimated"
            raise CalibrationError(msg)
        return _rot(rvec), tvec.ravel()

    def turn(direction, centre, a_deg):
        Q = axis_angle_matrix(direction, np.deg2rad(a_deg))
        return Q, centre - Q @ centre

    def project_all(Rc, tc, direction, centre, which):
        res = []
        for d, a in zip(which, angles):
            Q, q = turn(direction, centre, a)
            Ri, ti = Rc @ Q, Rc @ q + tc
            proj, _ = cv2.projectPoints(d.object_points, cv2.Rodrigues(Ri)[0], ti, K, dist)
            res.append((proj.reshape(-1, 2) - d.image_points).ravel())
        return np.concatenate(res)

    def choose_numbering(first_pose):
        # a symmetric target may be numbered from another corner in some image: keep the
        # numbering whose rotation from the first image is the turntable's turn
        poses = [first_pose]
        for k in range(1, len(dets)):
            turn_deg = abs((angles[k] - angles[0] + 180.0) % 360.0 - 180.0)
            best = None
            for obj in symmetric_labellings(spec, dets[k].object_points):
                Rk, tk = pose(obj, dets[k].image_points)
                ang = np.degrees(np.arccos(np.clip((np.trace(Rk @ first_pose[0].T) - 1.0) / 2.0, -1.0, 1.0)))
                if best is None or abs(ang - turn_deg) < best[0]:
                    best = (abs(ang - turn_deg), obj, (Rk, tk))
            dets[k] = Detection(dets[k].image_points, best[1], dets[k].inverted, dets[k].extra)
            poses.append(best[2])
        return poses

    if axis is not None:
        a_w = np.asarray(axis[0], dtype=float)
        a_w = a_w / np.linalg.norm(a_w)
        c_w = np.asarray(axis[1], dtype=float)
        best = None
        first = dets[0]
        for obj in symmetric_labellings(spec, first.object_points):
            dets[0] = Detection(first.image_points, obj, first.inverted, first.extra)
            R0, t0 = pose(obj, first.image_points)
            choose_numbering((R0, t0))
            Q0, q0 = turn(a_w, c_w, angles[0])
            p0 = np.concatenate([cv2.Rodrigues(R0 @ Q0)[0].ravel(), R0 @ q0 + t0])
            fit = least_squares(lambda p: project_all(_rot(p[:3]), p[3:6], a_w, c_w, dets), p0, method="trf", loss="soft_l1", f_scale=0.3, x_scale="jac")
            if best is None or fit.cost < best[0].cost:
                best = (fit, list(dets))
        fit, dets[:] = best
        Rc, tc, direction, centre = _rot(fit.x[:3]), fit.x[3:6], a_w, c_w
    else:
        poses = choose_numbering(pose(dets[0].object_points, dets[0].image_points))
        R0, t0 = poses[0]
        # axis direction (camera frame) from the relative rotations, sign-aligned with the steps
        axes = []
        for (Ri, _), a in zip(poses[1:], angles[1:]):
            rv, _ = cv2.Rodrigues(Ri @ R0.T)
            rv = rv.ravel()
            ang = np.linalg.norm(rv)
            if ang < 1e-6:
                continue
            delta = (a - angles[0] + 180.0) % 360.0 - 180.0
            axes.append(rv / ang * (1.0 if delta > 0 else -1.0))  # Rodrigues' angle is in [0, pi]
        if not axes:
            msg = "the images show the target at one turntable angle only"
            raise CalibrationError(msg)
        a_cam = np.mean(axes, axis=0)
        a_cam /= np.linalg.norm(a_cam)
        # axis point (camera frame): X_i = Q_i (X_0 - c) + c  =>  (I - Q_i) c = t_i - Q_i t_0
        A, b = [], []
        for (Ri, ti), a in zip(poses[1:], angles[1:]):
            Q = axis_angle_matrix(a_cam, np.deg2rad(a - angles[0]))
            A.append(np.eye(3) - Q)
            b.append(ti - Q @ t0)
        c_cam, *_ = np.linalg.lstsq(np.vstack(A), np.concatenate(b), rcond=None)
        # the target's frame in the first image; the axis is the same line in the world frame
        # (the target at angle 0), which that image's angle turns about it
        a_w = R0.T @ a_cam
        c_w = R0.T @ (c_cam - t0)
        c_w = c_w - a_w * (c_w @ a_w)
        Q0, q0 = turn(a_w, c_w, angles[0])
        Rc0, tc0 = R0 @ Q0, R0 @ q0 + t0  # x = R0 (Q0 X + q0) + t0

        def unpack(p):
            theta, phi = p[6], p[7]
            direction = np.array([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])
            return _rot(p[:3]), p[3:6], direction, p[8:11]

        theta0 = np.arccos(np.clip(a_w[2], -1, 1))
        phi0 = np.arctan2(a_w[1], a_w[0])
        p0 = np.concatenate([cv2.Rodrigues(Rc0)[0].ravel(), tc0, [theta0, phi0], c_w])
        fit = least_squares(lambda p: project_all(*unpack(p), dets), p0, method="trf", loss="soft_l1", f_scale=0.3, x_scale="jac")
        Rc, tc, direction, centre = unpack(fit.x)
        centre = centre - direction * (centre @ direction)  # the axis point nearest the world origin
    r = project_all(Rc, tc, direction, centre, dets).reshape(-1, 2)
    return {
        "axis_direction": np.asarray(direction).tolist(),
        "axis_point": np.asarray(centre).tolist(),
        "R": Rc.tolist(),
        "t": np.asarray(tc).tolist(),
        "rms": float(np.sqrt(np.mean(np.sum(r**2, axis=1)))),
        "images_used": used,
        "angles_deg": angles,
        "axis_fixed": axis is not None,
    }
