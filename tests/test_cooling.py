"""The part cooling during the scan: the simulator's heat model against an ODE solved
independently, and the comparison in time on the simulated cup (the cooling fitted from
the views, the difference field free of it)."""
import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from thermocarve.errors import SimulationError
from thermocarve.images import read_image
from thermocarve.report.run import run_compare
from thermocarve.simulation.mesh_object import TriangleMeshObject
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan

from .test_heat import plate

SIGMA = 5.670374419e-8


def box(side=60.0, n=6):
    """A closed cube (part frame, mm) of 12 n² triangles, its bottom on z = 0."""
    pts, tris = [], []
    g = np.linspace(-side / 2, side / 2, n + 1)
    for axis in range(3):
        for sign in (-1.0, 1.0):
            base = len(pts)
            for i in range(n + 1):
                for j in range(n + 1):
                    p = [0.0, 0.0, 0.0]
                    p[axis] = sign * side / 2
                    p[(axis + 1) % 3], p[(axis + 2) % 3] = g[i], g[j]
                    pts.append(p)
            for i in range(n):
                for j in range(n):
                    a, b, c, d = base + i * (n + 1) + j, base + (i + 1) * (n + 1) + j, base + (i + 1) * (n + 1) + j + 1, base + i * (n + 1) + j + 1
                    tris += [[a, b, c], [a, c, d]] if sign > 0 else [[a, c, b], [a, d, c]]
    pts = np.array(pts) + [0.0, 0.0, side / 2]
    return pts, np.array(tris)


def test_a_uniform_sheet_cools_as_the_plate_ode(tmp_path):
    # a closed box of 1 mm steel sheet, uniformly 72 °C at the press opening, stays uniform:
    # each frame's centre pixel must follow the plate's ODE (convection + radiation)
    pts, tris = box()
    obj = TriangleMeshObject(pts, tris, np.full(len(pts), 72.0), ambient=22.0)
    settings = SimulationSettings(size=(64, 48), rings=[RingSpec(0.0, 340.0, 4)], noise=0.0, cooling_tau=185.0, shot_interval=30.0,
                                  transfer_delay=20.0, cooling_model="heat")
    simulate_scan(tmp_path / "s", kind=obj, settings=settings, write_fea=False)
    truth = json.loads((tmp_path / "s" / "truth.json").read_text())
    assert truth["cooling"]["model"] == "heat" and truth["cooling"]["delay_s"] == 20.0
    # the film coefficient that gives τ = 185 s near the ambient, radiation included (ε 0.95)
    rc, Ta = 7870.0 * 470.0 * 1e-3, 295.15
    h = rc / (2 * 185.0) - 4 * 0.95 * SIGMA * Ta**3
    assert truth["cooling"]["h_convection"] == pytest.approx(h, rel=1e-6)
    times = 20.0 + 30.0 * np.arange(4)
    ode = solve_ivp(lambda _t, T: -2 * (h * (T - Ta) + 0.95 * SIGMA * (T**4 - Ta**4)) / rc, (0, times[-1]), [345.15], t_eval=times, rtol=1e-10, atol=1e-10)
    for k, expected in enumerate(ode.y[0] - 273.15):
        frame = read_image(tmp_path / "s" / "frames" / f"r0-{k:02d}.tiff")
        assert frame[24, 32] == pytest.approx(expected, abs=0.02)


def test_the_heat_model_needs_a_sheet(tmp_path):
    settings = SimulationSettings(size=(64, 48), rings=[RingSpec(0.0, 340.0, 2)], cooling_tau=100.0, cooling_model="heat")
    with pytest.raises(SimulationError, match="sheet"):
        simulate_scan(tmp_path / "s", kind="sphere", settings=settings)
    with pytest.raises(SimulationError, match="transfer_delay"):
        SimulationSettings(transfer_delay=-1.0)


@pytest.fixture(scope="module")
def thesis_pace(tmp_path_factory):
    """The cup at the thesis' pace: 18 views 20 s apart, 30 s after the press opened, 1 mm
    steel cooling with τ = 185 s, 22 °C, σ 0.1 °C; no defect."""
    root = tmp_path_factory.mktemp("pace")
    settings = SimulationSettings(noise=0.1, cooling_tau=185.0, shot_interval=20.0, transfer_delay=30.0, seed=3)
    simulate_scan(root / "scan", kind="cup", settings=settings)
    summary = run_compare(root / "scan", root / "scan" / "fea_nominal.vtu", root / "report")
    return root, summary


def test_the_cooling_is_fitted_from_the_views(thesis_pace):
    _, summary = thesis_pace
    c = summary["cooling"]
    assert c["model"] == "heat" and c["source"] == "fitted"
    assert c["tau_s"] == pytest.approx(185.0, rel=0.10)
    assert c["delay_s"] == pytest.approx(30.0, abs=6.0)
    assert c["ambient_c"] == pytest.approx(22.0, abs=0.3)
    # free of the cooling: no region, a small difference (16 °C RMS when every view is taken as one instant)
    assert summary["regions"] == []
    assert summary["statistics"]["difference_rms"] < 0.5
    assert summary["verdict"]["given"]
    html = (thesis_pace[0] / "report" / "report.html").read_text()
    assert "Cooling during the scan" in html and (thesis_pace[0] / "report" / "figures" / "cooling.png").stat().st_size > 5000


def test_cooling_off_shows_the_false_regions_it_removes(thesis_pace, tmp_path):
    root, _ = thesis_pace
    summary = run_compare(root / "scan", root / "scan" / "fea_nominal.vtu", tmp_path / "off", cooling="off")
    assert summary["cooling"] is None
    assert summary["statistics"]["difference_rms"] > 3.0 and summary["regions"]


def test_a_given_time_constant_fits_the_delay_only(thesis_pace, tmp_path):
    root, _ = thesis_pace
    summary = run_compare(root / "scan", root / "scan" / "fea_nominal.vtu", tmp_path / "given", cooling=185.0)
    c = summary["cooling"]
    assert c["source"] == "given" and c["tau_s"] == 185.0 and c["delay_s"] == pytest.approx(30.0, abs=3.0)
    assert summary["regions"] == []


def test_a_scan_taken_at_one_instant_is_compared_as_one(tmp_path):
    # frames that do not cool (the views 20 s apart all see the end-of-forming field): auto
    # must not invent a cooling, and the defect is found as without it
    simulate_scan(tmp_path / "scan", kind="cup", defect=(40.0, 30.0, 12.0, 6.0), settings=SimulationSettings(size=(240, 180), noise=0.1, seed=1))
    summary = run_compare(tmp_path / "scan", tmp_path / "scan" / "fea_nominal.vtu", tmp_path / "report")
    assert summary["cooling"]["model"] == "off"
    truth = json.loads((tmp_path / "scan" / "truth.json").read_text())
    hotter = [r for r in summary["regions"] if r["class"] == "hotter"]
    assert len(hotter) == 1 and np.linalg.norm(np.array(hotter[0]["centroid"]) - truth["defect"]["center"]) < 6.0


def _truth_at_first_shot(scan_dir, mesh):
    """The simulator's sheet field at the first shot at each fused vertex (and the vertex's
    distance to the sheet), from truth.json and truth-field.vtp."""
    from thermocarve.filters.registration import closest_point_distances
    from thermocarve.geometry import interpolate_in_triangles
    from thermocarve.readers.vtk_files import read_vtk_dataset
    from thermocarve.vtkglue.arrays import get_array, polydata_arrays

    truth = json.loads((scan_dir / "truth.json").read_text())
    field = read_vtk_dataset(scan_dir / truth["cooling"]["truth_field"])
    P = np.array(truth["part_to_world"])
    pts, _ = polydata_arrays(mesh)
    sp, st = polydata_arrays(field)
    dist, closest, cells = closest_point_distances((pts - P[:3, 3]) @ P[:3, :3], sp, st)
    return interpolate_in_triangles(closest, sp, st[cells], get_array(field.GetPointData(), "TemperatureAtFirstShot")), dist


def test_without_an_fea_the_fusion_is_brought_to_the_first_shot(thesis_pace):
    from thermocarve.filters.pipeline import reconstruct
    from thermocarve.vtkglue.arrays import get_array

    scan = thesis_pace[0] / "scan"
    mesh, summary = reconstruct(scan)
    c = summary["cooling"]
    assert c["model"] == "newton" and c["reference_time_s"] == 0.0
    # the per-point model cannot follow the heat flowing along the sheet: its time
    # constant comes out a little short, and the field is recovered only roughly
    assert 0.85 * 185.0 < c["tau_s"] < 1.05 * 185.0
    truth, dist = _truth_at_first_shot(scan, mesh)
    T, U = get_array(mesh.GetPointData(), "Temperature"), get_array(mesh.GetPointData(), "TemperatureUncompensated")
    near = np.isfinite(T) & (dist < 1.5)
    compensated, plain = np.median(np.abs(T - truth)[near]), np.median(np.abs(U - truth)[near])
    assert compensated < 0.35 * plain and compensated < 3.0
    off, summary_off = reconstruct(scan, cooling="off")
    assert summary_off["cooling"]["model"] == "off" and off.GetPointData().GetArray("TemperatureUncompensated") is None


def test_a_two_turn_scan_measures_the_cooling_from_the_same_views(tmp_path):
    from thermocarve.filters.pipeline import reconstruct

    # two turns at the same poses (two rings at 0°): every point seen twice, 180 s apart
    settings = SimulationSettings(size=(200, 150), rings=[RingSpec(0.0, 340.0, 18), RingSpec(0.0, 340.0, 18)], noise=0.1, cooling_tau=185.0,
                                  shot_interval=10.0, transfer_delay=20.0, seed=4)
    simulate_scan(tmp_path / "two", kind="cup", settings=settings)
    _, summary = reconstruct(tmp_path / "two", reference="mid")
    c = summary["cooling"]
    assert c["model"] == "newton" and c["reference_time_s"] == pytest.approx(175.0)
    assert 0.85 * 185.0 < c["tau_s"] < 1.05 * 185.0


def test_a_view_with_a_reflection_or_a_wrong_pose_is_flagged_and_no_clean_one(thesis_pace, tmp_path):
    import shutil

    import cv2

    from thermocarve.camera import axis_angle_matrix
    from thermocarve.scan import write_frame

    scan = tmp_path / "scan"
    shutil.copytree(thesis_pace[0] / "scan", scan)
    # a reflection: +3 °C on the left half of the part in view r0-05
    frame = read_image(scan / "frames" / "r0-05.tiff").astype(np.float64)
    mask = cv2.imread(str(scan / "masks" / "r0-05.png"), cv2.IMREAD_GRAYSCALE) > 0
    cols = np.nonzero(mask.any(axis=0))[0]
    left = mask.copy()
    left[:, (cols.min() + cols.max()) // 2:] = False
    frame[left] += 3.0
    write_frame(scan / "frames" / "r0-05.tiff", frame.astype(np.float32), "thermal")
    # a pose off by 2° (the camera tilted about its own x axis) in view r0-11
    data = json.loads((scan / "scan.json").read_text())
    view = next(v for v in data["views"] if v["id"] == "r0-11")
    view["R"] = (axis_angle_matrix([1.0, 0.0, 0.0], np.deg2rad(2.0)) @ np.array(view["R"])).tolist()
    (scan / "scan.json").write_text(json.dumps(data))
    summary = run_compare(scan, scan / "fea_nominal.vtu", tmp_path / "report")
    consistency = summary["consistency"]
    assert sorted(consistency["flagged"]) == ["r0-05", "r0-11"]
    reasons = {v["id"]: " ".join(v["reasons"]) for v in consistency["views"]}
    assert "reflection" in reasons["r0-05"] and "pose" in reasons["r0-11"]
    # and the clean scan flags nothing
    assert thesis_pace[1]["consistency"]["flagged"] == []
    assert "View consistency" in (tmp_path / "report" / "report.html").read_text()


def write_frd_series(path, points, triangles, times, fields):
    """A CalculiX ``.frd`` (ASCII, long format) of S3 shell triangles with an ``NDTEMP``
    result per time step, written from the format's layout."""
    lines = ["    1C", f"    2C{len(points):>30}{'':37}1"]
    lines += [f" -1{i + 1:>10}{x:12.5E}{y:12.5E}{z:12.5E}" for i, (x, y, z) in enumerate(points)]
    lines += [" -3", f"    3C{len(triangles):>30}{'':37}1"]
    for k, (a, b, c) in enumerate(triangles):
        lines += [f" -1{k + 1:>10}{7:>5}{0:>5}{1:>5}", f" -2{a + 1:>10}{b + 1:>10}{c + 1:>10}"]
    lines.append(" -3")
    for k, (t, values) in enumerate(zip(times, fields)):
        lines += [f"  100CL{101 + k:>5}{t:12.5E}{len(points):12d}{'':20}{1:5d}{k + 1:5d}{1:5d}", f" -4  {'NDTEMP':8}{1:5d}{1:5d}",
                  f" -5  {'T':8}{1:5d}{1:5d}{0:5d}{0:5d}"]
        lines += [f" -1{i + 1:>10}{v:12.5E}" for i, v in enumerate(values)]
        lines.append(" -3")
    lines.append(" 9999")
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_a_thermal_fea_with_its_own_time_steps_is_interpolated(thesis_pace, tmp_path):
    from thermocarve.heat import ShellHeat, film_coefficient
    from thermocarve.simulation.cup import DeepDrawnCup

    # the forming FEA followed by its thermal analysis: the cup's shell cooling from the
    # press opening, written every 30 s for 420 s (the same air and sheet as the scan)
    cup = DeepDrawnCup()
    pts, quads, fan, _, temperature = cup.fea_mesh()
    tris = np.vstack([fan, quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    h = film_coefficient(185.0, rho=cup.material.rho, c=cup.material.c, thickness_m=1e-3, emissivity=0.95, ambient_c=22.0)
    times = np.arange(0.0, 421.0, 30.0)
    fields = ShellHeat(pts, tris, 1.0, rho=cup.material.rho, c=cup.material.c, conductivity=cup.material.conductivity).solve(temperature, times, h=h,
                                                                                                                        ambient=22.0)
    frd = write_frd_series(tmp_path / "thermal.frd", pts, tris, times, fields)
    scan = thesis_pace[0] / "scan"
    summary = run_compare(scan, frd, tmp_path / "report")
    c = summary["cooling"]
    assert c["model"] == "fea-steps" and "time steps" in c["source"]
    assert c["delay_s"] == pytest.approx(30.0, abs=3.0)
    assert summary["regions"] == [] and summary["statistics"]["difference_rms"] < 0.5


def test_newton_compensation_of_many_samples_fits_on_a_subsample_and_keeps_every_sample(monkeypatch):
    from thermocarve.filters import cooling

    rng = np.random.default_rng(3)
    n, views, tau, ambient = 4000, 60, 150.0, 22.0
    theta = 20.0 + 30.0 * rng.random(n)  # the excess temperature at the first shot
    obs = cooling.Observations()
    for i in range(views):
        t = 4.0 * i
        nodes = np.sort(rng.choice(n, 1500, replace=False))
        values = ambient + theta[nodes] * np.exp(-t / tau) + rng.normal(0, 0.05, nodes.size)
        obs.add(t, nodes, values, 0.5 + rng.random(nodes.size))
    seen = np.zeros(n, bool)
    seen[np.concatenate(obs.nodes)] = True
    whole, fit_whole = cooling.compensate_newton(obs, n, ambient=ambient)
    monkeypatch.setattr(cooling, "FIT_SAMPLES", 10_000)  # 90 000 samples: every 9th is fitted
    part, fit_part = cooling.compensate_newton(obs, n, ambient=ambient)
    assert fit_whole["fit_samples"] == 90_000 and abs(fit_part["fit_samples"] - 10_000) <= 1_000
    for fit in (fit_whole, fit_part):
        assert fit["tau_s"] == pytest.approx(tau, rel=0.02)
    # every vertex is still brought back with all of its samples: the truth to the noise
    assert np.nanmax(np.abs(part[seen] - (ambient + theta[seen]))) < 0.2
    assert np.nanmax(np.abs(part - whole)) < 0.05


def test_newton_subsample_keeps_each_vertex_whole_so_a_part_that_does_not_cool_shows_no_cooling(monkeypatch):
    """A turntable scan of a part at rest: each view sees an arc of the vertices, the
    arcs overlap. Fitted on a subsample, the views' overlaps must survive it: a part that
    does not cool shows no cooling (not the fastest time constant, which explains a
    vertex seen once by any temperature)."""
    from thermocarve.filters import cooling

    rng = np.random.default_rng(5)
    n, views, ambient = 36_000, 36, 22.0
    truth = ambient + 5.0 + 30.0 * rng.random(n)
    obs = cooling.Observations()
    for i in range(views):
        nodes = np.arange(i * 997, i * 997 + 9000) % n  # an arc a quarter of the way round
        nodes = np.sort(nodes)
        obs.add(20.0 * i, nodes, truth[nodes] + rng.normal(0, 0.1, nodes.size), 0.5 + rng.random(nodes.size))
    monkeypatch.setattr(cooling, "FIT_SAMPLES", 30_000)  # 324 000 samples: a subsample is fitted
    compensated, fit = cooling.compensate_newton(obs, n, ambient=ambient, only_if_better=0.8)
    assert fit["fit_samples"] < 40_000
    assert compensated is None and fit["model"] == "off"
    _, forced = cooling.compensate_newton(obs, n, ambient=ambient)
    assert forced["tau_s"] > 2_000.0


@pytest.mark.parametrize("threads", ["1", "2"])
def test_the_diffusion_streamed_to_the_grid_is_the_solve_before_it(monkeypatch, threads):
    """The diffusion solved on its own thread while the grid reads the rows it has reached
    gives the rows of a solve made first, to the bit; an error in it reaches the caller."""
    from thermocarve.filters.cooling import _Series, _StreamedSeries
    from thermocarve.heat import ShellHeat

    monkeypatch.setenv("THERMOCARVE_THREADS", threads)
    pts, tris = plate(100, 2.5)
    heat = ShellHeat(pts, tris, 1.0, rho=7870.0, c=470.0, conductivity=52.0, emissivity=0.0)
    initial = 22.0 + 40.0 * np.exp(-np.sum(pts**2, axis=1) / 200.0)
    times, nodes = np.arange(0.0, 120.0, 4.0), np.arange(0, len(pts), 7)
    direct = _Series(heat.solve(initial, times, h=0.0, ambient=22.0, dt=4.0, nodes=nodes) - 22.0, 4.0)
    cols = np.arange(len(nodes))
    with _StreamedSeries(heat, initial, times, 22.0, 4.0, nodes) as series:
        for t in (3.0, 50.0, 51.0, 200.0):  # (beyond the last time: the last rows)
            series.wait_for(t)
            assert np.array_equal(series.at(np.full(len(cols), t), cols), direct.at(np.full(len(cols), t), cols))
    assert np.array_equal(series.values, direct.values)

    def broken(*args):
        raise ValueError("no factorisation")

    monkeypatch.setattr(heat, "_factor", broken)
    with pytest.raises(ValueError, match="no factorisation"), _StreamedSeries(heat, initial, times, 22.0, 4.0, nodes) as series:
        series.wait_for(100.0)


def test_the_least_trimmed_mean_of_rows_offered_in_turn_is_that_of_all_of_them(monkeypatch):
    """Rows passed over by the bound never hold the least trimmed mean: the first least
    row and its cost (the bits of _trimmed_mean of that row) are those of all the rows'
    trimmed means, which a sort gives; most rows are passed over unselected."""
    from thermocarve.filters import cooling
    from thermocarve.filters.cooling import TRIM, _LeastTrimmed, _trimmed_mean

    rng = np.random.default_rng(11)
    n = 3000
    keep = int(n * (1.0 - TRIM))
    blocks = [rng.normal(0.0, rng.uniform(0.5, 3.0, (8, 1)), (8, n)) ** 2 for _ in range(12)]
    blocks[7][5] = blocks[3][2]  # a tie: the first one counts
    blocks[9][:, :400] += 50.0  # outliers the trim leaves out
    sorted_costs = np.array([[np.sort(row)[:keep].mean() for row in b] for b in blocks])
    first = np.unravel_index(np.argmin(sorted_costs), sorted_costs.shape)
    least, found, selected = _LeastTrimmed(n), None, 0

    def counting(r2, *args, **kwargs):
        nonlocal selected
        selected += len(r2)
        return _trimmed_mean(r2, *args, **kwargs)

    monkeypatch.setattr(cooling, "_trimmed_mean", counting)
    for i, b in enumerate(blocks):
        k = least.offer(b.copy())
        if k is not None:
            found = (i, k)
    assert found == first
    assert least.best == _trimmed_mean(blocks[first[0]][first[1]].copy())
    assert least.best == pytest.approx(sorted_costs[first], rel=1e-12)
    assert selected < 0.5 * 8 * len(blocks)
    # a row with few values below the best's keep-th but the least of all: its bound is
    # tight there, not above it
    a = np.r_[np.full(500, 1.0), np.full(500, 2.0)]  # 4/3, its 750th value 2
    b = np.r_[np.zeros(400), np.full(600, 2.0)]  # 0.7 / 0.75, 400 values below 2
    least = _LeastTrimmed(1000)
    assert least.offer(a[None].copy()) == 0
    assert least.offer(b[None].copy()) == 0
    assert least.best == pytest.approx(0.7 / 0.75, rel=1e-15)


def test_the_cooling_fit_s_coarse_grid_is_the_direct_one():
    """The coarse stage's exp(-d / tau) exp(-t / tau) gives the grid point of the direct
    exp(-(d + t) / tau) (costs to 1e-12), which is the samples' own time constant and delay."""
    from thermocarve.filters.cooling import TRIM, _separable_grid, _Series

    rng = np.random.default_rng(5)
    nodes, step = 300, 4.0
    grid_t = np.arange(0.0, 400.0, step)
    D = _Series(30.0 * np.exp(-grid_t[:, None] / rng.uniform(500.0, 900.0, nodes)[None, :]), step)  # the diffusion alone, per node
    cs = rng.integers(0, nodes, 5000)
    ts = rng.uniform(0.0, 72.0, 5000)
    taus, delays = np.geomspace(15.0, 2000.0, 40), np.arange(0.0, 120.0 + 1e-9, 5.0)
    tau_true, d_true, ambient = taus[23], 35.0, 22.0
    ys = ambient + np.exp(-(d_true + ts) / tau_true) * D.at(d_true + ts, cs) + rng.normal(0.0, 0.05, len(ts))
    ys[:400] += 8.0  # a hot spot the trimmed mean leaves out

    def direct(d, tau):
        r2 = np.sort((ys - ambient - np.exp(-(d + ts) / tau) * D.at(d + ts, cs)) ** 2)
        return r2[: int(len(r2) * (1.0 - TRIM))].mean()

    costs = np.array([[direct(d, tau) for tau in taus] for d in delays])
    i, k = np.unravel_index(np.argmin(costs), costs.shape)
    cost, tau, d = _separable_grid(D, ys, cs, ts, taus, delays, ambient)
    assert (tau, d) == (taus[k], delays[i]) == (tau_true, d_true)
    assert cost == pytest.approx(costs[i, k], rel=1e-12)


def _golden_one_step_at_a_time(f, lo, hi, steps):
    """Golden-section search as textbooks write it: one evaluation a step, in turn."""
    g = (np.sqrt(5) - 1) / 2
    a, b = hi - g * (hi - lo), lo + g * (hi - lo)
    fa, fb = f(a), f(b)
    for _ in range(steps):
        if fa < fb:
            hi, b, fb = b, a, fa
            a = hi - g * (hi - lo)
            fa = f(a)
        else:
            lo, a, fa = a, b, fb
            b = lo + g * (hi - lo)
            fb = f(b)
    return a, b


@pytest.mark.parametrize("threads", ["1", "2"])
def test_the_golden_section_evaluated_ahead_ends_where_one_step_at_a_time_does(monkeypatch, threads):
    """With two threads the point after the next is evaluated beside the next one (a
    guess of the way the search goes): the bracket it ends on is that of the search one
    step at a time, to the bit, whichever way the steps go (a minimum inside, at either
    end, a flat stretch, a noisy cost)."""
    from thermocarve.filters.cooling import golden_section

    monkeypatch.setenv("THERMOCARVE_THREADS", threads)
    rng = np.random.default_rng(11)
    noise = rng.normal(0.0, 1e-3, 4096)
    costs = [
        lambda x: (x - 0.3) ** 2,
        lambda x: -x,  # the minimum at the upper end
        lambda x: x,  # at the lower end
        lambda x: 1.0,  # flat: equal costs go towards the upper end
        lambda x: np.cos(7.0 * x) + noise[int(abs(x) * 1e6) % 4096],
        lambda x: abs(x - 0.61803) ** 0.5,
    ]
    for f in costs:
        for lo, hi in ((-1.0, 1.0), (0.0, 0.35), (2.0, 9.0)):
            evaluated = []

            def counted(x, f=f):
                evaluated.append(x)
                return f(x)

            assert golden_section(counted, lo, hi, 30) == _golden_one_step_at_a_time(f, lo, hi, 30)
            assert len(set(evaluated)) == len(evaluated)  # no point evaluated twice
            if threads == "1":
                assert len(evaluated) == 32


def test_newton_compensation_is_the_same_whichever_threads_evaluate_it(monkeypatch):
    """The cooling fit's grid and golden section on two threads (points evaluated ahead)
    give the fit and the temperatures of one thread, to the bit, on a subsample too."""
    from thermocarve.filters import cooling

    rng = np.random.default_rng(8)
    n, tau, ambient = 6000, 180.0, 22.0
    theta = 10.0 + 40.0 * rng.random(n)
    obs = cooling.Observations()
    for i in range(24):
        t = 6.0 * i
        nodes = np.sort(rng.choice(n, 2500, replace=False))
        obs.add(t, nodes, ambient + theta[nodes] * np.exp(-t / tau) + rng.normal(0, 0.1, nodes.size), 0.3 + rng.random(nodes.size))
    monkeypatch.setattr(cooling, "FIT_SAMPLES", 25_000)  # 60 000 samples: every third vertex fitted
    results = {}
    for threads in ("1", "2"):
        monkeypatch.setenv("THERMOCARVE_THREADS", threads)
        results[threads] = cooling.compensate_newton(obs, n, ambient=ambient)
    (one, fit_one), (two, fit_two) = results["1"], results["2"]
    assert fit_one == fit_two and np.array_equal(one, two, equal_nan=True)
    assert fit_one["tau_s"] == pytest.approx(tau, rel=0.03) and fit_one["fit_samples"] < 30_000


def test_the_compact_vertex_numbers_are_numpy_s_unique():
    from thermocarve.filters.cooling import _compact_numbers

    rng = np.random.default_rng(2)
    cases = [rng.integers(0, 1000, 5000).astype(np.int32), np.array([7], np.int32), np.array([3, 3, 0, 9, 0], np.int32),
             np.zeros(0, np.int32), np.array([5, 2**30], np.int32), np.array([-2, 4, -2], np.int32)]
    for nodes in cases:
        fitted, local = _compact_numbers(nodes)
        ref_fitted, ref_local = np.unique(nodes, return_inverse=True)
        assert np.array_equal(fitted, ref_fitted) and fitted.dtype == nodes.dtype
        assert np.array_equal(local, ref_local.reshape(-1)) and local.dtype == np.int32


def test_the_frames_ambient_is_the_median_of_their_far_background():
    """Each frame's pixels 7 px or more outside its silhouette, their median (as float64,
    numpy's median of them), the median over the frames; a frame without a mask: its
    outer band."""
    from types import SimpleNamespace

    from thermocarve.filters.cooling import frames_ambient
    from thermocarve.images import median64

    rng = np.random.default_rng(4)
    views, expected = [], []
    for k in range(5):
        frame = (21.0 + k * 0.1 + rng.normal(0.0, 0.3, (120, 160))).astype(np.float32)
        mask = np.zeros((120, 160), bool)
        mask[30 + k : 80, 40 : 100 + k] = True
        frame[mask] = 60.0
        far = np.ones((120, 160), bool)
        far[30 + k - 7 : 80 + 7, 40 - 7 : 100 + k + 7] = False
        expected.append(float(np.median(frame[far].astype(np.float64))))
        views.append(SimpleNamespace(frame=frame, mask=mask))
    assert frames_ambient(views) == float(np.median(expected))
    for values in (rng.normal(0, 1, 1001).astype(np.float32), rng.normal(0, 1, 1000).astype(np.float32), rng.integers(0, 60000, 777).astype(np.uint16),
                   np.array([2.5]), np.array([1.0, np.nan, 3.0])):
        ref = np.median(values.astype(np.float64))
        assert median64(values) == ref or (np.isnan(ref) and np.isnan(median64(values)))
