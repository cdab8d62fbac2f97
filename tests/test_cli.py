"""Every subcommand run once through the command line, as a user runs it (a fresh
process), with the answers known from the simulation's truth or the data's own values."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from .conftest import shared_data


def run(*args, env=None, check=True):
    proc = subprocess.run([sys.executable, "-m", "thermocarve", *map(str, args)], capture_output=True, text=True, env=env, timeout=600)
    if check:
        assert proc.returncode == 0, f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc


def _headless_env():
    """The environment without an X display when this VTK can render without one (the
    PyPI wheel's EGL window); ParaView's VTK renders through X only."""
    env = dict(os.environ)
    try:
        from vtkmodules.vtkRenderingOpenGL2 import vtkEGLRenderWindow  # noqa: F401
    except ImportError:
        return env, False
    env.pop("DISPLAY", None)
    return env, True


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    env, headless = _headless_env()
    proc = run("demo", out, env=env)
    return out, proc, headless


def test_demo_finds_the_injected_defect_and_warns_of_nothing(demo):
    out, proc, headless = demo
    # a normal run prints no warning, also without a display
    assert "WARN" not in proc.stderr and "bad X server" not in proc.stderr, proc.stderr
    summary = json.loads((out / "report" / "summary.json").read_text())
    truth = json.loads((out / "scan" / "truth.json").read_text())
    hotter = [r for r in summary["regions"] if r["class"] == "hotter"]
    assert len(hotter) == 1
    # the defect's centre in the part (FEA) frame, from the simulator's truth
    assert np.linalg.norm(np.array(hotter[0]["centroid"]) - np.array(truth["defect"]["center"])) < 6.0
    assert "R1: hotter" in proc.stdout
    # the views that see the defect early and late disagree about it (it fades): a feature
    # of the part, not of a view; no view is flagged
    assert summary["consistency"]["flagged"] == []
    for name in ("report.html", "measured-fused.vtp", "fea-compared.vtp"):
        assert (out / "report" / name).stat().st_size > 1000


def test_compare_of_the_demo_scan_again(demo, tmp_path):
    out, _, _ = demo
    proc = run("compare", out / "report" / "measured-fused.vtp", out / "scan" / "fea_nominal.vtu", "-o", tmp_path / "again")
    summary = json.loads((tmp_path / "again" / "summary.json").read_text())
    truth = json.loads((out / "scan" / "truth.json").read_text())
    # from the fused mesh alone (no frames to fuse onto the FEA) the visual hull's blind
    # spots (the cup's inside, closed over at the flange) map wrong temperatures across, so
    # other regions may appear, and the fusion's cooling is only undone per point (the heat
    # that flowed along the sheet is not): the defect must be among them
    assert summary["cooling"]["model"] == "heat" and "fused mesh" in summary["cooling"]["source"]  # the FEA run forward to the mesh's time
    hotter = [r for r in summary["regions"] if r["class"] == "hotter"]
    assert any(np.linalg.norm(np.array(r["centroid"]) - np.array(truth["defect"]["center"])) < 10.0 for r in hotter)
    assert "points compared" in proc.stdout


def test_simulate_writes_a_scan_that_info_describes(tmp_path):
    run("simulate", tmp_path / "s", "--object", "sphere", "--views", "6", "--size", "80x60", "--noise", "0")
    scan = json.loads((tmp_path / "s" / "scan.json").read_text())
    assert len(scan["views"]) == 6 and scan["cameras"]["ir"]["width"] == 80
    info = json.loads(run("info", tmp_path / "s", "--json").stdout)
    assert info["format"] == "thermocarve.scan" and info["metadata"]["views"] == 6
    assert len(info["time_steps"]) == 6  # one capture time a view (20 s apart by default)


def test_compare_2d_of_a_top_view(tmp_path):
    # a defect on the cup's bottom seen from above (the simulator's ring at 89° elevation)
    run("simulate", tmp_path / "top", "--object", "cup", "--views", "1", "--rings", "89", "--defect", "0:0:12:6", "--noise", "0.1")
    proc = run("compare-2d", tmp_path / "top", tmp_path / "top" / "fea_nominal.vtu", "-o", tmp_path / "out")
    summary = json.loads((tmp_path / "out" / "summary-2d.json").read_text())
    assert summary["view"] == "r0-00"
    assert (tmp_path / "out" / "difference-2d.png").stat().st_size > 1000
    assert "2-D comparison of view r0-00" in proc.stdout
    assert summary["verdict"]["given"] and summary["verdict"]["iou"] > 0.9
    # the FEA placed 25 mm off the part: the projection misses the silhouette, no verdict (exit 3)
    placement = np.array(json.loads((tmp_path / "top" / "scan.json").read_text())["part_placement"]["to_world"])
    placement[:3, 3] += [25.0, 0.0, 25.0]
    (tmp_path / "off.json").write_text(json.dumps(placement.tolist()))
    proc = run("compare-2d", tmp_path / "top", tmp_path / "top" / "fea_nominal.vtu", "-o", tmp_path / "off", "--transform", tmp_path / "off.json", check=False)
    assert proc.returncode == 3 and "IoU" in proc.stderr


def test_import_rig_of_the_middlebury_dino(tmp_path):
    folder = shared_data("multiview", "middlebury_dinoSparseRing")
    good = folder / "dinoSR_good_silhouette_images.txt"
    proc = run("import-rig", "middlebury", folder / "dinoSR_par.txt", "--images", folder, "-o", tmp_path / "dino", "--views", good, "--length-unit", "m")
    scan = json.loads((tmp_path / "dino" / "scan.json").read_text())
    assert len(scan["views"]) == len(good.read_text().split()) == 15
    assert scan["units"]["length"] == "m"
    assert "scan written" in proc.stdout


def test_a_user_error_is_a_message_and_a_bug_is_not_hidden(tmp_path):
    # a camera.json without K: the message names the file and the field (exit 2)
    camera = tmp_path / "camera.json"
    camera.write_text(json.dumps({"format": "thermocarve.camera", "version": 1, "distortion": [0, 0, 0, 0, 0]}))
    image = tmp_path / "frame.png"
    import cv2

    cv2.imwrite(str(image), np.zeros((40, 40), np.uint8))
    proc = run("calibrate-turntable", image, image, "--camera", camera, "--target", "chessboard:9x6:25", "-o", tmp_path / "rig.json", check=False)
    assert proc.returncode == 2
    assert "camera.json: field 'K' is missing" in proc.stderr and "Traceback" not in proc.stderr
    # a file of another kind
    camera.write_text(json.dumps({"format": "thermocarve.rig", "version": 1}))
    proc = run("calibrate-turntable", image, image, "--camera", camera, "--target", "chessboard:9x6:25", "-o", tmp_path / "rig.json", check=False)
    assert proc.returncode == 2 and "field 'format' is 'thermocarve.rig', expected 'thermocarve.camera'" in proc.stderr
    # a version this ThermoCarve does not read
    camera.write_text(json.dumps({"format": "thermocarve.camera", "version": 7, "K": np.eye(3).tolist()}))
    proc = run("calibrate-turntable", image, image, "--camera", camera, "--target", "chessboard:9x6:25", "-o", tmp_path / "rig.json", check=False)
    assert proc.returncode == 2 and "field 'version' is 7" in proc.stderr


def test_diagnose_without_the_fea_finds_the_demo_defect_against_the_cups_own_symmetry(demo, tmp_path):
    out, _, _ = demo
    proc = run("diagnose", out / "scan", "-o", tmp_path / "diag")
    summary = json.loads((tmp_path / "diag" / "summary.json").read_text())
    truth = json.loads((out / "scan" / "truth.json").read_text())
    P = np.array(truth["part_to_world"])
    # the axis found from the shape is the part's (its z placed on the turntable)
    axis = np.array(summary["axis"]["direction"])
    assert summary["axis"]["round_part"] and axis @ P[:3, 2] > np.cos(np.deg2rad(1.0))
    offset = np.array(summary["axis"]["point"]) - P[:3, 3]
    assert np.linalg.norm(offset - (offset @ axis) * axis) < 1.0
    # one region, hotter, at the defect's angle and height about that axis
    assert len(summary["regions"]) == 1 and summary["regions"][0]["class"] == "hotter"
    centre = P[:3, :3] @ np.array(truth["defect"]["center"]) + P[:3, 3]
    from thermocarve.filters.diagnosis import part_angle

    found = np.array(summary["regions"][0]["centroid"])
    point = np.array(summary["axis"]["point"])
    d_angle = (part_angle(found[None], point, axis)[0] - part_angle(centre[None], point, axis)[0] + 180.0) % 360.0 - 180.0
    assert abs(d_angle) < 10.0
    assert abs((found - centre) @ axis) < 20.0
    assert "R1: hotter" in proc.stdout and (tmp_path / "diag" / "report.html").stat().st_size > 10000


def test_a_thermometer_reading_is_compared_with_the_fused_field(demo, tmp_path):
    from thermocarve.readers.vtk_files import read_vtk_dataset
    from thermocarve.vtkglue.arrays import get_array, polydata_arrays

    out, _, _ = demo
    # the truth at the first shot on the wall opposite the defect, from the simulator's sheet
    field = read_vtk_dataset(out / "scan" / "truth-field.vtp")
    pts, _ = polydata_arrays(field)
    a = np.deg2rad(220.0)
    k = int(np.argmin(np.linalg.norm(pts - [60.5 * np.cos(a), 60.5 * np.sin(a), 30.0], axis=1)))
    truth = get_array(field.GetPointData(), "TemperatureAtFirstShot")[k]
    x, y, z = pts[k]
    proc = run("compare", out / "scan", out / "scan" / "fea_nominal.vtu", "-o", tmp_path / "ref", f"--reference={x},{y},{z}:{truth:.3f}")
    summary = json.loads((tmp_path / "ref" / "summary.json").read_text())
    (reading,) = summary["references"]
    assert reading["distance"] < 2.0 and abs(reading["difference"]) < 0.5
    assert "reference at" in proc.stdout and "Reference readings" in (tmp_path / "ref" / "report.html").read_text()
    bad = run("compare", out / "scan", out / "scan" / "fea_nominal.vtu", "-o", tmp_path / "bad", "--reference", "1,2:3", check=False)
    assert bad.returncode == 2 and "X,Y,Z:T" in bad.stderr


def test_the_command_line_loads_a_stage_only_for_the_command_that_needs_it():
    # building the parser (every command's options, `thermocarve --help`) loads none of
    # the stages, VTK nor the simulator; a command loads what it runs
    code = ("import sys\nfrom thermocarve.cli import build_parser, main\nbuild_parser()\n"
            "heavy = ('vtkmodules', 'scipy.stats', 'matplotlib', 'thermocarve.report', 'thermocarve.simulation.scan_simulator', "
            "'thermocarve.calibration', 'thermocarve.acquisition', 'thermocarve.filters.pipeline')\n"
            "print(sorted(m for m in sys.modules if m.startswith(heavy)))\n"
            "main(['turntable', 'simulated', 'status'])\n"
            "print('acquisition' if 'thermocarve.acquisition.turntable' in sys.modules else 'none')")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert lines[0] == "[]", lines[0]
    assert lines[-1] == "acquisition"
    help_text = run("--help").stdout
    for command in ("simulate", "demo", "capture", "turntable", "calibrate", "calibrate-turntable", "reconstruct", "compare", "diagnose",
                    "compare-2d", "plan", "info", "convert", "import-rig"):
        assert command in help_text, command
