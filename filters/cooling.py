"""Comparison in time (core, numpy; no VTK): each observation against the prediction
at its own capture time.

The FEA's field at the press opening (eq. 5, or its own temperatures) is run forward
with the sheet's heat equation (:class:`~thermocarve.heat.ShellHeat`: conduction along
the sheet, convection, radiation). The unknowns a user rarely knows, the cooling time
constant ``τ`` (or the film coefficient) and the delay from the press opening to the
first shot, are fitted to the observations themselves: every surface point is seen by
several views at different times. The fit is trimmed (the largest residuals, where a
defect is, do not pull it) and runs in two stages: a coarse grid on a separable model
(pure diffusion times a uniform exponential decay, exact for a uniform sheet with
linear losses) and a refinement with the full heat solution. The ambient comes from
the frames' background.

The fused difference is then the weighted mean over the views of measured minus
predicted at each view's own time: the cooling is gone from it.
"""
from __future__ import annotations

import ctypes
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field

import cv2
import numpy as np

from ..errors import ComparisonError
from ..heat import ShellHeat, film_coefficient, plate_time_constant, radiation_coefficient
from ..images import background_temperature, median64
from ..kernels import library, pointer
from ..threads import ordered_map, worker_count

__all__ = ["Observations", "CoolingFit", "fit_cooling", "fused_residual", "frames_ambient", "COOLING_MIN_SPAN_S"]

COOLING_MIN_SPAN_S = 10.0  # views spanning less than this are taken as one instant
TAU_RANGE_S = (15.0, 20000.0)
DELAY_RANGE_S = (0.0, 300.0)
TRIM = 0.25  # the fraction of the largest residuals left out of the fit


@dataclass
class Observations:
    """What the views saw on the FEA surface: per view, the node indices, the sampled
    temperatures, the fusion weights, and the view's capture time (s)."""

    nodes: list = field(default_factory=list)
    values: list = field(default_factory=list)
    weights: list = field(default_factory=list)
    times: list = field(default_factory=list)

    def add(self, time, nodes, values, weights):
        self.nodes.append(np.asarray(nodes, dtype=np.int32))  # 2**31 vertices are far beyond a mesh's size
        self.values.append(np.asarray(values, dtype=np.float64))
        self.weights.append(np.asarray(weights, dtype=np.float64))
        self.times.append(float(time))

    def span(self):
        return (max(self.times) - min(self.times)) if self.times else 0.0

    def flat(self):
        """All samples at once: view index, node, value, weight (1-D arrays)."""
        if not self.nodes:
            return np.zeros(0, np.int32), np.zeros(0, np.int32), np.zeros(0), np.zeros(0)
        view = np.repeat(np.arange(len(self.nodes), dtype=np.int32), [len(n) for n in self.nodes])
        return view, np.concatenate(self.nodes), np.concatenate(self.values), np.concatenate(self.weights)

    def n_samples(self):
        return sum(len(n) for n in self.nodes)


@dataclass
class CoolingFit:
    """The cooling found (or given): see :mod:`thermocarve.heat` for ``tau_s`` and ``h``."""

    model: str  # "heat" or "off"
    source: str  # "fitted", "given", "off" (and why)
    tau_s: float = float("nan")
    tau_s_std: float = float("nan")
    h: float = float("nan")
    h_convection: float = float("nan")
    delay_s: float = float("nan")
    delay_s_std: float = float("nan")
    ambient_c: float = float("nan")
    reference_time_s: float = 0.0  # since the press opening: the first shot
    residual_rms: float = float("nan")
    static_residual_rms: float = float("nan")
    emissivity: float = 0.95
    fit_s: float = 0.0  # the fit's time (heat solves included)
    views: list = field(default_factory=list)

    def to_dict(self):
        return asdict(self)


def frames_ambient(views):
    """The ambient (°C) from the thermal frames' background: the median of each frame's
    pixels well outside its silhouette (or of its outer band without one), the median
    over the views. The views are worked out side by side (:func:`~thermocarve.threads.ordered_map`)."""
    values = [x for x in ordered_map(_frame_ambient, list(views)) if x is not None]
    if not values:
        msg = "no thermal frame to take the ambient from"
        raise ComparisonError(msg)
    return float(np.median(values))


def _frame_ambient(view):
    """One view's background temperature for :func:`frames_ambient` (``None`` for a frame
    that is not (H, W)): the median of its pixels 7 px or more outside its mask, of the
    values as float64 (:func:`~thermocarve.images.median64`)."""
    frame = np.asarray(view.frame)
    if frame.ndim != 2:
        return None
    if view.mask is not None and np.asarray(view.mask).any():
        far = cv2.dilate(np.asarray(view.mask, dtype=np.uint8), np.ones((15, 15), np.uint8)) == 0
        if np.count_nonzero(far) > 100:
            return median64(frame[far])
    return background_temperature(np.asarray(frame, dtype=np.float64))


FIT_SAMPLES = 200_000  # the most samples a Newton cooling fit searches its time constant on (about 14 MB of work)


def _trimmed_ms(r, trim=TRIM):
    """Mean of the squares of the residuals (along the last axis), the largest ``trim``
    fraction left out."""
    return _trimmed_mean(r * r, trim)


def _keep_count(n, trim=TRIM):
    """How many of ``n`` values a trimmed mean keeps (its least ones)."""
    return max(1, int(n * (1.0 - trim)))


def _trimmed_mean(r2, trim=TRIM, *, in_place=False):
    """Mean of ``r2`` (along the last axis), the largest ``trim`` fraction left out;
    ``in_place``: ``r2`` itself partitioned (no copy; the same result)."""
    keep = _keep_count(r2.shape[-1], trim)
    if in_place:
        r2.partition(keep - 1, axis=-1)  # (np.partition's own work, on its copy)
    else:
        r2 = np.partition(r2, keep - 1, axis=-1)
    out = np.mean(r2[..., :keep], axis=-1)
    return float(out) if np.ndim(out) == 0 else out


class _LeastTrimmed:
    """The least trimmed mean square over rows of squared residuals offered in turn
    (:meth:`offer`), the first one where several are equal: what the trimmed means of all
    of them (:func:`_trimmed_mean`) and the first least would give, to the bit, without
    selecting the rows that cannot be below the best so far. A row's sum of its ``keep``
    least values is at least ``s + (keep - n) q`` for any ``q`` of which it has ``n <=
    keep`` values below, summing to ``s``; with ``q`` the best row's ``keep``-th value, a
    row whose bound lies above the best (by 1e-9 of it, far more than the sums' rounding)
    is passed over. Near the best the bound is tight: the coarse grid of the cooling fit
    selects a few of its 2440 rows, not all (numpy 1.24's partition is slow)."""

    def __init__(self, n, trim=TRIM):
        self.keep = _keep_count(n, trim)
        self.best = np.inf
        self.threshold = None
        self._below = None

    def offer(self, r2):
        """``r2`` (m, n) squared residuals (worked in place): the index of its first row
        whose trimmed mean is below the best so far, then the best, or ``None``."""
        rows = None
        if self.threshold is not None:
            if self._below is None or self._below.shape != r2.shape:
                self._below = np.empty(r2.shape, dtype=bool)
            below = np.less(r2, self.threshold, out=self._below)
            n = np.count_nonzero(below, axis=-1)
            total = np.sum(r2, axis=-1, where=below)
            with np.errstate(invalid="ignore"):
                bound = np.where(n <= self.keep, (total + (self.keep - n) * self.threshold) / self.keep, 0.0)
                rows = np.flatnonzero(~(bound > self.best * (1.0 + 1e-9)))
            if rows.size == 0:
                return None
            if rows.size < len(r2):
                r2 = r2[rows]
            else:
                rows = None
        costs = _trimmed_mean(r2, in_place=True)
        k = int(np.argmin(costs))
        if not costs[k] < self.best:
            return None
        self.best = float(costs[k])
        self.threshold = float(r2[k, self.keep - 1])  # (partitioned: the keep-th least)
        return k if rows is None else int(rows[k])


def _first_least_delay(y, predict, delays):
    """``(index, cost)`` of the first of ``delays`` whose trimmed mean square of ``y -
    predict(delay)`` is the least (:class:`_LeastTrimmed`)."""
    least = _LeastTrimmed(len(y))
    k = 0
    for i, d in enumerate(delays):
        r = y - predict(d)
        r *= r
        if least.offer(r[None, :]) is not None:
            k = i
    return k, least.best


def _separable_grid(D, ys, cs, ts, taus, delays, ambient):
    """The coarse stage of :func:`fit_cooling`: ``(cost, tau, delay)`` of the grid's
    least trimmed mean square of ``ys - ambient - exp(-(d + t) / tau) D(d + t)``
    (samples ``ys`` of node columns ``cs`` at times ``ts`` after the first view; ``D``
    the diffusion alone, a :class:`_Series`), the first best in the delays' order.
    ``exp(-(d + t) / tau)`` is taken as ``exp(-d / tau) exp(-t / tau)``: one exponential
    a sample and time constant, not one a delay too (within 2e-14 of the direct one,
    relative: up to 81 units of the last place over the fit's range of tau, d and t)."""
    best = (np.inf, None, None)
    after = np.exp(-ts[None, :] / taus[:, None])
    above = ys[None, :] - ambient
    least = _LeastTrimmed(len(ys))
    # one buffer for every delay's residuals, worked in place: fresh memory of that size
    # costs more than the arithmetic on it where the pages come new from the system (a
    # process's first fit); the same operations as _trimmed_ms(above - decay * base)
    r = np.empty_like(after)
    t_last = float(ts.max()) if len(ts) else 0.0
    for d in delays:
        D.wait_for(d + t_last)
        base = D.at(d + ts, cs)
        np.multiply(np.exp(-d / taus)[:, None], after, out=r)  # the decay,
        r *= base[None, :]
        np.subtract(above, r, out=r)  # the residuals,
        r *= r
        k = least.offer(r)
        if k is not None:
            best = (least.best, taus[k], d)
    return best


class _Series:
    """A heat solution on the observed nodes on a regular time grid, interpolated at any time."""

    def __init__(self, values, step):
        self.values, self.step = values, step

    def wait_for(self, t):
        """(All of it is there.)"""

    def _last_position(self):
        """The greatest grid position :meth:`at` reads at (just below the last row)."""
        return len(self.values) - 1.000001

    def at(self, t, cols):
        """Values at times ``t`` (per sample) for node columns ``cols``."""
        x = np.clip(np.asarray(t) / self.step, 0.0, self._last_position())
        i = np.floor(x).astype(np.int64)
        w = x - i
        return (1 - w) * self.values[i, cols] + w * self.values[i + 1, cols]


def fit_cooling(heat: ShellHeat, initial, obs: Observations, *, ambient, emissivity, tau_s=None, delay_s=None, progress=None, only_if_better=None):
    """Fit the cooling of a sheet to the observations.

    Parameters
    ----------
    heat : the FEA surface's :class:`ShellHeat`.
    initial : (N,) °C, the prediction at the press opening.
    obs : the :class:`Observations` (FEA node indices).
    ambient, emissivity : of the scan.
    tau_s, delay_s : given values (not fitted) or ``None``.
    only_if_better : a fraction (e.g. 0.8): when the cooling does not bring the trimmed
        residual below this fraction of one instant's, the fit stops early and returns a
        ``model="off"`` result (and ``None`` for the predictions).

    Returns
    -------
    (:class:`CoolingFit`, predicted values per view (list of arrays matching ``obs``),
    the full field at the reference time (N,)).
    """
    initial = np.asarray(initial, dtype=np.float64)
    view, nodes, y, w = obs.flat()
    if len(y) < 50:
        msg = f"only {len(y)} observations on the FEA surface: too few to fit the cooling"
        raise ComparisonError(msg)
    t_rel = np.asarray(obs.times) - min(obs.times)
    span = float(t_rel.max())
    thickness = heat.mean_thickness()
    used, cols = np.unique(nodes, return_inverse=True)
    t_s = t_rel[view]
    rng = np.random.default_rng(0)
    sub = rng.choice(len(y), size=min(len(y), 12000), replace=False)
    static_rms = float(np.sqrt(_trimmed_ms((y - initial[nodes]) - np.median(y - initial[nodes]))))

    def tau_of_h(h_conv):
        return plate_time_constant(h_conv, rho=heat.rho, c=heat.c, thickness_m=thickness, emissivity=emissivity, ambient_c=ambient)

    def h_of_tau(tau):
        return film_coefficient(tau, rho=heat.rho, c=heat.c, thickness_m=thickness, emissivity=emissivity, ambient_c=ambient)

    tau_min = max(TAU_RANGE_S[0], tau_of_h(1e3) * 1.001)
    tau_max = min(TAU_RANGE_S[1], tau_of_h(0.0) * 0.999)  # radiation alone bounds how slowly a sheet cools
    if tau_s is not None and not (tau_min <= tau_s <= tau_max):
        msg = f"the cooling time constant {tau_s} s is outside what this sheet allows ({tau_min:.3g} .. {tau_max:.3g} s)"
        raise ComparisonError(msg)
    d_lo, d_hi = (delay_s, delay_s) if delay_s is not None else DELAY_RANGE_S
    step = 4.0  # s: BDF2 with linear interpolation between steps, errors of a few mK at τ ~ 100 s
    # stage 1: the separable model, theta(t) = exp(-t/tau) D(t) theta0, on a grid of (tau, delay)
    grid_t = np.arange(0.0, d_hi + span + 2 * step, step)
    taus = np.array([tau_s]) if tau_s is not None else np.geomspace(tau_min, tau_max, 40)
    delays = np.arange(d_lo, d_hi + 1e-9, 5.0) if delay_s is None else np.array([delay_s])
    ys, cs, ts = y[sub], cols[sub], t_s[sub]
    with _StreamedSeries(heat.with_emissivity(0.0), initial, grid_t, ambient, step, used) as D:
        cost0, tau0, d0 = _separable_grid(D, ys, cs, ts, taus, delays, ambient)
    if only_if_better is not None and not np.sqrt(cost0) < only_if_better * static_rms:
        off = CoolingFit("off", "off: the views show no cooling (one instant explains them as well)", residual_rms=float(np.sqrt(cost0)),
                         static_residual_rms=static_rms, ambient_c=float(ambient), emissivity=float(emissivity))
        return off, None, None

    # stage 2: the full heat solution (radiation as it is), golden section on log tau,
    # the delay re-fitted on a fine grid for each tau
    def full(tau):
        hc = h_of_tau(tau)
        hi = (d0 + 30.0 if delay_s is None else delay_s) + span + 2 * step
        series = _Series(heat.solve(initial, np.arange(0.0, hi + step, step), h=hc, ambient=ambient, dt=step, nodes=used), step)
        ds = np.array([delay_s]) if delay_s is not None else np.arange(max(d_lo, d0 - 20.0), min(d_hi, d0 + 20.0) + 1e-9, 1.0)
        k, cost = _first_least_delay(ys, lambda d: series.at(d + ts, cs), ds)
        return cost, ds[k], series

    if tau_s is not None:
        cost, d_fit, series = full(tau_s)
        tau_fit = tau_s
    else:
        # three solves about the coarse optimum and a parabola through their costs in log τ
        # (the cost is smooth there), then the solve at its vertex; the best of the four
        a = np.log(1.12)
        xs = [-a, 0.0, a]
        taus3 = [float(np.clip(tau0 * np.exp(x), tau_min, tau_max)) for x in xs]
        # their factorisations side by side (without Python's lock), each solve as soon as its own is made
        tried = [(full(taus3[i]), taus3[i]) for i in heat.prefactor_in_turn([h_of_tau(t) for t in taus3], ambient=ambient, dt=step)]
        c = [t[0][0] for t in tried]
        curvature = c[0] - 2 * c[1] + c[2]
        if curvature > 0:
            x_star = float(np.clip(a * (c[0] - c[2]) / (2 * curvature), -2 * a, 2 * a))
            tau_star = float(np.clip(tau0 * np.exp(x_star), tau_min, tau_max))
            tried.append((full(tau_star), tau_star))
        if progress is not None:
            progress()
        (cost, d_fit, series), tau_fit = min(tried, key=lambda t: t[0][0])
    predicted = series.at(d_fit + t_s, cols)
    r = y - predicted
    # uncertainty: Gauss-Newton on the inliers, the uniform decay's sensitivities
    inl = np.abs(r - np.median(r)) <= np.quantile(np.abs(r - np.median(r)), 1.0 - TRIM)
    excess = predicted[inl] - ambient
    tt = d_fit + t_s[inl]
    J = np.column_stack([tt / tau_fit**2 * excess, -excess / tau_fit])
    sigma2 = float(np.var(r[inl]))
    # samples of one view share its errors (pose, registration): count views, not pixels
    n_eff = max(len(obs.times), 2)
    try:
        cov = np.linalg.inv(J.T @ J) * sigma2 * len(r[inl]) / n_eff
    except np.linalg.LinAlgError:
        cov = np.full((2, 2), np.nan)
    per_view = []
    out_pred = []
    for i, n in enumerate(obs.nodes):
        p = series.at(np.full(len(n), d_fit + t_rel[i]), np.searchsorted(used, n))
        out_pred.append(p)
        if len(n):
            per_view.append({"time_s": float(obs.times[i]), "observed_median": float(np.median(obs.values[i])), "predicted_median": float(np.median(p)),
                             "residual_median": float(np.median(obs.values[i] - p)), "samples": len(n)})
    reference = heat.solve(initial, [d_fit], h=h_of_tau(tau_fit), ambient=ambient, dt=step)[0]
    hc = h_of_tau(tau_fit)
    fit = CoolingFit(
        model="heat", source="given" if tau_s is not None else "fitted", tau_s=float(tau_fit),
        tau_s_std=float(np.sqrt(cov[0, 0])) if tau_s is None and np.isfinite(cov[0, 0]) and cov[0, 0] >= 0 else (0.0 if tau_s is not None else float("nan")),
        h=float(hc + radiation_coefficient(emissivity, ambient)), h_convection=float(hc), delay_s=float(d_fit),
        delay_s_std=float(np.sqrt(cov[1, 1])) if delay_s is None and np.isfinite(cov[1, 1]) and cov[1, 1] >= 0 else (0.0 if delay_s is not None else float("nan")),
        ambient_c=float(ambient), reference_time_s=float(d_fit), residual_rms=float(np.sqrt(cost)), static_residual_rms=static_rms,
        emissivity=float(emissivity), views=per_view,
    )
    return fit, out_pred, reference


class _StreamedSeries(_Series):
    """The diffusion alone (``heat`` without radiation, no convection) from ``initial`` on
    the grid ``times`` (``step`` apart from 0) at ``nodes``, less the ambient, solved on a
    thread of its own while the coarse grid is worked out on what it has reached
    (:meth:`wait_for`): the same rows, the same bits, as a solve before the grid. A context
    manager: the solve is waited for on leaving (its error raised). One thread
    (``THERMOCARVE_THREADS=1``): solved on entering."""

    def __init__(self, heat, initial, times, ambient, step, nodes):
        super().__init__(np.empty((len(times), len(nodes))), step)
        self._raw = np.empty_like(self.values)
        self._ambient = ambient
        self._args = (heat, initial, times, ambient, step, nodes)
        self._done = 0  # rows of values made
        self._written = 0  # rows the solve has written
        self._finished = False
        self._error = None
        self._changed = threading.Condition()
        self._thread = None

    def _solve(self):
        heat, initial, times, ambient, step, nodes = self._args

        def progress(k, _steps):
            with self._changed:
                self._written = int(np.searchsorted(times, k * step + 1e-9, side="right"))
                self._changed.notify_all()

        try:
            heat.solve(initial, times, h=0.0, ambient=ambient, dt=step, nodes=nodes, out=self._raw, progress=progress)
        except BaseException as exc:  # (raised in the caller's thread)
            self._error = exc
        finally:
            with self._changed:
                self._finished = True
                self._written = len(times) if self._error is None else self._written
                self._changed.notify_all()

    def __enter__(self):
        if worker_count(2) > 1:
            self._thread = threading.Thread(target=self._solve, name="thermocarve-diffusion", daemon=True)
            self._thread.start()
        else:
            self._solve()
            self._check()
            self._make(len(self.values))
        return self

    def __exit__(self, *exc):
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        if exc[0] is None:
            self._check()
        return False

    def _check(self):
        if self._error is not None:
            raise self._error

    def _make(self, rows):
        if rows > self._done:
            np.subtract(self._raw[self._done : rows], self._ambient, out=self.values[self._done : rows])
            self._done = rows

    def wait_for(self, t):
        """Until the rows that :meth:`at` reads for times up to ``t`` are made."""
        x = min(max(t / self.step, 0.0), self._last_position())
        need = min(int(np.floor(x)) + 2, len(self.values))
        if need <= self._done:
            return
        with self._changed:
            while self._written < need and not self._finished:
                self._changed.wait()
            written = self._written
        self._check()
        if written < need:
            msg = "the diffusion's solve ended before its last time"
            raise ComparisonError(msg)
        self._make(written)


def fused_residual(obs: Observations, predicted, n):
    """The weighted mean over the views of measured minus predicted at each view's time,
    per node (N,), NaN where no view saw it."""
    num = np.zeros(n)
    den = np.zeros(n)
    for nodes, values, weights, p in zip(obs.nodes, obs.values, obs.weights, predicted):
        np.add.at(num, nodes, weights * (values - p))
        np.add.at(den, nodes, weights)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, np.nan)


GOLDEN = (np.sqrt(5) - 1) / 2


def _golden_step(lo, hi, a, b, left):
    """One golden-section step from the bracket ``lo < a < b < hi``: towards ``lo``
    (``left``: f(a) < f(b)) or towards ``hi``. Returns the new ``(lo, hi, a, b)`` and the
    point in it to evaluate."""
    if left:
        hi, b = b, a
        a = hi - GOLDEN * (hi - lo)
        return (lo, hi, a, b), a
    lo, a = a, b
    b = lo + GOLDEN * (hi - lo)
    return (lo, hi, a, b), b


def golden_section(f, lo, hi, steps):
    """The bracket ``(a, b)`` of a minimum of ``f`` on ``[lo, hi]`` after ``steps`` golden-
    section steps (each evaluates ``f`` once; where ``f(a) == f(b)`` it moves towards
    ``hi``). With two threads (:func:`~thermocarve.threads.worker_count`) the point after
    the next is evaluated beside the next one, for a guess of the step after: the other
    way than this one (the more frequent), or the same way after three the same way (a
    minimum at the bracket's end). Where the guess is right, two steps take the time of
    one: in 27 of 29 steps of a fit that finds no cooling, 17-20 of 29 of three that find
    one. The points evaluated are those of one step at a time, so the result is the same;
    ``f`` must be pure and safe to call from two threads."""
    known = {}
    state = (lo, hi, hi - GOLDEN * (hi - lo), lo + GOLDEN * (hi - lo))
    pool = ThreadPoolExecutor(max_workers=1) if worker_count(2) > 1 else None

    def evaluate(*xs):  # (the second beside the first where there are two threads)
        todo = [x for x in dict.fromkeys(xs) if x not in known]
        if pool is not None and len(todo) == 2:
            beside = pool.submit(f, todo[1])
            known[todo[0]] = f(todo[0])
            known[todo[1]] = beside.result()
        else:
            for x in todo:
                known[x] = f(x)

    try:
        evaluate(state[2], state[3])
        went = []
        for step in range(steps):
            left = known[state[2]] < known[state[3]]
            went.append(left)
            state, x = _golden_step(*state, left)
            if pool is not None and x not in known and step + 1 < steps:
                _, guess = _golden_step(*state, left if went[-3:] == [left] * 3 else not left)
                evaluate(x, guess)
            else:
                evaluate(x)
    finally:
        if pool is not None:
            pool.shutdown()
    return state[2], state[3]


def _compact_numbers(nodes):
    """``np.unique(nodes, return_inverse=True)`` of vertex indices (the inverse as int32),
    by a table of the indices seen rather than a sort (0.6-1.3 ms against 12 ms for the
    186 k samples of a sphere's fit)."""
    nodes = np.asarray(nodes).reshape(-1)
    top = int(nodes.max()) + 1 if nodes.size else 0
    if nodes.size == 0 or int(nodes.min()) < 0 or top > 8 * nodes.size + (1 << 20):
        fitted, local = np.unique(nodes, return_inverse=True)
        return fitted, local.reshape(-1).astype(np.int32)
    seen = np.zeros(top, dtype=bool)
    seen[nodes] = True
    number = np.cumsum(seen, dtype=np.int32)
    number -= 1
    return np.flatnonzero(seen).astype(nodes.dtype, copy=False), number[nodes]


def compensate_newton(obs: Observations, n, *, ambient, tau_s=None, reference="first", only_if_better=None):
    """Without an FEA: the observations brought to a reference time with a cooling fitted
    from the overlaps (every vertex seen by several views at different times).

    Each vertex ``v`` seen at time ``t`` is modelled as ``Ta + θ_v exp(-(t - t_ref)/τ)``
    (Newton's law, one ``τ`` for the part); for a given ``τ`` every ``θ_v`` is a weighted
    least-squares solution in closed form, and ``τ`` minimises the trimmed residual
    (grid, then golden section on log τ). ``reference``: ``"first"`` (the first shot) or
    ``"mid"`` (the middle of the scan). Heat flowing along the sheet makes narrow hot
    features fade faster than this model: they are under-compensated.

    Returns ``(compensated (n,) °C at the reference time, NaN where unseen, fit dict)``;
    with ``only_if_better`` (a fraction) and no gain over one instant, ``(None, fit)``.
    """
    times = np.asarray(obs.times, dtype=np.float64)
    if reference not in ("first", "mid"):
        msg = f"reference must be 'first' or 'mid', got {reference!r}"
        raise ComparisonError(msg)
    t_ref = float(times.min()) if reference == "first" else float(0.5 * (times.min() + times.max()))
    total = obs.n_samples()
    stride = max(1, -(-total // FIT_SAMPLES))
    if stride == 1:
        view, nodes, y, w = obs.flat()
    else:
        # many views: tau is fitted on every stride-th vertex with all of its samples, so that
        # the overlaps between views (what shows the cooling) are kept whole (memory
        # bounded); the temperatures are then brought to the reference time with every sample
        every = np.zeros(n, dtype=bool)  # the vertices fitted
        every[::stride] = True
        sub = Observations()
        for i, (nd, vals, wts) in enumerate(zip(obs.nodes, obs.values, obs.weights)):
            picked = np.flatnonzero(every[nd])  # (a table and take: a third of the time of nd % stride and a mask)
            sub.add(obs.times[i], nd.take(picked), vals.take(picked), wts.take(picked))
        view, nodes, y, w = sub.flat()
    t_view = times - t_ref
    excess = y - ambient
    # the samples' vertices numbered compactly: the sums run over the fitted vertices only
    # (the same sums, in the same order, as over all n)
    fitted, local = _compact_numbers(nodes)
    m = len(fitted)

    lib = library()
    if lib is not None:
        args = [np.ascontiguousarray(a, dtype=d) for a, d in ((local, np.int32), (view, np.int32), (w, np.float64), (excess, np.float64))]
        ptrs = [pointer(a, ctypes.c_int32 if a.dtype == np.int32 else ctypes.c_double) for a in args]
        scratch = threading.local()  # each thread's residuals, reused from one solve to the next

    def solve(tau):
        # one decay factor per view, gathered to its samples (the same bits as per sample)
        g_view = np.ones(len(times)) if not np.isfinite(tau) else np.exp(-t_view / tau)
        if lib is not None:  # the same sums in the same order, the same bits
            if getattr(scratch, "r2", None) is None:
                scratch.num, scratch.den, scratch.r2 = np.empty(m), np.empty(m), np.empty(len(local))
            theta = np.empty(m)
            dp = ctypes.c_double
            lib.tc_newton_residuals32(len(local), m, ptrs[0], ptrs[1], pointer(g_view, dp), ptrs[2], ptrs[3], pointer(scratch.num, dp), pointer(scratch.den, dp),
                                      pointer(theta, dp), pointer(scratch.r2, dp))
            return _trimmed_mean(scratch.r2, in_place=True), theta
        g = g_view[view]
        wg = w * g
        num = np.bincount(local, wg * excess, minlength=m)
        den = np.bincount(local, wg * g, minlength=m)
        with np.errstate(invalid="ignore", divide="ignore"):
            theta = np.where(den > 0, num / den, np.nan)
        return _trimmed_ms(excess - theta[local] * g), theta

    if tau_s is not None:
        static_cost = solve(np.inf)[0]
        tau = float(tau_s)
        cost, theta = solve(tau)
    else:
        grid = np.geomspace(TAU_RANGE_S[0], TAU_RANGE_S[1], 40)
        static_cost, *costs = ordered_map(lambda x: solve(x)[0], [np.inf, *grid])  # independent: side by side
        k = int(np.argmin(costs))
        lo, hi = np.log(grid[max(k - 1, 0)]), np.log(grid[min(k + 1, len(grid) - 1)])
        a, b = golden_section(lambda x: solve(np.exp(x))[0], lo, hi, 30)
        tau = float(np.exp(0.5 * (a + b)))
        cost, theta = solve(tau)
    fit = {"model": "newton", "source": "given" if tau_s is not None else "fitted", "tau_s": tau, "ambient_c": float(ambient),
           "reference": reference, "reference_time_s": t_ref, "residual_rms": float(np.sqrt(cost)), "static_residual_rms": float(np.sqrt(static_cost)),
           "views": len(times), "span_s": float(times.max() - times.min()), "samples": int(total), "fit_samples": int(len(nodes))}
    if only_if_better is not None and not np.sqrt(cost) < only_if_better * np.sqrt(static_cost):
        fit.update(model="off", source="off: the views show no cooling (one instant explains them as well)")
        return None, fit
    full = np.full(n, np.nan)
    full[fitted] = theta
    theta = full
    if stride > 1:
        num, den = np.zeros(n), np.zeros(n)
        for i, (nd, vals, wts) in enumerate(zip(obs.nodes, obs.values, obs.weights)):
            g = np.exp(-(times[i] - t_ref) / tau)
            num += np.bincount(nd, wts * g * (vals - ambient), minlength=n)
            den += np.bincount(nd, wts * g * g, minlength=n)
        with np.errstate(invalid="ignore", divide="ignore"):
            theta = np.where(den > 0, num / den, np.nan)
    return ambient + theta, fit


def fit_series(series_times, series_values, obs: Observations, *, ambient, delay_s=None):
    """A thermal FEA's own time steps instead of the heat solver: the prediction at each
    view's time is interpolated between the FEA's steps (their time 0 the press opening),
    and only the delay from the press opening to the first shot is fitted (trimmed).

    Returns ``(CoolingFit, predicted values per view, the field at the first shot)``.
    """
    T = np.asarray(series_times, dtype=np.float64)
    V = np.asarray(series_values, dtype=np.float64)
    order = np.argsort(T)
    T, V = T[order], V[order]
    view, nodes, y, _ = obs.flat()
    t_rel = np.asarray(obs.times) - min(obs.times)
    span = float(t_rel.max())
    if T[-1] - T[0] < span:
        msg = f"the FEA's time steps span {T[-1] - T[0]:.3g} s, less than the scan's {span:.3g} s"
        raise ComparisonError(msg)

    def at(t, cols):
        t = np.clip(t, T[0], T[-1])
        k = np.clip(np.searchsorted(T, t, side="right") - 1, 0, len(T) - 2)
        w = (t - T[k]) / np.maximum(T[k + 1] - T[k], 1e-12)
        return (1 - w) * V[k, cols] + w * V[k + 1, cols]

    t_s = t_rel[view]
    hi = T[-1] - span
    if delay_s is not None:
        d_fit = float(delay_s)
    else:
        grid = np.arange(max(T[0], 0.0), hi + 1e-9, max((hi - T[0]) / 300.0, 0.1))
        k, _ = _first_least_delay(y, lambda d: at(d + t_s, nodes), grid)
        fine = np.linspace(grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)], 41)
        d_fit = float(fine[_first_least_delay(y, lambda d: at(d + t_s, nodes), fine)[0]])
    predicted = at(d_fit + t_s, nodes)
    cost = _trimmed_ms(y - predicted)
    per_view, out = [], []
    for i, n in enumerate(obs.nodes):
        p = at(np.full(len(n), d_fit + t_rel[i]), n)
        out.append(p)
        if len(n):
            per_view.append({"time_s": float(obs.times[i]), "observed_median": float(np.median(obs.values[i])), "predicted_median": float(np.median(p)),
                             "residual_median": float(np.median(obs.values[i] - p)), "samples": len(n)})
    reference = at(np.full(V.shape[1], d_fit), np.arange(V.shape[1]))
    fit = CoolingFit(model="fea-steps", source=f"the FEA's own {len(T)} time steps, interpolated", delay_s=d_fit,
                     delay_s_std=0.0 if delay_s is not None else float("nan"), ambient_c=float(ambient), reference_time_s=d_fit,
                     residual_rms=float(np.sqrt(cost)), static_residual_rms=float(np.sqrt(_trimmed_ms(y - V[0, nodes]))), views=per_view)
    return fit, out, reference
