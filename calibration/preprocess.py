"""Infrared frames made ready for target detection.

A heated target's images have weak, uneven contrast and blur; :func:`preprocess`
normalises them (16-bit, float or 8-bit), flattens uneven heating by subtracting a
large-scale blur, raises local contrast (CLAHE) and takes either polarity.
"""
from __future__ import annotations

import cv2
import numpy as np

__all__ = ["preprocess", "local_contrast", "wide_blur"]


WIDE_BLUR_SIGMA = 8.0  # a Gaussian blur at least twice this wide is made on a reduced image


def wide_blur(image, sigma):
    """A Gaussian blur of ``sigma`` px (float64 out) for the large scales of uneven heating
    and a square's local mean. From ``2 * WIDE_BLUR_SIGMA`` on it is made on the image
    reduced by a power of two ``f`` (area averaging), blurred there by what is left of
    ``sigma`` (the averaging's and the bilinear enlargement's own spread taken off) and
    enlarged back: the same blur within a few tenths of a percent of the blurred field's
    own variation, at a small part of the cost (a 640x480 frame at 64 px: 40 -> 1 ms)."""
    f = np.asarray(image, dtype=np.float32)
    factor = 2 ** int(np.floor(np.log2(sigma / WIDE_BLUR_SIGMA))) if sigma >= 2 * WIDE_BLUR_SIGMA else 1
    h, w = f.shape
    if factor == 1 or min(h, w) < 4 * factor:
        return cv2.GaussianBlur(f, (0, 0), sigma).astype(np.float64)
    # the border reflected as GaussianBlur reflects it (BORDER_REFLECT_101), as far as its
    # kernel reaches (4 sigma), and the size made a multiple of the factor
    pad = factor * int(np.ceil(4.0 * sigma / factor))
    padded = cv2.copyMakeBorder(f, pad, pad + (-h) % factor, pad, pad + (-w) % factor, cv2.BORDER_REFLECT_101)
    small = cv2.resize(padded, (padded.shape[1] // factor, padded.shape[0] // factor), interpolation=cv2.INTER_AREA)
    # variances in full-resolution px^2: the area average (f^2 - 1) / 12, the bilinear enlargement f^2 / 6
    rest = np.sqrt(max(sigma**2 - (factor**2 - 1) / 12.0 - factor**2 / 6.0, 1.0)) / factor
    small = cv2.GaussianBlur(small, (0, 0), rest)
    big = cv2.resize(small, (padded.shape[1], padded.shape[0]), interpolation=cv2.INTER_LINEAR)
    return big[pad : pad + h, pad : pad + w].astype(np.float64)


def preprocess(image, *, flatten_sigma=None, clahe=True, invert=False, reduced_blur=False):
    """An 8-bit image with usable contrast from any infrared frame (uint8/uint16/float).

    Robust normalisation (0.5 and 99.5 percentiles), flattening of uneven heating
    (subtract a Gaussian blur of ``flatten_sigma`` px, default a tenth of the image;
    ``reduced_blur``: by :func:`wide_blur`, which the chessboard's sector-based detector
    does not tell from it, while the thresholds of the net's and the dots' detectors may
    tip on a frame), CLAHE, optional inversion (polarity).
    """

    img = np.asarray(image)
    if img.ndim == 3:
        img = img.mean(axis=2)
    f = img.astype(np.float64)
    if not np.isfinite(f).all():
        f = np.where(np.isfinite(f), f, np.nanmedian(f))
    sigma = flatten_sigma if flatten_sigma is not None else max(img.shape) / 10.0
    if sigma and sigma > 0:
        f = f - (wide_blur(f, sigma) if reduced_blur else cv2.GaussianBlur(f, (0, 0), sigma)) + f.mean()
    lo, hi = np.percentile(f, [0.5, 99.5])
    u8 = np.clip((f - lo) / max(hi - lo, 1e-12) * 255.0, 0, 255).astype(np.uint8)
    if clahe:
        u8 = local_contrast(u8)
    if invert:
        u8 = 255 - u8
    return u8


def local_contrast(u8):
    """:func:`preprocess`'s local contrast (CLAHE) of an 8-bit frame: ``preprocess(image)`` is
    ``local_contrast(preprocess(image, clahe=False))``."""
    return cv2.createCLAHE(clipLimit=2.0, tileGridSize=(8, 8)).apply(u8)
