"""Reconstruction benchmark: octree carving against dense numpy centre-test carving and
Open3D's VoxelGrid.carve_silhouette on the same grid, and the whole reconstruct.

Case (issue: reconstruction): sphere and torus, 18 views 640x480, level 8 (and level 9
for carving). The whole reconstruct is timed by stage, and once more on the numpy
references of the compiled kernels (``THERMOCARVE_KERNELS=numpy``), whose fused
temperatures must be the same. All timings come from this one run on this machine; the
ratios are what the targets are about. Prints a table and writes benchmarks/results/reconstruction.json.

    python benchmarks/bench_reconstruction.py [--quick] [--no-open3d] [--no-level9]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from dense_carving import dense_centre_carve
from open3d_carving import available as open3d_available
from open3d_carving import open3d_carve
from vtkmodules.util.numpy_support import vtk_to_numpy

from thermocarve import kernels
from thermocarve.filters.carving import carve_grid, octree_carve
from thermocarve.filters.pipeline import reconstruct
from thermocarve.scan import load_scan
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan


def best_of(fn, repeat):
    """The fastest of ``repeat`` calls: its time and its result (a reconstruction's stage
    times then come from the same run as its total)."""
    best, out = None, None
    for _ in range(repeat):
        t = time.perf_counter()
        result = fn()
        t = time.perf_counter() - t
        if best is None or t < best:
            best, out = t, result
    return best, out


def run_case(kind, folder, *, size, views, level, repeat, with_open3d, with_level9):
    simulate_scan(folder, kind=kind, settings=SimulationSettings(size=size, rings=[RingSpec(0.0, 340.0, views)], noise=0.0))
    scan = load_scan(folder)
    masks = [scan.mask(v) for v in scan.views]
    cams = [scan.camera(v) for v in scan.views]
    row = {"case": kind, "views": views, "size": f"{size[0]}x{size[1]}", "level": level}
    t_oct, result = best_of(lambda: octree_carve(masks, cams, scan.bounds, max_level=level), repeat)
    origin, side, n = carve_grid(scan.bounds, level)
    t_dense, dense = best_of(lambda: dense_centre_carve(masks, cams, origin, side, n, scan.bounds), 1)
    row.update(octree_s=t_oct, dense_s=t_dense, speedup_vs_dense=t_dense / t_oct, identical_to_dense=bool(np.array_equal(result.full_occupancy(), dense)))
    del dense
    if with_open3d:
        t_o3d, _ = best_of(lambda: open3d_carve(masks, cams, origin, side, n), 1)
        row.update(open3d_s=t_o3d, speedup_vs_open3d=t_o3d / t_oct)
    t_rec, (mesh, summary) = best_of(lambda: reconstruct(scan, level=level), repeat)
    temps = vtk_to_numpy(mesh.GetPointData().GetArray("Temperature")).copy()
    row.update(
        reconstruct_s=t_rec,
        reconstruct_fraction_of_dense=t_rec / t_dense,
        # the "whole reconstruct": read, silhouettes, carving, surface, fusion (the same run, its cooling fit taken out)
        reconstruct_without_cooling_s=t_rec - summary["timings"]["cooling"],
        without_cooling_fraction_of_dense=(t_rec - summary["timings"]["cooling"]) / t_dense,
        reconstruct_stages={k: v for k, v in summary["timings"].items() if k != "total"},
        n_points=summary["n_points"],
        kernels="compiled" if kernels.available() else "numpy",
    )
    # the same reconstruction on the numpy references of the compiled kernels: their
    # speed-up, and the fused temperatures they give (the same, to the bit)
    os.environ["THERMOCARVE_KERNELS"] = "numpy"
    try:
        t_np, (mesh_np, summary_np) = best_of(lambda: reconstruct(scan, level=level), 1)
    finally:
        del os.environ["THERMOCARVE_KERNELS"]
    temps_np = vtk_to_numpy(mesh_np.GetPointData().GetArray("Temperature"))
    row.update(numpy_reconstruct_s=t_np, numpy_stages={k: v for k, v in summary_np["timings"].items() if k != "total"},
               kernel_speedup=t_np / t_rec, fused_max_difference_c=float(np.nanmax(np.abs(temps_np - temps))) if temps.size == temps_np.size else None,
               fused_identical=bool(np.array_equal(temps_np, temps, equal_nan=True)))
    if with_level9:
        t9, r9 = best_of(lambda: octree_carve(masks, cams, scan.bounds, max_level=level + 1), repeat)
        tracemalloc.start()  # a separate run: tracing slows numpy's allocations down
        octree_carve(masks, cams, scan.bounds, max_level=level + 1)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        o9, s9, n9 = carve_grid(scan.bounds, level + 1)
        t9_dense, d9 = best_of(lambda: dense_centre_carve(masks, cams, o9, s9, n9, scan.bounds), 1)
        row.update(level9_octree_s=t9, level9_dense_s=t9_dense, level9_speedup=t9_dense / t9, level9_peak_memory_mb=peak / 2**20,
                   level9_identical=bool(np.array_equal(r9.full_occupancy(), d9)))
        del d9
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="320x240 and level 7 (a smoke run, not the target case)")
    ap.add_argument("--no-open3d", action="store_true")
    ap.add_argument("--no-level9", action="store_true")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=str(HERE / "results" / "reconstruction.json"))
    args = ap.parse_args(argv)
    size, level = ((320, 240), 7) if args.quick else ((640, 480), 8)
    with_o3d = not args.no_open3d and open3d_available()
    if not args.no_open3d and not with_o3d:
        print("open3d is not installed (pip install -r requirements/bench.txt): its column is left out")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for kind in ("sphere", "torus"):
            rows.append(run_case(kind, Path(tmp) / kind, size=size, views=18, level=level, repeat=args.repeat, with_open3d=with_o3d, with_level9=not args.no_level9))
    header = (f"{'case':8} {'octree s':>9} {'dense s':>8} {'x dense':>8} {'open3d s':>9} {'x o3d':>7} {'L9 oct s':>9} {'L9 x dense':>10} {'L9 MB':>7} {'exact':>6}")
    print(header)
    print("-" * len(header))
    for r in rows:
        print(
            f"{r['case']:8} {r['octree_s']:9.3f} {r['dense_s']:8.2f} {r['speedup_vs_dense']:8.1f} "
            f"{r.get('open3d_s', float('nan')):9.2f} {r.get('speedup_vs_open3d', float('nan')):7.1f} "
            f"{r.get('level9_octree_s', float('nan')):9.3f} {r.get('level9_speedup', float('nan')):10.1f} {r.get('level9_peak_memory_mb', float('nan')):7.0f} "
            f"{r['identical_to_dense'] and r.get('level9_identical', True)!s:>6}"
        )
    print()
    stages = ("read", "silhouettes", "carving", "surface", "fusion", "cooling")
    header = f"{'reconstruct':12} " + " ".join(f"{k[:11]:>11}" for k in stages) + f" {'total s':>8} {'/dense':>7} {'no cool':>8} {'/dense':>7}"
    header += f" {'numpy s':>8} {'x numpy':>8} {'same T':>7}"
    print(header)
    print("-" * len(header))
    for r in rows:
        st = r["reconstruct_stages"]
        print(f"{r['case']:12} " + " ".join(f"{st[k]:11.3f}" for k in stages)
              + f" {r['reconstruct_s']:8.3f} {r['reconstruct_fraction_of_dense']:7.3f} {r['reconstruct_without_cooling_s']:8.3f}"
              + f" {r['without_cooling_fraction_of_dense']:7.3f} {r['numpy_reconstruct_s']:8.3f} {r['kernel_speedup']:8.2f} {r['fused_identical']!s:>7}")
    targets = {"speedup_vs_dense": ">= 100 (sphere), >= 50 (torus)", "speedup_vs_open3d": ">= 150 (sphere)", "fusion s": "<= 0.2",
               "reconstruct_without_cooling_s": "<= 0.4", "without_cooling_fraction_of_dense": "<= 1/25", "level9_speedup": ">= 60", "level9_peak_memory_mb": "< 1536",
               "fused_identical": "the compiled kernels give the numpy references' temperatures"}
    out = {"machine": {"platform": platform.platform(), "python": platform.python_version(), "numpy": np.__version__, "cpu_count": os.cpu_count()},
           "targets": targets, "quick": args.quick, "rows": rows}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1))
    print(f"written: {args.out}")


if __name__ == "__main__":
    main()
