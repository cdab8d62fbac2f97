"""Subcommands of the comparison: ``compare`` and ``compare-2d``."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from .progress import Progress


def _positive(text, option, what):
    """A positive finite number from ``text``, else an argparse error naming ``option``."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (value > 0 and value < float("inf")):
        msg = f"{option} must be {what}, got {text!r}"
        raise argparse.ArgumentTypeError(msg)
    return value


def memory_budget_option(text):
    """``--memory-budget``: a positive number of GB."""
    return _positive(text, "--memory-budget", "a positive number of GB")


def add_memory_budget(p):
    p.add_argument("--memory-budget", type=memory_budget_option, default=None, metavar="GB",
                   help="refuse, before reading, views whose frames need more memory than this "
                        "(default: THERMOCARVE_MEMORY_BUDGET, else 80%% of the memory available)")


def cooling_option(text):
    """``--cooling``: ``auto``, ``off`` or a time constant in s."""
    text = str(text).strip().lower()
    if text in ("auto", "off"):
        return text
    return _positive(text, "--cooling", "auto, off or a positive time constant in s")


def reference_option(text):
    """``--reference X,Y,Z:T``: a thermometer reading at a point of the FEA's frame."""
    try:
        where, value = str(text).split(":")
        x, y, z = (float(v) for v in where.split(","))
        t = float(value)
    except ValueError:
        x = float("nan")
        t = float("nan")
    if not (np.isfinite(x) and np.isfinite(t)):
        msg = f"--reference must be X,Y,Z:T (a point in the FEA's frame and unit, °C), got {text!r}"
        raise argparse.ArgumentTypeError(msg)
    return (x, y, z, t)


def delay_option(text):
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (0 <= value < float("inf")):
        msg = f"--transfer-delay must be a non-negative number of seconds, got {text!r}"
        raise argparse.ArgumentTypeError(msg)
    return value


def print_cooling(summary):
    c = summary.get("cooling")
    if not c:
        return
    if c["model"] == "off":
        print(f"cooling: {c['source']}")
        return
    def pm(value, std):
        return f"{value:.0f} ± {std:.0f}" if std is not None and np.isfinite(std) and std > 0 else f"{value:.0f}"

    tau = f"τ = {pm(c['tau_s'], c['tau_s_std'])} s" + (" (given)" if c["source"] == "given" else "")
    print(f"cooling: {tau} (h = {c['h']:.1f} W/m²K), press opening {pm(c['delay_s'], c['delay_s_std'])} s before the first shot, "
          f"ambient {c['ambient_c']:.2f} °C; residual {c['residual_rms']:.2f} °C RMS (one instant: {c['static_residual_rms']:.2f}); "
          f"differences at the first shot")


def cmd_compare(args):
    from ..report.frame import transform_from_file
    from ..report.run import run_compare

    initial = transform_from_file(args.initial_transform) if args.initial_transform else None
    summary = run_compare(args.measured, args.fea, args.output, material=args.material, tolerance=args.tolerance, min_region_area=args.min_area,
                          level=args.level, initial_transform=initial, progress=Progress("comparing"), cooling=args.cooling, delay_s=args.transfer_delay,
                          references=args.reference)
    out = Path(args.output)
    print(f"report:  {out / 'report.html'}")
    print(f"summary: {out / 'summary.json'}")
    print(f"registration residual {summary['registration']['rms']:.3f} {summary['units']['length']} RMS; "
          f"{summary['statistics'].get('valid_points', 0)} points compared, difference RMS {summary['statistics'].get('difference_rms', float('nan')):.2f} °C")
    print_cooling(summary)
    for r in summary.get("references") or []:
        if r["fused"] is not None:
            print(f"reference at ({', '.join(f'{v:.1f}' for v in r['at'])}): read {r['reading']:.2f} °C, fused {r['fused']:.2f} °C "
                  f"({r['difference']:+.2f}) at {r['distance']:.1f} {summary['units']['length']}")
    print_regions(summary)
    return verdict_exit(summary)


NO_VERDICT = 3  # the exit code of a comparison that cannot support a verdict (docs/reliability.md)


def verdict_exit(summary):
    """Print why there is no verdict (exit code 3), or return 0."""
    verdict = summary.get("verdict") or {"given": True}
    if verdict["given"]:
        return 0
    print("NO VERDICT: these findings cannot be trusted:", file=sys.stderr)
    for reason in verdict["reasons"]:
        print(f"  - {reason}", file=sys.stderr)
    return NO_VERDICT


def print_regions(summary):
    regions = summary["regions"]
    unit = summary.get("units", {}).get("length", "")
    if not regions:
        print(f"no abnormal region beyond ±{summary['tolerance']:g} °C")
    for r in regions:
        c = r["centroid"]
        print(f"  R{r['id'] + 1}: {r['class']} by {r['mean_difference']:+.1f} °C (peak {r['peak_difference']:+.1f}), "
              f"area {r['area']:.0f} {unit}², at ({c[0]:.1f}, {c[1]:.1f}, {c[2]:.1f}) {unit}, angle {r.get('angle_deg', float('nan')):.0f}°")


def cmd_diagnose(args):
    from ..report.diagnose import run_diagnose

    summary = run_diagnose(args.measured, args.output, tolerance=args.tolerance, min_region_area=args.min_area, level=args.level,
                           cooling=args.cooling, progress=Progress("diagnosing"))
    out = Path(args.output)
    print(f"report:  {out / 'report.html'}")
    print(f"summary: {out / 'summary.json'}")
    ax = summary["axis"]
    print(f"axis found: direction ({', '.join(f'{x:.3f}' for x in ax['direction'])}), radius spread {ax['radius_spread']:.4f} "
          f"({'round part' if ax['round_part'] else 'not round: mirror symmetry'}); {summary['expectation']}")
    for name, sym in summary["symmetry"].items():
        print(f"{name} symmetry: RMS deviation {sym['rms_deviation']:.2f} °C, largest {sym['max_deviation']:+.1f} °C at angle {sym['angle_deg']:.0f}°")
    print_regions(summary)
    return verdict_exit(summary)


def cmd_compare_2d(args):
    from ..report.frame import run_compare_2d, transform_from_file

    transform = None
    if args.transform:
        transform = transform_from_file(args.transform, inverse=args.transform_is_measured_to_fea)
    else:
        print("note: using the scan's nominal part placement; misplacement shows as false regions where the predicted field is steep "
              "(give the registration of 'thermocarve compare' with --transform SUMMARY.json --transform-is-measured-to-fea)", file=sys.stderr)
    summary = run_compare_2d(args.scan_dir, args.fea, args.output, view=args.view, transform=transform, material=args.material,
                             tolerance=args.tolerance, min_pixels=args.min_pixels)
    out = Path(args.output)
    print(f"2-D comparison of view {summary['view']}: {out / 'difference-2d.png'}, {out / 'summary-2d.json'}")
    for r in summary["regions"]:
        print(f"  R{r['id'] + 1}: {r['class']} by {r['mean_difference']:+.1f} °C (peak {r['peak_difference']:+.1f}), {r['area_px']} px")
    if not summary["regions"]:
        print(f"  no abnormal region beyond ±{args.tolerance:g} °C")
    return verdict_exit(summary)


def register(sub):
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
    add_memory_budget(p)
    p.add_argument("--cooling", type=cooling_option, default="auto", metavar="auto|off|TAU_S",
                   help="each view against the FEA's prediction at its own time (the sheet's heat equation): auto (default) fits the cooling time "
                        "constant and the transfer delay when the views span a noticeable part of the cooling; off: every view as one instant; "
                        "TAU_S: this time constant")
    p.add_argument("--reference", type=reference_option, action="append", default=None, metavar="X,Y,Z:T",
                   help="a contact or spot thermometer reading (°C) at a point of the FEA's frame, compared with the fused field (repeatable)")
    p.add_argument("--transfer-delay", type=delay_option, default=None, metavar="S",
                   help="seconds from the press opening to the first shot, when recorded (default: fitted)")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("diagnose", help="diagnosis without an FEA: hot spots and the part against its own symmetry",
                       description="Diagnose a fused mesh (.vtp) or a scan folder (reconstructed first, its cooling compensated): hot spots, "
                                   "the symmetry axis and mirror plane found from the shape, regions that depart from the symmetric expectation.")
    p.add_argument("measured", metavar="MEASURED", help="a fused .vtp or a scan folder")
    p.add_argument("-o", "--output", required=True, metavar="REPORT_DIR")
    p.add_argument("--tolerance", type=float, default=3.0, help="°C beyond which a point departs from its symmetric counterparts (default 3)")
    p.add_argument("--min-area", type=float, default=50.0, help="smallest region reported, in the scan's unit squared (default 50)")
    p.add_argument("--level", type=int, default=8, help="octree level when MEASURED is a scan folder (default 8)")
    add_memory_budget(p)
    p.add_argument("--cooling", type=cooling_option, default="auto", metavar="auto|off|TAU_S", help="cooling compensation of a scan folder (default auto)")
    p.set_defaults(func=cmd_diagnose)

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
