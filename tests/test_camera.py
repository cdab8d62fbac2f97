"""Camera and turntable model, checked against OpenCV and against geometry."""
import cv2
import numpy as np
import pytest

from thermocarve.camera import Camera, Ring, TurntableRig, axis_angle_matrix, decompose_projection, is_rotation, look_at


def random_camera(rng, distortion=True):
    K = np.array([[412.3, 0.0, 161.2], [0.0, 405.9, 118.7], [0.0, 0.0, 1.0]])
    rvec = rng.normal(size=3) * 0.4
    R, _ = cv2.Rodrigues(rvec)
    t = np.array([10.0, -20.0, 600.0]) + rng.normal(size=3)
    d = np.array([-0.21, 0.08, 0.0012, -0.0009, -0.015]) if distortion else np.zeros(5)
    return Camera(K=K, R=R, t=t, distortion=d, width=320, height=240)


def test_projection_equals_opencv(rng):
    cam = random_camera(rng)
    X = rng.uniform(-80, 80, size=(500, 3))
    rvec, _ = cv2.Rodrigues(cam.R)
    expected, _ = cv2.projectPoints(X, rvec, cam.t, cam.K, cam.distortion)
    assert np.abs(cam.project(X) - expected.reshape(-1, 2)).max() < 1e-9


def test_points_behind_camera_project_to_nan(rng):
    cam = random_camera(rng, distortion=False)
    behind = cam.center - 10.0 * cam.viewing_direction
    assert np.all(np.isnan(cam.project(behind[None])))


def test_projection_decomposition_round_trip(rng):
    for _ in range(20):
        cam = random_camera(rng, distortion=False)
        P = cam.P * rng.choice([-1.0, 1.0]) * rng.uniform(0.1, 10.0)  # P is defined up to scale and sign
        K, R, t = decompose_projection(P)
        assert np.abs(K - cam.K).max() < 1e-9
        assert np.abs(R - cam.R).max() < 1e-9
        assert np.abs(t - cam.t).max() < 1e-9
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
        assert K[0, 0] > 0 and K[1, 1] > 0


def test_backprojected_rays_pass_through_their_pixels(rng):
    for distortion in (False, True):
        cam = random_camera(rng, distortion=distortion)
        uv = rng.uniform([0, 0], [319, 239], size=(300, 2))
        origins, dirs = cam.backproject(uv)
        assert np.allclose(np.linalg.norm(dirs, axis=1), 1.0)
        for s in (50.0, 600.0, 2000.0):
            assert np.abs(cam.project(origins + s * dirs) - uv).max() < 1e-9


def test_center_and_viewing_direction():
    R, t = look_at([0, 0, -500], [0, 0, 0])
    cam = Camera(K=np.diag([400.0, 400.0, 1.0]), R=R, t=t)
    assert np.allclose(cam.center, [0, 0, -500])
    assert np.allclose(cam.viewing_direction, [0, 0, 1])
    # world up (+Y) appears up in the image (smaller v)
    uv = cam.project(np.array([[0, 0, 0], [0, 10, 0]]))
    assert uv[1, 1] < uv[0, 1]


def test_turntable_equals_thesis_formula_for_axis_y_through_origin():
    """Thesis section 3.4: P_i = K [R ΔR^(i-1) | t], ΔR about world Y by 20°, 18 views."""
    K = np.array([[400.0, 0, 159.5], [0, 400.0, 119.5], [0, 0, 1]])
    R0, t0 = look_at([0, 150, -600], [0, 30, 0])
    rig = TurntableRig(K=K, rings=[Ring("h", R0, t0, n_views=18, step_deg=20.0)])
    th = np.deg2rad(20.0)
    dR = np.array([[np.cos(th), 0, np.sin(th)], [0, 1, 0], [-np.sin(th), 0, np.cos(th)]])
    cams = rig.cameras()
    assert len(cams) == 18
    for _, i, cam in cams:
        P_thesis = K @ np.hstack([R0 @ np.linalg.matrix_power(dR, i), t0[:, None]])
        assert np.abs(cam.P - P_thesis).max() < 1e-9 * np.abs(P_thesis).max()
        assert np.array_equal(cam.t, t0)


def test_turntable_with_tilted_offset_axis():
    K = np.array([[400.0, 0, 159.5], [0, 400.0, 119.5], [0, 0, 1]])
    c = np.array([15.0, -4.0, 22.0])
    a = np.array([0.08, 1.0, -0.05])
    a /= np.linalg.norm(a)
    R0, t0 = look_at([40, 120, -500], c)
    rig = TurntableRig(K=K, rings=[Ring("h", R0, t0, n_views=18, step_deg=20.0)], axis_point=c, axis_direction=a)
    centres = np.array([cam.center for _, _, cam in rig.cameras()])
    c0 = centres[0]
    # every camera centre (in the turntable's frame) lies on one circle about the axis
    heights = (centres - c) @ a
    radial = (centres - c) - np.outer(heights, a)
    assert np.ptp(heights) < 1e-9
    assert np.ptp(np.linalg.norm(radial, axis=1)) < 1e-9
    # consecutive views differ by the step (the camera turns by -20° relative to the part)
    for k in range(17):
        u, v = radial[k], radial[k + 1]
        angle = np.degrees(np.arctan2(np.dot(np.cross(u, v), a), np.dot(u, v)))
        assert angle == pytest.approx(-20.0, abs=1e-9)
    # a point fixed to the turntable seen in view i is the turned point seen in view 0
    X = np.array([[5.0, 10.0, -3.0]])
    for _, i, cam in rig.cameras():
        Q = axis_angle_matrix(a, np.deg2rad(20.0 * i))
        turned = (X - c) @ Q.T + c
        first = rig.cameras()[0][2]
        assert np.allclose(cam.project(X), first.project(turned), atol=1e-9)
    assert np.allclose(c0, centres[0])


def test_several_rings_and_json_round_trip(tmp_path):
    K = np.array([[400.0, 0, 159.5], [0, 400.0, 119.5], [0, 0, 1]])
    rings = [Ring("horizontal", *look_at([0, 30, -400], [0, 30, 0]), n_views=18, step_deg=20),
             Ring("inclined", *look_at([0, 300, -300], [0, 30, 0]), n_views=12, step_deg=30)]
    rig = TurntableRig(K=K, rings=rings, axis_point=[1, 2, 3], axis_direction=[0, 2, 0.1], width=320, height=240)
    assert len(rig.cameras()) == 30
    path = tmp_path / "rig.json"
    rig.save(path)
    again = TurntableRig.load(path)
    for (_, _, a), (_, _, b) in zip(rig.cameras(), again.cameras()):
        assert np.array_equal(a.P, b.P)
    cam = rig.cameras()[5][2]
    assert np.array_equal(Camera.from_dict(cam.to_dict()).P, cam.P)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"K": np.eye(2)}, "K must have shape"),
        ({"K": np.diag([400.0, 400, 1]), "R": np.diag([1.0, 1, -1])}, "not a rotation"),
        ({"K": np.diag([-400.0, 400, 1])}, "positive focal"),
        ({"K": np.diag([400.0, 400, 1]), "distortion": np.zeros(8)}, "at most 5"),
        ({"K": np.diag([400.0, 400, 1]), "t": [0, 0, np.nan]}, "finite"),
        ({"K": np.diag([400.0, np.inf, 1])}, "K must be finite"),
        ({"K": np.diag([400.0, 400, 1]), "R": np.full((3, 3), np.nan)}, "R must be finite"),
        ({"K": np.diag([400.0, 400, 1]), "R": 1.01 * np.eye(3)}, "not a rotation"),
    ],
)
def test_camera_invalid_input(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Camera(**kwargs)


def test_is_rotation_agrees_with_its_definition(rng):
    # rotations disturbed by up to twice the tolerance: the decision is numpy's R^T R - I
    # and det R - 1 against the tolerance (the matrices within 1e-9 of the bound left out)
    tol = 1e-5
    decided = []
    for k in range(3000):
        R, _ = cv2.Rodrigues(rng.normal(size=3))
        R = R @ np.diag([1.0, 1.0, -1.0]) if k % 7 == 0 else R
        M = R + rng.normal(size=(3, 3)) * rng.choice([1e-7, 3e-6, 1e-5, 3e-5])
        worst = max(np.abs(M.T @ M - np.eye(3)).max(), abs(np.linalg.det(M) - 1.0))
        if abs(worst - tol) < 1e-9:
            continue
        decided.append(worst <= tol)
        assert is_rotation(M, tol=tol) == (worst <= tol)
    assert 0.2 < np.mean(decided) < 0.8  # both answers were tested
    assert not is_rotation(np.eye(4)) and not is_rotation([[1.0, 0, 0], [0, 1, 0], [0, 0, np.inf]])
