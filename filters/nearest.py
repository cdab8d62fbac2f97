"""The closest points of a triangle mesh to many points in one call (registration, its
ICP, field mapping).

VTK's cell locators answer one point a call from Python: about 10 µs a point with VTK
9.7 on the comparison's meshes and 40-180 µs with ParaView 5.11's VTK 9.2, whose ICP
spends most of a comparison there. The compiled kernel (``tc_closest_points``) lists
each triangle in the cells of a uniform grid that its bounding box overlaps and searches
a point's cells in growing shells until no unsearched cell can hold a nearer point: the
exact closest point, as VTK's locator finds it (the tests compare them: the same
distances to rounding; where two triangles are equally near, the one of lower id).
Without the compiled kernels, VTK's ``vtkStaticCellLocator`` answers point by point.
"""
from __future__ import annotations

import ctypes

import numpy as np
from vtkmodules.vtkCommonCore import mutable
from vtkmodules.vtkCommonDataModel import vtkStaticCellLocator

from ..kernels import library, pointer
from ..vtkglue.arrays import polydata

__all__ = ["TriangleLocator"]

CELL_SIDES = 4.0  # a grid cell's side, in mean triangles' sides
MAX_CELLS = 4_000_000  # the grid's cells at most (8 bytes each, and the triangles' lists)


class TriangleLocator:
    """Closest points of the triangle mesh ``points (N, 3)``, ``triangles (M, 3)``."""

    def __init__(self, points, triangles):
        self.points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        self.triangles = np.ascontiguousarray(triangles, dtype=np.int64).reshape(-1, 3)
        if not len(self.triangles):
            msg = "the mesh has no triangles"
            raise ValueError(msg)
        if self.triangles.min() < 0 or self.triangles.max() >= len(self.points):
            msg = "triangles must be (M, 3) indices into points"
            raise ValueError(msg)
        used = self.points[np.unique(self.triangles)]
        self._lib = library() if np.isfinite(used).all() else None  # (a mesh with non-finite points: VTK's locator)
        self.compiled = self._lib is not None
        self._vtk = None
        if self._lib is None:
            self._vtk = vtkStaticCellLocator()
            self._vtk.SetDataSet(polydata(self.points, self.triangles))
            self._vtk.BuildLocator()
            return
        lo, hi = used.min(axis=0), used.max(axis=0)
        a, b, c = (self.points[self.triangles[:, i]] for i in range(3))
        area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
        # cells of a few triangles' sides: several triangles in each cell the surface crosses
        side = max(CELL_SIDES * np.sqrt(float(area.mean())), float(np.linalg.norm(hi - lo)) * 1e-6, 1e-12)
        extent = np.maximum(hi - lo, side)
        while np.prod(np.ceil(extent / side)) > MAX_CELLS:
            side *= 1.25
        self.h = float(side)
        self.origin = np.ascontiguousarray(lo, dtype=np.float64)
        self.dims = np.ascontiguousarray(np.maximum(np.ceil(extent / side).astype(np.int64), 1))
        ncells = int(np.prod(self.dims))
        counts = np.zeros(ncells, dtype=np.int64)
        lib, i64, dp = self._lib, ctypes.c_int64, ctypes.c_double
        args = (pointer(self.points, dp), pointer(self.triangles, i64), len(self.triangles), pointer(self.dims, i64), pointer(self.origin, dp), self.h)
        lib.tc_tri_grid_cells(*args, 0, pointer(counts, i64), None, None)
        self.cell_start = np.zeros(ncells + 1, dtype=np.int64)
        np.cumsum(counts, out=self.cell_start[1:])
        cursor = self.cell_start[:-1].copy()
        self.cell_tris = np.empty(int(self.cell_start[-1]), dtype=np.int64)
        lib.tc_tri_grid_cells(*args, 1, None, pointer(cursor, i64), pointer(self.cell_tris, i64))

    def query(self, points, *, within=None):
        """``(distances (n,), closest points (n, 3), cell ids (n,))``; with ``within``, only
        a closest point at most that far is looked for (farther points: ``inf``, NaN, -1)."""
        p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        n = len(p)
        if self._vtk is not None:
            return self._query_vtk(p, within)
        d2 = np.empty(n)
        closest = np.empty((n, 3))
        cells = np.empty(n, dtype=np.int64)
        i64, dp = ctypes.c_int64, ctypes.c_double
        within2 = np.inf if within is None else float(within) ** 2
        self._lib.tc_closest_points(pointer(self.points, dp), pointer(self.triangles, i64), pointer(self.dims, i64), pointer(self.origin, dp), self.h,
                                    pointer(self.cell_start, i64), pointer(self.cell_tris, i64), n, pointer(p, dp), within2,
                                    pointer(d2, dp), pointer(closest, dp), pointer(cells, i64))
        return np.sqrt(d2), closest, cells

    def _query_vtk(self, p, within):
        n = len(p)
        dist = np.empty(n)
        closest = np.empty((n, 3))
        cells = np.empty(n, dtype=np.int64)
        c = [0.0, 0.0, 0.0]
        cell_id, sub_id, d2 = mutable(0), mutable(0), mutable(0.0)
        loc = self._vtk
        if within is None:
            for i, x in enumerate(p):
                loc.FindClosestPoint(x.tolist(), c, cell_id, sub_id, d2)
                dist[i], closest[i], cells[i] = np.sqrt(float(d2)), c, int(cell_id)
            return dist, closest, cells
        radius = float(within)
        for i, x in enumerate(p):
            if loc.FindClosestPointWithinRadius(x.tolist(), radius, c, cell_id, sub_id, d2):
                dist[i], closest[i], cells[i] = np.sqrt(float(d2)), c, int(cell_id)
            else:
                dist[i], closest[i], cells[i] = np.inf, np.nan, -1
        return dist, closest, cells
