"""Registration recovers known transforms and aligns the carved cup with its FEA."""
import numpy as np
import pytest

from thermocarve.camera import axis_angle_matrix
from thermocarve.filters.registration import RegistrationWarning, closest_point_distances, detect_unit_scale, register_meshes
from thermocarve.readers.fea import read_fea
from thermocarve.vtkglue.arrays import outer_surface, polydata_arrays

from .conftest import shared_data


@pytest.fixture(scope="module")
def can_surface():
    surface = outer_surface(read_fea(shared_data("fea", "vtkdata_samples", "can.vtu")))
    return polydata_arrays(surface)


def rotation_error_deg(R1, R2):
    c = (np.trace(R1 @ R2.T) - 1) / 2
    return np.degrees(np.arccos(np.clip(c, -1, 1)))


@pytest.mark.parametrize("unit", [1.0, 1e-3])
def test_recovers_a_known_rigid_transform(can_surface, unit):
    pts, tris = can_surface
    rng = np.random.default_rng(4)
    R = axis_angle_matrix(rng.normal(size=3), np.deg2rad(35.0))
    t = np.array([12.0, -7.0, 30.0])
    # the measured copy: moved (and possibly in metres when the FEA is in mm), with a little noise
    moved = (pts @ R.T + t) * unit + rng.normal(0, 0.01 * unit, pts.shape)
    result = register_meshes(moved, pts, tris)
    assert result.scale == pytest.approx(1.0 / unit)
    T = result.transform
    # T maps the copy back: expected (x / unit - t) R
    expected_R = R.T
    assert rotation_error_deg(T[:3, :3] / result.scale, expected_R) <= 0.1
    back = moved @ T[:3, :3].T + T[:3, 3]
    assert np.sqrt(np.mean(np.sum((back - pts) ** 2, axis=1))) <= 0.1
    assert result.rms < 0.1


def test_unit_detection():
    a = np.random.default_rng(0).uniform(0, 100, (100, 3))
    assert detect_unit_scale(a, a) == 1.0
    assert detect_unit_scale(a / 1000, a) == 1000.0
    assert detect_unit_scale(a, a / 1000) == 0.001
    assert detect_unit_scale(a, a * 2) == 1.0


def test_round_part_warns_without_placement(tmp_path):
    from thermocarve.simulation.cup import DeepDrawnCup

    pts, quads, fan, _, _ = DeepDrawnCup().fea_mesh()
    tris = np.vstack([fan, quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    moved = pts + np.array([1.0, 2.0, 3.0])
    with pytest.warns(RegistrationWarning, match="round"):
        result = register_meshes(moved, pts, tris)
    assert result.round_part
    assert np.allclose(np.abs(result.axis), [0, 0, 1], atol=1e-3)


def test_carved_cup_aligns_with_its_fea(tmp_path):
    import json

    from vtkmodules.util.numpy_support import vtk_to_numpy

    from thermocarve.filters.mesh_comparison import compare_meshes
    from thermocarve.filters.pipeline import reconstruct
    from thermocarve.simulation.scan_simulator import SimulationSettings, simulate_scan

    simulate_scan(tmp_path, kind="cup", settings=SimulationSettings(noise=0.1))
    mesh, _ = reconstruct(tmp_path, level=8)
    fea = read_fea(tmp_path / "fea_nominal.vtu")
    result = compare_meshes(mesh, fea)
    T = np.array(result.summary["registration"]["transform"])
    # outer-wall vertices of the hull (observed, 10..45 mm up the wall) against the FEA surface
    m_pts = vtk_to_numpy(mesh.GetPoints().GetData()).astype(float)
    observed = vtk_to_numpy(mesh.GetPointData().GetArray("Observed")).astype(bool)
    in_fea = m_pts @ T[:3, :3].T + T[:3, 3]
    r = np.hypot(in_fea[:, 0], in_fea[:, 1])
    wall = observed & (in_fea[:, 2] > 10) & (in_fea[:, 2] < 45) & (r > 55)
    assert wall.sum() > 500
    f_pts, f_tris = polydata_arrays(outer_surface(fea))
    d, _, _ = closest_point_distances(in_fea[wall], f_pts, f_tris)
    assert np.sqrt(np.mean(d**2)) <= 1.0
    # against the simulator's truth: the recovered pose is within a millimetre
    truth = json.loads((tmp_path / "truth.json").read_text())
    expected = np.linalg.inv(np.array(truth["part_to_world"]))
    probe = m_pts[wall][:200]
    err = np.linalg.norm((probe @ T[:3, :3].T + T[:3, 3]) - (probe @ expected[:3, :3].T + expected[:3, 3]), axis=1)
    assert err.max() < 1.0


def _closed_cylinder(radius=40.0, height=60.0, n=72, m=20):
    """A closed cylinder surface along z (points, triangles): the same upside down."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    z = np.linspace(0, height, m)
    pts = [[radius * np.cos(t), radius * np.sin(t), h] for h in z for t in a] + [[0.0, 0.0, 0.0], [0.0, 0.0, height]]
    tris = []
    for j in range(m - 1):
        for i in range(n):
            p, q = j * n + i, j * n + (i + 1) % n
            tris += [[p, q, q + n], [p, q + n, p + n]]
    bottom, top = len(pts) - 2, len(pts) - 1
    for i in range(n):
        tris += [[bottom, (i + 1) % n, i], [top, (m - 1) * n + i, (m - 1) * n + (i + 1) % n]]
    return np.array(pts), np.array(tris)


def test_an_upside_down_fit_as_good_as_the_right_one_is_called_ambiguous(tmp_path):
    from thermocarve.simulation.cup import DeepDrawnCup

    pts, tris = _closed_cylinder()
    moved = pts @ axis_angle_matrix([1.0, 0.0, 0.0], np.deg2rad(20.0)).T + [5.0, 0.0, 0.0]
    with pytest.warns(RegistrationWarning):
        result = register_meshes(moved, pts, tris)
    amb = result.to_dict()["ambiguity"]
    assert amb is not None and amb["angle_deg"] > 150.0  # upside down fits as well
    # a cup is not the same upside down: no ambiguity
    cpts, quads, fan, _, _ = DeepDrawnCup().fea_mesh()
    ctris = np.vstack([fan, quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    with pytest.warns(RegistrationWarning):
        cup = register_meshes(cpts + [1.0, 2.0, 3.0], cpts, ctris)
    assert cup.to_dict()["ambiguity"] is None


def test_an_ambiguous_automatic_registration_gives_no_verdict():
    from thermocarve.filters.comparison import verdict

    pts, _ = _closed_cylinder()
    summary = {"statistics": {"valid_fraction": 0.9, "valid_points": 1000},
               "registration": {"rms": 0.1, "inlier_fraction": 1.0, "unit_scale": 1.0, "initial": "automatic",
                                "ambiguity": {"rms": 0.11, "best_rms": 0.1, "angle_deg": 180.0}}}
    result = verdict(summary, pts, np.full(len(pts), 40.0), np.eye(4))
    assert not result["given"] and "ambiguous" in result["reasons"][0]
    summary["registration"]["initial"] = "scan placement"
    assert verdict(summary, pts, np.full(len(pts), 40.0), np.eye(4))["given"]


def _square_sheet(n=12):
    """A triangulated square [0, 1]^2 in the plane z = 0."""
    g = np.linspace(0.0, 1.0, n + 1)
    x, y = np.meshgrid(g, g, indexing="ij")
    pts = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    k = np.arange(n * (n + 1)).reshape(n, n + 1)[:, :n].ravel()
    tris = np.concatenate([np.column_stack([k, k + n + 1, k + 1]), np.column_stack([k + 1, k + n + 1, k + n + 2])])
    return pts, tris


def test_closest_points_within_a_radius_are_the_exact_ones_and_the_farther_points_have_none():
    pts, tris = _square_sheet()
    rng = np.random.default_rng(3)
    q = np.column_stack([rng.uniform(-0.5, 1.5, 400), rng.uniform(-0.5, 1.5, 400), rng.uniform(-0.6, 0.6, 400)])
    # the exact closest point of the square: the query clamped onto it
    truth = np.column_stack([np.clip(q[:, 0], 0, 1), np.clip(q[:, 1], 0, 1), np.zeros(len(q))])
    true_dist = np.linalg.norm(q - truth, axis=1)
    d, c, cells = closest_point_distances(q, pts, tris)
    np.testing.assert_allclose(d, true_dist, atol=1e-12)
    np.testing.assert_allclose(c, truth, atol=1e-12)
    radius = 0.3
    near = true_dist <= radius
    assert 50 < near.sum() < 350
    dw, cw, cellsw = closest_point_distances(q, pts, tris, within=radius)
    np.testing.assert_allclose(dw[near], true_dist[near], atol=1e-12)
    np.testing.assert_allclose(cw[near], truth[near], atol=1e-12)
    assert (cellsw[near] >= 0).all()
    assert np.isinf(dw[~near]).all() and np.isnan(cw[~near]).all() and (cellsw[~near] == -1).all()


def test_a_field_mapped_without_the_far_distances_is_the_same_field():
    from thermocarve.filters.comparison import map_field

    pts, tris = _square_sheet()
    field = 2.0 * pts[:, 0] + 3.0 * pts[:, 1]  # linear: its barycentric interpolation is exact
    rng = np.random.default_rng(4)
    q = np.column_stack([rng.uniform(-0.2, 1.2, 300), rng.uniform(-0.2, 1.2, 300), rng.uniform(-0.3, 0.3, 300)])
    foot = np.column_stack([np.clip(q[:, 0], 0, 1), np.clip(q[:, 1], 0, 1)])
    true_dist = np.linalg.norm(q - np.column_stack([foot, np.zeros(len(q))]), axis=1)
    expected = np.where(true_dist <= 0.15, 2.0 * foot[:, 0] + 3.0 * foot[:, 1], np.nan)
    full, dist = map_field(q, pts, tris, field, max_distance=0.15)
    near_only, dist_near = map_field(q, pts, tris, field, max_distance=0.15, distances=False)
    np.testing.assert_allclose(full, expected, atol=1e-12)
    np.testing.assert_array_equal(near_only, full)
    np.testing.assert_allclose(dist, true_dist, atol=1e-12)
    far = true_dist > 0.15
    assert far.sum() > 30 and np.isinf(dist_near[far]).all()
