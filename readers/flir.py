"""FLIR radiometric JPEG (R-JPEG) and FFF frames: the embedded raw image and the
radiometric parameters, converted to °C with the Planck constants.

Format (as documented by ExifTool's FLIR module): an R-JPEG carries an FFF file split
over APP1 segments that start with ``FLIR\\0``; an FFF file has a 64-byte header
("FFF\\0", creator, version, directory offset and count) and a directory of 32-byte
entries (type, subtype, version, id, offset, length, ...). Record 0x01 (RawData) holds
the raw counts (16-bit values, a TIFF, or a byte-swapped 16-bit PNG); record 0x20
(CameraInfo) holds emissivity, distances, temperatures (K), humidity and the Planck
constants R1, B, F, O, R2 and the atmospheric transmission constants.

Raw to temperature follows the standard FLIR formula (as in Thermimage's raw2temp):
the object signal is the raw signal less the reflected, atmospheric and window
contributions, each attenuated by emissivity and transmissions, then
``T = B / ln(R1 / (R2 (S + O)) + F) - 273.15``.
"""
from __future__ import annotations

import datetime as _dt
import struct
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from .errors import ReadError, read_file_bytes

__all__ = ["FlirFrame", "read_flir", "parse_fff", "extract_fff_from_jpeg", "raw_to_temperature", "RADIOMETRIC_KEYS"]

RADIOMETRIC_KEYS = (
    "emissivity", "object_distance", "reflected_temperature", "atmospheric_temperature", "window_temperature",
    "window_transmission", "relative_humidity",
)

MAX_DIM = 16384


@dataclass
class FlirFrame:
    raw: np.ndarray  # uint16 counts (H, W)
    params: dict  # radiometric parameters (°C, m, 0..1) and the Planck constants
    metadata: dict = field(default_factory=dict)  # camera model, serial, capture time, ...


def _u(fmt, data, offset, endian, path, what):
    size = struct.calcsize(fmt)
    if offset < 0 or offset + size > len(data):
        msg = f"{path}: truncated FLIR data ({what} at byte {offset} is past the end)"
        raise ReadError(msg)
    return struct.unpack_from(endian + fmt, data, offset)[0]


def extract_fff_from_jpeg(data, path="<bytes>"):
    """Concatenate the FLIR APP1 segments of a JPEG into the FFF data (bytes)."""
    if data[:2] != b"\xff\xd8":
        msg = f"{path}: not a JPEG file"
        raise ReadError(msg)
    pos = 2
    chunks = {}
    n = len(data)
    while pos + 4 <= n:
        if data[pos] != 0xFF:
            msg = f"{path}: corrupted JPEG (no marker at byte {pos})"
            raise ReadError(msg)
        marker = data[pos + 1]
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
            pos += 2
            continue
        if marker == 0xDA or marker == 0xD9:  # start of scan / end: no more metadata segments
            break
        length = struct.unpack_from(">H", data, pos + 2)[0]
        if length < 2 or pos + 2 + length > n:
            msg = f"{path}: truncated JPEG segment at byte {pos}"
            raise ReadError(msg)
        segment = data[pos + 4 : pos + 2 + length]
        if marker == 0xE1 and segment[:5] == b"FLIR\x00" and len(segment) >= 8:
            index = segment[6]
            chunks[index] = segment[8:]
        pos += 2 + length
    if not chunks:
        msg = (
            f"{path}: no FLIR radiometric data in this JPEG: it is a colour-mapped (palette) picture, "
            "whose pixels are not temperatures; export the radiometric JPEG or the raw data from the camera"
        )
        raise ReadError(msg)
    return b"".join(chunks[k] for k in sorted(chunks))


def _decode_raw(blob, width, height, endian, path):
    if blob[:8] == b"\x89PNG\r\n\x1a\n":
        img = cv2.imdecode(np.frombuffer(blob, np.uint8), cv2.IMREAD_UNCHANGED)
        if img is None or img.dtype != np.uint16:
            msg = f"{path}: the embedded raw PNG cannot be decoded as 16-bit"
            raise ReadError(msg)
        return img.byteswap()  # FLIR writes the PNG's 16-bit samples in the wrong byte order
    if blob[:4] == b"\xff\xd8\xff\xf7" or (blob[:4] == b"\xff\xd8\xff\xe8" and blob[6:11] == b"SPIFF"):
        # JPEG-LS (its frame header first, as FLIR's .csq writes it, or a SPIFF header first)
        try:
            import imagecodecs
        except ImportError as exc:
            msg = f"{path}: JPEG-LS compressed frames (a .csq sequence) need imagecodecs: pip install imagecodecs"
            raise ReadError(msg) from exc
        try:
            img = np.asarray(imagecodecs.jpegls_decode(blob))
        except Exception as exc:
            msg = f"{path}: the JPEG-LS frame cannot be decoded ({exc})"
            raise ReadError(msg) from exc
        if img.shape != (height, width):
            msg = f"{path}: the JPEG-LS frame is {img.shape[1]}x{img.shape[0]}, the record says {width}x{height}"
            raise ReadError(msg)
        return img.astype(np.uint16)
    if blob[:4] in (b"II*\x00", b"MM\x00*"):
        img = cv2.imdecode(np.frombuffer(blob, np.uint8), cv2.IMREAD_UNCHANGED)
        if img is None or img.dtype != np.uint16:
            msg = f"{path}: the embedded raw TIFF cannot be decoded as 16-bit"
            raise ReadError(msg)
        return img
    need = 2 * width * height
    if len(blob) < need:
        msg = f"{path}: raw thermal image has {len(blob)} bytes, {need} expected for {width}x{height}"
        raise ReadError(msg)
    dtype = ">u2" if endian == ">" else "<u2"
    return np.frombuffer(blob[:need], dtype=dtype).reshape(height, width).astype(np.uint16)


def _string(data, offset, size):
    raw = data[offset : offset + size]
    return raw.split(b"\x00", 1)[0].decode("latin-1").strip()


def _camera_info(rec, path):
    endian = ">" if struct.unpack_from(">H", rec, 0)[0] == 2 else "<"
    f = lambda off: float(_u("f", rec, off, endian, path, "CameraInfo"))
    k2c = lambda off: f(off) - 273.15
    rh = f(0x3C)
    params = {
        "emissivity": f(0x20),
        "object_distance": f(0x24),
        "reflected_temperature": k2c(0x28),
        "atmospheric_temperature": k2c(0x2C),
        "window_temperature": k2c(0x30),
        "window_transmission": f(0x34),
        "relative_humidity": rh / 100.0 if rh > 2 else rh,
        "planck_r1": f(0x58),
        "planck_b": f(0x5C),
        "planck_f": f(0x60),
        "atmospheric_trans_alpha1": f(0x70),
        "atmospheric_trans_alpha2": f(0x74),
        "atmospheric_trans_beta1": f(0x78),
        "atmospheric_trans_beta2": f(0x7C),
        "atmospheric_trans_x": f(0x80),
        "planck_o": float(_u("i", rec, 0x308, endian, path, "PlanckO")),
        "planck_r2": f(0x30C),
    }
    meta = {
        "camera_model": _string(rec, 0xD4, 32),
        "camera_part_number": _string(rec, 0xF4, 16),
        "camera_serial_number": _string(rec, 0x104, 16),
        "camera_software": _string(rec, 0x114, 16),
        "lens_model": _string(rec, 0x170, 32),
        "camera_range_max": k2c(0x90),
        "camera_range_min": k2c(0x94),
    }
    if len(rec) >= 0x384 + 10:
        seconds = _u("I", rec, 0x384, endian, path, "DateTimeOriginal")
        millis = _u("I", rec, 0x388, endian, path, "DateTimeOriginal")
        tz = _u("h", rec, 0x38C, endian, path, "DateTimeOriginal")
        try:
            stamp = _dt.datetime.fromtimestamp(seconds + (millis % 1000) / 1000.0, tz=_dt.timezone(_dt.timedelta(minutes=-tz)))
            meta["capture_time"] = stamp.isoformat()
        except (OverflowError, OSError, ValueError):
            pass
    for key, value in params.items():
        if not np.isfinite(value):
            msg = f"{path}: CameraInfo {key} is not a finite number"
            raise ReadError(msg)
    return params, meta


def parse_fff(data, path="<bytes>"):
    """Parse FFF data (bytes) into a :class:`FlirFrame`."""
    if len(data) < 64 or data[:4] not in (b"FFF\x00", b"AFF\x00"):
        msg = f"{path}: not FLIR FFF data (bad magic)"
        raise ReadError(msg)
    endian = ">"
    version = struct.unpack_from(">i", data, 0x14)[0]
    if not 100 <= version < 1000:
        endian = "<"
        version = struct.unpack_from("<i", data, 0x14)[0]
        if not 100 <= version < 1000:
            msg = f"{path}: unknown FFF version"
            raise ReadError(msg)
    dir_offset = _u("i", data, 0x18, endian, path, "directory offset")
    dir_count = _u("i", data, 0x1C, endian, path, "directory count")
    if dir_count < 1 or dir_count > 4096 or dir_offset < 0 or dir_offset + 32 * dir_count > len(data):
        msg = f"{path}: FFF record directory is out of bounds (offset {dir_offset}, {dir_count} entries, {len(data)} bytes)"
        raise ReadError(msg)
    records = {}
    for i in range(dir_count):
        e = dir_offset + 32 * i
        rtype = _u("H", data, e, endian, path, "record type")
        offset = _u("i", data, e + 0x0C, endian, path, "record offset")
        length = _u("i", data, e + 0x10, endian, path, "record length")
        if rtype == 0 or length <= 0:
            continue
        if offset < 0 or offset + length > len(data):
            msg = f"{path}: FFF record {rtype:#x} ({length} bytes at {offset}) lies past the end of the data ({len(data)} bytes)"
            raise ReadError(msg)
        records.setdefault(rtype, data[offset : offset + length])
    if 0x01 not in records:
        msg = f"{path}: no raw thermal image in the FLIR data"
        raise ReadError(msg)
    if 0x20 not in records:
        msg = f"{path}: no camera calibration (CameraInfo) in the FLIR data"
        raise ReadError(msg)
    raw_rec = records[0x01]
    if len(raw_rec) < 0x20:
        msg = f"{path}: truncated RawData record"
        raise ReadError(msg)
    r_endian = ">" if struct.unpack_from(">H", raw_rec, 0)[0] == 2 else "<"
    width = struct.unpack_from(r_endian + "H", raw_rec, 2)[0]
    height = struct.unpack_from(r_endian + "H", raw_rec, 4)[0]
    if not (0 < width <= MAX_DIM and 0 < height <= MAX_DIM):
        msg = f"{path}: absurd raw image size {width}x{height}"
        raise ReadError(msg)
    raw = _decode_raw(raw_rec[0x20:], width, height, r_endian, path)
    if raw.shape != (height, width):
        msg = f"{path}: raw image is {raw.shape[1]}x{raw.shape[0]}, the record says {width}x{height}"
        raise ReadError(msg)
    params, meta = _camera_info(records[0x20], path)
    meta.update(raw_width=width, raw_height=height, fff_version=version)
    return FlirFrame(raw=raw, params=params, metadata=meta)


def raw_to_temperature(raw, params, **overrides):
    """Counts to °C with the FLIR radiometric chain; ``overrides`` replace any of
    :data:`RADIOMETRIC_KEYS` (temperatures in °C, distance in m, humidity 0..1)."""
    p = dict(params)
    for key, value in overrides.items():
        if value is None:
            continue
        if key not in p:
            msg = f"unknown radiometric parameter {key!r}; known: {sorted(p)}"
            raise ReadError(msg)
        p[key] = float(value)
    E = p["emissivity"]
    if not 0 < E <= 1:
        msg = f"emissivity must be within (0, 1], got {E}"
        raise ReadError(msg)
    IRT = p["window_transmission"]
    if not 0 < IRT <= 1:
        msg = f"window transmission must be within (0, 1], got {IRT}"
        raise ReadError(msg)
    R1, B, F, O, R2 = p["planck_r1"], p["planck_b"], p["planck_f"], p["planck_o"], p["planck_r2"]  # noqa: E741 - FLIR's names
    OD = p["object_distance"]
    RH = p["relative_humidity"] * 100.0
    ATemp, RTemp, IRWTemp = p["atmospheric_temperature"], p["reflected_temperature"], p["window_temperature"]
    a1, a2 = p["atmospheric_trans_alpha1"], p["atmospheric_trans_alpha2"]
    b1, b2, X = p["atmospheric_trans_beta1"], p["atmospheric_trans_beta2"], p["atmospheric_trans_x"]
    h2o = (RH / 100.0) * np.exp(1.5587 + 0.06939 * ATemp - 0.00027816 * ATemp**2 + 0.00000068455 * ATemp**3)
    tau = X * np.exp(-np.sqrt(OD / 2) * (a1 + b1 * np.sqrt(h2o))) + (1 - X) * np.exp(-np.sqrt(OD / 2) * (a2 + b2 * np.sqrt(h2o)))

    def planck_raw(t_c):
        return R1 / (R2 * (np.exp(B / (t_c + 273.15)) - F)) - O

    emiss_wind = 1.0 - IRT
    refl_wind = 0.0
    raw_refl = planck_raw(RTemp)
    raw_atm = planck_raw(ATemp)
    raw_wind = planck_raw(IRWTemp)
    attn_refl1 = (1 - E) / E * raw_refl
    attn_atm1 = (1 - tau) / E / tau * raw_atm
    attn_wind = emiss_wind / E / tau / IRT * raw_wind
    attn_refl2 = refl_wind / E / tau / IRT * raw_refl
    attn_atm2 = (1 - tau) / E / tau / IRT / tau * raw_atm
    counts = np.asarray(raw, dtype=np.float64)
    obj = counts / E / tau / IRT / tau - attn_atm1 - attn_atm2 - attn_wind - attn_refl1 - attn_refl2
    with np.errstate(invalid="ignore", divide="ignore"):
        temp = B / np.log(R1 / (R2 * (obj + O)) + F) - 273.15
    return temp.astype(np.float32)


def read_flir(path):
    """A FLIR R-JPEG or FFF file as a :class:`FlirFrame`."""
    path = Path(path)
    data = read_file_bytes(path)
    if data[:2] == b"\xff\xd8":
        fff = extract_fff_from_jpeg(data, path)
    else:
        fff = data
    try:
        return parse_fff(fff, path)
    except struct.error as exc:
        msg = f"{path}: truncated or corrupted FLIR data ({exc})"
        raise ReadError(msg) from exc
