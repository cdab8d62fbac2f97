"""The attack suite: bad or odd inputs through every command, each answered by a clean
message (exit code 2) that names the file and field or the option, never a traceback
and never a result. Table-driven: one row a case."""
import copy
import json
import shutil

import numpy as np
import pytest

from thermocarve.cli import main
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A small sound scan (a cup, 4 views of 64x48, its FEA) to break in many ways."""
    root = tmp_path_factory.mktemp("attack")
    simulate_scan(root / "scan", kind="cup", settings=SimulationSettings(size=(64, 48), rings=[RingSpec(0.0, 340.0, 4)], noise=0.0))
    return root


def _set(path, value):
    """A function that sets ``data[path...] = value`` in a copy of scan.json's dict
    (``value`` DELETE removes the key)."""

    def change(data):
        target = data
        for key in path[:-1]:
            target = target[key]
        if value is DELETE:
            del target[path[-1]]
        else:
            target[path[-1]] = value
        return data

    return change


DELETE = object()
NAN = float("nan")

# (case id, change to scan.json, words the message must hold)
SCAN_CASES = [
    ("not-an-object", lambda d: [d], "scan.json"),
    ("format", _set(["format"], "other.scan"), "format"),
    ("version", _set(["version"], 99), "version"),
    ("no-views", _set(["views"], []), "views"),
    ("views-not-list", _set(["views"], {"a": 1}), "views"),
    ("no-cameras", _set(["cameras"], {}), "camera"),
    ("cameras-list", _set(["cameras"], [1, 2]), "cameras"),
    ("K-lower", _set(["cameras", "ir", "K"], [[100, 0, 31.5], [5, 100, 23.5], [0, 0, 1]]), "cameras.ir.K"),
    ("K-negative-focal", _set(["cameras", "ir", "K"], [[-100, 0, 31.5], [0, 100, 23.5], [0, 0, 1]]), "cameras.ir.K"),
    ("K-shape", _set(["cameras", "ir", "K"], [[100, 0], [0, 100]]), "cameras.ir.K"),
    ("K-string", _set(["cameras", "ir", "K"], "identity"), "cameras.ir.K"),
    ("K-nan", _set(["cameras", "ir", "K"], [[NAN, 0, 31.5], [0, 100, 23.5], [0, 0, 1]]), "cameras.ir.K"),
    ("K22", _set(["cameras", "ir", "K"], [[100, 0, 31.5], [0, 100, 23.5], [0, 0, 2]]), "cameras.ir.K"),
    ("K-missing", _set(["cameras", "ir", "K"], DELETE), "K"),
    ("width-zero", _set(["cameras", "ir", "width"], 0), "width"),
    ("width-string", _set(["cameras", "ir", "width"], "wide"), "width"),
    ("width-not-frames", _set(["cameras", "ir", "width"], 80), "80"),
    ("height-negative", _set(["cameras", "ir", "height"], -48), "height"),
    ("distortion-short", _set(["cameras", "ir", "distortion"], [0.1]), "distortion"),
    ("distortion-text", _set(["cameras", "ir", "distortion"], ["a", 0, 0, 0, 0]), "distortion"),
    ("distortion-nan", _set(["cameras", "ir", "distortion"], [NAN, 0, 0, 0, 0]), "distortion"),
    ("modality", _set(["cameras", "ir", "modality"], "x-ray"), "modality"),
    ("view-camera-unknown", _set(["views", 0, "camera"], "nope"), "camera"),
    ("view-R-shape", _set(["views", 0, "R"], [[1, 0], [0, 1]]), "views[0].R"),
    ("view-R-not-rotation", _set(["views", 0, "R"], [[2, 0, 0], [0, 1, 0], [0, 0, 1]]), "views[0].R"),
    ("view-R-mirror", _set(["views", 0, "R"], [[-1, 0, 0], [0, 1, 0], [0, 0, 1]]), "views[0].R"),
    ("view-R-nan", _set(["views", 0, "R"], [[NAN, 0, 0], [0, 1, 0], [0, 0, 1]]), "views[0].R"),
    ("view-R-string", _set(["views", 0, "R"], "I"), "views[0].R"),
    ("view-t-short", _set(["views", 0, "t"], [0, 1]), "views[0].t"),
    ("view-t-text", _set(["views", 0, "t"], ["a", "b", "c"]), "views[0].t"),
    ("view-t-inf", _set(["views", 0, "t"], [0, float("inf"), 340]), "views[0].t"),
    ("view-no-pose", lambda d: (d["views"][0].pop("R"), d["views"][0].pop("t"), d)[-1], "views[0]"),
    ("view-P-rank", lambda d: (d["views"][0].pop("R"), d["views"][0].pop("t"), d["views"][0].update(P=[[1, 0, 0, 0], [2, 0, 0, 0], [0, 0, 0, 1]]), d)[-1],
     "views[0].P"),
    ("view-time-text", _set(["views", 0, "time"], "noon"), "views[0].time"),
    ("view-time-nan", _set(["views", 0, "time"], NAN), "views[0].time"),
    ("view-image-missing", _set(["views", 0, "image"], "frames/none.tiff"), "none.tiff"),
    ("view-image-outside", _set(["views", 0, "image"], "../outside.tiff"), "views[0].image"),
    ("view-image-absolute", _set(["views", 0, "image"], "/etc/passwd"), "views[0].image"),
    ("view-image-number", _set(["views", 0, "image"], 5), "views[0].image"),
    ("view-mask-missing", _set(["views", 0, "mask"], "masks/none.png"), "none.png"),
    ("view-id-duplicate", lambda d: (d["views"][1].update(id=d["views"][0]["id"]), d)[-1], "id"),
    ("view-not-object", _set(["views", 0], "r0-00"), "views[0]"),
    ("emissivity-zero", _set(["environment", "emissivity"], 0), "environment.emissivity"),
    ("emissivity-five", _set(["environment", "emissivity"], 5), "environment.emissivity"),
    ("emissivity-text", _set(["environment", "emissivity"], "high"), "environment.emissivity"),
    ("emissivity-nan", _set(["environment", "emissivity"], NAN), "environment.emissivity"),
    ("humidity-five", _set(["environment", "humidity"], 5), "environment.humidity"),
    ("humidity-negative", _set(["environment", "humidity"], -0.1), "environment.humidity"),
    ("ambient-text", _set(["environment", "ambient"], "warm"), "environment.ambient"),
    ("ambient-nan", _set(["environment", "ambient"], NAN), "environment.ambient"),
    ("reflected-null", _set(["environment", "reflected"], None), "environment.reflected"),
    ("surface-unknown", _set(["environment", "surface"], "chrome"), "environment.surface"),
    ("converted-with-text", _set(["environment", "converted_with"], "flir"), "environment.converted_with"),
    ("converted-with-emissivity", _set(["environment", "converted_with"], {"emissivity": 2, "reflected": 20}), "environment.converted_with.emissivity"),
    ("converted-with-planck", _set(["environment", "converted_with"], {"emissivity": 1, "reflected": 20, "planck": {"R1": 1}}),
     "environment.converted_with.planck"),
    ("environment-list", _set(["environment"], [1, 2]), "environment"),
    ("units-list", _set(["units"], ["mm"]), "units"),
    ("units-length", _set(["units", "length"], "furlong"), "units.length"),
    ("units-length-number", _set(["units", "length"], 3), "units.length"),
    ("bounds-short", _set(["bounds"], [0, 1, 2]), "bounds"),
    ("bounds-nan", _set(["bounds"], [NAN, 1, 0, 1, 0, 1]), "bounds"),
    ("bounds-inverted", _set(["bounds"], [10, -10, 0, 1, 0, 1]), "bounds"),
    ("bounds-text", _set(["bounds"], "all"), "bounds"),
    ("placement-shape", _set(["part_placement", "to_world"], [[1, 0], [0, 1]]), "part_placement"),
    ("placement-nan", _set(["part_placement", "to_world"], [[NAN, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]), "part_placement"),
    ("placement-scaled", _set(["part_placement", "to_world"], [[2, 0, 0, 0], [0, 2, 0, 0], [0, 0, 2, 0], [0, 0, 0, 1]]), "part_placement"),
    ("placement-text", _set(["part_placement"], "on the table"), "part_placement"),
    ("name-number", _set(["name"], 42), "name"),
]


def _write_scan(base, tmp_path, change):
    scan = tmp_path / "scan"
    shutil.copytree(base / "scan", scan)
    data = json.loads((scan / "scan.json").read_text())
    data = change(copy.deepcopy(data))
    (scan / "scan.json").write_text(json.dumps(data))
    return scan


def _run(argv, capsys):
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("case, change, words", SCAN_CASES, ids=[c[0] for c in SCAN_CASES])
@pytest.mark.parametrize("command", ["reconstruct", "compare"])
def test_a_broken_scan_json_is_refused_naming_the_field(base, tmp_path, capsys, case, change, words, command):
    scan = _write_scan(base, tmp_path, change)
    if command == "reconstruct":
        argv = ["reconstruct", scan, "-o", tmp_path / "out.vtp"]
    else:
        argv = ["compare", scan, base / "scan" / "fea_nominal.vtu", "-o", tmp_path / "report"]
    code, _, err = _run(argv, capsys)
    assert code == 2, err
    assert words in err and "Traceback" not in err, err
    assert not (tmp_path / "out.vtp").exists() and not (tmp_path / "report").exists()


def _scan_file_cases():
    return [
        ("empty", b""),
        ("not-json", b"{this is not json"),
        ("truncated", b'{"format": "thermocarve.scan", "version": 1, "views": [{"id": '),
        ("binary", bytes(range(256)) * 4),
        ("nan-literal", b'{"format": "thermocarve.scan", "version": NaN}'),
    ]


@pytest.mark.parametrize("case, content", _scan_file_cases(), ids=[c[0] for c in _scan_file_cases()])
def test_a_scan_json_that_is_not_json_is_refused(base, tmp_path, capsys, case, content):
    scan = tmp_path / "scan"
    shutil.copytree(base / "scan", scan)
    (scan / "scan.json").write_bytes(content)
    code, _, err = _run(["reconstruct", scan, "-o", tmp_path / "out.vtp"], capsys)
    assert code == 2 and "scan.json" in err and "Traceback" not in err, err


def _frame_cases():
    return [
        ("empty", b""),
        ("garbage", b"\x00\x01 not an image" * 50),
        ("truncated-tiff", None),
        ("png-text", b"\x89PNG\r\n\x1a\n" + b"0" * 100),
    ]


@pytest.mark.parametrize("case, content", _frame_cases(), ids=[c[0] for c in _frame_cases()])
def test_a_broken_frame_is_refused_naming_it(base, tmp_path, capsys, case, content):
    scan = tmp_path / "scan"
    shutil.copytree(base / "scan", scan)
    frame = scan / "frames" / "r0-01.tiff"
    frame.write_bytes(frame.read_bytes()[:200] if content is None else content)
    code, _, err = _run(["reconstruct", scan, "-o", tmp_path / "out.vtp"], capsys)
    assert code == 2 and "r0-01.tiff" in err and "Traceback" not in err, err


# (case id, arguments after the command and its inputs, words the message must hold)
RECONSTRUCT_OPTIONS = [
    ("level-zero", ["--level", "0"], "level"),
    ("level-huge", ["--level", "30"], "level"),
    ("level-text", ["--level", "deep"], "--level"),
    ("tolerance-zero", ["--tolerance", "0"], "tolerance"),
    ("tolerance-more-than-views", ["--tolerance", "9"], "tolerance"),
    ("min-cosine-above-one", ["--min-cosine", "1.5"], "min_cosine"),
    ("min-cosine-negative", ["--min-cosine", "-0.1"], "min_cosine"),
    ("silhouette-margin-negative", ["--silhouette-margin", "-1"], "silhouette_margin"),
    ("face-budget-negative", ["--face-budget", "-5"], "face"),
    ("cooling-text", ["--cooling", "cold"], "--cooling"),
    ("cooling-negative", ["--cooling", "-5"], "--cooling"),
    ("cooling-zero", ["--cooling", "0"], "--cooling"),
    ("cooling-nan", ["--cooling", "nan"], "--cooling"),
    ("reference-bogus", ["--reference", "last"], "--reference"),
    ("silhouettes-bogus", ["--silhouettes", "magic"], "--silhouettes"),
    ("outside-image-bogus", ["--outside-image", "maybe"], "--outside-image"),
]


@pytest.mark.parametrize("case, options, words", RECONSTRUCT_OPTIONS, ids=[c[0] for c in RECONSTRUCT_OPTIONS])
def test_bad_reconstruct_options(base, tmp_path, capsys, case, options, words):
    code, _, err = _run(["reconstruct", base / "scan", "-o", tmp_path / "out.vtp", *options], capsys)
    assert code == 2 and words in err and "Traceback" not in err, err
    assert not (tmp_path / "out.vtp").exists()


def test_reconstruct_output_names(base, tmp_path, capsys):
    for argv, words in ((["-o", tmp_path / "out.txt"], ".vtp"), (["-o", base / "scan" / "scan.json"], ".vtp"),
                        (["-o", tmp_path / "a.vtp", "--summary", base / "scan" / "scan.json"], "scan.json"),
                        (["-o", tmp_path / "a.vtp", "--summary", tmp_path / "a.vtp"], "same")):
        code, _, err = _run(["reconstruct", base / "scan", *argv], capsys)
        assert code == 2 and words in err, (argv, err)


COMPARE_OPTIONS = [
    ("tolerance-nan", ["--tolerance", "nan"], "tolerance"),
    ("tolerance-negative", ["--tolerance", "-1"], "tolerance"),
    ("tolerance-zero", ["--tolerance", "0"], "tolerance"),
    ("tolerance-inf", ["--tolerance", "inf"], "tolerance"),
    ("tolerance-text", ["--tolerance", "tight"], "--tolerance"),
    ("min-area-negative", ["--min-area", "-1"], "area"),
    ("min-area-nan", ["--min-area", "nan"], "area"),
    ("level-zero", ["--level", "0"], "level"),
    ("material-unknown", ["--material", "unobtainium"], "unobtainium"),
    ("cooling-text", ["--cooling", "yes"], "--cooling"),
    ("cooling-negative", ["--cooling", "-185"], "--cooling"),
    ("cooling-inf", ["--cooling", "inf"], "--cooling"),
    ("delay-negative", ["--transfer-delay", "-3"], "--transfer-delay"),
    ("delay-nan", ["--transfer-delay", "nan"], "--transfer-delay"),
    ("delay-text", ["--transfer-delay", "soon"], "--transfer-delay"),
    ("reference-two-numbers", ["--reference=1,2:30"], "--reference"),
    ("reference-no-value", ["--reference=1,2,3"], "--reference"),
    ("reference-text", ["--reference=a,b,c:d"], "--reference"),
    ("reference-nan", ["--reference=1,2,3:nan"], "--reference"),
    ("reference-inf-point", ["--reference=inf,2,3:40"], "--reference"),
    ("transform-missing", ["--initial-transform", "/nonexistent/t.json"], "t.json"),
]


@pytest.mark.parametrize("case, options, words", COMPARE_OPTIONS, ids=[c[0] for c in COMPARE_OPTIONS])
def test_bad_compare_options(base, tmp_path, capsys, case, options, words):
    code, _, err = _run(["compare", base / "scan", base / "scan" / "fea_nominal.vtu", "-o", tmp_path / "report", *options], capsys)
    assert code == 2 and words in err and "Traceback" not in err, err
    assert not (tmp_path / "report").exists()


TRANSFORMS = [
    ("empty", ""),
    ("not-json", "[[1, 0"),
    ("shape", "[[1, 0], [0, 1]]"),
    ("text", '"identity"'),
    ("nan", json.dumps([[NAN, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]).replace("NaN", "NaN")),
    ("strings", json.dumps([["a"] * 4] * 4)),
    ("object-without-matrix", json.dumps({"transform_of": "nothing"})),
    ("zeros", json.dumps(np.zeros((4, 4)).tolist())),
    ("shear", json.dumps([[1, 0.5, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])),
    ("mirror", json.dumps([[-1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])),
    ("projective-row", json.dumps([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0.1, 0, 0, 1]])),
]


@pytest.mark.parametrize("case, text", TRANSFORMS, ids=[c[0] for c in TRANSFORMS])
def test_a_bad_initial_transform_is_refused(base, tmp_path, capsys, case, text):
    path = tmp_path / "t.json"
    path.write_text(text)
    code, out, err = _run(["compare", base / "scan", base / "scan" / "fea_nominal.vtu", "-o", tmp_path / "report", "--initial-transform", path], capsys)
    assert code == 2 and "t.json" in err and "Traceback" not in err, err


FEA_FILES = [
    ("missing", None, "nope.vtu"),
    ("empty", b"", "fea.vtu"),
    ("garbage", b"<VTKFile garbage" * 20, "fea.vtu"),
    ("text-extension", b"x y z\n1 2 3\n", "fea.txt"),
    ("binary-noise", bytes(np.random.default_rng(0).integers(0, 256, 4000, dtype=np.uint8)), "fea.e"),
    ("truncated-vtu", "truncate", "fea.vtu"),
]


@pytest.mark.parametrize("case, content, name", FEA_FILES, ids=[c[0] for c in FEA_FILES])
def test_a_bad_fea_file_is_refused_naming_it(base, tmp_path, capsys, case, content, name):
    path = tmp_path / name
    if content == "truncate":
        data = (base / "scan" / "fea_nominal.vtu").read_bytes()
        path.write_bytes(data[: len(data) // 3])
    elif content is not None:
        path.write_bytes(content)
    for argv in (["compare", base / "scan", path, "-o", tmp_path / "report"], ["info", path]):
        code, _, err = _run(argv, capsys)
        assert code == 2 and name in err and "Traceback" not in err, (argv[0], err)


SIMULATE_OPTIONS = [
    ("size-zero", ["--size", "0x0"], "--size"),
    ("size-text", ["--size", "big"], "--size"),
    ("size-huge", ["--size", "99999x5"], "--size"),
    ("views-zero", ["--views", "0"], "views"),
    ("views-negative", ["--views", "-3"], "views"),
    ("rings-text", ["--rings", "up"], "--rings"),
    ("rings-steep", ["--rings", "95"], "--rings"),
    ("defect-short", ["--defect", "1:2:3"], "--defect"),
    ("defect-text", ["--defect", "a:b:c:d"], "--defect"),
    ("defect-outside", ["--defect", "0:500:5:5"], "defect height"),
    ("defect-radius", ["--defect", "0:30:0:5"], "radius"),
    ("noise-negative", ["--noise", "-1"], "noise"),
    ("blur-negative", ["--blur", "-2"], "blur"),
    ("cooling-zero", ["--cooling", "0"], "cooling_tau"),
    ("cooling-negative", ["--cooling", "-5"], "cooling_tau"),
    ("cooling-too-slow", ["--cooling", "100000"], "radiation alone"),
    ("shot-interval-nan", ["--shot-interval", "nan"], "shot_interval"),
    ("shot-interval-negative", ["--shot-interval", "-1"], "shot_interval"),
    ("transfer-delay-negative", ["--transfer-delay", "-1", "--cooling", "100"], "transfer_delay"),
    ("cooling-model-bogus", ["--cooling-model", "fourier"], "--cooling-model"),
    ("heat-model-on-a-sphere", ["--object", "sphere", "--cooling", "100", "--cooling-model", "heat"], "sheet"),
    ("object-bogus", ["--object", "teapot"], "--object"),
    ("surface-bogus", ["--surface", "chrome"], "--surface"),
    ("ambient-nan", ["--ambient", "nan"], "ambient"),
    ("focal-negative", ["--focal", "-100"], "focal"),
]


@pytest.mark.parametrize("case, options, words", SIMULATE_OPTIONS, ids=[c[0] for c in SIMULATE_OPTIONS])
def test_bad_simulate_options(tmp_path, capsys, case, options, words):
    code, _, err = _run(["simulate", tmp_path / "s", "--size", "64x48", "--views", "2", *options], capsys)
    assert code == 2 and words in err and "Traceback" not in err, err
    assert not (tmp_path / "s").exists()


CALIBRATE_TARGETS = [
    ("no-size", "chessboard:9x6", "'chessboard:9x6'"),
    ("bad-grid", "chessboard:axb:25", "'chessboard:axb:25'"),
    ("negative-size", "chessboard:9x6:-5", "'chessboard:9x6:-5'"),
    ("unknown-kind", "hexagons:9x6:25", "hexagons"),
    ("tiny-grid", "chessboard:1x1:25", "chessboard"),
    ("box-faces", "box:7x5:20:9", "box"),
]


@pytest.mark.parametrize("case, target, words", CALIBRATE_TARGETS, ids=[c[0] for c in CALIBRATE_TARGETS])
def test_bad_calibration_targets(base, tmp_path, capsys, case, target, words):
    image = base / "scan" / "frames" / "r0-00.tiff"
    code, _, err = _run(["calibrate", image, "--target", target, "-o", tmp_path / "camera.json"], capsys)
    assert code == 2 and words in err and "Traceback" not in err, err
    assert not (tmp_path / "camera.json").exists()


def test_bad_calibration_images(tmp_path, capsys):
    garbage = tmp_path / "garbage.png"
    garbage.write_bytes(b"not a png at all" * 10)
    for images, words in (([tmp_path / "none.png"], "none.png"), ([garbage], "garbage.png")):
        code, _, err = _run(["calibrate", *images, "--target", "chessboard:9x6:25", "-o", tmp_path / "camera.json"], capsys)
        assert code == 2 and words in err and "Traceback" not in err, err


CAMERA_FILES = [
    ("not-json", "{", "camera.json"),
    ("list", "[1, 2]", "camera.json"),
    ("format", json.dumps({"format": "other", "version": 1}), "format"),
    ("no-K", json.dumps({"format": "thermocarve.camera", "version": 1, "image_size": [64, 48], "distortion": [0, 0, 0, 0, 0]}), "K"),
    ("K-text", json.dumps({"format": "thermocarve.camera", "version": 1, "K": "eye", "image_size": [64, 48], "distortion": [0] * 5}), "K"),
    ("size-text", json.dumps({"format": "thermocarve.camera", "version": 1, "K": [[100, 0, 32], [0, 100, 24], [0, 0, 1]], "image_size": "vga",
                              "distortion": [0] * 5}), "image_size"),
]


@pytest.mark.parametrize("case, text, words", CAMERA_FILES, ids=[c[0] for c in CAMERA_FILES])
def test_a_bad_camera_file_is_refused_naming_the_field(base, tmp_path, capsys, case, text, words):
    camera = tmp_path / "camera.json"
    camera.write_text(text)
    image = base / "scan" / "frames" / "r0-00.tiff"
    code, _, err = _run(["calibrate-turntable", image, image, "--camera", camera, "--target", "chessboard:9x6:25", "-o", tmp_path / "rig.json"], capsys)
    assert code == 2 and words in err and "Traceback" not in err, err
    assert not (tmp_path / "rig.json").exists()


RIG_FILES = [
    ("not-json", "{"),
    ("list", "[]"),
    ("format", json.dumps({"format": "other", "version": 1})),
    ("rings-text", json.dumps({"format": "thermocarve.rig", "version": 1, "rings": "many"})),
]


@pytest.mark.parametrize("case, text", RIG_FILES, ids=[c[0] for c in RIG_FILES])
def test_a_bad_rig_file_is_refused_by_capture_and_import(tmp_path, capsys, case, text):
    rig = tmp_path / "rig.json"
    rig.write_text(text)
    code, _, err = _run(["capture", tmp_path / "cap", "--turntable", "simulated", "--camera", "simulated", "--rig", rig, "--views", "2"], capsys)
    assert code == 2 and "rig.json" in err and "Traceback" not in err, err
    images = tmp_path / "images"
    images.mkdir()
    code, _, err = _run(["import-rig", "thermocarve", rig, "--images", images, "-o", tmp_path / "imported"], capsys)
    assert code == 2 and "rig.json" in err and "Traceback" not in err, err


DIAGNOSE_OPTIONS = [
    ("tolerance-nan", ["--tolerance", "nan"], "tolerance"),
    ("tolerance-negative", ["--tolerance", "-2"], "tolerance"),
    ("missing-input", None, "nothing.vtp"),
    ("cooling-bogus", ["--cooling", "frozen"], "--cooling"),
]


@pytest.mark.parametrize("case, options, words", DIAGNOSE_OPTIONS, ids=[c[0] for c in DIAGNOSE_OPTIONS])
def test_bad_diagnose_inputs(base, tmp_path, capsys, case, options, words):
    measured = tmp_path / "nothing.vtp" if options is None else base / "scan"
    code, _, err = _run(["diagnose", measured, "-o", tmp_path / "diag", *(options or [])], capsys)
    assert code == 2 and words in err and "Traceback" not in err, err
    assert not (tmp_path / "diag").exists()


def test_info_options_and_inputs(base, tmp_path, capsys):
    code, _, err = _run(["info", base / "scan" / "fea_nominal.vtu", "--option", "bogus=1"], capsys)
    assert code == 2 and "bogus" in err and "Traceback" not in err, err
    code, _, err = _run(["info", tmp_path / "nope.vtu"], capsys)
    assert code == 2 and "nope.vtu" in err, err
    npy = tmp_path / "huge.npy"
    npy.write_bytes(b"\x93NUMPY\x01\x00v\x00{'descr': '<f8', 'fortran_order': False, 'shape': (200000, 200000), }" + b" " * 40 + b"\n")
    code, _, err = _run(["info", npy], capsys)
    assert code == 2 and "huge.npy" in err and "Traceback" not in err, err


def test_the_suite_holds_two_hundred_cases():
    # the parametrised tables above, counted (each scan case runs for two commands)
    n = (2 * len(SCAN_CASES) + len(_scan_file_cases()) + len(_frame_cases()) + len(RECONSTRUCT_OPTIONS) + len(COMPARE_OPTIONS) + len(TRANSFORMS)
         + len(FEA_FILES) + len(SIMULATE_OPTIONS) + len(CALIBRATE_TARGETS) + len(CAMERA_FILES) + len(RIG_FILES) + len(DIAGNOSE_OPTIONS))
    assert n >= 200, n
