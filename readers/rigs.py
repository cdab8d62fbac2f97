"""Camera-rig importers: other tools' calibration files to a ThermoCarve scan folder.

``import_rig(format, file, images_dir, out_dir)`` writes ``scan.json`` and copies the
images into ``out_dir/frames``. Formats: ``middlebury`` (``*_par.txt``: a count line,
then ``name k11..k33 r11..r33 t1 t2 t3`` per image).
"""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from ..camera import is_rotation
from ..scan import Intrinsics, Scan, View, save_scan

__all__ = ["ReadError", "read_middlebury_par", "import_rig", "RIG_FORMATS"]


class ReadError(ValueError):
    """A file that cannot be read; the message names the path and what is wrong."""


def read_middlebury_par(path):
    """Parse a Middlebury ``*_par.txt``: list of ``(image name, K (3, 3), R (3, 3), t (3,))``."""
    path = Path(path)
    try:
        lines = [ln.split() for ln in path.read_text(encoding="utf-8").splitlines() if ln.strip()]
    except (OSError, UnicodeDecodeError) as exc:
        msg = f"{path}: cannot read: {exc}"
        raise ReadError(msg) from exc
    if not lines:
        msg = f"{path}: empty file"
        raise ReadError(msg)
    try:
        count = int(lines[0][0])
    except ValueError as exc:
        msg = f"{path}: line 1 must be the number of images, got {' '.join(lines[0])!r}"
        raise ReadError(msg) from exc
    rows = lines[1:]
    if len(rows) != count:
        msg = f"{path}: line 1 announces {count} images but {len(rows)} lines follow"
        raise ReadError(msg)
    out = []
    for n, row in enumerate(rows, start=2):
        if len(row) != 22:
            msg = f"{path}: line {n}: expected an image name and 21 numbers, got {len(row)} fields"
            raise ReadError(msg)
        try:
            values = np.array([float(x) for x in row[1:]])
        except ValueError as exc:
            msg = f"{path}: line {n}: not a number: {exc}"
            raise ReadError(msg) from exc
        if not np.all(np.isfinite(values)):
            msg = f"{path}: line {n}: non-finite value"
            raise ReadError(msg)
        K, R, t = values[:9].reshape(3, 3), values[9:18].reshape(3, 3), values[18:]
        if not is_rotation(R, tol=1e-5):
            msg = f"{path}: line {n}: R is not a rotation matrix"
            raise ReadError(msg)
        out.append((row[0], K, R, t))
    return out


def _image_size(path):
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        msg = f"{path}: missing or unreadable image"
        raise ReadError(msg)
    return img.shape[1], img.shape[0]


def import_rig(fmt, file, images_dir, out_dir, *, name=None, modality="visual", length_unit=None, views=None):
    """Write a scan folder from a rig file.

    Parameters
    ----------
    fmt : one of :data:`RIG_FORMATS`.
    file : the rig file. images_dir : where its images are.
    out_dir : the new scan folder (images are copied to ``frames/``).
    views : optional list of image names to import (e.g. the good-silhouette list).
    length_unit : the unit of the file's translations (middlebury: metres).

    Returns the path of ``scan.json``.
    """
    if fmt not in RIG_FORMATS:
        msg = f"unknown rig format {fmt!r}; known: {sorted(RIG_FORMATS)}"
        raise ValueError(msg)
    entries = RIG_FORMATS[fmt](file)
    if views is not None:
        wanted = set(views)
        entries = [e for e in entries if e[0] in wanted]
        if not entries:
            msg = f"none of the requested views are in {file}"
            raise ReadError(msg)
    images_dir, out = Path(images_dir), Path(out_dir)
    (out / "frames").mkdir(parents=True, exist_ok=True)
    cameras, scan_views = {}, []
    for index, (image, K, R, t) in enumerate(entries):
        src = images_dir / image
        w, h = _image_size(src)
        key = None
        for cname, intr in cameras.items():
            if intr.width == w and intr.height == h and np.allclose(intr.K, K):
                key = cname
        if key is None:
            key = f"cam{len(cameras)}"
            cameras[key] = Intrinsics(modality, w, h, K, np.zeros(5))
        dst = out / "frames" / Path(image).name
        shutil.copyfile(src, dst)
        scan_views.append(View(Path(image).stem, f"frames/{dst.name}", key, R, t, float(index), 0, None))
    unit = length_unit or {"middlebury": "m"}.get(fmt, "mm")
    scan = Scan(name=name or Path(file).stem, cameras=cameras, views=scan_views, root=out,
                units={"length": unit, "temperature": "degC", "time": "s"})
    return save_scan(scan, out)


RIG_FORMATS = {"middlebury": read_middlebury_par}
