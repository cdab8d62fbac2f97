"""FEA versus measurement on the synthetic cup: same-grid fields, diagnosis, fusion onto
the reference mesh, and the report."""
import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from vtkmodules.util.numpy_support import vtk_to_numpy

from thermocarve.filters.comparison import average_ranks, difference_fields, field_statistics
from thermocarve.filters.diagnosis import abnormal_regions, symmetry_deviation
from thermocarve.filters.mesh_comparison import compare_meshes
from thermocarve.filters.pipeline import reconstruct
from thermocarve.readers.fea import read_fea
from thermocarve.report.run import run_compare
from thermocarve.scan import load_scan
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan
from thermocarve.vtkglue.views import multiblock_views, scan_multiblock

DEFECT = (40.0, 45.0, 12.0, 6.0)


@pytest.fixture(scope="module")
def defect_report(tmp_path_factory):
    folder = tmp_path_factory.mktemp("defect")
    simulate_scan(folder / "scan", kind="cup", defect=DEFECT, settings=SimulationSettings(noise=0.1))
    summary = run_compare(folder / "scan", folder / "scan" / "fea_nominal.vtu", folder / "report")
    return folder, summary


def _compare(folder, rings=None, defect=None):
    simulate_scan(folder, kind="cup", defect=defect, settings=SimulationSettings(noise=0.1, rings=rings or [RingSpec(0.0, 340.0, 18)]))
    scan = load_scan(folder)
    mesh, _ = reconstruct(scan, level=8)
    views = multiblock_views(scan_multiblock(scan))
    return compare_meshes(mesh, read_fea(folder / "fea_nominal.vtu"), views=views)


def test_difference_of_a_field_with_itself_offsets_and_scales():
    rng = np.random.default_rng(1)
    a = rng.normal(40, 5, 500)
    a[::17] = np.nan
    d, norm, ok = difference_fields(a, a)
    assert np.all(d[ok] == 0) and np.all(norm[ok] == 0) and np.all(np.isnan(d[~ok]))
    d, norm, _ = difference_fields(a + 2.5, a)
    assert np.allclose(d[ok], 2.5)
    assert np.allclose(norm[ok], 0, atol=1e-12)  # blind to a global offset ...
    _, norm, _ = difference_fields(0.6 * a + 7.0, a)
    assert np.allclose(norm[ok], 0, atol=1e-12)  # ... and to a global scale
    stats = field_statistics(a + 2.5, a)
    assert stats["difference_mean"] == pytest.approx(2.5) and stats["pearson"] == pytest.approx(1.0)


def test_the_rank_correlation_is_spearmans_with_ties_averaged():
    from scipy.stats import rankdata, spearmanr

    rng = np.random.default_rng(2)
    m = np.round(rng.normal(40, 5, 800), 0)  # many ties
    p = np.round(0.5 * m + rng.normal(0, 2, 800), 1)
    np.testing.assert_allclose(average_ranks(m), rankdata(m, method="average"), rtol=0, atol=0)
    assert field_statistics(m, p)["spearman"] == pytest.approx(spearmanr(m, p).statistic, abs=1e-12)
    assert field_statistics(np.exp(m / 10), m)["spearman"] == pytest.approx(1.0, abs=1e-12)  # any increasing function: 1
    assert field_statistics(-m, m)["spearman"] == pytest.approx(-1.0, abs=1e-12)


def test_defect_is_one_hotter_region_at_the_injected_centre(defect_report):
    folder, summary = defect_report
    truth = json.loads((folder / "scan" / "truth.json").read_text())
    centre = np.array(truth["defect"]["center"])  # part (FEA) frame, mm
    regions = summary["regions"]
    assert len(regions) == 1
    r = regions[0]
    assert r["class"] == "hotter"
    assert np.linalg.norm(np.array(r["centroid"]) - centre) <= 5.0
    assert abs(r["angle_deg"] - DEFECT[0]) < 5.0
    assert 2.0 < r["peak_difference"] < 7.0
    # symmetry analysis points at the defect's angle
    assert abs(summary["symmetry"]["angle_deg"] - DEFECT[0]) < 5.0
    assert summary["registration"]["rms"] < 1.5


def _hidden_from_every_camera(result, folder, step=7):
    """FEA points that no camera sees, by ray casting the simulator's exact cup (every
    step-th point): the first hit along the ray from the camera lies well before them."""
    from thermocarve.simulation.cup import DeepDrawnCup

    truth = json.loads((folder / "truth.json").read_text())
    M = np.array(truth["part_to_world"])
    T = np.array(result.summary["registration"]["transform"])
    pts = vtk_to_numpy(result.fea.GetPoints().GetData())
    cup = DeepDrawnCup()
    scan = load_scan(folder)
    Ti = np.linalg.inv(T)
    world = pts @ Ti[:3, :3].T + Ti[:3, 3]
    sample = np.arange(0, len(pts), step)
    seen = np.zeros(len(sample), bool)
    for view in scan.views:
        c = scan.camera(view).center
        d = world[sample] - c
        dist = np.linalg.norm(d, axis=1)
        d /= dist[:, None]
        o_part = np.broadcast_to((c - M[:3, 3]) @ M[:3, :3], d.shape).copy()
        s, _ = cup.intersect(o_part, d @ M[:3, :3])
        seen |= s > dist - 2.0
    hidden = np.zeros(len(pts), bool)
    hidden[sample[~seen]] = True
    return hidden


def test_defect_free_cup_gives_no_abnormal_region(tmp_path):
    result = _compare(tmp_path)
    assert result.summary["regions"] == []
    assert result.summary["statistics"]["pearson"] > 0.99
    sym = vtk_to_numpy(result.fea.GetPointData().GetArray("SymmetryDeviation"))
    assert np.nanmax(np.abs(sym)) < 3.0
    # the inside of the bottom is hidden from a horizontal ring: those points stay NaN
    measured = vtk_to_numpy(result.fea.GetPointData().GetArray("MeasuredTemperature"))
    hidden = _hidden_from_every_camera(result, tmp_path)
    assert hidden.sum() > 20
    assert np.all(np.isnan(measured[hidden]))


def test_inclined_ring_sees_inside_the_cup(tmp_path):
    result = _compare(tmp_path, rings=[RingSpec(0.0, 340.0, 18), RingSpec(45.0, 340.0, 12)])
    fea = result.fea
    pts = vtk_to_numpy(fea.GetPoints().GetData())
    measured = vtk_to_numpy(fea.GetPointData().GetArray("MeasuredTemperature"))
    predicted = vtk_to_numpy(fea.GetPointData().GetArray("PredictedTemperature"))
    count = vtk_to_numpy(fea.GetPointData().GetArray("ViewCount"))
    r = np.hypot(pts[:, 0], pts[:, 1])
    bottom = (pts[:, 2] < 1.0) & (r < 45.0)  # the inside of the bottom: seen only from above
    seen = bottom & np.isfinite(measured)
    assert seen.sum() > 0.5 * bottom.sum()
    assert np.max(np.abs(measured[seen] - predicted[seen])) <= 0.2
    assert np.all(np.isnan(measured[count == 0]))


def test_abnormal_regions_on_a_known_field():
    # a flat grid with a +5 patch and a -4 patch: two regions of the right class and size
    n = 41
    xs, ys = np.meshgrid(np.arange(n, dtype=float), np.arange(n, dtype=float))
    pts = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(n * n)])
    idx = np.arange(n * n).reshape(n, n)
    tris = np.vstack([np.column_stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()]),
                      np.column_stack([idx[:-1, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()])])
    diff = np.zeros(n * n)
    hot = (np.abs(pts[:, 0] - 10) <= 3) & (np.abs(pts[:, 1] - 10) <= 3)
    cold = (np.abs(pts[:, 0] - 30) <= 2) & (np.abs(pts[:, 1] - 28) <= 2)
    diff[hot] = 5.0
    diff[cold] = -4.0
    regions, region_id, offset = abnormal_regions(pts, tris, diff, tolerance=3.0, min_area=1.0)
    assert offset == 0.0
    assert [r["class"] for r in regions] == ["hotter", "colder"]
    assert np.allclose(regions[0]["centroid"][:2], [10, 10], atol=1e-9)
    assert np.allclose(regions[1]["centroid"][:2], [30, 28], atol=1e-9)
    # 7 x 7 vertices of a unit grid, each owning a third of its six triangles (1 mm² each)
    assert regions[0]["area"] == pytest.approx(49.0, abs=1e-9)
    assert np.array_equal(region_id >= 0, hot | cold)
    # mirror symmetry: the hot patch against its mirror image across x = 20
    sym = symmetry_deviation(pts, diff, mode="mirror", axis_point=np.array([20.0, 0, 0]), plane_normal=[1, 0, 0])
    assert np.allclose(sym[hot], 5.0)


def _data_keys(page):
    return dict(re.findall(r'<span data-key="([^"]+)">([^<]*)</span>', page))


def _lookup(summary, key):
    value = summary
    for part in key.split("."):
        if part.endswith("_percent"):
            return 100 * value[part[: -len("_percent")]]
        value = value[int(part)] if isinstance(value, list) else value[part]
    return value


def test_report_renders_html_and_numbers(defect_report):
    folder, summary = defect_report
    report = folder / "report"
    on_disk = json.loads((report / "summary.json").read_text())
    assert on_disk["regions"] == summary["regions"]
    for key in ("regions", "hot_spots", "registration", "statistics"):
        assert key in on_disk
    assert np.array(on_disk["registration"]["transform"]).shape == (4, 4)
    page = (report / "report.html").read_text()
    keys = _data_keys(page)
    assert len(keys) > 20
    for key, text in keys.items():
        if key == "n_regions":
            assert int(text) == len(summary["regions"])
            continue
        value = _lookup(on_disk, key)
        if text == "—":
            assert value is None or not np.isfinite(value)
            continue
        decimals = len(text.split(".")[1]) if "." in text else 0
        assert float(text) == pytest.approx(float(value), abs=0.51 * 10**-decimals), key
    # renders: not blank, the part in the frame, the colour legend present
    import cv2

    for name in ("MeasuredTemperature", "PredictedTemperature", "TemperatureDifference"):
        img = cv2.imread(str(report / "figures" / f"view-{name}-0.png"))[:, :, ::-1].astype(int)
        H, W, _ = img.shape
        non_white = np.any(img < 240, axis=2)
        assert 0.05 < non_white.mean() < 0.8
        part = non_white[: int(0.8 * H)]
        rows, cols = np.nonzero(part)
        assert rows.min() > 2 and cols.min() > 2 and cols.max() < W - 3  # the part is inside the frame
        legend = img[int(0.85 * H):, int(0.2 * W):int(0.8 * W)]
        colourful = np.ptp(legend, axis=2) > 60
        assert colourful.mean() > 0.05  # the coloured bar of the legend
    # the page opens in headless Chromium without errors
    chromium = shutil.which("chromium")
    assert chromium, "chromium is needed for this test (make test installs it)"
    shot = folder / "page.png"
    proc = subprocess.run(
        [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", f"--user-data-dir={folder / 'chrome'}", "--enable-logging=stderr", "--v=0",
         "--window-size=1400,2600", f"--screenshot={shot}", (report / "report.html").as_uri()],
        capture_output=True, text=True, timeout=120, check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Uncaught" not in proc.stderr and "CONSOLE" not in proc.stderr
    page_img = cv2.imread(str(shot))
    assert page_img is not None and np.ptp(page_img) > 100


def test_comparison_vtk_algorithms(defect_report):
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    from thermocarve.filters.comparison_algorithms import DiagnosisFilter, DifferenceFilter, ReferenceFusionFilter, RegistrationFilter, ThermalFromStrainFilter
    from thermocarve.readers.algorithms import FeaReader
    from thermocarve.readers.scan_reader import ScanReader

    folder, summary = defect_report
    fea = FeaReader()
    fea.SetFileName(str(folder / "scan" / "fea_nominal.vtu"))
    thermal = ThermalFromStrainFilter()
    thermal.SetInputConnection(fea.GetOutputPort())
    thermal.SetAmbient(22.0)
    thermal.Update()
    out = thermal.GetOutputDataObject(0)
    # the FEA file's own prediction was made by eq. (5) with DC04 at 22 °C: the filter agrees
    a = vtk_to_numpy(out.GetPointData().GetArray("PredictedTemperature"))
    b = vtk_to_numpy(fea.GetOutputDataObject(0).GetPointData().GetArray("PredictedTemperature"))
    assert np.allclose(a, b, rtol=1e-12)
    measured = vtkXMLPolyDataReader()
    measured.SetFileName(str(folder / "report" / "measured-fused.vtp"))
    reg = RegistrationFilter()
    reg.SetInputConnection(0, measured.GetOutputPort())
    reg.SetInputConnection(1, fea.GetOutputPort())
    reg.Update()
    T = vtk_to_numpy(reg.GetOutputDataObject(0).GetFieldData().GetArray("RegistrationTransform")).reshape(4, 4)
    assert np.allclose(T, np.array(summary["registration"]["transform"]), atol=0.05)
    diff = DifferenceFilter()
    diff.SetInputConnection(0, measured.GetOutputPort())
    diff.SetInputConnection(1, fea.GetOutputPort())
    diag = DiagnosisFilter()
    diag.SetInputConnection(diff.GetOutputPort())
    diag.Update()
    assert diag.GetOutputDataObject(0).GetPointData().GetArray("RegionId") is not None
    diagnosis = json.loads(diag.GetOutputDataObject(0).GetFieldData().GetAbstractArray("Diagnosis").GetValue(0))
    hotter = [r for r in diagnosis["regions"] if r["class"] == "hotter"]
    truth = json.loads((folder / "scan" / "truth.json").read_text())
    assert any(np.linalg.norm(np.array(r["centroid"]) - np.array(truth["defect"]["center"])) < 6.0 for r in hotter)
    # fusion onto the reference: the FEA surface carrying the registration (scan -> FEA)
    views = ScanReader()
    views.SetFileName(str(folder / "scan"))
    fusion = ReferenceFusionFilter()
    fusion.SetInputConnection(0, diff.GetOutputPort())
    fusion.SetInputConnection(1, views.GetOutputPort())
    fusion.Update()
    fused = vtk_to_numpy(fusion.GetOutputDataObject(0).GetPointData().GetArray("Temperature"))
    pred = vtk_to_numpy(diff.GetOutputDataObject(0).GetPointData().GetArray("PredictedTemperature"))
    ok = np.isfinite(fused)
    assert ok.mean() > 0.4
    assert np.median(np.abs(fused[ok] - pred[ok])) < 0.3
