"""The synthetic rig, checked against geometry computed here independently."""
import json

import numpy as np
import pytest

from thermocarve.scan import load_scan
from thermocarve.simulation.cup import DeepDrawnCup
from thermocarve.simulation.mesh_object import TriangleMeshObject
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan
from thermocarve.simulation.shapes import Sphere, Torus


def sphere_ellipse_area(cam, centre, radius):
    """Area (px²) of a sphere's image: the conic x^T (c c^T - (|c|²-r²) I) x = 0 of the
    tangent cone in normalised coordinates, mapped to pixels by K."""
    c = cam.R @ centre + cam.t
    M = np.outer(c, c) - (c @ c - radius**2) * np.eye(3)
    Kinv = np.linalg.inv(cam.K)
    Q = Kinv.T @ M @ Kinv
    A = Q[:2, :2]
    if np.linalg.det(A) < 0:
        Q, A = -Q, -A
    return np.pi * abs(np.linalg.det(Q)) / np.linalg.det(A) ** 1.5


@pytest.fixture(scope="module")
def sphere_scan(tmp_path_factory):
    out = tmp_path_factory.mktemp("sphere")
    settings = SimulationSettings(size=(640, 480), rings=[RingSpec(0.0, 340.0, 6), RingSpec(40.0, 340.0, 3)], noise=0.0)
    simulate_scan(out, kind="sphere", settings=settings)
    return out


def test_sphere_silhouette_area_matches_ellipse(sphere_scan):
    scan = load_scan(sphere_scan)
    truth = json.loads((sphere_scan / "truth.json").read_text())
    M = np.array(truth["part_to_world"])
    centre = M[:3, :3] @ np.array(truth["object"]["center"]) + M[:3, 3]
    radius = truth["object"]["radius"]
    for view in scan.views:
        cam = scan.camera(view)
        area = scan.mask(view).sum()
        expected = sphere_ellipse_area(cam, centre, radius)
        assert abs(area - expected) / expected < 0.005


def test_frame_temperatures_equal_field_at_ray_hits(sphere_scan):
    scan = load_scan(sphere_scan)
    truth = json.loads((sphere_scan / "truth.json").read_text())
    M = np.array(truth["part_to_world"])
    obj = Sphere(center=truth["object"]["center"], radius=truth["object"]["radius"], ambient=truth["ambient"])
    rng = np.random.default_rng(3)
    for index in (0, 4, 7):
        view = scan.views[index]
        cam = scan.camera(view)
        frame, mask = scan.frame(view), scan.mask(view)
        vs, us = np.nonzero(mask)
        pick = rng.choice(len(vs), 200, replace=False)
        uv = np.column_stack([us[pick], vs[pick]]).astype(float)
        o, d = cam.backproject(uv)
        # ray-sphere intersection written out here, in world coordinates
        centre = M[:3, :3] @ obj.center + M[:3, 3]
        oc = o - centre
        b = np.sum(oc * d, axis=1)
        s = -b - np.sqrt(b * b - (np.sum(oc * oc, axis=1) - obj.radius**2))
        hits_world = o + s[:, None] * d
        hits_part = (hits_world - M[:3, 3]) @ M[:3, :3]
        expected = obj.temperature(hits_part)
        assert np.abs(frame[vs[pick], us[pick]] - expected).max() < 1e-4  # float32 frames
        background = frame[~mask]
        assert np.all(background == np.float32(truth["ambient"]))


def test_noise_blur_and_cooling(tmp_path):
    base = dict(size=(80, 60), rings=[RingSpec(0.0, 340.0, 4)], shot_interval=20.0)
    simulate_scan(tmp_path / "a", kind="cylinder", settings=SimulationSettings(noise=0.0, **base))
    simulate_scan(tmp_path / "b", kind="cylinder", settings=SimulationSettings(noise=0.0, cooling_tau=60.0, **base))
    simulate_scan(tmp_path / "c", kind="cylinder", settings=SimulationSettings(noise=0.5, seed=7, **base))
    a, b, c = (load_scan(tmp_path / x) for x in "abc")
    for i, view in enumerate(b.views):
        assert view.time == pytest.approx(20.0 * i)
        fa, fb = a.frame(i).astype(float), b.frame(i).astype(float)
        assert np.allclose(fb - 22.0, (fa - 22.0) * np.exp(-view.time / 60.0), atol=1e-4)
    diff = c.frame(0).astype(float) - a.frame(0).astype(float)
    assert diff.std() == pytest.approx(0.5, rel=0.05)
    truth = json.loads((tmp_path / "b" / "truth.json").read_text())
    assert truth["cooling"]["tau_s"] == 60.0


def test_torus_hits_lie_on_the_torus_and_the_hole_is_empty():
    torus = Torus(center=(0, 0, 0), major=50.0, minor=20.0)
    rng = np.random.default_rng(0)
    origins = np.tile([[0.0, -300.0, 10.0]], (2000, 1))
    targets = rng.uniform([-80, -10, -25], [80, 10, 25], size=(2000, 3))
    d = targets - origins
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    s, p = torus.intersect(origins, d)
    hit = np.isfinite(s)
    assert hit.sum() > 500
    residual = (np.sqrt(p[hit, 0] ** 2 + p[hit, 1] ** 2) - 50.0) ** 2 + p[hit, 2] ** 2 - 20.0**2
    assert np.abs(residual).max() < 1e-6
    # a ray straight down the axis goes through the hole
    s_axis, _ = torus.intersect(np.array([[0.0, 0.0, 100.0]]), np.array([[0.0, 0.0, -1.0]]))
    assert not np.isfinite(s_axis[0])
    # and the first hit is the nearest: dense marching along each ray finds no earlier crossing
    for k in np.nonzero(hit)[0][:50]:
        ts = np.linspace(0, s[k], 4000)[:-1]
        q = origins[k] + ts[:, None] * d[k]
        f = (np.sqrt(q[:, 0] ** 2 + q[:, 1] ** 2) - 50.0) ** 2 + q[:, 2] ** 2 - 400.0
        assert np.all(f > -1e-6)


def test_triangle_mesh_object_with_point_field(tmp_path):
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkFiltersSources import vtkSphereSource

    src = vtkSphereSource()
    src.SetRadius(40.0)
    src.SetCenter(0, 0, 45.0)
    src.SetThetaResolution(48)
    src.SetPhiResolution(48)
    src.Update()
    poly = src.GetOutput()
    pts = vtk_to_numpy(poly.GetPoints().GetData()).astype(float)
    tris = vtk_to_numpy(poly.GetPolys().GetConnectivityArray()).reshape(-1, 3)
    field = 30.0 + 0.2 * pts[:, 2]  # linear in z: barycentric interpolation is exact
    obj = TriangleMeshObject(pts, tris, field)
    settings = SimulationSettings(size=(96, 72), rings=[RingSpec(20.0, 340.0, 2)], noise=0.0)
    simulate_scan(tmp_path, kind=obj, settings=settings)
    scan = load_scan(tmp_path)
    truth = json.loads((tmp_path / "truth.json").read_text())
    M = np.array(truth["part_to_world"])
    rng = np.random.default_rng(5)
    for view in scan.views:
        cam = scan.camera(view)
        mask, frame = scan.mask(view), scan.frame(view)
        uv = np.column_stack([rng.integers(0, 96, 400), rng.integers(0, 72, 400)]).astype(float)
        o, d = cam.backproject(uv)
        # brute-force Moller-Trumbore against every triangle, in the part frame
        op = (o - M[:3, 3]) @ M[:3, :3]
        dp = d @ M[:3, :3]
        a, b, c = pts[tris[:, 0]], pts[tris[:, 1]], pts[tris[:, 2]]
        e1, e2 = b - a, c - a
        for k in range(len(uv)):
            pvec = np.cross(dp[k], e2)
            det = np.sum(e1 * pvec, axis=1)
            inv = 1.0 / np.where(np.abs(det) < 1e-12, np.nan, det)
            tvec = op[k] - a
            bu = np.sum(tvec * pvec, axis=1) * inv
            qvec = np.cross(tvec, e1)
            bv = (qvec @ dp[k]) * inv
            s = np.sum(e2 * qvec, axis=1) * inv
            ok = (bu >= 0) & (bv >= 0) & (bu + bv <= 1) & (s > 0)
            u, v = int(uv[k, 0]), int(uv[k, 1])
            if not ok.any():
                assert not mask[v, u]
                continue
            assert mask[v, u]
            z = (op[k] + np.min(s[ok]) * dp[k])[2]
            assert abs(frame[v, u] - (30.0 + 0.2 * z)) < 1e-3


def test_cup_nominal_fea_reads_back(tmp_path):
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader

    settings = SimulationSettings(size=(64, 48), rings=[RingSpec(0.0, 340.0, 2)], noise=0.0)
    simulate_scan(tmp_path, kind="cup", defect=(30.0, 40.0, 10.0, 5.0), settings=settings)
    reader = vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(tmp_path / "fea_nominal.vtu"))
    reader.Update()
    grid = reader.GetOutput()
    assert grid.GetNumberOfCells() > 1000
    strain = vtk_to_numpy(grid.GetPointData().GetArray("EffectivePlasticStrain"))
    temp = vtk_to_numpy(grid.GetPointData().GetArray("PredictedTemperature"))
    # eq. (5) by hand with DC04: eta 0.9, rho 7870, c 470, K 530 MPa, n 0.23
    expected = 22.0 + 0.9 / (7870.0 * 470.0) * 530e6 * strain**1.23 / 1.23
    assert np.allclose(temp, expected, rtol=1e-12)
    pts = vtk_to_numpy(grid.GetPoints().GetData())
    r = np.hypot(pts[:, 0], pts[:, 1])
    # highest strain near the die radius (top of the wall), lowest in the bottom
    assert np.all(strain[(pts[:, 2] < 0.51) & (r < 52.0)] < 0.06)
    top = pts[np.argmax(strain)]
    assert 55.0 < top[2] < 60.0 and 60.0 < np.hypot(top[0], top[1]) < 70.0
    assert r.max() == pytest.approx(85.0)
    truth = json.loads((tmp_path / "truth.json").read_text())
    assert truth["defect"]["center"][2] == 40.0
    assert truth["object"]["diameter"] == 120.0
    assert np.array(truth["part_to_world"]).shape == (4, 4)


def test_cup_outer_wall_radius_in_frames():
    cup = DeepDrawnCup()
    o = np.array([[0.0, -500.0, 30.0]])
    s, p = cup.intersect(o, np.array([[0.0, 1.0, 0.0]]))
    assert p[0, 1] == pytest.approx(-61.0, abs=1e-9)  # inside Ø120 + 1 mm sheet


def test_cup_arclength_of_points_on_and_beside_its_mid_profile():
    cup = DeepDrawnCup()
    prof, s_prof = cup.mid_profile, cup.mid_arclength
    rng = np.random.default_rng(5)
    s = rng.uniform(0.0, s_prof[-1], 5000)
    on = np.column_stack([np.interp(s, s_prof, prof[:, 0]), np.interp(s, s_prof, prof[:, 1])])
    np.testing.assert_allclose(cup._closest_arclength(on), s, atol=1e-9)
    # the flat bottom (the first segment, from the axis) and the straight wall, each a
    # point moved across the sheet by up to 0.4 mm: the same arc length
    seglen = np.diff(s_prof)
    wall = int(np.argmax(seglen[1:])) + 1  # the longest segment after the bottom: the wall
    for k in (0, wall):
        t = rng.uniform(0.05, 0.95, 500)
        tangent = (prof[k + 1] - prof[k]) / seglen[k]
        across = rng.uniform(-0.4, 0.4, 500)[:, None] * np.array([tangent[1], -tangent[0]])
        rz = prof[k] + t[:, None] * (prof[k + 1] - prof[k]) + across
        np.testing.assert_allclose(cup._closest_arclength(rz), s_prof[k] + t * seglen[k], atol=1e-9)
