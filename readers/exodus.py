"""Exodus II (.e .exo .ex2 .exii .g) through VTK's Exodus reader, every time step."""
from __future__ import annotations

import warnings
from pathlib import Path

from .errors import FeaReadWarning, ReadError
from .netcdf_header import hdf5_declared_size, netcdf_layout
from .vtk_support import merge_blocks, quiet_update, step_index, time_steps

__all__ = ["read_exodus"]


def read_exodus(path, step):
    """An Exodus II file as ``(grid, times, index)``. A netCDF classic file is checked
    against the sizes its header declares: a file cut short in its mesh is refused, one
    cut short in its time steps keeps the complete steps, with a warning naming the last.
    An HDF5-based (netCDF-4) file shorter than its superblock's end-of-file address is
    refused."""
    from vtkmodules.vtkIOExodus import vtkExodusIIReader

    head = Path(path).read_bytes()[:4]
    if head[:3] not in (b"CDF", b"\x89HD"):
        msg = f"{path}: not an Exodus II (netCDF/HDF5) file"
        raise ReadError(msg)
    layout = netcdf_layout(path)
    declared = hdf5_declared_size(path) if head[:3] == b"\x89HD" else None
    if declared is not None and Path(path).stat().st_size < declared:
        msg = (f"{path}: cut short: its HDF5 superblock declares {declared} bytes, the file has "
               f"{Path(path).stat().st_size} (an HDF5 file's data may lie anywhere in it: no step is kept)")
        raise ReadError(msg)
    if layout is not None:
        if layout.file_size < layout.fixed_end:
            msg = f"{path}: cut short: its header declares {layout.fixed_end} bytes of mesh and fixed data, the file has {layout.file_size}"
            raise ReadError(msg)
        if layout.records and layout.complete_records == 0:
            msg = f"{path}: cut short: its header declares {layout.records} time steps and none is complete"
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
    if layout is not None and layout.records and layout.complete_records < len(times):
        times = times[: layout.complete_records]
        warnings.warn(f"{path}: cut short: {layout.complete_records} of its {layout.records} time steps are complete; "
                      f"the last complete one is step {len(times) - 1} (time {times[-1]:g})", FeaReadWarning, stacklevel=3)
    index = step_index(step, times, path)
    if times:
        reader.SetTimeStep(index)
    out = merge_blocks(quiet_update(reader, path))
    if out is None:
        msg = f"{path}: no element blocks could be read"
        raise ReadError(msg)
    return out, times, index
