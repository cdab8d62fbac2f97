"""Known shapes for the synthetic rig, each with exact ray casting and a surface
temperature field, all in the part's own frame (mm, °C).

* :class:`Sphere` and :class:`Torus`: analytic (quadratic, quartic) ray casting.
* :class:`RevolvedProfile`: a closed polygon in the (r, z) half-plane turned about z;
  every segment is a cone frustum, a cylinder or an annulus, intersected exactly.
  :class:`CappedCylinder` and :class:`~.cup.DeepDrawnCup` are revolved profiles.

``intersect(origins, directions)`` returns ``(s, points)``: the ray parameter of the
first hit (``inf`` where the ray misses) and the hit points.
"""
from __future__ import annotations

import numpy as np

from ..errors import SimulationError

__all__ = ["Defect", "KnownObject", "Sphere", "Torus", "RevolvedProfile", "CappedCylinder"]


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
            raise SimulationError(msg)

    def __call__(self, points):
        d2 = np.sum((np.asarray(points) - self.center) ** 2, axis=-1)
        sigma = self.radius / 2.0
        return self.amplitude * np.exp(-0.5 * d2 / sigma**2)

    def to_dict(self):
        return {"center": self.center.tolist(), "radius": self.radius, "amplitude": self.amplitude}


class KnownObject:
    """Base of the known objects: the surface temperature is the ambient, plus the
    object's own rise (``rise(points)``), plus the defect's hot spot."""

    ambient = 22.0
    defect = None
    thread_safe = True  # intersect() and temperature() are pure numpy: views may be cast side by side

    def temperature(self, points):
        """Surface temperature (°C) at part-frame points (N, 3)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        value = self.ambient + self.rise(points)
        if self.defect is not None:
            value = value + self.defect(points)
        return value

    def base_dict(self):
        return {"ambient": self.ambient, "defect": None if self.defect is None else self.defect.to_dict()}


class Sphere(KnownObject):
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


class Torus(KnownObject):
    """Torus about the z axis through ``center``: tube radius ``minor`` at distance
    ``major`` from the axis. Ray casting solves the quartic exactly (companion-matrix
    eigenvalues, then Newton polishing)."""

    kind = "torus"

    def __init__(self, center=(0.0, 0.0, 20.0), major=50.0, minor=20.0, *, ambient=22.0, defect=None):
        self.center = np.asarray(center, dtype=float)
        self.major, self.minor = float(major), float(minor)
        if not 0 < self.minor < self.major:
            msg = f"torus needs 0 < minor < major, got minor={minor}, major={major}"
            raise SimulationError(msg)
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


class RevolvedProfile(KnownObject):
    """A closed polygon ``profile`` (M, 2) of ``(r, z)`` points (r >= 0), turned about
    the part's z axis. The polygon is closed implicitly (last point joins the first)."""

    kind = "revolved"

    def __init__(self, profile, *, ambient=22.0, defect=None):
        self.profile = np.asarray(profile, dtype=float)
        if self.profile.ndim != 2 or self.profile.shape[1] != 2 or len(self.profile) < 3:
            msg = f"profile must be (M >= 3, 2) points (r, z), got shape {self.profile.shape}"
            raise SimulationError(msg)
        if np.any(self.profile[:, 0] < 0):
            msg = "profile radii must be >= 0"
            raise SimulationError(msg)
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
        disc_sphere = b * b - c
        cand = np.nonzero(disc_sphere >= 0)[0]
        # where each ray is inside the bounding sphere, and so the heights it can meet there
        half = np.sqrt(np.maximum(disc_sphere[cand], 0.0))
        z_in = origins[cand, 2] + (-b[cand] - half) * directions[cand, 2]
        z_out = origins[cand, 2] + (-b[cand] + half) * directions[cand, 2]
        ray_zlo, ray_zhi = np.minimum(z_in, z_out), np.maximum(z_in, z_out)
        r0_all, z0_all = self._p0[:, 0], self._p0[:, 1]
        r1_all, z1_all = self._p1[:, 0], self._p1[:, 1]
        flat_all = np.abs(z1_all - z0_all) < 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            k_all = np.where(flat_all, 0.0, (r1_all - r0_all) / np.where(flat_all, 1.0, z1_all - z0_all))
        zlo_all, zhi_all = np.minimum(z0_all, z1_all), np.maximum(z0_all, z1_all)
        rlo_all, rhi_all = np.minimum(r0_all, r1_all), np.maximum(r0_all, r1_all)
        eps = 1e-9
        for start in range(0, cand.size, chunk):
            # only the segments within the chunk's heights can be hit (a chunk is a few
            # image rows: a narrow band of heights for a camera beside the part)
            lo, hi = ray_zlo[start : start + chunk].min() - 1e-6, ray_zhi[start : start + chunk].max() + 1e-6
            seg = (zhi_all >= lo) & (zlo_all <= hi)
            if not seg.any():
                continue
            r0, z0, k, flat = r0_all[seg], z0_all[seg], k_all[seg], flat_all[seg]
            zlo, zhi, rlo, rhi = zlo_all[seg], zhi_all[seg], rlo_all[seg], rhi_all[seg]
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


class CappedCylinder(RevolvedProfile):
    """A closed cylinder of ``radius`` from z = 0 to z = ``height``."""

    kind = "cylinder"

    def __init__(self, radius=40.0, height=80.0, *, ambient=22.0, defect=None):
        super().__init__([[0.0, 0.0], [radius, 0.0], [radius, height], [0.0, height]], ambient=ambient, defect=defect)
        self.radius, self.height = float(radius), float(height)

    def to_dict(self):
        return {**super().to_dict(), "type": "cylinder", "radius": self.radius, "height": self.height}
