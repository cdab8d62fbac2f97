"""The part cooling between the press opening and each shot, for the simulator.

``heat`` (the default for sheet parts: the cup and triangle-mesh objects): the shell heat
equation of :mod:`thermocarve.heat` (conduction along the sheet, convection and
radiation from both faces) run forward from the end-of-forming field; each view sees the
field at its own time, interpolated from the shell onto the rendered surface (the fine
detail of the end-of-forming field is kept, its change in time comes from the shell).
``newton``: every point decays exponentially to the ambient with ``tau_s`` (no heat flow
along the sheet; the only model for the solid test shapes).

Times: a view taken ``t`` s after the first shot sees the part ``delay_s + t`` s after
the press opened.
"""
from __future__ import annotations

import numpy as np

from ..errors import SimulationError
from ..filters.registration import closest_point_distances
from ..geometry import interpolate_in_triangles
from ..heat import ShellHeat, film_coefficient, radiation_coefficient
from ..materials import get_material
from .cup import DeepDrawnCup
from .mesh_object import TriangleMeshObject

__all__ = ["SimulatedCooling", "COOLING_MODELS", "shell_of"]

COOLING_MODELS = ("auto", "heat", "newton")


def shell_of(obj, *, n_around=180, spacing=2.0):
    """The sheet of a simulator object for the heat model: ``(points, triangles,
    thickness mm, material)``, or ``None`` for a solid shape."""
    if isinstance(obj, DeepDrawnCup):
        points, quads, fan, _, _ = obj.fea_mesh(n_around=n_around, spacing=spacing)
        tris = np.vstack([fan, quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
        return points, tris, obj.thickness, obj.material
    if isinstance(obj, TriangleMeshObject):
        return obj.points, obj.triangles, getattr(obj, "thickness", 1.0), get_material(getattr(obj, "material", "DC04"))
    return None


class SimulatedCooling:
    """Cooling of ``obj`` seen at ``times`` (s after the first shot, one per view)."""

    def __init__(self, obj, times, *, tau_s, delay_s=0.0, model="auto", ambient=22.0, emissivity=0.95, dt=1.0):
        if model not in COOLING_MODELS:
            msg = f"unknown cooling model {model!r}; choose one of {COOLING_MODELS}"
            raise SimulationError(msg)
        if not (np.isfinite(delay_s) and delay_s >= 0):
            msg = f"the transfer delay must be a non-negative number of seconds, got {delay_s!r}"
            raise SimulationError(msg)
        self.obj, self.times = obj, np.asarray(times, dtype=float)
        self.tau_s, self.delay_s, self.ambient, self.emissivity = float(tau_s), float(delay_s), float(ambient), float(emissivity)
        shell = shell_of(obj)
        if model == "auto":
            model = "heat" if shell is not None else "newton"
        if model == "heat" and shell is None:
            msg = f"the heat model needs a sheet part (the cup or a triangle mesh), not a {getattr(obj, 'kind', 'solid')}: use the newton model"
            raise SimulationError(msg)
        self.model = model
        self.h = self.h_convection = float("nan")
        self.h_radiation = radiation_coefficient(emissivity, ambient)
        if model == "heat":
            points, tris, thickness, material = shell
            try:
                self.h_convection = film_coefficient(tau_s, rho=material.rho, c=material.c, thickness_m=thickness * 1e-3, emissivity=emissivity, ambient_c=ambient)
            except ValueError as exc:
                raise SimulationError(str(exc)) from exc
            self.h = self.h_convection + self.h_radiation
            self.material = material
            self.shell_points, self.shell_triangles = points, tris
            self.heat = ShellHeat(points, tris, thickness, rho=material.rho, c=material.c, conductivity=material.conductivity, emissivity=emissivity)
            self.initial = obj.temperature(points)
            self.fields = self.heat.solve(self.initial, self.delay_s + self.times, h=self.h_convection, ambient=ambient, dt=dt)
            self._locator = None
        else:
            material = getattr(obj, "material", None) or get_material("DC04")
            self.h = material.rho * material.c * getattr(obj, "thickness", 1.0) * 1e-3 / (2 * self.tau_s)

    def field_at(self, time_s):
        """The shell's temperature (heat model) ``time_s`` after the press opened."""
        return self.heat.solve(self.initial, [time_s], h=self.h_convection, ambient=self.ambient)[0]

    def apply(self, index, points, temps):
        """The temperatures ``temps`` (end of forming) of part-frame surface ``points`` as
        view ``index`` sees them."""
        if len(points) == 0:
            return temps
        if self.model == "newton":
            return self.ambient + (temps - self.ambient) * np.exp(-(self.delay_s + self.times[index]) / self.tau_s)
        change = self.fields[index] - self.initial
        return temps + self._on_surface(points, change)

    def _on_surface(self, points, values):
        obj = self.obj
        if isinstance(obj, DeepDrawnCup):
            s_rings = obj.shell_arclengths(2.0)
            n_around = (len(self.shell_points) - 1) // (len(s_rings) - 1)
            s, theta = obj.shell_coordinates(points)
            k = theta / (2 * np.pi / n_around)
            k0 = np.floor(k).astype(np.int64) % n_around
            wk = k - np.floor(k)
            k1 = (k0 + 1) % n_around
            j = np.clip(np.searchsorted(s_rings, s, side="right") - 1, 1, len(s_rings) - 2)
            ws = np.clip((s - s_rings[j]) / (s_rings[j + 1] - s_rings[j]), 0.0, 1.0)

            def ring(jj):
                base = 1 + (jj - 1) * n_around
                return (1 - wk) * values[base + k0] + wk * values[base + k1]

            out = (1 - ws) * ring(j) + ws * ring(j + 1)
            centre = s < s_rings[1]
            if centre.any():
                f = s[centre] / s_rings[1]
                first = (1 - wk[centre]) * values[1 + k0[centre]] + wk[centre] * values[1 + k1[centre]]
                out[centre] = (1 - f) * values[0] + f * first
            return out
        _, closest, cells = closest_point_distances(points, self.shell_points, self.shell_triangles)
        return interpolate_in_triangles(closest, self.shell_points, self.shell_triangles[cells], values)

    def to_dict(self):
        return {"model": self.model, "tau_s": self.tau_s, "h": self.h, "h_convection": self.h_convection, "h_radiation": self.h_radiation,
                "delay_s": self.delay_s, "emissivity": self.emissivity, "ambient_c": self.ambient,
                "view_times_since_press_s": (self.delay_s + self.times).tolist()}
