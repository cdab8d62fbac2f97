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


def dlt(object_points, image_points):
    """The 3x4 projection matrix from >= 6 non-coplanar 3-D/2-D correspondences: the
    normalised direct linear transform (Hartley & Zisserman, alg. 7.1)."""
    X = np.asarray(object_points, dtype=np.float64)
    x = np.asarray(image_points, dtype=np.float64)
    if len(X) < 6:
        msg = "the direct linear transform needs at least 6 points"
        raise ValueError(msg)

    def normaliser(p):
        c = p.mean(axis=0)
        d = np.sqrt(np.mean(np.sum((p - c) ** 2, axis=1)))
        k = p.shape[1]
        T = np.eye(k + 1)
        T[:k, :k] *= np.sqrt(k) / max(d, 1e-12)
        T[:k, k] = -c * np.sqrt(k) / max(d, 1e-12)
        return T

    T2, T3 = normaliser(x), normaliser(X)
    xn = (np.c_[x, np.ones(len(x))] @ T2.T)[:, :2]
    Xn = np.c_[X, np.ones(len(X))] @ T3.T
    A = np.zeros((2 * len(X), 12))
    A[0::2, 4:8] = -Xn
    A[0::2, 8:12] = xn[:, 1:2] * Xn
    A[1::2, 0:4] = Xn
    A[1::2, 8:12] = -xn[:, 0:1] * Xn
    _, _, Vt = np.linalg.svd(A)
    Pn = Vt[-1].reshape(3, 4)
    return np.linalg.inv(T2) @ Pn @ T3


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
    from ..camera import decompose_projection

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
    import cv2

    if planar.kind == "net":
        from .net_target import _enclosed_cells

        return _enclosed_cells(img8, lin)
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
    import cv2
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    from .calibration import preprocess

    pts = _features(preprocess(img), planar, preprocess(img, clahe=False))
    need = max(4, int(0.5 * planar.cols * planar.rows) if planar.kind == "chessboard" else int(0.5 * (planar.cols - 1) * (planar.rows - 1)))
    if len(pts) < need:
        return []
    tree = cKDTree(pts)
    spacing = float(np.median(tree.query(pts, k=2)[0][:, 1]))
    pairs = tree.query_pairs(link * spacing, output_type="ndarray")
    from scipy.sparse import coo_matrix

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
    import itertools

    from .calibration import Detection, detect_target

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
        det = detect_target(crop, planar, refine=refine)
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
