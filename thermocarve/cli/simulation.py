"""Subcommands of the simulator: ``simulate`` and ``demo``."""
from __future__ import annotations

import time
from pathlib import Path

from ..camera import TurntableRig
from ..simulation.objects import OBJECT_DISTANCE, OBJECTS
from .comparison import print_cooling, print_regions, verdict_exit
from .progress import Progress


def _settings_from_args(args):
    from ..simulation.scan_simulator import SimulationSettings, parse_rings, parse_size

    distance = args.distance if args.distance is not None else OBJECT_DISTANCE.get(getattr(args, "object", "cup"), 340.0)
    rings = parse_rings(args.rings, n_views=args.views, distance=distance)
    rig = TurntableRig.load(args.rig) if getattr(args, "rig", None) else None
    return SimulationSettings(
        rig=rig,
        size=parse_size(args.size),
        rings=rings,
        noise=args.noise,
        blur=args.blur,
        cooling_tau=args.cooling,
        shot_interval=args.shot_interval,
        transfer_delay=args.transfer_delay,
        cooling_model=args.cooling_model,
        surface=args.surface,
        seed=args.seed,
        ambient=args.ambient,
    )


def cmd_simulate(args):
    from ..simulation.scan_simulator import parse_defect, simulate_scan

    defect = parse_defect(args.defect) if args.defect else None
    settings = _settings_from_args(args)
    path = simulate_scan(args.out_dir, kind=args.object, defect=defect, settings=settings, progress=Progress("simulating"))
    print(f"scan written: {path}")
    fea = Path(args.out_dir) / "fea_nominal.vtu"
    if fea.exists():
        print(f"nominal FEA:  {fea}")
    print(f"truth:        {Path(args.out_dir) / 'truth.json'}")
    return 0


DEMO_DEFECT = (40.0, 30.0, 30.0, 18.0)
# the timing of a real scan: the part cools (1 mm steel in still air) while a turntable
# steps every 4 s, the first shot 15 s after the press opened
DEMO_COOLING = {"cooling_tau": 185.0, "shot_interval": 4.0, "transfer_delay": 15.0}


def cmd_demo(args):
    from ..report.run import run_compare
    from ..simulation.scan_simulator import SimulationSettings, simulate_scan

    out = Path(args.out_dir)
    t0 = time.perf_counter()
    scan_dir = out / "scan"
    angle, height, radius, delta = DEMO_DEFECT
    print(f"ThermoCarve demo: a deep-drawn cup (Ø120 mm, DC04) with a hot spot of {delta:g} °C at the press opening, {angle:g}° around its axis, "
          f"{height:g} mm up the wall (radius {radius:g} mm); 18 infrared views, one every {DEMO_COOLING['shot_interval']:g} s from "
          f"{DEMO_COOLING['transfer_delay']:g} s after the press opened, while the part cools (τ {DEMO_COOLING['cooling_tau']:g} s); 0.1 °C noise")
    settings = SimulationSettings(noise=0.1, **DEMO_COOLING)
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
    print_cooling(summary)
    print_regions(summary)
    code = verdict_exit(summary)
    t_rec = summary["timings"].get("reconstruct", 0.0)
    print(f"done in {total:.1f} s (simulation {t_sim:.1f} s, reconstruction {t_rec:.1f} s, comparison and report {total - t_sim - t_rec:.1f} s)")
    return code


def _add_simulation_options(p):
    p.add_argument("--object", choices=OBJECTS, default="cup",
                   help="the known object (default: cup; panel: a 1.2 m x 0.8 m drawn car-body panel with a bead, seen from 2.8 m)")
    p.add_argument("--views", type=int, default=18, help="views per ring (default 18, i.e. 20° steps)")
    p.add_argument("--size", default="320x240", help="image size WxH in pixels (default 320x240)")
    p.add_argument("--rings", default="0", help="ring elevations in degrees, ELEV[:VIEWS],...; e.g. '0,45' adds an inclined ring (default '0')")
    p.add_argument("--distance", type=float, default=None, help="camera distance from the look-at point, mm (default 340; 2800 for the panel)")
    p.add_argument("--noise", type=float, default=0.1, help="Gaussian sensor noise sigma in °C (default 0.1; 0 for none)")
    p.add_argument("--blur", type=float, default=0.0, help="optical blur sigma in pixels (default 0: none)")
    p.add_argument("--cooling", type=float, default=None, metavar="TAU_S",
                   help="the part cools after the press opens: the time constant in s of a uniform plate of the part's sheet (185: 1 mm steel in still air; default: no cooling)")
    p.add_argument("--surface", choices=("none", "oxidised", "bare-metal"), default="none",
                   help="the surface's directional emissivity (Fresnel model): oxidised or oiled steel reads low at grazing angles, bare metal high")
    p.add_argument("--transfer-delay", type=float, default=0.0, metavar="S", help="seconds from the press opening to the first shot (default 0)")
    p.add_argument("--cooling-model", choices=("auto", "heat", "newton"), default="auto",
                   help="heat: the sheet's heat equation (conduction, convection, radiation; the cup and mesh objects); "
                        "newton: an exponential per point; auto (default): heat where the object is a sheet")
    p.add_argument("--shot-interval", type=float, default=20.0, help="seconds between shots (default 20)")
    p.add_argument("--ambient", type=float, default=22.0, help="ambient temperature °C (default 22)")
    p.add_argument("--defect", default=None, metavar="ANGLE_DEG:HEIGHT_MM:RADIUS_MM:DELTA_C", help="inject a hot spot")
    p.add_argument("--seed", type=int, default=0, help="random seed of the noise (default 0)")


def register(sub):
    p = sub.add_parser("simulate", help="write a synthetic scan of a known object",
                       description="Write a complete synthetic scan (frames, masks, scan.json, truth.json; for the cup also the nominal FEA .vtu).")
    p.add_argument("out_dir", metavar="OUT_DIR")
    _add_simulation_options(p)
    p.add_argument("--rig", default=None, metavar="RIG.json",
                   help="take the views of this rig (its camera and rings; e.g. the rig 'thermocarve plan' suggests) instead of --rings/--size")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("demo", help="run the main job on the built-in defect cup", description="Simulate the defect cup with sensor noise and run the pipeline on it.")
    p.add_argument("out_dir", nargs="?", default="demo-output", metavar="OUT_DIR", help="output folder (default: demo-output)")
    p.set_defaults(func=cmd_demo)
