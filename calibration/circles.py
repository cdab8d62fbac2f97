"""Circle grids (symmetric and asymmetric): ``findCirclesGrid`` on both polarities, the
dots partly out of view placed by their lattice, centres refined as background-corrected
intensity centroids."""
from __future__ import annotations

import cv2
import numpy as np

from .lattice import front_numbering, label_lattice, similar_sized
from .preprocess import preprocess
from .projective import seen_from_front
from .subpixel import refine_dots
from .target import Detection

__all__ = ["detect_circles"]


def detect_circles(image, spec, *, refine=True, partial=False):
    """Find a symmetric (``circles``) or asymmetric (``acircles``) grid of dots in one
    image; ``None`` when it is not found. ``findCirclesGrid`` on both polarities, a
    symmetric grid numbered as seen from the front; with ``partial``, the dots in view."""
    shape = (spec.cols, spec.rows)
    flags = cv2.CALIB_CB_SYMMETRIC_GRID if spec.kind == "circles" else cv2.CALIB_CB_ASYMMETRIC_GRID
    for invert in (False, True):
        ok, centres = cv2.findCirclesGrid(preprocess(image, invert=invert), shape, flags=flags)
        if not ok:
            continue
        centres = centres.reshape(-1, 2).astype(np.float64)
        if spec.kind == "circles":
            centres = front_numbering(centres, spec.cols, spec.rows)
        obj = spec.object_points()
        if refine:
            # dots too close to the image's edge to be measured are left out
            centres, ok = refine_dots(image, centres, invert)
            centres, obj = centres[ok], obj[ok]
            if len(centres) < 6:
                continue
        return Detection(centres, obj, invert)
    if partial:
        return _partial_circles(image, spec, refine)
    return None


def _partial_circles(image, spec, refine, min_dots=9):
    """A circle grid partly out of view: the dots in view (at least 3x3 of a symmetric
    grid, 9 of an asymmetric one) placed on the board by growing their lattice from the
    middle (:func:`~.net_target.label_lattice`), as seen from the front, and numbered
    from their own first dot."""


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
            centres, ok = refine_dots(image, centres, invert)
            centres, obj = centres[ok], obj[ok]
            if len(centres) < min_dots:
                continue
        return Detection(centres, obj, invert, {"partial": True})
    return None
