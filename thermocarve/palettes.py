"""Colour-mapped thermal pictures turned back into a monotonic intensity: for the
geometry of calibration only (a palette picture's pixels are not temperatures).

A picture whose colours lie on one of the usual thermal palettes (matplotlib's inferno,
magma, plasma, viridis, turbo, jet, hot, afmhot, gist_heat, bone, gray and their
reversals cover the cameras' rainbow, white-hot and iron-like ones only in part) is read
back as each pixel's position along the palette; any other picture is used as grey."""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["PALETTES", "picture_intensity"]

PALETTES = ("inferno", "magma", "plasma", "viridis", "turbo", "jet", "hot", "afmhot", "gist_heat", "bone", "rainbow")
MATCH_RGB = 12.0  # the median distance (0-255 RGB) within which a picture is on a palette


def _table(name):
    from matplotlib import colormaps  # slow to import, and used only here

    return np.asarray(colormaps[name](np.linspace(0.0, 1.0, 256))[:, :3] * 255.0)


def picture_intensity(bgr, *, palettes=PALETTES):
    """``(intensity float32 0..255, palette name or "grey")`` of a BGR picture."""
    bgr = np.asarray(bgr)
    if bgr.ndim == 2:
        return bgr.astype(np.float32), "grey"
    rgb = bgr[..., :3][..., ::-1].reshape(-1, 3).astype(np.float64)
    spread = float(np.median(np.ptp(rgb, axis=1)))
    if spread < 3.0:  # a grey picture stored with three channels
        return rgb.mean(axis=1).reshape(bgr.shape[:2]).astype(np.float32), "grey"
    sample = rgb[np.random.default_rng(0).choice(len(rgb), min(len(rgb), 20000), replace=False)]
    best = None
    for name in palettes:
        tree = cKDTree(_table(name))
        d, _ = tree.query(sample)
        score = float(np.median(d))
        if best is None or score < best[0]:
            best = (score, name, tree)
    if best is None or best[0] > MATCH_RGB:
        grey = 0.299 * rgb[:, 0] + 0.587 * rgb[:, 1] + 0.114 * rgb[:, 2]
        return grey.reshape(bgr.shape[:2]).astype(np.float32), "grey"
    _, index = best[2].query(rgb)
    return index.reshape(bgr.shape[:2]).astype(np.float32), best[1]
