"""Known objects for the synthetic rig, each with exact ray casting and a surface
temperature field, all in the part's own frame (mm, °C).

* :class:`Sphere` and :class:`Torus`: analytic (quadratic, quartic) ray casting.
* :class:`RevolvedProfile`: a closed polygon in the (r, z) half-plane turned about z;
  every segment is a cone frustum, a cylinder or an annulus, intersected exactly.
  :func:`capped_cylinder` and :class:`DeepDrawnCup` are revolved profiles.
* :class:`TriangleMeshObject`: any closed triangle mesh with a point temperature field,
  ray cast with VTK's OBB tree (independent of the fusion code it tests).

``intersect(origins, directions)`` returns ``(s, points)``: the ray parameter of the
first hit (``inf`` where the ray misses) and the hit points.
"""
from __future__ import annotations

import numpy as np

from ..materials import adiabatic_temperature_rise, get_material

__all__ = [
    "Defect",
    "Sphere",
    "Torus",
    "RevolvedProfile",
    "capped_cylinder",
    "DeepDrawnCup",
    "TriangleMeshObject",
]


class Defect:
    """A local hot spot: ``amplitude`` °C at ``center`` (part frame), a Gaussian of
    standard deviation ``radius / 2`` in 3-D distance (so it falls to e^-2 ≈ 13.5 % at
    ``radius``)."""

    def __init__(self, center, radius, amplitude):
        self.center = np.asarray(center, dtype=float).reshape(3)
        self.radius = float(radius)
        self.amplitude = float(amplitude)
        if not self.radius > 0:
            msg = f"defect radius must be positive, got {radius}"
            raise ValueError(msg)

    def __call__(self, points):
        d2 = np.sum((np.asarray(points) - self.center) ** 2, axis=-1)
        sigma = self.radius / 2.0
        return self.amplitude * np.exp(-0.5 * d2 / sigma**2)

    def to_dict(self):
        return {"center": self.center.tolist(), "radius": self.radius, "amplitude": self.amplitude}


class _Object:
    ambient = 22.0
    defect = None

    def temperature(self, points):
        """Surface temperature (°C) at part-frame points (N, 3)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        value = self.ambient + self.rise(points)
        if self.defect is not None:
            value = value + self.defect(points)
        return value

    def base_dict(self):
        return {"ambient": self.ambient, "defect": None if self.defect is None else self.defect.to_dict()}


class Sphere(_Object):
    """Sphere of ``radius`` at ``center``; the field rises with height (z) and angle."""

    kind = "sphere"

    def __init__(self, center=(0.0, 0.0, 50.0), radius=50.0, *, ambient=22.0, defect=None):
        self.center = np.asarray(center, dtype=float)
        self.radius = float(radius)
        self.ambient = float(ambient)
        self.defect = defect

    def bounds(self):
        c, r = self.center, self.radius
        return np.array([c[0] - r, c[0] + r, c[1] - r, c[1] + r, c[2] - r, c[2] + r])

    def rise(self, points):
        q = (points - self.center) / self.radius
        return 15.0 + 6.0 * q[:, 2] + 3.0 * q[:, 0] * q[:, 1]

    def intersect(self, origins, directions):
        oc = origins - self.center
        b = np.einsum("ij,ij->i", oc, directions)
        c = np.einsum("ij,ij->i", oc, oc) - self.radius**2
        disc = b * b - c
        hit = disc >= 0
        root = np.sqrt(np.where(hit, disc, 0.0))
        s1, s2 = -b - root, -b + root
        s = np.where(s1 > 1e-9, s1, np.where(s2 > 1e-9, s2, np.inf))
        s = np.where(hit, s, np.inf)
        return s, origins + np.where(np.isfinite(s), s, 0.0)[:, None] * directions

    def to_dict(self):
        return {"type": self.kind, "center": self.center.tolist(), "radius": self.radius, **self.base_dict()}


class Torus(_Object):
    """Torus about the z axis through ``center``: tube radius ``minor`` at distance
    ``major`` from the axis. Ray casting solves the quartic exactly (companion-matrix
    eigenvalues, then Newton polishing)."""

    kind = "torus"

    def __init__(self, center=(0.0, 0.0, 20.0), major=50.0, minor=20.0, *, ambient=22.0, defect=None):
        self.center = np.asarray(center, dtype=float)
        self.major, self.minor = float(major), float(minor)
        if not 0 < self.minor < self.major:
            msg = f"torus needs 0 < minor < major, got minor={minor}, major={major}"
            raise ValueError(msg)
        self.ambient = float(ambient)
        self.defect = defect

    def bounds(self):
        c, R, r = self.center, self.major, self.minor
        return np.array([c[0] - R - r, c[0] + R + r, c[1] - R - r, c[1] + R + r, c[2] - r, c[2] + r])

    def rise(self, points):
        q = points - self.center
        phi = np.arctan2(q[:, 1], q[:, 0])
        return 12.0 + 5.0 * np.cos(phi) + 4.0 * q[:, 2] / self.minor

    def intersect(self, origins, directions):
        n = len(origins)
        s_out = np.full(n, np.inf)
        o = origins - self.center
        d = directions
        R, r = self.major, self.minor
        # bounding sphere pre-test
        b = np.einsum("ij,ij->i", o, d)
        c = np.einsum("ij,ij->i", o, o) - (R + r) ** 2
        cand = np.nonzero(b * b - c >= 0)[0]
        if cand.size == 0:
            return s_out, origins.copy()
        o, d = o[cand], d[cand]
        # |p|^2 + R^2 - r^2)^2 = 4 R^2 (px^2 + py^2),  p = o + s d, |d| = 1
        od = np.einsum("ij,ij->i", o, d)
        oo = np.einsum("ij,ij->i", o, o)
        k = oo + R * R - r * r
        a3 = 4.0 * od
        a2 = 2.0 * k + 4.0 * od * od - 4.0 * R * R * (d[:, 0] ** 2 + d[:, 1] ** 2)
        a1 = 4.0 * k * od - 8.0 * R * R * (o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1])
        a0 = k * k - 4.0 * R * R * (o[:, 0] ** 2 + o[:, 1] ** 2)
        comp = np.zeros((len(cand), 4, 4))
        comp[:, 0, :] = -np.column_stack([a3, a2, a1, a0])
        comp[:, 1, 0] = comp[:, 2, 1] = comp[:, 3, 2] = 1.0
        roots = np.linalg.eigvals(comp)
        real = np.abs(roots.imag) <= 1e-6 * (1.0 + np.abs(roots.real))
        sr = roots.real.copy()
        # Newton polishing of each real root
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            for _ in range(3):
                f = (((sr + a3[:, None]) * sr + a2[:, None]) * sr + a1[:, None]) * sr + a0[:, None]
                df = ((4.0 * sr + 3.0 * a3[:, None]) * sr + 2.0 * a2[:, None]) * sr + a1[:, None]
                step = np.where(np.abs(df) > 1e-12, f / df, 0.0)
                sr = sr - np.where(np.isfinite(step), step, 0.0)
        sr = np.where(real & (sr > 1e-9), sr, np.inf)
        s_out[cand] = sr.min(axis=1)
        return s_out, origins + np.where(np.isfinite(s_out), s_out, 0.0)[:, None] * directions

    def to_dict(self):
        return {"type": self.kind, "center": self.center.tolist(), "major": self.major, "minor": self.minor, **self.base_dict()}


class RevolvedProfile(_Object):
    """A closed polygon ``profile`` (M, 2) of ``(r, z)`` points (r >= 0), turned about
    the part's z axis. The polygon is closed implicitly (last point joins the first)."""

    kind = "revolved"

    def __init__(self, profile, *, ambient=22.0, defect=None):
        self.profile = np.asarray(profile, dtype=float)
        if self.profile.ndim != 2 or self.profile.shape[1] != 2 or len(self.profile) < 3:
            msg = f"profile must be (M >= 3, 2) points (r, z), got shape {self.profile.shape}"
            raise ValueError(msg)
        if np.any(self.profile[:, 0] < 0):
            msg = "profile radii must be >= 0"
            raise ValueError(msg)
        self.ambient = float(ambient)
        self.defect = defect
        p0 = self.profile
        p1 = np.roll(self.profile, -1, axis=0)
        keep = np.any(np.abs(p1 - p0) > 1e-12, axis=1) & ~((p0[:, 0] == 0) & (p1[:, 0] == 0))
        self._p0, self._p1 = p0[keep], p1[keep]

    def bounds(self):
        rmax = self.profile[:, 0].max()
        return np.array([-rmax, rmax, -rmax, rmax, self.profile[:, 1].min(), self.profile[:, 1].max()])

    def rise(self, points):
        z = points[:, 2]
        zmin, zmax = self.profile[:, 1].min(), self.profile[:, 1].max()
        return 10.0 + 10.0 * (z - zmin) / max(zmax - zmin, 1e-9)

    def intersect(self, origins, directions, *, chunk=4096):
        n = len(origins)
        s_out = np.full(n, np.inf)
        rmax = self.profile[:, 0].max()
        zmin, zmax = self.profile[:, 1].min(), self.profile[:, 1].max()
        # bounding sphere of the revolved polygon
        centre = np.array([0.0, 0.0, 0.5 * (zmin + zmax)])
        radius = np.hypot(rmax, 0.5 * (zmax - zmin)) * 1.0001
        oc = origins - centre
        b = np.einsum("ij,ij->i", oc, directions)
        c = np.einsum("ij,ij->i", oc, oc) - radius**2
        cand = np.nonzero(b * b - c >= 0)[0]
        r0, z0 = self._p0[:, 0], self._p0[:, 1]
        r1, z1 = self._p1[:, 0], self._p1[:, 1]
        flat = np.abs(z1 - z0) < 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.where(flat, 0.0, (r1 - r0) / np.where(flat, 1.0, z1 - z0))
        zlo, zhi = np.minimum(z0, z1), np.maximum(z0, z1)
        rlo, rhi = np.minimum(r0, r1), np.maximum(r0, r1)
        eps = 1e-9
        for start in range(0, cand.size, chunk):
            idx = cand[start : start + chunk]
            o, d = origins[idx], directions[idx]
            px, py, pz = o[:, 0:1], o[:, 1:2], o[:, 2:3]
            dx, dy, dz = d[:, 0:1], d[:, 1:2], d[:, 2:3]
            best = np.full(len(idx), np.inf)
            # cones and cylinders
            A = r0 + (pz - z0) * k
            B = dz * k
            qa = dx * dx + dy * dy - B * B
            qb = 2.0 * (px * dx + py * dy - A * B)
            qc = px * px + py * py - A * A
            with np.errstate(divide="ignore", invalid="ignore"):
                disc = qb * qb - 4.0 * qa * qc
                ok = (disc >= 0) & ~flat
                root = np.sqrt(np.where(ok, disc, 0.0))
                lin = np.abs(qa) < 1e-14
                sa = np.where(lin, -qc / qb, (-qb - root) / (2.0 * qa))
                sb = np.where(lin, np.inf, (-qb + root) / (2.0 * qa))
            for s in (sa, sb):
                zz = pz + s * dz
                rr = r0 + (zz - z0) * k
                valid = ok & (s > eps) & (zz >= zlo - eps) & (zz <= zhi + eps) & (rr >= -eps)
                best = np.minimum(best, np.where(valid, s, np.inf).min(axis=1))
            # annuli (horizontal segments)
            with np.errstate(divide="ignore", invalid="ignore"):
                s = (z0 - pz) / dz
                hx, hy = px + s * dx, py + s * dy
                rr = np.sqrt(hx * hx + hy * hy)
                valid = flat & (s > eps) & (rr >= rlo - eps) & (rr <= rhi + eps) & np.isfinite(s)
            best = np.minimum(best, np.where(valid, s, np.inf).min(axis=1))
            s_out[idx] = best
        return s_out, origins + np.where(np.isfinite(s_out), s_out, 0.0)[:, None] * directions

    def to_dict(self):
        return {"type": self.kind, "profile": self.profile.tolist(), **self.base_dict()}


def capped_cylinder(radius=40.0, height=80.0, *, ambient=22.0, defect=None):
    """A closed cylinder of ``radius`` from z = 0 to z = ``height``."""
    obj = RevolvedProfile([[0.0, 0.0], [radius, 0.0], [radius, height], [0.0, height]], ambient=ambient, defect=defect)
    obj.kind = "cylinder"
    obj.radius, obj.height = float(radius), float(height)
    base = obj.to_dict

    def to_dict():
        data = base()
        data.update(type="cylinder", radius=obj.radius, height=obj.height)
        return data

    obj.to_dict = to_dict
    return obj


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
            raise ValueError(msg)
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
        b = self.mid_profile[1:]
        ab = b - a
        out = np.empty(len(rz))
        for start in range(0, len(rz), 8192):
            p = rz[start : start + 8192, None, :]
            w = np.clip(np.sum((p - a) * ab, axis=2) / np.sum(ab * ab, axis=1), 0.0, 1.0)
            q = a + w[..., None] * ab
            d2 = np.sum((p - q) ** 2, axis=2)
            j = np.argmin(d2, axis=1)
            rows = np.arange(len(j))
            out[start : start + 8192] = self.mid_arclength[j] + w[rows, j] * np.linalg.norm(ab[j], axis=1)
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

    def fea_mesh(self, *, n_around=120, spacing=2.0):
        """The defect-free cup's mid-surface as an FEA-like shell mesh.

        Returns ``points (N, 3)``, ``quads (M, 4)``, ``strain (N,)``, ``temperature (N,)``
        where temperature is ambient + eq. (5).
        """
        # resample the mid profile at about `spacing` mm along its arc length
        total = self.mid_arclength[-1]
        s_new = np.unique(np.concatenate([np.linspace(0.0, total, int(np.ceil(total / spacing)) + 1), self.mid_arclength]))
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
        ring = lambda j: 1 + (j - 1) * n_around  # noqa: E731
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


class TriangleMeshObject(_Object):
    """Any closed triangle mesh (part frame) with a temperature per point.

    Parameters
    ----------
    points : (N, 3); triangles : (M, 3) int; point_temperature : (N,) °C.
    """

    kind = "mesh"

    def __init__(self, points, triangles, point_temperature, *, ambient=22.0, defect=None):
        self.points = np.asarray(points, dtype=float)
        self.triangles = np.asarray(triangles, dtype=np.int64)
        self.point_temperature = np.asarray(point_temperature, dtype=float)
        if self.points.ndim != 2 or self.points.shape[1] != 3:
            msg = f"points must be (N, 3), got {self.points.shape}"
            raise ValueError(msg)
        if self.triangles.ndim != 2 or self.triangles.shape[1] != 3 or self.triangles.max() >= len(self.points):
            msg = "triangles must be (M, 3) indices into points"
            raise ValueError(msg)
        if self.point_temperature.shape != (len(self.points),):
            msg = f"point_temperature must be ({len(self.points)},), got {self.point_temperature.shape}"
            raise ValueError(msg)
        self.ambient = float(ambient)
        self.defect = defect
        self._tree = None

    def bounds(self):
        lo, hi = self.points.min(axis=0), self.points.max(axis=0)
        return np.array([lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]])

    def _locator(self):
        if self._tree is None:
            from vtkmodules.vtkFiltersGeneral import vtkOBBTree

            from ..vtk_utils import polydata

            poly = polydata(self.points, self.triangles)
            tree = vtkOBBTree()
            tree.SetDataSet(poly)
            tree.BuildLocator()
            self._poly, self._tree = poly, tree
        return self._tree

    def intersect(self, origins, directions):
        from vtkmodules.vtkCommonCore import vtkIdList, vtkPoints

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

    def interpolate(self, points):
        """Barycentric interpolation of the point field at points on the mesh (N, 3),
        in the triangle nearest each point (VTK cell locator)."""
        from vtkmodules.vtkCommonCore import mutable
        from vtkmodules.vtkCommonDataModel import vtkCellLocator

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
        from ..geometry import interpolate_in_triangles

        return interpolate_in_triangles(points, self.points, self.triangles[cells], self.point_temperature)

    def to_dict(self):
        return {"type": self.kind, "n_points": len(self.points), "n_triangles": len(self.triangles), **self.base_dict()}
