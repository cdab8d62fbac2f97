"""The thesis' net target: a metal net over a dark board, heated (or cooled), seen as thin
bright (or dark) wires. Its points are the wire crossings.

The dark cells that the wires enclose are blobs on a regular grid: OpenCV's
``findCirclesGrid``, with a blob detector that accepts squares seen in perspective,
orders them. A homography from the cell centres predicts every crossing (the cells'
corners, also the outer crossings that bound one cell only). Each crossing is then
measured from the wires themselves: across each wire, on its arms either side of the
crossing, the ridge's sub-pixel centre is found (the centroid of the profile above its
linear baseline); a quadratic through the ridge points of each wire (distortion bends
them) and the crossing of the two curves give the point. Two passes: the second with
the directions measured between neighbouring crossings. Last, each crossing is checked
against where its neighbours put it; a grid that does not hang together is refused.
"""
from __future__ import annotations

import warnings
from functools import cached_property

import cv2
import numpy as np
from scipy.ndimage import map_coordinates
from scipy.spatial import cKDTree

from .lattice import consistent_crossings, front_numbering, label_lattice, similar_sized
from .preprocess import preprocess
from .projective import homography_points
from .subpixel import refine_crossings
from .target import Detection

__all__ = ["detect_net", "enclosed_cells"]


def _cell_detector(image_shape, max_cell_fraction=0.05):
    p = cv2.SimpleBlobDetector_Params()
    p.filterByColor = True
    p.blobColor = 0
    p.filterByCircularity = False
    p.filterByInertia = True
    p.minInertiaRatio = 0.05
    p.filterByConvexity = True
    p.minConvexity = 0.8
    p.filterByArea = True
    p.minArea = 12.0
    p.maxArea = float(max_cell_fraction * image_shape[0] * image_shape[1])
    p.minThreshold, p.maxThreshold, p.thresholdStep = 20, 235, 10
    p.minDistBetweenBlobs = 3.0
    return cv2.SimpleBlobDetector_create(p)


def enclosed_cells(img, lin=None):
    """Centres (M, 2) of the dark blobs in ``img`` (8-bit, equalised) that wires enclose
    (not the open notches between the stubs of cut wires); the wires are looked for in
    ``lin`` (the frame without equalisation, which lifts the noise of flat regions), by
    default ``img``."""

    kp = _cell_detector(img.shape).detect(img)
    if len(kp) < 4:
        return np.zeros((0, 2))
    P = np.array([k.pt for k in kp], dtype=np.float64)
    size = np.array([k.size for k in kp], dtype=np.float64)
    # specks of noise inside the cells are no cells, nor are two cells merged through a faint wire
    typical = similar_sized(size)
    P, size = P[typical], size[typical]
    if len(P) < 4:
        return np.zeros((0, 2))
    # one blob found twice (at two threshold levels) counts once
    nn = cKDTree(P).query(P, k=2)[0][:, 1]
    close = 0.45 * float(np.median(nn))
    # (or split in two at some levels): blobs closer than that merge, weighted by their area
    groups = []
    for m in np.argsort(-size):
        for g in groups:
            if np.linalg.norm(P[m] - P[g[0]]) <= close:
                g.append(m)
                break
        else:
            groups.append([m])
    P = np.array([np.average(P[g], axis=0, weights=size[g] ** 2) for g in groups])
    if len(P) < 4:
        return np.zeros((0, 2))
    # rays in eight directions: a cell meets a wire on every one, about as far on opposite
    # sides (the blob's centre is the cell's); a notch between stubs is open on one side
    # (the board beyond the net, or the image edge) and its wire is close on the other
    spacing = float(np.median(cKDTree(P).query(P, k=2)[0][:, 1]))
    ang = np.arange(8) * np.pi / 4
    dirs = np.column_stack([np.cos(ang), np.sin(ang)])
    steps = np.arange(1.0, 2.0 * spacing, 0.5)
    q = P[:, None, None, :] + steps[None, None, :, None] * dirs[None, :, None, :]
    f = (img if lin is None else lin).astype(np.float32)
    vals = map_coordinates(f, [q[..., 1].ravel(), q[..., 0].ravel()], order=1, mode="constant", cval=np.nan).reshape(q.shape[:3])
    base = map_coordinates(f, [P[:, 1], P[:, 0]], order=1)
    rise = vals - base[:, None, None]
    # each blob's own wire contrast (the median over its rays of the highest rise: uneven
    # heating and equalisation change it across the image), half of it is a wire
    ray_top = np.nanmax(np.where(np.isfinite(rise), rise, -np.inf), axis=2)  # (M, 8)
    level = 0.5 * np.median(ray_top, axis=1)
    floor = 0.25 * float(np.median(np.max(ray_top, axis=1)))
    if not floor > 0:
        return np.zeros((0, 2))
    level = np.maximum(level, floor)
    hit = np.where(np.isfinite(rise), rise > level[:, None, None], False)
    first = np.where(hit.any(axis=2), np.argmax(hit, axis=2), -1)  # (M, 8) step index, -1 = none
    # a ray that leaves the image before meeting a wire counts as open
    dist = np.where(first >= 0, steps[np.clip(first, 0, None)], np.inf)
    near, far = np.minimum(dist[:, :4], dist[:, 4:]), np.maximum(dist[:, :4], dist[:, 4:])
    with np.errstate(invalid="ignore"):
        balanced = np.all(np.isfinite(far) & (near >= 0.4 * far), axis=1)
    return P[balanced]


def _order_cells(centres, ncols, nrows):
    """The cell centres in grid order ((ncols*nrows, 2)), or None: OpenCV's circle-grid
    search run on the centres drawn as dots."""

    if len(centres) < ncols * nrows:
        return None
    tree = cKDTree(centres)
    spacing = float(np.median(tree.query(centres, k=2)[0][:, 1]))
    # drawn at a scale where the dots are of the size OpenCV's blob detector expects
    scale = 40.0 / max(spacing, 1e-6)
    lo = centres.min(axis=0) - spacing
    size = np.ceil((centres.max(axis=0) - lo + spacing) * scale).astype(int)
    canvas = np.full((size[1], size[0]), 255, np.uint8)
    for u, v in (centres - lo) * scale:
        cv2.circle(canvas, (int(round(u * 16)), int(round(v * 16))), 10 * 16, 0, -1, lineType=cv2.LINE_AA, shift=4)
    for flags in (cv2.CALIB_CB_SYMMETRIC_GRID, cv2.CALIB_CB_SYMMETRIC_GRID | cv2.CALIB_CB_CLUSTERING):  # clustering: strong perspective
        ok, found = cv2.findCirclesGrid(canvas, (ncols, nrows), flags=flags)
        if ok and found is not None:
            break
    else:
        return None
    d, idx = tree.query(found.reshape(-1, 2) / scale + lo)
    if np.any(d > 0.25 * spacing) or len(set(idx.tolist())) != len(idx):
        return None
    return centres[idx]


def detect_net(image, spec, *, refine=True, polarity=None, partial=False):
    """Find a net of ``spec.cols`` x ``spec.rows`` crossings (pitch ``spec.size``) in one
    image; ``None`` when it is not found. ``polarity``: ``"bright"`` (a heated net),
    ``"dark"`` (a cooled one) or ``None`` (try both). With ``partial``, a net partly out
    of view is taken as the crossings of the cells in view (at least 2x2 cells), numbered
    from its own first crossing (enough for the intrinsics, not for a turntable)."""
    inverts = {None: (False, True), "bright": (False,), "dark": (True,)}[polarity]
    frames = [_Frames(image, invert) for invert in inverts]  # shared by both searches
    det = _whole_net(frames, spec, refine)
    if det is None and partial:
        det = _partial_net(frames, spec, refine)
    return det


class _Frames:
    """One polarity's views of the frame, each made when first needed: equalised
    (``img``), flattened (``flat``), linearly scaled (``lin``, for measuring), and the
    enclosed cells found in them."""

    def __init__(self, image, invert):
        self.image, self.invert = image, invert

    @cached_property
    def img(self):
        return preprocess(self.image, invert=self.invert)

    @cached_property
    def flat(self):
        return preprocess(self.image, clahe=False, invert=self.invert)

    @cached_property
    def lin(self):
        # flattening and equalisation would bend the ridges
        return preprocess(self.image, clahe=False, invert=self.invert, flatten_sigma=0).astype(np.float32)

    @cached_property
    def cells(self):
        """Cells found with the wires looked for without equalisation."""
        return enclosed_cells(self.img, self.flat)


def _whole_net(frames, spec, refine):
    cols, rows = spec.cols, spec.rows
    if cols < 2 or rows < 2:
        return None
    s = spec.size
    cells_obj = np.array([((j + 0.5) * s, (i + 0.5) * s) for i in range(rows - 1) for j in range(cols - 1)])
    for f in frames:
        invert = f.invert
        # the wires looked for without equalisation first; a faint, blurred net with them
        centres = _order_cells(f.cells, cols - 1, rows - 1)
        if centres is None:
            centres = _order_cells(enclosed_cells(f.img), cols - 1, rows - 1)
        if centres is None:
            continue
        H, _ = cv2.findHomography(cells_obj, centres)
        if H is None:
            continue
        # the grid search may number the cells as in a mirror: a board is seen from its
        # front, as the box's faces and the turntable assume
        front = front_numbering(centres, cols - 1, rows - 1)
        if front is not centres:
            centres = front
            H, _ = cv2.findHomography(cells_obj, centres)
        obj = spec.planar().object_points()
        dj, di = _grid_offset(f.flat.astype(np.float32), H, cols, rows, s)
        pred = homography_points(H, obj[:, :2] + [dj * s, di * s])
        if refine:
            pts, good = refine_crossings(f.lin, pred, cols, rows)
            good = consistent_crossings(pts, good, cols, rows)
            if good is None or good.sum() < 6:
                continue
            return Detection(pts[good], obj[good], invert, {"cells": centres})
        return Detection(pred, obj, invert, {"cells": centres})
    return None


def _cell_steps(centre, have):
    """Each cell's lattice steps (nr, nc, 2, 2): to its next cell along i and along j,
    from its neighbours (central differences where it has both); NaN where it has none."""
    nr, nc = have.shape
    e = np.full((nr, nc, 2, 2), np.nan)
    for j, i in zip(*np.nonzero(have)):
        for axis, (di, dj) in enumerate(((1, 0), (0, 1))):
            fwd = j + dj < nr and i + di < nc and have[j + dj, i + di]
            back = j - dj >= 0 and i - di >= 0 and have[j - dj, i - di]
            if fwd and back:
                e[j, i, axis] = 0.5 * (centre[j + dj, i + di] - centre[j - dj, i - di])
            elif fwd:
                e[j, i, axis] = centre[j + dj, i + di] - centre[j, i]
            elif back:
                e[j, i, axis] = centre[j, i] - centre[j - dj, i - di]
    return e


def _closed_cells(img, centre, e, have):
    """Which cells (nr, nc) have a wire on all four sides: along each side (between the
    cell's predicted corners) the brightest value across it, against the cell's own
    interior, at least half the cells' typical wire contrast. ``None`` when no contrast."""


    nr, nc = have.shape
    along = np.linspace(-0.3, 0.3, 7)
    across = np.linspace(-0.2, 0.2, 9)
    rise = np.full((nr, nc, 4), np.nan)
    cj, ci = np.nonzero(have)
    for j, i in zip(cj, ci):
        c, e1, e2 = centre[j, i], e[j, i, 0], e[j, i, 1]
        if not (np.isfinite(e1).all() and np.isfinite(e2).all()):
            continue
        inner = c + np.outer(np.linspace(-0.2, 0.2, 5), e1)[:, None, :] + np.outer(np.linspace(-0.2, 0.2, 5), e2)[None, :, :]
        inner = inner.reshape(-1, 2)
        base = np.median(map_coordinates(img, [inner[:, 1], inner[:, 0]], order=1, mode="constant", cval=np.nan))
        for k, (normal, tangent) in enumerate(((e1, e2), (-e1, e2), (e2, e1), (-e2, e1))):
            q = c + 0.5 * normal + along[:, None, None] * tangent + across[None, :, None] * normal
            v = map_coordinates(img, [q[..., 1].ravel(), q[..., 0].ravel()], order=1, mode="constant", cval=np.nan).reshape(q.shape[:2])
            with warnings.catch_warnings():  # samples beyond the image's edge are NaN
                warnings.simplefilter("ignore", RuntimeWarning)
                rise[j, i, k] = np.nanmedian(np.nanmax(v, axis=1)) - base
    typical = np.nanmedian(rise[have])
    if not typical > 0:
        return None
    return np.all(np.where(np.isfinite(rise), rise > 0.5 * typical, False), axis=2) & have


def _partial_net(frames, spec, refine, min_cells=2):
    """The crossings of the net's cells in view, numbered from the first crossing of the
    cells found; see :func:`detect_net`."""
    cols, rows = spec.cols, spec.rows
    s = spec.size
    for f in frames:
        invert, lin, P = f.invert, f.lin, f.cells
        label = label_lattice(P)
        if len(label) < min_cells * min_cells:
            continue
        idx = np.array(list(label))
        ij = np.array([label[k] for k in idx])
        ij -= ij.min(axis=0)
        nc, nr = ij.max(axis=0) + 1
        fits = (nc <= cols - 1 and nr <= rows - 1) or (nc <= rows - 1 and nr <= cols - 1)
        if not fits or min(nc, nr) < min_cells:
            continue  # more cells than the net has: other things taken for cells
        centre = np.zeros((nr, nc, 2))
        have = np.zeros((nr, nc), bool)
        centre[ij[:, 1], ij[:, 0]] = P[idx]
        have[ij[:, 1], ij[:, 0]] = True
        e = _cell_steps(centre, have)
        mean_e = np.nanmean(e[have], axis=0)
        for axis in (0, 1):  # a cell with no neighbour along an axis: the mean step
            bad = have & ~np.isfinite(e[..., axis, 0])
            e[bad, axis] = mean_e[axis]
        # a notch between cut wires taken for a cell has a side without a wire (looked for
        # on the unflattened frame: flattening brightens the board along its edge)
        closed = _closed_cells(lin, centre, e, have)
        if closed is None:
            continue
        if not closed[have].all():
            keep = closed[ij[:, 1], ij[:, 0]]
            if keep.sum() < min_cells * min_cells:
                continue
            ij = ij[keep]
            idx = idx[keep]
            lo = ij.min(axis=0)
            ij -= lo
            nc, nr = ij.max(axis=0) + 1
            if min(nc, nr) < min_cells:
                continue
            centre, have, e = centre[lo[1]:lo[1] + nr, lo[0]:lo[0] + nc], np.zeros((nr, nc), bool), e[lo[1]:lo[1] + nr, lo[0]:lo[0] + nc]
            have[ij[:, 1], ij[:, 0]] = True
        # a board is seen from its front: number it so
        if np.linalg.det(np.column_stack([mean_e[0], mean_e[1]])) < 0:
            centre, have, e = centre[::-1], have[::-1], e[::-1].copy()
            e[..., 1, :] *= -1
        # every crossing of the cells' rectangle, from the cells that share it (or the nearest)
        cj, ci = np.nonzero(have)
        pred = np.zeros((nr + 1, nc + 1, 2))
        for b in range(nr + 1):
            for a in range(nc + 1):
                near = [(j, i) for j in (b - 1, b) for i in (a - 1, a) if 0 <= j < nr and 0 <= i < nc and have[j, i]]
                if not near:
                    k = np.argmin((ci - a + 0.5) ** 2 + (cj - b + 0.5) ** 2)
                    near = [(cj[k], ci[k])]
                pred[b, a] = np.mean([centre[j, i] + (a - i - 0.5) * e[j, i, 0] + (b - j - 0.5) * e[j, i, 1] for j, i in near], axis=0)
        pred = pred.reshape(-1, 2)
        sub_obj = np.array([(a * s, b * s, 0.0) for b in range(nr + 1) for a in range(nc + 1)])
        if not refine:
            return Detection(pred, sub_obj, invert, {"partial": [int(nc + 1), int(nr + 1)]})
        inside = np.all((pred >= 0) & (pred <= np.array(lin.shape[::-1]) - 1), axis=1)
        pts, good = refine_crossings(lin, np.where(inside[:, None], pred, np.clip(pred, 0, np.array(lin.shape[::-1]) - 1)), nc + 1, nr + 1)
        good &= inside
        good = consistent_crossings(pts, good, nc + 1, nr + 1)
        if good is None or good.sum() < (min_cells + 1) ** 2:
            continue
        return Detection(pts[good], sub_obj[good], invert, {"partial": [int(nc + 1), int(nr + 1)]})
    return None


def _grid_offset(img, H, cols, rows, s, reach=2):
    """The ordered cells may include blobs outside the net (between the stubs of cut
    wires): shift the crossing grid by whole pitches to where the crossings are.

    A crossing is brighter on its four arms than in its four cells; each point of the
    grid extended by ``reach`` pitches votes +1 (a crossing: its contrast, the dimmest
    arm against the brightest cell, above half the median), -1 (not one) or 0 (out of
    the image). The window of ``cols`` x ``rows`` points with the most votes wins, but a
    shift only where the points it takes in vote for it and the ones it leaves against."""

    j, i = np.meshgrid(np.arange(-reach, cols + reach), np.arange(-reach, rows + reach))
    centre = np.column_stack([j.ravel(), i.ravel()]).astype(float) * s

    def sample(offset):
        p = homography_points(H, centre + np.asarray(offset) * s)
        return map_coordinates(img, [p[:, 1], p[:, 0]], order=1, mode="constant", cval=np.nan)

    arms = np.min([sample(o) for o in ((0.25, 0), (-0.25, 0), (0, 0.25), (0, -0.25))], axis=0)
    cells = np.max([sample((dx, dy)) for dx in (-0.5, 0.5) for dy in (-0.5, 0.5)], axis=0)
    contrast = (arms - cells).reshape(j.shape)
    inner = contrast[reach : reach + rows, reach : reach + cols]
    if not np.isfinite(inner).any():
        return 0, 0
    level = 0.5 * float(np.nanmedian(inner))
    votes = np.where(np.isfinite(contrast), np.where(contrast > level, 1, -1), 0)
    home = np.zeros(votes.shape, bool)
    home[reach : reach + rows, reach : reach + cols] = True
    best, offset = int(votes[home].sum()), (0, 0)
    for di in range(-reach, reach + 1):
        for dj in range(-reach, reach + 1):
            if (dj, di) == (0, 0):
                continue
            window = np.zeros(votes.shape, bool)
            window[di + reach : di + reach + rows, dj + reach : dj + reach + cols] = True
            added, dropped = votes[window & ~home], votes[home & ~window]
            # a shift needs evidence both ways: the points it takes in are crossings, the ones
            # it leaves are not (points out of the image, voting 0, support neither)
            if not (np.count_nonzero(added) >= 0.5 * added.size and added.mean() > 0.5 and dropped.mean() < -0.5):
                continue
            score = int(votes[window].sum())
            if score > best:
                best, offset = score, (dj, di)
    return offset
