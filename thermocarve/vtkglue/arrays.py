"""Small helpers between numpy and VTK that work on VTK 9.2 (ParaView 5.11) and the
newest wheel alike. Imported only by the VTK layer."""
from __future__ import annotations

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray, vtk_to_numpy
from vtkmodules.vtkCommonCore import vtkOutputWindow, vtkPoints
from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
from vtkmodules.vtkFiltersCore import vtkTriangleFilter
from vtkmodules.vtkFiltersGeometry import vtkDataSetSurfaceFilter

from ..errors import InputError

__all__ = ["cell_array", "make_points", "polydata", "add_array", "polydata_arrays", "get_array", "import_pyvista", "outer_surface"]


def cell_array(cells):
    """A vtkCellArray from (M, k) point ids (one cell size) or a list of id sequences."""
    if isinstance(cells, np.ndarray) and cells.ndim == 2:
        conn = np.ascontiguousarray(cells, dtype=np.int64).ravel()
        offsets = np.arange(0, conn.size + 1, cells.shape[1], dtype=np.int64)
    else:
        sizes = np.array([len(c) for c in cells], dtype=np.int64)
        conn = np.concatenate([np.asarray(c, dtype=np.int64) for c in cells]) if len(cells) else np.zeros(0, np.int64)
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    array = vtkCellArray()
    array.SetData(numpy_to_vtkIdTypeArray(offsets, deep=True), numpy_to_vtkIdTypeArray(conn, deep=True))
    return array


def make_points(points):
    pts = vtkPoints()
    pts.SetData(numpy_to_vtk(np.ascontiguousarray(points, dtype=np.float64), deep=True))
    return pts


def polydata(points, triangles=None):
    """A vtkPolyData of points (N, 3) and triangles (M, 3)."""
    poly = vtkPolyData()
    poly.SetPoints(make_points(points))
    if triangles is not None:
        poly.SetPolys(cell_array(np.asarray(triangles)))
    return poly


def add_array(attributes, name, values):
    """Add a numpy array (N,) or (N, k) as a named VTK array to point/cell/field data."""
    values = np.ascontiguousarray(values)
    if values.dtype == bool:
        values = values.astype(np.uint8)
    arr = numpy_to_vtk(values, deep=True)
    arr.SetName(name)
    attributes.AddArray(arr)
    return arr


def get_array(attributes, name):
    arr = attributes.GetArray(name)
    if arr is None:
        return None
    return vtk_to_numpy(arr)


def polydata_arrays(poly):
    """(points (N, 3), triangles (M, 3)) of a triangle-only vtkPolyData."""
    pts = vtk_to_numpy(poly.GetPoints().GetData()).astype(np.float64)
    polys = poly.GetPolys()
    offsets = vtk_to_numpy(polys.GetOffsetsArray())
    conn = vtk_to_numpy(polys.GetConnectivityArray())
    if len(offsets) > 1 and not np.all(np.diff(offsets) == 3):
        msg = "the mesh must hold triangles only (run vtkTriangleFilter first)"
        raise InputError(msg)
    return pts, conn.reshape(-1, 3).astype(np.int64)


def import_pyvista():
    """``pyvista``, imported without letting it replace VTK's output window (on import it
    sends VTK's messages to Python's logging, which in pvpython swallows ``print``)."""

    window = vtkOutputWindow.GetInstance()
    import pyvista

    vtkOutputWindow.SetInstance(window)
    return pyvista


def outer_surface(dataset):
    """The outer surface of a dataset (an FEA mesh of shells or solids) as a triangle
    vtkPolyData, point data kept."""
    surf = vtkDataSetSurfaceFilter()
    surf.SetInputData(dataset)
    tri = vtkTriangleFilter()
    tri.SetInputConnection(surf.GetOutputPort())
    tri.PassLinesOff()
    tri.PassVertsOff()
    tri.Update()
    out = tri.GetOutput()
    result = type(out)()
    result.ShallowCopy(out)
    return result
