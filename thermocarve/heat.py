"""Heat transfer in a thin sheet after forming (core, numpy and scipy.sparse, no VTK).

The part is a shell: a triangle mid-surface with a thickness per node. Its temperature
obeys the shell heat equation

    ρ c t ∂T/∂t = ∇·(k t ∇T) - 2 h (T - Ta) - 2 ε σ (T⁴ - Ta⁴)

(both faces lose heat by convection ``h`` and by radiation with emissivity ``ε``; kelvin
in the radiation term). It is discretised with linear (P1) triangles and a lumped
(diagonal) heat capacity, and stepped implicitly in time: BDF2 after one implicit-Euler
step, the radiation linearised at the ambient in the matrix and its remainder taken from
the extrapolated solution, so that one sparse LU factorisation serves every step (the
Euler step's matrix differs from it by a diagonal: it is solved by conjugate gradients
with that factorisation as the preconditioner, a dozen of its solves, not a second
factorisation).

A uniform plate of thickness ``t`` with convection only cools as ``exp(-t_s / τ)`` with
``τ = ρ c t / (2 h)``; :func:`film_coefficient` turns a time constant into the convection
coefficient that, together with the radiation linearised at the ambient, gives exactly
that time constant near the ambient (what the user of a cooling time constant means).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from .errors import InputError
from .threads import blas_on_one_thread, ordered_imap

__all__ = ["SIGMA", "ShellHeat", "CoolingParameters", "film_coefficient", "radiation_coefficient", "plate_time_constant"]

SIGMA = 5.670374419e-8  # Stefan-Boltzmann, W/(m² K⁴)
KELVIN = 273.15


def radiation_coefficient(emissivity, ambient_c):
    """The radiation's heat-transfer coefficient linearised at the ambient, W/(m² K): 4 ε σ Ta³."""
    return 4.0 * float(emissivity) * SIGMA * (float(ambient_c) + KELVIN) ** 3


def film_coefficient(tau_s, *, rho, c, thickness_m, emissivity, ambient_c):
    """The convection coefficient h (W/(m² K)) for which a uniform plate of ``thickness_m``
    cools near the ambient with time constant ``tau_s`` (radiation included, linearised):
    ``h + 4εσTa³ = ρ c t / (2 τ)``. Raises :class:`InputError` when radiation alone cools
    faster than ``tau_s``."""
    total = rho * c * thickness_m / (2.0 * float(tau_s))
    h = total - radiation_coefficient(emissivity, ambient_c)
    if h < 0:
        msg = (f"a cooling time constant of {tau_s:.4g} s is longer than radiation alone allows for this sheet "
               f"(emissivity {emissivity}, ambient {ambient_c} °C: at most {rho * c * thickness_m / (2 * radiation_coefficient(emissivity, ambient_c)):.4g} s)")
        raise InputError(msg)
    return h


def plate_time_constant(h, *, rho, c, thickness_m, emissivity, ambient_c):
    """The inverse of :func:`film_coefficient`: τ of a uniform plate near the ambient."""
    return rho * c * thickness_m / (2.0 * (float(h) + radiation_coefficient(emissivity, ambient_c)))


@dataclass
class CoolingParameters:
    """How a part cools after the press opens: ``tau_s`` (the uniform plate's time
    constant near the ambient), ``h`` (convection, W/(m² K)), ``delay_s`` (press opening
    to the first shot), ``ambient_c``, ``emissivity`` and the ``model`` (``heat``: the
    shell heat equation; ``newton``: a plain exponential per point)."""

    model: str = "heat"
    tau_s: float = 185.0
    h: float = float("nan")
    delay_s: float = 0.0
    ambient_c: float = 22.0
    emissivity: float = 0.95

    def to_dict(self):
        return asdict(self)


class ShellHeat:
    """The shell heat equation on a triangle mesh.

    Parameters
    ----------
    points : (N, 3) mid-surface nodes, in units of ``length_scale`` metres (1e-3: mm).
    triangles : (M, 3) node indices.
    thickness : scalar or (N,) sheet thickness, same unit as the points.
    rho, c, conductivity : density (kg/m³), specific heat (J/(kg K)), conductivity (W/(m K)).
    emissivity : of both faces (0: no radiation).
    """

    def __init__(self, points, triangles, thickness, *, rho, c, conductivity, emissivity=0.95, length_scale=1e-3):
        points = np.asarray(points, dtype=np.float64) * float(length_scale)
        tris = np.asarray(triangles, dtype=np.int64)
        if points.ndim != 2 or points.shape[1] != 3 or tris.ndim != 2 or tris.shape[1] != 3 or len(tris) == 0:
            msg = "the heat model needs (N, 3) points and (M, 3) triangles"
            raise InputError(msg)
        if tris.min() < 0 or tris.max() >= len(points):
            msg = "triangles index outside the points"
            raise InputError(msg)
        n = len(points)
        thick = np.broadcast_to(np.asarray(thickness, dtype=np.float64) * float(length_scale), (n,)).copy()
        if not (np.all(np.isfinite(thick)) and np.all(thick > 0)):
            msg = "the sheet thickness must be positive and finite at every node"
            raise InputError(msg)
        for name, value in (("rho", rho), ("c", c), ("conductivity", conductivity)):
            if not (np.isfinite(value) and value > 0):
                msg = f"{name} must be a positive number, got {value!r}"
                raise InputError(msg)
        if not 0 <= emissivity <= 1:
            msg = f"emissivity must be within [0, 1], got {emissivity!r}"
            raise InputError(msg)
        self.n = n
        self.rho, self.c, self.k, self.emissivity = float(rho), float(c), float(conductivity), float(emissivity)
        self.thickness = thick
        a, b, cc = (points[tris[:, i]] for i in range(3))
        cross = np.cross(b - a, cc - a)
        area = 0.5 * np.linalg.norm(cross, axis=1)
        good = area > 1e-18 * max(1.0, float(np.ptp(points))) ** 2
        tris, area, a, b, cc = tris[good], area[good], a[good], b[good], cc[good]
        # P1 stiffness: K_ij = k t_e A (∇φ_i · ∇φ_j), with ∇φ_i from the opposite edges
        edges = [cc - b, a - cc, b - a]  # edge opposite node 0, 1, 2
        t_e = thick[tris].mean(axis=1)
        rows, cols, vals = [], [], []
        for i in range(3):
            for j in range(3):
                rows.append(tris[:, i])
                cols.append(tris[:, j])
                vals.append(self.k * t_e * np.einsum("ij,ij->i", edges[i], edges[j]) / (4.0 * area))
        self.K = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
        node_area = np.zeros(n)
        for i in range(3):
            np.add.at(node_area, tris[:, i], area / 3.0)
        self.area = node_area  # one face's area per node, m²
        self.capacity = self.rho * self.c * thick * node_area  # J/K per node
        self.total_area = float(area.sum())
        self._lu = {}
        self._K_rows = None  # K as rows, for the first step's products
        self._first_steps = {}  # (dt, h_lin): (right-hand side, solution) of the last first step

    def with_emissivity(self, emissivity):
        """The same sheet with another emissivity (0: no radiation)."""
        other = object.__new__(ShellHeat)
        other.__dict__.update(self.__dict__)
        other.emissivity = float(emissivity)
        other._lu = {}
        other._first_steps = {}
        return other

    def mean_thickness(self):
        """The area-weighted thickness, m."""
        return float(np.sum(self.thickness * self.area) / max(self.area.sum(), 1e-300))

    def losses(self, temperature, h, ambient):
        """The heat flow (W) leaving each node by convection and radiation, both faces."""
        T = np.asarray(temperature, dtype=np.float64)
        rad = self.emissivity * SIGMA * ((T + KELVIN) ** 4 - (ambient + KELVIN) ** 4)
        return 2.0 * self.area * (h * (T - ambient) + rad)

    def energy(self, temperature, ambient):
        """The heat (J) above the ambient that the sheet holds."""
        return float(np.sum(self.capacity * (np.asarray(temperature, dtype=np.float64) - ambient)))

    CACHE = 9  # factorisations kept for the next solves
    FIRST_STEP_TOLERANCE = 1e-13  # the Euler step's conjugate gradients: their correction's size, relative to the solution's
    FIRST_STEP_ITERATIONS = 40  # ... at most this many (a tenth of the error is left after each), else the matrix is factorised

    def _new_factor(self, scale, h_lin):
        A = sp.diags(scale * self.capacity + 2.0 * self.area * h_lin) + self.K
        # symmetric positive definite: a symmetric ordering and no pivoting
        return splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})

    def _factor(self, key, scale, h_lin):
        lu = self._lu.get(key)
        if lu is None:
            lu = self._new_factor(scale, h_lin)
            if len(self._lu) >= self.CACHE:
                self._lu.clear()
            self._lu[key] = lu
        return lu

    def prefactor(self, hs, *, ambient, dt=2.0):
        """Factorise beforehand, side by side in threads (SuperLU runs without Python's
        lock), the matrices that :meth:`solve` with each convection coefficient of ``hs``
        (and this ``ambient`` and ``dt``) will need; the solves then find them ready."""
        for _ in self.prefactor_in_turn(hs, ambient=ambient, dt=dt):
            pass

    def prefactor_in_turn(self, hs, *, ambient, dt=2.0):
        """:meth:`prefactor` as a generator: it yields the index of each of ``hs`` in turn
        once that one's factorisation is ready, the later ones still being made side by
        side, so that a caller solves with the first while the others are made."""
        h_rad = radiation_coefficient(self.emissivity, ambient)
        keys = [("bdf2", dt, h + h_rad) for h in hs]
        jobs = [(key, 1.5 / dt, key[2]) for key in dict.fromkeys(keys) if key not in self._lu][: max(self.CACHE - len(self._lu), 0)]
        with blas_on_one_thread():
            made = ordered_imap(lambda j: self._new_factor(j[1], j[2]), jobs)
            ready = 0
            for i, key in enumerate(keys):
                while key not in self._lu and ready < len(jobs):
                    self._lu[jobs[ready][0]] = next(made)
                    ready += 1
                yield i
            for _ in made:  # (none left: the generator ends)
                pass

    def _euler_step(self, bdf2, rhs, dt, h_lin):
        """The implicit-Euler step: ``(C/dt + K + 2 A h_lin) x = rhs``, by conjugate
        gradients preconditioned with the BDF2 factorisation ``bdf2`` of ``1.5 C/dt + K + 2 A
        h_lin``. The two differ by ``0.5 C/dt``, so the preconditioned matrix's eigenvalues
        lie in [2/3, 1] (K and A h_lin are positive semi-definite): each step leaves at most
        a tenth of the error, a dozen reach :data:`FIRST_STEP_TOLERANCE` (the direct
        solution's own rounding, about 1e-13 of it). Where they do not (a matrix that is not
        the sheet's), the Euler matrix is factorised and solved as before. The last step of
        each matrix is kept: a solve from the same field again finds it."""
        last = self._first_steps.get((dt, h_lin))
        if last is not None and np.array_equal(last[0], rhs):  # a solve from the same field again (the fit's reference)
            return last[1].copy()
        x = self._euler_iterations(bdf2, rhs, dt, h_lin)
        if len(self._first_steps) >= self.CACHE:
            self._first_steps.clear()
        self._first_steps[(dt, h_lin)] = (rhs.copy(), x.copy())
        return x

    def _euler_iterations(self, bdf2, rhs, dt, h_lin):
        diag = self.capacity / dt + 2.0 * self.area * h_lin
        if self._K_rows is None:
            self._K_rows = self.K.tocsr()
        K = self._K_rows
        x = bdf2.solve(rhs)
        r = rhs - (diag * x + K @ x)
        z = bdf2.solve(r)
        p = z.copy()
        rz = float(r @ z)
        for _ in range(self.FIRST_STEP_ITERATIONS):
            if not np.abs(z).max() > self.FIRST_STEP_TOLERANCE * np.abs(x).max():
                return x
            q = diag * p + K @ p
            pq = float(p @ q)
            if not pq > 0:
                break
            alpha = rz / pq
            x += alpha * p
            r -= alpha * q
            z = bdf2.solve(r)
            rz, rz_before = float(r @ z), rz
            p *= rz / rz_before
            p += z
        return self._factor(("euler", dt, h_lin), 1.0 / dt, h_lin).solve(rhs)

    def solve(self, initial, times, *, h, ambient, dt=2.0, nodes=None, progress=None, out=None):
        """The temperature at ``times`` (s after the initial field; >= 0, any order).

        Parameters
        ----------
        initial : (N,) °C at time 0.
        h : convection coefficient, W/(m² K), both faces.
        ambient : °C (the air's and the surroundings' for radiation).
        dt : time step, s (BDF2: the error falls as dt²).
        nodes : optional indices: return only these nodes (the solve is on all).
        progress : ``progress(step, steps)`` after each step, the rows of the times up to
            its end written by then.
        out : the array to write the rows into (else a new one).

        Returns
        -------
        (len(times), N or len(nodes)) °C.
        """
        T0 = np.asarray(initial, dtype=np.float64)
        if T0.shape != (self.n,) or not np.all(np.isfinite(T0)):
            msg = f"the initial temperature must be {self.n} finite values"
            raise InputError(msg)
        times = np.asarray(times, dtype=np.float64).ravel()
        if times.size and not (np.all(np.isfinite(times)) and times.min() >= 0):
            msg = "solution times must be finite and >= 0 s after the initial field"
            raise InputError(msg)
        if not (np.isfinite(h) and h >= 0 and np.isfinite(ambient) and dt > 0):
            msg = f"bad heat parameters: h = {h}, ambient = {ambient}, dt = {dt}"
            raise InputError(msg)
        pick = slice(None) if nodes is None else np.asarray(nodes, dtype=np.int64)
        shape = (times.size, self.n if nodes is None else len(pick))
        if out is None:
            out = np.empty(shape)
        elif out.shape != shape:
            msg = f"out must be {shape}, got {out.shape}"
            raise InputError(msg)
        if times.size == 0:
            return out
        end = float(times.max())
        steps = int(np.ceil(end / dt - 1e-9))  # a fixed step (its factorisation is kept for the next solve); times between steps interpolated
        h_rad = radiation_coefficient(self.emissivity, ambient)
        h_lin = h + h_rad
        C = self.capacity
        two_a = 2.0 * self.area
        eps_sigma = self.emissivity * SIGMA
        Ta = ambient + KELVIN

        def remainder(theta):  # radiation beyond its linearisation at the ambient (W per node)
            if eps_sigma == 0:
                return 0.0
            T = theta + Ta
            return two_a * (eps_sigma * (T**4 - Ta**4) - h_rad * theta)

        order = np.argsort(times)
        cursor = 0
        prev = theta = T0 - ambient

        def emit(t_lo, th_lo, t_hi, th_hi):
            nonlocal cursor
            while cursor < len(order) and times[order[cursor]] <= t_hi + 1e-9:
                k = order[cursor]
                w = 0.0 if t_hi == t_lo else (times[k] - t_lo) / (t_hi - t_lo)
                out[k] = ((1.0 - w) * th_lo + w * th_hi)[pick] + ambient
                cursor += 1

        emit(0.0, theta, 0.0, theta)
        if steps:
            bdf2 = self._factor(("bdf2", dt, h_lin), 1.5 / dt, h_lin)
        for step in range(1, steps + 1):
            if step == 1:
                new = self._euler_step(bdf2, C * theta / dt - remainder(theta), dt, h_lin)
            else:
                new = bdf2.solve(C * (4.0 * theta - prev) / (2.0 * dt) - remainder(2.0 * theta - prev))
            emit((step - 1) * dt, theta, step * dt, new)
            prev, theta = theta, new
            if progress is not None:
                progress(step, steps)
        return out
