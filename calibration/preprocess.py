"""Infrared frames made ready for target detection.

A heated target's images have weak, uneven contrast and blur; :func:`preprocess`
normalises them (16-bit, float or 8-bit), flattens uneven heating by subtracting a
large-scale blur, raises local contrast (CLAHE) and takes either polarity.
"""
from __future__ import annotations

import cv2
import numpy as np

__all__ = ["preprocess"]


def preprocess(image, *, flatten_sigma=None, clahe=True, invert=False):
    """An 8-bit image with usable contrast from any infrared frame (uint8/uint16/float).

    Robust normalisation (0.5 and 99.5 percentiles), flattening of uneven heating
    (subtract a Gaussian blur of ``flatten_sigma`` px, default a tenth of the image),
    CLAHE, optional inversion (polarity).
    """

    img = np.asarray(image)
    if img.ndim == 3:
        img = img.mean(axis=2)
    f = img.astype(np.float64)
    if not np.isfinite(f).all():
        f = np.where(np.isfinite(f), f, np.nanmedian(f))
    sigma = flatten_sigma if flatten_sigma is not None else max(img.shape) / 10.0
    if sigma and sigma > 0:
        f = f - cv2.GaussianBlur(f, (0, 0), sigma) + f.mean()
    lo, hi = np.percentile(f, [0.5, 99.5])
    u8 = np.clip((f - lo) / max(hi - lo, 1e-12) * 255.0, 0, 255).astype(np.uint8)
    if clahe:
        u8 = cv2.createCLAHE(clipLimit=2.0, tileGridSize=(8, 8)).apply(u8)
    if invert:
        u8 = 255 - u8
    return u8
