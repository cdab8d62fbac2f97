"""Demo benchmark: ``thermocarve demo`` end to end (a fresh process, as a user runs it)
and the time of each of its stages (simulation, the reconstruction's read, silhouettes,
carving, surface and fusion, the comparison, the report), best of ``--repeat`` runs.

Target (the house issue): the demo end to end <= 6 s on this 2-core machine (before
the demo followed the part's cooling, which costs the heat solves of the fit). Prints a
table and writes benchmarks/results/demo.json.

    python benchmarks/bench_demo.py [--repeat 3]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from thermocarve.cli.simulation import DEMO_COOLING, DEMO_DEFECT
from thermocarve.report.run import run_compare
from thermocarve.simulation.scan_simulator import SimulationSettings, simulate_scan

HERE = Path(__file__).resolve().parent


def stages_once(tmp):
    """One demo in this process, stage by stage (seconds)."""
    t0 = time.perf_counter()
    scan = Path(tmp) / "scan"
    simulate_scan(scan, kind="cup", defect=DEMO_DEFECT, settings=SimulationSettings(noise=0.1, **DEMO_COOLING), name="demo-cup")
    t_sim = time.perf_counter() - t0
    summary = run_compare(scan, scan / "fea_nominal.vtu", Path(tmp) / "report")
    t = summary["timings"]
    out = {"simulation": t_sim}
    out.update({f"reconstruct.{k}": v for k, v in t["reconstruct_stages"].items() if k != "total"})
    out.update({"comparison": t["compare"], "report": t["report"], "in-process total": time.perf_counter() - t0})
    return out


def end_to_end_once(tmp):
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "thermocarve", "demo", str(Path(tmp) / "cli")], check=True, capture_output=True)
    return time.perf_counter() - t


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--out", default=str(HERE / "results" / "demo.json"))
    args = parser.parse_args()
    runs, e2e = [], []
    for _ in range(args.repeat):
        with tempfile.TemporaryDirectory() as tmp:
            runs.append(stages_once(tmp))
            e2e.append(end_to_end_once(tmp))
    best = {k: min(r[k] for r in runs) for k in runs[0]}
    best["thermocarve demo (end to end)"] = min(e2e)
    print(f"{'stage':34} {'best s':>8}")
    print("-" * 43)
    for k, v in best.items():
        print(f"{k:34} {v:8.2f}")
    out = {"machine": {"platform": platform.platform(), "python": platform.python_version(), "numpy": np.__version__, "cpu_count": os.cpu_count()},
           "target": {"thermocarve demo (end to end)": "<= 6 s"}, "repeat": args.repeat, "best_s": best, "runs": runs, "end_to_end_s": e2e}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1))
    print(f"written: {args.out}")


if __name__ == "__main__":
    main()
