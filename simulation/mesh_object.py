"""Any closed triangle mesh with a point temperature field as a known object, ray cast
with VTK's OBB tree (independent of the fusion code it tests)."""
from __future__ import annotations

import numpy as np
from vtkmodules.vtkCommonCore import mutable, vtkIdList, vtkPoints
from vtkmodules.vtkCommonDataModel import vtkCellLocator
from vtkmodules.vtkFiltersGeneral import vtkOBBTree

from ..errors import SimulationError
from ..filters.rasterise import rasterise
from ..geometry import interpolate_in_triangles
from ..vtkglue.arrays import polydata
from .shapes import KnownObject

__all__ = ["TriangleMeshObject"]


class TriangleMeshObject(KnownObject):
    """Any closed triangle mesh (part frame) with a temperature per point.

    Parameters
    ----------
    points : (N, 3); triangles : (M, 3) int; point_temperature : (N,) °C.
    """

    kind = "mesh"
    thread_safe = False  # one VTK locator shared by every ray
    render_with_depth_buffer = False

    def __init__(self, points, triangles, point_temperature, *, ambient=22.0, defect=None):
        self.points = np.asarray(points, dtype=float)
        self.triangles = np.asarray(triangles, dtype=np.int64)
        self.point_temperature = np.asarray(point_temperature, dtype=float)
        if self.points.ndim != 2 or self.points.shape[1] != 3:
            msg = f"points must be (N, 3), got {self.points.shape}"
            raise SimulationError(msg)
        if self.triangles.ndim != 2 or self.triangles.shape[1] != 3 or self.triangles.max() >= len(self.points):
            msg = "triangles must be (M, 3) indices into points"
            raise SimulationError(msg)
        if self.point_temperature.shape != (len(self.points),):
            msg = f"point_temperature must be ({len(self.points)},), got {self.point_temperature.shape}"
            raise SimulationError(msg)
        self.ambient = float(ambient)
        self.defect = defect
        self._tree = None

    def bounds(self):
        lo, hi = self.points.min(axis=0), self.points.max(axis=0)
        return np.array([lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]])

    def _locator(self):
        if self._tree is None:


            poly = polydata(self.points, self.triangles)
            tree = vtkOBBTree()
            tree.SetDataSet(poly)
            tree.BuildLocator()
            self._poly, self._tree = poly, tree
        return self._tree

    def intersect(self, origins, directions):
        tree = self._locator()
        lo, hi = self.points.min(axis=0), self.points.max(axis=0)
        far = 10.0 * (np.linalg.norm(hi - lo) + np.linalg.norm(origins[0] - lo))
        n = len(origins)
        s_out = np.full(n, np.inf)
        # cheap slab test against the bounding box
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (lo - origins) / directions
            t2 = (hi - origins) / directions
        tmin = np.nanmax(np.minimum(t1, t2), axis=1)
        tmax = np.nanmin(np.maximum(t1, t2), axis=1)
        cand = np.nonzero(tmax >= np.maximum(tmin, 0.0))[0]
        hits, ids = vtkPoints(), vtkIdList()
        for i in cand:
            p0 = origins[i]
            p1 = p0 + far * directions[i]
            if tree.IntersectWithLine(p0.tolist(), p1.tolist(), hits, ids) != 0 and hits.GetNumberOfPoints():
                x = np.array(hits.GetPoint(0))
                s_out[i] = float(np.dot(x - p0, directions[i]))
        return s_out, origins + np.where(np.isfinite(s_out), s_out, 0.0)[:, None] * directions

    def rise(self, points):
        return self.interpolate(points) - self.ambient

    def render_view(self, camera, part_to_world):
        """Render one view through a depth buffer of the mesh (the rasteriser, at the
        pixel centres) instead of one ray per pixel: ``(hit (H, W), part-frame points
        (H*W, 3))``, the points where each pixel's ray meets the nearest triangle. The
        objects that set ``render_with_depth_buffer`` (large meshes) are rendered so."""
        world = self.points @ part_to_world[:3, :3].T + part_to_world[:3, 3]
        uv, depth = camera.project(world, return_depth=True)
        buffer, _ = rasterise(uv[:, 0], uv[:, 1], depth, self.triangles, camera.width, camera.height)
        hit = np.isfinite(buffer)
        origins, dirs = camera.pixel_rays()
        along = dirs @ camera.R[2]  # the camera-frame depth per unit of ray parameter
        s = np.where(hit.ravel(), buffer.ravel(), 0.0) / along
        inv = np.linalg.inv(part_to_world)
        points = origins + s[:, None] * dirs
        return hit, points @ inv[:3, :3].T + inv[:3, 3]

    def interpolate(self, points):
        """Barycentric interpolation of the point field at points on the mesh (N, 3),
        in the triangle nearest each point (VTK cell locator)."""

        self._locator()
        if getattr(self, "_cell_locator", None) is None:
            self._cell_locator = vtkCellLocator()
            self._cell_locator.SetDataSet(self._poly)
            self._cell_locator.BuildLocator()
        loc = self._cell_locator
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        cells = np.empty(len(points), dtype=np.int64)
        closest = [0.0, 0.0, 0.0]
        cell_id, sub_id, dist2 = mutable(0), mutable(0), mutable(0.0)
        for k, p in enumerate(points):
            loc.FindClosestPoint(p.tolist(), closest, cell_id, sub_id, dist2)
            cells[k] = int(cell_id)

        return interpolate_in_triangles(points, self.points, self.triangles[cells], self.point_temperature)

    def to_dict(self):
        return {"type": self.kind, "n_points": len(self.points), "n_triangles": len(self.triangles), **self.base_dict()}
