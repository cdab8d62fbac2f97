"""pvpython example: the whole ThermoCarve pipeline on a scan and its FEA file, with
screenshots. Run it with ThermoCarve's environment:

    thermocarve pvpython docs/examples/pipeline.py demo-output/scan demo-output/scan/fea_nominal.vtu out-dir [level]

It writes out-dir/fused.png (the measured temperature on the reconstructed part),
out-dir/difference.png (measured - predicted on the FEA surface) and out-dir/numbers.json.
Paths can also come from the environment (THERMOCARVE_SCAN, THERMOCARVE_FEA,
THERMOCARVE_OUT), as ``paraview --script`` passes no arguments.
"""
import json
import os
import sys

from paraview.simple import *  # noqa: F403

args = sys.argv[1:]
scan_dir = args[0] if len(args) > 0 else os.environ["THERMOCARVE_SCAN"]
fea_file = args[1] if len(args) > 1 else os.environ["THERMOCARVE_FEA"]
out_dir = args[2] if len(args) > 2 else os.environ.get("THERMOCARVE_OUT", "pipeline-output")
level = int(args[3]) if len(args) > 3 else 8
os.makedirs(out_dir, exist_ok=True)

# the plugin is loaded from PV_PLUGIN_PATH (thermocarve pvpython sets it); load it if not
if "ThermoCarveScan" not in globals():
    import thermocarve.paraview_env as tcenv

    LoadPlugin(str(tcenv.plugin_folder() / "ThermoCarve.py"), ns=globals())  # noqa: F405

scan = ThermoCarveScan(FileName=os.path.join(scan_dir, "scan.json"))  # noqa: F405
silhouettes = ThermoCarveSilhouettes(Input=scan)  # noqa: F405
carving = ThermoCarveOctreeCarving(Input=silhouettes)  # noqa: F405
carving.MaxLevel = level
surface = ThermoCarveSurface(Input=carving)  # noqa: F405
fused = ThermoCarveFusion(Input=surface, Views=silhouettes)  # noqa: F405
fused.UpdatePipeline()

fea = ThermoCarveFEAResult(FileName=fea_file)  # noqa: F405
difference = ThermoCarveDifference(Input=fused, Reference=fea)  # noqa: F405
difference.UpdatePipeline()


def screenshot(source, array, path, title, cmap="Inferno (matplotlib)", symmetric=False, position=(350, 300, -450), up=(0, 1, 0)):
    view = CreateRenderView()  # noqa: F405
    view.ViewSize = [800, 600]
    view.Background = [1, 1, 1]
    view.OrientationAxesVisibility = 0
    try:
        view.UseColorPaletteForBackground = 0
    except AttributeError:
        pass
    display = Show(source, view)  # noqa: F405
    ColorBy(display, ("POINTS", array))  # noqa: F405
    lut = GetColorTransferFunction(array)  # noqa: F405
    lut.ApplyPreset(cmap, True)
    lut.NanColor = [0.6, 0.6, 0.6]
    rng = source.PointData[array].GetRange()
    if symmetric:
        m = max(abs(rng[0]), abs(rng[1]))
        rng = (-m, m)
    lut.RescaleTransferFunction(rng[0], rng[1])
    display.SetScalarBarVisibility(view, True)
    bar = GetScalarBar(lut, view)  # noqa: F405
    bar.Title = title
    bar.ComponentTitle = ""
    bar.TitleColor = [0, 0, 0]
    bar.LabelColor = [0, 0, 0]
    bar.WindowLocation = "Lower Center"
    bar.Orientation = "Horizontal"
    bar.RangeLabelFormat = "%-#6.1f"
    bounds = source.GetDataInformation().GetBounds()
    centre = [(bounds[0] + bounds[1]) / 2, (bounds[2] + bounds[3]) / 2, (bounds[4] + bounds[5]) / 2]
    view.CameraPosition = [centre[i] + position[i] for i in range(3)]
    view.CameraFocalPoint = centre
    view.CameraViewUp = list(up)
    view.ResetCamera()
    SaveScreenshot(path, view, ImageResolution=[800, 600])  # noqa: F405
    Delete(view)  # noqa: F405


screenshot(fused, "Temperature", os.path.join(out_dir, "fused.png"), "measured temperature (°C)")
# the FEA surface lives in the part's frame: its axis is z
screenshot(difference, "TemperatureDifference", os.path.join(out_dir, "difference.png"), "measured - predicted (°C)", cmap="Cool to Warm",
           symmetric=True, position=(400, 300, 250), up=(0, 0, 1))

# numbers for a check against the plain-Python pipeline
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkFiltersCore import vtkMassProperties

mesh = servermanager.Fetch(fused)  # noqa: F405
mp = vtkMassProperties()
mp.SetInputData(mesh)
mp.Update()
import numpy as np

t = vtk_to_numpy(mesh.GetPointData().GetArray("Temperature"))
summary = json.loads(servermanager.Fetch(difference).GetFieldData().GetAbstractArray("ComparisonSummary").GetValue(0))  # noqa: F405
numbers = {
    "volume": mp.GetVolume(),
    "area": mp.GetSurfaceArea(),
    "n_points": mesh.GetNumberOfPoints(),
    "temperature": {"min": float(np.nanmin(t)), "max": float(np.nanmax(t)), "mean": float(np.nanmean(t))},
    "regions": summary["regions"],
}
with open(os.path.join(out_dir, "numbers.json"), "w") as fh:
    json.dump(numbers, fh, indent=1)
print(json.dumps({k: v for k, v in numbers.items() if k != "regions"}))
