"""The header of a netCDF classic file (CDF-1, CDF-2, CDF-5: Exodus II's usual container),
read to compare the sizes it declares with what the file holds, so that a file cut short
is not read as zeros (the format specification: "NetCDF Classic and 64-bit Offset File
Formats", NASA ESDS-RFC-011). For HDF5-based files (netCDF-4) the superblock's
end-of-file address is read instead ("HDF5 File Format Specification", section II.A)."""
from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

from .errors import ReadError

__all__ = ["NetcdfLayout", "netcdf_layout", "hdf5_declared_size"]

_SIZES = {1: 1, 2: 1, 3: 2, 4: 4, 5: 4, 6: 8, 7: 1, 8: 2, 9: 4, 10: 8, 11: 8}
_DIMENSION, _VARIABLE, _ATTRIBUTE = 0x0A, 0x0B, 0x0C


@dataclass
class NetcdfLayout:
    """What the header declares: the records (time steps) it says it has, how many the
    file holds whole, where the fixed-size data ends, and the file's size."""

    records: int
    complete_records: int
    fixed_end: int
    record_start: int
    record_size: int
    file_size: int


class _Reader:
    def __init__(self, data, path):
        self.data, self.pos, self.path = data, 0, path

    def take(self, fmt):
        size = struct.calcsize(fmt)
        if self.pos + size > len(self.data):
            msg = f"{self.path}: the netCDF header is cut short (at byte {self.pos})"
            raise ReadError(msg)
        value = struct.unpack_from(fmt, self.data, self.pos)
        self.pos += size
        return value[0] if len(value) == 1 else value

    def skip_padded(self, n):
        self.pos += (n + 3) // 4 * 4


def netcdf_layout(path):
    """The :class:`NetcdfLayout` of a netCDF classic file; ``None`` for another format
    (HDF5-based netCDF-4)."""
    path = Path(path)
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(min(size, 64 << 20))  # the header comes first and is small
    if head[:3] != b"CDF" or head[3] not in (1, 2, 5):
        return None
    version = head[3]
    r = _Reader(head, path)
    r.pos = 4
    count = ">q" if version == 5 else ">i"
    offset = ">i" if version == 1 else ">q"
    records = r.take(">q" if version == 5 else ">I")
    if records in (0xFFFFFFFF, -1):
        records = 0  # streaming: unknown count
    dims = []
    tag, n = r.take(">i"), r.take(count)
    if tag == _DIMENSION:
        for _ in range(n):
            r.skip_padded(r.take(count))
            dims.append(r.take(count))

    def skip_attributes():
        tag, n = r.take(">i"), r.take(count)
        if tag not in (_ATTRIBUTE, 0):
            msg = f"{path}: the netCDF header is not well formed (an attribute list expected at byte {r.pos})"
            raise ReadError(msg)
        for _ in range(n):
            r.skip_padded(r.take(count))
            kind, m = r.take(">i"), r.take(count)
            r.skip_padded(m * _SIZES.get(kind, 1))

    skip_attributes()
    tag, n = r.take(">i"), r.take(count)
    fixed_end, record_start, record_sizes = r.pos, None, []
    if tag == _VARIABLE:
        for _ in range(n):
            r.skip_padded(r.take(count))
            ndims = r.take(count)
            ids = [r.take(count) for _ in range(ndims)]
            skip_attributes()
            _, vsize, begin = r.take(">i"), r.take(count if version == 5 else ">I"), r.take(offset)  # type, size, start
            is_record = ndims > 0 and ids[0] < len(dims) and dims[ids[0]] == 0
            if is_record:
                record_start = begin if record_start is None else min(record_start, begin)
                record_sizes.append(vsize)
            else:
                fixed_end = max(fixed_end, begin + vsize)
    record_size = sum(record_sizes)
    if len(record_sizes) == 1:
        record_size = record_sizes[0]  # one record variable: its records are not padded
    if record_start is None or record_size == 0:
        complete = records
        record_start = fixed_end
    else:
        complete = max(0, min(records, (size - record_start) // record_size))
    return NetcdfLayout(int(records), int(complete), int(fixed_end), int(record_start), int(record_size), int(size))


_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def hdf5_declared_size(path):
    """The size in bytes that an HDF5 file's superblock declares (its end-of-file
    address), or ``None`` for a file that is not HDF5. The superblock is
    looked for at 0, 512, 1024, 2048, ... as the specification says."""
    path = Path(path)
    size = path.stat().st_size
    with open(path, "rb") as fh:
        offset = 0
        while offset + 64 <= max(size, 64):
            fh.seek(offset)
            block = fh.read(96)
            if block[:8] == _HDF5_SIGNATURE:
                break
            offset = 512 if offset == 0 else offset * 2
            if offset >= size:
                return None
        else:
            return None
    if len(block) < 12:
        msg = f"{path}: the HDF5 superblock is cut short"
        raise ReadError(msg)
    version = block[8]
    if version in (0, 1):
        o = block[13]  # size of offsets
        at = 24 + (4 if version == 1 else 0)  # base, free-space, end of file, driver addresses
        fields = [at + i * o for i in range(4)]
    elif version in (2, 3):
        o = block[9]
        at = 12  # base, superblock extension, end of file, root object header addresses
        fields = [at + i * o for i in range(4)]
    else:
        msg = f"{path}: HDF5 superblock version {version} is not known"
        raise ReadError(msg)
    if o not in (2, 4, 8) or fields[-1] + o > len(block):
        msg = f"{path}: the HDF5 superblock is not well formed (size of offsets {o})"
        raise ReadError(msg)
    # the library writes the end of file as the file's whole size, a user block included
    return int.from_bytes(block[fields[2]:fields[2] + o], "little")
