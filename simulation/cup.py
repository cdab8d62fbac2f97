"""The deep-drawn cup: a revolved profile with the strain of deep drawing, its
temperature from the strain (eq. 5), and its FEA shell (the nominal forming result)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk
from vtkmodules.vtkCommonDataModel import VTK_QUAD, VTK_TRIANGLE, vtkUnstructuredGrid
from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridWriter

from ..errors import SimulationError
from ..materials import adiabatic_temperature_rise, get_material
from ..vtkglue.arrays import cell_array, make_points
from .shapes import RevolvedProfile

__all__ = ["DeepDrawnCup", "write_fea_vtu", "write_shell_vtu"]


class DeepDrawnCup(RevolvedProfile):
    """A deep-drawn cylindrical cup with a flange, in its own frame: axis +z, the
    outside of the bottom at z = 0, opening upwards.

    Dimensions in mm: ``diameter`` (inside of the wall, the punch's diameter; 120 as
    the thesis' cup), ``height`` (bottom outside to flange top), ``thickness``,
    ``punch_radius``, ``die_radius``, ``flange_radius`` (outer edge).

    Effective plastic strain follows deep drawing: low in the bottom, rising through
    the punch radius and up the wall, highest at the die radius, a little lower on the
    flange. The temperature rise is eq. (5) with ``material`` (default DC04).
    """

    kind = "cup"

    def __init__(
        self,
        *,
        diameter=120.0,
        height=60.0,
        thickness=1.0,
        punch_radius=8.0,
        die_radius=8.0,
        flange_radius=85.0,
        material="DC04",
        ambient=22.0,
        defect=None,
        arc_segments=12,
    ):
        self.diameter, self.height, self.thickness = float(diameter), float(height), float(thickness)
        self.punch_radius, self.die_radius, self.flange_radius = float(punch_radius), float(die_radius), float(flange_radius)
        self.material = get_material(material)
        t = self.thickness
        rw = self.diameter / 2 + t / 2
        if not (0 < t < self.punch_radius and self.flange_radius > rw + self.die_radius + t and self.height > self.punch_radius + self.die_radius + 2 * t):
            msg = "cup dimensions are inconsistent (check thickness, radii, flange and height)"
            raise SimulationError(msg)
        rp, rd = self.punch_radius + t / 2, self.die_radius + t / 2
        zb, zf = t / 2, self.height - t / 2
        pts = [(0.0, zb), (rw - rp, zb)]
        a = np.linspace(-np.pi / 2, 0.0, arc_segments + 1)[1:]
        pts += list(zip(rw - rp + rp * np.cos(a), zb + rp + rp * np.sin(a)))
        pts.append((rw, zf - rd))
        a = np.linspace(np.pi, np.pi / 2, arc_segments + 1)[1:]
        pts += list(zip(rw + rd + rd * np.cos(a), zf - rd + rd * np.sin(a)))
        pts.append((self.flange_radius, zf))
        mid = np.array(pts)
        seg = np.diff(mid, axis=0)
        seglen = np.linalg.norm(seg, axis=1)
        self.mid_profile = mid
        self.mid_arclength = np.concatenate([[0.0], np.cumsum(seglen)])
        # outward normals (dz, -dr) averaged at vertices
        tang = seg / seglen[:, None]
        vt = np.vstack([tang[:1], tang[:-1] + tang[1:], tang[-1:]])
        vt /= np.linalg.norm(vt, axis=1, keepdims=True)
        normal = np.column_stack([vt[:, 1], -vt[:, 0]])
        normal[0] = (0.0, -1.0)
        # miter: scale so that each offset segment stays parallel to its mid segment at t/2
        seg_normal = np.column_stack([tang[:, 1], -tang[:, 0]])
        cosine = np.ones(len(mid))
        cosine[1:-1] = np.sum(normal[1:-1] * seg_normal[1:], axis=1)
        normal = normal / cosine[:, None]
        outer = mid + 0.5 * t * normal
        inner = mid - 0.5 * t * normal
        outer[0, 0] = inner[0, 0] = 0.0
        profile = np.vstack([outer, inner[::-1]])
        # key points of the strain profile (arc length, strain)
        s = self.mid_arclength
        n_arc = arc_segments
        s_bottom_end = s[1]
        s_punch_end = s[1 + n_arc]
        s_wall_end = s[2 + n_arc]
        s_die_end = s[2 + 2 * n_arc]
        s_end = s[-1]
        self._strain_s = np.array([0.0, s_bottom_end, s_punch_end, s_wall_end, 0.5 * (s_wall_end + s_die_end), s_die_end, s_end])
        self._strain_v = np.array([0.02, 0.05, 0.14, 0.42, 0.52, 0.48, 0.36])
        super().__init__(profile, ambient=ambient, defect=defect)

    def wall_point(self, angle_deg, height_mm):
        """The point on the outer wall at ``angle_deg`` around the axis (from +x towards
        +y) and ``height_mm`` above the bottom's outside."""
        r = self.diameter / 2 + self.thickness
        a = np.deg2rad(angle_deg)
        return np.array([r * np.cos(a), r * np.sin(a), float(height_mm)])

    def _closest_arclength(self, rz):
        """Arc length along the mid profile of the point nearest each (r, z) (N, 2)."""
        a = self.mid_profile[:-1]
        ab = self.mid_profile[1:] - a
        ar, az, abr, abz = a[:, 0], a[:, 1], ab[:, 0], ab[:, 1]
        ab2 = abr * abr + abz * abz
        seglen = np.linalg.norm(ab, axis=1)
        out = np.empty(len(rz))
        # (points, segments) arrays of one coordinate each, a block of points at a time
        for start in range(0, len(rz), 4096):
            pr = rz[start : start + 4096, 0:1]
            pz = rz[start : start + 4096, 1:2]
            w = np.clip(((pr - ar) * abr + (pz - az) * abz) / ab2, 0.0, 1.0)
            er = pr - (ar + w * abr)
            ez = pz - (az + w * abz)
            j = np.argmin(er * er + ez * ez, axis=1)
            out[start : start + 4096] = self.mid_arclength[j] + w[np.arange(len(j)), j] * seglen[j]
        return out

    def strain_at_arclength(self, s):
        return np.interp(s, self._strain_s, self._strain_v)

    def strain(self, points):
        """Effective plastic strain at part-frame points (N, 3) (axisymmetric)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        rz = np.column_stack([np.hypot(points[:, 0], points[:, 1]), points[:, 2]])
        return self.strain_at_arclength(self._closest_arclength(rz))

    def rise(self, points):
        return adiabatic_temperature_rise(self.strain(points), self.material)

    def to_dict(self):
        return {
            "type": "cup",
            "diameter": self.diameter,
            "height": self.height,
            "thickness": self.thickness,
            "punch_radius": self.punch_radius,
            "die_radius": self.die_radius,
            "flange_radius": self.flange_radius,
            "material": self.material.to_dict(),
            "strain_profile": {"arclength": self._strain_s.tolist(), "strain": self._strain_v.tolist()},
            **self.base_dict(),
        }

    def shell_arclengths(self, spacing=2.0):
        """The mid profile resampled at about ``spacing`` mm along its arc length (its
        corners kept): the arc lengths of the shell mesh's rings (the first is the centre)."""
        total = self.mid_arclength[-1]
        return np.unique(np.concatenate([np.linspace(0.0, total, int(np.ceil(total / spacing)) + 1), self.mid_arclength]))

    def shell_coordinates(self, points):
        """Arc length along the mid profile and angle about the axis (radians, [0, 2π)) of
        part-frame points (N, 3)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        rz = np.column_stack([np.hypot(points[:, 0], points[:, 1]), points[:, 2]])
        return self._closest_arclength(rz), np.mod(np.arctan2(points[:, 1], points[:, 0]), 2 * np.pi)

    def fea_mesh(self, *, n_around=120, spacing=2.0):
        """The defect-free cup's mid-surface as an FEA-like shell mesh.

        Returns ``points (N, 3)``, ``quads (M, 4)``, ``strain (N,)``, ``temperature (N,)``
        where temperature is ambient + eq. (5).
        """
        s_new = self.shell_arclengths(spacing)
        mid = np.column_stack([np.interp(s_new, self.mid_arclength, self.mid_profile[:, 0]), np.interp(s_new, self.mid_arclength, self.mid_profile[:, 1])])
        n_prof = len(mid)
        theta = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
        r, z = mid[:, 0], mid[:, 1]
        # the centre point is shared; rings start at profile point 1
        pts = [np.array([[0.0, 0.0, z[0]]])]
        for j in range(1, n_prof):
            pts.append(np.column_stack([r[j] * np.cos(theta), r[j] * np.sin(theta), np.full(n_around, z[j])]))
        points = np.vstack(pts)
        quads = []
        ring = lambda j: 1 + (j - 1) * n_around
        nxt = (np.arange(n_around) + 1) % n_around
        cur = np.arange(n_around)
        # degenerate quads (triangles repeated) at the centre fan are avoided: fan of triangles
        fan = np.column_stack([np.zeros(n_around, int), ring(1) + cur, ring(1) + nxt, np.zeros(n_around, int)])
        for j in range(1, n_prof - 1):
            quads.append(np.column_stack([ring(j) + cur, ring(j + 1) + cur, ring(j + 1) + nxt, ring(j) + nxt]))
        quads = np.vstack(quads)
        s = np.concatenate([[0.0], np.repeat(s_new[1:], n_around)])
        strain = self.strain_at_arclength(s)
        temperature = self.ambient + adiabatic_temperature_rise(strain, self.material)
        return points, quads, fan[:, :3], strain, temperature


def write_fea_vtu(cup, path, *, n_around=120):
    """Write the defect-free cup as an FEA-like ``.vtu`` in the part's own frame (mm):
    shell cells of the mid-surface with point arrays ``EffectivePlasticStrain``,
    ``PredictedTemperature`` (°C) and ``Thickness`` (mm)."""
    points, quads, tris, strain, temperature = cup.fea_mesh(n_around=n_around)
    return write_shell_vtu(path, points, tris, quads, strain, temperature, cup.thickness)


def write_shell_vtu(path, points, triangles, quads, strain, temperature, thickness):
    """An FEA-like shell ``.vtu``: triangles and quads of a mid-surface with point arrays
    ``EffectivePlasticStrain``, ``PredictedTemperature`` (°C) and ``Thickness`` (mm)."""
    grid = vtkUnstructuredGrid()
    grid.SetPoints(make_points(points))
    cells = cell_array([*triangles, *quads])
    types = np.concatenate([np.full(len(triangles), VTK_TRIANGLE), np.full(len(quads), VTK_QUAD)]).astype(np.uint8)
    grid.SetCells(numpy_to_vtk(types, deep=True, array_type=3), cells)
    for name, values in (
        ("EffectivePlasticStrain", strain),
        ("PredictedTemperature", temperature),
        ("Thickness", np.full(len(points), thickness)),
    ):
        arr = numpy_to_vtk(np.ascontiguousarray(values, dtype=np.float64), deep=True)
        arr.SetName(name)
        grid.GetPointData().AddArray(arr)
    writer = vtkXMLUnstructuredGridWriter()
    writer.SetFileName(str(path))
    writer.SetInputData(grid)
    writer.SetDataModeToBinary()
    if writer.Write() != 1:
        msg = f"{path}: could not write the FEA file"
        raise OSError(msg)
    return Path(path)
