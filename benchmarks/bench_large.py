"""Large-part benchmark: time and peak memory of the reconstruction against the octree
level (7..11), for the Ø120 mm cup and the 1.2 m drawn panel, and against the number
of views and the frame size.

Each row runs in its own child process, so that its peak memory (the kernel's VmHWM,
read at the end of the child) is the row's own. ``shape`` is the carving and the
surface (what depends on the level); ``whole`` adds reading, silhouettes and fusion.
The growth per level is the ratio to the level before: a cost that follows the
surface grows about 4x a level, one that follows the volume about 8x. All numbers come
from this one run on this machine. Prints a table and writes
benchmarks/results/large.json.

    python benchmarks/bench_large.py [--quick] [--no-fusion-above LEVEL]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent

CHILD = r"""
import json, sys, time, warnings
warnings.simplefilter("ignore")
from thermocarve.filters.pipeline import reconstruct
from thermocarve.filters.carving import octree_carve
from thermocarve.filters.surface import band_surface
from thermocarve.scan import load_scan
folder, level, fusion = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "1"
scan = load_scan(folder)
row = {}
if fusion:
    mesh, summary = reconstruct(scan, level=level)
    t = summary["timings"]
    row.update(shape_s=t["carving"] + t["surface"], carving_s=t["carving"], surface_s=t["surface"], fusion_s=t["fusion"], whole_s=t["total"],
               points=summary["n_points"], output=summary["carving_output"])
else:
    masks = [scan.mask(v) for v in scan.views]
    cams = [scan.camera(v) for v in scan.views]
    t0 = time.perf_counter()
    result = octree_carve(masks, cams, scan.bounds, max_level=level, dense=False, resting_face=scan.extra.get("table_face"))
    t1 = time.perf_counter()
    mesh = band_surface(result)
    t2 = time.perf_counter()
    row.update(shape_s=t2 - t0, carving_s=t1 - t0, surface_s=t2 - t1, points=mesh.GetNumberOfPoints(), output="octree (no fusion)")
with open("/proc/self/status") as fh:
    row["peak_mb"] = next(int(line.split()[1]) for line in fh if line.startswith("VmHWM")) / 1024.0
print(json.dumps(row))
"""


def simulate(folder, kind, size, rings):
    from thermocarve.simulation.objects import OBJECT_DISTANCE
    from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan

    distance = OBJECT_DISTANCE.get(kind, 340.0)
    settings = SimulationSettings(size=size, rings=[RingSpec(e, distance, n) for e, n in rings], noise=0.1)
    simulate_scan(folder, kind=kind, settings=settings)
    return folder


def child(folder, level, fusion):
    out = subprocess.run([sys.executable, "-c", CHILD, str(folder), str(level), "1" if fusion else "0"], capture_output=True, text=True,
                         check=False, env=os.environ)
    if out.returncode != 0:
        return {"error": out.stderr.strip().splitlines()[-1] if out.stderr.strip() else f"exit {out.returncode}"}
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="levels 7..9 and fewer rows")
    parser.add_argument("--no-fusion-above", type=int, default=10, metavar="LEVEL", help="rows above this level time the shape only (default 10)")
    parser.add_argument("--out", default=str(HERE / "results" / "large.json"))
    args = parser.parse_args()
    levels = range(7, 10) if args.quick else range(7, 12)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cases = {
            "cup": simulate(tmp / "cup", "cup", (640, 480), [(0.0, 18), (40.0, 18)]),
            "panel": simulate(tmp / "panel", "panel", (640, 480), [(25.0, 18), (55.0, 18)]),
        }
        for name, folder in cases.items():
            for level in levels:
                fusion = level <= args.no_fusion_above
                rows.append({"case": name, "views": 36, "size": "640x480", "level": level, **child(folder, level, fusion)})
                print(rows[-1], flush=True)
        level = 9 if args.quick else 10
        for views, size in ((18, (640, 480)), (72, (640, 480)), (36, (1280, 1024))):
            if args.quick and views == 72:
                continue
            half = views // 2
            folder = simulate(tmp / f"panel-{views}-{size[0]}", "panel", size, [(25.0, half), (55.0, views - half)])
            rows.append({"case": "panel", "views": views, "size": f"{size[0]}x{size[1]}", "level": level, **child(folder, level, True)})
            print(rows[-1], flush=True)
    by = {(r["case"], r["views"], r["size"], r["level"]): r for r in rows}
    for r in rows:
        before = by.get((r["case"], r["views"], r["size"], r["level"] - 1))
        if before and "shape_s" in r and "shape_s" in before:
            r["shape_growth"] = r["shape_s"] / before["shape_s"]
            r["peak_growth"] = r["peak_mb"] / before["peak_mb"]
            r["points_growth"] = r["points"] / before["points"]
    print()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}")
    head = (f"{'case':6} {'views':>5} {'size':>9} {'lvl':>3} {'carve s':>8} {'surf s':>7} {'fusion s':>8} {'whole s':>8} {'peak MB':>8} "
            f"{'points':>9} {'x shape':>7} {'x pts':>6} {'x peak':>6}")
    print(head)
    print("-" * len(head))
    for r in rows:
        if "error" in r:
            print(f"{r['case']:6} {r['views']:5} {r['size']:>9} {r['level']:3}  error: {r['error']}")
            continue

        def f(key, fmt, r=r):
            return format(r[key], fmt) if key in r else "-"

        print(f"{r['case']:6} {r['views']:5} {r['size']:>9} {r['level']:3} {f('carving_s', '8.2f')} {f('surface_s', '7.2f')} {f('fusion_s', '8.2f'):>8} "
              f"{f('whole_s', '8.2f'):>8} {r['peak_mb']:8.0f} {r['points']:9d} {f('shape_growth', '7.1f'):>7} {f('points_growth', '6.1f'):>6} "
              f"{f('peak_growth', '6.2f'):>6}")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count()}, "rows": rows}, indent=1))
    print(f"written: {args.out}")


if __name__ == "__main__":
    main()
