"""FLIR radiometric sequences (``.seq``, and ``.csq`` whose frames' raw images are
JPEG-LS compressed, decoded with imagecodecs): a stack of FFF records, one per frame, each
with its raw image, its camera calibration and its capture time; read with the FFF
parser of :mod:`.flir` frame by frame.

A frame's FFF record holds a directory of its own records; the next frame's record
starts after the last of them (on the next ``FFF\\0`` magic: writers pad between frames).
"""
from __future__ import annotations

import datetime as dt
import struct
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ReadError, read_file_bytes
from .flir import parse_fff, raw_to_temperature

__all__ = ["read_seq", "ThermalSequence"]

MAGIC = b"FFF\x00"


@dataclass
class ThermalSequence:
    """``temperatures`` (n, H, W) float32 °C, ``times`` (n,) seconds from the first
    frame's capture time, and each frame's metadata (``capture_time`` and the
    radiometric parameters)."""

    temperatures: np.ndarray
    times: np.ndarray
    metadata: list


def _frame_end(data, start, path):
    """Where the FFF record starting at ``start`` ends (past its last directory entry)."""
    endian = ">"
    version = struct.unpack_from(">i", data, start + 0x14)[0]
    if not 100 <= version < 1000:
        endian = "<"
    dir_offset = struct.unpack_from(endian + "i", data, start + 0x18)[0]
    dir_count = struct.unpack_from(endian + "i", data, start + 0x1C)[0]
    if not (0 < dir_count <= 4096 and 0 <= dir_offset and start + dir_offset + 32 * dir_count <= len(data)):
        msg = f"{path}: frame at byte {start}: its FFF directory is out of bounds (a cut-short file?)"
        raise ReadError(msg)
    end = start + dir_offset + 32 * dir_count
    for i in range(dir_count):
        e = start + dir_offset + 32 * i
        offset, length = struct.unpack_from(endian + "ii", data, e + 0x0C)
        if length > 0:
            end = max(end, start + offset + length)
    if end > len(data):
        msg = f"{path}: frame at byte {start} needs {end - start} bytes, the file has {len(data) - start} left (a cut-short file?)"
        raise ReadError(msg)
    return end


def read_seq(path, **overrides):
    """Every frame of a FLIR ``.seq`` or ``.csq`` as temperatures (°C) with its capture time;
    ``overrides`` as for :func:`~.flir.raw_to_temperature` (emissivity, reflected, ...).
    A file cut short in its last frame keeps the complete frames, with a warning."""
    path = Path(path)
    data = read_file_bytes(path)
    if not data.startswith(MAGIC):
        msg = f"{path}: not a FLIR sequence (no FFF record at its start)"
        raise ReadError(msg)
    frames, metas, start = [], [], 0
    while start != -1 and start < len(data):
        try:
            end = _frame_end(data, start, path)
            frame = parse_fff(data[start:end], f"{path} (frame {len(frames) + 1})")
        except (ReadError, struct.error) as exc:
            if not frames:
                raise ReadError(str(exc)) from exc
            warnings.warn(f"{path}: frame {len(frames) + 1} is incomplete ({exc}); the {len(frames)} complete frames before it are read",
                          UserWarning, stacklevel=2)
            break
        frames.append(raw_to_temperature(frame.raw, frame.params, **overrides))
        metas.append({**frame.metadata, "radiometric": dict(frame.params)})
        start = data.find(MAGIC, end)
    stamps = [m.get("capture_time") for m in metas]
    if all(stamps):
        t0 = dt.datetime.fromisoformat(stamps[0])
        times = np.array([(dt.datetime.fromisoformat(s) - t0).total_seconds() for s in stamps])
    else:
        times = np.full(len(frames), np.nan)
    return ThermalSequence(np.stack(frames).astype(np.float32), times, metas)
