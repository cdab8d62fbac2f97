"""Synthetic infrared images of heated calibration targets, from known cameras: for the
calibration tests and for trying a set-up before building it.

A pixel's ray meets the board plane (z = 0 in the board frame); the board is warmer
than the room, its dark squares (or dots) differently so; uneven heating (a smooth
gradient over the board), optical blur and sensor noise follow.
"""
from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np
from scipy.spatial import cKDTree

from ..calibration.target import face_frames
from ..camera import Camera

__all__ = ["render_target"]

BOX_KINDS = ("box", "netbox")


def render_target(camera, spec, *, board_to_camera=None, hot=38.0, cold=30.0, ambient=22.0, gradient=4.0, blur=1.0, noise=0.05,
                  seed=0, bits=16, scale=0.04, supersample=3, wire=0.12):
    """An infrared-like image (uint16 counts of ``scale`` K, or float °C with ``bits=0``).

    ``camera`` holds K and distortion and the board's pose (x_cam = R X_board + t) unless
    ``board_to_camera=(R, t)`` is given. ``spec`` is a
    :class:`~thermocarve.calibration.target.TargetSpec`: a chessboard (dark squares
    ``cold``, light ones ``hot``), a circle grid (hot dots), a net (hot wires ``wire`` x
    pitch wide over a cold board; the wires run half a pitch beyond the outer crossings)
    or a box (a chessboard or a net on each of its two or three faces, seen from outside).
    """

    if board_to_camera is not None:
        camera = camera.with_pose(*board_to_camera)
    H, W = camera.height, camera.width
    n = max(1, int(supersample))
    xy = _sample_rays(np.asarray(camera.K, float).tobytes(), np.asarray(camera.distortion, float).tobytes(), int(W), int(H), n)
    d_cam = np.column_stack([xy, np.ones(len(xy))])
    dirs = d_cam @ camera.R  # R^T d_cam, row by row
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    origins = np.broadcast_to(camera.center, dirs.shape)
    if spec.kind in BOX_KINDS:
        temp = _box_temperatures(origins, dirs, spec, hot, cold, ambient, gradient, wire)
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            s = -origins[:, 2] / dirs[:, 2]
        X = origins + s[:, None] * dirs
        ok = np.isfinite(s) & (s > 0)
        temp = _planar_temperatures(X[:, 0], X[:, 1], ok, spec, hot, cold, ambient, gradient, wire)
    img = temp.reshape(H, W, n * n).mean(axis=2)
    if blur and blur > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    rng = np.random.default_rng(seed)
    if noise and noise > 0:
        img = img + rng.normal(0.0, noise, img.shape)
    if bits == 16:
        return np.clip(np.round((img + 273.15) / scale), 0, 65535).astype(np.uint16)
    return img.astype(np.float32)


@lru_cache(maxsize=4)
def _sample_rays(K_bytes, dist_bytes, W, H, n):
    """Undistorted normalised coordinates of n x n samples inside every pixel (pixel (0, 0)
    spans -0.5..0.5): they depend on the intrinsics only, so a sequence of views of one
    camera computes them once."""

    cam = Camera(K=np.frombuffer(K_bytes).reshape(3, 3), distortion=np.frombuffer(dist_bytes), width=W, height=H)
    offs = (np.arange(n) + 0.5) / n - 0.5
    v, u = np.mgrid[0:H, 0:W]
    shape = (H, W, n, n)
    uu = np.broadcast_to(u[:, :, None, None] + offs[None, None, None, :], shape).ravel()
    vv = np.broadcast_to(v[:, :, None, None] + offs[None, None, :, None], shape).ravel()
    xy = cam.undistort_pixels(np.column_stack([uu, vv]))
    xy.setflags(write=False)
    return xy


def _planar_temperatures(x, y, ok, spec, hot, cold, ambient, gradient, wire, kind=None):
    """Temperatures of the board plane at board coordinates (x, y) (mm); ``ok`` marks the
    rays that meet it."""
    kind = kind or spec.kind
    size = spec.size
    cols, rows = spec.cols, spec.rows
    pts = np.array([(j * size, i * size) for i in range(rows) for j in range(cols)], dtype=float)
    if kind == "acircles":
        pts = spec.object_points()[:, :2]
    lo = pts.min(axis=0) - size
    hi = pts.max(axis=0) + size
    on_board = ok & (x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1])
    temp = np.full(len(x), ambient, dtype=np.float64)
    span = np.maximum(hi - lo, 1e-9)
    heat = gradient * ((x - lo[0]) / span[0] - 0.5)  # uneven heating across the board
    if kind == "chessboard":
        dark = (np.floor(x / size) + np.floor(y / size)) % 2 == 0
        board = np.where(dark, cold, hot)
    elif kind == "net":
        half = 0.5 * wire * size
        gx, gy = x / size, y / size
        reach_x = (gx >= -0.5) & (gx <= cols - 0.5)
        reach_y = (gy >= -0.5) & (gy <= rows - 0.5)
        on_v = (np.abs(x - np.clip(np.round(gx), 0, cols - 1) * size) <= half) & reach_y  # wires along y
        on_h = (np.abs(y - np.clip(np.round(gy), 0, rows - 1) * size) <= half) & reach_x  # wires along x
        board = np.where(on_v | on_h, hot, cold)
    else:
        tree = cKDTree(pts)
        d, _ = tree.query(np.column_stack([x, y]))
        radius = 0.5 * spec.dot_diameter if getattr(spec, "dot_diameter", None) else 0.3 * size
        board = np.where(d < radius, hot, cold)
    temp[on_board] = (board + heat)[on_board]
    return temp


def _box_temperatures(origins, dirs, spec, hot, cold, ambient, gradient, wire):
    """A box seen from outside: the nearest of its faces (planes z = 0, x = 0, y = 0 in
    the box frame, each carrying its pattern) that a ray meets."""

    face_kind = "chessboard" if spec.kind == "box" else "net"
    best = np.full(len(origins), np.inf)
    temp = np.full(len(origins), ambient, dtype=np.float64)
    for origin, eu, ev, normal, extent in face_frames(spec):
        denom = dirs @ normal
        with np.errstate(divide="ignore", invalid="ignore"):
            s = ((origin - origins) @ normal) / denom
        X = origins + s[:, None] * dirs
        u = (X - origin) @ eu
        v = (X - origin) @ ev
        hit = np.isfinite(s) & (s > 0) & (u >= 0) & (u <= extent[0]) & (v >= 0) & (v <= extent[1]) & (s < best)
        m = spec.margin
        # the face's board coordinates: the pattern's first corner (or crossing) at (0, 0)
        bu, bv = u - m - (spec.size if face_kind == "chessboard" else 0.0), v - m - (spec.size if face_kind == "chessboard" else 0.0)
        t = _planar_temperatures(bu, bv, hit, spec, hot, cold, hot if face_kind == "chessboard" else cold, gradient, wire, kind=face_kind)
        temp[hit] = t[hit]
        best[hit] = s[hit]
    return temp
