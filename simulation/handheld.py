"""Synthetic frames of a heated chessboard held by a person, with the difficulties of real
hand-held thermal calibration pictures: low and uneven contrast, a blurred board, the
person's warm body behind it, a warm hand over part of it, strong vignetting, 16-bit
counts. For the calibration tests and benchmark, from known cameras."""
from __future__ import annotations

import cv2
import numpy as np

from ..camera import look_at
from .target_renderer import render_target

__all__ = ["render_handheld", "handheld_poses"]


def _board_outline(camera, spec, R, t, n=24):
    """The board's outline in the image (one square beyond the outer corners), as a
    polygon of ``4 n`` points that follows the lens' distortion."""
    s = spec.size
    lo = np.array([-s, -s])
    hi = np.array([spec.cols * s, spec.rows * s])
    u = np.linspace(0.0, 1.0, n, endpoint=False)
    edges = [np.column_stack([lo[0] + (hi[0] - lo[0]) * u, np.full(n, lo[1])]),
             np.column_stack([np.full(n, hi[0]), lo[1] + (hi[1] - lo[1]) * u]),
             np.column_stack([hi[0] - (hi[0] - lo[0]) * u, np.full(n, hi[1])]),
             np.column_stack([np.full(n, lo[0]), hi[1] - (hi[1] - lo[1]) * u])]
    xy = np.vstack(edges)
    return camera.with_pose(R, t).project(np.column_stack([xy, np.zeros(len(xy))]))


def render_handheld(camera, spec, pose, *, seed=0, polarity="hot-light", contrast=2.0, board=30.0, ambient=22.0, body=33.0,
                    hand=None, vignetting=4.0, gradient=6.0, blur=1.6, noise=0.08, scale=0.01):
    """A uint16 frame (counts of ``scale`` K) of a chessboard at ``pose`` = ``(R, t)``
    (board to camera), held in front of a warm body.

    ``polarity``: ``"hot-light"`` (the light squares warmer) or ``"hot-dark"`` (the other
    way). ``contrast``: the squares' temperature difference (K) about ``board`` °C.
    ``hand``: ``None`` or the board coordinates (mm, in the board's plane) of a warm
    hand's centre; its radius is 1.3 squares, with an arm away from the board.
    ``vignetting``: K darker in the corners than in the centre.
    """
    R, t = pose
    hot, cold = board + 0.5 * contrast, board - 0.5 * contrast
    if polarity == "hot-dark":
        hot, cold = cold, hot
    elif polarity != "hot-light":
        msg = f"polarity must be 'hot-light' or 'hot-dark', got {polarity!r}"
        raise ValueError(msg)
    img = render_target(camera, spec, board_to_camera=(R, t), hot=hot, cold=cold, ambient=ambient, gradient=gradient, blur=0.0, noise=0.0,
                        bits=0, seed=seed).astype(np.float64)
    H, W = img.shape
    on_board = np.zeros((H, W), np.uint8)
    cv2.fillPoly(on_board, [np.round(_board_outline(camera, spec, R, t) * 8).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=3)
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    rng = np.random.default_rng(seed)
    # the person behind the board: a warm torso and head, soft-edged, with a little texture
    cx, cy = W * (0.5 + rng.uniform(-0.1, 0.1)), H * (0.75 + rng.uniform(-0.05, 0.05))
    torso = np.exp(-(((u - cx) / (0.32 * W)) ** 2 + ((v - cy) / (0.45 * H)) ** 2) ** 2)
    head = np.exp(-(((u - cx) / (0.09 * W)) ** 2 + ((v - cy + 0.62 * H) / (0.12 * H)) ** 2) ** 2)
    person = np.clip(torso + head, 0, 1) * (body - ambient)
    person += cv2.GaussianBlur(rng.normal(0, 0.6, (H, W)), (0, 0), 6.0) * (person > 0.5)
    background = ambient + person
    img = np.where(on_board > 0, img, background)
    if hand is not None:
        centre = camera.with_pose(R, t).project(np.array([[hand[0], hand[1], 0.0]]))[0]
        radius = 1.3 * spec.size * camera.K[0, 0] / float(np.linalg.norm(np.asarray(t)))
        d_hand = np.hypot(u - centre[0], v - centre[1]) / radius
        # the forearm from the hand away from the board, to the frame's edge
        middle = camera.with_pose(R, t).project(np.array([[0.5 * (spec.cols - 1) * spec.size, 0.5 * (spec.rows - 1) * spec.size, 0.0]]))[0]
        direction = (centre - middle) / max(float(np.linalg.norm(centre - middle)), 1e-9)
        along = (u - centre[0]) * direction[0] + (v - centre[1]) * direction[1]
        across = np.abs(-(u - centre[0]) * direction[1] + (v - centre[1]) * direction[0])
        arm = (along > 0) & (across < 0.7 * radius)
        cover = np.clip(1.5 - d_hand, 0, 1) + arm * 1.0
        cover = cv2.GaussianBlur(np.clip(cover, 0, 1), (0, 0), 1.5)
        img = img * (1 - cover) + 34.5 * cover
    if blur and blur > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    r2 = ((u - 0.5 * W) ** 2 + (v - 0.5 * H) ** 2) / (0.25 * (W * W + H * H))
    img = img - vignetting * r2
    if noise and noise > 0:
        img = img + rng.normal(0.0, noise, img.shape)
    return np.clip(np.round((img + 273.15) / scale), 0, 65535).astype(np.uint16)


def handheld_poses(camera, spec, n, *, seed=0, distance=(700, 1000), tilt_deg=35.0):
    """``n`` board poses ``(R, t)`` (board to camera) of a board held in front of the
    camera as a calibration guide asks: tilted by up to ``tilt_deg`` about each axis in
    turn (both ways, then diagonally), and moved over the frame (the whole board in
    view)."""
    rng = np.random.default_rng(seed)
    pts = spec.object_points()
    c = pts.mean(axis=0)
    a = float(tilt_deg)
    plan = [(a, 0), (-a, 0), (0, a), (0, -a), (0.7 * a, 0.7 * a), (-0.7 * a, 0.7 * a), (0.7 * a, -0.7 * a), (-0.7 * a, -0.7 * a)]
    out = []
    tries = 0
    while len(out) < n:
        tries += 1
        if tries > 10000:
            msg = f"no pose keeps the board in view at {distance} mm"
            raise ValueError(msg)
        ax, ay = plan[len(out) % len(plan)]
        d = rng.uniform(*distance)
        ax, ay = np.deg2rad(ax + rng.normal(0, 3)), np.deg2rad(ay + rng.normal(0, 3))
        eye = c + np.array([d * np.sin(ay) * np.cos(ax), d * np.sin(ax), -d * np.cos(ay) * np.cos(ax)])
        spread = np.array([camera.width / camera.K[0, 0], camera.height / camera.K[1, 1]]) * d
        shift = rng.uniform(-0.3, 0.3, 2) * spread
        R, t = look_at(eye, c + np.array([shift[0], shift[1], 0.0]), up=(0, -1, 0))
        uv = camera.with_pose(R, t).project(pts)
        m = 0.6 * spec.size * camera.K[0, 0] / d
        if ((uv[:, 0] > m) & (uv[:, 0] < camera.width - m) & (uv[:, 1] > m) & (uv[:, 1] < camera.height - m)).all():
            out.append((R, t))
    return out
