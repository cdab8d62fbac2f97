"""Subcommands of the hardware: ``capture`` and ``turntable``."""
from __future__ import annotations

from ..camera import TurntableRig
from ..errors import InputError
from ..jsonio import dumps
from .progress import Progress


def _turntable_options(args, spec):
    options = {}
    if getattr(args, "steps_per_degree", None) is not None:
        options["steps_per_degree"] = args.steps_per_degree
    if getattr(args, "feed", None) is not None:
        options["feed_deg_per_min"] = args.feed
    if getattr(args, "homing", False):
        options["homing"] = True
    return options if spec.split(":")[0].lower() == "grbl" else {}


def cmd_capture(args):
    from ..acquisition.cameras import SimulatedCamera, open_camera
    from ..acquisition.capture import capture
    from ..acquisition.turntable import open_turntable

    table = open_turntable(args.turntable, **_turntable_options(args, args.turntable))
    rigs = [TurntableRig.load(r) for r in args.rig or []]
    if rigs and len(rigs) != len(args.camera):
        msg = f"{len(args.camera)} --camera but {len(rigs)} --rig: give each camera its rig (in the same order)"
        raise InputError(msg)
    cameras = [open_camera(spec, turntable=table, rig=rigs[i] if rigs else None) for i, spec in enumerate(args.camera)]
    if not rigs:
        if not all(isinstance(c, SimulatedCamera) for c in cameras) or len(cameras) > 1:
            msg = "give --rig rig.json (from 'thermocarve calibrate-turntable') for each camera: only one simulated camera has a rig of its own"
            raise InputError(msg)
        rigs = [cameras[0].rig]
    if args.views is not None and args.step_deg is not None:
        msg = "give --views or --step-deg, not both"
        raise InputError(msg)
    views = args.views
    if args.step_deg is not None:
        views = int(round(360.0 * args.turns / args.step_deg / len(cameras)))
    elif views is not None:
        views = views * args.turns
    step = args.step_deg if args.step_deg is not None else (360.0 * args.turns / views if views else None)
    path = capture(args.out_dir, rig=rigs if len(rigs) > 1 else rigs[0], turntable=table, camera=cameras if len(cameras) > 1 else cameras[0],
                   views=views, step_deg=step, settle=args.settle, resume=args.resume, progress=Progress("capturing"))
    print(f"scan written: {path}")
    print(f"journal:      {path.parent / 'capture.jsonl'}")
    return 0


def cmd_turntable(args):
    from ..acquisition.turntable import SimulatedTurntable, open_turntable

    table = open_turntable(args.spec, **_turntable_options(args, args.spec))
    if isinstance(table, SimulatedTurntable):
        print("note: the simulated turntable forgets its position between commands")
    with table:
        if args.action == "status":
            print(dumps(table.status(), indent=1))
        elif args.action == "home":
            table.home()
            print(f"homed: {table.position():.3f}°")
        elif args.action in ("rotate", "goto"):
            if args.degrees is None:
                msg = f"'turntable {args.action}' needs an angle in degrees"
                raise InputError(msg)
            got = table.rotate_by(args.degrees) if args.action == "rotate" else table.goto(args.degrees)
            print(f"at {got:.3f}°")
    return 0


def _device_options(p):
    p.add_argument("--steps-per-degree", type=float, default=None, help="GRBL: what $100 should be (a different value is warned about)")
    p.add_argument("--feed", type=float, default=None, metavar="DEG_PER_MIN", help="GRBL: rotation speed (default 720 °/min)")
    p.add_argument("--homing", action="store_true", help="GRBL: the table has a home switch ($22=1): home it ($H) on connect and for 'home'")


def register(sub):
    p = sub.add_parser("capture", help="drive a turntable and a camera into a scan folder",
                       description="Turn, confirm, settle, grab, write each frame atomically and journal it; write scan.json at the end. "
                                   "Turntables: grbl:PORT, line:PORT, manual, simulated. Cameras: folder:DIR, replay:DIR, simulated[:OBJECT].")
    p.add_argument("out_dir", metavar="OUT_DIR")
    p.add_argument("--rig", action="append", default=None, metavar="rig.json",
                   help="the calibrated rig of each --camera, in the same order (without it, the simulated camera's own rig)")
    p.add_argument("--turntable", required=True, metavar="SPEC")
    p.add_argument("--camera", action="append", required=True, metavar="SPEC")
    p.add_argument("--views", type=int, default=None, help="views per turn (default the rig's ring)")
    p.add_argument("--step-deg", type=float, default=None, help="degrees between views (instead of --views)")
    p.add_argument("--turns", type=int, default=1, help="turns (2: every angle seen twice, a while apart)")
    p.add_argument("--settle", type=float, default=0.0, metavar="S", help="seconds between the confirmed position and the shot")
    p.add_argument("--resume", action="store_true", help="continue an interrupted capture from its journal")
    _device_options(p)
    p.set_defaults(func=cmd_capture)
    p = sub.add_parser("turntable", help="bench set-up of a turntable: status, rotate, goto, home",
                       description="Talk to a turntable: SPEC is grbl:PORT, line:PORT, manual or simulated.")
    p.add_argument("spec", metavar="SPEC")
    p.add_argument("action", choices=("status", "rotate", "goto", "home"))
    p.add_argument("degrees", nargs="?", type=float, default=None)
    _device_options(p)
    p.set_defaults(func=cmd_turntable)
