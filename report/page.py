"""The FEA-versus-measurement report: offscreen renders, plots and a self-contained
``report.html`` (images embedded) next to ``summary.json``.

Every number that the HTML shows from the summary carries ``data-key`` (its path in
``summary.json``), so the two can be checked against each other.
"""
from __future__ import annotations

import base64
import json
import os
from pathlib import Path

import numpy as np
from jinja2 import Environment, FileSystemLoader
from markupsafe import Markup, escape
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkCommonCore import vtkLookupTable

from ..filters.diagnosis import part_angle
from ..jsonio import write_json

__all__ = ["render_fields", "write_plots", "write_report"]


def _lut(lo, hi, diverging=False):
    """A VTK lookup table from matplotlib's colour map: inferno for temperatures, the
    diverging coolwarm (ParaView's default "Cool to Warm") for differences; NaN grey."""
    from matplotlib import colormaps

    cmap = colormaps["coolwarm" if diverging else "inferno"]
    lut = vtkLookupTable()
    lut.SetNumberOfTableValues(256)
    lut.SetRange(lo, hi)
    for i, (r, g, b, _) in enumerate(cmap(np.linspace(0.0, 1.0, 256))):
        lut.SetTableValue(i, float(r), float(g), float(b), 1.0)
    lut.SetNanColor(0.55, 0.55, 0.55, 1.0)
    lut.Build()
    return lut


def offscreen_render_window():
    """A render window for off-screen renders: with no X display, VTK's EGL window where
    this VTK has one (the PyPI wheel), so that a headless run neither tries X first nor
    warns about it; else VTK's default window (ParaView's VTK renders through X only)."""
    from vtkmodules.vtkRenderingCore import vtkRenderWindow

    if not os.environ.get("DISPLAY"):
        try:
            from vtkmodules.vtkRenderingOpenGL2 import vtkEGLRenderWindow
        except ImportError:
            pass
        else:
            return vtkEGLRenderWindow()
    return vtkRenderWindow()


def render_fields(mesh, arrays, out_dir, *, ranges, titles, camera_positions, regions=None, size=(640, 480), prefix="view"):
    """Render ``mesh`` once per (array, camera): the same cameras and, per array, the
    given colour range and a legend. Abnormal regions are marked by numbered labels.
    Returns ``{(array, camera_index): path}``."""
    import vtkmodules.vtkRenderingFreeType
    import vtkmodules.vtkRenderingOpenGL2  # noqa: F401
    from vtkmodules.vtkCommonColor import vtkNamedColors  # noqa: F401 - registers colours
    from vtkmodules.vtkFiltersSources import vtkSphereSource
    from vtkmodules.vtkIOImage import vtkPNGWriter
    from vtkmodules.vtkRenderingAnnotation import vtkScalarBarActor
    from vtkmodules.vtkRenderingCore import vtkActor, vtkBillboardTextActor3D, vtkPolyDataMapper, vtkRenderer, vtkWindowToImageFilter

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {}
    # one window (one OpenGL context) for every render
    win = offscreen_render_window()
    win.SetOffScreenRendering(1)
    win.SetSize(*size)
    for name in arrays:
        lo, hi = ranges[name]
        diverging = name in ("TemperatureDifference", "NormalizedDifference", "SymmetryDeviation", "AxialDeviation", "MirrorDeviation")
        lut = _lut(lo, hi, diverging)
        for ci, (position, focal, up) in enumerate(camera_positions):
            ren = vtkRenderer()
            ren.SetBackground(1.0, 1.0, 1.0)
            mapper = vtkPolyDataMapper()
            mapper.SetInputData(mesh)
            mapper.SetScalarModeToUsePointFieldData()
            mapper.SelectColorArray(name)
            mapper.SetLookupTable(lut)
            mapper.SetScalarRange(lo, hi)
            mapper.UseLookupTableScalarRangeOn()
            mapper.ScalarVisibilityOn()
            actor = vtkActor()
            actor.SetMapper(mapper)
            ren.AddActor(actor)
            bar = vtkScalarBarActor()
            bar.SetLookupTable(lut)
            bar.SetTitle(titles.get(name, name))
            bar.SetNumberOfLabels(5)
            bar.SetOrientationToHorizontal()
            bar.SetPosition(0.15, 0.02)
            bar.SetWidth(0.7)
            bar.SetHeight(0.12)
            for prop in (bar.GetTitleTextProperty(), bar.GetLabelTextProperty()):
                prop.SetColor(0.1, 0.1, 0.1)
                prop.ShadowOff()
                prop.ItalicOff()
            ren.AddViewProp(bar)
            for r in regions or []:
                s = vtkSphereSource()
                s.SetCenter(*r["centroid"])
                s.SetRadius(max(1.5, 0.25 * np.sqrt(r["area"])))
                m = vtkPolyDataMapper()
                m.SetInputConnection(s.GetOutputPort())
                a = vtkActor()
                a.SetMapper(m)
                a.GetProperty().SetRepresentationToWireframe()
                a.GetProperty().SetColor(0.0, 0.8, 0.2) if r["class"] == "hotter" else a.GetProperty().SetColor(0.0, 0.6, 1.0)
                ren.AddActor(a)
                t = vtkBillboardTextActor3D()
                t.SetInput(f"R{r['id'] + 1}")
                t.SetPosition(*r["centroid"])
                t.GetTextProperty().SetFontSize(18)
                t.GetTextProperty().SetColor(0.0, 0.5, 0.1)
                t.GetTextProperty().BoldOn()
                ren.AddActor(t)
            cam = ren.GetActiveCamera()
            cam.SetPosition(*position)
            cam.SetFocalPoint(*focal)
            cam.SetViewUp(*up)
            ren.ResetCamera()
            cam.Zoom(1.15)
            win.AddRenderer(ren)
            win.Render()
            grab = vtkWindowToImageFilter()
            grab.SetInput(win)
            grab.ReadFrontBufferOff()
            grab.Update()
            path = out_dir / f"{prefix}-{name}-{ci}.png"
            writer = vtkPNGWriter()
            writer.SetFileName(str(path))
            writer.SetInputConnection(grab.GetOutputPort())
            writer.Write()
            win.RemoveRenderer(ren)
            paths[(name, ci)] = path
    win.Finalize()
    return paths


def write_plots(fea, out_dir, *, axis, axis_point):
    """Scatter of predicted vs measured, histogram of the difference, profiles along the
    height and the angle; PNG paths by name."""
    # figures made directly (no pyplot: no backend state, no GUI toolkit, faster to import)
    from matplotlib.figure import Figure


    pd = fea.GetPointData()
    meas = vtk_to_numpy(pd.GetArray("MeasuredTemperature"))
    pred = vtk_to_numpy(pd.GetArray("PredictedTemperature"))
    diff = vtk_to_numpy(pd.GetArray("TemperatureDifference"))
    pts = vtk_to_numpy(fea.GetPoints().GetData())
    ok = np.isfinite(meas) & np.isfinite(pred)
    out_dir = Path(out_dir)
    paths = {}
    fig = Figure(figsize=(5, 4.5))
    ax = fig.subplots()
    ax.scatter(pred[ok], meas[ok], s=3, alpha=0.4, color="tab:red")
    if ok.any():
        lo, hi = float(min(pred[ok].min(), meas[ok].min())), float(max(pred[ok].max(), meas[ok].max()))
        ax.plot([lo, hi], [lo, hi], "k--", lw=1, label="measured = predicted")
        ax.legend(loc="upper left")
    ax.set_xlabel("predicted temperature (°C)")
    ax.set_ylabel("measured temperature (°C)")
    ax.set_title("predicted vs measured, same grid")
    fig.tight_layout()
    paths["scatter"] = out_dir / "scatter.png"
    fig.savefig(paths["scatter"], dpi=90)
    fig = Figure(figsize=(5, 4.5))
    ax = fig.subplots()
    ax.hist(diff[ok], bins=60, color="tab:blue")
    ax.set_xlabel("measured - predicted (°C)")
    ax.set_ylabel("points")
    ax.set_title("difference")
    fig.tight_layout()
    paths["histogram"] = out_dir / "histogram.png"
    fig.savefig(paths["histogram"], dpi=90)
    axis = np.asarray(axis, dtype=float)
    height = (pts - axis_point) @ axis
    angle = part_angle(pts, axis_point, axis)
    fig = Figure(figsize=(10, 4))
    axes = fig.subplots(1, 2)
    for ax, coord, label, nb in ((axes[0], height, "height along the axis", 40), (axes[1], angle, "angle around the axis (°)", 36)):
        if ok.any():
            edges = np.linspace(coord[ok].min(), coord[ok].max() + 1e-9, nb + 1)
            idx = np.digitize(coord, edges) - 1
            centres = 0.5 * (edges[1:] + edges[:-1])
            for values, name, colour in ((meas, "measured", "tab:red"), (pred, "predicted", "k")):
                means = [np.nanmean(values[ok & (idx == k)]) if np.any(ok & (idx == k)) else np.nan for k in range(nb)]
                ax.plot(centres, means, "-o", ms=3, color=colour, label=name)
        ax.set_xlabel(label)
        ax.set_ylabel("mean temperature (°C)")
        ax.legend()
    axes[0].set_title("profile along the height")
    axes[1].set_title("profile around the axis")
    fig.tight_layout()
    paths["profiles"] = out_dir / "profiles.png"
    fig.savefig(paths["profiles"], dpi=90)
    return paths


def write_cooling_plot(cooling, out_dir):
    """Observed and predicted temperature (medians of each view's samples) against the
    capture time: the cooling the comparison followed. ``None`` when it was off."""
    from matplotlib.figure import Figure

    if not cooling or cooling.get("model") != "heat" or not cooling.get("views"):
        return None
    views = cooling["views"]
    t = np.array([v["time_s"] for v in views]) - min(v["time_s"] for v in views) + cooling["delay_s"]
    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    ax.plot(t, [v["observed_median"] for v in views], "o", color="tab:red", label="observed (median of the view)")
    ax.plot(t, [v["predicted_median"] for v in views], "-", color="k", label="FEA run forward in time, same points")
    ax.axhline(cooling["ambient_c"], color="tab:blue", lw=1, ls=":", label="ambient")
    ax.set_xlabel("time since the press opened (s)")
    ax.set_ylabel("temperature (°C)")
    ax.set_title(f"cooling: τ = {cooling['tau_s']:.0f} s, first shot at {cooling['delay_s']:.0f} s")
    ax.legend()
    fig.tight_layout()
    path = Path(out_dir) / "cooling.png"
    fig.savefig(path, dpi=90)
    return path


def _img(path):
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return Markup(f'<img src="data:image/png;base64,{data}" alt="{escape(Path(path).stem)}">')


def _fmt_number(value, fmt):
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "—"
    return fmt.format(value)


TEMPLATES = Environment(loader=FileSystemLoader(Path(__file__).with_name("templates")), autoescape=True, keep_trailing_newline=True)
TEMPLATES.filters["img"] = _img
TEMPLATES.filters["fmt_number"] = _fmt_number


def write_report(out_dir, summary, renders, plots):
    """Write ``report.html`` (self-contained, from ``templates/report.html.j2``,
    autoescaped) and ``summary.json`` into ``out_dir``."""
    out_dir = Path(out_dir)
    write_json(out_dir / "summary.json", summary)
    cams = sorted({ci for _, ci in renders})
    fields = ("MeasuredTemperature", "PredictedTemperature", "TemperatureDifference")
    render_rows = [[renders[(name, ci)] for name in fields if (name, ci) in renders] for ci in cams]
    transform_text = json.dumps(np.round(np.asarray(summary["registration"]["transform"]), 6).tolist())
    page = TEMPLATES.get_template("report.html.j2").render(s=summary, render_rows=render_rows, plots=plots, transform_text=transform_text)
    (out_dir / "report.html").write_text(page, encoding="utf-8")
    return out_dir / "report.html"
