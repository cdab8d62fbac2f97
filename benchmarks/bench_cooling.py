"""Cooling benchmark: the shell heat solver against known answers (and CalculiX when
``ccx`` is installed), and the comparison in time on the simulated cup at the thesis'
pace (18 views 20 s apart, 30 s transfer, τ = 185 s, 22 °C, σ 0.1 °C), with the cooling
time constant, the delay and the ambient not given to the comparison.

Prints a table and writes benchmarks/results/cooling.json.

    python benchmarks/bench_cooling.py
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from vtkmodules.util.numpy_support import vtk_to_numpy

from thermocarve.calculix import ccx_available, solve_with_calculix
from thermocarve.heat import SIGMA, ShellHeat
from thermocarve.readers.vtk_files import read_vtk_dataset
from thermocarve.report.run import run_compare
from thermocarve.simulation.cup import DeepDrawnCup
from thermocarve.simulation.scan_simulator import SimulationSettings, simulate_scan

HERE = Path(__file__).resolve().parent
STEEL = dict(rho=7870.0, c=470.0, conductivity=52.0)


def plate(size, spacing):
    n = int(round(size / spacing)) + 1
    x = np.linspace(-size / 2, size / 2, n)
    X, Y = np.meshgrid(x, x, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return pts, np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


def solver_cases():
    rows = {}
    pts, tris = plate(100, 10)
    m = ShellHeat(pts, tris, 1.0, emissivity=0.0, **STEEL)
    times = np.array([60.0, 185.0, 400.0])
    out = m.solve(np.full(len(pts), 72.0), times, h=10.0, ambient=22.0)
    tau = 7870 * 470 * 1e-3 / 20.0
    rows["uniform plate vs exp(-t/τ), max |error| °C"] = float(np.abs(out - (22 + 50 * np.exp(-times / tau))[:, None]).max())
    pts, tris = plate(400, 4)
    m = ShellHeat(pts, tris, 1.0, emissivity=0.0, **STEEL)
    alpha = 52.0 / (7870 * 470) * 1e6
    r2 = np.sum(pts[:, :2] ** 2, axis=1)
    out = m.solve(22 + 20 * np.exp(-0.5 * r2 / 100.0), [60.0], h=0.0, ambient=22.0, dt=1.0)[0]
    s2 = 100.0 + 2 * alpha * 60.0
    rows["Gaussian spot vs 2-D diffusion, max |error| °C (of 20)"] = float(np.abs(out - (22 + 20 * 100.0 / s2 * np.exp(-0.5 * r2 / s2))).max())
    pts, tris = plate(60, 10)
    m = ShellHeat(pts, tris, 1.0, emissivity=0.9, **STEEL)
    times = np.array([30.0, 120.0, 400.0])
    out = m.solve(np.full(len(pts), 120.0), times, h=4.0, ambient=20.0, dt=1.0)
    rc = 7870 * 470 * 1e-3
    ref = solve_ivp(lambda _t, T: -2 * (4 * (T - 293.15) + 0.9 * SIGMA * (T**4 - 293.15**4)) / rc, (0, 400), [393.15], t_eval=times, rtol=1e-10).y[0] - 273.15
    rows["radiating plate vs ODE, max |error| °C"] = float(np.abs(out - ref[:, None]).max())
    if ccx_available():
        pts, tris = plate(200, 5)
        initial = 22.0 + 40.0 * np.exp(-0.5 * np.sum(pts[:, :2] ** 2, axis=1) / 15.0**2)
        times = [10.0, 60.0, 200.0]
        t = time.perf_counter()
        ccx = solve_with_calculix(pts, tris, 1.0, initial, times, h=4.5, ambient=22.0, emissivity=0.95, dt=1.0, **STEEL)
        t_ccx = time.perf_counter() - t
        t = time.perf_counter()
        ours = ShellHeat(pts, tris, 1.0, emissivity=0.95, **STEEL).solve(initial, times, h=4.5, ambient=22.0, dt=1.0)
        t_ours = time.perf_counter() - t
        rows[f"vs CalculiX, Gaussian spot +40 °C, {len(pts)} nodes, max |difference| °C"] = float(np.abs(ccx - ours).max())
        rows["  time: CalculiX s"] = t_ccx
        rows["  time: built-in s"] = t_ours
    cup = DeepDrawnCup()
    p, quads, fan, _, temp = cup.fea_mesh()
    tris = np.vstack([fan, quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    m = ShellHeat(p, tris, 1.0, emissivity=0.95, **STEEL)
    t = time.perf_counter()
    m.solve(temp, np.arange(0.0, 400.0, 20.0), h=4.45, ambient=22.0)
    rows[f"heat solve on the demo cup's FEA ({len(p)} nodes, 400 s), s"] = time.perf_counter() - t
    return rows


def case(tmp, name, defect, settings, **compare):
    scan = Path(tmp) / name
    simulate_scan(scan, kind="cup", defect=defect, settings=settings)
    t = time.perf_counter()
    s = run_compare(scan, scan / "fea_nominal.vtu", Path(tmp) / f"{name}-report", **compare)
    elapsed = time.perf_counter() - t
    truth = json.loads((scan / "truth.json").read_text())
    fea = read_vtk_dataset(Path(tmp) / f"{name}-report" / "fea-compared.vtp")
    pts = vtk_to_numpy(fea.GetPoints().GetData())
    diff = vtk_to_numpy(fea.GetPointData().GetArray("TemperatureDifference"))
    outside = np.isfinite(diff)
    dist = None
    if defect is not None:
        centre = np.array(truth["defect"]["center"])
        outside &= np.linalg.norm(pts - centre, axis=1) > 3 * defect[2]
        hotter = [r for r in s["regions"] if r["class"] == "hotter"]
        dist = min((float(np.linalg.norm(np.array(r["centroid"]) - centre)) for r in hotter), default=None)
    c = s.get("cooling") or {}
    return {"regions": len(s["regions"]), "classes": [r["class"] for r in s["regions"]], "defect_distance_mm": dist,
            "tau_s": c.get("tau_s"), "tau_error_percent": None if c.get("model") != "heat" else 100 * (c["tau_s"] / 185.0 - 1),
            "delay_s": c.get("delay_s"), "ambient_error_c": None if not c else c["ambient_c"] - 22.0,
            "rms_outside_defect_c": float(np.sqrt(np.mean(diff[outside] ** 2))), "max_difference_c": float(np.nanmax(diff)),
            "compare_s": elapsed, "fit_s": c.get("fit_s"), "cooling_model": c.get("model")}


def case_without_fea(tmp, name, settings):
    """The fusion brought to the first shot without an FEA, against the simulator's sheet
    field at the first shot (fused vertices within 1.5 mm of the sheet)."""
    from thermocarve.filters.pipeline import reconstruct
    from thermocarve.filters.registration import closest_point_distances
    from thermocarve.geometry import interpolate_in_triangles
    from thermocarve.vtkglue.arrays import get_array, polydata_arrays

    scan = Path(tmp) / name
    simulate_scan(scan, kind="cup", settings=settings)
    t = time.perf_counter()
    mesh, summary = reconstruct(scan)
    elapsed = time.perf_counter() - t
    truth = json.loads((scan / "truth.json").read_text())
    field = read_vtk_dataset(scan / "truth-field.vtp")
    P = np.array(truth["part_to_world"])
    pts, _ = polydata_arrays(mesh)
    sp, st = polydata_arrays(field)
    dist, closest, cells = closest_point_distances((pts - P[:3, 3]) @ P[:3, :3], sp, st)
    ref = interpolate_in_triangles(closest, sp, st[cells], get_array(field.GetPointData(), "TemperatureAtFirstShot"))
    T, U = get_array(mesh.GetPointData(), "Temperature"), get_array(mesh.GetPointData(), "TemperatureUncompensated")
    near = np.isfinite(T) & (dist < 1.5)
    c = summary["cooling"]
    return {"tau_s": c.get("tau_s"), "median_abs_error_c": float(np.median(np.abs(T - ref)[near])),
            "median_abs_error_uncompensated_c": float(np.median(np.abs(U - ref)[near])) if U is not None else None, "reconstruct_s": elapsed}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(HERE / "results" / "cooling.json"))
    args = parser.parse_args()
    solver = solver_cases()
    pace = dict(noise=0.1, cooling_tau=185.0, shot_interval=20.0, transfer_delay=30.0, seed=3)
    fast = dict(noise=0.1, cooling_tau=185.0, shot_interval=4.0, transfer_delay=15.0, seed=3)
    cases = {}
    with tempfile.TemporaryDirectory() as tmp:
        cases["thesis pace, no defect"] = case(tmp, "clean", None, SimulationSettings(**pace))
        cases["thesis pace, no defect, cooling off"] = case(tmp, "clean-off", None, SimulationSettings(**pace), cooling="off")
        cases["thesis pace, +5 °C r 10 mm at 200° (the issue's)"] = case(tmp, "narrow", (200.0, 30.0, 10.0, 5.0), SimulationSettings(**pace))
        cases["thesis pace, +18 °C r 30 mm at 40°"] = case(tmp, "wide", (40.0, 30.0, 30.0, 18.0), SimulationSettings(**pace))
        cases["4 s a shot, 15 s transfer, +18 °C r 30 mm at 40° (the demo)"] = case(tmp, "fast", (40.0, 30.0, 30.0, 18.0), SimulationSettings(**fast))
        no_fea = {"thesis pace, no defect": case_without_fea(tmp, "nofea-pace", SimulationSettings(**pace)),
                  "4 s a shot, 15 s transfer, no defect": case_without_fea(tmp, "nofea-fast", SimulationSettings(**fast))}
    print(f"{'solver check':62} {'value':>10}")
    print("-" * 73)
    for k, v in solver.items():
        print(f"{k:62} {v:10.4f}")
    print()
    cols = ("cooling_model", "tau_error_percent", "delay_s", "ambient_error_c", "rms_outside_defect_c", "max_difference_c", "regions", "defect_distance_mm", "fit_s", "compare_s")
    print(f"{'case':62} " + " ".join(f"{c[:10]:>10}" for c in cols))
    for name, row in cases.items():
        cells = []
        for c in cols:
            v = row[c]
            cells.append(f"{v:10.3f}" if isinstance(v, float) else f"{v!s:>10}")
        print(f"{name[:62]:62} " + " ".join(cells))
    print()
    print(f"{'without an FEA (fusion at the first shot vs the truth)':62} {'tau_s':>10} {'median|e|':>10} {'uncomp.':>10} {'recon s':>10}")
    for name, row in no_fea.items():
        print(f"{name:62} {row['tau_s']:10.1f} {row['median_abs_error_c']:10.3f} {row['median_abs_error_uncompensated_c']:10.3f} {row['reconstruct_s']:10.2f}")
    out = {"machine": {"platform": platform.platform(), "python": platform.python_version(), "numpy": np.__version__, "cpu_count": os.cpu_count()},
           "ccx": shutil.which("ccx"), "solver": solver, "cases": cases, "without_fea": no_fea,
           "targets": {"tau_error_percent": "within 10", "ambient_error_c": "within 0.3", "rms_outside_defect_c": "<= 0.5", "regions (no defect)": 0,
                       "without_fea median_abs_error_c": "<= 0.3", "fit_s (the demo: heat solves and cooling fit)": "<= 1"}}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1))
    print(f"written: {args.out}")


if __name__ == "__main__":
    main()
