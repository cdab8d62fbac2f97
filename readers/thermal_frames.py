"""Thermal frames -> float32 °C array + metadata.

| extension | what | needs |
|---|---|---|
| .jpg .jpeg | FLIR radiometric JPEG (palette JPEGs are refused) | |
| .fff | FLIR FFF frame | |
| .tif .tiff | float radiometric TIFF (°C or K, declared or detected) or uint16 counts | ``scale``/``offset`` or ``preset`` for counts |
| .csv | FLIR CSV export (°C) | |
| .npy | numpy array (°C) | |
| .raw .bin | headerless float32 | ``shape=(H, W)`` |
| .png | 16-bit PNG of counts | ``scale`` (and ``offset``) or ``preset`` |

Counts to temperature: ``T = counts * scale + offset`` in K when ``unit="K"`` (the
default for counts), e.g. 0.04 K per count (``preset="flir-0.04"``) or 0.01 K
(``"flir-0.01"``).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..images import read_image
from .errors import ReadError
from .flir import raw_to_temperature, read_flir

__all__ = ["ThermalFrame", "read_thermal", "THERMAL_EXTENSIONS", "COUNT_PRESETS", "ThermalReadWarning"]

# the extensions of each family this reader handles (the format table takes them from here)
FLIR_EXTENSIONS = (".jpg", ".jpeg", ".fff")
IMAGE_EXTENSIONS = (".tif", ".tiff", ".png")
CSV_EXTENSIONS = (".csv",)
NPY_EXTENSIONS = (".npy",)
RAW_EXTENSIONS = (".raw", ".bin")
THERMAL_EXTENSIONS = FLIR_EXTENSIONS + IMAGE_EXTENSIONS + CSV_EXTENSIONS + NPY_EXTENSIONS + RAW_EXTENSIONS

# counts -> temperature presets: (scale, offset, unit of the result before conversion to °C)
COUNT_PRESETS = {
    "flir-0.04": (0.04, 0.0, "K"),  # FLIR high-gain radiometric TIFF/SEQ exports, flirpy's convention
    "flir-0.01": (0.01, 0.0, "K"),  # FLIR TLinear 0.01 K resolution (e.g. Boson/Lepton radiometric)
    "optris-0.1": (0.1, -100.0, "C"),  # Optris PI radiometric 16-bit: (counts - 1000) / 10 °C
}

MAX_PIXELS = 100_000_000


class ThermalReadWarning(UserWarning):
    """A guess was made (unit or count scale) while reading a frame."""


@dataclass
class ThermalFrame:
    temperature: np.ndarray  # float32 (H, W) °C
    metadata: dict = field(default_factory=dict)


def _finite(temp, path):
    if not np.isfinite(temp).any():
        msg = f"{path}: no finite temperature in the frame"
        raise ReadError(msg)
    return temp


def _from_counts(counts, path, scale, offset, unit, preset, source):
    if preset is not None:
        if preset not in COUNT_PRESETS:
            msg = f"{path}: unknown preset {preset!r}; known: {sorted(COUNT_PRESETS)}"
            raise ReadError(msg)
        scale, offset, unit = COUNT_PRESETS[preset]
    guessed = False
    if scale is None:
        c = counts.astype(np.float64)
        # the FLIR 0.04 K convention is the most common; fall back to 0.01 K
        for name in ("flir-0.04", "flir-0.01"):
            s, o, u = COUNT_PRESETS[name]
            t = c * s + o - (273.15 if u == "K" else 0.0)
            if -60 <= np.median(t) <= 600:
                scale, offset, unit, preset, guessed = s, o, u, name, True
                break
        if scale is None:
            msg = f"{path}: 16-bit counts with no declared scale; give scale= and offset= (or preset=)"
            raise ReadError(msg)
        warnings.warn(f"{path}: counts read with the guessed preset {preset!r} ({scale} {unit} per count); declare it to be sure",
                      ThermalReadWarning, stacklevel=3)
    unit = unit or "K"
    if unit not in ("K", "C"):
        msg = f"{path}: unit must be 'K' or 'C', got {unit!r}"
        raise ReadError(msg)
    temp = counts.astype(np.float64) * float(scale) + float(offset or 0.0)
    if unit == "K":
        temp = temp - 273.15
    return temp.astype(np.float32), {"source": source, "count_scale": float(scale), "count_offset": float(offset or 0.0),
                                     "count_unit": unit, "preset": preset, "scale_guessed": guessed}


def _float_unit(temp, path, unit):
    guessed = False
    if unit is None:
        med = float(np.nanmedian(temp))
        unit = "K" if med > 150.0 else "C"
        guessed = True
        warnings.warn(f"{path}: float frame taken as {'kelvin' if unit == 'K' else 'degrees Celsius'} (median {med:.1f}); declare unit= to be sure",
                      ThermalReadWarning, stacklevel=3)
    if unit not in ("K", "C"):
        msg = f"{path}: unit must be 'K' or 'C', got {unit!r}"
        raise ReadError(msg)
    if unit == "K":
        temp = temp - 273.15
    return temp.astype(np.float32), {"unit": unit, "unit_guessed": guessed}


def _read_csv(path):
    text = Path(path).read_bytes().decode("latin-1").replace("\r\n", "\n").replace("\r", "\n")
    rows = []
    for line in text.split("\n"):
        line = line.strip()
        if not line:
            continue
        sep = ";" if line.count(";") > line.count(",") else ","
        parts = [p.strip() for p in line.split(sep)]
        try:
            values = [float(p) for p in parts if p != ""]
        except ValueError:
            if rows:  # text after the numbers
                break
            continue  # a header line
        if values:
            rows.append(values)
    if not rows:
        msg = f"{path}: no numbers in this CSV"
        raise ReadError(msg)
    width = max(len(r) for r in rows)
    if any(len(r) != width for r in rows):
        # a leading row-label column in some exports
        msg = f"{path}: rows of different lengths ({min(len(r) for r in rows)}..{width} values)"
        raise ReadError(msg)
    return np.array(rows, dtype=np.float64)


def read_thermal(path, *, emissivity=None, reflected=None, atmospheric=None, distance=None, humidity=None,
                 window_temperature=None, window_transmission=None, unit=None, scale=None, offset=None, preset=None,
                 shape=None, dtype="float32"):
    """Read a thermal frame as °C.

    Radiometric overrides (FLIR files): ``emissivity``, ``reflected`` (°C),
    ``atmospheric`` (°C), ``distance`` (m), ``humidity`` (0..1), ``window_temperature``
    (°C), ``window_transmission``. Float frames: ``unit`` ('C' or 'K'; guessed with a
    warning when absent). Counts: ``scale``, ``offset``, ``unit`` or ``preset``.
    Headerless raw: ``shape=(H, W)``, ``dtype``.

    Raises :class:`ReadError` naming the path.
    """

    path = Path(path)
    if not path.is_file():
        msg = f"{path}: no such file"
        raise ReadError(msg)
    ext = path.suffix.lower()
    meta = {"path": str(path)}
    overrides = {
        "emissivity": emissivity, "reflected_temperature": reflected, "atmospheric_temperature": atmospheric,
        "object_distance": distance, "relative_humidity": humidity, "window_temperature": window_temperature,
        "window_transmission": window_transmission,
    }
    if ext in FLIR_EXTENSIONS:
        frame = read_flir(path)
        try:
            temp = raw_to_temperature(frame.raw, frame.params, **overrides)
        except ValueError as exc:
            msg = f"{path}: {exc}"
            raise ReadError(msg) from exc
        params = dict(frame.params)
        params.update({k: float(v) for k, v in overrides.items() if v is not None})
        meta.update(format="FLIR R-JPEG" if ext != ".fff" else "FLIR FFF", radiometric=params, **frame.metadata)
        meta["raw"] = frame.raw
        return ThermalFrame(_finite(temp, path), meta)
    if any(v is not None for v in overrides.values()):
        msg = f"{path}: radiometric overrides apply to FLIR files only; this {ext} frame already holds temperatures"
        raise ReadError(msg)
    if ext in IMAGE_EXTENSIONS:
        data = read_image(path, what="thermal frame")
        if data.ndim != 2:
            msg = f"{path}: a radiometric frame has one channel, this image has {data.shape[2]} (a colour-mapped picture is not temperatures)"
            raise ReadError(msg)
        if data.dtype in (np.float32, np.float64):
            temp, info = _float_unit(data.astype(np.float64), path, unit)
            meta.update(format="float TIFF" if ext != ".png" else "float PNG", **info)
        elif data.dtype == np.uint16:
            temp, info = _from_counts(data, path, scale, offset, unit, preset, "16-bit counts")
            meta.update(format=("16-bit TIFF" if ext != ".png" else "16-bit PNG"), **info)
        elif ext == ".png" and data.dtype == np.uint8:
            msg = f"{path}: an 8-bit PNG holds no radiometric counts (use a 16-bit PNG with a declared scale)"
            raise ReadError(msg)
        else:
            msg = f"{path}: unsupported sample type {data.dtype}"
            raise ReadError(msg)
        return ThermalFrame(_finite(temp, path), meta)
    if ext in CSV_EXTENSIONS:
        values = _read_csv(path)
        temp, info = _float_unit(values, path, unit or "C")
        meta.update(format="CSV export", **info)
        return ThermalFrame(_finite(temp, path), meta)
    if ext in NPY_EXTENSIONS:
        try:
            values = np.load(path, allow_pickle=False)
        except (ValueError, OSError, EOFError) as exc:
            msg = f"{path}: not a readable .npy file: {exc}"
            raise ReadError(msg) from exc
        if values.ndim != 2 or values.dtype.kind not in "fiu":
            msg = f"{path}: a frame must be a 2-D numeric array, got {values.dtype} {values.shape}"
            raise ReadError(msg)
        temp, info = _float_unit(values.astype(np.float64), path, unit or "C")
        meta.update(format="npy", **info)
        return ThermalFrame(_finite(temp, path), meta)
    if ext in RAW_EXTENSIONS:
        if shape is None:
            msg = f"{path}: a headerless raw frame needs shape=(height, width)"
            raise ReadError(msg)
        h, w = (int(x) for x in shape)
        dt = np.dtype(dtype)
        if h <= 0 or w <= 0 or h * w > MAX_PIXELS:
            msg = f"{path}: absurd shape {shape}"
            raise ReadError(msg)
        size = path.stat().st_size
        if size != h * w * dt.itemsize:
            msg = f"{path}: {size} bytes, but {h}x{w} {dt} needs {h * w * dt.itemsize}"
            raise ReadError(msg)
        values = np.fromfile(path, dtype=dt).reshape(h, w)
        temp, info = _float_unit(values.astype(np.float64), path, unit or "C")
        meta.update(format="raw", **info)
        return ThermalFrame(_finite(temp, path), meta)
    msg = f"{path}: unknown thermal frame extension {ext!r}; known: {', '.join(THERMAL_EXTENSIONS)}"
    raise ReadError(msg)
