"""The compiled kernels: built by the install, and bit for bit their numpy references."""
import numpy as np
import pytest
from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkImageData
from vtkmodules.vtkFiltersCore import vtkFlyingEdges3D

from thermocarve import kernels
from thermocarve.filters import fusion
from thermocarve.filters import rasterise as raster
from thermocarve.filters.carving import bounds_from_cameras, octree_carve
from thermocarve.filters.cooling import Observations, compensate_newton
from thermocarve.filters.fusion import FusionView, fuse_temperatures
from thermocarve.filters.pipeline import reconstruct
from thermocarve.filters.surface import _normals_style, _signed_volume, point_normals, smooth_windowed_sinc
from thermocarve.scan import load_scan
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan
from thermocarve.vtkglue.arrays import polydata, polydata_arrays


def test_the_compiled_kernels_are_built_and_can_be_turned_off(monkeypatch):
    # the install builds them (a C compiler is part of the set-up): the suite runs the
    # compiled paths, and the numpy ones wherever a test turns them off
    assert kernels.available(), "thermocarve/_ckernels.c was not built: pip install -e . (needs a C compiler)"
    monkeypatch.setenv("THERMOCARVE_KERNELS", "numpy")
    assert not kernels.available() and kernels.library() is None


def _lat_long_sphere(radius, n_lon, n_lat):
    lon, lat = np.meshgrid(np.linspace(0, 2 * np.pi, n_lon, endpoint=False), np.linspace(-np.pi / 2, np.pi / 2, n_lat))
    pts = radius * np.column_stack([(np.cos(lat) * np.cos(lon)).ravel(), (np.cos(lat) * np.sin(lon)).ravel(), np.sin(lat).ravel()])
    i, j = np.meshgrid(np.arange(n_lat - 1), np.arange(n_lon), indexing="ij")
    a, b = i * n_lon + j, i * n_lon + (j + 1) % n_lon
    c, d = a + n_lon, b + n_lon
    tris = np.concatenate([np.column_stack([a.ravel(), b.ravel(), d.ravel()]), np.column_stack([a.ravel(), d.ravel(), c.ravel()])])
    return pts, tris


def _scene(rng, n_tri):
    # triangles of every size: sub-pixel ones, ones larger than the image, some behind
    # the camera, some with a vertex that does not project (NaN, infinite), in both windings
    n = 3 * n_tri
    u = rng.uniform(-40, 100, n)
    v = rng.uniform(-40, 90, n)
    scale = rng.choice([0.3, 3.0, 30.0, 300.0], n_tri).repeat(3)
    centre_u, centre_v = rng.uniform(-10, 70, n_tri).repeat(3), rng.uniform(-10, 60, n_tri).repeat(3)
    u = centre_u + (u - 30) / 140 * scale
    v = centre_v + (v - 25) / 130 * scale
    z = rng.uniform(50, 200, n)
    z[rng.random(n) < 0.02] = -5.0
    u[rng.random(n) < 0.01] = np.nan
    v[rng.random(n) < 0.01] = np.inf  # (one that does not project at all: infinite)
    u[rng.random(n) < 0.005] = -np.inf
    values = rng.normal(30, 10, n)
    tris = np.arange(n).reshape(-1, 3)
    return u, v, z, tris, values


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_compiled_rasteriser_gives_the_numpy_bits(seed):
    lib = kernels.library()
    assert lib is not None
    u, v, z, tris, values = _scene(np.random.default_rng(seed), 3000)
    # a closed mesh too: its triangles meet on edges, where fragments of equal depth tie
    pts, mesh_tris = _lat_long_sphere(40.0, 60, 30)
    f = 50.0
    mz = pts[:, 2] + 150.0
    cases = [(u, v, z, tris, values), (f * pts[:, 0] / mz + 40, f * pts[:, 1] / mz + 30, mz, mesh_tris, pts[:, 0].copy())]
    for uu, vv, zz, tt, vals in cases:
        for cull in (False, True):
            for budget in (4096, 40, 1):
                for with_values in (False, True):
                    a = raster._rasterise_numpy(uu, vv, zz, tt, 80, 60, vals if with_values else None, cull, budget)
                    b = raster._rasterise_compiled(lib, uu, vv, zz, tt, 80, 60, vals if with_values else None, cull, budget)
                    assert np.isfinite(a[0]).sum() > 500
                    assert np.array_equal(a[0], b[0], equal_nan=True)
                    if with_values:
                        assert np.array_equal(a[1], b[1], equal_nan=True)
                    else:
                        assert a[1] is None and b[1] is None


def test_rasteriser_rejects_indices_outside_the_vertices():
    u = v = z = np.ones(3)
    with pytest.raises(ValueError, match="must index"):
        raster.rasterise(u, v, z, np.array([[0, 1, 3]]), 8, 8)


def test_compiled_depth_steps_give_the_numpy_bits():
    lib = kernels.library()
    rng = np.random.default_rng(5)
    u, v, z, tris, _ = _scene(rng, 2000)
    zbuf, _ = raster.rasterise(u, v, z, tris, 80, 60)
    zbuf[rng.random(zbuf.shape) < 0.01] = np.nan  # what no rasteriser gives, yet both must agree on
    for jump in (0.5, 8.0, 100.0):
        a = fusion._depth_steps_numpy(zbuf, 60.0, jump)
        b = fusion._depth_steps_compiled(lib, zbuf, 60.0, jump)
        assert 0 < a.sum() < a.size and np.array_equal(a, b)


@pytest.fixture(scope="module")
def small_scan(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sphere")
    simulate_scan(folder, kind="sphere", settings=SimulationSettings(size=(200, 150), rings=[RingSpec(0.0, 315.0, 8)], noise=0.2))
    scan = load_scan(folder)
    mesh, _ = reconstruct(scan, level=6)
    pts, tris = polydata_arrays(mesh)
    nrm = vtk_to_numpy(mesh.GetPointData().GetNormals()).astype(np.float64)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    return scan, pts, tris, nrm


@pytest.mark.parametrize("options", [{}, {"two_sided": True, "min_cosine": 0.3}, {"depth_tolerance": 0.5, "occlusion_margin": 0.0, "silhouette_margin": 0.0},
                                     {"border_margin": 7.5, "silhouette_margin": 3.2, "occlusion_margin": 2.5}])
def test_compiled_fusion_gives_the_numpy_temperatures_to_the_bit(small_scan, monkeypatch, options):
    scan, pts, tris, nrm = small_scan
    views = []
    for i, v in enumerate(scan.views):
        frame = scan.frame(v).astype(np.float32 if i % 2 else np.float64)
        if i == 3:
            frame = frame.copy()
            frame[40:60, 80:120] = np.nan  # samples that are not finite are dropped
        views.append(FusionView(frame, scan.camera(v), float(i), scan.mask(v)))
    compiled = fuse_temperatures(pts, tris, nrm, views, **options)
    monkeypatch.setenv("THERMOCARVE_KERNELS", "numpy")
    reference = fuse_temperatures(pts, tris, nrm, views, **options)
    assert 0.3 < reference["Observed"].mean() < 1.0
    for name, values in reference.items():
        assert np.array_equal(values, compiled[name], equal_nan=True), name


@pytest.mark.filterwarnings("ignore::thermocarve.filters.carving.CarvingWarning")  # (keeping what no view sees reaches the bounds)
@pytest.mark.parametrize(("tolerance", "outside_image"), [(1, "auto"), (3, "keep"), (2, "carve")])
def test_compiled_carving_takes_the_numpy_decisions(small_scan, monkeypatch, tolerance, outside_image):
    # not only the same hull: the same cubes decided at every level (the statistics)
    scan = small_scan[0]
    masks = [scan.mask(v) for v in scan.views]
    vs, us = np.nonzero(masks[2])
    masks[2] = masks[2].copy()
    masks[2][vs.min() : vs.min() + 25, :] = False  # a bite out of one silhouette
    cams = [scan.camera(v) for v in scan.views]
    compiled = octree_carve(masks, cams, scan.bounds, max_level=7, tolerance=tolerance, outside_image=outside_image, record_tree=True)
    compiled_bounds = bounds_from_cameras(cams, masks)  # (its leaves: only whole cubes outside a silhouette go)
    compiled_one_level = octree_carve(masks, cams, scan.bounds, max_level=5, start_level=5, tolerance=tolerance, outside_image=outside_image)
    monkeypatch.setenv("THERMOCARVE_KERNELS", "numpy")
    reference = octree_carve(masks, cams, scan.bounds, max_level=7, tolerance=tolerance, outside_image=outside_image, record_tree=True)
    assert reference.stats == compiled.stats
    for (level, status), (level_c, status_c) in zip(reference.tree["levels"], compiled.tree["levels"], strict=True):
        assert level == level_c and np.array_equal(status, status_c), level
    assert np.array_equal(reference.occupancy, compiled.occupancy) and reference.n_voxels > 10_000
    assert bounds_from_cameras(cams, masks) == compiled_bounds
    one_level = octree_carve(masks, cams, scan.bounds, max_level=5, start_level=5, tolerance=tolerance, outside_image=outside_image)
    assert one_level.stats == compiled_one_level.stats and np.array_equal(one_level.occupancy, compiled_one_level.occupancy)


@pytest.mark.parametrize("per_view", [3000, 16000])  # (the second: more samples than the fit searches on)
def test_compiled_newton_fit_gives_the_numpy_bits(monkeypatch, per_view):
    rng = np.random.default_rng(per_view)
    n = 20000
    theta = rng.uniform(5, 60, n)
    obs = Observations()
    for i in range(14):
        t = 20.0 * i
        nodes = np.sort(rng.choice(n, per_view, replace=False))
        obs.add(t, nodes, 22.0 + theta[nodes] * np.exp(-t / 240.0) + rng.normal(0, 0.2, per_view), rng.uniform(0.2, 1.0, per_view))
    compiled, fit = compensate_newton(obs, n, ambient=22.0)
    monkeypatch.setenv("THERMOCARVE_KERNELS", "numpy")
    reference, ref_fit = compensate_newton(obs, n, ambient=22.0)
    assert abs(ref_fit["tau_s"] / 240.0 - 1) < 0.05
    assert ref_fit == fit and np.array_equal(reference, compiled, equal_nan=True)


def test_compiled_signed_volume_gives_the_numpy_sum_and_the_orientation(monkeypatch):
    # the unit corner tetrahedron, its faces wound outwards: +1/6; shifted, the same
    tet = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    pts, tris = _lat_long_sphere(2.0, 80, 60)
    meshes = [polydata(tet + [3.0, -1.0, 2.0], faces), polydata(tet, faces[:, ::-1].copy()), polydata(pts, tris), polydata(pts, tris[:, ::-1].copy())]
    compiled = [_signed_volume(m) for m in meshes]
    monkeypatch.setenv("THERMOCARVE_KERNELS", "numpy")
    reference = [_signed_volume(m) for m in meshes]
    assert compiled[:2] == pytest.approx([1 / 6, -1 / 6], rel=1e-12)
    # a polyhedron inscribed in the ball of radius 2, either way round
    assert 0.97 * 4 / 3 * np.pi * 8 < abs(compiled[2]) < 4 / 3 * np.pi * 8 and compiled[3] == pytest.approx(-compiled[2], rel=1e-12)
    assert compiled == pytest.approx(reference, rel=1e-12)


def test_compiled_volume_and_area_are_vtk_mass_properties(monkeypatch):
    from vtkmodules.vtkFiltersCore import vtkMassProperties

    from thermocarve.filters.surface import mesh_volume_area

    # the unit corner tetrahedron: volume 1/6, area 3/2 + sqrt(3)/2, whichever way its faces wind
    tet = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    for f in (faces, faces[:, ::-1].copy()):
        assert mesh_volume_area(polydata(tet + [3.0, -1.0, 2.0], f)) == pytest.approx((1 / 6, 1.5 + np.sqrt(3) / 2), rel=1e-12)
    pts, tris = _lat_long_sphere(2.0, 80, 60)
    meshes = [polydata(pts, tris), _blob_surface()]
    compiled = [mesh_volume_area(m) for m in meshes]
    for m, got in zip(meshes, compiled):
        mp = vtkMassProperties()
        mp.SetInputData(m)
        mp.Update()
        assert got == pytest.approx((mp.GetVolume(), mp.GetSurfaceArea()), rel=1e-10)
    monkeypatch.setenv("THERMOCARVE_KERNELS", "numpy")
    np.testing.assert_allclose([mesh_volume_area(m) for m in meshes], compiled, rtol=1e-10, atol=0)


def _blob_surface():
    # flying edges of an occupancy with convex and concave parts and a through-hole (a
    # torus-like ring beside a ball): float32 points, triangles only, closed
    z, y, x = np.mgrid[0:40, 0:44, 0:48].astype(float)
    ball = (x - 14) ** 2 + (y - 22) ** 2 + (z - 20) ** 2 < 11.5**2
    ring = ((np.hypot(x - 33, y - 22) - 8.0) ** 2 + (z - 20) ** 2) < 3.6**2
    occ = (ball | ring).astype(np.uint8)
    image = vtkImageData()
    image.SetDimensions(48, 44, 40)
    arr = numpy_to_vtk(occ.ravel(), deep=True)
    arr.SetName("Occupancy")
    image.GetPointData().SetScalars(arr)
    fe = vtkFlyingEdges3D()
    fe.SetInputData(image)
    fe.SetValue(0, 0.5)
    fe.ComputeNormalsOff()
    fe.ComputeScalarsOff()
    fe.Update()
    return fe.GetOutput()


def _open_and_non_manifold_mesh():
    # a bumpy square sheet (boundary edges, four corners at 90 degrees) with a fin of three
    # triangles standing on one of its inner edges (an edge of three triangles: non-manifold),
    # double-precision points
    n = 12
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    pts = np.column_stack([i.ravel(), j.ravel(), 0.3 * np.sin(i.ravel()) * np.cos(0.7 * j.ravel())]).astype(float)
    a = (i[:-1, :-1] * n + j[:-1, :-1]).ravel()
    tris = np.concatenate([np.column_stack([a, a + n, a + n + 1]), np.column_stack([a, a + n + 1, a + 1])])
    edge = (5 * n + 5, 6 * n + 6)  # a diagonal of the sheet, shared by two of its triangles
    top = len(pts)
    pts = np.vstack([pts, [[5.5, 5.5, 2.0], [6.5, 6.5, 2.5]]])
    tris = np.vstack([tris, [[edge[0], edge[1], top], [edge[1], top + 1, top]]])
    return polydata(pts, tris)


@pytest.mark.parametrize(("iterations", "passband"), [(20, 0.1), (1, 0.1), (2, 0.05), (7, 0.5), (33, 0.01)])
def test_compiled_smoothing_gives_the_vtk_filters_bits(iterations, passband):
    # the reference is VTK's own vtkWindowedSincPolyDataFilter (the running VTK's window:
    # Hamming in 9.2, Nuttall from 9.3): closed float32 surfaces of flying edges, an open,
    # non-manifold double-precision sheet, and a lat-long sphere whose poles have more
    # incident edges than a stencil's count holds
    pole_pts, pole_tris = _lat_long_sphere(3.0, 150, 20)
    for mesh in (_blob_surface(), _open_and_non_manifold_mesh(), polydata(pole_pts, pole_tris)):
        compiled = smooth_windowed_sinc(mesh, iterations, passband)
        reference = smooth_windowed_sinc(mesh, iterations, passband, compiled=False)
        a, b = (vtk_to_numpy(m.GetPoints().GetData()) for m in (compiled, reference))
        x = vtk_to_numpy(mesh.GetPoints().GetData())
        assert a.dtype == b.dtype == x.dtype and not np.array_equal(a, x)
        assert np.array_equal(a, b)
        assert compiled.GetNumberOfCells() == mesh.GetNumberOfCells()


def test_smoothing_falls_back_to_vtk_for_other_cells(monkeypatch):
    # a mesh with a line cell is not the kernel's: VTK's filter smooths it (the line's
    # points as polylines), and the compiled library is not needed for it
    mesh = _open_and_non_manifold_mesh()
    lines = vtkCellArray()
    lines.InsertNextCell(3, [0, 1, 2])
    mesh.SetLines(lines)
    a = smooth_windowed_sinc(mesh, 10, 0.1)
    monkeypatch.setenv("THERMOCARVE_KERNELS", "numpy")
    b = smooth_windowed_sinc(mesh, 10, 0.1)
    assert a.GetNumberOfLines() == 1 and np.array_equal(vtk_to_numpy(a.GetPoints().GetData()), vtk_to_numpy(b.GetPoints().GetData()))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_depth_edges_on_the_covered_box_equal_those_of_the_whole_image(seed):
    # worked out on the covered box only, the same pixels as on the whole image: scenes
    # that cross the border, one small object, and nothing at all
    rng = np.random.default_rng(seed)
    u, v, z, tris, _ = _scene(rng, 600)
    small = (u - 20) * 0.05 + 40, (v - 20) * 0.05 + 30
    for uu, vv in ((u, v), small):
        zbuf, _ = raster.rasterise(uu, vv, z, tris, 80, 60)
        for radius in (0, 2, 5):
            a = fusion._depth_edges(zbuf, 60.0, radius)
            assert a.any() and np.array_equal(a, fusion._depth_edges(zbuf, 60.0, radius, crop=False))
    empty = np.full((60, 80), np.inf)
    assert not fusion._depth_edges(empty, 60.0, 2).any()


def test_compiled_normals_give_the_vtk_filters_bits():
    # the reference is VTK's vtkPolyDataNormals (Splitting, Consistency and AutoOrient
    # off), whose arithmetic changed in 9.3: the kernel finds which and matches it
    assert _normals_style() is not None
    pole_pts, pole_tris = _lat_long_sphere(3.0, 150, 20)
    meshes = [smooth_windowed_sinc(_blob_surface(), 20, 0.1), _blob_surface(), _open_and_non_manifold_mesh(), polydata(pole_pts, pole_tris)]
    for mesh in meshes:
        compiled = point_normals(mesh)
        reference = point_normals(mesh, compiled=False)
        a, b = (vtk_to_numpy(m.GetPointData().GetNormals()) for m in (compiled, reference))
        assert a.dtype == b.dtype == np.float32 and a.shape == (mesh.GetNumberOfPoints(), 3)
        assert np.array_equal(a, b)
        assert compiled.GetNumberOfCells() == mesh.GetNumberOfCells()
    # unit outward normals of the sphere (its triangles wind outwards): along the radius
    n = vtk_to_numpy(point_normals(meshes[3]).GetPointData().GetNormals())
    inner = np.abs(pole_pts[:, 2]) < 2.9  # (the rings next to the poles lean on their thin triangles)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-6)
    assert np.min(np.einsum("ij,ij->i", n[inner], pole_pts[inner] / 3.0)) > 0.99


def test_the_corner_fit_kernel_gives_numpy_s_normal_equations_and_fit(monkeypatch):
    # the blurred-corner model's normal equations of random problems (the blur below its
    # floor, zero and negative included) by the kernel and by numpy's model and products:
    # the same to rounding; the batched fit on rendered corners: the same corners
    from scipy.special import erf

    from thermocarve.calibration.subpixel import _normal_equations, fit_blurred_corners

    rng = np.random.default_rng(4)
    P, n = 40, 121
    x, y = rng.uniform(0, 20, (P, n)), rng.uniform(0, 20, (P, n))
    z = rng.normal(100, 30, (P, n))
    u, v = rng.uniform(8, 12, P), rng.uniform(8, 12, P)
    p = np.column_stack([u + 0.3, v - 0.2, rng.uniform(0, 3, P), rng.uniform(0, 3, P), rng.choice([0.0, 0.1, 1.3, -2.0], P),
                         rng.normal(100, 5, P), rng.normal(40, 5, P), rng.normal(0, 1, P), rng.normal(0, 1, P)])
    compiled = _normal_equations(kernels.library(), p, x, y, z, u, v)
    reference = _normal_equations(None, p, x, y, z, u, v)
    for a, b in zip(compiled, reference):
        assert a.shape == b.shape
        np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11 * np.abs(b).max())
    yy, xx = np.mgrid[0:120, 0:160].astype(float)
    image, starts, e1s, e2s = 100.0 + 0.05 * xx + rng.normal(0, 0.5, xx.shape), [], [], []
    for k, (cu, cv) in enumerate([(40.3, 50.7), (110.55, 48.2), (70.25, 90.4)]):
        a1, a2 = 0.2 + 0.1 * k, 1.75 - 0.05 * k
        d1, d2 = (xx - cu) * np.cos(a1) + (yy - cv) * np.sin(a1), (xx - cu) * np.cos(a2) + (yy - cv) * np.sin(a2)
        image += ((np.abs(xx - cu) < 25) & (np.abs(yy - cv) < 25)) * 60.0 * erf(d1 / (np.sqrt(2) * 1.3)) * erf(d2 / (np.sqrt(2) * 1.3))
        starts.append((cu + 0.6, cv - 0.5))
        e1s.append((-np.sin(a1), np.cos(a1)))
        e2s.append((-np.sin(a2), np.cos(a2)))
    fast = fit_blurred_corners(image, starts, 9, e1s, e2s)
    monkeypatch.setenv("THERMOCARVE_KERNELS", "numpy")
    slow = fit_blurred_corners(image, starts, 9, e1s, e2s)
    assert np.isfinite(fast).all()
    np.testing.assert_allclose(fast[:, :2], slow[:, :2], rtol=0, atol=1e-7)
    np.testing.assert_allclose(fast[:, 2], slow[:, 2], rtol=1e-7)


def _vtk_closest(points, triangles, queries):
    from vtkmodules.vtkCommonCore import mutable
    from vtkmodules.vtkCommonDataModel import vtkStaticCellLocator

    loc = vtkStaticCellLocator()
    loc.SetDataSet(polydata(points, triangles))
    loc.BuildLocator()
    c, cell, sub, d2 = [0.0, 0.0, 0.0], mutable(0), mutable(0), mutable(0.0)
    dist, closest = np.empty(len(queries)), np.empty((len(queries), 3))
    for i, x in enumerate(queries):
        loc.FindClosestPoint(x.tolist(), c, cell, sub, d2)
        dist[i], closest[i] = np.sqrt(float(d2)), c
    return dist, closest


def _bumpy_sheet(n=30):
    g = np.linspace(0.0, 50.0, n)
    x, y = np.meshgrid(g, g, indexing="ij")
    pts = np.column_stack([x.ravel(), y.ravel(), (4.0 * np.sin(x / 7.0) * np.cos(y / 9.0)).ravel()])
    k = np.arange(n * (n - 1)).reshape(n - 1, n)[:, : n - 1].ravel()
    return pts, np.concatenate([np.column_stack([k, k + n, k + 1]), np.column_stack([k + 1, k + n, k + n + 1])])


def test_compiled_closest_points_are_vtk_cell_locators(monkeypatch):
    from thermocarve.filters.nearest import TriangleLocator

    rng = np.random.default_rng(11)
    # closed with degenerate triangles at its poles; an open sheet; flying edges' blob (a hole, concave parts)
    meshes = [_lat_long_sphere(20.0, 60, 40), _bumpy_sheet(), polydata_arrays(_blob_surface())]
    for pts, tris in meshes:
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        span = float((hi - lo).max())
        queries = np.vstack([rng.uniform(lo - (hi - lo), hi + (hi - lo), (300, 3)),  # about it and far outside it
                             pts[rng.choice(len(pts), 300)] + rng.normal(0.0, 0.02 * span, (300, 3))])  # near its surface
        ref_d, ref_c = _vtk_closest(pts, tris, queries)
        locator = TriangleLocator(pts, tris)
        assert locator.compiled
        d, c, cells = locator.query(queries)
        np.testing.assert_allclose(d, ref_d, rtol=0, atol=1e-9 * span)
        np.testing.assert_allclose(c, ref_c, rtol=0, atol=1e-7 * span)
        # the cell holds the closest point: its distance to that triangle is the distance
        a, b, e = (pts[tris[cells, i]] for i in range(3))
        normal = np.cross(b - a, e - a)
        on_plane = np.abs(np.einsum("ij,ij->i", c - a, normal)) <= 1e-9 * span * np.linalg.norm(normal, axis=1) + 1e-12
        assert on_plane.all()
        radius = 0.05 * span
        dw, cw, cellsw = locator.query(queries, within=radius)
        clear = np.abs(ref_d - radius) > 1e-9 * span
        assert np.array_equal(np.isfinite(dw)[clear], (ref_d <= radius)[clear])
        near = np.isfinite(dw)
        np.testing.assert_allclose(dw[near], ref_d[near], rtol=0, atol=1e-9 * span)
        assert np.isnan(cw[~near]).all() and (cellsw[~near] == -1).all()
    monkeypatch.setenv("THERMOCARVE_KERNELS", "numpy")
    pts, tris = meshes[1]
    fallback = TriangleLocator(pts, tris)
    assert not fallback.compiled
    np.testing.assert_array_equal(fallback.query(queries[:50])[0], _vtk_closest(pts, tris, queries[:50])[0])


def test_icp_on_the_compiled_locator_is_vtks_icp(monkeypatch):
    from thermocarve.camera import axis_angle_matrix
    from thermocarve.filters.nearest import TriangleLocator
    from thermocarve.filters.registration import _icp

    pts, tris = polydata_arrays(_blob_surface())
    rng = np.random.default_rng(12)
    src = pts[rng.choice(len(pts), 2500, replace=False)]
    start = np.eye(4)
    start[:3, :3] = axis_angle_matrix(np.array([0.3, 1.0, 0.2]) / np.linalg.norm([0.3, 1.0, 0.2]), np.deg2rad(4.0))
    start[:3, 3] = [0.8, -0.5, 0.3]
    locator = TriangleLocator(pts, tris)
    monkeypatch.setenv("THERMOCARVE_KERNELS", "numpy")
    vtk_only = TriangleLocator(pts, tris)  # VTK's locator, and so VTK's ICP
    monkeypatch.delenv("THERMOCARVE_KERNELS")
    assert locator.compiled and not vtk_only.compiled
    for steps in (1, 5, 60):
        ours = _icp(src, locator, start, steps)
        theirs = _icp(src, vtk_only, start, steps)
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9)
    # and it undoes the start: the blob's own points come back onto it
    moved = src @ ours[:3, :3].T + ours[:3, 3]
    assert np.sqrt(np.mean(locator.query(moved)[0] ** 2)) < 0.05


def test_the_corner_model_kernel_gives_numpy_s_residuals_derivatives_and_fit(monkeypatch):
    # one corner's residuals and derivatives as MINPACK's callbacks get them, by the kernel
    # and by numpy's model (the blur below its floor, zero and negative included): the same
    # to rounding; MINPACK's fit of rendered corners (known places) with each: the same corner
    from scipy.special import erf

    from thermocarve.calibration.subpixel import _corner_callbacks, fit_blurred_corner

    rng = np.random.default_rng(5)
    n = 121
    for sig in (0.0, 0.1, 1.3, -2.0):
        x, y = rng.uniform(0, 20, (1, n)), rng.uniform(0, 20, (1, n))
        z, u, v = rng.normal(100, 30, n), rng.uniform(8, 12), rng.uniform(8, 12)
        p = np.array([u + 0.3, v - 0.2, rng.uniform(0, 3), rng.uniform(0, 3), sig, rng.normal(100, 5), rng.normal(40, 5), rng.normal(0, 1), rng.normal(0, 1)])
        fast, slow = _corner_callbacks(kernels.library(), x, y, z, u, v), _corner_callbacks(None, x, y, z, u, v)
        for a, b, shape in ((fast[0](p), slow[0](p), (n,)), (fast[1](p), slow[1](p), (9, n))):
            assert a.shape == b.shape == shape
            np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11 * np.abs(b).max())
    yy, xx = np.mgrid[0:120, 0:160].astype(float)
    image, truth, e1s, e2s = 100.0 + 0.05 * xx + rng.normal(0, 0.5, xx.shape), [(40.3, 50.7), (110.55, 48.2), (70.25, 90.4)], [], []
    for k, (cu, cv) in enumerate(truth):
        a1, a2 = 0.2 + 0.1 * k, 1.75 - 0.05 * k
        d1, d2 = (xx - cu) * np.cos(a1) + (yy - cv) * np.sin(a1), (xx - cu) * np.cos(a2) + (yy - cv) * np.sin(a2)
        image += ((np.abs(xx - cu) < 25) & (np.abs(yy - cv) < 25)) * 60.0 * erf(d1 / (np.sqrt(2) * 1.3)) * erf(d2 / (np.sqrt(2) * 1.3))
        e1s.append((-np.sin(a1), np.cos(a1)))
        e2s.append((-np.sin(a2), np.cos(a2)))
    args = [(cu + 0.6, cv - 0.5, 7, e1, e2) for (cu, cv), e1, e2 in zip(truth, e1s, e2s)]
    fast = np.array([fit_blurred_corner(image, *a, return_cost=True) for a in args])
    monkeypatch.setenv("THERMOCARVE_KERNELS", "numpy")
    slow = np.array([fit_blurred_corner(image, *a, return_cost=True) for a in args])
    assert np.abs(fast[:, :2] - truth).max() < 0.02
    np.testing.assert_allclose(fast[:, :2], slow[:, :2], rtol=0, atol=1e-8)
    np.testing.assert_allclose(fast[:, 2], slow[:, 2], rtol=1e-8)


def _fe_volumes(rng):
    """Occupancy volumes (z, y, x) of every kind flying edges meets: noise of any density,
    balls cut by the volume's faces, slabs two points thin, empty and full ones."""
    for _ in range(60):
        shape = tuple(int(n) for n in rng.integers(2, 14, size=3))
        yield rng.random(shape) < rng.uniform(0.05, 0.95)
    for _ in range(20):
        shape = tuple(int(n) for n in rng.integers(3, 30, size=3))
        g = np.indices(shape).astype(float)
        centre = rng.uniform(-0.2, 1.2, 3)[:, None, None, None] * np.array(shape, float)[:, None, None, None]
        yield np.sqrt(((g - centre) ** 2).sum(axis=0)) < rng.uniform(1.0, 12.0)
    yield np.zeros((4, 5, 6), bool)
    yield np.ones((4, 5, 6), bool)
    yield rng.random((2, 9, 11)) < 0.5


def test_flying_edges_gives_vtk_filters_points_and_triangles():
    # the kernel against vtkFlyingEdges3D itself (its reference: the running VTK, 9.2 in
    # ParaView's Python, 9.7 in the PyPI one), on images placed every way VTK places its
    # points: origins, spacings, extents that do not start at 0, rotated directions
    from thermocarve.filters import flying_edges as fe

    assert fe._tables() is not None, "the compiled flying edges did not pass its check against VTK's filter"
    rng = np.random.default_rng(21)
    rotations = [None, (0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0), tuple(np.linalg.qr(rng.normal(size=(3, 3)))[0].ravel())]
    n = 0
    for k, occupied in enumerate(_fe_volumes(rng)):
        placement = {} if k % 4 == 0 else {"origin": tuple(rng.normal(0, 20, 3)), "spacing": tuple(rng.uniform(0.2, 3.0, 3)),
                                           "lo": tuple(int(x) for x in rng.integers(-5, 6, 3)), "direction": rotations[k % 3]}
        image = fe.volume_image(occupied, **placement)
        ours, theirs = fe.flying_edges(image, "Occupancy", 0.5), fe.vtk_flying_edges(image, "Occupancy", 0.5)
        assert fe._same(ours, theirs), (k, occupied.shape, placement)
        n += ours.GetNumberOfCells()
    assert n > 20000  # (the volumes made triangles)
    # any uint8 scalars at any value: the points interpolated as VTK interpolates them
    for k in range(12):
        values = rng.integers(0, 256, size=tuple(int(x) for x in rng.integers(2, 12, size=3))).astype(np.uint8)
        image = fe.volume_image(values, origin=tuple(rng.normal(0, 5, 3)), spacing=tuple(rng.uniform(0.2, 3.0, 3)))
        value = float(rng.uniform(0, 255)) if k % 3 else float(rng.integers(0, 256))  # (a value some scalars equal)
        assert fe._same(fe.flying_edges(image, "Occupancy", value), fe.vtk_flying_edges(image, "Occupancy", value)), (k, value)


def test_flying_edges_leaves_the_kernel_where_it_disagrees_with_vtk(monkeypatch):
    # a case table that is not VTK's fails the check: VTK's filter contours then
    from thermocarve.filters import flying_edges as fe

    image = fe.volume_image(np.random.default_rng(3).random((9, 10, 11)) < 0.5, origin=(1.0, 2.0, 3.0), spacing=(0.5, 0.5, 0.5))
    expected = fe.vtk_flying_edges(image, "Occupancy", 0.5)
    table = bytearray(fe._FE_CASES)
    table[2], table[3] = table[3], table[2]  # case 1's triangle wound the other way
    monkeypatch.setattr(fe, "_FE_CASES", bytes(table))
    fe._tables.cache_clear()
    try:
        assert fe._tables() is None
        assert fe._same(fe.flying_edges(image, "Occupancy", 0.5), expected)
    finally:
        monkeypatch.undo()
        fe._tables.cache_clear()
    assert fe._tables() is not None and fe._same(fe.flying_edges(image, "Occupancy", 0.5), expected)
    # the kernels turned off after the check: VTK's filter
    monkeypatch.setenv("THERMOCARVE_KERNELS", "numpy")
    monkeypatch.setattr(fe, "_compiled", None)  # (not called)
    assert fe._same(fe.flying_edges(image, "Occupancy", 0.5), expected)
