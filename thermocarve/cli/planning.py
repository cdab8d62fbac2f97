"""Subcommand of camera placement: ``plan``."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..camera import TurntableRig
from ..errors import InputError
from ..jsonio import write_json
from ..scan import load_scan
from .progress import Progress


def _rig_and_placement(source):
    """``(TurntableRig, part -> world 4x4 or None, the world's length unit)`` from a
    rig.json or a scan folder (its rig, its first camera, its part placement)."""
    from ..filters.coverage import rig_of_scan

    path = Path(source)
    if path.is_file() and path.suffix == ".json" and path.name != "scan.json":
        return TurntableRig.load(path), None, "mm"
    scan = load_scan(path)
    tt = rig_of_scan(scan)
    if tt is None:
        msg = f"{path}: the scan records no turntable rig (rings): give --rig rig.json"
        raise InputError(msg)
    placement = (scan.extra.get("part_placement") or {}).get("to_world")
    return tt, None if placement is None else np.asarray(placement, float), scan.units.get("length", "mm")


def cmd_plan(args):
    from ..filters.comparison import apply_transform
    from ..filters.coverage import plan_rings
    from ..filters.pipeline import write_polydata
    from ..readers.fea import LENGTH_SCALE, read_fea_result
    from ..vtkglue.arrays import add_array, outer_surface, polydata, polydata_arrays

    if not 0 < args.target <= 100:
        msg = f"--target must be a percentage within (0, 100], got {args.target}"
        raise InputError(msg)
    if args.max_rings < 1:
        msg = f"--max-rings must be at least 1, got {args.max_rings}"
        raise InputError(msg)
    rig, placement, unit = _rig_and_placement(args.rig)
    fea = read_fea_result(args.part)
    surface = outer_surface(fea.data)
    pts, tris = polydata_arrays(surface)
    if len(tris) == 0:
        msg = f"{args.part}: the part has no surface cells"
        raise InputError(msg)
    scale = LENGTH_SCALE.get(str(fea.metadata.get("length_unit", "mm")), 1.0) / LENGTH_SCALE.get(unit, 1.0)
    world = pts * scale
    if placement is not None:
        world = apply_transform(world, placement)
    plan = plan_rings(world, tris, rig, target=args.target / 100.0, max_rings=args.max_rings, progress=Progress("planning"))
    plan["rig"].save(args.output)
    print(f"the rig sees {100 * plan['base']:.1f} % of the part's surface (rings at "
          + ", ".join(f"{e:.0f}°" for e in plan["existing_elevations_deg"]) + ")")
    for step in plan["steps"]:
        print(f"  + a ring at {step['elevation_deg']:.0f}° ({step['views']} views): {100 * step['share']:.1f} %")
    if plan["share"] < plan["target"]:
        print(f"the target {args.target:g} % is not reached: no further ring of this camera adds 0.5 % "
              f"(the rest is hidden from every elevation: under the part, or inside it)" if len(plan["steps"]) < args.max_rings
              else f"the target {args.target:g} % is not reached with {args.max_rings} more rings (--max-rings)")
    rings = ",".join(f"{e:.0f}:{r.n_views}" for e, r in zip(plan["existing_elevations_deg"] + [s["elevation_deg"] for s in plan["steps"]], plan["rig"].rings))
    print(f"suggested rig: {args.output} ({len(plan['rig'].rings)} rings; capture or simulate with --rig {args.output}, "
          f"or the simulator's --rings {rings})")
    if args.coverage:
        mesh = polydata(pts, tris)
        for name, values in plan["coverage"].items():
            add_array(mesh.GetPointData(), name, values)
        add_array(mesh.GetPointData(), "ViewCountBefore", plan["base_coverage"]["ViewCount"])
        write_polydata(mesh, args.coverage)
        print(f"coverage: {args.coverage} (ViewCount, BestCosine, Footprint, ViewCountBefore on the part)")
    if args.json:
        write_json(args.json, {"base": plan["base"], "share": plan["share"], "target": plan["target"], "steps": plan["steps"],
                               "existing_elevations_deg": plan["existing_elevations_deg"], "rig": str(args.output), "simulate_rings": rings})
    return 0


def register(sub):
    p = sub.add_parser("plan", help="coverage of a part by a rig, and the rings of views to add",
                       description="Which share of a part's surface a turntable rig sees (as the comparison counts it), and a greedy "
                                   "next-best-view plan: rings of the rig's camera at other elevations until the target is reached.")
    p.add_argument("part", metavar="PART", help="the part's surface: an FEA result or mesh (its frame; placed by the scan's part placement)")
    p.add_argument("--rig", required=True, metavar="RIG.json|SCAN_DIR", help="the rig: a rig.json, or a scan folder (its rig and part placement)")
    p.add_argument("--target", type=float, default=95.0, metavar="PERCENT", help="the share of the surface to see (default 95)")
    p.add_argument("--max-rings", type=int, default=3, help="at most this many rings added (default 3)")
    p.add_argument("-o", "--output", required=True, metavar="SUGGESTED_RIG.json")
    p.add_argument("--coverage", default=None, metavar="COVERAGE.vtp", help="write the coverage on the part's surface (ParaView)")
    p.add_argument("--json", default=None, metavar="PLAN.json", help="write the plan as JSON")
    p.set_defaults(func=cmd_plan)
