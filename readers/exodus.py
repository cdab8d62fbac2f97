"""Exodus II (.e .exo .ex2 .exii .g) through VTK's Exodus reader, every time step."""
from __future__ import annotations

from pathlib import Path

from .errors import ReadError
from .vtk_support import merge_blocks, quiet_update, step_index, time_steps

__all__ = ["read_exodus"]


def read_exodus(path, step):
    from vtkmodules.vtkIOExodus import vtkExodusIIReader

    head = Path(path).read_bytes()[:4]
    if head[:3] not in (b"CDF", b"\x89HD"):
        msg = f"{path}: not an Exodus II (netCDF/HDF5) file"
        raise ReadError(msg)
    reader = vtkExodusIIReader()
    reader.SetFileName(str(path))
    reader.UpdateInformation()
    if reader.GetErrorCode():
        msg = f"{path}: the Exodus reader could not open this file"
        raise ReadError(msg)
    for otype in (reader.NODAL, reader.ELEM_BLOCK, reader.GLOBAL):
        reader.SetAllArrayStatus(otype, 1)
    times = time_steps(reader)
    index = step_index(step, times, path)
    if times:
        reader.SetTimeStep(index)
    out = merge_blocks(quiet_update(reader, path))
    if out is None:
        msg = f"{path}: no element blocks could be read"
        raise ReadError(msg)
    return out, times, index
