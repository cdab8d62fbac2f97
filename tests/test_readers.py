"""Readers against real files with published answers, and one table of bad input."""
import json
import subprocess
import sys

import cv2
import numpy as np
import pytest
from vtkmodules.util.numpy_support import vtk_to_numpy

from thermocarve.readers import ReadError, read
from thermocarve.readers.fea import read_fea_result
from thermocarve.readers.rigs import import_rig
from thermocarve.readers.thermal_frames import _read_csv, read_thermal
from thermocarve.scan import load_scan

from .conftest import shared_data

IGUANA = ("thermal", "flir_sc660_iguana")


def test_iguana_raw_equals_the_flir_csv():
    frame = read_thermal(shared_data(*IGUANA, "IguanaImage.jpg"))
    raw = _read_csv(shared_data(*IGUANA, "IguanaRawR&D.csv"))
    assert frame.metadata["raw"].shape == (480, 640)
    assert np.array_equal(frame.metadata["raw"], raw)
    assert frame.metadata["camera_model"] == "FLIR SC660"


@pytest.mark.parametrize(
    ("csv", "overrides"),
    [
        ("IguanaActualTemperatureE0.96Temps20Thermcam.csv", {"emissivity": 0.96}),
        ("Iguana_E0.9.csv", {"emissivity": 0.9}),
        ("Iguana_RT40.csv", {"emissivity": 0.96, "reflected": 40.0, "atmospheric": 40.0, "window_temperature": 40.0}),
        ("Iguana_T0.7.csv", {"emissivity": 0.96, "window_transmission": 0.7}),
    ],
)
def test_iguana_temperatures_match_the_flir_software(csv, overrides):
    t = read_thermal(shared_data(*IGUANA, "IguanaImage.jpg"), **overrides).temperature
    ref = _read_csv(shared_data(*IGUANA, csv))  # FLIR's export, rounded to 0.1 °C
    d = np.abs(t - ref)
    assert d.max() <= 0.15
    assert d.mean() <= 0.06


def test_flirpy_frames_and_tiff():
    big = read_thermal(shared_data("thermal", "flirpy_samples", "frame_000000.fff"))
    assert big.temperature.shape == (512, 640)
    p = big.metadata["radiometric"]
    # frame_000000.txt (exiftool): E 0.94, 50 m, reflected and atmosphere 20 C, window 22 C, RH 30 %, R1 364058, B 1428, O -228
    assert p["emissivity"] == pytest.approx(0.94, abs=1e-3)  # stored as float32: 0.93994
    assert p["object_distance"] == pytest.approx(50.0)
    assert p["reflected_temperature"] == pytest.approx(20.0, abs=1e-3)
    assert p["window_temperature"] == pytest.approx(22.0, abs=1e-3)
    assert p["relative_humidity"] == pytest.approx(0.30, abs=1e-6)
    assert (p["planck_r1"], p["planck_b"], p["planck_o"], p["planck_r2"]) == pytest.approx((364058, 1428, -228, 1))
    assert big.metadata["camera_model"] == "Duo Pro R" and big.metadata["camera_serial_number"] == "8340357"
    assert big.metadata["capture_time"].startswith("2018-11-05T12:14:43.084")
    assert -40 < big.temperature.min() < big.temperature.max() < 150
    small = read_thermal(shared_data("thermal", "flirpy_samples", "frame_000000_le.fff"))
    assert small.temperature.shape == (240, 320)
    assert small.metadata["radiometric"]["planck_r1"] == pytest.approx(16125.788, abs=1e-3)
    assert -40 < small.temperature.min() < small.temperature.max() < 150
    tiff = read_thermal(shared_data("thermal", "flirpy_samples", "example_radiometric.tiff"), preset="flir-0.04")
    assert tiff.temperature.min() == pytest.approx(-3.4, abs=0.05)
    assert tiff.temperature.max() == pytest.approx(9.9, abs=0.05)


def test_other_frame_formats(tmp_path):
    t = np.linspace(20, 80, 12 * 16, dtype=np.float32).reshape(12, 16)
    np.save(tmp_path / "f.npy", t)
    t.tofile(tmp_path / "f.raw")
    cv2.imwrite(str(tmp_path / "f.tiff"), t)
    cv2.imwrite(str(tmp_path / "k.tiff"), t + np.float32(273.15))
    counts = np.round((t + 273.15) / 0.01).astype(np.uint16)
    cv2.imwrite(str(tmp_path / "c.png"), counts)
    np.savetxt(tmp_path / "f.csv", t, delimiter=";", fmt="%.3f", header="FLIR export", comments="")
    assert np.allclose(read_thermal(tmp_path / "f.npy").temperature, t)
    assert np.allclose(read_thermal(tmp_path / "f.raw", shape=(12, 16)).temperature, t)
    assert np.allclose(read_thermal(tmp_path / "f.tiff", unit="C").temperature, t)
    assert np.allclose(read_thermal(tmp_path / "k.tiff", unit="K").temperature, t, atol=1e-4)
    assert np.allclose(read_thermal(tmp_path / "c.png", scale=0.01, offset=0.0).temperature, t, atol=0.006)
    assert np.allclose(read_thermal(tmp_path / "f.csv").temperature, t, atol=1e-3)
    with pytest.warns(UserWarning, match="kelvin"):
        assert np.allclose(read_thermal(tmp_path / "k.tiff").temperature, t, atol=1e-4)


def test_exodus_heat_conduction_against_the_exact_solution():
    for name, limit in (("HeatHex_Gold.e", 3e-3), ("HeatQuad_Gold.e", 1e-3)):
        result = read_fea_result(shared_data("fea", "exodus_tusas", name), temperature_array="u", temperature_unit="C")
        assert result.metadata["time"] == pytest.approx(0.01)
        grid = result.data
        pts = vtk_to_numpy(grid.GetPoints().GetData())
        u = vtk_to_numpy(grid.GetPointData().GetArray("PredictedTemperature"))
        exact = np.exp(-2 * np.pi**2 * 0.01) * np.sin(np.pi * pts[:, 0]) * np.sin(np.pi * pts[:, 1])
        assert np.linalg.norm(u - exact) / np.linalg.norm(exact) <= limit


def test_lsdyna_d3plot_families():
    first = read_fea_result(shared_data("fea", "lsdyna_d3plot_lasso", "d3plot_node_temperature", "d3plot"), step=0, temperature_unit="K")
    assert len(first.metadata["time_steps"]) == 23
    t0 = vtk_to_numpy(first.data.GetPointData().GetArray("PredictedTemperature"))
    assert first.data.GetNumberOfPoints() == 2185 and first.data.GetNumberOfCells() == 2075
    assert t0.max() == pytest.approx(1423.15 - 273.15, abs=0.01)
    last = read_fea_result(shared_data("fea", "lsdyna_d3plot_lasso", "d3plot_node_temperature", "d3plot"), temperature_unit="K")
    t_last = vtk_to_numpy(last.data.GetPointData().GetArray("PredictedTemperature"))
    assert t_last.min() == pytest.approx(1297.1 - 273.15, abs=0.05)
    solid = read_fea_result(shared_data("fea", "lsdyna_d3plot_lasso", "d3plot_solid_int", "d3plot"))
    grid = solid.data
    eps = vtk_to_numpy(grid.GetCellData().GetArray("EffectivePlasticStrain"))
    types = np.array([grid.GetCellType(i) for i in range(grid.GetNumberOfCells())])
    assert eps[types == 12].max() == pytest.approx(0.074, abs=0.002)  # solids (hexahedra)
    assert eps[types == 9].max() == pytest.approx(0.114, abs=0.002)  # shells (quads)
    assert grid.GetPointData().GetArray("EffectivePlasticStrain") is not None


def test_calculix_and_vtk_files():
    with pytest.warns(UserWarning, match="degrees Celsius"):
        binary = read_fea_result(shared_data("fea", "calculix_frd_binary", "thermomech.frd"))
    t = vtk_to_numpy(binary.data.GetPointData().GetArray("PredictedTemperature"))
    assert (t.min(), t.max()) == pytest.approx((0.0, 600.0))
    ascii_ = read_fea_result(shared_data("fea", "vtkdata_samples", "mesh.frd"), temperature_unit="C")
    assert ascii_.data.GetNumberOfPoints() == 190 and len(ascii_.metadata["time_steps"]) == 2
    assert np.all(vtk_to_numpy(ascii_.data.GetPointData().GetArray("PredictedTemperature")) == 50.0)
    pe = read_fea_result(shared_data("fea", "calculix_frd_binary", "plate2dpeeq.frd"))
    assert vtk_to_numpy(pe.data.GetPointData().GetArray("EffectivePlasticStrain")).max() == pytest.approx(0.0646, abs=1e-4)
    can = read_fea_result(shared_data("fea", "vtkdata_samples", "can.vtu"))
    eps = vtk_to_numpy(can.data.GetCellData().GetArray("EffectivePlasticStrain"))
    assert (eps.min(), eps.max()) == pytest.approx((0.02, 2.89), abs=0.005)
    assert can.data.GetPointData().GetArray("EffectivePlasticStrain") is not None
    assert can.data.GetCellData().GetArray("EQPS") is not None  # the original stays
    metres = read_fea_result(shared_data("fea", "vtkdata_samples", "can.vtu"), length_unit="mm", to_length_unit="m")
    a = vtk_to_numpy(can.data.GetPoints().GetData())
    b = vtk_to_numpy(metres.data.GetPoints().GetData())
    assert np.allclose(b, a / 1000.0)


def test_ansys_result_equals_its_npz():
    # the optional extra (ansys-mapdl-reader) is installed by make test in both worlds
    result = read_fea_result(shared_data("fea", "ansys_mapdl", "temp_v13.rst"), temperature_unit="C")
    grid = result.data
    ref = np.load(shared_data("fea", "ansys_mapdl", "temp_v13.npz"))
    nnum = vtk_to_numpy(grid.GetPointData().GetArray("ansys_node_num"))
    temp = vtk_to_numpy(grid.GetPointData().GetArray("TEMP"))
    order = {int(n): i for i, n in enumerate(nnum)}
    got = np.array([temp[order[int(n)]] for n in ref["nnum"]])
    assert np.array_equal(got, ref["temp"])
    assert grid.GetNumberOfPoints() == 216


def test_middlebury_import_reproduces_the_projections(tmp_path):
    folder = shared_data("multiview", "middlebury_dinoSparseRing")
    import_rig("middlebury", folder / "dinoSR_par.txt", folder, tmp_path)
    scan = load_scan(tmp_path)
    rows = [ln.split() for ln in (folder / "dinoSR_par.txt").read_text().splitlines()[1:] if ln.strip()]
    assert len(scan.views) == len(rows) == 16
    for view, row in zip(scan.views, rows):
        v = np.array([float(x) for x in row[1:]])
        P = v[:9].reshape(3, 3) @ np.hstack([v[9:18].reshape(3, 3), v[18:].reshape(3, 1)])
        assert np.allclose(scan.camera(view).P, P, rtol=0, atol=1e-9 * np.abs(P).max())


def test_other_rig_formats(tmp_path):
    from thermocarve.camera import Camera, look_at

    images = tmp_path / "img"
    images.mkdir()
    K = np.array([[500.0, 0, 159.5], [0, 500.0, 119.5], [0, 0, 1]])
    cams = []
    for i in range(3):
        R, t = look_at([300 * np.cos(i), 50, 300 * np.sin(i)], [0, 0, 0])
        cams.append(Camera(K=K, R=R, t=t, width=320, height=240))
        cv2.imwrite(str(images / f"v{i}.png"), np.zeros((240, 320, 3), np.uint8))
    # stacked P matrices with names
    text = "".join(f"v{i}.png\n" + "\n".join(" ".join(f"{x:.12g}" for x in row) for row in c.P) + "\n" for i, c in enumerate(cams))
    (tmp_path / "p.txt").write_text(text)
    import_rig("pmatrices", tmp_path / "p.txt", images, tmp_path / "s1")
    # OpenCV FileStorage
    fs = cv2.FileStorage(str(tmp_path / "calib.yaml"), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", K)
    fs.write("distortion_coefficients", np.array([[0.01, -0.02, 0.0, 0.0, 0.0]]))
    fs.write("rvecs", np.array([cv2.Rodrigues(c.R)[0].ravel() for c in cams]))
    fs.write("tvecs", np.array([c.t for c in cams]))
    fs.release()
    import_rig("opencv", tmp_path / "calib.yaml", images, tmp_path / "s2")
    # COLMAP text
    col = tmp_path / "colmap"
    col.mkdir()
    (col / "cameras.txt").write_text("# camera list\n1 PINHOLE 320 240 500 500 160 120\n")
    lines = []
    for i, c in enumerate(cams):
        w = np.sqrt(max(1e-12, 1 + np.trace(c.R))) / 2
        q = [w, (c.R[2, 1] - c.R[1, 2]) / (4 * w), (c.R[0, 2] - c.R[2, 0]) / (4 * w), (c.R[1, 0] - c.R[0, 1]) / (4 * w)]
        lines.append(f"{i + 1} {' '.join(f'{x:.15g}' for x in q)} {' '.join(f'{x:.15g}' for x in c.t)} 1 v{i}.png\n\n")
    (col / "images.txt").write_text("# images\n" + "".join(lines))
    import_rig("colmap", col / "images.txt", images, tmp_path / "s3")
    for folder in ("s1", "s2", "s3"):
        scan = load_scan(tmp_path / folder)
        for view, cam in zip(scan.views, cams):
            assert np.allclose(scan.camera(view).P, cam.P, atol=1e-6), folder
    assert np.allclose(load_scan(tmp_path / "s2").camera(0).distortion[:2], [0.01, -0.02])


def _corrupt(src, dst, *, truncate=None, flip=None, seed=0):
    data = bytearray(src.read_bytes())
    rng = np.random.default_rng(seed)
    if truncate is not None:
        data = data[: int(len(data) * truncate)]
    if flip:
        for pos in rng.integers(0, len(data), flip):
            data[pos] ^= 0xFF
    dst.write_bytes(bytes(data))
    return dst


def test_bad_input(tmp_path):
    iguana = shared_data(*IGUANA, "IguanaImage.jpg")
    fff = shared_data("thermal", "flirpy_samples", "frame_000000.fff")
    frd_b = shared_data("fea", "calculix_frd_binary", "thermomech.frd")
    frd_a = shared_data("fea", "vtkdata_samples", "mesh.frd")
    palette = tmp_path / "palette.jpg"
    cv2.imwrite(str(palette), cv2.applyColorMap(np.tile(np.arange(256, dtype=np.uint8), (64, 1)), cv2.COLORMAP_JET))
    huge = bytearray(fff.read_bytes())
    # the RawData record's width (at its offset + 2) set to 60000: an absurd size
    import struct

    d_off, count = struct.unpack_from(">ii", huge, 0x18)
    for k in range(count):
        e = d_off + 32 * k
        if struct.unpack_from(">H", huge, e)[0] == 1:
            rec = struct.unpack_from(">i", huge, e + 12)[0]
            struct.pack_into(">H", huge, rec + 2, 60000)
    (tmp_path / "huge.fff").write_bytes(bytes(huge))
    frd_huge = tmp_path / "huge.frd"
    frd_huge.write_text(frd_a.read_text().replace("    2C                           190", "    2C                  999999999999", 1))
    nan_csv = tmp_path / "nan.csv"
    nan_csv.write_text("nan;nan\nnan;nan\n")
    colmap = tmp_path / "colmap"
    colmap.mkdir()
    (colmap / "images.txt").write_text("")
    d3 = tmp_path / "d3"
    d3.mkdir()
    (d3 / "d3plot").write_bytes(shared_data("fea", "lsdyna_d3plot_lasso", "d3plot_node_temperature", "d3plot").read_bytes()[:5000])
    cases = [
        (_corrupt(iguana, tmp_path / "trunc.jpg", truncate=0.3), {}, "truncated|FLIR|past the end"),
        (_corrupt(fff, tmp_path / "trunc.fff", truncate=0.5), {}, "past the end|truncated"),
        (_corrupt(frd_b, tmp_path / "trunc.frd", truncate=0.5), {}, "truncated"),
        (_corrupt(frd_a, tmp_path / "trunc_a.frd", truncate=0.4), {}, "truncated"),
        (_corrupt(shared_data("fea", "vtkdata_samples", "can.vtu"), tmp_path / "trunc.vtu", truncate=0.5), {}, "could not read|no points"),
        (_corrupt(shared_data("fea", "exodus_tusas", "HeatQuad_Gold.e"), tmp_path / "bad.e", truncate=0.0), {}, "not an Exodus"),
        (_corrupt(shared_data("thermal", "flirpy_samples", "example_radiometric.tiff"), tmp_path / "trunc.tiff", truncate=0.1), {"preset": "flir-0.04"}, "OpenCV"),
        (palette, {}, "colour-mapped"),
        (tmp_path / "huge.fff", {}, "absurd"),
        (frd_huge, {}, "absurd"),
        (nan_csv, {}, "no finite"),
        (tmp_path / "frame.xyz", {}, "unknown file type"),
        (tmp_path / "missing.jpg", {}, "no such file"),
        (d3 / "d3plot", {}, "d3plot"),
        (tmp_path / "f.raw", {}, "needs shape"),
    ]
    (tmp_path / "frame.xyz").write_text("x")
    (tmp_path / "f.raw").write_bytes(b"\0" * 16)
    for path, options, message in cases:
        with pytest.raises(ReadError, match=message) as info:
            read(path, **options)
        assert str(path) in str(info.value)
    with pytest.raises(ReadError, match="cameras.txt"):
        import_rig("colmap", colmap / "images.txt", tmp_path, tmp_path / "out")
    assert issubclass(ReadError, ValueError)


FUZZ = r"""
import sys, numpy as np, pathlib, warnings
warnings.simplefilter("ignore")
from thermocarve.readers import ReadError, read
src, kind, rounds, tmp = pathlib.Path(sys.argv[1]), sys.argv[2], int(sys.argv[3]), pathlib.Path(sys.argv[4])
data = src.read_bytes()
rng = np.random.default_rng(7)
bad = 0
for k in range(rounds):
    d = bytearray(data)
    if k % 2:
        d = d[: int(rng.integers(0, len(d)))]
    else:
        for pos in rng.integers(0, len(d), int(rng.integers(1, 64))):
            d[pos] = int(rng.integers(0, 256))
    f = tmp / (f"fuzz{k}" + (src.suffix if kind != "d3plot" else ""))
    if kind == "d3plot":
        f = tmp / f"family{k}"; f.mkdir(); f = f / "d3plot"
    f.write_bytes(bytes(d))
    try:
        read(f)
    except ReadError:
        pass
    except Exception as exc:
        print(f"round {k}: {type(exc).__name__}: {exc}")
        bad += 1
print("OTHER", bad)
"""


@pytest.mark.parametrize(
    "parts",
    [IGUANA + ("IguanaImage.jpg",), ("thermal", "flirpy_samples", "frame_000000_le.fff"), ("fea", "calculix_frd_binary", "thermomech.frd"),
     ("fea", "vtkdata_samples", "mesh.frd"), ("thermal", "flir_sc660_iguana", "Iguana_E0.9.csv"),
     ("fea", "lsdyna_d3plot_lasso", "d3plot_node_temperature", "d3plot")],
    ids=lambda p: p[-1] if p[-1] != "d3plot" else "d3plot",
)
def test_fuzzed_real_files_fail_only_with_read_errors(tmp_path, parts):
    src = shared_data(*parts)
    kind = "d3plot" if parts[-1] == "d3plot" else src.suffix
    proc = subprocess.run([sys.executable, "-c", FUZZ, str(src), kind, "24", str(tmp_path)], capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, f"the reader crashed: {proc.returncode}\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
    assert proc.stdout.strip().endswith("OTHER 0"), proc.stdout[-3000:]


def test_info_json(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "thermocarve", "info", str(shared_data("fea", "vtkdata_samples", "can.vtu")), "--json"],
                          capture_output=True, text=True, check=True)
    info = json.loads(proc.stdout)
    assert info["format"] == "VTK" and info["points"] == 6724
    assert info["arrays"]["EffectivePlasticStrain"]["association"] in ("point", "cell")
    proc = subprocess.run([sys.executable, "-m", "thermocarve", "info", str(shared_data(*IGUANA, "IguanaImage.jpg")), "--json"],
                          capture_output=True, text=True, check=True)
    info = json.loads(proc.stdout)
    assert info["metadata"]["shape"] == [480, 640]
    assert info["metadata"]["radiometric"]["planck_b"] == pytest.approx(1501)
    out = tmp_path / "c.tiff"
    subprocess.run([sys.executable, "-m", "thermocarve", "convert", str(shared_data(*IGUANA, "IguanaImage.jpg")), "-o", str(out), "--emissivity", "0.96"],
                   check=True, capture_output=True)
    converted = cv2.imread(str(out), cv2.IMREAD_UNCHANGED)
    assert converted.dtype == np.float32
    assert np.allclose(converted, read_thermal(shared_data(*IGUANA, "IguanaImage.jpg"), emissivity=0.96).temperature)


def test_reader_algorithms(tmp_path):
    from thermocarve.readers.algorithms import FeaReader, ThermalFrameReader

    r = ThermalFrameReader()
    r.SetFileName(str(shared_data(*IGUANA, "IguanaImage.jpg")))
    r.Update()
    img = r.GetOutputDataObject(0)
    assert img.GetDimensions() == (640, 480, 1)
    assert img.GetPointData().GetArray("Temperature").GetRange()[1] > 40
    f = FeaReader()
    f.SetFileName(str(shared_data("fea", "lsdyna_d3plot_lasso", "d3plot_node_temperature", "d3plot")))
    f.SetOption("temperature_unit", "K")
    f.UpdateInformation()
    steps = f.GetOutputInformation(0).Get(__import__("vtkmodules.vtkCommonExecutionModel", fromlist=["x"]).vtkStreamingDemandDrivenPipeline.TIME_STEPS())
    assert len(steps) == 23
    f.UpdateTimeStep(steps[0])
    t0 = f.GetOutputDataObject(0).GetPointData().GetArray("PredictedTemperature").GetRange()
    assert t0[1] == pytest.approx(1150.0, abs=0.01)
    bad = FeaReader()
    bad.quiet = True
    bad.SetFileName(str(tmp_path / "none.frd"))
    bad.Update()
    assert bad.last_error is not None and bad.GetOutputDataObject(0).GetNumberOfPoints() == 0
