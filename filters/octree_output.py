"""The carved octree as VTK's own octree data type, ``vtkHyperTreeGrid``.

One hyper tree whose root is the carving's root cube: the levels above the carving's
first level are split whole, every cube the carving tested is a node, split where the
carving found it ambiguous; a leaf's cell value ``Occupancy`` is 1 inside the hull
and 0 outside, and the outside leaves are masked, so that ParaView shows the hull's
cubes at their own sizes (large inside, fine at the surface). The tree is built from
its breadth-first descriptor in one call (``vtkHyperTree::BuildFromBreadthFirstOrderDescriptor``);
the carving produces its cubes in that order (:data:`~thermocarve.filters.carving.CHILDREN`).

The grid also carries the kept cubes (field data ``KeptCubes``: rows level, i, j, k)
and the carving's metadata, so that the surface filter takes the band surface from
it exactly (:func:`carve_result_from_tree_grid`).
"""
from __future__ import annotations

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
from vtkmodules.vtkCommonCore import vtkBitArray, vtkUnsignedCharArray
from vtkmodules.vtkCommonDataModel import vtkHyperTreeGrid, vtkHyperTreeGridNonOrientedCursor

from ..errors import InputError
from ..vtkglue.views import get_field, set_field
from .carving import CarveResult

__all__ = ["hyper_tree_grid", "carve_result_from_tree_grid", "fill_tree_grid"]


def _bits(values):
    """A vtkBitArray of 0/1 ``values``."""
    chars = numpy_to_vtk(np.ascontiguousarray(values, dtype=np.uint8), deep=True, array_type=vtkUnsignedCharArray().GetDataType())
    out = vtkBitArray()
    out.DeepCopy(chars)
    return out


def hyper_tree_grid(result):
    """A vtkHyperTreeGrid of a carving run with ``record_tree=True``."""
    out = vtkHyperTreeGrid()
    fill_tree_grid(out, result)
    return out


def fill_tree_grid(out, result):
    """Fill ``out`` (a vtkHyperTreeGrid) with the carving ``result``'s octree."""
    if result.tree is None:
        msg = "the carving has no tree (octree_carve(..., record_tree=True))"
        raise InputError(msg)
    s0 = int(result.tree["start_level"])
    levels = result.tree["levels"]
    status = [np.full(8**lv, 2, dtype=np.uint8) for lv in range(s0)] + [st for _, st in levels]
    status = np.concatenate(status)
    n_last = len(levels[-1][1])
    refined = status[: len(status) - n_last] == 2
    side = result.spacing * result.grid_size
    lo = result.cube_origin
    out.Initialize()
    out.SetBranchFactor(2)
    out.SetDimensions(2, 2, 2)
    for axis, setter in enumerate((out.SetXCoordinates, out.SetYCoordinates, out.SetZCoordinates)):
        setter(numpy_to_vtk(np.array([lo[axis], lo[axis] + side]), deep=True))
    cursor = vtkHyperTreeGridNonOrientedCursor()
    out.InitializeNonOrientedCursor(cursor, 0, True)
    cursor.SetGlobalIndexStart(0)
    cursor.GetTree().BuildFromBreadthFirstOrderDescriptor(_bits(refined), int(len(refined)), 0)
    occupancy = numpy_to_vtk((status == 1).astype(np.uint8), deep=True)
    occupancy.SetName("Occupancy")
    out.GetCellData().AddArray(occupancy)
    out.GetCellData().SetActiveScalars("Occupancy")
    out.SetMask(_bits(status == 0))
    kept = np.concatenate([np.column_stack([np.full(len(c), lv, dtype=np.int32), c.astype(np.int32)]) for lv, c in result.cubes])
    arr = numpy_to_vtk(kept, deep=True)
    arr.SetName("KeptCubes")
    fd = out.GetFieldData()
    fd.AddArray(arr)
    set_field(fd, "CarvingLevel", [result.level])
    set_field(fd, "GridSize", [result.grid_size])
    set_field(fd, "GridOffset", result.offset)
    set_field(fd, "GridCorner", lo)
    set_field(fd, "VoxelSize", [result.spacing])
    set_field(fd, "CarvingBounds", result.bounds)
    set_field(fd, "CarvedVolume", [result.volume])
    return out


def carve_result_from_tree_grid(grid):
    """The sparse :class:`~thermocarve.filters.carving.CarveResult` (``cubes``, no dense
    occupancy) that :func:`fill_tree_grid` wrote into ``grid``."""
    fd = grid.GetFieldData()
    kept = fd.GetArray("KeptCubes")
    if kept is None:
        msg = "the hyper tree grid has no KeptCubes field array (connect the octree carving filter)"
        raise InputError(msg)
    rows = vtk_to_numpy(kept).reshape(-1, 4)
    level = int(get_field(fd, "CarvingLevel")[0])
    spacing = float(get_field(fd, "VoxelSize")[0])
    n = int(get_field(fd, "GridSize")[0])
    offset = get_field(fd, "GridOffset").astype(np.int64)
    corner = get_field(fd, "GridCorner")
    cubes = [(int(lv), rows[rows[:, 0] == lv, 1:].astype(np.int32)) for lv in np.unique(rows[:, 0])]
    origin = corner + (offset + 0.5) * spacing
    bounds = get_field(fd, "CarvingBounds")
    return CarveResult(None, origin, spacing, level, offset, n, [], None if bounds is None else bounds.tolist(), cubes=cubes)
