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


def cmd_compare_2d(args):
    import cv2
    import numpy as np

    from ..readers.fea import read_fea
    from ..scan import load_scan
    from ..vtk_utils import polydata_arrays
    from .compare import fea_surface
    from .compare2d import compare_frame
    from .thermal import predicted_temperature

    scan = load_scan(args.scan_dir)
    ids = [v.id for v in scan.views]
    view = scan.views[0] if args.view is None else next((v for v in scan.views if v.id == args.view), None)
    if view is None:
        msg = f"no view {args.view!r} in the scan; views are {ids[:10]}{' ...' if len(ids) > 10 else ''}"
        raise ValueError(msg)
    if args.transform:
        data = json.loads(Path(args.transform).read_text())
        if isinstance(data, dict):
            data = (data.get("registration") or data).get("transform", data)
        T = np.asarray(data, dtype=float)
        if T.shape != (4, 4):
            msg = f"{args.transform}: the transform must be a 4x4 matrix"
            raise ValueError(msg)
        if args.transform_is_measured_to_fea:
            T = np.linalg.inv(T)
    else:
        placement = (scan.extra.get("part_placement") or {}).get("to_world")
        if placement is None:
            msg = "the scan records no part placement: give --transform (FEA frame -> scan frame, 4x4 JSON)"
            raise ValueError(msg)
        T = np.asarray(placement, dtype=float)
        print("note: using the scan's nominal part placement; misplacement shows as false regions where the predicted field is steep "
              "(give the registration of 'thermocarve compare' with --transform SUMMARY.json --transform-is-measured-to-fea)", file=__import__("sys").stderr)
    surface = fea_surface(read_fea(args.fea))
    pts, tris = polydata_arrays(surface)
    arr = surface.GetPointData().GetArray("PredictedTemperature")
    if arr is None:
        strain = surface.GetPointData().GetArray("EffectivePlasticStrain")
        if strain is None:
            msg = f"{args.fea}: neither PredictedTemperature nor EffectivePlasticStrain"
            raise ValueError(msg)
        from vtkmodules.util.numpy_support import vtk_to_numpy

        pred = predicted_temperature(np.clip(vtk_to_numpy(strain), 0, None), material=args.material, ambient=scan.environment.get("ambient", 22.0))
    else:
        from vtkmodules.util.numpy_support import vtk_to_numpy

        pred = vtk_to_numpy(arr)
    result = compare_frame(scan.frame(view), scan.camera(view), pts, tris, pred, T, tolerance=args.tolerance, min_pixels=args.min_pixels)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    d = result["difference"]
    m = float(np.nanmax(np.abs(d))) if np.isfinite(d).any() else 1.0
    img = cv2.applyColorMap(np.clip(127.5 + 127.5 * np.nan_to_num(d) / max(m, 1e-9), 0, 255).astype(np.uint8), cv2.COLORMAP_JET)
    img[~np.isfinite(d)] = 128
    for r in result["regions"]:
        cu, cv = (int(round(c)) for c in r["centroid_px"])
        cv2.circle(img, (cu, cv), 12, (255, 255, 255), 1)
        cv2.putText(img, f"R{r['id'] + 1}", (cu + 14, cv), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1)
    cv2.imwrite(str(out / "difference-2d.png"), img)
    summary = {"view": view.id, "regions": result["regions"], "hot_spots": result["hot_spots"], "offset_removed": result["offset"],
               "difference_range": [float(np.nanmin(d)), float(np.nanmax(d))], "tolerance": args.tolerance, "fea_to_world": T.tolist()}
    (out / "summary-2d.json").write_text(json.dumps(summary, indent=1))
    print(f"2-D comparison of view {view.id}: {out / 'difference-2d.png'}, {out / 'summary-2d.json'}")
    for r in result["regions"]:
        print(f"  R{r['id'] + 1}: {r['class']} by {r['mean_difference']:+.1f} °C (peak {r['peak_difference']:+.1f}), {r['area_px']} px")
    if not result["regions"]:
        print(f"  no abnormal region beyond ±{args.tolerance:g} °C")
    return 0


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

    p = sub.add_parser("compare-2d", help="one top-view frame against the FEA projected into that camera (shallow parts)",
                       description="2-D mode: a frame against the FEA rendered from the same camera; writes difference-2d.png and summary-2d.json.")
    p.add_argument("scan_dir", metavar="SCAN_DIR")
    p.add_argument("fea", metavar="FEA_FILE")
    p.add_argument("-o", "--output", required=True, metavar="OUT_DIR")
    p.add_argument("--view", default=None, help="view id (default: the first)")
    p.add_argument("--transform", default=None, metavar="JSON", help="4x4 FEA frame -> scan frame (default: the scan's part placement)")
    p.add_argument("--transform-is-measured-to-fea", action="store_true", help="the --transform file maps scan -> FEA (e.g. a compare summary.json)")
    p.add_argument("--material", default="DC04")
    p.add_argument("--tolerance", type=float, default=3.0)
    p.add_argument("--min-pixels", type=int, default=20)
    p.set_defaults(func=cmd_compare_2d)
