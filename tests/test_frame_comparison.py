"""2-D mode: one top-view frame against the FEA projected into the same camera."""
import json

import numpy as np
import pytest
from vtkmodules.util.numpy_support import vtk_to_numpy

from thermocarve.filters.frame_comparison import compare_frame
from thermocarve.readers.fea import read_fea
from thermocarve.scan import load_scan
from thermocarve.simulation.cup import DeepDrawnCup
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan
from thermocarve.simulation.shapes import Defect
from thermocarve.vtkglue.arrays import outer_surface, polydata_arrays


def _top_view(folder, defect):
    cup = DeepDrawnCup(defect=defect)
    simulate_scan(folder, kind=cup, settings=SimulationSettings(size=(320, 240), rings=[RingSpec(89.0, 340.0, 1)], noise=0.1))
    scan = load_scan(folder)
    truth = json.loads((folder / "truth.json").read_text())
    surface = outer_surface(read_fea(folder / "fea_nominal.vtu"))
    pts, tris = polydata_arrays(surface)
    pred = vtk_to_numpy(surface.GetPointData().GetArray("PredictedTemperature"))
    return compare_frame(scan.frame(0), scan.camera(0), pts, tris, pred, np.array(truth["part_to_world"]))


def test_top_view_finds_the_defect_on_the_bottom(tmp_path):
    centre = np.array([20.0, 15.0, 1.0])  # on the inside of the bottom, seen from above
    result = _top_view(tmp_path, Defect(centre, 12.0, 6.0))
    regions = result["regions"]
    assert len(regions) == 1 and regions[0]["class"] == "hotter"
    assert np.linalg.norm(np.array(regions[0]["centroid"][:2]) - centre[:2]) < 5.0
    assert 3.0 < regions[0]["peak_difference"] < 7.0
    covered = np.isfinite(result["difference"])
    assert covered.sum() > 5000
    assert abs(result["offset"]) < 0.3


def test_top_view_of_the_nominal_cup_has_no_abnormal_region(tmp_path):
    result = _top_view(tmp_path, None)
    assert result["regions"] == []
    d = result["difference"]
    assert np.nanmedian(np.abs(d)) < 0.3


def test_frame_and_camera_must_match(tmp_path):
    from thermocarve.camera import Camera

    cam = Camera(K=np.diag([100.0, 100.0, 1.0]), width=10, height=10)
    with pytest.raises(ValueError, match="camera's image is 10x10"):
        compare_frame(np.zeros((5, 5)), cam, np.zeros((3, 3)), np.array([[0, 1, 2]]), np.zeros(3), np.eye(4))


def _plate(n=81, size=100.0):
    """A flat square plate (size x size mm, z = 0) as a triangle grid."""
    x, y = np.meshgrid(np.linspace(0.0, size, n), np.linspace(0.0, size, n))
    pts = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1))
    a = (j * n + i).ravel()
    tris = np.vstack([np.column_stack([a, a + 1, a + n + 1]), np.column_stack([a, a + n + 1, a + n])])
    return pts, tris


def test_a_ring_shaped_region_is_found_whole():
    # a hot band round a die radius seen from above: a ring of +6 °C between 15 and 25 mm
    # from the plate's centre. Its pixel centroid lies in the ring's hole, where nothing
    # differs: the region must still be labelled whole, and its centroid on the surface is
    # the ring's centre (the mean of its points), by symmetry
    from thermocarve.camera import Camera, look_at

    pts, tris = _plate()
    R, t = look_at([50.0, 40.0, 300.0], [50.0, 50.0, 0.0], up=(0.0, 1.0, 0.0))
    cam = Camera(K=[[600.0, 0, 159.5], [0, 600.0, 119.5], [0, 0, 1]], R=R, t=t, width=320, height=240)
    r = np.hypot(pts[:, 0] - 50.0, pts[:, 1] - 50.0)
    measured = 30.0 + 6.0 * ((r > 15.0) & (r < 25.0))
    from thermocarve.filters.frame_comparison import render_attribute

    _, frame = render_attribute(cam, pts, tris, measured)
    frame = np.where(np.isfinite(frame), frame, 22.0)
    result = compare_frame(frame, cam, pts, tris, np.full(len(pts), 30.0), np.eye(4), tolerance=3.0, remove_offset=False)
    hot = [g for g in result["regions"] if g["class"] == "hotter"]
    assert len(hot) == 1
    region = hot[0]
    assert (result["region_labels"] == region["id"]).sum() == region["area_px"]
    assert np.linalg.norm(np.array(region["centroid"]) - [50.0, 50.0, 0.0]) < 1.0


def test_frame_comparison_filter_matches_the_core(tmp_path):
    # the VTK algorithm (as ParaView runs it) must give what compare_frame gives on the
    # same view, FEA and placement
    from thermocarve.filters.comparison_algorithms import FrameComparisonFilter
    from thermocarve.readers.algorithms import FeaReader, ScanReader

    centre = np.array([20.0, 15.0, 1.0])
    _top_view(tmp_path, Defect(centre, 12.0, 6.0))
    scan = load_scan(tmp_path)
    surface = outer_surface(read_fea(tmp_path / "fea_nominal.vtu"))
    pts, tris = polydata_arrays(surface)
    pred = vtk_to_numpy(surface.GetPointData().GetArray("PredictedTemperature"))
    nominal = np.array(scan.extra["part_placement"]["to_world"])  # what the filter falls back to
    core = compare_frame(scan.frame(0), scan.camera(0), pts, tris, pred, nominal)
    views, fea = ScanReader(), FeaReader()
    views.SetFileName(str(tmp_path))
    fea.SetFileName(str(tmp_path / "fea_nominal.vtu"))
    frame = FrameComparisonFilter()
    frame.SetInputConnection(0, views.GetOutputPort())
    frame.SetInputConnection(1, fea.GetOutputPort())
    frame.Update()
    image = frame.GetOutputDataObject(0)
    found = json.loads(image.GetFieldData().GetAbstractArray("FrameComparison").GetValue(0))
    assert [r["class"] for r in found["regions"]] == [r["class"] for r in core["regions"]]
    assert "hotter" in [r["class"] for r in found["regions"]]
    for a, b in zip(found["regions"], core["regions"]):
        assert np.allclose(a["centroid"], b["centroid"], atol=1e-6) and a["area_px"] == b["area_px"]
    diff = vtk_to_numpy(image.GetPointData().GetArray("TemperatureDifference")).reshape(core["difference"].shape)
    assert np.allclose(diff, core["difference"], equal_nan=True, atol=1e-9)
