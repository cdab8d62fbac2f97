"""Large parts: the drawn panel, carving that keeps only its octree, the surface from the
boundary band, and the octree as VTK's hyper tree grid."""
import json

import numpy as np
import pytest
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkFiltersCore import vtkCellCenters, vtkFeatureEdges, vtkMassProperties
from vtkmodules.vtkFiltersHyperTree import vtkHyperTreeGridToUnstructuredGrid
from vtkmodules.vtkIOXML import vtkXMLHyperTreeGridReader, vtkXMLUnstructuredGridReader

from thermocarve.filters import carving
from thermocarve.filters.carving import CarvingError, octree_carve
from thermocarve.filters.octree_output import carve_result_from_tree_grid, hyper_tree_grid
from thermocarve.filters.pipeline import reconstruct, reconstruct_to_file
from thermocarve.filters.surface import band_surface, extract_surface, mesh_volume_area, occupancy_image
from thermocarve.materials import adiabatic_temperature_rise
from thermocarve.scan import load_scan
from thermocarve.simulation.panel import DrawnPanel
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan
from thermocarve.vtkglue.arrays import polydata, polydata_arrays


@pytest.fixture(scope="module")
def sphere(tmp_path_factory):
    out = tmp_path_factory.mktemp("sphere")
    simulate_scan(out, kind="sphere", settings=SimulationSettings(size=(320, 240), rings=[RingSpec(0.0, 340.0, 12), RingSpec(40.0, 340.0, 6)]))
    scan = load_scan(out)
    return out, scan, [scan.mask(v) for v in scan.views], [scan.camera(v) for v in scan.views]


@pytest.fixture(scope="module")
def panel_scan(tmp_path_factory):
    out = tmp_path_factory.mktemp("panel")
    settings = SimulationSettings(size=(320, 240), rings=[RingSpec(25.0, 2800.0, 6), RingSpec(55.0, 2800.0, 4)], noise=0.0)
    simulate_scan(out, kind="panel", settings=settings)
    return out


def test_the_panel_is_a_closed_sheet_with_the_strain_of_its_drawn_shape():
    panel = DrawnPanel(spacing=20.0)
    poly = polydata(panel.points, panel.triangles)
    edges = vtkFeatureEdges()
    edges.SetInputData(poly)
    edges.BoundaryEdgesOn()
    edges.NonManifoldEdgesOn()
    edges.FeatureEdgesOff()
    edges.ManifoldEdgesOff()
    edges.Update()
    assert edges.GetOutput().GetNumberOfCells() == 0  # closed and manifold
    mp = vtkMassProperties()
    mp.SetInputData(poly)
    mp.Update()
    # the top is the bottom lifted by the thickness: by Cavalieri the volume is the
    # thickness times the blank's plan area, whatever the drawn shape
    assert mp.GetVolume() == pytest.approx(panel.thickness * panel.length * panel.width, rel=1e-9)
    # on the top, on the bead's crest: no slope, the punch's biaxial 0.04 and the bead's 0.08
    assert panel.strain([[0.0, 0.0, 100.0]])[0] == pytest.approx(0.12, abs=1e-6)
    # on the flange: no strain, the ambient temperature
    assert panel.strain([[590.0, 0.0, 0.0]])[0] == pytest.approx(0.0, abs=1e-12)
    assert panel.temperature([[590.0, 0.0, 0.0]])[0] == pytest.approx(panel.ambient)
    assert panel.temperature([[0.0, 0.0, 100.0]])[0] == pytest.approx(panel.ambient + adiabatic_temperature_rise(0.12, panel.material))


def test_the_panel_scan_shows_the_panel_where_its_corners_project(panel_scan):
    scan = load_scan(panel_scan)
    panel = DrawnPanel()
    truth = json.loads((panel_scan / "truth.json").read_text())
    to_world = np.array(truth["part_to_world"])
    world = panel.points @ to_world[:3, :3].T + to_world[:3, 3]
    for view in scan.views:
        mask = scan.mask(view)
        uv = scan.camera(view).project(world)
        rows, cols = np.nonzero(mask)
        # the silhouette's extent is the projected mesh's, to the pixel centres it covers
        assert abs(cols.min() - np.ceil(uv[:, 0].min())) <= 1 and abs(cols.max() - np.floor(uv[:, 0].max())) <= 1
        assert abs(rows.min() - np.ceil(uv[:, 1].min())) <= 1 and abs(rows.max() - np.floor(uv[:, 1].max())) <= 1
    reader = vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(panel_scan / "fea_nominal.vtu"))
    reader.Update()
    fea = reader.GetOutput()
    predicted = vtk_to_numpy(fea.GetPointData().GetArray("PredictedTemperature"))
    points = vtk_to_numpy(fea.GetPoints().GetData())
    assert np.allclose(predicted, panel.ambient + adiabatic_temperature_rise(panel.strain(points), panel.material))


def test_sparse_carving_is_the_dense_carving_chunk_by_chunk(sphere, monkeypatch):
    _, scan, masks, cams = sphere
    dense = octree_carve(masks, cams, scan.bounds, max_level=7)
    sparse = octree_carve(masks, cams, scan.bounds, max_level=7, dense=False)
    assert sparse.occupancy is None and sparse.volume == dense.volume
    assert np.array_equal(sparse.dense().occupancy, dense.occupancy) and np.array_equal(sparse.dense().offset, dense.offset)
    monkeypatch.setattr(carving, "CHUNK_CUBES", 1000)  # many chunks a level
    chunked = octree_carve(masks, cams, scan.bounds, max_level=7)
    assert np.array_equal(chunked.occupancy, dense.occupancy) and chunked.stats == dense.stats
    with pytest.raises(CarvingError, match="1..12"):
        octree_carve(masks, cams, scan.bounds, max_level=13)


def _sorted_points(poly):
    pts, tris = polydata_arrays(poly)
    return pts[np.lexsort(pts.T[::-1])], tris


@pytest.mark.parametrize("brick", [4, 16, 256])
def test_band_surface_is_flying_edges_of_the_dense_grid(sphere, brick):
    _, scan, masks, cams = sphere
    result = octree_carve(masks, cams, scan.bounds, max_level=7)
    dense = extract_surface(occupancy_image(result), smoothing_iterations=0)
    band = band_surface(result, smoothing_iterations=0, brick=brick)
    a, ta = _sorted_points(dense)
    b, tb = _sorted_points(band)
    assert a.shape == b.shape and len(ta) == len(tb)
    assert np.abs(a - b).max() < 1e-9
    # smoothed: the same mesh, the same volume
    smooth_dense = extract_surface(occupancy_image(result), smoothing_iterations=20)
    smooth_band = band_surface(result, smoothing_iterations=20, brick=brick)
    assert mesh_volume_area(smooth_band) == pytest.approx(mesh_volume_area(smooth_dense), rel=1e-9)


@pytest.mark.parametrize("iterations", [0, 20])
def test_band_surface_by_the_kernel_is_the_one_by_vtks_filter(sphere, iterations, monkeypatch):
    # the bricks contoured by the flying edges kernel and appended as arrays against VTK's
    # filter's pieces and vtkAppendPolyData: the same points (to the bit) and triangles
    from thermocarve.filters import flying_edges

    _, scan, masks, cams = sphere
    result = octree_carve(masks, cams, scan.bounds, max_level=7)
    assert flying_edges.arrays_contourer() is not None
    ours = polydata_arrays(band_surface(result, smoothing_iterations=iterations, brick=16))
    monkeypatch.setattr(flying_edges, "_tables", lambda: None)  # (the kernel's check failed)
    theirs = polydata_arrays(band_surface(result, smoothing_iterations=iterations, brick=16))
    assert len(ours[1]) > 1000 and np.array_equal(ours[0], theirs[0]) and np.array_equal(ours[1], theirs[1])


def test_hyper_tree_grid_holds_the_carved_cubes(sphere, tmp_path):
    _, scan, masks, cams = sphere
    result = octree_carve(masks, cams, scan.bounds, max_level=6, record_tree=True)
    grid = hyper_tree_grid(result)
    assert grid.GetNumberOfLevels() == 7
    from vtkmodules.vtkIOXML import vtkXMLHyperTreeGridWriter

    writer = vtkXMLHyperTreeGridWriter()
    writer.SetFileName(str(tmp_path / "hull.htg"))
    writer.SetInputData(grid)
    assert writer.Write() == 1
    reader = vtkXMLHyperTreeGridReader()
    reader.SetFileName(str(tmp_path / "hull.htg"))
    reader.Update()
    for g in (grid, reader.GetOutput()):
        cells = vtkHyperTreeGridToUnstructuredGrid()
        cells.SetInputData(g)
        cells.Update()
        ug = cells.GetOutput()
        occupied = vtk_to_numpy(ug.GetCellData().GetArray("Occupancy")) == 1
        assert occupied.all()  # the outside leaves are masked
        volume = sum(np.prod(np.diff(np.reshape(ug.GetCell(i).GetBounds(), (3, 2)), axis=1)) for i in range(ug.GetNumberOfCells()))
        assert volume == pytest.approx(result.volume, rel=1e-9)
        centres = vtkCellCenters()
        centres.SetInputData(ug)
        centres.Update()
        c = vtk_to_numpy(centres.GetOutput().GetPoints().GetData())
        idx = np.floor((c - result.cube_origin) / result.spacing).astype(int)
        assert result.full_occupancy()[idx[:, 0], idx[:, 1], idx[:, 2]].all()
    back = carve_result_from_tree_grid(grid)
    assert back.volume == result.volume and np.array_equal(back.dense().occupancy, result.occupancy)


def test_reconstruction_through_the_octree_equals_the_image_path(sphere, tmp_path):
    folder, *_ = sphere
    mesh_i, s_i = reconstruct(folder, level=7, carving_output="image")
    mesh_t, s_t = reconstruct(folder, level=7, carving_output="hypertreegrid")
    assert s_i["carving_output"] == "vtkImageData" and s_t["carving_output"] == "vtkHyperTreeGrid"
    assert s_i["n_points"] == s_t["n_points"] and s_i["volume"] == pytest.approx(s_t["volume"], rel=1e-9)

    def by_point(mesh):
        pts, _ = polydata_arrays(mesh)
        order = np.lexsort(np.round(pts, 6).T[::-1])
        return pts[order], vtk_to_numpy(mesh.GetPointData().GetArray("Temperature"))[order]

    (pi, ti), (pt, tt) = by_point(mesh_i), by_point(mesh_t)
    assert np.abs(pi - pt).max() < 1e-4  # the same points, to the float32 precision VTK stores them in
    seen = np.isfinite(ti)
    assert np.array_equal(seen, np.isfinite(tt)) and np.abs(ti[seen] - tt[seen]).max() < 1e-6
    summary = reconstruct_to_file(folder, tmp_path / "m.vtp", octree_path=tmp_path / "m.htg", level=6)
    assert (tmp_path / "m.htg").exists() and summary["octree"] == str(tmp_path / "m.htg")
    with pytest.raises(Exception, match=r"\.htg"):
        reconstruct_to_file(folder, tmp_path / "n.vtp", octree_path=tmp_path / "n.vti", level=6)


def test_the_panel_reconstructs_from_its_octree(panel_scan):
    mesh, summary = reconstruct(panel_scan, level=10)
    assert summary["carving_output"] == "vtkHyperTreeGrid"
    panel = DrawnPanel()
    # the hull rests on the table and covers the panel: its footprint is the blank's, to
    # a few voxels and pixels (320x240 frames from 2.8 m: about 7 mm a pixel)
    to_world = np.array(json.loads((panel_scan / "truth.json").read_text())["part_to_world"])
    pts, _ = polydata_arrays(mesh)
    part = (pts - to_world[:3, 3]) @ to_world[:3, :3]  # into the panel's own frame
    extent = part.max(axis=0) - part.min(axis=0)
    assert extent[0] == pytest.approx(panel.length, abs=40.0) and extent[1] == pytest.approx(panel.width, abs=40.0)
    assert summary["observed_fraction"] > 0.4 and summary["temperature"]["max"] < panel.ambient + 60.0
