"""LS-DYNA d3plot families: lasso-python, or VTK's LS-DYNA reader inside ParaView."""
from __future__ import annotations

import sys
import warnings

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk
from vtkmodules.vtkCommonDataModel import vtkUnstructuredGrid

from ..vtkglue.arrays import cell_array, make_points
from .errors import ReadError
from .vtk_support import merge_blocks, quiet_update, step_index

__all__ = ["read_lsdyna"]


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
    index = step_index(step, times, path)
    reader.SetTimeStep(index)
    out = merge_blocks(quiet_update(reader, path))
    if out is None:
        msg = f"{path}: no parts could be read"
        raise ReadError(msg)
    return out, times, index
