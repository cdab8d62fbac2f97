"""2-D mode: one top-view frame against the FEA projected into the same camera."""
import json

import numpy as np
import pytest
from vtkmodules.util.numpy_support import vtk_to_numpy

from thermocarve.acquisition.objects import DeepDrawnCup, Defect
from thermocarve.acquisition.simulator import RingSpec, SimulationSettings, simulate_scan
from thermocarve.filters.compare import fea_surface
from thermocarve.filters.compare2d import compare_frame
from thermocarve.readers.fea import read_fea
from thermocarve.scan import load_scan
from thermocarve.vtk_utils import polydata_arrays


def _top_view(folder, defect):
    cup = DeepDrawnCup(defect=defect)
    simulate_scan(folder, kind=cup, settings=SimulationSettings(size=(320, 240), rings=[RingSpec(89.0, 340.0, 1)], noise=0.1))
    scan = load_scan(folder)
    truth = json.loads((folder / "truth.json").read_text())
    surface = fea_surface(read_fea(folder / "fea_nominal.vtu"))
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
