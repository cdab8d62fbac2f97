"""A car-body-sized drawn panel: the large known object (thesis chapter 9's scale).

A sheet of ``length`` x ``width`` mm (part x, y) drawn ``depth`` mm up from a flat
flange by a punch with rounded corners, with a bead pressed along x across the top and
a gentle crown; the sheet is ``thickness`` mm thick and rests on its flange (z = 0).
Its strain is known from the drawn shape alone (:meth:`DrawnPanel.strain`): the
membrane stretch of the height field, ``ln sqrt(1 + |grad h|^2)``, plus a base biaxial
stretch over the punch and the bead's bending; the temperature rise is the cup's
adiabatic one of that strain (:func:`~thermocarve.materials.adiabatic_temperature_rise`).

The solid is a closed triangle mesh (top, bottom, rim) that the simulator renders
through its depth buffer (:meth:`~.mesh_object.TriangleMeshObject.render_view`);
its temperature is evaluated from the exact height field, not from the mesh.
"""
from __future__ import annotations

import numpy as np

from ..errors import SimulationError
from ..materials import adiabatic_temperature_rise, get_material
from .cup import write_shell_vtu
from .mesh_object import TriangleMeshObject

__all__ = ["DrawnPanel", "write_panel_fea_vtu"]


def _smoothstep(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _smoothstep_slope(t):
    inside = (t > 0.0) & (t < 1.0)
    return np.where(inside, 6.0 * t * (1.0 - t), 0.0)


class DrawnPanel(TriangleMeshObject):
    """The drawn panel (part frame, mm; the flange on the table at z = 0, the punch's
    face up).

    Parameters
    ----------
    length, width : the blank's outline (x, y), mm.
    depth : drawing depth of the punch face above the flange, mm.
    flange : width of the flat flange around the outline, mm.
    wall : horizontal run of the drawn wall (its slope), mm.
    corner : corner radius of the punch's outline, mm.
    bead_height, bead_width : the bead along x over the top (a Gaussian ridge of
        standard deviation ``bead_width / 2``), mm.
    crown : rise of the top's centre above its edge, mm.
    thickness : sheet thickness, mm.
    spacing : the mesh's grid step, mm.
    """

    kind = "panel"
    render_with_depth_buffer = True
    bounded_by_table = True  # the scan's bounds end at the table: no view carves below the sheet
    thread_safe = True  # rendered through the depth buffer and evaluated in numpy

    def __init__(self, *, length=1200.0, width=800.0, depth=80.0, flange=60.0, wall=160.0, corner=140.0, bead_height=8.0,
                 bead_width=28.0, crown=12.0, thickness=0.8, spacing=6.0, material="DC04", ambient=22.0, defect=None):
        self.length, self.width, self.depth = float(length), float(width), float(depth)
        self.flange, self.wall, self.corner = float(flange), float(wall), float(corner)
        self.bead_height, self.bead_width, self.crown = float(bead_height), float(bead_width), float(crown)
        self.thickness, self.spacing = float(thickness), float(spacing)
        self.material = get_material(material)
        if not (self.length > 0 and self.width > 0 and self.depth > 0 and self.thickness > 0 and self.spacing > 0):
            msg = "the panel's length, width, depth, thickness and spacing must be positive"
            raise SimulationError(msg)
        if 2 * (self.flange + self.wall + self.corner) >= min(self.length, self.width):
            msg = "the panel's flange, wall and corner leave no top: make the panel larger or them smaller"
            raise SimulationError(msg)
        points, triangles = self._solid()
        z = points[:, 2]
        super().__init__(points, triangles, np.full(len(points), ambient), ambient=ambient, defect=defect)
        self.point_temperature = self.temperature(points)
        self._z_range = (float(z.min()), float(z.max()))

    # the drawn shape ------------------------------------------------------------------
    def _inset(self, x, y):
        """Distance (mm) inwards from the blank's edge to the punch outline's offset
        curve through (x, y): 0 at the edge, growing towards the centre (rounded corners)."""
        ax = 0.5 * self.length - np.abs(x)
        ay = 0.5 * self.width - np.abs(y)
        r = self.flange + self.wall + self.corner  # the corners' rounding of the punch face
        cx, cy = np.maximum(r - ax, 0.0), np.maximum(r - ay, 0.0)
        return np.where((cx > 0) & (cy > 0), r - np.hypot(cx, cy), np.minimum(ax, ay))

    def height(self, x, y):
        """The sheet's mid-surface height h(x, y) (mm)."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        t = (self._inset(x, y) - self.flange) / self.wall
        rise = _smoothstep(t)
        crown = self.crown * (1.0 - (2 * x / self.length) ** 2) * (1.0 - (2 * y / self.width) ** 2)
        bead = self.bead_height * np.exp(-0.5 * (y / (0.5 * self.bead_width)) ** 2) * _smoothstep(2.0 * t - 1.0)
        return rise * (self.depth + crown) + bead

    def _gradient(self, x, y, step=0.25):
        hx = (self.height(x + step, y) - self.height(x - step, y)) / (2 * step)
        hy = (self.height(x, y + step) - self.height(x, y - step)) / (2 * step)
        return hx, hy

    def strain(self, points):
        """Effective plastic strain at part-frame points (N, 3), from (x, y) alone."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        x, y = points[:, 0], points[:, 1]
        hx, hy = self._gradient(x, y)
        membrane = 0.5 * np.log1p(hx * hx + hy * hy)
        t = (self._inset(x, y) - self.flange) / self.wall
        stretch = 0.04 * _smoothstep(t) + 0.06 * _smoothstep_slope(t)  # biaxial over the punch, most in the wall
        bead = 0.08 * np.exp(-0.5 * (y / (0.5 * self.bead_width)) ** 2) * _smoothstep(2.0 * t - 1.0)
        return membrane + stretch + bead

    def rise(self, points):
        return adiabatic_temperature_rise(self.strain(points), self.material)

    def _solid(self):
        """A closed triangle mesh of the sheet: top and bottom surfaces and the rim."""
        nx = int(np.ceil(self.length / self.spacing)) + 1
        ny = int(np.ceil(self.width / self.spacing)) + 1
        xs = np.linspace(-0.5 * self.length, 0.5 * self.length, nx)
        ys = np.linspace(-0.5 * self.width, 0.5 * self.width, ny)
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        H = self.height(X, Y)
        top = np.column_stack([X.ravel(), Y.ravel(), (H + self.thickness).ravel()])
        bottom = np.column_stack([X.ravel(), Y.ravel(), H.ravel()])
        n = nx * ny
        idx = np.arange(n).reshape(nx, ny)
        a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
        up = np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])  # counter-clockwise seen from +z
        down = up[:, ::-1] + n
        # the rim: the outline walked counter-clockwise (seen from +z), top to bottom
        ring = np.concatenate([idx[:, 0], idx[-1, 1:], idx[-2::-1, -1], idx[0, -2:0:-1]])
        nxt = np.roll(ring, -1)
        rim = np.vstack([np.column_stack([ring, ring + n, nxt + n]), np.column_stack([ring, nxt + n, nxt])])
        return np.vstack([top, bottom]), np.vstack([up, down, rim])

    def bounds(self):
        return np.array([-0.5 * self.length, 0.5 * self.length, -0.5 * self.width, 0.5 * self.width,
                         self._z_range[0] if hasattr(self, "_z_range") else 0.0,
                         self._z_range[1] if hasattr(self, "_z_range") else self.depth + self.crown + self.bead_height + self.thickness])

    def fea_mesh(self, *, spacing=10.0):
        """The defect-free sheet's mid-surface as an FEA-like quad shell:
        ``points (N, 3)``, ``quads (M, 4)``, ``strain (N,)``, ``temperature (N,)``."""
        nx = int(np.ceil(self.length / spacing)) + 1
        ny = int(np.ceil(self.width / spacing)) + 1
        X, Y = np.meshgrid(np.linspace(-0.5 * self.length, 0.5 * self.length, nx),
                           np.linspace(-0.5 * self.width, 0.5 * self.width, ny), indexing="ij")
        points = np.column_stack([X.ravel(), Y.ravel(), (self.height(X, Y) + 0.5 * self.thickness).ravel()])
        idx = np.arange(nx * ny).reshape(nx, ny)
        quads = np.column_stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()])
        strain = self.strain(points)
        return points, quads, strain, self.ambient + adiabatic_temperature_rise(strain, self.material)

    def to_dict(self):
        return {"type": self.kind, "length": self.length, "width": self.width, "depth": self.depth, "flange": self.flange,
                "wall": self.wall, "corner": self.corner, "bead_height": self.bead_height, "bead_width": self.bead_width,
                "crown": self.crown, "thickness": self.thickness, "spacing": self.spacing, "material": self.material.to_dict(),
                "n_points": len(self.points), "n_triangles": len(self.triangles), **self.base_dict()}


def write_panel_fea_vtu(panel, path, *, spacing=10.0):
    """The defect-free panel as an FEA-like ``.vtu`` (part frame, mm): quad shells of the
    mid-surface with ``EffectivePlasticStrain``, ``PredictedTemperature`` (°C) and
    ``Thickness`` (mm)."""
    points, quads, strain, temperature = panel.fea_mesh(spacing=spacing)
    return write_shell_vtu(path, points, np.zeros((0, 3), dtype=np.int64), quads, strain, temperature, panel.thickness)
