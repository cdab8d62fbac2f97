"""The surface stage against exact geometry, the pymeshlab clean-up, and the meshio path
of the FEA reader."""
import numpy as np
import pytest
from vtkmodules.util.numpy_support import vtk_to_numpy

from thermocarve.filters.carving import CarveResult
from thermocarve.filters.surface import clean_mesh, extract_surface, mesh_volume_area, occupancy_image
from thermocarve.vtkglue.arrays import polydata, polydata_arrays

R = 20.0  # voxels


@pytest.fixture(scope="module")
def ball_surface():
    """The surface of a voxelised ball of radius R voxels (spacing 1 mm)."""
    n = 48
    c = (np.arange(n) - (n - 1) / 2.0)
    x, y, z = np.meshgrid(c, c, c, indexing="ij")
    occ = x**2 + y**2 + z**2 <= R**2
    result = CarveResult(occ, np.full(3, c[0]), 1.0, 6, np.zeros(3, int), n)
    return extract_surface(occupancy_image(result))


def _edges_shared_twice(tris):
    e = np.sort(np.vstack([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    return bool(np.all(counts == 2))


def _signed_volume(pts, tris):
    a, b, c = pts[tris[:, 0]], pts[tris[:, 1]], pts[tris[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def test_voxelised_ball_gives_the_sphere(ball_surface):
    pts, tris = polydata_arrays(ball_surface)
    volume, area = mesh_volume_area(ball_surface)
    # the sphere's own volume and area; a surface through a voxel boundary lies within
    # half a voxel of the sphere, so both are within 3/(2R) = 7.5 % at worst; the
    # windowed-sinc smoothing brings them to within 1 % (volume) and 2 % (area)
    assert volume == pytest.approx(4.0 / 3.0 * np.pi * R**3, rel=0.01)
    assert area == pytest.approx(4.0 * np.pi * R**2, rel=0.02)
    # closed (every edge shared by exactly two triangles) and outward (positive signed volume)
    assert _edges_shared_twice(tris)
    assert _signed_volume(pts, tris) == pytest.approx(volume, rel=1e-6)
    # every vertex within half a voxel of the sphere
    r = np.linalg.norm(pts, axis=1)
    assert np.abs(r - R).max() < 0.5  # half a voxel


def test_discrete_mode_gives_the_sphere_too_and_a_bad_mode_is_refused():
    # the labels' flying edges (VTK's discrete filter) of the same voxelised ball: closed,
    # outward, the sphere's volume within 1 %
    n = 48
    c = np.arange(n) - (n - 1) / 2.0
    x, y, z = np.meshgrid(c, c, c, indexing="ij")
    image = occupancy_image(CarveResult(x**2 + y**2 + z**2 <= R**2, np.full(3, c[0]), 1.0, 6, np.zeros(3, int), n))
    mesh = extract_surface(image, mode="discrete")
    pts, tris = polydata_arrays(mesh)
    volume, _ = mesh_volume_area(mesh)
    assert volume == pytest.approx(4.0 / 3.0 * np.pi * R**3, rel=0.01)
    assert _edges_shared_twice(tris) and _signed_volume(pts, tris) > 0
    with pytest.raises(ValueError, match="mode must be"):
        extract_surface(image, mode="marching")


def test_pymeshlab_cleanup_drops_specks_and_keeps_the_shape(ball_surface):
    pts, tris = polydata_arrays(ball_surface)
    # a speck: one small detached triangle far away
    speck = np.array([[100.0, 0, 0], [100.5, 0, 0], [100.0, 0.5, 0]])
    all_pts = np.vstack([pts, speck])
    all_tris = np.vstack([tris, np.array([[0, 1, 2]]) + len(pts)])
    out_pts, out_tris = clean_mesh(all_pts, all_tris, face_budget=2000)
    assert len(out_tris) <= 2000 and np.linalg.norm(out_pts, axis=1).max() < R + 1.0
    assert _edges_shared_twice(out_tris)
    volume, _ = mesh_volume_area(polydata(out_pts, out_tris))
    assert volume == pytest.approx(4.0 / 3.0 * np.pi * R**3, rel=0.02)


def test_fea_through_meshio_keeps_point_and_cell_data(tmp_path):
    # a Gmsh file written by meshio itself: its point temperature becomes the prediction,
    # its cell strain reaches the points (the mean of the cells around each)
    import meshio

    from thermocarve.readers import kind_of
    from thermocarve.readers.fea import read_fea_result

    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]])
    mesh = meshio.Mesh(pts, [("triangle", np.array([[0, 1, 2], [1, 3, 2]]))], point_data={"Temperature": np.array([20.0, 30.0, 40.0, 50.0])},
                       cell_data={"EffectivePlasticStrain": [np.array([0.1, 0.3])]})
    path = tmp_path / "plate.msh"
    mesh.write(path, file_format="gmsh")
    assert kind_of(path) == "fea"
    with pytest.warns(UserWarning, match="taken as degrees Celsius"):
        result = read_fea_result(path)
    data = result.data
    assert result.metadata["format"] == "meshio" and data.GetNumberOfCells() == 2
    assert np.allclose(vtk_to_numpy(data.GetPointData().GetArray("PredictedTemperature")), [20.0, 30.0, 40.0, 50.0])
    assert np.allclose(vtk_to_numpy(data.GetCellData().GetArray("EffectivePlasticStrain")), [0.1, 0.3])
    # vertex 0 is in the first cell only, vertex 1 in both
    strain = vtk_to_numpy(data.GetPointData().GetArray("EffectivePlasticStrain"))
    assert strain[0] == pytest.approx(0.1) and strain[1] == pytest.approx(0.2)


def test_surface_is_the_same_on_any_number_of_threads(monkeypatch):
    # VTK's own threads (where this VTK's filters give the same bits on any number)
    n = 64
    c = np.arange(n) - (n - 1) / 2.0
    x, y, z = np.meshgrid(c, c, c, indexing="ij")
    occ = ((np.sqrt(x**2 + y**2) - 16.0) ** 2 + z**2 <= 7.0**2) | (x**2 + (y - 10) ** 2 + z**2 <= 9.0**2)
    image = occupancy_image(CarveResult(occ, np.full(3, c[0]), 1.0, 6, np.zeros(3, int), n))
    surfaces = []
    for threads in ("1", "2"):
        monkeypatch.setenv("THERMOCARVE_THREADS", threads)
        mesh = extract_surface(image)
        surfaces.append([vtk_to_numpy(a).copy() for a in (mesh.GetPoints().GetData(), mesh.GetPointData().GetNormals(), mesh.GetPolys().GetConnectivityArray())])
    assert len(surfaces[0][0]) > 5000
    for a, b in zip(*surfaces):
        assert np.array_equal(a, b)
