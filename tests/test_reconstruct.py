"""The whole reconstruction: the VTK pipeline, the CLI, real data and bad input."""
import json
import subprocess
import sys

import numpy as np
import pytest
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

from thermocarve.filters.carving import CarvingError, CarvingWarning
from thermocarve.filters.pipeline import reconstruct
from thermocarve.filters.reconstruction_algorithms import FusionFilter, OctreeCarvingFilter, SilhouetteFilter, SurfaceFilter
from thermocarve.filters.silhouettes import SilhouetteWarning
from thermocarve.readers.rigs import import_rig
from thermocarve.readers.scan_reader import ScanReader
from thermocarve.scan import load_scan
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan

from .conftest import shared_data


@pytest.fixture(scope="module")
def cup_scan(tmp_path_factory):
    out = tmp_path_factory.mktemp("cup")
    simulate_scan(out, kind="cup", defect=(40.0, 45.0, 12.0, 6.0), settings=SimulationSettings(size=(160, 120), rings=[RingSpec(0.0, 340.0, 12)], noise=0.1))
    return out


def fingerprint(data):
    """Every array of a VTK data object (points and attributes), for a no-modification check."""
    from vtkmodules.vtkCommonDataModel import vtkMultiBlockDataSet

    if isinstance(data, vtkMultiBlockDataSet):
        return [fingerprint(data.GetBlock(i)) for i in range(data.GetNumberOfBlocks())]
    out = {}
    for label, attrs in (("point", data.GetPointData()), ("field", data.GetFieldData())):
        for i in range(attrs.GetNumberOfArrays()):
            arr = attrs.GetArray(i)
            if arr is not None:
                out[(label, arr.GetName())] = vtk_to_numpy(arr).copy()
    return out


def same(a, b):
    if isinstance(a, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)


def test_vtk_pipeline_chains_and_never_modifies_its_input(cup_scan):
    reader = ScanReader()
    reader.SetFileName(str(cup_scan / "scan.json"))
    reader.Update()
    views = reader.GetOutputDataObject(0)
    assert views.GetNumberOfBlocks() == 12
    before = fingerprint(views)
    sil = SilhouetteFilter()
    sil.SetInputConnection(reader.GetOutputPort())
    carve = OctreeCarvingFilter()
    carve.SetInputConnection(sil.GetOutputPort())
    carve.SetMaxLevel(6)
    surf = SurfaceFilter()
    surf.SetInputConnection(carve.GetOutputPort())
    fus = FusionFilter()
    fus.SetInputConnection(0, surf.GetOutputPort())
    fus.SetInputConnection(1, sil.GetOutputPort())
    fus.Update()
    mesh = fus.GetOutputDataObject(0)
    for name in ("Temperature", "TemperatureStd", "ViewCount", "WeightSum", "MeanTime", "Observed"):
        assert mesh.GetPointData().GetArray(name) is not None
    assert mesh.GetNumberOfPoints() > 1000
    assert same(fingerprint(views), before)
    n_points = mesh.GetNumberOfPoints()
    sil_out = sil.GetOutputDataObject(0)
    assert sil_out.GetBlock(0).GetPointData().GetArray("Mask") is not None
    occ = carve.GetOutputDataObject(0)
    assert occ.GetPointData().GetArray("Occupancy") is not None
    # the carving publishes its whole extent before it runs (the level's full grid of
    # 2**6 voxels a side), and its output is a crop of it
    from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline as S

    probe = OctreeCarvingFilter()
    probe.SetInputConnection(sil.GetOutputPort())
    probe.SetMaxLevel(6)
    probe.UpdateInformation()
    whole = probe.GetOutputInformation(0).Get(S.WHOLE_EXTENT())
    assert whole is not None and tuple(whole) == (0, 63, 0, 63, 0, 63)
    extent = occ.GetExtent()
    assert all(whole[2 * a] <= extent[2 * a] <= extent[2 * a + 1] <= whole[2 * a + 1] for a in range(3))
    assert json.loads(sil_out.GetFieldData().GetAbstractArray("SilhouetteStats").GetValue(0))[0]["id"] == "r0-00"
    # a changed option re-executes only downstream
    carve.SetMaxLevel(5)
    fus.Update()
    assert fus.GetOutputDataObject(0).GetNumberOfPoints() < n_points


def test_carving_runs_once_however_often_its_consumers_update(cup_scan):
    # the carving's image is the hull's crop of the level's grid: a consumer's update
    # must not carve again (nor a ParaView view's render), until something changed
    calls = []

    class Counted(OctreeCarvingFilter):
        def execute(self, inInfo, output):
            calls.append(1)
            super().execute(inInfo, output)

    reader = ScanReader()
    reader.SetFileName(str(cup_scan / "scan.json"))
    sil = SilhouetteFilter()
    sil.SetInputConnection(reader.GetOutputPort())
    carve = Counted()
    carve.SetInputConnection(sil.GetOutputPort())
    carve.SetMaxLevel(5)
    carve.Update()
    surf = SurfaceFilter()
    surf.SetInputConnection(carve.GetOutputPort())
    surf.Update()
    surf.SetSmoothingIterations(5)
    surf.Update()
    carve.Update()
    assert len(calls) == 1
    assert surf.GetOutputDataObject(0).GetNumberOfPoints() > 100
    carve.SetMaxLevel(6)  # a change carves again, once
    surf.Update()
    surf.Update()
    assert len(calls) == 2
    assert carve.GetOutputDataObject(0).GetExtent()[1] > 32


def test_cli_reconstruct(cup_scan, tmp_path):
    out = tmp_path / "cup.vtp"
    summary = tmp_path / "summary.json"
    proc = subprocess.run(
        [sys.executable, "-m", "thermocarve", "reconstruct", str(cup_scan), "-o", str(out), "--level", "6", "--summary", str(summary)],
        capture_output=True, text=True, check=False,
    )
    assert proc.returncode == 0, proc.stderr
    data = json.loads(summary.read_text())
    assert set(data["timings"]) == {"read", "silhouettes", "carving", "surface", "fusion", "cooling", "total"}
    stages = sum(v for k, v in data["timings"].items() if k != "total")
    assert 0.9 * data["timings"]["total"] <= stages <= data["timings"]["total"]
    for key in ("volume", "area", "n_points", "observed_fraction", "level", "views"):
        assert key in data
    assert len(data["views"]) == 12 and data["level"] == 6
    reader = vtkXMLPolyDataReader()
    reader.SetFileName(str(out))
    reader.Update()
    assert reader.GetOutput().GetNumberOfPoints() == data["n_points"]
    # the cup's visual hull of these 12 silhouettes, measured independently by Monte Carlo
    # on the pixel-exact masks: at level 6 (voxels of 2.7 mm on a 170 mm part) the surface
    # lies within half a voxel of the hull, a few per cent of its volume at most (0.6 % measured)
    from .reference import monte_carlo_hull_volume

    scan = load_scan(cup_scan)
    hull, err = monte_carlo_hull_volume([scan.mask(v) for v in scan.views], [scan.camera(v) for v in scan.views], scan.bounds, 500_000,
                                        np.random.default_rng(7))
    assert abs(data["volume"] - hull) < 0.02 * hull + 3 * err


def test_reconstruct_bad_input(cup_scan, tmp_path):
    scan = load_scan(cup_scan)
    empty = load_scan(cup_scan)
    empty.views = []
    with pytest.raises(ValueError, match="no views"):
        reconstruct(empty)
    # all views empty: a threshold above every temperature
    with pytest.warns(SilhouetteWarning, match="empty"), pytest.raises(CarvingError, match="every silhouette is empty"):
        reconstruct(scan, level=5, silhouette_method="threshold", silhouette_options={"threshold": 500.0})
    # everything carved away: bounds far from the part
    with pytest.raises(CarvingError, match="carved away"):
        reconstruct(scan, level=5, bounds=[500, 600, 500, 600, 500, 600])
    # bounds that cut the part: a warning
    b = list(scan.bounds)
    b[3] = b[2] + 0.5 * (b[3] - b[2])
    with pytest.warns(CarvingWarning, match="touches the bounds"):
        reconstruct(scan, level=5, bounds=b)
    # CLI: a clear message and exit code 2
    proc = subprocess.run([sys.executable, "-m", "thermocarve", "reconstruct", str(tmp_path), "-o", str(tmp_path / "x.vtp")], capture_output=True, text=True, check=False)
    assert proc.returncode == 2 and "no scan.json" in proc.stderr


def test_middlebury_dino_hull(tmp_path):
    folder = shared_data("multiview", "middlebury_dinoSparseRing")
    good = (folder / "dinoSR_good_silhouette_images.txt").read_text().split()
    import_rig("middlebury", folder / "dinoSR_par.txt", folder, tmp_path, views=good)
    recipe = {"expression": "gray > 0.19", "dilate": 10, "erode": 7, "opening": 0, "closing": 0}
    with pytest.warns(UserWarning, match="no thermal views"):
        mesh, summary = reconstruct(tmp_path, level=8, silhouette_method="expression", silhouette_options=recipe)
    assert len(summary["views"]) == 15
    # the views' colour fused onto the hull: the dino is a light plaster figure on black,
    # so the vertices the views see are light and agree across views
    pd = mesh.GetPointData()
    seen = vtk_to_numpy(pd.GetArray("Observed")).astype(bool)
    grey = vtk_to_numpy(pd.GetArray("Color"))[seen].astype(float).mean(axis=1)
    assert summary["fused"] == "colour" and seen.mean() > 0.7
    assert np.median(grey) > 90 and np.median(vtk_to_numpy(pd.GetArray("ColorStd"))[seen]) < 25
    # the README's tight bounding box of the dino (metres)
    box_lo = np.array([-0.061897, -0.018874, -0.057845])
    box_hi = np.array([0.010897, 0.068227, 0.015495])
    pts = vtk_to_numpy(mesh.GetPoints().GetData())
    h = summary["voxel_size"]
    assert np.all(pts.min(axis=0) <= box_lo + 2 * h)
    assert np.all(pts.max(axis=0) >= box_hi - 2 * h)
    # the hull projected back into each good view covers its silhouette (IoU >= 0.95)
    import cv2

    from thermocarve.filters.silhouettes import extract_silhouette

    scan = load_scan(tmp_path)
    tris = vtk_to_numpy(mesh.GetPolys().GetConnectivityArray()).reshape(-1, 3)
    for view in scan.views:
        cam = scan.camera(view)
        sil, _ = extract_silhouette(scan.frame(view), method="expression", **recipe)
        uv = cam.project(pts)
        image = np.zeros(sil.shape, np.uint8)
        polys = np.round(uv[tris] * 16).astype(np.int32)
        cv2.fillPoly(image, list(polys), 1, lineType=cv2.LINE_8, shift=4)
        hull = image.astype(bool)
        iou = (hull & sil).sum() / (hull | sil).sum()
        assert iou >= 0.95, (view.id, iou)
