"""The one reader of image files (frames, masks, calibration pictures): OpenCV decodes,
errors name the file; :func:`image_size` reads only the header."""
from __future__ import annotations

import warnings
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, UnidentifiedImageError

from .errors import ReadError

__all__ = ["read_image", "image_size", "as_gray", "background_temperature", "median64", "pixel_box", "box_slices"]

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


def median64(values):
    """``np.median`` of ``values`` taken as float64, to the bit, without their float64
    copy: the middle order statistics selected in the values' own real dtype (the
    conversion to float64 keeps their order), then averaged in float64 as numpy's median
    averages them. NaN where a value is NaN or there is none. A float32 frame's 250 k
    background pixels: 0.6 ms against 1.2 ms."""
    a = np.asarray(values).reshape(-1)
    n = a.size
    if n == 0 or (a.dtype.kind == "f" and np.isnan(a).any()):
        return float("nan")
    h = n // 2
    if n % 2:
        return float(np.float64(np.partition(a, h)[h]))
    p = np.partition(a, [h - 1, h])
    return float((np.float64(p[h - 1]) + np.float64(p[h])) / 2.0)


def background_temperature(frame, margin=0.05):
    """The background's temperature in a radiometric frame (H, W) °C: the median of its
    outer band (``margin`` of the smaller side), where a part framed in the middle is not."""
    frame = np.asarray(frame)
    h, w = frame.shape
    m = max(1, int(round(margin * min(h, w))))
    band = np.concatenate([frame[:m].ravel(), frame[-m:].ravel(), frame[:, :m].ravel(), frame[:, -m:].ravel()])
    return float(np.median(band))


def pixel_box(mask):
    """``(count, (u_min, v_min, u_max, v_max))`` of a boolean (H, W) mask's pixels (OpenCV's
    pixel count and bounding rectangle; the corners inclusive), ``(0, None)`` for none."""
    m = np.ascontiguousarray(mask, dtype=bool).view(np.uint8)
    count = int(cv2.countNonZero(m))
    if not count:
        return 0, None
    u, v, w, h = cv2.boundingRect(m)
    return count, (int(u), int(v), int(u + w - 1), int(v + h - 1))


def box_slices(box, grow, shape):
    """The ``(rows, columns)`` slices of a :func:`pixel_box` grown by ``grow`` pixels each
    way, within an image of ``shape`` (H, W)."""
    h, w = shape[:2]
    return slice(max(box[1] - grow, 0), min(box[3] + grow + 1, h)), slice(max(box[0] - grow, 0), min(box[2] + grow + 1, w))
