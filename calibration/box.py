"""3-D box targets: a chessboard or a net on two or three faces of a box, meeting at one
corner of it. Their points are not coplanar, so one image calibrates the camera.

See :mod:`.target` for the box frame.
"""
from __future__ import annotations

import itertools

import cv2
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..camera import decompose_projection
from .chessboard import detect_chessboard
from .net import detect_net, enclosed_cells
from .preprocess import preprocess
from .projective import dlt
from .target import Detection, box_points

__all__ = ["detect_box"]


def _labellings(n_cols, n_rows, square):
    """Index permutations of a cols x rows grid under the board's own symmetries (the
    detector may number it from any of these): a half turn, and quarter turns of a square grid."""
    idx = np.arange(n_rows * n_cols).reshape(n_rows, n_cols)
    out = [idx, idx[::-1, ::-1]]
    if square:
        out += [np.rot90(idx, 1), np.rot90(idx, 3)]
    return [o.ravel() for o in out]


def _hypothesis_rms(X, x):
    """Reprojection RMS (px) of a DLT fit, or inf when the fit puts the target behind the
    camera or needs a mirror image (a wrong assignment of faces)."""

    try:
        P = dlt(X, x)
        K, R, t = decompose_projection(P)
    except (ValueError, np.linalg.LinAlgError):
        return np.inf, None
    depth = X @ R[2] + t[2]
    if not (np.all(depth > 0) and K[0, 0] > 0 and K[1, 1] > 0):
        return np.inf, None
    q = np.c_[X, np.ones(len(X))] @ P.T
    r = q[:, :2] / q[:, 2:3] - x
    return float(np.sqrt(np.mean(np.sum(r**2, axis=1)))), K


def _features(img8, planar, lin=None):
    """Feature points of a pattern kind: chessboard saddles (strongly negative Hessian
    determinant, local minima) in the equalised ``img8``, or a net's enclosed cells (their
    wires looked for in ``lin``, the frame without equalisation)."""

    if planar.kind == "net":
        return enclosed_cells(img8, lin)
    f = cv2.GaussianBlur(img8.astype(np.float32), (0, 0), 1.5)
    fxx = cv2.Sobel(f, cv2.CV_32F, 2, 0, ksize=3)
    fyy = cv2.Sobel(f, cv2.CV_32F, 0, 2, ksize=3)
    fxy = cv2.Sobel(f, cv2.CV_32F, 1, 1, ksize=3)
    det = fxx * fyy - fxy * fxy
    neg = -det
    peak = neg == cv2.dilate(neg, np.ones((5, 5), np.uint8))
    level = 0.1 * float(neg.max())
    v, u = np.nonzero(peak & (neg > level))
    return np.column_stack([u, v]).astype(np.float64)


def _face_regions(img, planar, *, link=2.0, pad=1.0):
    """A mask around each cluster of pattern features (its convex hull grown by ``pad``
    feature spacings), largest first."""


    pts = _features(preprocess(img), planar, preprocess(img, clahe=False))
    need = max(4, int(0.5 * planar.cols * planar.rows) if planar.kind == "chessboard" else int(0.5 * (planar.cols - 1) * (planar.rows - 1)))
    if len(pts) < need:
        return []
    tree = cKDTree(pts)
    spacing = float(np.median(tree.query(pts, k=2)[0][:, 1]))
    pairs = tree.query_pairs(link * spacing, output_type="ndarray")

    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(pts), len(pts)))
    n, labels = connected_components(graph, directed=False)
    H, W = img.shape[:2]
    regions = []
    for k in range(n):
        p = pts[labels == k]
        if len(p) < need:
            continue
        mask = np.zeros((H, W), np.uint8)
        cv2.fillConvexPoly(mask, cv2.convexHull(np.round(p).astype(np.int32)), 1)
        r = max(1, int(round(pad * spacing)))
        mask = cv2.dilate(mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))).astype(bool)
        regions.append((len(p), mask))
    return [m for _, m in sorted(regions, key=lambda x: -x[0])]


def detect_box(image, spec, *, refine=True, max_rms=None):
    """Find the patterns on the box's faces in one image and tell which face each is.

    The faces' patterns are told apart by clustering their features (a chessboard's
    saddle points, a net's enclosed cells; the margins keep the clusters apart), and each
    is found in its own part of the image with the planar detector. Which face a pattern is, and
    from which corner the detector numbered it, follows from the 3-D geometry: every
    assignment of patterns to faces (and numbering) is fitted with a direct linear
    transform, and the one with the smallest reprojection error that has the target in
    front of the camera and no mirror image wins (``max_rms``, default 2 % of the image
    diagonal, bounds its error: a lens' distortion leaves a few pixels). Returns a
    :class:`~.calibration.Detection` of all points found (box coordinates), with
    ``extra["faces"]`` naming the face of each pattern, or ``None`` when fewer than two
    faces are found (one plane does not calibrate from one image)."""


    planar = spec.planar()
    img = np.asarray(image)
    if img.ndim == 3:
        img = img.mean(axis=2)
    found = []
    for mask in _face_regions(img, planar, pad=1.0 if planar.kind == "chessboard" else 2.0):
        v, u = np.nonzero(mask)
        x0, y0, x1, y1 = u.min(), v.min(), u.max() + 1, v.max() + 1
        crop = np.array(img[y0:y1, x0:x1], dtype=np.float32 if img.dtype.kind == "f" else img.dtype)
        inside = crop[mask[y0:y1, x0:x1]]
        # the other faces out of sight: grey for a chessboard, the board's own (dark) level for
        # a net, so that the open cells along its edge stay open
        fill = np.median(inside) if planar.kind == "chessboard" else np.percentile(inside, 10)
        crop[~mask[y0:y1, x0:x1]] = fill
        border = 16  # room around the pattern for the detectors
        crop = np.pad(crop, border, mode="constant", constant_values=fill)
        # a face's corners from the exhaustive search's accurate start (the quick pass's coarser
        # one moves a one-image calibration's principal point)
        det = detect_chessboard(crop, planar, refine=refine, quick=False) if planar.kind == "chessboard" else detect_net(crop, planar, refine=refine)
        if det is not None:
            det.image_points = det.image_points + [x0 - border, y0 - border]
            found.append(det)
    found = found[: spec.faces]
    board = planar.object_points()[:, :2]
    if len(found) < 2:
        return None
    faces3d = box_points(spec)
    labellings = _labellings(spec.cols, spec.rows, spec.cols == spec.rows)
    # the grid index of each detected point (the net detector may drop points at the border)
    index_of = {(round(p[0] / spec.size), round(p[1] / spec.size)): k for k, p in enumerate(board)}
    grid_idx = [np.array([index_of[(round(p[0] / spec.size), round(p[1] / spec.size))] for p in d.object_points[:, :2]]) for d in found]
    best = (np.inf, None)
    for faces in itertools.permutations(range(spec.faces), len(found)):
        for labels in itertools.product(range(len(labellings)), repeat=len(found)):
            X = np.vstack([faces3d[f][labellings[lab][g]] for f, lab, g in zip(faces, labels, grid_idx)])
            x = np.vstack([d.image_points for d in found])
            rms, _ = _hypothesis_rms(X, x)
            if rms < best[0]:
                best = (rms, (faces, labels, X, x))
    if best[1] is None:
        return None
    faces, labels, X, x = best[1]
    # a lens' distortion leaves a few pixels to a linear fit; a wrong assignment far more
    limit = max_rms if max_rms is not None else 0.02 * float(np.hypot(*img.shape[:2]))
    if best[0] > limit:
        return None
    return Detection(x, X, found[0].inverted, {"faces": list(faces), "points_per_face": [len(d.image_points) for d in found], "dlt_rms": best[0]})
