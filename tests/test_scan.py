"""The scan format: round trip and one table of bad inputs."""
import json
import shutil

import numpy as np
import pytest

from thermocarve.scan import ScanError, load_scan, read_frame, read_mask, save_scan, write_frame, write_mask
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan


@pytest.fixture(scope="module")
def small_scan(tmp_path_factory):
    out = tmp_path_factory.mktemp("scan")
    settings = SimulationSettings(size=(64, 48), rings=[RingSpec(0.0, 340.0, 4)], noise=0.0)
    simulate_scan(out, kind="sphere", settings=settings)
    return out


def test_round_trip(small_scan, tmp_path):
    scan = load_scan(small_scan)
    assert len(scan.views) == 4
    copy = tmp_path / "copy"
    shutil.copytree(small_scan, copy)
    save_scan(scan, copy)
    again = load_scan(copy)
    assert json.loads((copy / "scan.json").read_text()) == json.loads((small_scan / "scan.json").read_text())
    for a, b in zip(scan.views, again.views):
        assert np.array_equal(scan.camera(a).P, again.camera(b).P)
        assert np.array_equal(scan.frame(a), again.frame(b))
    frame = scan.frame(0)
    assert frame.dtype == np.float32 and frame.shape == (48, 64)
    assert scan.mask(0).dtype == bool


def test_masks_and_visual_frames_read_back_as_written(tmp_path):
    """The PNGs written with their own zlib settings hold the pixels given, to the bit."""
    rng = np.random.default_rng(3)
    mask = rng.random((48, 64)) < 0.4
    mask[10:30, 20:50] = True
    write_mask(tmp_path / "m.png", mask)
    assert np.array_equal(read_mask(tmp_path / "m.png"), mask)
    rgb = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    write_frame(tmp_path / "v.png", rgb, modality="visual")
    assert np.array_equal(read_frame(tmp_path / "v.png", modality="visual"), rgb)


def test_view_given_by_projection_matrix(small_scan, tmp_path):
    folder = tmp_path / "p"
    shutil.copytree(small_scan, folder)
    data = json.loads((folder / "scan.json").read_text())
    scan = load_scan(small_scan)
    cam = scan.camera(0)
    view = data["views"][0]
    for key in ("R", "t", "camera"):
        view.pop(key)
    view["P"] = (3.7 * cam.P).tolist()
    view["size"] = [64, 48]
    (folder / "scan.json").write_text(json.dumps(data))
    loaded = load_scan(folder)
    assert np.allclose(loaded.camera(0).P, cam.P, atol=1e-9)


def _mutations():
    def version(d):
        d["version"] = 99

    def missing_image(d):
        d["views"][1]["image"] = "frames/nothere.tiff"

    def unknown_camera(d):
        d["views"][0]["camera"] = "visual9"

    def bad_shape(d):
        d["views"][2]["R"] = [[1, 0], [0, 1]]

    def not_rotation(d):
        d["views"][0]["R"] = [[1, 0, 0], [0, 2, 0], [0, 0, 1]]

    def wrong_size(d):
        d["cameras"]["ir"]["width"] = 80

    def leaves_folder(d):
        d["views"][0]["image"] = "../outside.tiff"

    def absolute(d):
        d["views"][0]["mask"] = "/etc/passwd"

    def bad_k(d):
        d["cameras"]["ir"]["K"] = [[1, 2, 3]]

    def bad_bounds(d):
        d["bounds"] = [1, 0, 0, 1, 0, 1]

    def no_views(d):
        d["views"] = []

    def bad_format(d):
        d["format"] = "something.else"

    return [
        (version, "version", "unknown format version"),
        (missing_image, r"views\[1\]\.image", "missing"),
        (unknown_camera, r"views\[0\]\.camera", "unknown camera"),
        (bad_shape, r"views\[2\]\.R", "shape"),
        (not_rotation, r"views\[0\]\.R", "not a rotation"),
        (wrong_size, r"views\[0\]\.image", "camera 'ir' is 80x48"),
        (leaves_folder, r"views\[0\]\.image", "leaves the scan folder"),
        (absolute, r"views\[0\]\.mask", "relative"),
        (bad_k, r"cameras\.ir\.K", "shape"),
        (bad_bounds, "bounds", "min < max"),
        (no_views, "views", "non-empty"),
        (bad_format, "format", "thermocarve.scan"),
    ]


@pytest.mark.parametrize(("mutate", "field", "message"), _mutations(), ids=lambda x: getattr(x, "__name__", None))
def test_invalid_scan(small_scan, tmp_path, mutate, field, message):
    folder = tmp_path / "bad"
    shutil.copytree(small_scan, folder)
    data = json.loads((folder / "scan.json").read_text())
    mutate(data)
    (folder / "scan.json").write_text(json.dumps(data))
    with pytest.raises(ScanError, match=message) as info:
        load_scan(folder)
    text = str(info.value)
    assert "scan.json" in text  # names the file
    assert __import__("re").search(field, text)  # and the field


def test_not_json_and_missing_file(tmp_path):
    with pytest.raises(ScanError, match="no scan.json"):
        load_scan(tmp_path)
    (tmp_path / "scan.json").write_text("{not json")
    with pytest.raises(ScanError, match="not valid JSON"):
        load_scan(tmp_path)


def test_integer_frame_is_refused(small_scan, tmp_path):
    import cv2

    folder = tmp_path / "int"
    shutil.copytree(small_scan, folder)
    cv2.imwrite(str(folder / "frames" / "r0-00.tiff"), np.zeros((48, 64), np.uint16))
    scan = load_scan(folder)
    with pytest.raises(ScanError, match="float32"):
        scan.frame(0)


def test_loading_a_scan_decodes_no_frame(small_scan, monkeypatch):
    # load_scan checks every frame's and mask's size from its header; the pixels are
    # decoded when a frame is used
    import cv2

    calls = []
    real = cv2.imread
    monkeypatch.setattr(cv2, "imread", lambda *a, **k: calls.append(a[0]) or real(*a, **k))
    scan = load_scan(small_scan)
    assert calls == []
    scan.frame(0)
    assert len(calls) == 1


def test_a_comparison_decodes_each_frame_once(small_scan, tmp_path, monkeypatch):
    # reconstruction and the fusion onto the FEA share the frames read once
    import thermocarve.scan as scan_module
    from thermocarve.report.run import run_compare

    folder = tmp_path / "cup"
    simulate_scan(folder, kind="cup", settings=SimulationSettings(size=(96, 72), rings=[RingSpec(0.0, 340.0, 6)], noise=0.0))
    calls = []
    real = scan_module.read_frame
    monkeypatch.setattr(scan_module, "read_frame", lambda *a, **k: calls.append(a[0]) or real(*a, **k))
    run_compare(folder, folder / "fea_nominal.vtu", tmp_path / "report", level=5)
    assert sorted(calls) == sorted({*calls}) and len(calls) == 6


def test_views_read_back_from_vtk_as_the_scan_holds_them(small_scan):
    # a scan's views through VTK (its multiblock) and back: the cameras' numbers to the bit,
    # the field arrays copies (changing one leaves the view's data as it was)
    from vtkmodules.util.numpy_support import vtk_to_numpy

    from thermocarve.vtkglue.views import get_field, multiblock_views, scan_multiblock

    scan = load_scan(small_scan)
    mb = scan_multiblock(scan)
    for view, back in zip(scan.views, multiblock_views(mb)):
        cam = scan.camera(view)
        for a, b in ((cam.K, back.camera.K), (cam.R, back.camera.R), (cam.t, back.camera.t), (cam.distortion, back.camera.distortion)):
            assert a.dtype == b.dtype == np.float64 and np.array_equal(a, b)
        assert back.time == view.time and back.id == view.id
    fd = mb.GetBlock(0).GetFieldData()
    K = get_field(fd, "CameraK")
    assert K.shape == (9,) and np.array_equal(K, vtk_to_numpy(fd.GetArray("CameraK")))
    K[0] = -1.0
    assert fd.GetArray("CameraK").GetValue(0) == scan.camera(scan.views[0]).K[0, 0]
