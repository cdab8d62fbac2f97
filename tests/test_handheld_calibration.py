"""Calibration from hand-held heated boards (synthetic frames with the difficulties of
real ones: a warm body behind the board, a hand over it, vignetting, low and uneven
contrast, blur, 16-bit counts), and the quality gates that refuse a calibration that
cannot be trusted."""
import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from thermocarve.calibration import calibrate, parse_target
from thermocarve.calibration.chessboard import _clean_lattice, detect_chessboard, lattice_consistent
from thermocarve.calibration.quality import assess_calibration
from thermocarve.camera import Camera, look_at
from thermocarve.simulation.handheld import handheld_poses, render_handheld
from thermocarve.simulation.target_renderer import render_target

# a 640x480 thermal camera with a narrow lens, as the real hand-held sets' (fx near 1090 px)
K_TRUE = np.array([[1090.0, 0.0, 322.0], [0.0, 1088.0, 236.0], [0.0, 0.0, 1.0]])
CAM = Camera(K=K_TRUE, distortion=[-0.12, 0.1, 0.0, 0.0, 0.0], width=640, height=480)


def handheld_set(text, polarity, *, n=8, seed=2):
    spec = parse_target(text)
    poses = handheld_poses(CAM, spec, n, seed=seed)
    images = []
    for i, pose in enumerate(poses):
        # a hand on the board's left edge, one over its top-right corner, none
        hand = [(-1.2 * spec.size, 0.5 * (spec.rows - 1) * spec.size), ((spec.cols - 0.2) * spec.size, -0.8 * spec.size), None][i % 3]
        images.append(render_handheld(CAM, spec, pose, seed=i, polarity=polarity, hand=hand, contrast=1.0, blur=2.2, vignetting=6.0, noise=0.1))
    return spec, poses, images


@pytest.mark.parametrize(("text", "polarity"), [("chessboard:9x6:30", "hot-light"), ("chessboard:7x5:40", "hot-dark")])
def test_handheld_boards_calibrate_to_the_truth(text, polarity):
    spec, poses, images = handheld_set(text, polarity)
    # the frames are as hard as asked: the board's squares differ by 1 K, the body behind
    # it is 11 K warmer than the room
    result = calibrate(images, spec)
    assert result.images_used >= 7
    assert result.rms <= 0.25
    K = np.array(result.K)
    assert np.all(np.abs(np.diag(K)[:2] - np.diag(K_TRUE)[:2]) <= 0.01 * np.diag(K_TRUE)[:2])
    assert np.all(np.abs(K[:2, 2] - K_TRUE[:2, 2]) <= 0.01 * np.diag(K_TRUE)[:2])
    assert result.quality["passed"], [c for c in result.quality["checks"] if not c["passed"]]
    # every corner used lies on the board's true corner
    for (name, det), info in zip(result.detections, result.per_image):
        i = int(name.split("-")[1])
        truth = CAM.with_pose(*poses[i]).project(spec.object_points())
        assert np.linalg.norm(det.image_points[:, None] - truth[None], axis=2).min(axis=1).max() < 1.5, name


def test_the_quick_pass_finds_the_corners_as_the_exhaustive_search_does():
    # the same frames detected with the quick pass (the frame reduced by two, no
    # exhaustive search) and without it: every corner near the truth, as close on the whole
    spec, poses, images = handheld_set("chessboard:9x6:30", "hot-light")
    quick_used, errors = 0, {True: [], False: []}
    for pose, image in zip(poses, images):
        truth = CAM.with_pose(*pose).project(spec.object_points())
        for quick in (True, False):
            det = detect_chessboard(image, spec, partial=True, quick=quick)
            assert det is not None and len(det.image_points) == len(truth)
            d = np.linalg.norm(det.image_points - truth, axis=1)
            assert d.max() < 2.5  # (a corner under the hand may be a pixel or two off: the calibration drops it)
            errors[quick].append(np.sqrt(np.mean(d**2)))
            quick_used += quick and "reduced" in det.extra["detector"]
    assert quick_used >= 6  # (not a fall-back to the search each time)
    assert np.mean(errors[True]) <= 1.05 * np.mean(errors[False]) + 0.005


def test_a_quick_corner_astray_is_not_a_clean_lattice():
    # a board's true corners are a clean lattice; one corner moved 6 px off (a hand over
    # it) is not, and the detector then searches as without the quick pass
    spec = parse_target("chessboard:7x5:40")
    pose = handheld_poses(CAM, spec, 1, seed=5)[0]
    truth = CAM.with_pose(*pose).project(spec.object_points())
    assert _clean_lattice(truth, spec)
    moved = truth.copy()
    moved[14] += (4.5, -4.0)
    assert not _clean_lattice(moved, spec)


def test_a_lattice_with_a_corner_off_the_board_is_not_a_board():
    spec = parse_target("chessboard:9x6:30")
    R, t = look_at([0, 0, -800], [120, 75, 0], up=(0, -1, 0))
    pts = CAM.with_pose(R, t).project(spec.object_points())
    assert lattice_consistent(pts, spec.cols, spec.rows)[0]
    bad = pts.copy()
    bad[20] += [9.0, -4.0]  # a corner on the hand's edge
    assert not lattice_consistent(bad, spec.cols, spec.rows)[0]


def frontal_set(n, spec, *, spread=0.0, seed=0):
    """The board straight in front of the camera, in the middle of the frame: the focal
    length cannot be told from the distance."""
    rng = np.random.default_rng(seed)
    c = spec.object_points().mean(axis=0)
    images = []
    for i in range(n):
        eye = c + np.array([rng.normal(0, 5), rng.normal(0, 5), -rng.uniform(1450, 1550)])
        R, t = look_at(eye, c + np.array([rng.normal(0, spread), rng.normal(0, spread), 0]), up=(0, -1, 0))
        images.append(render_target(CAM, spec, board_to_camera=(R, t), seed=i, supersample=2))
    return images


def test_a_calibration_that_cannot_be_trusted_fails_its_gates_naming_the_cause():
    spec = parse_target("chessboard:9x6:30")
    result = calibrate(frontal_set(6, spec), spec)
    failed = {c["name"]: c["message"] for c in result.quality["checks"] if not c["passed"]}
    assert not result.quality["passed"]
    # frontal boards in the middle: poor coverage and a focal length the images do not fix
    assert "coverage" in failed and "near the corners and edges" in failed["coverage"]
    assert {"uncertainty", "stability", "aspect", "focal_length"} & set(failed), failed
    # the good hand-held set passes every gate, and a hand-made implausible result fails
    # the focal-length gate (the 139.5 px of a 640 px wide frame: a 133° view)
    bad = result
    bad.K = [[139.5, 0.0, 320.0], [0.0, 139.5, 240.0], [0.0, 0.0, 1.0]]
    names = {c["name"] for c in assess_calibration(bad, spec)["checks"] if not c["passed"]}
    assert "focal_length" in names


def test_cli_refuses_a_poor_calibration_unless_accepted(tmp_path):
    spec = parse_target("chessboard:9x6:30")
    paths = []
    for i, im in enumerate(frontal_set(6, spec)):
        p = tmp_path / f"f{i}.png"
        cv2.imwrite(str(p), im)
        paths.append(str(p))
    out = tmp_path / "camera.json"
    args = [sys.executable, "-m", "thermocarve", "calibrate", *paths, "--target", "chessboard:9x6:30", "-o", str(out)]
    proc = subprocess.run(args, capture_output=True, text=True, check=False)
    assert proc.returncode == 2 and "not trustworthy" in proc.stderr and "coverage" in proc.stderr and "--accept-poor" in proc.stderr
    assert "Traceback" not in proc.stderr and not out.exists()
    proc = subprocess.run([*args, "--accept-poor"], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "warning (coverage)" in proc.stdout
    quality = json.loads(out.read_text())["quality"]
    assert quality["passed"] is False and quality["accepted_poor"] is True
    assert any(c["name"] == "coverage" and not c["passed"] for c in quality["checks"])


@pytest.mark.parametrize("palette", ["inferno", "turbo", "grey-jpeg", "unknown-colours"])
def test_plain_thermal_pictures_calibrate(tmp_path, palette):
    """8-bit grey JPEGs and colour-mapped pictures (the geometry is all calibration needs):
    a recognised palette is read back as the position along it, any other as grey."""
    from matplotlib import colormaps

    from thermocarve.cli.calibration import load_calibration_image
    from thermocarve.palettes import picture_intensity

    spec = parse_target("chessboard:9x6:30")
    poses = handheld_poses(CAM, spec, 8, seed=2)
    paths = []
    for i, pose in enumerate(poses):
        counts = render_target(CAM, spec, board_to_camera=pose, seed=i, supersample=2).astype(np.float64)
        u8 = np.clip((counts - np.percentile(counts, 0.5)) / np.ptp(np.percentile(counts, [0.5, 99.5])) * 255, 0, 255).astype(np.uint8)
        if palette == "grey-jpeg":
            p = tmp_path / f"f{i}.jpg"
            cv2.imwrite(str(p), u8, [cv2.IMWRITE_JPEG_QUALITY, 92])
        else:
            name = palette if palette != "unknown-colours" else "twilight"  # not a thermal palette: read as grey
            rgb = (colormaps[name](u8 / 255.0)[..., :3] * 255).astype(np.uint8)
            p = tmp_path / f"f{i}.png"
            cv2.imwrite(str(p), rgb[..., ::-1])
            intensity, found = picture_intensity(rgb[..., ::-1])
            assert found == ("grey" if palette == "unknown-colours" else palette)
            if found != "grey":
                # the palette's own index back, monotonic in the temperature
                assert np.abs(intensity.astype(int) - u8.astype(int)).max() <= 1
        paths.append(p)
    images = [load_calibration_image(p) for p in paths]
    result = calibrate(images, spec, names=[p.name for p in paths])
    K = np.array(result.K)
    assert result.images_used == 8 and result.quality["passed"]
    assert np.all(np.abs(np.diag(K)[:2] - np.diag(K_TRUE)[:2]) <= 0.01 * np.diag(K_TRUE)[:2])


def test_a_camera_accepted_poor_is_named_when_used(tmp_path):
    poor = {"format": "thermocarve.camera", "version": 1, "K": K_TRUE.tolist(), "distortion": [0] * 5, "image_size": [640, 480],
            "quality": {"passed": False, "accepted_poor": True, "checks": [{"name": "coverage", "passed": False}]}}
    camera = tmp_path / "camera.json"
    camera.write_text(json.dumps(poor))
    image = tmp_path / "f.png"
    cv2.imwrite(str(image), np.zeros((480, 640), np.uint16))
    proc = subprocess.run([sys.executable, "-m", "thermocarve", "calibrate-turntable", str(image), str(image), "--camera", str(camera),
                           "--target", "chessboard:9x6:30", "-o", str(tmp_path / "rig.json")], capture_output=True, text=True, check=False)
    assert "failed its quality gates (coverage)" in proc.stdout
