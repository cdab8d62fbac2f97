"""ThermoCarve from a script or a notebook, with pyvista (run by the tests in both
Python worlds):

    python docs/examples/notebook.py OUT_DIR

simulates a small cup scan, reconstructs it, compares it with its FEA, diagnoses it
without the FEA, and saves the pictures.
"""
import json
import sys
from pathlib import Path

import thermocarve.notebook as tc
from thermocarve.simulation.scan_simulator import SimulationSettings, simulate_scan

out = Path(sys.argv[1] if len(sys.argv) > 1 else "notebook-output")
scan = out / "scan"
simulate_scan(scan, kind="cup", defect=(40.0, 30.0, 12.0, 6.0), settings=SimulationSettings(size=(200, 150), noise=0.1))

mesh, summary = tc.reconstruct(scan)  # a pyvista.PolyData, the VTK output wrapped
print(f"fused mesh: {mesh.n_points} points, volume {mesh.volume:.0f} mm^3")
tc.plot(mesh, "Temperature", screenshot=out / "fused.png")

fea, measured, comparison = tc.compare(scan, scan / "fea_nominal.vtu")
print(f"{len(comparison['regions'])} region(s); difference RMS {comparison['statistics']['difference_rms']:.2f} °C")
tc.plot(fea, "TemperatureDifference", screenshot=out / "difference.png")

diagnosed, diagnosis = tc.diagnose(mesh)
tc.plot(diagnosed, "AxialDeviation", screenshot=out / "symmetry.png")
(out / "numbers.json").write_text(json.dumps({"points": int(mesh.n_points), "regions": comparison["regions"],
                                              "diagnosis_regions": diagnosis["regions"], "axis": diagnosis["axis"]}, indent=1))
