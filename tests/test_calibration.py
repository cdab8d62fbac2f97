"""Calibration with synthetic heated targets rendered from known cameras."""
import dataclasses
import json
import subprocess
import sys

import cv2
import numpy as np
import pytest
from scipy.special import erf

from thermocarve.calibration import CalibrationError, calibrate, calibrate_turntable, detect_target, parse_target
from thermocarve.calibration.preprocess import wide_blur
from thermocarve.calibration.subpixel import fit_blurred_corner, fit_blurred_corners
from thermocarve.camera import Camera, Ring, TurntableRig, axis_angle_matrix, look_at
from thermocarve.simulation.target_renderer import render_target

K_TRUE = np.array([[520.0, 0.0, 161.3], [0.0, 518.0, 118.2], [0.0, 0.0, 1.0]])
D_TRUE = np.array([-0.18, 0.09, 0.0008, -0.0005, 0.0])
CAM = Camera(K=K_TRUE, distortion=D_TRUE, width=320, height=240)


def board_views(spec, n, seed=1):
    rng = np.random.default_rng(seed)
    pts = spec.object_points()
    c = pts.mean(axis=0)
    images, poses = [], []
    while len(images) < n:
        eye = c + np.array([rng.uniform(-320, 320), rng.uniform(-260, 260), -rng.uniform(330, 450)])
        R, t = look_at(eye, c + rng.normal(0, 10, 3), up=(0, -1, 0))
        uv = CAM.with_pose(R, t).project(pts)
        if not (np.all(uv >= 8) and np.all(uv[:, 0] < 312) and np.all(uv[:, 1] < 232)):
            continue  # keep boards fully in view
        images.append(render_target(CAM, spec, board_to_camera=(R, t), seed=len(images)))
        poses.append((R, t))
    return images, poses


@pytest.mark.parametrize("target", ["chessboard:9x6:25", "circles:7x5:30", "acircles:4x9:20", "net:9x7:25"])
def test_intrinsics_recovered(target):
    spec = parse_target(target)
    if spec.kind in ("circles", "acircles"):
        spec = dataclasses.replace(spec, dot_diameter=0.6 * spec.size)  # the renderer's dots
    images, _ = board_views(spec, 14)
    result = calibrate(images, spec)
    K = np.array(result.K)
    # focal lengths within 0.5 %; the principal point within 0.5 % of the focal length (its natural scale)
    assert abs(K[0, 0] - K_TRUE[0, 0]) <= 0.005 * K_TRUE[0, 0]
    assert abs(K[1, 1] - K_TRUE[1, 1]) <= 0.005 * K_TRUE[1, 1]
    assert abs(K[0, 2] - K_TRUE[0, 2]) <= 0.005 * K_TRUE[0, 0]
    assert abs(K[1, 2] - K_TRUE[1, 2]) <= 0.005 * K_TRUE[1, 1]
    k_std = np.array(result.K_std)
    assert np.all(np.abs(np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]]) - K_TRUE[[0, 1, 0, 1], [0, 1, 2, 2]]) <= 5 * k_std + 0.05)
    # distortion within its uncertainty (k3 held at 0)
    std = np.array(result.distortion_std)
    d = np.array(result.distortion)
    assert np.all(np.abs(d - D_TRUE) <= 4 * std + 1e-4), (d, std)
    assert result.rms < 0.1 and result.images_used >= 10
    assert result.mean_abs_dx < 0.08 and result.mean_abs_dy < 0.08


def test_side_by_side_detection_and_the_calibration_s_stop(monkeypatch):
    # the images detected on two threads and on one: the same corners, camera and gates to
    # the bit (OpenCV's detector draws from a generator each thread has); the
    # Levenberg-Marquardt stopped at 1e-9 (LM_CRITERIA) against OpenCV's own stop
    # (DBL_EPSILON, 30 steps): the same camera to 1e-9
    from thermocarve.calibration.quality import LM_CRITERIA

    spec = parse_target("chessboard:9x6:25")
    images, _ = board_views(spec, 10, seed=4)
    images.insert(3, np.full_like(images[0], images[0].min()))  # no board: rejected in its place
    monkeypatch.setenv("THERMOCARVE_THREADS", "2")
    seen = []
    two = calibrate(images, spec, progress=lambda i, n: seen.append(i))
    monkeypatch.setenv("THERMOCARVE_THREADS", "1")
    one = calibrate(images, spec)
    assert seen == list(range(1, 12)) and two.images_rejected == one.images_rejected == [{"image": "image-3", "reason": "target not found"}]
    assert [n for n, _ in two.detections] == [n for n, _ in one.detections]
    for (_, a), (_, b) in zip(two.detections, one.detections):
        assert np.array_equal(a.image_points, b.image_points)
    assert two.K == one.K and two.distortion == one.distortion and two.quality == one.quality
    obj = [d.object_points.astype(np.float32) for _, d in one.detections]
    img = [d.image_points.astype(np.float32) for _, d in one.detections]
    ours = cv2.calibrateCamera(obj, img, (320, 240), None, None, flags=cv2.CALIB_FIX_K3, criteria=LM_CRITERIA)
    opencv = cv2.calibrateCamera(obj, img, (320, 240), None, None, flags=cv2.CALIB_FIX_K3)
    np.testing.assert_allclose(ours[1], opencv[1], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ours[2], opencv[2], rtol=1e-9, atol=1e-9)
    assert ours[0] == pytest.approx(opencv[0], rel=1e-9)


def test_dot_centroids_follow_the_projected_circles():
    """A circle's image is not centred on the image of its centre: the measured dot centres
    agree with the centroids of the projected circles (computed from the true camera), and
    are off the projected centres by more."""
    from thermocarve.calibration.subpixel import circle_centroid_bias as _circle_bias

    spec = dataclasses.replace(parse_target("circles:7x5:30"), dot_diameter=18.0)
    images, poses = board_views(spec, 4, seed=7)
    for image, (R, t) in zip(images, poses):
        det = detect_target(image, spec)
        err = det.image_points - CAM.with_pose(R, t).project(det.object_points)
        bias = _circle_bias(det.object_points, cv2.Rodrigues(R)[0], t, K_TRUE, D_TRUE, 9.0)
        rms = np.sqrt(np.mean(np.sum(err**2, axis=1)))
        rms_corrected = np.sqrt(np.mean(np.sum((err - bias) ** 2, axis=1)))
        assert rms_corrected < 0.04 and rms_corrected < 0.6 * rms


def test_rms_matches_injected_corner_noise():
    """Gaussian noise of a known size added to accurately measured corners: the reported RMS
    is what that noise leaves after the fit, sigma * sqrt(2 (1 - p / 2N)) for N corners
    and p fitted parameters."""
    spec = parse_target("net:9x7:25")
    images, _ = board_views(spec, 10, seed=11)
    dets = [detect_target(im, spec) for im in images]
    sigma = 0.3
    rng = np.random.default_rng(0)
    noisy = [dataclasses.replace(d, image_points=d.image_points + rng.normal(0.0, sigma, d.image_points.shape)) for d in dets]
    it = iter(noisy)
    result = calibrate(images, spec, detector=lambda im: next(it), reject_corners=False, reject_factor=1e9)
    n = result.corners_used
    p = 8 + 6 * result.images_used  # fx fy cx cy k1 k2 p1 p2, and a pose per image
    expected = sigma * np.sqrt(2.0 * (1.0 - p / (2.0 * n)))
    assert abs(result.rms - expected) < 0.05 * expected, (result.rms, expected)


HARD = {"blur": 2.0, "noise": 0.3, "gradient": 10.0}


@pytest.mark.parametrize(("target", "frames"), [("chessboard:9x6:25", {}), ("net:9x7:25", {}), ("net:9x7:25", HARD), ("circles:7x5:30", {}), ("acircles:4x9:20", {})],
                         ids=["chessboard", "net", "net-blurred-noisy-uneven", "circles", "acircles"])
def test_partial_boards_calibrate(target, frames):
    """Boards partly out of view: the points in view (a chessboard's grid of at least
    3x3 corners, a net's crossings around at least 2x2 cells, at least 9 dots) still
    calibrate the camera; a net also from close, blurred (2 px), noisy (0.3 K) and
    unevenly heated (10 K) frames."""
    spec = parse_target(target)
    dots = spec.kind in ("circles", "acircles")
    if dots:
        spec = dataclasses.replace(spec, dot_diameter=0.6 * spec.size)  # the renderer's dots
    pts = spec.object_points()
    c = pts.mean(axis=0)
    rng = np.random.default_rng(4)
    images, poses, n_inside = [], [], []
    while len(images) < 12:
        eye = c + np.array([rng.uniform(-200, 200), rng.uniform(-150, 150), -rng.uniform(250, 300)])
        R, t = look_at(eye, c + np.array([rng.uniform(-90, 90), rng.uniform(-60, 60), 0.0]), up=(0, -1, 0))
        uv = CAM.with_pose(R, t).project(pts)
        inside = (uv[:, 0] > 3) & (uv[:, 0] < 317) & (uv[:, 1] > 3) & (uv[:, 1] < 237)
        if inside.all() or inside.sum() < 16:
            continue  # only boards cut by the image's edge
        images.append(render_target(CAM, spec, board_to_camera=(R, t), seed=len(images), **frames))
        poses.append((R, t))
        n_inside.append(int(inside.sum()))
    assert all(detect_target(im, spec) is None for im in images[:3])  # the whole board is not there
    for image, (R, t), n in list(zip(images, poses, n_inside))[:4]:
        det = detect_target(image, spec, partial=True)
        assert det is not None and 9 <= len(det.image_points) <= n
        # each point on a true corner, crossing or dot (a dot's centroid is up to about
        # 0.25 px off its centre's image, which the calibration corrects; the numbering is
        # the part's own)
        truth = CAM.with_pose(R, t).project(pts)
        assert np.linalg.norm(det.image_points[:, None] - truth[None], axis=2).min(axis=1).max() < (0.4 if frames or dots else 0.3)
    result = calibrate(images, spec)
    K = np.array(result.K)
    assert result.images_used >= 9
    assert np.all(np.abs(np.diag(K)[:2] - np.diag(K_TRUE)[:2]) <= 0.005 * np.diag(K_TRUE)[:2])
    assert np.all(np.abs(K[:2, 2] - K_TRUE[:2, 2]) <= 0.005 * np.diag(K_TRUE)[:2])
    assert result.rms < (0.15 if frames else 0.1)


def test_corners_carry_board_coordinates_and_one_labelling():
    spec = parse_target("chessboard:9x6:25")
    images, poses = board_views(spec, 6, seed=3)
    for image, (R, t) in zip(images, poses):
        det = detect_target(image, spec)
        truth = CAM.with_pose(R, t).project(det.object_points)
        assert np.abs(det.image_points - truth).max() < 0.6  # the same corner, not its mirror


@pytest.mark.parametrize("polarity", [{"hot": 38.0, "cold": 30.0}, {"hot": 26.0, "cold": 30.0}], ids=["heated-net", "cooled-net"])
def test_net_crossings_either_polarity(polarity):
    """The thesis' net: thin wires whose crossings are the points, bright when heated, dark
    when cooled; crossings against their true projections."""
    spec = parse_target("net:9x7:25")
    c = spec.object_points().mean(axis=0)
    R, t = look_at(c + np.array([120.0, 80.0, -420.0]), c, up=(0, -1, 0))
    image = render_target(CAM, spec, board_to_camera=(R, t), seed=3, gradient=8.0, **polarity)
    det = detect_target(image, spec)
    assert det is not None and len(det.image_points) == 63
    assert det.inverted == (polarity["hot"] < polarity["cold"])
    err = det.image_points - CAM.with_pose(R, t).project(det.object_points)
    assert np.sqrt(np.mean(np.sum(err**2, axis=1))) < 0.15 and np.abs(err).max() < 0.4


@pytest.mark.parametrize("target", ["net:9x7:25", "circles:7x5:30", "chessboard:8x6:25"])
def test_numbered_as_seen_from_the_front(target):
    """A board turned in its own plane, all the way round: its points are numbered from
    one corner or another (the grid's own symmetry), never as in a mirror, which would
    put the board's back towards the camera (OpenCV's grid search on its own numbers
    half of these nets and circle grids as in a mirror)."""
    spec = parse_target(target)
    obj = spec.object_points()
    idx = np.arange(spec.rows * spec.cols).reshape(spec.rows, spec.cols)
    turns = {"none": idx.ravel(), "half turn": idx[::-1, ::-1].ravel()}
    mirrors = {"mirror in x": idx[:, ::-1].ravel(), "mirror in y": idx[::-1].ravel()}
    seen = []
    for k, roll in enumerate(range(0, 360, 30)):
        R = axis_angle_matrix([1.0, 0.3, 0.0], np.deg2rad(25)) @ axis_angle_matrix([0.0, 0.0, 1.0], np.deg2rad(roll))
        t = np.array([0.0, 0.0, 650.0]) - R @ obj.mean(axis=0)
        truth = CAM.with_pose(R, t).project(obj)
        det = detect_target(render_target(CAM, spec, board_to_camera=(R, t), seed=k), spec)
        assert det is not None, roll
        grid = np.round(det.object_points[:, :2] / spec.size).astype(int)
        label = grid[:, 1] * spec.cols + grid[:, 0]
        err = {name: np.abs(det.image_points - truth[perm[label]]).max() for name, perm in {**turns, **mirrors}.items()}
        best = min(err, key=err.get)
        assert best in turns and err[best] < 0.6, (roll, best, err[best])
        seen.append(best)
    assert set(seen) == set(turns)  # the turns do occur: the test sees both numberings


def test_crossings_that_do_not_fit_their_neighbours():
    """The net's consistency check on projected grids (a tilted board, strong barrel
    distortion, 0.1 px noise): a crossing moved by 1.5 px is dropped and no other; a grid
    whose every other row is a third of a pitch off (wires taken for their neighbours)
    is refused."""
    from thermocarve.calibration.lattice import consistent_crossings

    spec = parse_target("net:9x7:25")
    cam = Camera(K=np.array([[374.0, 0, 191.0], [0, 374.0, 144.0], [0, 0, 1]]), distortion=np.array([-0.42, 0.2, 0, 0, 0]), width=382, height=288)
    c = spec.object_points().mean(axis=0)
    R, t = look_at(c + np.array([150.0, -90.0, -330.0]), c, up=(0, -1, 0))
    rng = np.random.default_rng(4)
    pts = cam.with_pose(R, t).project(spec.object_points()) + rng.normal(0, 0.1, (63, 2))
    ok = np.ones(63, bool)
    assert consistent_crossings(pts, ok, 9, 7).all()
    moved = pts.copy()
    moved[30] += [1.2, -0.9]
    kept = consistent_crossings(moved, ok, 9, 7)
    assert not kept[30] and kept.sum() == 62
    slipped = pts.reshape(7, 9, 2).copy()
    pitch = slipped[:, 1:] - slipped[:, :-1]
    slipped[1::2, :-1] += pitch[1::2] / 3
    assert consistent_crossings(slipped.reshape(-1, 2), ok, 9, 7) is None


BOX_CAM = Camera(K=np.array([[700.0, 0.0, 318.4], [0.0, 698.0, 242.1], [0.0, 0.0, 1.0]]), distortion=D_TRUE, width=640, height=480)


def box_pose():
    """The box's corner towards the camera, each face about 55 degrees from the line of sight."""
    return look_at(np.array([-250.0, -260.0, -270.0]), np.array([60.0, 60.0, 60.0]), up=(0, 0, 1))


@pytest.mark.parametrize("target", ["box:7x5:20", "netbox:7x5:20"])
def test_box_calibrates_from_one_image(target):
    """A 3-D target (chessboards or nets on three faces of a box): one image gives K."""
    spec = parse_target(target)
    image = render_target(BOX_CAM, spec, board_to_camera=box_pose(), seed=1)
    det = detect_target(image, spec)
    assert det is not None and sorted(det.extra["faces"]) == [0, 1, 2]
    # the faces are told apart from the geometry alone: the box's three-fold symmetry about its
    # diagonal leaves three equivalent numberings, and the detection is one of them
    R, t = box_pose()
    errs = [det.image_points - BOX_CAM.with_pose(R, t).project(np.roll(det.object_points, k, axis=1)) for k in range(3)]
    assert min(np.sqrt(np.mean(np.sum(e**2, axis=1))) for e in errs) < 0.3
    result = calibrate([image], spec)
    K, K_true = np.array(result.K), BOX_CAM.K
    assert result.images_used == 1
    assert np.all(np.abs(np.diag(K)[:2] - np.diag(K_true)[:2]) <= 0.005 * np.diag(K_true)[:2])
    assert np.all(np.abs(K[:2, 2] - K_true[:2, 2]) <= 0.005 * np.diag(K_true)[:2])
    std = np.array(result.distortion_std)
    assert np.all(np.abs(np.array(result.distortion) - D_TRUE) <= 4 * std + 1e-4)
    assert result.rms < 0.25


def flat_pose(spec):
    """A board lying on the turntable, face up, seen from 45 degrees above: the turntable
    turns it in its own plane."""
    s = np.sqrt(0.5)
    R = np.column_stack([[1.0, 0.0, 0.0], [0.0, s, -s], [0.0, s, s]])
    return R, np.array([0.0, 0.0, 520.0]) - R @ spec.object_points().mean(axis=0)


UPRIGHT = np.array([0.05, -1.0, 0.08])  # the axis, tilted from the camera's vertical
FLAT = np.array([0.03, -np.sqrt(0.5), -np.sqrt(0.5)])  # the axis of a camera looking down at 45 degrees
TURNTABLE_CASES = {
    # target, camera, board pose in the first camera, axis point (camera frame; None: near the
    # target's centre), axis direction, turntable angles, supersampling
    "chessboard": ("chessboard:9x6:25", CAM, (np.eye(3), np.array([-100.0, -60.0, 470.0])), np.array([15.0, 0.0, 520.0]), UPRIGHT, [-30, -20, -10, 0, 10, 20, 30], 3),
    "net": ("net:9x7:25", CAM, (np.eye(3), np.array([-100.0, -75.0, 470.0])), np.array([15.0, 0.0, 520.0]), UPRIGHT, [-30, -20, -10, 0, 10, 20, 30], 3),
    "box": ("box:7x5:20", BOX_CAM, box_pose(), None, UPRIGHT, [-20, -10, 0, 10, 20], 2),
    "netbox": ("netbox:7x5:20", BOX_CAM, box_pose(), None, UPRIGHT, [-20, -10, 0, 10, 20], 2),
    # flat on the turntable, turned by up to 150 degrees: the detectors number a square grid
    # from any corner, and the turntable must keep one numbering
    **{f"flat-{kind}": (t, CAM, flat_pose(parse_target(t)), None, FLAT, [0, 30, 60, 90, 120, 150], 2)
       for kind, t in (("net", "net:9x7:25"), ("square-net", "net:7x7:25"), ("square-chessboard", "chessboard:8x8:20"), ("square-circles", "circles:6x6:30"))},
}


@pytest.mark.parametrize("target", ["chessboard:9x6:25", "net:9x7:25"])
@pytest.mark.parametrize("condition", [{"blur": 2.0}, {"gradient": 10.0}, {"noise": 0.3}], ids=["blur-2px", "gradient-10K", "noise-0.3K"])
def test_points_under_blur_uneven_heating_and_noise(target, condition):
    """Harder infrared frames than the calibration tests' (a smaller camera, stronger lens
    distortion): points still found in most views, within 0.15 px RMS of the truth."""
    cam = Camera(K=np.array([[480.0, 0, 154.0], [0, 480.0, 113.0], [0, 0, 1]]), distortion=np.array([-0.25, 0.1, 0, 0, 0]), width=308, height=226)
    spec = parse_target(target)
    c = spec.object_points().mean(axis=0)
    rng = np.random.default_rng(0)
    rms = []
    views = 0
    while views < 8:
        eye = c + np.array([rng.uniform(-300, 300), rng.uniform(-250, 250), -rng.uniform(380, 520)])
        R, t = look_at(eye, c + rng.normal(0, 10, 3), up=(0, -1, 0))
        uv = cam.with_pose(R, t).project(spec.object_points())
        if not (np.all(uv >= 5) and np.all(uv[:, 0] < 303) and np.all(uv[:, 1] < 221)):
            continue
        views += 1
        det = detect_target(render_target(cam, spec, board_to_camera=(R, t), seed=views, **condition), spec)
        if det is not None:
            err = det.image_points - cam.with_pose(R, t).project(det.object_points)
            rms.append(np.sqrt(np.mean(np.sum(err**2, axis=1))))
    assert len(rms) >= 7 and max(rms) < 0.15 + 0.1 * ("noise" in condition), rms


@pytest.mark.parametrize("case", list(TURNTABLE_CASES))
def test_turntable_axis_and_every_view(case):
    """A tilted, offset axis; the rig's poses of all 18 views (most never photographed)
    against the truth, compared in the frame of the camera at turntable angle 0 (a
    symmetric target may be numbered from another corner, which moves the rig's world
    frame but not the cameras)."""
    target, cam, (Rb, tb), c, a, angles, ss = TURNTABLE_CASES[case]
    spec = parse_target(target)
    a = a / np.linalg.norm(a)
    centre = spec.object_points().mean(axis=0)
    if c is None:
        c = Rb @ centre + tb + np.array([10.0, 0.0, 30.0])
    images, truth_poses = [], []
    for ang in angles:
        Q = axis_angle_matrix(a, np.deg2rad(ang))
        R, t = Q @ Rb, Q @ (tb - c) + c
        images.append(render_target(cam, spec, board_to_camera=(R, t), seed=ang + 100, supersample=ss))
        truth_poses.append((R, t))
    res = calibrate_turntable(images, angles, spec, cam.K, cam.distortion)
    assert len(res["images_used"]) >= 3
    R0, t0 = Rb, tb  # the camera's pose with the turntable at angle 0
    Re0, te0 = np.array(res["R"]), np.array(res["t"])
    assert np.degrees(np.arccos(min(1.0, abs(a @ (Re0 @ np.array(res["axis_direction"])))))) < 0.1
    rig = TurntableRig(K=cam.K, distortion=cam.distortion, axis_point=res["axis_point"], axis_direction=res["axis_direction"],
                       rings=[Ring("h", Re0, te0, n_views=18, step_deg=20.0, start_deg=0.0)], width=cam.width, height=cam.height)
    # every view of the ring, including the ones never photographed: camera centre within 0.2 % of the distance
    distance = np.linalg.norm(R0 @ centre + t0)
    for k in range(18):
        Q = axis_angle_matrix(a, np.deg2rad(20.0 * k))
        true_centre = Camera(K=cam.K, R=Q @ R0, t=Q @ (t0 - c) + c).center  # the target turned by k steps
        R_est, t_est = rig.view_pose("h", k)
        est_centre = Camera(K=cam.K, R=R_est, t=t_est).center
        assert np.linalg.norm((Re0 @ est_centre + te0) - (R0 @ true_centre + t0)) < 0.002 * distance, k


def test_two_rings_share_one_axis(tmp_path):
    """A horizontal ring and an inclined one (a robot arm), each with its own target
    images at different turntable positions, one intrinsic calibration: `calibrate-turntable
    --append` adds the second ring to the rig on the first ring's axis; every view of both
    rings against the truth."""
    spec = parse_target("chessboard:9x6:25")
    centre = spec.object_points().mean(axis=0)
    axis = np.array([0.03, -1.0, 0.05])
    truth = TurntableRig(K=K_TRUE, distortion=D_TRUE, width=320, height=240, axis_point=np.array([110.0, 0.0, 40.0]), axis_direction=axis,
                         rings=[Ring("h", *look_at(centre + np.array([0.0, 0.0, -470.0]), centre, up=(0, -1, 0)), n_views=36, step_deg=10.0),
                                Ring("incl", *look_at(centre + 470.0 * np.array([0.0, -np.sin(np.radians(30)), -np.cos(np.radians(30))]), centre, up=(0, -1, 0)),
                                     n_views=36, step_deg=10.0)])
    camera = {"K": K_TRUE.tolist(), "distortion": D_TRUE.tolist(), "image_size": [320, 240]}
    (tmp_path / "camera.json").write_text(json.dumps(camera))
    rig_json = tmp_path / "rig.json"
    for ring, indices in (("h", [0, 1, 2, 3]), ("incl", [33, 34, 35, 1])):
        paths = []
        for k in indices:
            p = tmp_path / f"{ring}{k:02d}.png"
            cv2.imwrite(str(p), render_target(CAM, spec, board_to_camera=truth.view_pose(ring, k), seed=k))
            paths.append(str(p))
        cmd = [sys.executable, "-m", "thermocarve", "calibrate-turntable", *paths, "--camera", str(tmp_path / "camera.json"), "--target", "chessboard:9x6:25",
               "--step-deg", "10", "--views", "36", "--indices", ",".join(map(str, indices)), "--ring", ring, "--append", "-o", str(rig_json)]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        assert proc.returncode == 0, proc.stderr
    rig = TurntableRig.load(rig_json)
    assert [r.name for r in rig.rings] == ["h", "incl"]
    assert json.loads(rig_json.read_text())["turntable_fit"]["incl"]["axis_fixed"] is True
    assert np.degrees(np.arccos(min(1.0, abs(rig.axis_direction @ truth.axis_direction)))) < 0.1
    for ring in ("h", "incl"):
        for k in range(36):
            est = Camera(K=K_TRUE, R=rig.view_pose(ring, k)[0], t=rig.view_pose(ring, k)[1]).center
            true = Camera(K=K_TRUE, R=truth.view_pose(ring, k)[0], t=truth.view_pose(ring, k)[1]).center
            assert np.linalg.norm(est - true) < 0.002 * np.linalg.norm(true - centre), (ring, k)


@pytest.fixture(scope="module")
def four_views():
    return board_views(parse_target("chessboard:9x6:25"), 4)[0]


BLANK = np.full((240, 320), 1000, np.uint16)
CHESS = "chessboard:9x6:25"

# (what is wrong, the call, the error it must give)
BAD_INPUT = [
    ("no target in any image", lambda im: calibrate([BLANK] * 4, parse_target(CHESS)), "not found in any of the 4 images"),
    ("target in too few images", lambda im: calibrate(im[:2] + [BLANK, BLANK], parse_target(CHESS)), "found in only 2 images"),
    ("too few images", lambda im: calibrate(im[:2], parse_target(CHESS)), "at least 3 images of a planar target"),
    ("images of different sizes", lambda im: calibrate(im[:3] + [np.zeros((100, 100), np.uint16)], parse_target(CHESS)), "differ in size"),
    ("no box image", lambda im: calibrate([], parse_target("box:9x6:25")), "at least 1 images of the box"),
    ("one plane for a box", lambda im: calibrate(im[:1], parse_target("box:9x6:25")), "not found in any"),
    ("spec without fields", lambda im: parse_target("chessboard"), "does not parse"),
    ("spec with a bad size", lambda im: parse_target("chessboard:9-6:25"), "does not parse"),
    ("unknown kind", lambda im: parse_target("squares:9x6:25"), "not supported"),
    ("one row of corners", lambda im: parse_target("chessboard:1x6:25"), "at least 2x2"),
    ("zero size", lambda im: parse_target("chessboard:9x6:0"), "positive size"),
    ("faces for a planar target", lambda im: parse_target("net:9x7:25:3"), "only a box"),
    ("four faces of a box", lambda im: parse_target("box:7x5:20:4"), "2 or 3 faces"),
    ("angles and images differ", lambda im: calibrate_turntable(im[:3], [0, 20], parse_target(CHESS), K_TRUE, D_TRUE), "3 images but 2"),
    ("turntable target in one image", lambda im: calibrate_turntable([im[0], BLANK], [0, 20], parse_target(CHESS), K_TRUE, D_TRUE), "at least 2 image"),
]


@pytest.mark.parametrize("case", BAD_INPUT, ids=[c[0] for c in BAD_INPUT])
def test_bad_input(case, four_views):
    _, call, message = case
    with pytest.raises(CalibrationError, match=message):
        call(four_views)


def test_image_without_target_is_reported_and_skipped(four_views):
    result = calibrate(list(four_views) + [BLANK], parse_target(CHESS), names=["a", "b", "c", "d", "empty"])
    assert {"image": "empty", "reason": "target not found"} in result.images_rejected
    assert result.images_used == 4


@pytest.mark.parametrize(("args", "message"), [
    (["--target", "nonsense"], "does not parse"),
    (["--target", "chessboard:9x6:25", "--dot-diameter", "5"], "goes with a circle grid"),
    (["--target", "circles:7x5:30", "--dot-diameter", "-1"], "must be positive"),
    (["--target", "net:9x7:25", "--box-margin", "3"], "goes with a box"),
    (["--target", "chessboard:9x6:25", "--marker", "missing.png"], "missing.png"),
])
def test_cli_bad_input(tmp_path, args, message):
    img = tmp_path / "a.png"
    cv2.imwrite(str(img), BLANK)
    proc = subprocess.run([sys.executable, "-m", "thermocarve", "calibrate", str(img), str(tmp_path / "absent.png"), *args], capture_output=True, text=True,
                          check=False, cwd=tmp_path)
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr


def test_cli_missing_image(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "thermocarve", "calibrate", str(tmp_path / "absent.png"), "--target", CHESS], capture_output=True, text=True,
                          check=False)
    assert proc.returncode == 2 and "absent.png: no such file" in proc.stderr, proc.stderr


def test_cli_calibrate_and_turntable(tmp_path):
    spec = parse_target("chessboard:9x6:25")
    images, _ = board_views(spec, 10, seed=5)
    paths = []
    for i, im in enumerate(images):
        p = tmp_path / f"cal{i:02d}.png"
        cv2.imwrite(str(p), im)  # 16-bit PNG counts
        paths.append(str(p))
    cam_json, report = tmp_path / "camera.json", tmp_path / "calib.png"
    proc = subprocess.run([sys.executable, "-m", "thermocarve", "calibrate", *paths, "--target", "chessboard:9x6:25", "-o", str(cam_json), "--report", str(report)],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(cam_json.read_text())
    for key in ("K", "distortion", "rms", "mean_abs_dx", "mean_abs_dy", "image_size", "images_used", "images_rejected", "per_image"):
        assert key in data
    assert "RMS" in proc.stdout
    img = cv2.imread(str(report))
    assert img is not None and np.ptp(img) > 100
    # turntable
    a = np.array([0.0, -1.0, 0.0])
    c = np.array([0.0, 0.0, 520.0])
    tt = []
    for k in range(4):
        Q = axis_angle_matrix(a, np.deg2rad(20.0 * k))
        R, t = Q @ np.eye(3), Q @ (np.array([-100.0, -60.0, 470.0]) - c) + c
        p = tmp_path / f"tt{k}.png"
        cv2.imwrite(str(p), render_target(CAM, spec, board_to_camera=(R, t), seed=50 + k))
        tt.append(str(p))
    rig_json = tmp_path / "rig.json"
    proc = subprocess.run([sys.executable, "-m", "thermocarve", "calibrate-turntable", *tt, "--camera", str(cam_json), "--target", "chessboard:9x6:25",
                           "--step-deg", "20", "--views", "18", "-o", str(rig_json)], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    rig = TurntableRig.load(rig_json)
    assert len(rig.cameras()) == 18
    # the axis the images were rendered about: direction a, through c - t0 in the target's
    # frame at angle 0 (the rig's world), (100, 0, 50) mm nearest its origin
    direction = np.asarray(rig.axis_direction)
    assert np.degrees(np.arccos(min(1.0, abs(direction @ a)))) < 0.1
    assert np.linalg.norm(np.asarray(rig.axis_point) - [100.0, 0.0, 50.0]) < 0.5
    assert np.allclose(rig.rings[0].t, [-100.0, -60.0, 470.0], atol=1.0)
    # a wrong step (twice the true one) fits badly: refused, no rig written, unless forced
    wrong = tmp_path / "wrong.json"
    args = [sys.executable, "-m", "thermocarve", "calibrate-turntable", *tt, "--camera", str(cam_json), "--target", "chessboard:9x6:25",
            "--step-deg", "40", "--views", "9", "-o", str(wrong)]
    proc = subprocess.run(args, capture_output=True, text=True, check=False)
    assert proc.returncode == 2 and "RMS" in proc.stderr and "--force" in proc.stderr and not wrong.exists()
    assert subprocess.run([*args, "--force"], capture_output=True, text=True, check=False).returncode == 0 and wrong.exists()
    proc = subprocess.run([*args[:-4], "--step-deg", "0", "-o", str(wrong)], capture_output=True, text=True, check=False)
    assert proc.returncode == 2 and "non-zero" in proc.stderr


@pytest.mark.parametrize("fmt", ["pgm8", "tiff-float"])
def test_cli_reads_frame_formats(tmp_path, fmt):
    """8-bit PGM frames and float TIFF temperatures calibrate like the 16-bit counts."""
    spec = parse_target("chessboard:9x6:25")
    paths = []
    for i, counts in enumerate(board_views(spec, 8, seed=5)[0]):
        celsius = counts.astype(np.float32) * 0.04 - 273.15
        if fmt == "pgm8":
            p = tmp_path / f"f{i}.pgm"
            lo, hi = np.percentile(celsius, [0.5, 99.5])
            cv2.imwrite(str(p), np.clip((celsius - lo) / (hi - lo) * 255, 0, 255).astype(np.uint8))
        else:
            p = tmp_path / f"f{i}.tiff"
            cv2.imwrite(str(p), celsius)
        paths.append(str(p))
    out = tmp_path / "camera.json"
    proc = subprocess.run([sys.executable, "-m", "thermocarve", "calibrate", *paths, "--target", "chessboard:9x6:25", "-o", str(out)],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    K = np.array(json.loads(out.read_text())["K"])
    assert np.all(np.abs(np.diag(K)[:2] - np.diag(K_TRUE)[:2]) <= 0.005 * np.diag(K_TRUE)[:2])


def test_real_coded_infrared_board():
    """61 real infrared images of the MRT coded board (OpenCV's detectors alone find
    nothing): better than the thesis' own [0.177 0.175] px."""
    from thermocarve.calibration.coded import coded_target_from_image, detect_coded

    from .conftest import shared_data

    folder = shared_data("calibration", "mrt_coded_checkerboard_ir")
    target = coded_target_from_image(folder / "target_60x45cm_11x9Features_AruCo3x3_4Overlap.png", 50.5)
    assert (target.cols, target.rows) == (11, 9)
    assert np.allclose(target.marker_corners[2] - target.marker_corners[0], [161.6, 161.6], atol=0.5)  # the 161.5 mm marker
    files = sorted((folder / "imageDataset").glob("*.png"))
    assert len(files) == 61
    images = [cv2.imread(str(f), cv2.IMREAD_GRAYSCALE) for f in files]
    spec = parse_target("chessboard:11x9:50.5")
    result = calibrate(images, spec, names=[f.name for f in files], detector=lambda im: detect_coded(im, target))
    # measured: the board is found in 60 of the 61 images (10-57-35 is out of focus) and
    # all 60 are kept, RMS 0.153 px, with numpy 2 / scipy 1.17 and with ParaView's numpy
    # 1.24 / scipy 1.10 alike (the corner fits are MINPACK's with its own scaling in both;
    # scipy 1.10's least_squares scaled by 1 and kept 56 there)
    found = 61 - sum(1 for r in result.images_rejected if r["reason"] == "target not found")
    assert found == 60
    assert result.images_used >= 59
    assert all(r["reason"] == "target not found" or r["reason"].startswith("reprojection RMS") for r in result.images_rejected)
    assert result.rms <= 0.16
    assert result.mean_abs_dx <= 0.09 and result.mean_abs_dy <= 0.09
    # nearly every corner of every image kept (11 x 9 = 99 less those under the marker)
    assert result.corners_used >= 3000 and result.corners_rejected <= 60


def test_the_coded_board_s_saddles_are_the_quadratics_saddles():
    # a field that is a quadratic saddle about a known point: each window's fit is exact,
    # so its saddle is that point, from starts up to 2 px off; blurred checker corners:
    # the saddles of all windows at once equal one corner at a time by numpy's lstsq
    # (tests/reference.py), misses included (a bowl, a window off the image)
    from thermocarve.calibration.coded import _saddles

    from .reference import saddle_point

    rng = np.random.default_rng(11)
    yy, xx = np.mgrid[0:120, 0:160].astype(float)
    x0, y0, t = 71.37, 52.81, 0.4
    p, q = (xx - x0) * np.cos(t) + (yy - y0) * np.sin(t), -(xx - x0) * np.sin(t) + (yy - y0) * np.cos(t)
    field = 3.0 * p * p - 2.0 * q * q + 0.7 * p * q + 50.0
    starts = np.array([x0, y0]) + rng.uniform(-2, 2, (6, 2))
    uv, ok = _saddles(field, starts, 6)
    assert ok.all() and np.abs(uv - [x0, y0]).max() < 1e-9
    image = 100.0 + 0.05 * xx + rng.normal(0, 0.5, xx.shape)
    truth = [(30.3, 40.7), (90.55, 38.2), (130.25, 90.4), (50.6, 95.1)]
    for k, (cu, cv) in enumerate(truth):
        a1, a2 = 0.2 + 0.1 * k, 1.75 - 0.05 * k
        d1, d2 = (xx - cu) * np.cos(a1) + (yy - cv) * np.sin(a1), (xx - cu) * np.cos(a2) + (yy - cv) * np.sin(a2)
        image += ((np.abs(xx - cu) < 14) & (np.abs(yy - cv) < 14)) * 60.0 * erf(d1 / (np.sqrt(2) * 1.3)) * erf(d2 / (np.sqrt(2) * 1.3))
    image[60:80, 10:30] = 200.0 - ((xx[60:80, 10:30] - 20.0) ** 2 + (yy[60:80, 10:30] - 70.0) ** 2)  # a bowl: no saddle
    image = cv2.GaussianBlur(image, (0, 0), 1.0)
    starts = np.array([(u + 0.8, v - 0.6) for u, v in truth] + [(20.2, 69.7), (3.0, 60.0), (157.5, 20.0)])
    uv, ok = _saddles(image, starts, 5)
    assert ok.tolist() == [True] * 4 + [False] * 3 and np.isnan(uv[~ok]).all()
    for (u, v), got, found in zip(starts, uv, ok):
        one = saddle_point(image, u, v, 5)
        assert (one is not None) == found
        if found:
            assert np.abs(np.array(one) - got).max() < 1e-9
    assert np.abs(uv[:4] - truth).max() < 0.05  # (a quadratic's saddle: near the corner; measured 0.022 px)


def test_the_wire_width_reaches_a_box_of_nets():
    # the renderer's wire= (wire width as a fraction of the pitch) holds for a box of nets
    # as for a flat net: wider wires, more of the hot wire temperature in the image
    spec = parse_target("netbox:7x5:20")
    thin = render_target(BOX_CAM, spec, board_to_camera=box_pose(), seed=1, wire=0.08, noise=0.0, blur=0.0, bits=0)
    wide = render_target(BOX_CAM, spec, board_to_camera=box_pose(), seed=1, wire=0.3, noise=0.0, blur=0.0, bits=0)
    hot = 36.0  # between the cold board (30 °C, with its gradient of ±2 K) and the hot wires (38 °C)
    assert (wide > hot).sum() > 2.5 * (thin > hot).sum() > 0


@pytest.mark.parametrize("sigma", [6.0, 20.0, 64.0])
def test_the_wide_blur_is_the_gaussian_blur(sigma):
    # OpenCV's own Gaussian blur (reflected border) is the reference; from 16 px on the
    # blur is made on a reduced image: within 0.2 % of the blurred field's range
    rng = np.random.default_rng(3)
    yy, xx = np.mgrid[0:237, 0:311]
    image = 40.0 * np.sin(xx / 23.0) * np.cos(yy / 31.0) + 0.2 * xx + rng.normal(0, 5.0, xx.shape) + 100 * ((xx // 20 + yy // 20) % 2)
    exact = cv2.GaussianBlur(image, (0, 0), sigma)
    approx = wide_blur(image, sigma)
    assert approx.shape == image.shape and approx.dtype == np.float64
    assert np.abs(approx - exact).max() <= 2e-3 * np.ptp(exact)


def test_the_batched_corner_fit_finds_the_corner_and_the_single_fit_s_minimum():
    # blurred checker corners rendered at known sub-pixel places (edges along two
    # directions, 1.3 px of blur, a gradient, noise): the batched fit finds each within
    # 0.02 px, and the same minimum as scipy's MINPACK fit of one corner
    rng = np.random.default_rng(8)
    yy, xx = np.mgrid[0:200, 0:260].astype(float)
    truth, e1s, e2s, image = [], [], [], np.zeros(xx.shape)
    for k, (cu, cv) in enumerate([(40.3, 50.7), (130.55, 48.2), (210.9, 60.05), (60.25, 150.4), (170.7, 140.95)]):
        a1, a2 = 0.2 + 0.1 * k, 1.75 - 0.05 * k  # edge normals
        d1 = (xx - cu) * np.cos(a1) + (yy - cv) * np.sin(a1)
        d2 = (xx - cu) * np.cos(a2) + (yy - cv) * np.sin(a2)
        near = (np.abs(xx - cu) < 30) & (np.abs(yy - cv) < 30)
        image += near * 60.0 * erf(d1 / (np.sqrt(2) * 1.3)) * erf(d2 / (np.sqrt(2) * 1.3))
        truth.append((cu, cv))
        e1s.append((-np.sin(a1), np.cos(a1)))  # along the edge whose normal is a1
        e2s.append((-np.sin(a2), np.cos(a2)))
    image += 100.0 + 0.05 * xx + rng.normal(0, 0.5, xx.shape)
    truth = np.array(truth)
    starts = truth + rng.uniform(-0.8, 0.8, truth.shape)
    batched = fit_blurred_corners(image, starts, 9, e1s, e2s)
    assert np.abs(batched[:, :2] - truth).max() < 0.02
    for k in range(len(truth)):
        single = fit_blurred_corner(image, *starts[k], 9, e1s[k], e2s[k], return_cost=True)
        assert np.hypot(single[0] - batched[k, 0], single[1] - batched[k, 1]) < 1e-4
        assert single[2] == pytest.approx(batched[k, 2], rel=1e-6)
    # a window that leaves the image: NaN (the single fit: None)
    off = fit_blurred_corners(image, [(3.0, 100.0)], 9, [e1s[0]], [e2s[0]])
    assert np.isnan(off).all() and fit_blurred_corner(image, 3.0, 100.0, 9, e1s[0], e2s[0]) is None
