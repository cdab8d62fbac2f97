"""Projective tools of the detectors: homographies applied, a board's handedness as seen
from the camera, the direct linear transform of a 3-D target."""
from __future__ import annotations

import cv2
import numpy as np

from ..errors import CalibrationError

__all__ = ["homography_points", "seen_from_front", "dlt"]


def homography_points(H, pts):
    return cv2.perspectiveTransform(np.asarray(pts, dtype=np.float64).reshape(-1, 1, 2), H).reshape(-1, 2)


def seen_from_front(H, at):
    """Whether the board-to-image homography ``H`` keeps the board's handedness at board
    point ``at`` (x to the right of y, seen from the front, where the camera is)."""

    p = cv2.perspectiveTransform(np.array([[at, at + [1.0, 0.0], at + [0.0, 1.0]]], dtype=np.float64), H)[0]
    return float(np.linalg.det(np.column_stack([p[1] - p[0], p[2] - p[0]]))) > 0


def dlt(object_points, image_points):
    """The 3x4 projection matrix from >= 6 non-coplanar 3-D/2-D correspondences: the
    normalised direct linear transform (Hartley & Zisserman, alg. 7.1)."""
    X = np.asarray(object_points, dtype=np.float64)
    x = np.asarray(image_points, dtype=np.float64)
    if len(X) < 6:
        msg = "the direct linear transform needs at least 6 points"
        raise CalibrationError(msg)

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
