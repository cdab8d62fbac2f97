"""Ansys MAPDL results (.rst .rth) through ansys-mapdl-reader (an optional extra)."""
from __future__ import annotations

import warnings

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk
from vtkmodules.vtkCommonDataModel import vtkUnstructuredGrid

from .errors import ReadError
from .vtk_support import step_index

__all__ = ["read_ansys"]


def read_ansys(path, step):
    try:
        from ansys.mapdl import reader as pymapdl_reader
    except ImportError as exc:
        msg = f"{path}: reading Ansys results needs the optional extra: pip install ansys-mapdl-reader"
        raise ReadError(msg) from exc
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the library's own deprecation notices
        try:
            result = pymapdl_reader.read_binary(str(path))
            n = result.nsets
            times = [float(t) for t in result.time_values] if hasattr(result, "time_values") else list(range(n))
            index = step_index(step, times, path)
            grid = result.grid.copy()
        except ReadError:
            raise
        except Exception as exc:
            msg = f"{path}: not a readable Ansys result file: {type(exc).__name__}: {exc}"
            raise ReadError(msg) from exc

        out = vtkUnstructuredGrid()
        out.DeepCopy(grid)
        try:
            _, temp = result.nodal_temperature(index)
        except (ValueError, KeyError, IndexError, AttributeError):
            temp = None  # a structural result: no temperature stored
        if temp is not None:
            arr = numpy_to_vtk(np.ascontiguousarray(temp, dtype=np.float64), deep=True)
            arr.SetName("TEMP")
            out.GetPointData().AddArray(arr)
    return out, times, index
