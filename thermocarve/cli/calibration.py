"""Subcommands of calibration: ``calibrate`` and ``calibrate-turntable``."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ..camera import TurntableRig, load_camera_file
from ..errors import InputError
from ..images import as_gray, read_image
from ..jsonio import write_json
from .progress import Progress


def load_calibration_image(path):
    """An image for target detection (only its geometry matters): 8/16-bit grey
    PNG/PGM/TIFF/JPEG as they are, a colour-mapped picture turned back into its position
    along a recognised palette (else grey, :mod:`thermocarve.palettes`), radiometric
    frames (R-JPEG, FFF, float TIFF, ...) as temperatures."""
    from ..palettes import picture_intensity
    from ..readers.errors import ReadError
    from ..readers.thermal_frames import read_thermal

    path = Path(path)
    if not path.is_file():
        msg = f"{path}: no such file"
        raise ReadError(msg)
    if path.suffix.lower() in (".jpg", ".jpeg"):
        try:
            return read_thermal(path).temperature
        except ReadError as exc:
            if "no FLIR radiometric data" not in str(exc):
                raise
    elif path.suffix.lower() not in (".png", ".pgm", ".pnm", ".bmp", ".tif", ".tiff"):
        return read_thermal(path).temperature
    image = read_image(path, what="calibration image")
    if image.ndim == 3 and image.dtype == np.uint8:
        return picture_intensity(image)[0]
    return as_gray(image)


def target_from_args(args):
    """The target spec from ``--target`` and its options (``--dot-diameter``, ``--box-margin``)."""
    from ..calibration import CalibrationError, parse_target

    spec = parse_target(args.target)
    if getattr(args, "dot_diameter", None) is not None:
        if spec.kind not in ("circles", "acircles"):
            msg = "--dot-diameter goes with a circle grid (circles or acircles)"
            raise CalibrationError(msg)
        if not args.dot_diameter > 0:
            msg = "--dot-diameter must be positive"
            raise CalibrationError(msg)
        spec = dataclasses.replace(spec, dot_diameter=float(args.dot_diameter))
    if getattr(args, "box_margin", None) is not None:
        if not spec.is_box:
            msg = "--box-margin goes with a box target (box or netbox)"
            raise CalibrationError(msg)
        if args.box_margin < 0:
            msg = "--box-margin must not be negative"
            raise CalibrationError(msg)
        spec = dataclasses.replace(spec, margin=float(args.box_margin))
    return spec


def cmd_calibrate(args):
    from ..calibration import CalibrationError, calibrate
    from ..calibration.coded import coded_target_from_image, detect_coded
    from ..calibration.report import write_calibration_report

    spec = target_from_args(args)
    detector = None
    if args.marker:
        if spec.kind != "chessboard":
            msg = "--marker goes with a chessboard target (a coded chessboard)"
            raise InputError(msg)
        coded = coded_target_from_image(args.marker, spec.size, cols=spec.cols, rows=spec.rows)
        detector = lambda im: detect_coded(im, coded)
    images = [(str(p), load_calibration_image(p)) for p in args.images]
    result = calibrate([im for _, im in images], spec, names=[n for n, _ in images], progress=Progress("detecting"), detector=detector)
    failed = [c for c in result.quality["checks"] if not c["passed"]]
    if failed and not args.accept_poor:
        K = np.array(result.K)
        lines = "\n".join(f"  - {c['name']}: {c['message']}" for c in failed)
        msg = (f"the calibration is not trustworthy (fx {K[0, 0]:.1f} fy {K[1, 1]:.1f} px, RMS {result.rms:.3f} px from "
               f"{result.images_used} images); no camera written (--accept-poor writes it with these warnings):\n{lines}")
        if args.report:
            write_calibration_report(result, images, args.report)
            msg += f"\nreport: {args.report}"
        raise CalibrationError(msg)
    result.quality["accepted_poor"] = bool(failed)
    write_json(args.output, result.to_json())
    if args.report:
        write_calibration_report(result, images, args.report)
    K = np.array(result.K)
    print(f"RMS {result.rms:.3f} px (mean |dx| {result.mean_abs_dx:.3f}, |dy| {result.mean_abs_dy:.3f}) from {result.images_used} images; "
          f"fx {K[0, 0]:.2f} fy {K[1, 1]:.2f} cx {K[0, 2]:.2f} cy {K[1, 2]:.2f}")
    for r in result.images_rejected:
        print(f"  skipped {r['image']}: {r['reason']}")
    for c in failed:
        print(f"  warning ({c['name']}): {c['message']}")
    print(f"camera: {args.output}" + (f", report: {args.report}" if args.report else ""))
    return 0


MAX_TURNTABLE_RMS_PX = 2.0  # a good joint fit is 0.1-0.5 px; a wrong step or index gives tens


def cmd_calibrate_turntable(args):
    from ..calibration import CalibrationError, calibrate_turntable
    from ..calibration.turntable import rig_with_ring, save_rig, shared_axis

    spec = target_from_args(args)
    intrinsics, camera_data = load_camera_file(args.camera)
    quality = camera_data.get("quality") if isinstance(camera_data.get("quality"), dict) else {}
    if quality.get("passed") is False:
        failed = ", ".join(c.get("name", "?") for c in quality.get("checks", []) if isinstance(c, dict) and not c.get("passed"))
        print(f"warning: {args.camera} failed its quality gates ({failed}) and was written with --accept-poor: the rig inherits its errors")
    images = [load_calibration_image(p) for p in args.images]
    if args.indices:
        indices = [int(x) for x in args.indices.split(",")]
    else:
        indices = list(range(len(images)))
    if len(indices) != len(images):
        msg = f"--indices gives {len(indices)} turntable positions for {len(images)} images"
        raise InputError(msg)
    if not (np.isfinite(args.step_deg) and args.step_deg != 0 and abs(args.step_deg) <= 360):
        msg = f"--step-deg must be a non-zero angle within ±360°, got {args.step_deg}"
        raise InputError(msg)
    angles = [args.step_deg * i for i in indices]
    old = TurntableRig.load(args.output) if args.append and Path(args.output).exists() else None
    res = calibrate_turntable(images, angles, spec, intrinsics.K, intrinsics.distortion, names=[str(p) for p in args.images],
                              axis=shared_axis(old, args.ring))
    if not res["rms"] <= MAX_TURNTABLE_RMS_PX and not args.force:
        msg = (f"the turntable fit's RMS is {res['rms']:.3g} px, where a good fit is a few tenths: the step (--step-deg {args.step_deg:g}), "
               f"the --indices or the camera may be wrong; no rig written (--force writes it anyway)")
        raise CalibrationError(msg)
    rig = rig_with_ring(res, intrinsics, ring_name=args.ring, n_views=args.views, step_deg=args.step_deg, rig=old)
    save_rig(args.output, rig, res, args.ring)
    how = "the rig's axis kept" if res["axis_fixed"] else "axis fitted"
    print(f"turntable axis {np.round(res['axis_direction'], 5).tolist()} through {np.round(res['axis_point'], 3).tolist()} "
          f"(target frame at angle 0; {how}); joint fit RMS {res['rms']:.3f} px; rig: {args.output} ({args.views} views of ring {args.ring!r}, "
          f"{len(rig.rings)} ring(s) in all)")
    return 0


TARGET_HELP = ("chessboard (inner corners), circles or acircles (dots), net (wire crossings), box or netbox "
               "(chessboards or nets on the faces of a box, box:COLSxROWS:SIZE_MM[:FACES], 2 or 3 faces)")


def add_target_arguments(p):
    p.add_argument("--target", required=True, metavar="KIND:COLSxROWS:SIZE_MM", help=TARGET_HELP)
    p.add_argument("--dot-diameter", type=float, default=None, metavar="MM",
                   help="a circle grid's dot diameter: corrects the dots' centres for perspective and distortion")
    p.add_argument("--box-margin", type=float, default=None, metavar="MM",
                   help="a box: distance from the edges its faces share to the pattern (default one square or pitch)")


def register(sub):
    p = sub.add_parser("calibrate", help="intrinsic calibration from images of a heated target",
                       description="Zhang calibration from infrared images of a heated chessboard, circle grid, net or 3-D box "
                                   "(a planar target needs several images, a box one).")
    p.add_argument("images", nargs="+", metavar="IMAGE")
    add_target_arguments(p)
    p.add_argument("-o", "--output", default="camera.json")
    p.add_argument("--report", default=None, metavar="calib.png")
    p.add_argument("--marker", default=None, metavar="TARGET.png", help="a coded chessboard: the printable target image with its central marker")
    p.add_argument("--accept-poor", action="store_true",
                   help="write the camera even when a quality gate fails (too few images or corners, poor coverage, an implausible "
                        "focal length or principal point, a large uncertainty or RMS, an unstable result); the failures are recorded")
    p.set_defaults(func=cmd_calibrate)
    p = sub.add_parser("calibrate-turntable", help="the turntable axis and every view's pose",
                       description="Estimate the turntable axis from target images at known steps and write the rig (rings of views).")
    p.add_argument("images", nargs="+", metavar="IMAGE")
    p.add_argument("--camera", required=True, metavar="camera.json")
    add_target_arguments(p)
    p.add_argument("--step-deg", type=float, default=20.0)
    p.add_argument("--views", type=int, default=18)
    p.add_argument("--indices", default=None, help="turntable position of each image, in steps (default 0,1,2,...)")
    p.add_argument("--ring", default="ring0", help="ring name (several rings share one rig file with --append)")
    p.add_argument("--append", action="store_true", help="add or replace this ring in an existing rig file")
    p.add_argument("--force", action="store_true", help=f"write the rig even when the fit's RMS exceeds {MAX_TURNTABLE_RMS_PX:g} px")
    p.add_argument("-o", "--output", default="rig.json")
    p.set_defaults(func=cmd_calibrate_turntable)
