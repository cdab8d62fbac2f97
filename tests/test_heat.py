"""The shell heat solver against known answers: a uniform plate's exponential, a
Gaussian spot's 2-D diffusion, a radiating plate's ODE (integrated by scipy), and the
energy it holds."""
import numpy as np
import pytest
import scipy.sparse as sp
from scipy.integrate import solve_ivp
from scipy.sparse.linalg import spsolve

from thermocarve.errors import InputError
from thermocarve.heat import SIGMA, ShellHeat, film_coefficient, plate_time_constant, radiation_coefficient

STEEL = dict(rho=7870.0, c=470.0, conductivity=50.0)


def plate(size_mm, spacing_mm):
    """A square plate centred on the origin, z = 0, as a grid of right triangles (mm)."""
    n = int(round(size_mm / spacing_mm)) + 1
    x = np.linspace(-size_mm / 2, size_mm / 2, n)
    X, Y = np.meshgrid(x, x, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return pts, np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


def test_uniform_plate_cools_as_the_exact_exponential():
    pts, tris = plate(100, 10)
    model = ShellHeat(pts, tris, 1.0, emissivity=0.0, **STEEL)
    h = 10.0
    tau = 7870.0 * 470.0 * 1e-3 / (2 * h)  # 185 s
    times = np.array([0.0, 15.0, 60.0, 185.0, 400.0])
    out = model.solve(np.full(len(pts), 72.0), times, h=h, ambient=22.0, dt=2.0)
    exact = 22.0 + 50.0 * np.exp(-times / tau)
    assert np.abs(out - exact[:, None]).max() < 0.01
    # a finer step converges (BDF2: error ~ dt²)
    err2 = np.abs(model.solve(np.full(len(pts), 72.0), [185.0], h=h, ambient=22.0, dt=2.0)[0] - exact[3]).max()
    err1 = np.abs(model.solve(np.full(len(pts), 72.0), [185.0], h=h, ambient=22.0, dt=1.0)[0] - exact[3]).max()
    assert err1 < 0.4 * err2


def test_factorisations_made_beforehand_are_the_ones_the_solves_use():
    pts, tris = plate(100, 5)
    model = ShellHeat(pts, tris, 1.0, emissivity=0.9, **STEEL)
    initial = 22.0 + 50.0 * np.exp(-np.sum(pts**2, axis=1) / 400.0)
    model.prefactor([4.0, 9.0], ambient=22.0, dt=2.0)
    ready = dict(model._lu)
    assert sorted(k[0] for k in ready) == ["bdf2", "bdf2"]  # the Euler step needs none of its own
    out = [model.solve(initial, [10.0, 40.0], h=h, ambient=22.0, dt=2.0) for h in (4.0, 9.0)]
    assert model._lu == ready  # nothing factorised again
    fresh = ShellHeat(pts, tris, 1.0, emissivity=0.9, **STEEL)
    for h, o in zip((4.0, 9.0), out):
        assert np.array_equal(o, fresh.solve(initial, [10.0, 40.0], h=h, ambient=22.0, dt=2.0))


def test_factorisations_in_turn_are_ready_when_their_index_is_given():
    pts, tris = plate(100, 5)
    model = ShellHeat(pts, tris, 1.0, emissivity=0.9, **STEEL)
    hs = [4.0, 9.0, 4.0, 16.0]
    h_rad = radiation_coefficient(0.9, 22.0)
    given = []
    for i in model.prefactor_in_turn(hs, ambient=22.0, dt=2.0):
        assert ("bdf2", 2.0, hs[i] + h_rad) in model._lu  # ready when its index comes
        given.append(i)
    assert given == [0, 1, 2, 3]
    assert len(model._lu) == 3  # one factorisation a coefficient


def test_the_first_step_by_conjugate_gradients_is_the_factorised_euler_step():
    pts, tris = plate(100, 2)
    model = ShellHeat(pts, tris, 1.0, emissivity=0.9, **STEEL)
    initial = 22.0 + 50.0 * np.exp(-np.sum(pts**2, axis=1) / 60.0)  # a spot a few elements wide: the stiff modes too
    dt, h_lin = 4.0, 9.0 + radiation_coefficient(0.9, 22.0)
    rhs = model.capacity * (initial - 22.0) / dt
    euler = sp.diags(model.capacity / dt + 2.0 * model.area * h_lin) + model.K
    direct = spsolve(sp.csc_matrix(euler), rhs)
    bdf2 = model._factor(("bdf2", dt, h_lin), 1.5 / dt, h_lin)
    x = model._euler_step(bdf2, rhs, dt, h_lin)
    assert np.abs(x - direct).max() < 1e-11 * np.abs(direct).max()
    assert ("euler", dt, h_lin) not in model._lu
    # without iterations (or where they do not converge) the Euler matrix is factorised...
    model.FIRST_STEP_ITERATIONS = 0
    y = model._euler_step(bdf2, 2.0 * rhs, dt, h_lin)
    assert ("euler", dt, h_lin) in model._lu
    assert np.abs(y - 2.0 * direct).max() < 2e-11 * np.abs(direct).max()
    # ...and a step from the field solved last is the one found then, not worked out again
    model._euler_iterations = None
    assert np.array_equal(model._euler_step(bdf2, 2.0 * rhs, dt, h_lin), y)
    with pytest.raises(TypeError):
        model._euler_step(bdf2, 3.0 * rhs, dt, h_lin)


def test_gaussian_spot_spreads_as_two_dimensional_diffusion():
    pts, tris = plate(400, 4)
    model = ShellHeat(pts, tris, 1.0, emissivity=0.0, **STEEL)
    alpha = 50.0 / (7870.0 * 470.0) * 1e6  # mm²/s
    s0 = 10.0
    r2 = np.sum(pts[:, :2] ** 2, axis=1)
    initial = 22.0 + 20.0 * np.exp(-0.5 * r2 / s0**2)
    t = 60.0
    out = model.solve(initial, [t], h=0.0, ambient=22.0, dt=1.0)[0]
    s2 = s0**2 + 2 * alpha * t
    exact = 22.0 + 20.0 * s0**2 / s2 * np.exp(-0.5 * r2 / s2)
    assert abs(out.max() - exact.max()) < 0.02 * (exact.max() - 22.0)
    assert np.abs(out - exact).max() < 0.01 * 20.0


def test_radiating_plate_follows_its_ode():
    pts, tris = plate(60, 10)
    model = ShellHeat(pts, tris, 1.0, emissivity=0.9, **STEEL)
    times = np.array([30.0, 120.0, 400.0])
    out = model.solve(np.full(len(pts), 120.0), times, h=4.0, ambient=20.0, dt=1.0)
    Ta = 293.15

    def rate(_t, T):
        return -2.0 * (4.0 * (T - Ta) + 0.9 * SIGMA * (T**4 - Ta**4)) / (7870.0 * 470.0 * 1e-3)

    ref = solve_ivp(rate, (0.0, 400.0), [393.15], t_eval=times, rtol=1e-10, atol=1e-10).y[0] - 273.15
    assert np.abs(out - ref[:, None]).max() < 0.02


def test_conduction_conserves_the_heat_and_losses_balance_it():
    pts, tris = plate(200, 5)
    rng = np.random.default_rng(1)
    thickness = rng.uniform(0.7, 1.3, len(pts))
    model = ShellHeat(pts, tris, thickness, emissivity=0.0, **STEEL)
    initial = 22.0 + 30.0 * np.exp(-0.5 * np.sum((pts[:, :2] - 30.0) ** 2, axis=1) / 15.0**2)
    out = model.solve(initial, [0.0, 50.0, 200.0], h=0.0, ambient=22.0)
    e = [model.energy(T, 22.0) for T in out]
    assert abs(e[2] - e[0]) < 1e-9 * e[0]
    assert out[2].max() < out[0].max()  # and it spread
    # with losses: the heat lost equals the integral of the loss flow (trapezoid, 0.5 s)
    lossy = ShellHeat(pts, tris, thickness, emissivity=0.8, **STEEL)
    times = np.arange(0.0, 100.01, 0.5)
    Ts = lossy.solve(initial, times, h=8.0, ambient=22.0, dt=0.5)
    flow = np.array([lossy.losses(T, 8.0, 22.0).sum() for T in Ts])
    lost = float(np.sum(0.5 * (flow[1:] + flow[:-1]) * np.diff(times)))
    assert lossy.energy(Ts[0], 22.0) - lossy.energy(Ts[-1], 22.0) == pytest.approx(lost, rel=2e-3)


def test_time_constant_and_film_coefficient_are_inverse():
    h = film_coefficient(185.0, rho=7870.0, c=470.0, thickness_m=1e-3, emissivity=0.95, ambient_c=22.0)
    assert h + radiation_coefficient(0.95, 22.0) == pytest.approx(7870.0 * 470.0 * 1e-3 / 370.0)
    assert plate_time_constant(h, rho=7870.0, c=470.0, thickness_m=1e-3, emissivity=0.95, ambient_c=22.0) == pytest.approx(185.0)
    with pytest.raises(InputError, match="radiation alone"):
        film_coefficient(5000.0, rho=7870.0, c=470.0, thickness_m=1e-3, emissivity=0.95, ambient_c=22.0)


def test_bad_inputs_are_refused():
    pts, tris = plate(20, 10)
    with pytest.raises(InputError, match="thickness"):
        ShellHeat(pts, tris, 0.0, **STEEL)
    model = ShellHeat(pts, tris, 1.0, **STEEL)
    with pytest.raises(InputError, match="finite"):
        model.solve(np.full(len(pts), np.nan), [1.0], h=5.0, ambient=20.0)
    with pytest.raises(InputError, match=">= 0"):
        model.solve(np.full(len(pts), 30.0), [-1.0], h=5.0, ambient=20.0)


def test_the_solver_agrees_with_calculix_on_the_same_mesh():
    # the same sheet, the same losses, solved by CalculiX (installed by `make test`)
    from thermocarve.calculix import ccx_available, solve_with_calculix

    assert ccx_available(), "CalculiX (ccx) is missing: make paraview-system installs calculix-ccx"
    pts, tris = plate(100, 5)
    initial = 22.0 + 40.0 * np.exp(-0.5 * np.sum(pts[:, :2] ** 2, axis=1) / 15.0**2)
    times = [10.0, 60.0]
    ccx = solve_with_calculix(pts, tris, 1.0, initial, times, h=4.5, ambient=22.0, emissivity=0.95, dt=1.0, **STEEL)
    ours = ShellHeat(pts, tris, 1.0, emissivity=0.95, **STEEL).solve(initial, times, h=4.5, ambient=22.0, dt=1.0)
    # CalculiX's wedges carry a consistent heat capacity, ours is lumped: 1 % of the excess
    assert np.abs(ccx - ours).max() < 0.4
    assert ccx[0].max() < initial.max() - 5.0  # and both did cool and spread
