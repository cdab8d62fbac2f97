"""Synthetic infrared images of heated calibration targets, from known cameras: for the
calibration tests and for trying a set-up before building it.

A pixel's ray meets the board plane (z = 0 in the board frame); the board is warmer
than the room, its dark squares (or dots) differently so; uneven heating (a smooth
gradient over the board), optical blur and sensor noise follow.
"""
from __future__ import annotations

import numpy as np

__all__ = ["render_target"]


def render_target(camera, spec, *, board_to_camera=None, hot=38.0, cold=30.0, ambient=22.0, gradient=4.0, blur=1.0, noise=0.05,
                  seed=0, bits=16, scale=0.04, supersample=3):
    """An infrared-like image (uint16 counts of ``scale`` K, or float °C with ``bits=0``).

    ``camera`` holds K and distortion and the board's pose (x_cam = R X_board + t) unless
    ``board_to_camera=(R, t)`` is given. ``spec`` is a
    :class:`~thermocarve.acquisition.calibration.TargetSpec`.
    """
    import cv2

    if board_to_camera is not None:
        camera = camera.with_pose(*board_to_camera)
    H, W = camera.height, camera.width
    n = max(1, int(supersample))
    # each pixel integrates its area: n x n samples inside it (pixel (0, 0) spans -0.5..0.5)
    offs = (np.arange(n) + 0.5) / n - 0.5
    v, u = np.mgrid[0:H, 0:W]
    shape = (H, W, n, n)
    uu = np.broadcast_to(u[:, :, None, None] + offs[None, None, None, :], shape).ravel()
    vv = np.broadcast_to(v[:, :, None, None] + offs[None, None, :, None], shape).ravel()
    origins, dirs = camera.backproject(np.column_stack([uu, vv]))
    with np.errstate(divide="ignore", invalid="ignore"):
        s = -origins[:, 2] / dirs[:, 2]
    X = origins + s[:, None] * dirs
    ok = np.isfinite(s) & (s > 0)
    x, y = X[:, 0], X[:, 1]
    size = spec.size
    pts = spec.object_points()
    lo = pts[:, :2].min(axis=0) - size
    hi = pts[:, :2].max(axis=0) + size
    on_board = ok & (x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1])
    temp = np.full(len(s), ambient, dtype=np.float64)
    span = np.maximum(hi - lo, 1e-9)
    heat = gradient * ((x - lo[0]) / span[0] - 0.5)  # uneven heating across the board
    if spec.kind == "chessboard":
        dark = (np.floor(x / size) + np.floor(y / size)) % 2 == 0
        board = np.where(dark, cold, hot)
    else:
        from scipy.spatial import cKDTree

        tree = cKDTree(pts[:, :2])
        d, _ = tree.query(np.column_stack([x, y]))
        board = np.where(d < 0.3 * size, hot, cold)
    temp[on_board] = (board + heat)[on_board]
    img = temp.reshape(H, W, n * n).mean(axis=2)
    if blur and blur > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    rng = np.random.default_rng(seed)
    if noise and noise > 0:
        img = img + rng.normal(0.0, noise, img.shape)
    if bits == 16:
        return np.clip(np.round((img + 273.15) / scale), 0, 65535).astype(np.uint16)
    return img.astype(np.float32)
