"""Subcommand of the reconstruction: ``reconstruct``."""
from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from ..filters.silhouettes import PIPELINE_METHODS
from ..jsonio import dumps
from .comparison import add_memory_budget, cooling_option
from .progress import Progress


def cmd_reconstruct(args):
    from ..filters.pipeline import reconstruct_to_file

    out = Path(args.output)
    if out.suffix.lower() != ".vtp":
        msg = f"-o must name a .vtp file, got {out}"
        raise InputError(msg)
    options = {
        "tolerance": args.tolerance,
        "outside_image": args.outside_image,
        "silhouette_method": args.silhouettes,
        "min_cosine": args.min_cosine,
        "silhouette_margin": args.silhouette_margin,
        "cleanup": args.cleanup,
        "face_budget": args.face_budget,
        "cooling": args.cooling,
        "reference": args.reference,
        "carving_output": args.carving_output,
    }
    if args.expression:
        options["silhouette_options"] = {"expression": args.expression}
    summary = reconstruct_to_file(args.scan_dir, out, summary_path=args.summary, octree_path=args.octree, level=args.level, progress=Progress("reconstructing"), **options)
    t = summary["timings"]
    print(f"fused mesh: {out}  ({summary['n_points']} points, volume {summary['volume']:.6g} {summary['length_unit']}^3, "
          f"{100 * summary['observed_fraction']:.1f} % of vertices observed)")
    c = summary.get("cooling") or {}
    if c.get("model") == "newton":
        print(f"cooling: τ = {c['tau_s']:.0f} s ({c['source']}) from the views' overlaps, ambient {c['ambient_c']:.2f} °C; "
              f"temperatures at the {'first shot' if c['reference'] == 'first' else 'middle of the scan'} (t = {c['reference_time_s']:.0f} s)")
    elif c:
        print(f"cooling: {c['source']}")
    print("timings: " + ", ".join(f"{k} {v:.2f} s" for k, v in t.items()))
    if args.octree:
        print(f"octree: {args.octree} (a hyper tree grid: open it in ParaView)")
    if args.summary:
        print(f"summary: {args.summary}")
    if args.json:
        print(dumps({k: v for k, v in summary.items() if k != "views"}, indent=1))
    return 0


def register(sub):
    p = sub.add_parser(
        "reconstruct",
        help="silhouettes, octree carving, surface and thermal fusion of a scan",
        description="Reconstruct a scan folder into a fused mesh (.vtp) with Temperature, TemperatureStd, ViewCount, WeightSum, MeanTime, Observed.",
    )
    p.add_argument("scan_dir", metavar="SCAN_DIR")
    p.add_argument("-o", "--output", required=True, metavar="OUT.vtp")
    p.add_argument("--level", type=int, default=8,
                   help="octree depth: 2^level voxels along the longest side of the bounds (default 8; up to 12: above 9 the carving keeps "
                        "only its octree and the surface is taken from its boundary band, in memory that follows the surface)")
    p.add_argument("--octree", default=None, metavar="OUT.htg", help="also write the carved octree as a hyper tree grid (ParaView's octree)")
    p.add_argument("--carving-output", choices=("auto", "image", "hypertreegrid"), default="auto",
                   help="what the carving hands the surface: the dense occupancy image or the octree (default auto: the octree above level 9)")
    p.add_argument("--summary", default=None, metavar="summary.json", help="write the JSON summary here")
    p.add_argument("--tolerance", type=int, default=1, help="remove a cube only when this many views say outside (default 1)")
    p.add_argument("--outside-image", choices=("auto", "carve", "keep"), default="auto", help="what a view says about space outside its image (default auto)")
    p.add_argument("--silhouettes", choices=PIPELINE_METHODS, default="auto",
                   help="silhouette method (default auto: the scan's masks, else Otsu)")
    p.add_argument("--expression", default=None, help="channel expression for --silhouettes expression, e.g. 'gray > 0.19'")
    p.add_argument("--min-cosine", type=float, default=0.1, help="drop views more grazing than this cosine (default 0.1)")
    p.add_argument("--silhouette-margin", type=float, default=1.5, help="pixels inside the outline a vertex must project (default 1.5)")
    p.add_argument("--cleanup", action="store_true", help="pymeshlab clean-up of the surface (small components, holes)")
    p.add_argument("--face-budget", type=int, default=0, help="decimate the surface to this many faces (default: no decimation)")
    p.add_argument("--json", action="store_true", help="also print the summary as JSON")
    add_memory_budget(p)
    p.add_argument("--cooling", type=cooling_option, default="auto", metavar="auto|off|TAU_S",
                   help="bring the fused temperatures to one time: auto (default) fits the part's cooling from the views' overlaps when they show it; "
                        "off; or this time constant in s (docs/cooling.md)")
    p.add_argument("--reference", choices=("first", "mid"), default="first", help="the time the temperatures are brought to: the first shot (default) or mid-scan")
    p.set_defaults(func=cmd_reconstruct)
