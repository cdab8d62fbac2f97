"""The ``thermocarve`` command line: a thin layer over the Python API."""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ._version import __version__


class Progress:
    """A one-line progress bar on stderr: ``Progress("carving")(done, total)``."""

    def __init__(self, label, stream=None, width=30):
        self.label, self.width = label, width
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self._last = -1

    def __call__(self, done, total):
        total = max(int(total), 1)
        filled = int(self.width * done / total)
        if filled == self._last and done != total:
            return
        interactive = getattr(self.stream, "isatty", lambda: False)()
        if not interactive and done != total:
            return  # logs get one line per task, terminals a live bar
        self._last = filled
        bar = "#" * filled + "-" * (self.width - filled)
        elapsed = time.perf_counter() - self.start
        end = "\n" if done >= total else ""
        self.stream.write(f"\r{self.label:<14} [{bar}] {done}/{total} {elapsed:6.1f} s{end}")
        self.stream.flush()


def _settings_from_args(args):
    from .acquisition.simulator import SimulationSettings, parse_rings, parse_size

    rings = parse_rings(args.rings, n_views=args.views, distance=args.distance)
    return SimulationSettings(
        size=parse_size(args.size),
        rings=rings,
        noise=args.noise,
        blur=args.blur,
        cooling_tau=args.cooling,
        shot_interval=args.shot_interval,
        seed=args.seed,
        ambient=args.ambient,
    )


def cmd_simulate(args):
    from .acquisition.simulator import parse_defect, simulate_scan

    defect = parse_defect(args.defect) if args.defect else None
    settings = _settings_from_args(args)
    path = simulate_scan(args.out_dir, kind=args.object, defect=defect, settings=settings, progress=Progress("simulating"))
    print(f"scan written: {path}")
    fea = Path(args.out_dir) / "fea_nominal.vtu"
    if fea.exists():
        print(f"nominal FEA:  {fea}")
    print(f"truth:        {Path(args.out_dir) / 'truth.json'}")
    return 0


DEMO_DEFECT = (40.0, 45.0, 12.0, 6.0)


def cmd_demo(args):
    from .acquisition.simulator import SimulationSettings, simulate_scan
    from .filters.cli_commands import _print_regions
    from .filters.compare_run import run_compare

    out = Path(args.out_dir)
    t0 = time.perf_counter()
    scan_dir = out / "scan"
    angle, height, radius, delta = DEMO_DEFECT
    print(f"ThermoCarve demo: a deep-drawn cup (Ø120 mm, DC04) with a hot spot of {delta:g} °C injected at {angle:g}° around its axis, "
          f"{height:g} mm up the wall (radius {radius:g} mm), 18 infrared views, 0.1 °C noise")
    settings = SimulationSettings(noise=0.1)
    path = simulate_scan(scan_dir, kind="cup", defect=DEMO_DEFECT, settings=settings, name="demo-cup", progress=Progress("simulating"))
    t_sim = time.perf_counter() - t0
    fea = scan_dir / "fea_nominal.vtu"
    summary = run_compare(scan_dir, fea, out / "report", progress=Progress("comparing"))
    total = time.perf_counter() - t0
    print(f"scan:        {path}")
    print(f"nominal FEA: {fea}")
    print(f"fused mesh:  {out / 'report' / 'measured-fused.vtp'}")
    print(f"report:      {out / 'report' / 'report.html'}")
    print(f"summary:     {out / 'report' / 'summary.json'}")
    _print_regions(summary)
    print(f"done in {total:.1f} s (simulation {t_sim:.1f} s, reconstruction {summary['timings'].get('reconstruct', 0.0):.1f} s, comparison and report {total - t_sim - summary['timings'].get('reconstruct', 0.0):.1f} s)")
    return 0


def _add_simulation_options(p):
    p.add_argument("--object", choices=("cup", "sphere", "cylinder", "torus"), default="cup", help="the known object (default: cup)")
    p.add_argument("--views", type=int, default=18, help="views per ring (default 18, i.e. 20° steps)")
    p.add_argument("--size", default="320x240", help="image size WxH in pixels (default 320x240)")
    p.add_argument("--rings", default="0", help="ring elevations in degrees, ELEV[:VIEWS],...; e.g. '0,45' adds an inclined ring (default '0')")
    p.add_argument("--distance", type=float, default=340.0, help="camera distance from the look-at point, mm (default 340)")
    p.add_argument("--noise", type=float, default=0.1, help="Gaussian sensor noise sigma in °C (default 0.1; 0 for none)")
    p.add_argument("--blur", type=float, default=0.0, help="optical blur sigma in pixels (default 0: none)")
    p.add_argument("--cooling", type=float, default=None, metavar="TAU_S", help="Newton cooling time constant in s (default: off)")
    p.add_argument("--shot-interval", type=float, default=20.0, help="seconds between shots (default 20)")
    p.add_argument("--ambient", type=float, default=22.0, help="ambient temperature °C (default 22)")
    p.add_argument("--defect", default=None, metavar="ANGLE_DEG:HEIGHT_MM:RADIUS_MM:DELTA_C", help="inject a hot spot")
    p.add_argument("--seed", type=int, default=0, help="random seed of the noise (default 0)")


def build_parser():
    parser = argparse.ArgumentParser(prog="thermocarve", description="3D infrared thermography of stamped parts, compared with forming simulation.")
    parser.add_argument("--version", action="version", version=f"thermocarve {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("simulate", help="write a synthetic scan of a known object", description="Write a complete synthetic scan (frames, masks, scan.json, truth.json; for the cup also the nominal FEA .vtu).")
    p.add_argument("out_dir", metavar="OUT_DIR")
    _add_simulation_options(p)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("demo", help="run the main job on the built-in defect cup", description="Simulate the defect cup with sensor noise and run the pipeline on it.")
    p.add_argument("out_dir", nargs="?", default="demo-output", metavar="OUT_DIR", help="output folder (default: demo-output)")
    p.set_defaults(func=cmd_demo)

    _register_more(sub)
    return parser


def _register_more(sub):
    """Subcommands of the stages: reconstruction and comparison, readers."""
    from .filters import cli_commands as filter_commands
    from .readers import cli_commands as reader_commands

    from . import paraview_env
    from .acquisition import cli_commands as acquisition_commands

    acquisition_commands.register(sub)
    filter_commands.register(sub)
    reader_commands.register(sub)
    paraview_env.register(sub)


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError, KeyError, RuntimeError) as exc:
        print(f"thermocarve {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
