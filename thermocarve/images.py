"""The one reader of image files (frames, masks, calibration pictures): OpenCV decodes,
errors name the file; :func:`image_size` reads only the header."""
from __future__ import annotations

import warnings
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, UnidentifiedImageError

from .errors import ReadError

__all__ = ["read_image", "image_size", "as_gray", "background_temperature"]

_FLAGS = {"unchanged": cv2.IMREAD_UNCHANGED, "gray": cv2.IMREAD_GRAYSCALE}


def read_image(path, *, mode="unchanged", error=ReadError, what="image"):
    """The pixels of an image file as OpenCV decodes them (``mode`` ``"unchanged"``: its
    own depth and channels, BGR order; ``"gray"``: 8-bit grey). A missing or unreadable
    file raises ``error`` (a :class:`~thermocarve.errors.ThermoCarveError`) naming the
    path and ``what`` it was to be."""
    path = Path(path)
    if not path.is_file():
        msg = f"{path}: no such file (the {what})"
        raise error(msg)
    image = cv2.imread(str(path), _FLAGS[mode])
    if image is None:
        msg = f"{path}: not an image OpenCV can read (truncated or corrupted?)"
        raise error(msg)
    return image


def image_size(path):
    """``(width, height)`` of an image file from its header (the pixels are not decoded);
    ``None`` when the file is missing or not an image."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # Pillow warns of a corrupt header: the size is then what it could read
            with Image.open(path) as im:
                return tuple(int(x) for x in im.size)
    except (OSError, UnidentifiedImageError, ValueError):
        pass
    try:
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)  # a format Pillow does not know
    except cv2.error:
        return None
    return None if image is None else (int(image.shape[1]), int(image.shape[0]))


def as_gray(image):
    """A single-channel view of an image: BGR(A) to grey, grey as it is."""
    image = np.asarray(image)
    if image.ndim == 3:
        return cv2.cvtColor(image[:, :, :3], cv2.COLOR_BGR2GRAY)
    return image


def background_temperature(frame, margin=0.05):
    """The background's temperature in a radiometric frame (H, W) °C: the median of its
    outer band (``margin`` of the smaller side), where a part framed in the middle is not."""
    frame = np.asarray(frame)
    h, w = frame.shape
    m = max(1, int(round(margin * min(h, w))))
    band = np.concatenate([frame[:m].ravel(), frame[-m:].ravel(), frame[:, :m].ravel(), frame[:, -m:].ravel()])
    return float(np.median(band))
