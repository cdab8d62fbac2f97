"""pvpython example: the comparison layout. Measured and predicted side by side on the
FEA surface with linked cameras and one colour-map range, and the difference view.

    thermocarve pvpython docs/examples/comparison_layout.py REPORT_DIR [OUT.png] [STATE.pvsm]

REPORT_DIR is the output of ``thermocarve compare`` (it reads fea-compared.vtp).
"""
import os
import sys

from paraview.simple import *  # noqa: F403

report = sys.argv[1] if len(sys.argv) > 1 else os.environ.get("THERMOCARVE_REPORT", "demo-output/report")
png = sys.argv[2] if len(sys.argv) > 2 else os.path.join(report, "layout.png")
state = sys.argv[3] if len(sys.argv) > 3 else None

data = XMLPolyDataReader(FileName=[os.path.join(report, "fea-compared.vtp")])  # noqa: F405
data.UpdatePipeline()
measured = data.PointData["MeasuredTemperature"].GetRange()
predicted = data.PointData["PredictedTemperature"].GetRange()
lo, hi = min(measured[0], predicted[0]), max(measured[1], predicted[1])
diff = data.PointData["TemperatureDifference"].GetRange()
dmax = max(abs(diff[0]), abs(diff[1]))

layout = CreateLayout("ThermoCarve comparison")  # noqa: F405
layout.SplitHorizontal(0, 1.0 / 3.0)  # cells 1 | 2
layout.SplitHorizontal(2, 0.5)  # cell 2 -> 5 | 6
cells = [1, 5, 6]
views = []
for name, title in (("MeasuredTemperature", "measured (°C)"), ("PredictedTemperature", "predicted (°C)"), ("TemperatureDifference", "measured - predicted (°C)")):
    view = CreateView("RenderView")  # noqa: F405
    layout.AssignView(cells[len(views)], view)
    view.Background = [1, 1, 1]
    try:
        view.UseColorPaletteForBackground = 0
    except AttributeError:
        pass
    view.OrientationAxesVisibility = 0
    display = Show(data, view)  # noqa: F405
    ColorBy(display, ("POINTS", name))  # noqa: F405
    lut = GetColorTransferFunction(name)  # noqa: F405
    if name == "TemperatureDifference":
        lut.ApplyPreset("Cool to Warm", True)
        lut.RescaleTransferFunction(-dmax, dmax)
    else:
        lut.ApplyPreset("Inferno (matplotlib)", True)
        lut.RescaleTransferFunction(lo, hi)  # one range for measured and predicted
    lut.AutomaticRescaleRangeMode = "Never"
    lut.NanColor = [0.6, 0.6, 0.6]
    display.SetScalarBarVisibility(view, True)
    bar = GetScalarBar(lut, view)  # noqa: F405
    bar.Title = title
    bar.ComponentTitle = ""
    bar.TitleColor = [0, 0, 0]
    bar.LabelColor = [0, 0, 0]
    bar.Orientation = "Horizontal"
    bar.WindowLocation = "Lower Center"
    bar.RangeLabelFormat = "%-#6.1f"
    b = data.GetDataInformation().GetBounds()
    c = [(b[0] + b[1]) / 2, (b[2] + b[3]) / 2, (b[4] + b[5]) / 2]
    view.CameraPosition = [c[0] + 400, c[1] + 300, c[2] + 250]
    view.CameraFocalPoint = c
    view.CameraViewUp = [0, 0, 1]
    view.ResetCamera()
    views.append(view)
# linked cameras: turning one turns all
AddCameraLink(views[0], views[1], "measured-predicted")  # noqa: F405
AddCameraLink(views[0], views[2], "measured-difference")  # noqa: F405
layout.SetSize(1500, 500)
SaveScreenshot(png, layout, ImageResolution=[1500, 500])  # noqa: F405
if state:
    SaveState(state)  # noqa: F405
print(png)
