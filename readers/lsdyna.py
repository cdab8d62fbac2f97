"""LS-DYNA d3plot families: lasso-python, or VTK's LS-DYNA reader inside ParaView."""
from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk
from vtkmodules.vtkCommonDataModel import vtkUnstructuredGrid

from ..vtkglue.arrays import cell_array, make_points
from .errors import ReadError
from .vtk_support import merge_blocks, quiet_update, step_index

__all__ = ["read_lsdyna"]


RECORD_BYTES = 2048  # a d3plot file is written in records of 512 words (4 or 8 bytes a word)


def family_files(path):
    """The files of a d3plot family: ``d3plot``, ``d3plot01``, ``d3plot02``, ... in order."""
    path = Path(path)
    return [path] + sorted((p for p in path.parent.glob(path.name + "[0-9][0-9]*") if p.name[len(path.name):].isdigit()),
                           key=lambda p: int(p.name[len(path.name):]))


def _ends_with_marker(path):
    """Whether the file's last non-zero word is LS-DYNA's end-of-file marker -999999
    (4- or 8-byte words, either byte order): every file of a family ends so, then zeros
    to the end of its record."""
    with open(path, "rb") as fh:
        size = fh.seek(0, 2)
        fh.seek(max(0, size - 4 * RECORD_BYTES))
        tail = fh.read()
    for dtype in ("<f4", ">f4", "<f8", ">f8"):
        n = len(tail) // np.dtype(dtype).itemsize
        words = np.frombuffer(tail[len(tail) - n * np.dtype(dtype).itemsize:], dtype=dtype)
        nonzero = np.flatnonzero(words)
        if nonzero.size and words[nonzero[-1]] == -999999.0:
            return True
    return False


def check_family(path):
    """A d3plot family cut short. A file that is not a whole number of 512-word records,
    or does not end with the end-of-file marker, is cut short: the first file (the
    geometry) of several, or a middle one, is a :class:`ReadError`; the last one gives
    ``True`` (the states read are the complete ones before the cut). A family of one
    file cut short is a :class:`ReadError` (its geometry cannot be trusted)."""
    files = family_files(path)
    for k, f in enumerate(files):
        size = f.stat().st_size
        if size % RECORD_BYTES == 0 and _ends_with_marker(f):
            continue
        if k == len(files) - 1 and k > 0:
            return True
        msg = (f"{f}: cut short ({size} bytes, {'not a whole number of 512-word records' if size % RECORD_BYTES else 'no end-of-file marker'})"
               + (f", and {len(files) - 1 - k} file(s) of the family follow it" if k < len(files) - 1 else ""))
        raise ReadError(msg)
    return False


def read_lsdyna(path, step):
    """A d3plot family through lasso-python (VTK's own LS-DYNA reader crashes on some
    families). Coordinates are the deformed ones of the chosen state; the effective
    plastic strain of an element is the largest over its integration points (the worst
    through the thickness; cell data ``EffPlastStrn``), then averaged onto the nodes."""

    try:
        if "paraview" in sys.modules:
            # inside ParaView, h5py (which lasso needs) clashes with ParaView's own HDF5
            raise ImportError("h5py cannot load inside ParaView")
        from lasso.dyna import ArrayType, D3plot
    except (ImportError, ValueError):
        return _read_lsdyna_vtk(path, step)


    cut = check_family(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            plot = D3plot(str(path))
    except Exception as exc:
        msg = f"{path}: not a readable LS-DYNA d3plot family: {type(exc).__name__}: {exc}"
        raise ReadError(msg) from exc
    arrays = plot.arrays
    if ArrayType.node_coordinates not in arrays:
        msg = f"{path}: the d3plot holds no nodes"
        raise ReadError(msg)
    times = [float(t) for t in arrays.get(ArrayType.global_timesteps, [])]
    if cut:
        last = f"step {len(times) - 1} (t = {times[-1]:.6g})" if times else "none"
        warnings.warn(f"{family_files(path)[-1]}: the d3plot family is cut short in its last file; its last complete state is {last}",
                      UserWarning, stacklevel=2)
    index = step_index(step, times, path)
    coords = np.asarray(arrays[ArrayType.node_coordinates], dtype=np.float64)
    if ArrayType.node_displacement in arrays and len(arrays[ArrayType.node_displacement]):
        coords = np.asarray(arrays[ArrayType.node_displacement][index], dtype=np.float64)
    cells, types = [], []
    blocks = (
        (ArrayType.element_solid_node_indexes, 12, ArrayType.element_solid_effective_plastic_strain, None),
        (ArrayType.element_shell_node_indexes, 9, ArrayType.element_shell_effective_plastic_strain, ArrayType.element_shell_thickness),
        (ArrayType.element_tshell_node_indexes, 12, ArrayType.element_tshell_effective_plastic_strain, None),
        (ArrayType.element_beam_node_indexes, 3, None, None),
    )
    strain_parts, thick_parts = [], []
    for conn_key, vtk_type, strain_key, thick_key in blocks:
        if conn_key not in arrays:
            continue
        conn = np.asarray(arrays[conn_key], dtype=np.int64)
        if conn.size == 0:
            continue
        if vtk_type == 3:
            conn = conn[:, :2]
        n = len(conn)
        if conn.max() >= len(coords) or conn.min() < 0:
            msg = f"{path}: element connectivity refers to nodes that do not exist"
            raise ReadError(msg)
        cells.extend(conn.tolist())
        types.extend([vtk_type] * n)
        strain = np.full(n, np.nan)
        if strain_key is not None and strain_key in arrays and len(arrays[strain_key]):
            strain = np.asarray(arrays[strain_key][index], dtype=np.float64).reshape(n, -1).max(axis=1)
        strain_parts.append(strain)
        thick = np.full(n, np.nan)
        if thick_key is not None and thick_key in arrays and len(arrays[thick_key]):
            thick = np.asarray(arrays[thick_key][index], dtype=np.float64).reshape(n)
        thick_parts.append(thick)
    if not cells:
        msg = f"{path}: the d3plot holds no elements" + (" (its file is cut short)" if cut else "")
        raise ReadError(msg)
    grid = vtkUnstructuredGrid()
    grid.SetPoints(make_points(coords))
    if cells:
        grid.SetCells(numpy_to_vtk(np.array(types, dtype=np.uint8), deep=True, array_type=3), cell_array(cells))
        for name, parts in (("EffPlastStrn", strain_parts), ("Thickness", thick_parts)):
            values = np.concatenate(parts)
            if np.isfinite(values).any():
                arr = numpy_to_vtk(np.ascontiguousarray(values), deep=True)
                arr.SetName(name)
                grid.GetCellData().AddArray(arr)
    if ArrayType.node_temperature in arrays and len(arrays[ArrayType.node_temperature]):
        temp = np.asarray(arrays[ArrayType.node_temperature][index], dtype=np.float64).reshape(len(coords), -1)[:, 0]
        arr = numpy_to_vtk(np.ascontiguousarray(temp), deep=True)
        arr.SetName("Temperature")
        grid.GetPointData().AddArray(arr)
    return grid, times, index


def _read_lsdyna_vtk(path, step):
    """A d3plot family through VTK's LS-DYNA reader (used inside ParaView, where lasso's
    h5py cannot load; that reader fails on some families that lasso reads)."""
    from vtkmodules.vtkIOLSDyna import vtkLSDynaReader

    cut = check_family(path)
    reader = vtkLSDynaReader()
    if not reader.CanReadFile(str(path)):
        msg = f"{path}: not an LS-DYNA d3plot (or its family is incomplete)"
        raise ReadError(msg)
    reader.SetFileName(str(path))
    reader.UpdateInformation()
    for i in range(reader.GetNumberOfPointArrays()):
        reader.SetPointArrayStatus(i, 1)
    for ctype in range(8):
        for i in range(reader.GetNumberOfCellArrays(ctype)):
            name = reader.GetCellArrayName(ctype, i)
            reader.SetCellArrayStatus(ctype, i, 1 if name in ("EffPlastStrn", "Thickness") else 0)
    times = [float(reader.GetTimeValue(i)) for i in range(reader.GetNumberOfTimeSteps())]
    if cut:
        # VTK counts the states from the files' sizes: the last one may be the partial one
        times = times[:-1] if times else times
        last = f"step {len(times) - 1} (t = {times[-1]:.6g})" if times else "none"
        warnings.warn(f"{family_files(path)[-1]}: the d3plot family is cut short in its last file; its last complete state is {last}",
                      UserWarning, stacklevel=2)
    index = step_index(step, times, path)
    reader.SetTimeStep(index)
    out = merge_blocks(quiet_update(reader, path))
    if out is None:
        msg = f"{path}: no parts could be read"
        raise ReadError(msg)
    return out, times, index
