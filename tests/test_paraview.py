"""The ParaView plugin in real ParaView: pvpython, the GUI, and client/server.

ParaView must be installed (make test installs Debian's); a missing ParaView fails
these tests (CI also sets THERMOCARVE_REQUIRE_PARAVIEW=1).
"""
import json
import os
import selectors
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from thermocarve.paraview_env import paraview_environment, paraview_site, plugin_folder, xvfb_command
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan

from .conftest import ROOT, shared_data

SCRIPTS = Path(__file__).parent / "paraview_scripts"
LEVEL = 7


def _require_paraview():
    if shutil.which("pvpython") and shutil.which("xvfb-run"):
        return
    # make test installs Debian's ParaView and xvfb; without them these tests fail, never skip
    pytest.fail("ParaView (pvpython) and xvfb-run are required: run 'make test' (it installs them) or apt-get install paraview python3-paraview xvfb")


def pv(program, args, timeout=600, env=None):
    _require_paraview()
    env = env or paraview_environment()
    # the suite runs under one virtual display (make test); a display per process would have
    # two "xvfb-run -a" race for one display number when they start together
    cmd = [program, *map(str, args)] if env.get("DISPLAY") else [*xvfb_command(), program, *map(str, args)]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout, check=False)
    return proc


def _err(proc):
    """The head (where the cause is) and the tail (the stack) of a process' error output."""
    e = proc.stderr
    return e if len(e) <= 6000 else f"{e[:3000]}\n...\n{e[-3000:]}"


def _result(proc):
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    pytest.fail(f"no result from ParaView (exit {proc.returncode}):\n{proc.stdout[-3000:]}\n{_err(proc)}")


@pytest.fixture(scope="module")
def cup(tmp_path_factory):
    out = tmp_path_factory.mktemp("pvcup")
    simulate_scan(out, kind="cup", defect=(40.0, 45.0, 12.0, 6.0), settings=SimulationSettings(size=(320, 240), rings=[RingSpec(0.0, 340.0, 18)], noise=0.1))
    return out


def _plain_python_numbers(scan_dir):
    """The plain-Python pipeline's numbers, computed on ParaView's own VTK (the plugin's)."""
    pv_python = Path(paraview_site()).parents[2] / "bin" / "python"
    code = (
        "import json,sys,numpy as np\n"
        "from thermocarve.filters.pipeline import reconstruct\n"
        f"mesh, s = reconstruct(sys.argv[1], level={LEVEL})\n"
        "from vtkmodules.util.numpy_support import vtk_to_numpy\n"
        "t = vtk_to_numpy(mesh.GetPointData().GetArray('Temperature'))\n"
        "print('RESULT ' + json.dumps({'volume': s['volume'], 'n_points': s['n_points'], 'temperature': "
        "{'min': float(np.nanmin(t)), 'max': float(np.nanmax(t)), 'mean': float(np.nanmean(t))}}))\n"
    )
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    proc = subprocess.run([str(pv_python), "-c", code, str(scan_dir)], capture_output=True, text=True, timeout=600, check=False, env=env)
    return _result(proc)


def _same(a, b, rel=1e-6):
    assert a["n_points"] == b["n_points"]
    assert a["volume"] == pytest.approx(b["volume"], rel=rel)
    for k in ("min", "max", "mean"):
        assert a["temperature"][k] == pytest.approx(b["temperature"][k], rel=rel)


def _check_screenshot(path):
    import cv2

    img = cv2.imread(str(path))
    assert img is not None, path
    img = img[:, :, ::-1].astype(int)
    H, W, _ = img.shape
    non_white = np.any(img < 235, axis=2)
    assert 0.03 < non_white.mean() < 0.8, "blank or filled"
    rows, cols = np.nonzero(non_white[: int(0.8 * H)])
    assert rows.min() > 2 and cols.min() > 2 and cols.max() < W - 3, "the part leaves the frame"
    legend = img[int(0.82 * H):, int(0.2 * W):int(0.8 * W)]
    assert (np.ptp(legend, axis=2) > 60).mean() > 0.01, "no colour legend"


def test_pvpython_example_pipeline_equals_plain_python(cup, tmp_path):
    out = tmp_path / "pipeline"
    proc = pv("pvpython", [ROOT / "docs" / "examples" / "pipeline.py", cup, cup / "fea_nominal.vtu", out, LEVEL])
    assert proc.returncode == 0, _err(proc)
    numbers = json.loads((out / "numbers.json").read_text())
    _same(numbers, _plain_python_numbers(cup))
    assert any(r["class"] == "hotter" for r in numbers["regions"])
    for name in ("fused.png", "difference.png"):
        _check_screenshot(out / name)


def test_every_filter_and_reader_and_bad_input(cup):
    proc = pv("pvpython", [SCRIPTS / "every_proxy.py", cup, cup / "fea_nominal.vtu", shared_data("thermal", "flirpy_samples", "frame_000000_le.fff"),
                           shared_data("fea", "lsdyna_d3plot_lasso", "d3plot_node_temperature", "d3plot")])
    result = _result(proc)
    created = result["created"]
    octree_class = created.pop("ThermoCarveOctreeCarving_octree_class")
    for name, count in created.items():
        if not name.endswith("_times") and "_range_" not in name:
            assert count > 0, name
    # the FEA run forward: 0..400 s by 20 s, cooler at 200 s than at the press opening
    assert created["ThermoCarveCoolingFEA_times"] == 21
    assert created["ThermoCarveCoolingFEA_range_at_200"][1] < created["ThermoCarveCoolingFEA_range_at_0"][1] - 10.0
    assert created["ThermoCarveScan_times"] == 18
    # the carving as ParaView's octree: the surface from its band is the image's surface
    assert octree_class == "vtkHyperTreeGrid"
    assert created["ThermoCarveSurface_from_octree"] == created["ThermoCarveSurface"]
    # the cup's 18 level views: some points unseen (inside, the bottom), some seen by several
    assert created["ThermoCarveCoverage_range_ViewCount"][0] == 0 and created["ThermoCarveCoverage_range_ViewCount"][1] >= 3
    assert created["ThermoCarveLSDYNAd3plot_times"] == 23
    assert created["ThermoCarveThermalFrame"] == 320 * 240
    assert created["ThermoCarveFrameComparison2D"] == 320 * 240  # the view's image
    # every method ParaView offers can work in a pipeline ("background" needs a frame it cannot give)
    assert set(result["silhouette_methods"]) == {"auto", "otsu", "threshold", "color", "expression", "mask"}
    bad = result["bad"]
    assert bad["scan"] == 0 and bad["silhouettes_after_bad_scan"] == 0
    assert bad["carving_good_then_bad"][0] > 0 and bad["carving_good_then_bad"][1] == 0  # empty, never stale
    assert bad["fea"] == 0 and bad["frame"] == 0
    assert "tolerance must be an integer" in proc.stdout + proc.stderr  # the message reaches ParaView's output


def test_gui_loads_the_plugin_with_its_menu(tmp_path):
    out = tmp_path / "gui.json"
    env = paraview_environment()
    env["THERMOCARVE_GUI_OUT"] = str(out)
    env["HOME"] = str(tmp_path)  # a clean settings folder
    proc = pv("paraview", ["--dr", f"--script={SCRIPTS / 'gui_check.py'}"], timeout=300, env=env)
    assert out.exists(), f"the GUI did not run the script (exit {proc.returncode}):\n{_err(proc)}"
    found = json.loads(out.read_text())
    filters = ["ThermoCarveSilhouettes", "ThermoCarveOctreeCarving", "ThermoCarveSurface", "ThermoCarveFusion", "ThermoCarveThermalFromStrain",
               "ThermoCarveRegistration", "ThermoCarveDifference", "ThermoCarveDiagnosis", "ThermoCarveReferenceFusion", "ThermoCarveFrameComparison"]
    for name in filters:
        assert found.get(name, {}).get("menu") == "ThermoCarve", name
    for name in ("ThermoCarveScanReader", "ThermoCarveThermalFrameReader", "ThermoCarveFEAReader", "ThermoCarveLSDynaReader"):
        assert name in found, name


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_client_server_equals_the_local_run(cup):
    _require_paraview()
    port = _free_port()
    env = paraview_environment()
    env.pop("PV_PLUGIN_PATH")  # the client loads the plugin onto the server, as a user would
    env.pop("DISPLAY", None)  # the server renders nothing: no X server (two xvfb-run -a starting together can pick one display)
    server = subprocess.Popen(["pvserver", f"--server-port={port}", "--timeout=10"], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        # pvserver says when it accepts connections: wait for that line (no polling),
        # reading the pipe's bytes as they come (a buffered reader would hold them back)
        deadline = time.time() + 60
        said = b""
        with selectors.DefaultSelector() as sel:
            sel.register(server.stdout, selectors.EVENT_READ)
            while b"Accepting connection" not in said:
                left = deadline - time.time()
                if left <= 0 or not sel.select(timeout=left):
                    pytest.fail(f"pvserver did not start: {said!r}")
                chunk = os.read(server.stdout.fileno(), 4096)
                if not chunk:
                    pytest.fail(f"pvserver stopped: {said!r}")
                said += chunk
        proc = pv("pvpython", [SCRIPTS / "client_server.py", port, plugin_folder() / "ThermoCarve.py", cup, LEVEL])
        remote = _result(proc)
    finally:
        server.terminate()
        try:
            server.wait(timeout=20)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()
        server.stdout.close()
    assert remote["remote"] is True
    _same(remote, _plain_python_numbers(cup))


def _mpiexec(ranks):
    """``mpiexec -n ranks`` (Debian's OpenMPI comes with ParaView); as root OpenMPI needs
    its allow-run-as-root flag, and on a small machine more ranks than cores."""
    if shutil.which("mpiexec") is None:
        pytest.fail("mpiexec is required (Debian's paraview package brings OpenMPI's): run 'make test'")
    flags = ["--allow-run-as-root"] if os.geteuid() == 0 else []
    return ["mpiexec", *flags, "--oversubscribe", "-n", str(ranks)]


def _mesh_by_point(path):
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkFiltersCore import vtkMassProperties
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    reader = vtkXMLPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    mesh = reader.GetOutput()
    mp = vtkMassProperties()
    mp.SetInputData(mesh)
    mp.Update()
    pts = vtk_to_numpy(mesh.GetPoints().GetData())
    order = np.lexsort(pts.T[::-1])
    return pts[order], vtk_to_numpy(mesh.GetPointData().GetArray("Temperature"))[order], mp.GetVolume()


def test_mpiexec_two_ranks_of_pvbatch_equal_one_rank(cup, tmp_path):
    """ParaView's parallel engine: the carving splits its first-level cubes across two
    ranks, the fusion its views; the pieces assemble to the one-rank mesh."""
    _require_paraview()
    env = paraview_environment()
    example = ROOT / "docs" / "examples" / "parallel.py"
    one = _result(pv("pvbatch", [example, cup, tmp_path / "one.vtp", LEVEL], env=env))
    # as the docs say: mpiexec starts the launcher, which becomes pvbatch on each rank
    cmd = [*_mpiexec(2), sys.executable, "-m", "thermocarve", "pvbatch", str(example), str(cup), str(tmp_path / "two.vtp"), str(LEVEL)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, check=False)
    two = _result(proc)
    assert one["ranks"] == 1 and one["CarvingRanks"] == 1 and one["FusionRanks"] == 1
    assert two["ranks"] == 2 and two["CarvingRanks"] == 2 and two["FusionRanks"] == 2  # the work was shared
    assert two["n_points"] == one["n_points"] and two["n_cells"] == one["n_cells"]
    p1, t1, v1 = _mesh_by_point(tmp_path / "one.vtp")
    p2, t2, v2 = _mesh_by_point(tmp_path / "two.vtp")
    assert v2 == v1 and np.array_equal(p1, p2)
    seen = np.isfinite(t1)
    assert seen.mean() > 0.3 and np.array_equal(seen, np.isfinite(t2))
    assert np.abs(t1[seen] - t2[seen]).max() <= 1e-6


def test_launcher_says_what_is_missing(tmp_path):
    env = dict(os.environ)
    env["PATH"] = str(tmp_path)  # no ParaView on this PATH
    proc = subprocess.run([sys.executable, "-m", "thermocarve", "pvpython", "x.py"], env=env, capture_output=True, text=True, check=False)
    assert proc.returncode == 2
    assert "pvpython" in proc.stderr and "apt-get install paraview" in proc.stderr


_CONNECT_CHURN = """
import ctypes, os, sys
x = ctypes.CDLL("libX11.so.6")
x.XOpenDisplay.restype = ctypes.c_void_p
x.XCloseDisplay.argtypes = [ctypes.c_void_p]
failed = 0
for _ in range(int(sys.argv[1])):
    d = x.XOpenDisplay(None)
    if d:
        x.XCloseDisplay(d)
    else:
        failed += 1
os.write(1, f"FAILED {failed}\\n".encode())  # one write: the three processes' lines never interleave (unbuffered or not)
"""


def _connect_churn(env, prefix=()):
    """Three processes each open and close an X connection 400 times at once, the way
    render windows come and go in a test run or a batch of pvpython scripts: every
    connection must be accepted."""
    script = " ".join(f"{sys.executable} -c \"$CHURN\" 400 &" for _ in range(3)) + " wait"
    env = {**env, "CHURN": _CONNECT_CHURN}
    proc = subprocess.run([*prefix, "bash", "-c", script], env=env, capture_output=True, text=True, timeout=120, check=False)
    counts = [int(line.split()[1]) for line in proc.stdout.splitlines() if line.startswith("FAILED ")]
    assert len(counts) == 3, proc.stdout + proc.stderr
    return counts


def test_virtual_display_accepts_every_connection():
    _require_paraview()
    # the launcher's own virtual display (thermocarve pvpython/paraview without DISPLAY)
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "XAUTHORITY")}
    hint = "X connections were dropped: the virtual X server resets when its last client leaves (start Xvfb with -noreset)"
    assert _connect_churn(env, xvfb_command()) == [0, 0, 0], hint
    # and the one the suite runs under (make test)
    assert os.environ.get("DISPLAY"), "the suite runs under a display (make test starts one)"
    assert _connect_churn(dict(os.environ)) == [0, 0, 0], hint
