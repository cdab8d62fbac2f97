"""The pyvista API for notebooks and scripts, and its example script in docs."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def test_the_example_script_runs_and_finds_the_defect(tmp_path):
    import cv2

    proc = subprocess.run([sys.executable, str(ROOT / "docs" / "examples" / "notebook.py"), str(tmp_path / "nb")], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    numbers = json.loads((tmp_path / "nb" / "numbers.json").read_text())
    truth = json.loads((tmp_path / "nb" / "scan" / "truth.json").read_text())
    hotter = [r for r in numbers["regions"] if r["class"] == "hotter"]
    assert len(hotter) == 1 and np.linalg.norm(np.array(hotter[0]["centroid"]) - truth["defect"]["center"]) < 6.0
    for name in ("fused.png", "difference.png", "symmetry.png"):
        img = cv2.imread(str(tmp_path / "nb" / name))
        assert img is not None and 0.05 < (img.min(axis=2) < 240).mean() < 0.8, name


def test_the_datasets_wrap_the_vtk_outputs_without_a_copy():
    import pyvista

    import thermocarve.notebook as tc
    from thermocarve.vtkglue.arrays import add_array, polydata

    poly = polydata(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]))
    add_array(poly.GetPointData(), "Temperature", [20.0, 30.0, 40.0])
    mesh = tc.wrap(poly)
    assert isinstance(mesh, pyvista.PolyData)
    mesh.point_data["Temperature"][0] = 99.0  # the same memory as the VTK array
    assert poly.GetPointData().GetArray("Temperature").GetValue(0) == 99.0
