"""The one reader of image files (frames, masks, calibration pictures): OpenCV decodes,
errors name the file; :func:`image_size` reads only the header. A plain TIFF (one page of
one uncompressed 8, 16 or 32-bit channel: what thermal frames are stored as) is read by
tifffile, four to six times faster than OpenCV's decoder and the same pixels; every other
file goes to OpenCV."""
from __future__ import annotations

import warnings
from pathlib import Path

import cv2
import numpy as np
import tifffile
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
    image = _plain_tiff(path, read=True) if mode == "unchanged" else None
    if image is None:
        image = cv2.imread(str(path), _FLAGS[mode])
    if image is None:
        msg = f"{path}: not an image OpenCV can read (truncated or corrupted?)"
        raise error(msg)
    return image


def image_size(path):
    """``(width, height)`` of an image file from its header (the pixels are not decoded);
    ``None`` when the file is missing or not an image."""
    plain = _plain_tiff(path, read=False)
    if plain is not None:
        return plain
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


_PLAIN_TIFF_TYPES = (np.uint8, np.uint16, np.int16, np.float32)  # (as OpenCV gives them unchanged)


def _plain_tiff(path, *, read):
    """A plain TIFF's pixels (``read``) or ``(width, height)``, by tifffile; ``None`` for any
    other file, or a TIFF that is not plain (pages, channels, compression, an orientation,
    an odd type) or whose strips lie beyond the file's end: OpenCV then decides."""
    if Path(path).suffix.lower() not in (".tif", ".tiff"):
        return None
    try:
        with tifffile.TiffFile(path) as tif:
            if len(tif.pages) != 1:
                return None
            page = tif.pages[0]
            plain = (
                page.compression == 1 and page.samplesperpixel == 1 and page.ndim == 2 and page.dtype in _PLAIN_TIFF_TYPES
                and int(page.tags.valueof("Orientation", 1)) == 1 and page.dataoffsets and page.databytecounts
                and max(o + c for o, c in zip(page.dataoffsets, page.databytecounts)) <= tif.filehandle.size
                and sum(page.databytecounts) >= page.size * page.dtype.itemsize
            )
            if not plain:
                return None
            if not read:
                return int(page.shape[1]), int(page.shape[0])
            return np.ascontiguousarray(page.asarray())
    except Exception:  # a file tifffile cannot read: OpenCV's verdict instead
        return None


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
