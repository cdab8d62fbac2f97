"""Lattice tools shared by the detectors: numbering a grid as seen from its front,
labelling scattered points with lattice coordinates, the blob size filter, and the
neighbour test that refuses points which do not hang together."""
from __future__ import annotations

from collections import deque

import cv2
import numpy as np
from scipy.spatial import cKDTree

from .projective import seen_from_front

__all__ = ["front_numbering", "label_lattice", "similar_sized", "local_residuals", "consistent_crossings"]


def front_numbering(pts, cols, rows):
    """The points (cols*rows, 2) of a symmetric grid, numbered row by row, as seen from
    its front: the grid search may number it as in a mirror, which a turntable or a box
    face cannot take."""

    j, i = np.meshgrid(np.arange(cols, dtype=np.float64), np.arange(rows, dtype=np.float64))
    obj = np.column_stack([j.ravel(), i.ravel()])
    H, _ = cv2.findHomography(obj, pts)
    if H is None or seen_from_front(H, obj.mean(axis=0)):
        return pts
    return pts.reshape(rows, cols, 2)[:, ::-1].reshape(-1, 2)


def similar_sized(size):
    """Which blobs are of the pattern's size: within a factor of the typical size of the
    larger ones (specks of noise and merged pairs are not)."""
    typical = float(np.median(size[size >= 0.5 * np.percentile(size, 90)]))
    return (size >= 0.5 * typical) & (size <= 1.6 * typical)


def label_lattice(P):
    """Integer lattice coordinates {index: (i, j)} of points ``P`` (M, 2) on a grid seen
    in perspective (a net's cell centres, a circle grid's dots), grown from the point
    nearest their middle: each labelled point predicts its four neighbours one local
    lattice step away (the steps measured between points already labelled, so that
    perspective and distortion are followed)."""


    if len(P) < 4:
        return {}
    tree = cKDTree(P)
    d, nb = tree.query(P, k=min(9, len(P)))
    spacing = float(np.median(d[:, 1]))
    order = np.argsort(np.linalg.norm(P - np.median(P, axis=0), axis=1))
    for seed in order[: max(1, len(P) // 4)]:
        vecs = P[nb[seed, 1:]] - P[seed]
        lens = np.linalg.norm(vecs, axis=1)
        close = lens < 1.5 * spacing
        if close.sum() < 2:
            continue
        e1 = vecs[close][np.argmin(lens[close])]
        cosang = np.abs(vecs @ e1) / (lens * np.linalg.norm(e1) + 1e-12)
        cand = close & (cosang < 0.5)
        if cand.any():
            e2 = vecs[cand][np.argmin(lens[cand])]
            break
    else:
        return {}
    label = {int(seed): (0, 0)}
    at = {(0, 0): int(seed)}
    steps = {int(seed): (e1, e2)}

    def step_vectors(m):
        i, j = label[m]
        e = list(steps[m])
        for axis, (di, dj) in enumerate(((1, 0), (0, 1))):
            if (i + di, j + dj) in at:
                e[axis] = P[at[(i + di, j + dj)]] - P[m]
            elif (i - di, j - dj) in at:
                e[axis] = P[m] - P[at[(i - di, j - dj)]]
        return e

    queue = deque([int(seed)])
    while queue:
        m = queue.popleft()
        e1, e2 = step_vectors(m)
        i, j = label[m]
        for key, step in (((i + 1, j), e1), ((i - 1, j), -e1), ((i, j + 1), e2), ((i, j - 1), -e2)):
            if key in at:
                continue
            dist, k = tree.query(P[m] + step)
            if dist > 0.3 * np.linalg.norm(step) or int(k) in label:
                continue
            k = int(k)
            label[k], at[key] = key, k
            steps[k] = (e1, e2)
            queue.append(k)
    return label


def local_residuals(pts, ok, cols, rows, reach=2, min_neighbours=8):
    """How far (px) each point lies from where its good neighbours (within ``reach``
    grid steps, the point itself left out) put it: a quadratic map from grid to image
    fitted to them, which follows perspective and lens distortion over a few pitches.
    NaN where too few neighbours are good."""
    P = pts.reshape(rows, cols, 2)
    G = ok.reshape(rows, cols)
    res = np.full((rows, cols), np.nan)
    for i, j in zip(*np.nonzero(G)):
        ii, jj = np.mgrid[max(0, i - reach):min(rows, i + reach + 1), max(0, j - reach):min(cols, j + reach + 1)]
        m = G[ii, jj] & ~((ii == i) & (jj == j))
        if m.sum() < min_neighbours:
            continue
        x, y = (jj[m] - j).astype(np.float64), (ii[m] - i).astype(np.float64)
        A = np.column_stack([np.ones_like(x), x, y, x * x, x * y, y * y])
        if np.linalg.matrix_rank(A) < 6:
            continue
        coef = np.linalg.lstsq(A, P[ii[m], jj[m]], rcond=None)[0]
        res[i, j] = np.linalg.norm(coef[0] - P[i, j])
    return res.ravel()


def consistent_crossings(pts, ok, cols, rows, *, limit=0.8, max_median=0.6, max_dropped=0.2):
    """The crossings that agree with their neighbours: the worst point is dropped while
    it lies more than ``limit`` px from where its neighbours put it. ``None`` when the
    grid does not hang together (median disagreement above ``max_median`` px, or more
    than ``max_dropped`` of the points dropped): wires taken for their neighbours, as on
    a face seen too obliquely."""
    ok = ok.copy()
    n0 = int(ok.sum())
    while True:
        res = local_residuals(pts, ok, cols, rows)
        finite = np.isfinite(res)
        if not finite.any():
            return ok
        if float(np.median(res[finite])) > max_median:
            return None
        worst = int(np.nanargmax(res))
        if res[worst] <= limit:
            return ok
        ok[worst] = False
        if n0 - ok.sum() > max_dropped * n0:
            return None
