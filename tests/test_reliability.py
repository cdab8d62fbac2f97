"""Reliability: no verdict a comparison cannot support, outputs that never touch inputs,
files never found half written, strict JSON."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader, vtkXMLUnstructuredGridWriter

from thermocarve.jsonio import write_json
from thermocarve.outputs import folder_written_whole
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan


def run(*args):
    return subprocess.run([sys.executable, "-m", "thermocarve", *map(str, args)], capture_output=True, text=True, timeout=600)


def _strict(text):
    def refuse(name):
        raise ValueError(f"not standard JSON: {name}")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture(scope="module")
def cup(tmp_path_factory):
    out = tmp_path_factory.mktemp("cup") / "scan"
    simulate_scan(out, kind="cup", defect=(40.0, 45.0, 12.0, 6.0), settings=SimulationSettings(size=(160, 120), rings=[RingSpec(0.0, 340.0, 12)]))
    return out


def _fea_with(cup, tmp_path, change, name):
    """The nominal FEA with its PredictedTemperature changed by ``change(values)``."""
    reader = vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(cup / "fea_nominal.vtu"))
    reader.Update()
    grid = reader.GetOutput()
    values = change(vtk_to_numpy(grid.GetPointData().GetArray("PredictedTemperature")).astype(float))
    arr = numpy_to_vtk(np.ascontiguousarray(values), deep=True)
    arr.SetName("PredictedTemperature")
    grid.GetPointData().RemoveArray("PredictedTemperature")
    grid.GetPointData().AddArray(arr)
    path = tmp_path / name
    writer = vtkXMLUnstructuredGridWriter()
    writer.SetFileName(str(path))
    writer.SetInputData(grid)
    writer.Write()
    return path


def test_a_sound_comparison_gives_its_verdict_in_strict_json(cup, tmp_path):
    proc = run("compare", cup, cup / "fea_nominal.vtu", "-o", tmp_path / "report")
    assert proc.returncode == 0, proc.stderr
    summary = _strict((tmp_path / "report" / "summary.json").read_text())
    assert summary["verdict"] == {"given": True, "reasons": []}
    assert 'data-verdict="none"' not in (tmp_path / "report" / "report.html").read_text()


def test_an_fea_in_kelvin_gives_no_verdict(cup, tmp_path):
    fea = _fea_with(cup, tmp_path, lambda t: t + 273.15, "kelvin.vtu")
    proc = run("compare", cup, fea, "-o", tmp_path / "report")
    assert proc.returncode == 3, proc.stderr  # the distinct code: no verdict
    assert "NO VERDICT" in proc.stderr and "kelvin" in proc.stderr
    summary = _strict((tmp_path / "report" / "summary.json").read_text())
    assert summary["verdict"]["given"] is False
    assert 'data-verdict="none"' in (tmp_path / "report" / "report.html").read_text()


def test_an_fea_without_finite_temperatures_gives_no_verdict(cup, tmp_path):
    fea = _fea_with(cup, tmp_path, lambda t: np.full_like(t, np.nan), "nan.vtu")
    proc = run("compare", cup, fea, "-o", tmp_path / "report")
    assert proc.returncode in (2, 3), proc.stderr
    assert "finite" in proc.stderr and "Traceback" not in proc.stderr


def test_bad_tolerances_are_refused(cup, tmp_path):
    for value in ("nan", "-1", "0"):
        proc = run("compare", cup, cup / "fea_nominal.vtu", "-o", tmp_path / "r", "--tolerance", value)
        assert proc.returncode == 2 and "tolerance must be a positive number" in proc.stderr, proc.stderr


def test_outputs_never_touch_inputs(cup, tmp_path):
    before = (cup / "scan.json").read_bytes()
    proc = run("reconstruct", cup, "-o", tmp_path / "m.vtp", "--level", "5", "--summary", cup / "scan.json")
    assert proc.returncode == 2 and "would overwrite it" in proc.stderr
    assert (cup / "scan.json").read_bytes() == before
    proc = run("reconstruct", cup, "-o", tmp_path / "m.vtp", "--level", "5", "--summary", tmp_path / "m.vtp")
    assert proc.returncode == 2 and "the same file" in proc.stderr
    # a report folder is replaced whole: it may not be, or hold, the scan or the FEA
    proc = run("compare", cup, cup / "fea_nominal.vtu", "-o", cup)
    assert proc.returncode == 2 and "holds the measured" in proc.stderr
    proc = run("compare", cup, cup / "fea_nominal.vtu", "-o", cup.parent)
    assert proc.returncode == 2 and "holds" in proc.stderr
    assert (cup / "scan.json").read_bytes() == before


def test_a_folder_is_put_in_place_only_whole(tmp_path):
    target = tmp_path / "report"
    with folder_written_whole(target) as staging:
        (staging / "summary.json").write_text("{}")
    with pytest.raises(RuntimeError):
        with folder_written_whole(target) as staging:
            (staging / "summary.json").write_text('{"new": 1}')
            (staging / "half.png").write_bytes(b"\x89PNG")
            raise RuntimeError("interrupted")
    assert sorted(p.name for p in target.iterdir()) == ["summary.json"] and (target / "summary.json").read_text() == "{}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]  # no staging left behind


def test_a_killed_reconstruct_leaves_the_previous_mesh(cup, tmp_path):
    out = tmp_path / "m.vtp"
    assert run("reconstruct", cup, "-o", out, "--level", "6").returncode == 0
    good = out.read_bytes()
    rng = np.random.default_rng(7)
    for _ in range(6):
        proc = subprocess.Popen([sys.executable, "-m", "thermocarve", "reconstruct", str(cup), "-o", str(out), "--level", "7"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            proc.wait(timeout=float(rng.uniform(1.0, 4.0)))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        data = out.read_bytes()
        # the old mesh or a whole new one: never a truncated file under the final name
        if data != good:
            from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

            reader = vtkXMLPolyDataReader()
            reader.SetFileName(str(out))
            reader.Update()
            assert reader.GetOutput().GetNumberOfPoints() > 1000
            good = data


def test_json_written_is_standard():
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        path = write_json(Path(tmp) / "x.json", {"a": float("nan"), "b": [np.inf, np.float32(1.5)], "c": np.int64(3)})
        assert _strict(path.read_text()) == {"a": None, "b": [None, 1.5], "c": 3}


@pytest.mark.parametrize("mutate, field, message", [
    (lambda d: d["cameras"]["ir"]["K"][1].__setitem__(0, 30.0), "cameras.ir.K", "upper triangular"),
    (lambda d: d["cameras"]["ir"]["K"][2].__setitem__(2, 2.0), "cameras.ir.K", "upper triangular"),
    (lambda d: d["environment"].__setitem__("emissivity", 0), "environment.emissivity", r"within \(0, 1\]"),
    (lambda d: d["environment"].__setitem__("emissivity", 5), "environment.emissivity", r"within \(0, 1\]"),
    (lambda d: d["environment"].__setitem__("humidity", 5), "environment.humidity", r"within \[0, 1\]"),
    (lambda d: d["cameras"]["ir"].__setitem__("distortion", [0, 0, "x", 0, 0]), "cameras.ir.distortion", "numeric array"),
])
def test_implausible_scan_values_are_refused(cup, tmp_path, mutate, field, message):
    import shutil

    from thermocarve.scan import ScanError, load_scan

    folder = tmp_path / "scan"
    shutil.copytree(cup, folder)
    data = json.loads((folder / "scan.json").read_text())
    mutate(data)
    (folder / "scan.json").write_text(json.dumps(data))
    with pytest.raises(ScanError, match=rf"scan.json: {field}: .*{message}"):
        load_scan(folder)


@pytest.mark.parametrize("option, value", [("--noise", "-1"), ("--blur", "-2"), ("--cooling", "0"), ("--shot-interval", "nan")])
def test_implausible_simulation_settings_are_refused(tmp_path, option, value):
    proc = run("simulate", tmp_path / "s", "--views", "2", "--size", "40x30", option, value)
    assert proc.returncode == 2 and "simulation setting" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "s").exists()  # nothing half made


def test_silhouettes_that_carve_nothing_are_an_error_with_its_cause():
    from thermocarve.camera import Camera, look_at
    from thermocarve.errors import CarvingError
    from thermocarve.filters.carving import octree_carve

    cams = []
    for a in range(0, 360, 60):
        eye = 300.0 * np.array([np.cos(np.radians(a)), 0.0, np.sin(np.radians(a))])
        R, t = look_at(eye, [0.0, 0.0, 0.0])
        cams.append(Camera(K=[[200.0, 0, 39.5], [0, 200.0, 29.5], [0, 0, 1]], R=R, t=t, width=80, height=60))
    full = [np.ones((60, 80), bool)] * len(cams)  # white masks: every pixel "part"
    with pytest.raises(CarvingError, match=r"carve nothing: the hull fills 100 % of the bounds; the part touches the image border in 6 of 6"):
        octree_carve(full, cams, [-20, 20, -20, 20, -20, 20], max_level=5)


def test_a_truncated_exodus_file_is_not_read_as_zeros(tmp_path):
    from thermocarve.readers.errors import FeaReadWarning
    from thermocarve.readers.fea import read_fea_result
    from thermocarve.readers.netcdf_header import netcdf_layout

    from .conftest import shared_data

    source = shared_data("fea", "exodus_tusas", "Goldak_Gold.e")
    layout = netcdf_layout(source)
    # the header's declared layout accounts for the file to the byte
    assert layout.records == 3 and layout.record_start + 3 * layout.record_size == layout.file_size == source.stat().st_size
    data = source.read_bytes()
    # cut in the middle of the last time step: the two complete steps are read, with a warning
    cut = tmp_path / "cut.e"
    cut.write_bytes(data[: layout.record_start + 2 * layout.record_size + layout.record_size // 2])
    with pytest.warns(FeaReadWarning, match="2 of its 3 time steps are complete; the last complete one is step 1"):
        result = read_fea_result(cut)
    assert len(result.metadata["time_steps"]) == 2 and result.metadata["step"] == 1
    # cut in the mesh: refused
    cut.write_bytes(data[: layout.fixed_end // 2])
    with pytest.raises(ValueError, match="cut short"):
        read_fea_result(cut)


def test_an_hdf5_exodus_file_cut_short_is_refused(tmp_path):
    from thermocarve.readers.fea import read_fea_result

    from .conftest import shared_data

    source = Path(__file__).parent / "fixtures" / "heatquad-netcdf4.e"
    whole = read_fea_result(source)
    classic = read_fea_result(shared_data("fea", "exodus_tusas", "HeatQuad_Gold.e"))
    # the HDF5 form reads as the classic file it was made from
    assert whole.metadata["time_steps"] == classic.metadata["time_steps"]
    assert whole.data.GetNumberOfPoints() == classic.data.GetNumberOfPoints() == 81
    data = source.read_bytes()
    for fraction in (0.3, 0.7, 0.99):
        cut = tmp_path / f"cut-{fraction}.e"
        cut.write_bytes(data[: int(len(data) * fraction)])
        with pytest.raises(ValueError, match=rf"cut short: its HDF5 superblock declares {len(data)} bytes"):
            read_fea_result(cut)


def test_a_d3plot_family_cut_short_names_its_last_complete_state(tmp_path):
    import shutil
    import warnings

    from thermocarve.readers.fea import read_fea_result

    from .conftest import shared_data

    source = shared_data("fea", "lsdyna_d3plot_lasso", "d3plot_node_temperature")
    family = tmp_path / "family"
    shutil.copytree(source, family)
    for f in family.iterdir():
        f.chmod(0o644)
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")  # the sample's temperatures are in kelvin, which the reader says
        whole = read_fea_result(family / "d3plot")
    assert len(whole.metadata["time_steps"]) == 23
    # the last file cut in the middle (as a copy interrupted): the complete states and a warning
    last = family / "d3plot01"
    data = last.read_bytes()
    last.write_bytes(data[: len(data) // 2 + 13])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cut = read_fea_result(family / "d3plot")
    steps = cut.metadata["time_steps"]
    # independent count: 34968-byte states after the header's file, 23 of them whole
    assert len(steps) == (len(data) // 2 + 13) // 34968 < 23
    assert any(f"last complete state is step {len(steps) - 1}" in str(w.message) for w in caught)
    # the geometry file cut (even at a record boundary): refused, naming the file
    geometry = family / "d3plot"
    geometry.write_bytes(geometry.read_bytes()[:2048 * 4])
    with pytest.raises(ValueError, match="d3plot: cut short"), warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        read_fea_result(family / "d3plot")


def test_an_fea_in_metres_against_a_scan_in_millimetres(cup, tmp_path):
    # the scan records its part placement (in mm): the unit is still detected, the
    # defect found (its centre in metres), the smallest region taken in mm² as declared
    reader = vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(cup / "fea_nominal.vtu"))
    reader.Update()
    grid = reader.GetOutput()
    pts = vtk_to_numpy(grid.GetPoints().GetData()).astype(float) / 1000.0
    from thermocarve.vtkglue.arrays import make_points

    grid.SetPoints(make_points(pts))
    path = tmp_path / "fea_in_m.vtu"
    writer = vtkXMLUnstructuredGridWriter()
    writer.SetFileName(str(path))
    writer.SetInputData(grid)
    writer.Write()
    proc = run("compare", cup, path, "-o", tmp_path / "report")
    assert proc.returncode == 0, proc.stderr
    summary = _strict((tmp_path / "report" / "summary.json").read_text())
    truth = json.loads((cup / "truth.json").read_text())
    assert summary["registration"]["unit_scale"] == 1e-3 and summary["units"]["length"] == "m"
    assert summary["min_region_area_fea_units"] == pytest.approx(20e-6)
    hotter = [r for r in summary["regions"] if r["class"] == "hotter"]
    assert any(np.linalg.norm(np.array(r["centroid"]) - np.array(truth["defect"]["center"]) / 1000.0) < 0.006 for r in hotter)


def _killed_at_random(command, seconds, rng):
    """Start ``command``, SIGKILL it after a random fraction of ``seconds`` (if it is still running)."""
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        proc.wait(timeout=float(rng.uniform(0.2, 1.0)) * seconds)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def test_killed_compare_and_simulate_leave_a_whole_folder(cup, tmp_path):
    import time

    rng = np.random.default_rng(11)
    base = [sys.executable, "-m", "thermocarve"]
    # a report folder: the previous one or the whole new one, never a mix
    report = tmp_path / "report"
    t = time.monotonic()
    assert run("compare", cup, cup / "fea_nominal.vtu", "-o", report).returncode == 0
    whole = time.monotonic() - t
    expected = sorted(p.relative_to(report).as_posix() for p in report.rglob("*"))
    for _ in range(4):
        _killed_at_random([*base, "compare", str(cup), str(cup / "fea_nominal.vtu"), "-o", str(report)], whole, rng)
        assert sorted(p.relative_to(report).as_posix() for p in report.rglob("*")) == expected
        _strict((report / "summary.json").read_text())
    # a simulated scan: replaced whole, never old and new frames mixed (the runs alternate
    # between 12 and 8 views: a mix would show files of both)
    from thermocarve.scan import load_scan

    scan = tmp_path / "sim"
    t = time.monotonic()
    assert run("simulate", scan, "--object", "sphere", "--views", "12", "--size", "160x120").returncode == 0
    whole = time.monotonic() - t
    for k in range(4):
        views = 8 if k % 2 == 0 else 12
        _killed_at_random([*base, "simulate", str(scan), "--object", "sphere", "--views", str(views), "--size", "160x120"], whole, rng)
        loaded = load_scan(scan)
        n = len(loaded.views)
        assert n in (8, 12)
        assert len(list((scan / "frames").iterdir())) == len(list((scan / "masks").iterdir())) == n
        assert json.loads((scan / "truth.json").read_text())["rig"]["rings"][0]["n_views"] == n


def test_a_killed_demo_leaves_whole_folders(tmp_path):
    import time

    from thermocarve.scan import load_scan

    rng = np.random.default_rng(5)
    out = tmp_path / "demo"
    t = time.monotonic()
    assert run("demo", out).returncode == 0
    whole = time.monotonic() - t
    listing = {name: sorted(p.relative_to(out / name).as_posix() for p in (out / name).rglob("*")) for name in ("scan", "report")}
    for _ in range(3):
        _killed_at_random([sys.executable, "-m", "thermocarve", "demo", str(out)], whole, rng)
        # each folder is the previous run's or the new run's, whole (the demo is deterministic: the same files)
        for name in ("scan", "report"):
            assert sorted(p.relative_to(out / name).as_posix() for p in (out / name).rglob("*")) == listing[name]
        assert len(load_scan(out / "scan").views) == 18
        _strict((out / "report" / "summary.json").read_text())


def _peak_rss_kb(args, env=None):
    """The peak resident memory (KB) of ``thermocarve`` run with ``args``, in a child: its
    VmHWM (getrusage's maxrss would carry the forking test process's own over exec)."""
    code = ("import sys\nfrom thermocarve.cli import main\nrc = main(sys.argv[1:])\n"
            "hwm = [ln for ln in open('/proc/self/status') if ln.startswith('VmHWM:')][0].split()[1]\n"
            "print('PEAK', hwm)\nsys.exit(rc)")
    done = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env, check=False)
    assert done.returncode == 0, done.stderr
    return int(done.stdout.split("PEAK")[-1])


def test_memory_grows_with_the_views_no_faster_than_stated_and_too_many_are_refused_before_reading(tmp_path):
    from thermocarve.memory import BYTES_PER_PIXEL

    scans = {}
    for n in (12, 48):
        scans[n] = tmp_path / f"s{n}"
        simulate_scan(scans[n], kind="sphere", settings=SimulationSettings(size=(320, 240), noise=0.0, rings=[RingSpec(0.0, 340.0, n)]))
    peaks = {n: _peak_rss_kb(["reconstruct", str(s), "-o", str(tmp_path / f"s{n}.vtp"), "--level", "7"]) for n, s in scans.items()}
    per_pixel = (peaks[48] - peaks[12]) * 1024 / (36 * 320 * 240)
    # the stated cost of a view (frame, mask, carving tables, cooling samples) holds, with a margin
    assert 0 < per_pixel <= 1.25 * BYTES_PER_PIXEL, per_pixel
    need = BYTES_PER_PIXEL * 48 * 320 * 240
    out = tmp_path / "refused.vtp"
    done = subprocess.run([sys.executable, "-m", "thermocarve", "reconstruct", str(scans[48]), "-o", str(out),
                           "--memory-budget", str(0.5 * need / 1e9)], capture_output=True, text=True, check=False)
    assert done.returncode == 2, done.stderr
    assert "48 views" in done.stderr and "at most 24 such views fit" in done.stderr and "--memory-budget" in done.stderr
    assert not out.exists()
