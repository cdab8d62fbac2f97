"""ParaView's parallel engine: the reconstruction pipeline (scan, silhouettes, carving,
surface, fusion) under pvbatch on 1 and 2 MPI ranks (docs/examples/parallel.py), the
panel at 640x480, 36 views. Each rank works out its views one at a time
(THERMOCARVE_THREADS=1), so that the ranks, not the fusion's threads, use the cores;
the one-rank run with two threads is the baseline a user has without MPI. One run on
this machine; prints a table and writes benchmarks/results/parallel.json.

    python benchmarks/bench_parallel.py [--level 9]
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
EXAMPLE = HERE.parent / "docs" / "examples" / "parallel.py"


def run(ranks, threads, scan, out, level):
    env = dict(os.environ, THERMOCARVE_THREADS=str(threads))
    launcher = [sys.executable, "-m", "thermocarve", "pvbatch", str(EXAMPLE), str(scan), str(out), str(level)]
    root = ["--allow-run-as-root"] if os.geteuid() == 0 else []
    cmd = launcher if ranks == 1 else ["mpiexec", *root, "--oversubscribe", "-n", str(ranks), *launcher]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    return {"error": (proc.stderr.strip().splitlines() or [f"exit {proc.returncode}"])[-1]}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--level", type=int, default=9)
    parser.add_argument("--out", default=str(HERE / "results" / "parallel.json"))
    args = parser.parse_args()
    from thermocarve.simulation.objects import OBJECT_DISTANCE
    from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        scan = Path(tmp) / "panel"
        d = OBJECT_DISTANCE["panel"]
        simulate_scan(scan, kind="panel", settings=SimulationSettings(size=(640, 480), rings=[RingSpec(25.0, d, 18), RingSpec(55.0, d, 18)]))
        for ranks, threads in ((1, 1), (1, 2), (2, 1)):
            rows.append({"ranks": ranks, "threads": threads, **run(ranks, threads, scan, Path(tmp) / f"r{ranks}t{threads}.vtp", args.level)})
            print(rows[-1], flush=True)
    base = rows[0].get("seconds")
    print()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; panel, 36 views 640x480, level {args.level}")
    print(f"{'ranks':>5} {'threads':>7} {'pipeline s':>10} {'speed-up':>8} {'points':>9}")
    for r in rows:
        if "error" in r:
            print(f"{r['ranks']:5} {r['threads']:7}  error: {r['error']}")
            continue
        r["speedup"] = base / r["seconds"] if base else None
        print(f"{r['ranks']:5} {r['threads']:7} {r['seconds']:10.2f} {r['speedup']:8.2f} {r['n_points']:9d}")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"machine": {"cores": os.cpu_count()}, "level": args.level, "rows": rows}, indent=1))
    print(f"written: {args.out}")


if __name__ == "__main__":
    main()
