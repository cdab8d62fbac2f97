"""Small helpers between numpy and VTK that work on VTK 9.2 (ParaView 5.11) and the
newest wheel alike. Imported only by the VTK layer."""
from __future__ import annotations

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray, vtk_to_numpy
from vtkmodules.vtkCommonCore import vtkPoints
from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData

__all__ = ["cell_array", "make_points", "polydata", "add_array", "polydata_arrays", "get_array", "run_guarded"]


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
        raise ValueError(msg)
    return pts, conn.reshape(-1, 3).astype(np.int64)


def run_guarded(algorithm, output, work):
    """A pipeline pass of one of ThermoCarve's algorithms: ``work()``; on an error the output
    is emptied and the error kept in ``algorithm.last_error``, then raised unless the
    algorithm is ``quiet``. Returns 1 (VTK's "request handled")."""
    algorithm.last_error = None
    try:
        work()
    except Exception as exc:  # noqa: BLE001 - reported to VTK / the caller, output emptied
        output.Initialize()
        algorithm.last_error = exc
        if algorithm.quiet:
            return 1
        raise
    return 1
