"""Vertex thermal fusion (thesis eq. 13) against known fields and known occlusion."""
import json

import numpy as np
import pytest
from vtkmodules.util.numpy_support import vtk_to_numpy

from thermocarve.camera import Camera, look_at
from thermocarve.filters.fusion import FusionView, fuse_temperatures
from thermocarve.filters.pipeline import reconstruct
from thermocarve.filters.rasterise import rasterise
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan
from thermocarve.simulation.shapes import Sphere


def _sphere_truth(folder, pts):
    truth = json.loads((folder / "truth.json").read_text())
    M = np.array(truth["part_to_world"])
    sphere = Sphere(center=truth["object"]["center"], radius=truth["object"]["radius"], ambient=truth["ambient"])
    pp = (pts - M[:3, 3]) @ M[:3, :3]
    # the true field at the nearest point of the true surface (radial projection)
    q = sphere.center + (pp - sphere.center) / np.linalg.norm(pp - sphere.center, axis=1, keepdims=True) * sphere.radius
    return sphere.temperature(q)


@pytest.mark.parametrize(("noise", "limit"), [(0.0, 0.05), (0.1, 0.1)])
def test_fused_temperature_rmse(tmp_path, noise, limit):
    rings = [RingSpec(0.0, 340.0, 18), RingSpec(45.0, 340.0, 9)]
    simulate_scan(tmp_path, kind="sphere", settings=SimulationSettings(size=(320, 240), rings=rings, noise=noise, seed=11))
    mesh, summary = reconstruct(tmp_path, level=7)
    pts = vtk_to_numpy(mesh.GetPoints().GetData()).astype(float)
    T = vtk_to_numpy(mesh.GetPointData().GetArray("Temperature"))
    observed = vtk_to_numpy(mesh.GetPointData().GetArray("Observed")).astype(bool)
    truth = _sphere_truth(tmp_path, pts)
    assert observed.mean() > 0.9
    rmse = np.sqrt(np.mean((T[observed] - truth[observed]) ** 2))
    assert rmse <= limit
    assert np.all(np.isnan(T[~observed]))
    count = vtk_to_numpy(mesh.GetPointData().GetArray("ViewCount"))
    assert np.all(count[observed] >= 1) and np.all(count[~observed] == 0)
    mean_time = vtk_to_numpy(mesh.GetPointData().GetArray("MeanTime"))
    assert np.all((mean_time[observed] >= 0) & (mean_time[observed] <= 26 * 20.0))
    assert summary["observed_fraction"] == pytest.approx(observed.mean())


def test_unseen_vertices_are_nan(tmp_path):
    # one horizontal ring: the poles are seen only at grazing angles, which fusion drops
    simulate_scan(tmp_path, kind="sphere", settings=SimulationSettings(size=(160, 120), rings=[RingSpec(0.0, 340.0, 12)], noise=0.0))
    mesh, _ = reconstruct(tmp_path, level=6, min_cosine=0.3)
    normals = vtk_to_numpy(mesh.GetPointData().GetNormals())
    T = vtk_to_numpy(mesh.GetPointData().GetArray("Temperature"))
    polar = np.abs(normals[:, 1]) > 0.97  # world Y is the turntable axis
    assert polar.sum() > 10
    assert np.all(np.isnan(T[polar]))


def _sphere_mesh(centre, radius, res=40):
    from vtkmodules.vtkFiltersSources import vtkSphereSource

    src = vtkSphereSource()
    src.SetCenter(*centre)
    src.SetRadius(radius)
    src.SetThetaResolution(res)
    src.SetPhiResolution(res)
    src.Update()
    poly = src.GetOutput()
    pts = vtk_to_numpy(poly.GetPoints().GetData()).astype(float)
    tris = vtk_to_numpy(poly.GetPolys().GetConnectivityArray()).reshape(-1, 3)
    normals = (pts - centre) / radius
    return pts, tris, normals


def test_hidden_vertices_take_nothing_from_the_occluding_view():
    # sphere A in front of sphere B for camera 1; camera 2 sees both from the side
    a_pts, a_tris, a_n = _sphere_mesh(np.array([0.0, 0.0, 0.0]), 20.0)
    b_pts, b_tris, b_n = _sphere_mesh(np.array([0.0, 0.0, 100.0]), 50.0, res=60)
    pts = np.vstack([a_pts, b_pts])
    tris = np.vstack([a_tris, b_tris + len(a_pts)])
    normals = np.vstack([a_n, b_n])
    K = np.array([[300.0, 0, 159.5], [0, 300.0, 119.5], [0, 0, 1]])
    R1, t1 = look_at([0, 0, -300], [0, 0, 40])
    R2, t2 = look_at([400, 0, 100], [0, 0, 100])
    cam1 = Camera(K=K, R=R1, t=t1, width=320, height=240)
    cam2 = Camera(K=K, R=R2, t=t2, width=320, height=240)
    views = [FusionView(np.full((240, 320), 100.0), cam1, 0.0), FusionView(np.full((240, 320), 0.0), cam2, 20.0)]
    out = fuse_temperatures(pts, tris, normals, views, silhouette_margin=0)
    # which vertices of B does A hide from camera 1? the segment camera->vertex meets sphere A
    c = cam1.center
    d = b_pts - c
    length = np.linalg.norm(d, axis=1)
    d /= length[:, None]
    oc = c - np.array([0.0, 0.0, 0.0])
    bq = d @ oc
    disc = bq * bq - (oc @ oc - 20.0**2)
    s = -bq - np.sqrt(np.maximum(disc, 0))
    hidden = (disc > 0) & (s > 0) & (s < length)
    facing1 = np.einsum("ij,ij->i", b_n, -d) > 0.2
    hidden_facing = hidden & facing1
    assert hidden_facing.sum() > 50
    T = out["Temperature"][len(a_pts):]
    count = out["ViewCount"][len(a_pts):]
    seen_by_2 = count[hidden_facing] > 0
    # hidden from view 1: only view 2 (frame value 0) contributed, or nothing at all
    assert np.all(T[hidden_facing][seen_by_2] == 0.0)
    assert np.all(np.isnan(T[hidden_facing][~seen_by_2]))
    # visible from view 1 and facing it, away from A's shadow: view 1 contributed
    free = ~hidden & facing1 & (np.abs(b_pts[:, 0]) < 5)
    assert free.sum() > 5
    seen_free = np.isfinite(T[free])
    assert seen_free.mean() > 0.5  # (vertices next to an occluding outline are left out on purpose)
    assert np.all(T[free][seen_free] > 0.0)


def test_depth_buffer_of_a_square_is_its_plane():
    # a square at depth 100 filling pixels 10..19: depth exactly 100 there, inf elsewhere
    u = np.array([9.5, 19.5, 19.5, 9.5])
    v = np.array([9.5, 9.5, 19.5, 19.5])
    z = np.full(4, 100.0)
    zbuf, _ = rasterise(u, v, z, np.array([[0, 1, 2], [0, 2, 3]]), 32, 32)
    assert np.allclose(zbuf[10:20, 10:20], 100.0, rtol=1e-12, atol=0)
    assert np.isinf(zbuf[:10]).all() and np.isinf(zbuf[20:]).all()
    assert np.isinf(zbuf[:, :10]).all() and np.isinf(zbuf[:, 20:]).all()


def test_fusion_invalid_input():
    pts = np.zeros((3, 3))
    tris = np.array([[0, 1, 2]])
    cam = Camera(K=np.diag([100.0, 100.0, 1.0]), width=10, height=10)
    view = FusionView(np.zeros((10, 10)), cam)
    cases = [
        ((pts[:, :2], tris, pts, [view]), "points must be"),
        ((pts, tris, pts[:2], [view]), "normals must match"),
        ((pts, np.array([[0, 1, 5]]), pts, [view]), "indices into points"),
        ((pts, tris, pts, []), "at least one view"),
        ((pts, tris, pts, [FusionView(np.zeros((9, 10)), cam)]), "camera's image is 10x10"),
    ]
    for args, message in cases:
        with pytest.raises(ValueError, match=message):
            fuse_temperatures(*args)
    # a negative index, and a caller past fusion's own checks (the coverage of a plan): refused, not read out of bounds
    with pytest.raises(ValueError, match="indices into points"):
        fuse_temperatures(pts, np.array([[0, 1, -1]]), pts, [view])
    from thermocarve.filters.coverage import coverage

    with pytest.raises(ValueError, match="indices into points"):
        coverage(pts, np.array([[0, -1, 2]]), [cam])


def test_rasterised_attribute_is_perspective_correct_and_nearest():
    # a plane tilted in depth, Z = 200 + 0.3 X (camera frame), seen by a pinhole of focal
    # f: along the ray of pixel u its depth is exactly 200 / (1 - 0.3 (u - c) / f), and
    # its X = depth (u - c) / f. A nearer triangle (Z = 50) in front of part of it wins there.
    f, c = 40.0, 15.5
    X = np.array([-60.0, 60.0, 60.0, -60.0])
    Y = np.array([-60.0, -60.0, 60.0, 60.0])
    Z = 200.0 + 0.3 * X
    u, v = f * X / Z + c, f * Y / Z + c
    near_u, near_v = np.array([10.5, 20.5, 10.5]), np.array([10.5, 10.5, 20.5])
    uu, vv, zz = np.concatenate([u, near_u]), np.concatenate([v, near_v]), np.concatenate([Z, [50.0, 50.0, 50.0]])
    xs = np.concatenate([X, (near_u - c) * 50.0 / f])
    tris = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]])
    pu, pv = np.meshgrid(np.arange(32.0), np.arange(32.0))
    exact_z = 200.0 / (1.0 - 0.3 * (pu - c) / f)
    for budget in (4096, 1):  # the batched path and the one-triangle-at-a-time path
        depth, value = rasterise(uu, vv, zz, tris, 32, 32, values=xs, max_pixels_per_triangle=budget)
        in_near = (pu - 10.5 >= 0) & (pv - 10.5 >= 0) & ((pu - 10.5) + (pv - 10.5) <= 10.0)
        far = np.isfinite(depth) & ~in_near
        assert far.sum() > 400
        assert np.allclose(depth[far], exact_z[far], rtol=1e-9)
        assert np.allclose(value[far], exact_z[far] * (pu[far] - c) / f, rtol=1e-9, atol=1e-9)
        assert np.allclose(depth[in_near], 50.0, rtol=1e-12)
        plain, none = rasterise(uu, vv, zz, tris, 32, 32, max_pixels_per_triangle=budget)
        assert none is None and np.allclose(plain, depth, rtol=1e-12)


def test_fusion_defaults_are_one_for_the_api_and_the_filter():
    # a plate A that faces away from the camera (a back face) in front of a plate B that
    # faces it: culling back faces (the default everywhere, right for a closed outward
    # hull) lets the camera see B through A's back. The core function and the VTK
    # filter, both with their defaults, must give the same fusion.
    from vtkmodules.vtkCommonDataModel import vtkMultiBlockDataSet

    from thermocarve.filters.reconstruction_algorithms import FusionFilter
    from thermocarve.vtkglue.arrays import add_array, polydata
    from thermocarve.vtkglue.views import ViewData, view_image

    def plate(z, facing_camera):
        x, y = np.meshgrid(np.linspace(-40, 40, 9), np.linspace(-40, 40, 9))
        pts = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, z)])
        i, j = np.meshgrid(np.arange(8), np.arange(8))
        a = (j * 9 + i).ravel()
        tris = np.vstack([np.column_stack([a, a + 1, a + 10]), np.column_stack([a, a + 10, a + 9])])  # normal +z
        normal = np.array([0.0, 0.0, 1.0])
        if facing_camera:  # the camera is at -z: wind the other way, normal -z
            tris, normal = tris[:, ::-1], -normal
        return pts, tris, np.tile(normal, (len(pts), 1))

    a_pts, a_tris, a_n = plate(0.0, facing_camera=False)
    b_pts, b_tris, b_n = plate(100.0, facing_camera=True)
    pts, tris, normals = np.vstack([a_pts, b_pts]), np.vstack([a_tris, b_tris + len(a_pts)]), np.vstack([a_n, b_n])
    R, t = look_at([0, 0, -300], [0, 0, 50])
    cam = Camera(K=[[300.0, 0, 159.5], [0, 300.0, 119.5], [0, 0, 1]], R=R, t=t, width=320, height=240)
    frame = np.full((240, 320), 50.0, dtype=np.float32)
    core = fuse_temperatures(pts, tris, normals, [FusionView(frame, cam, 0.0)], silhouette_margin=0)
    seen_b = core["Observed"][len(a_pts):]
    assert seen_b.mean() > 0.5 and np.allclose(core["Temperature"][len(a_pts):][seen_b], 50.0)
    mesh = polydata(pts, tris)
    add_array(mesh.GetPointData(), "Normals", normals)
    mesh.GetPointData().SetNormals(mesh.GetPointData().GetArray("Normals"))
    views = vtkMultiBlockDataSet()
    views.SetBlock(0, view_image(ViewData("v0", cam, frame, None, 0.0, 0, "thermal")))
    alg = FusionFilter()
    alg.SetInputDataObject(0, mesh)
    alg.SetInputDataObject(1, views)
    alg.SetSilhouetteMargin(0)
    alg.Update()
    out = alg.GetOutputDataObject(0)
    for name in ("Observed", "Temperature", "ViewCount"):
        assert np.array_equal(vtk_to_numpy(out.GetPointData().GetArray(name)), core[name].astype(vtk_to_numpy(out.GetPointData().GetArray(name)).dtype),
                              equal_nan=name == "Temperature"), name


def test_views_worked_out_side_by_side_give_the_same_fusion(tmp_path, monkeypatch):
    simulate_scan(tmp_path, kind="sphere", settings=SimulationSettings(size=(160, 120), rings=[RingSpec(0.0, 340.0, 9), RingSpec(40.0, 340.0, 5)],
                                                                         cooling_tau=300.0, shot_interval=10.0))
    fused = {}
    for threads in ("1", "3"):
        monkeypatch.setenv("THERMOCARVE_THREADS", threads)
        mesh, summary = reconstruct(tmp_path, level=6)
        fused[threads] = ({name: vtk_to_numpy(mesh.GetPointData().GetArray(name)).copy() for name in ("Temperature", "ViewCount", "WeightSum")},
                          {k: v for k, v in summary["cooling"].items() if k != "fit_s"},  # (fit_s: how long it took)
                          summary["views"], summary["volume"])  # the frames read and their silhouettes made side by side too
    (one, cool_one, *rest_one), (three, cool_three, *rest_three) = fused["1"], fused["3"]
    assert rest_one == rest_three and len(rest_one[0]) == 14
    for name in one:
        assert np.array_equal(one[name], three[name], equal_nan=True), name
    assert cool_one == cool_three and cool_one["model"] == "newton"


def test_the_silhouette_distance_worked_out_on_the_silhouette_s_box_is_opencv_s_on_the_whole_frame():
    """The distance of each pixel to the nearest one outside the mask, worked out on the
    silhouette's box only, is OpenCV's distance transform of the whole frame to the bit:
    silhouettes of every size at every place, touching the frame's edges, none, all."""
    import cv2

    from thermocarve.filters.fusion import _silhouette_distance

    rng = np.random.default_rng(0)
    masks = [np.zeros((48, 64), bool), np.ones((48, 64), bool), np.ones((480, 640), bool)]
    for _ in range(400):
        H, W = rng.integers(8, 300, 2)
        h, w = rng.integers(1, min(H, W) + 1, 2)
        m = np.zeros((H, W), bool)
        y0, x0 = rng.integers(0, H - h + 1), rng.integers(0, W - w + 1)
        blob = rng.random((h, w)) < rng.uniform(0.5, 1.0)
        if rng.random() < 0.7:
            blob = cv2.dilate(blob.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        m[y0 : y0 + h, x0 : x0 + w] = blob
        masks.append(m)
    yy, xx = np.mgrid[:480, :640]
    masks += [(xx - cx) ** 2 + (yy - 240) ** 2 < r * r for cx, r in ((320, 120), (37, 90), (611, 100), (300, 400))]
    for m in masks:
        assert np.array_equal(_silhouette_distance(m), cv2.distanceTransform(m.astype(np.uint8), cv2.DIST_L2, 3))
