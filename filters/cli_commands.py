"""Subcommands of the reconstruction stage: ``thermocarve reconstruct``."""
from __future__ import annotations

import json
from pathlib import Path


def cmd_reconstruct(args):
    from ..cli import Progress
    from .pipeline import reconstruct_to_file

    out = Path(args.output)
    if out.suffix.lower() != ".vtp":
        msg = f"-o must name a .vtp file, got {out}"
        raise ValueError(msg)
    options = {
        "tolerance": args.tolerance,
        "outside_image": args.outside_image,
        "silhouette_method": args.silhouettes,
        "min_cosine": args.min_cosine,
        "silhouette_margin": args.silhouette_margin,
        "cleanup": args.cleanup,
        "face_budget": args.face_budget,
    }
    if args.expression:
        options["silhouette_options"] = {"expression": args.expression}
    summary = reconstruct_to_file(args.scan_dir, out, summary_path=args.summary, level=args.level, progress=Progress("reconstructing"), **options)
    t = summary["timings"]
    print(f"fused mesh: {out}  ({summary['n_points']} points, volume {summary['volume']:.6g} {summary['length_unit']}^3, "
          f"{100 * summary['observed_fraction']:.1f} % of vertices observed)")
    print("timings: " + ", ".join(f"{k} {v:.2f} s" for k, v in t.items()))
    if args.summary:
        print(f"summary: {args.summary}")
    if args.json:
        print(json.dumps({k: v for k, v in summary.items() if k != "views"}, indent=1))
    return 0


def cmd_compare(args):
    from ..cli import Progress
    from .compare_run import run_compare

    initial = None
    if args.initial_transform:
        import numpy as np

        data = json.loads(Path(args.initial_transform).read_text())
        initial = np.asarray(data.get("transform", data) if isinstance(data, dict) else data, dtype=float)
        if initial.shape != (4, 4):
            msg = f"{args.initial_transform}: the initial transform must be a 4x4 matrix"
            raise ValueError(msg)
    summary = run_compare(args.measured, args.fea, args.output, material=args.material, tolerance=args.tolerance, min_region_area=args.min_area,
                          level=args.level, initial_transform=initial, progress=Progress("comparing"))
    out = Path(args.output)
    print(f"report:  {out / 'report.html'}")
    print(f"summary: {out / 'summary.json'}")
    print(f"registration residual {summary['registration']['rms']:.3f} {summary['units']['length']} RMS; "
          f"{summary['statistics'].get('valid_points', 0)} points compared, difference RMS {summary['statistics'].get('difference_rms', float('nan')):.2f} °C")
    _print_regions(summary)
    return 0


def _print_regions(summary):
    regions = summary["regions"]
    unit = summary.get("units", {}).get("length", "")
    if not regions:
        print(f"no abnormal region beyond ±{summary['tolerance']:g} °C")
    for r in regions:
        c = r["centroid"]
        print(f"  R{r['id'] + 1}: {r['class']} by {r['mean_difference']:+.1f} °C (peak {r['peak_difference']:+.1f}), "
              f"area {r['area']:.0f} {unit}², at ({c[0]:.1f}, {c[1]:.1f}, {c[2]:.1f}) {unit}, angle {r.get('angle_deg', float('nan')):.0f}°")


def register(sub):
    p = sub.add_parser(
        "reconstruct",
        help="silhouettes, octree carving, surface and thermal fusion of a scan",
        description="Reconstruct a scan folder into a fused mesh (.vtp) with Temperature, TemperatureStd, ViewCount, WeightSum, MeanTime, Observed.",
    )
    p.add_argument("scan_dir", metavar="SCAN_DIR")
    p.add_argument("-o", "--output", required=True, metavar="OUT.vtp")
    p.add_argument("--level", type=int, default=8, help="octree depth: 2^level voxels along the longest side of the bounds (default 8)")
    p.add_argument("--summary", default=None, metavar="summary.json", help="write the JSON summary here")
    p.add_argument("--tolerance", type=int, default=1, help="remove a cube only when this many views say outside (default 1)")
    p.add_argument("--outside-image", choices=("auto", "carve", "keep"), default="auto", help="what a view says about space outside its image (default auto)")
    p.add_argument("--silhouettes", choices=("auto", "otsu", "threshold", "mask", "color", "expression"), default="auto", help="silhouette method (default auto: the scan's masks, else Otsu)")
    p.add_argument("--expression", default=None, help="channel expression for --silhouettes expression, e.g. 'gray > 0.19'")
    p.add_argument("--min-cosine", type=float, default=0.1, help="drop views more grazing than this cosine (default 0.1)")
    p.add_argument("--silhouette-margin", type=float, default=1.5, help="pixels inside the outline a vertex must project (default 1.5)")
    p.add_argument("--cleanup", action="store_true", help="pymeshlab clean-up of the surface (small components, holes)")
    p.add_argument("--face-budget", type=int, default=0, help="decimate the surface to this many faces (default: no decimation)")
    p.add_argument("--json", action="store_true", help="also print the summary as JSON")
    p.set_defaults(func=cmd_reconstruct)

    p = sub.add_parser(
        "compare",
        help="measured versus FEA-predicted temperature: registration, same-grid difference, diagnosis, report",
        description="Compare a fused mesh (.vtp) or a scan folder (reconstructed first) with an FEA result; writes report.html and summary.json.",
    )
    p.add_argument("measured", metavar="MEASURED", help="a fused .vtp or a scan folder")
    p.add_argument("fea", metavar="FEA_FILE", help="the forming simulation's result (.vtu .vtp .vtk .pvtu)")
    p.add_argument("-o", "--output", required=True, metavar="REPORT_DIR")
    p.add_argument("--material", default="DC04", help="material for thermal-from-strain when the FEA has no temperature (DC04, DP600, AA5754, AISI304)")
    p.add_argument("--tolerance", type=float, default=3.0, help="°C beyond which a difference is abnormal (default 3)")
    p.add_argument("--min-area", type=float, default=20.0, help="smallest abnormal region reported, in the FEA unit squared (default 20)")
    p.add_argument("--level", type=int, default=8, help="octree level when MEASURED is a scan folder (default 8)")
    p.add_argument("--initial-transform", default=None, metavar="JSON", help="a 4x4 measured->FEA start for the registration")
    p.set_defaults(func=cmd_compare)
