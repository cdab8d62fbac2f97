"""Calibration benchmark: detection and calibration accuracy on synthetic infrared targets
rendered from known cameras, against OpenCV's own detectors where OpenCV has one, and on
the real MRT coded board.

Cases (issue: infrared camera calibration): chessboard, circle grids and the net, 14
views 320x240 each (k1 = -0.18); harder frames (308x226, k1 = -0.25: blur, uneven
heating, noise); boards cut by the image's edge; a box from one image; turntables with
a tilted, offset axis (a net standing, a box of nets, a square net lying flat); and the
61 real infrared images. The baseline is OpenCV alone on the same images: the sector
detector with ``cornerSubPix`` for chessboards, ``findCirclesGrid``'s blob centres for
circle grids (OpenCV has no net or box detector). ``point_rms_px`` is the distance of the
detected points to the true projections; for dots that is the centroid of the dot's image,
which perspective moves off the image of its centre by up to a few tenths of a pixel (the
calibration with ``dot_diameter`` corrects it, OpenCV's does not). All numbers come from
this one run on this machine. Prints tables and writes benchmarks/results/calibration.json.

    python benchmarks/bench_calibration.py [--quick] [--no-real]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import sys
import time
from pathlib import Path

import cv2
import numpy as np

HERE = Path(__file__).resolve().parent
SHARED = HERE.parents[1] / "shared" / "data" / "calibration" / "mrt_coded_checkerboard_ir"
CZHA = HERE.parents[1] / "shared" / "data" / "calibration" / "czha626_thermal_chessboard" / "raw"

from thermocarve.calibration import CalibrationError, calibrate, calibrate_turntable, detect_target, parse_target, preprocess
from thermocarve.camera import Camera, Ring, TurntableRig, axis_angle_matrix, look_at
from thermocarve.simulation.target_renderer import render_target

CAM = Camera(K=np.array([[520.0, 0.0, 161.3], [0.0, 518.0, 118.2], [0.0, 0.0, 1.0]]), distortion=np.array([-0.18, 0.09, 0.0008, -0.0005, 0.0]), width=320, height=240)
HARD_CAM = Camera(K=np.array([[480.0, 0, 154.0], [0, 480.0, 113.0], [0, 0, 1]]), distortion=np.array([-0.25, 0.1, 0, 0, 0]), width=308, height=226)
BOX_CAM = Camera(K=np.array([[700.0, 0.0, 318.4], [0.0, 698.0, 242.1], [0.0, 0.0, 1.0]]), distortion=CAM.distortion, width=640, height=480)


def spec_of(text):
    spec = parse_target(text)
    if spec.kind in ("circles", "acircles"):
        spec = dataclasses.replace(spec, dot_diameter=0.6 * spec.size)  # the renderer's dots
    return spec


def views(spec, cam, n, *, seed, distance, partial=False, **frames):
    """``n`` rendered views of ``spec``, wholly in view (or, ``partial``, cut by the edge)."""
    rng = np.random.default_rng(seed)
    pts = spec.object_points()
    c = pts.mean(axis=0)
    out = []
    while len(out) < n:
        if partial:
            eye = c + np.array([rng.uniform(-200, 200), rng.uniform(-150, 150), -rng.uniform(250, 300)])
            aim = c + np.array([rng.uniform(-90, 90), rng.uniform(-60, 60), 0.0])
        else:
            eye = c + np.array([rng.uniform(-320, 320), rng.uniform(-260, 260), -rng.uniform(*distance)])
            aim = c + rng.normal(0, 10, 3)
        R, t = look_at(eye, aim, up=(0, -1, 0))
        uv = cam.with_pose(R, t).project(pts)
        inside = (uv[:, 0] > 5) & (uv[:, 0] < cam.width - 5) & (uv[:, 1] > 5) & (uv[:, 1] < cam.height - 5)
        if (partial and (inside.all() or inside.sum() < 16)) or (not partial and not inside.all()):
            continue
        out.append((render_target(cam, spec, board_to_camera=(R, t), seed=len(out), **frames), (R, t)))
    return out


def opencv_points(image, spec):
    """OpenCV alone: the sector detector and cornerSubPix, or findCirclesGrid's centres,
    on the same pre-processed frame (both polarities for dots)."""
    shape = (spec.cols, spec.rows)
    if spec.kind == "chessboard":
        img = preprocess(image)
        ok, corners = cv2.findChessboardCornersSB(img, shape, flags=cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if not ok:
            return None
        lin = preprocess(image, clahe=False, flatten_sigma=0)
        corners = cv2.cornerSubPix(lin, corners, (5, 5), (-1, -1), (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-4))
        return corners.reshape(-1, 2).astype(np.float64)
    flags = cv2.CALIB_CB_SYMMETRIC_GRID if spec.kind == "circles" else cv2.CALIB_CB_ASYMMETRIC_GRID
    for invert in (False, True):
        ok, centres = cv2.findCirclesGrid(preprocess(image, invert=invert), shape, flags=flags)
        if ok:
            return centres.reshape(-1, 2).astype(np.float64)
    return None


def point_rms(points, truth):
    """RMS distance to the true projections; a detector's numbering may differ from the
    truth's by the grid's own symmetry, so each point is compared with the nearest."""
    d = np.linalg.norm(points[:, None] - truth[None], axis=2).min(axis=1)
    return float(np.sqrt(np.mean(d**2)))


def k_error(K, cam):
    """The largest error of fx, fy, cx, cy, in % of the focal length."""
    K = np.asarray(K)
    f = np.array([cam.K[0, 0], cam.K[1, 1], cam.K[0, 0], cam.K[1, 1]])
    return float(np.max(np.abs(K[[0, 1, 0, 1], [0, 1, 2, 2]] - cam.K[[0, 1, 0, 1], [0, 1, 2, 2]]) / f) * 100)


def opencv_calibration(found, cam):
    obj = [spec_obj.astype(np.float32) for spec_obj, _ in found]
    img = [p.astype(np.float32) for _, p in found]
    rms, K, _, _, _ = cv2.calibrateCamera(obj, img, (cam.width, cam.height), None, None, flags=cv2.CALIB_FIX_K3)
    return rms, K


def planar_rows(n_views):
    rows = []
    for text in ("chessboard:9x6:25", "circles:7x5:30", "acircles:4x9:20", "net:9x7:25"):
        spec = spec_of(text)
        shots = views(spec, CAM, n_views, seed=1, distance=(330, 450))
        images = [im for im, _ in shots]
        truths = [CAM.with_pose(R, t).project(spec.object_points()) for _, (R, t) in shots]
        t0 = time.perf_counter()
        dets = [detect_target(im, spec) for im in images]
        t_ours = (time.perf_counter() - t0) / len(images)
        result = calibrate(images, spec)
        found = [(d, tr) for d, tr in zip(dets, truths) if d is not None]
        rows.append({"case": text, "method": "ThermoCarve", "views": len(images), "found": len(found),
                     "point_rms_px": float(np.sqrt(np.mean([point_rms(d.image_points, tr) ** 2 for d, tr in found]))),
                     "calib_rms_px": result.rms, "K_error_pct": k_error(result.K, CAM), "s_per_image": t_ours})
        if spec.kind == "net":
            continue  # OpenCV has no net detector
        t0 = time.perf_counter()
        base = [opencv_points(im, spec) for im in images]
        t_cv = (time.perf_counter() - t0) / len(images)
        ok = [(p, tr) for p, tr in zip(base, truths) if p is not None]
        row = {"case": text, "method": "OpenCV alone", "views": len(images), "found": len(ok), "s_per_image": t_cv}
        if len(ok) >= 3:
            rms, K = opencv_calibration([(spec.object_points(), p) for p, _ in ok], CAM)
            row.update(point_rms_px=float(np.sqrt(np.mean([point_rms(p, tr) ** 2 for p, tr in ok]))), calib_rms_px=float(rms), K_error_pct=k_error(K, CAM))
        rows.append(row)
    return rows


def harder_rows(n_views):
    rows = []
    conditions = {"blur 2 px": {"blur": 2.0}, "gradient 10 K": {"gradient": 10.0}, "noise 0.3 K": {"noise": 0.3},
                  "all three": {"blur": 2.0, "noise": 0.3, "gradient": 10.0}, "blur 2.5, 0.5 K, 15 K": {"blur": 2.5, "noise": 0.5, "gradient": 15.0}}
    for text in ("chessboard:9x6:25", "net:9x7:25"):
        spec = spec_of(text)
        for name, frames in conditions.items():
            shots = views(spec, HARD_CAM, n_views, seed=0, distance=(380, 520), **frames)
            rms = []
            for im, (R, t) in shots:
                d = detect_target(im, spec)
                if d is not None:
                    rms.append(point_rms(d.image_points, HARD_CAM.with_pose(R, t).project(spec.object_points())))
            rows.append({"case": text, "frames": name, "views": len(shots), "found": len(rms),
                         "point_rms_median_px": float(np.median(rms)) if rms else None, "point_rms_max_px": float(max(rms)) if rms else None})
    return rows


def partial_rows(n_views):
    rows = []
    for text, frames in (("chessboard:9x6:25", {}), ("net:9x7:25", {}), ("net:9x7:25", {"blur": 2.0, "noise": 0.3, "gradient": 10.0}),
                         ("circles:7x5:30", {}), ("acircles:4x9:20", {})):
        spec = spec_of(text)
        shots = views(spec, CAM, n_views, seed=4, distance=None, partial=True, **frames)
        images = [im for im, _ in shots]
        result = calibrate(images, spec)
        rows.append({"case": text, "frames": "blur 2 px, 0.3 K, 10 K" if frames else "standard", "views": len(images),
                     "used": result.images_used, "points": result.corners_used, "calib_rms_px": result.rms, "K_error_pct": k_error(result.K, CAM)})
    return rows


def box_rows():
    rows = []
    R, t = look_at(np.array([-250.0, -260.0, -270.0]), np.array([60.0, 60.0, 60.0]), up=(0, 0, 1))
    for text in ("box:7x5:20", "netbox:7x5:20"):
        spec = spec_of(text)
        image = render_target(BOX_CAM, spec, board_to_camera=(R, t), seed=1)
        t0 = time.perf_counter()
        result = calibrate([image], spec)
        rows.append({"case": text, "views": 1, "points": result.corners_used, "calib_rms_px": result.rms, "K_error_pct": k_error(result.K, BOX_CAM),
                     "s": time.perf_counter() - t0})
    return rows


def turntable_rows():
    s = np.sqrt(0.5)
    flat_R = np.column_stack([[1.0, 0.0, 0.0], [0.0, s, -s], [0.0, s, s]])
    box_R, box_t = look_at(np.array([-250.0, -260.0, -270.0]), np.array([60.0, 60.0, 60.0]), up=(0, 0, 1))
    cases = [
        ("net:9x7:25 standing", "net:9x7:25", CAM, (np.eye(3), np.array([-100.0, -75.0, 470.0])), np.array([15.0, 0.0, 520.0]),
         np.array([0.05, -1.0, 0.08]), [-30, -20, -10, 0, 10, 20, 30], 3),
        ("netbox:7x5:20 standing", "netbox:7x5:20", BOX_CAM, (box_R, box_t), None, np.array([0.05, -1.0, 0.08]), [-20, -10, 0, 10, 20], 2),
        ("net:7x7:25 lying flat", "net:7x7:25", CAM, (flat_R, None), None, np.array([0.03, -s, -s]), [0, 30, 60, 90, 120, 150], 2),
    ]
    rows = []
    for name, text, cam, (Rb, tb), c, a, angles, ss in cases:
        spec = spec_of(text)
        centre = spec.object_points().mean(axis=0)
        if tb is None:
            tb = np.array([0.0, 0.0, 520.0]) - Rb @ centre
        if c is None:
            c = Rb @ centre + tb + np.array([10.0, 0.0, 30.0])
        a = a / np.linalg.norm(a)
        images = []
        for ang in angles:
            Q = axis_angle_matrix(a, np.deg2rad(ang))
            images.append(render_target(cam, spec, board_to_camera=(Q @ Rb, Q @ (tb - c) + c), seed=ang + 100, supersample=ss))
        res = calibrate_turntable(images, angles, spec, cam.K, cam.distortion)
        Re0, te0 = np.array(res["R"]), np.array(res["t"])
        axis_err = float(np.degrees(np.arccos(min(1.0, abs(a @ (Re0 @ np.array(res["axis_direction"])))))))
        rig = TurntableRig(K=cam.K, distortion=cam.distortion, axis_point=res["axis_point"], axis_direction=res["axis_direction"],
                           rings=[Ring("h", Re0, te0, n_views=18, step_deg=20.0, start_deg=0.0)], width=cam.width, height=cam.height)
        distance = np.linalg.norm(Rb @ centre + tb)
        worst = 0.0
        for k in range(18):
            Q = axis_angle_matrix(a, np.deg2rad(20.0 * k))
            true_centre = Camera(K=cam.K, R=Q @ Rb, t=Q @ (tb - c) + c).center
            R_est, t_est = rig.view_pose("h", k)
            est = Camera(K=cam.K, R=R_est, t=t_est).center
            worst = max(worst, float(np.linalg.norm((Re0 @ est + te0) - (Rb @ true_centre + tb)) / distance * 100))
        rows.append({"case": name, "images": len(images), "used": len(res["images_used"]), "rms_px": res["rms"], "axis_error_deg": axis_err, "worst_centre_error_pct": worst})
    return rows


def real_rows():
    from thermocarve.calibration.coded import coded_target_from_image, detect_coded

    images = sorted((SHARED / "imageDataset").glob("*.png"))
    frames = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in images]
    target = coded_target_from_image(next(SHARED.glob("target_*.png")), 50.5)
    t0 = time.perf_counter()
    result = calibrate(frames, parse_target(f"chessboard:{target.cols}x{target.rows}:50.5"), names=[p.name for p in images], detector=lambda im: detect_coded(im, target))
    elapsed = time.perf_counter() - t0
    return [{"case": "MRT coded board, 61 real images", "found": 61 - sum(r["reason"] == "target not found" for r in result.images_rejected),
             "used": result.images_used, "points": result.corners_used, "rms_px": result.rms,
             "mean_abs_dx_px": result.mean_abs_dx, "mean_abs_dy_px": result.mean_abs_dy, "s_per_image": elapsed / len(frames)}]


def chessboard_real_rows():
    """The 47 real 640x480 drone frames of a sun-heated chessboard: detection time per
    frame (the sector detector and the model fits) and the calibration they give."""
    images = sorted(CZHA.glob("*.jpg"))
    frames = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in images]
    spec = parse_target("chessboard:6x5:100")
    t0 = time.perf_counter()
    found = sum(detect_target(im, spec) is not None for im in frames)
    t_detect = (time.perf_counter() - t0) / len(frames)
    result = calibrate(frames, spec, names=[p.name for p in images])
    return [{"case": f"czha626 chessboard, {len(frames)} real images", "found": found, "used": result.images_used, "points": result.corners_used,
             "rms_px": result.rms, "fx_px": float(np.asarray(result.K)[0][0]), "k1": float(result.distortion[0]), "s_per_image": t_detect}]


def handheld_rows(n_views):
    """Hand-held heated boards (simulation/handheld.py): a warm body behind, a hand on the
    board in two frames of three, vignetting, 1 K between the squares, 2.2 px blur; a
    calibration guide's tilts, and boards farther and tilted at random."""
    from thermocarve.simulation.handheld import handheld_poses, render_handheld

    cam = Camera(K=[[1090.0, 0, 322.0], [0, 1088.0, 236.0], [0, 0, 1]], distortion=[-0.12, 0.1, 0, 0, 0], width=640, height=480)
    rows = []
    for poses_kind in ("guide", "far"):
        for text, polarity in (("chessboard:9x6:30", "hot-light"), ("chessboard:9x6:30", "hot-dark"), ("chessboard:7x5:40", "hot-light"),
                               ("chessboard:7x5:40", "hot-dark")):
            spec = parse_target(text)
            poses = handheld_poses(cam, spec, n_views, seed=2) if poses_kind == "guide" else handheld_poses(cam, spec, n_views, seed=2, distance=(900, 1400), tilt_deg=45)
            images = []
            for i, pose in enumerate(poses):
                hand = [(-1.2 * spec.size, 0.5 * (spec.rows - 1) * spec.size), ((spec.cols - 0.2) * spec.size, -0.8 * spec.size), None][i % 3]
                images.append(render_handheld(cam, spec, pose, seed=i, polarity=polarity, hand=hand, contrast=1.0, blur=2.2, vignetting=6.0, noise=0.1))
            t0 = time.perf_counter()
            found = sum(detect_target(im, spec, partial=True) is not None for im in images)
            t_detect = (time.perf_counter() - t0) / len(images)
            try:
                result = calibrate(images, spec)
                failed = [c["name"] for c in result.quality["checks"] if not c["passed"]]
                row = {"case": f"{text} {polarity}", "poses": poses_kind, "views": len(images), "found": found, "used": result.images_used,
                       "calib_rms_px": result.rms, "K_error_pct": k_error(result.K, cam), "gates": "passed" if not failed else "failed: " + ",".join(failed)}
            except CalibrationError as exc:
                row = {"case": f"{text} {polarity}", "poses": poses_kind, "views": len(images), "found": found, "gates": f"refused: {exc}"}
            row["s_per_image"] = t_detect
            rows.append(row)
    return rows


def table(title, rows, columns):
    def cell(v):
        return f"{v:.3f}" if isinstance(v, float) else ("-" if v is None else str(v))

    cells = [[cell(r.get(c)) for c in columns] for r in rows]
    widths = [max([len(c)] + [len(row[k]) for row in cells]) for k, c in enumerate(columns)]
    print(f"\n{title}")
    print("  ".join(f"{c:<{w}}" if k == 0 else f"{c:>{w}}" for k, (c, w) in enumerate(zip(columns, widths))))
    for row in cells:
        print("  ".join(f"{v:<{w}}" if k == 0 else f"{v:>{w}}" for k, (v, w) in enumerate(zip(row, widths))))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer views (a smoke run, not the target case)")
    ap.add_argument("--no-real", action="store_true", help="leave out the real MRT images")
    ap.add_argument("--out", default=str(HERE / "results" / "calibration.json"))
    args = ap.parse_args(argv)
    n = 6 if args.quick else 14
    out = {"machine": {"platform": platform.platform(), "python": platform.python_version(), "numpy": np.__version__, "opencv": cv2.__version__},
           "quick": args.quick,
           "targets": {"K_error_pct": "<= 0.5", "calib_rms_px": "< 0.1 (planar), < 0.25 (box)", "axis_error_deg": "< 0.1", "worst_centre_error_pct": "< 0.2",
                       "real": "found >= 55 of 61, rms <= 0.25 px, mean |dx|, |dy| <= 0.15 px",
                       "handheld": "found >= 7 of 8, rms <= 0.25 px, K error <= 1 %", "s_per_image (640x480)": "<= 0.2"}}
    out["planar"] = planar_rows(n)
    table("Whole boards, 320x240 (k1 = -0.18), against OpenCV alone", out["planar"],
          ["case", "method", "views", "found", "point_rms_px", "calib_rms_px", "K_error_pct", "s_per_image"])
    out["harder"] = harder_rows(8 if args.quick else 15)
    table("Harder frames, 308x226 (k1 = -0.25)", out["harder"], ["case", "frames", "views", "found", "point_rms_median_px", "point_rms_max_px"])
    out["partial"] = partial_rows(8 if args.quick else 12)
    table("Boards cut by the image's edge", out["partial"], ["case", "frames", "views", "used", "points", "calib_rms_px", "K_error_pct"])
    out["handheld"] = handheld_rows(8)
    table("Hand-held boards, 640x480 (fx 1090 px), 8 frames each", out["handheld"],
          ["case", "poses", "views", "found", "used", "calib_rms_px", "K_error_pct", "gates", "s_per_image"])
    out["box"] = box_rows()
    table("A box from one image, 640x480", out["box"], ["case", "views", "points", "calib_rms_px", "K_error_pct", "s"])
    out["turntable"] = turntable_rows()
    table("Turntable, tilted and offset axis, 18 views from the fit", out["turntable"], ["case", "images", "used", "rms_px", "axis_error_deg", "worst_centre_error_pct"])
    if not args.no_real:
        if SHARED.exists():
            out["real"] = real_rows()
            table("Real infrared images (382x288)", out["real"], ["case", "found", "used", "points", "rms_px", "mean_abs_dx_px", "mean_abs_dy_px", "s_per_image"])
        else:
            print(f"\nreal images not found at {SHARED}: left out")
        if CZHA.exists():
            out["real_chessboard"] = chessboard_real_rows()
            table("Real infrared chessboard frames (640x480)", out["real_chessboard"], ["case", "found", "used", "points", "rms_px", "fx_px", "k1", "s_per_image"])
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1))
    print(f"\nwritten: {args.out}")


if __name__ == "__main__":
    sys.exit(main())
