"""The FEA-versus-measurement report: offscreen renders, plots and a self-contained
``report.html`` (images embedded) next to ``summary.json``.

Every number that the HTML shows from the summary carries ``data-key`` (its path in
``summary.json``), so the two can be checked against each other.
"""
from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import numpy as np
from vtkmodules.util.numpy_support import vtk_to_numpy

__all__ = ["render_fields", "write_plots", "write_report"]


def _lut(lo, hi, diverging=False):
    from vtkmodules.vtkCommonCore import vtkLookupTable

    lut = vtkLookupTable()
    lut.SetNumberOfTableValues(256)
    lut.SetRange(lo, hi)
    for i in range(256):
        x = i / 255.0
        if diverging:  # blue - white - red
            if x < 0.5:
                r, g, b = 2 * x, 2 * x, 1.0
            else:
                r, g, b = 1.0, 2 * (1 - x), 2 * (1 - x)
        else:  # an inferno-like ramp: black, purple, orange, yellow
            r = min(1.0, 1.6 * x)
            g = max(0.0, min(1.0, 1.8 * (x - 0.35)))
            b = max(0.0, min(1.0, 0.9 * np.sin(np.pi * min(x * 1.4, 1.0)))) if x < 0.75 else max(0.0, 1.5 * (x - 0.8))
        lut.SetTableValue(i, r, g, b, 1.0)
    lut.SetNanColor(0.55, 0.55, 0.55, 1.0)
    lut.Build()
    return lut


def render_fields(mesh, arrays, out_dir, *, ranges, titles, camera_positions, regions=None, size=(640, 480), prefix="view"):
    """Render ``mesh`` once per (array, camera): the same cameras and, per array, the
    given colour range and a legend. Abnormal regions are marked by numbered labels.
    Returns ``{(array, camera_index): path}``."""
    from vtkmodules.vtkCommonColor import vtkNamedColors  # noqa: F401 - registers colours
    from vtkmodules.vtkFiltersSources import vtkSphereSource
    from vtkmodules.vtkIOImage import vtkPNGWriter
    from vtkmodules.vtkRenderingAnnotation import vtkScalarBarActor
    from vtkmodules.vtkRenderingCore import vtkActor, vtkBillboardTextActor3D, vtkPolyDataMapper, vtkRenderer, vtkRenderWindow, vtkWindowToImageFilter

    import vtkmodules.vtkRenderingFreeType  # noqa: F401
    import vtkmodules.vtkRenderingOpenGL2  # noqa: F401

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name in arrays:
        lo, hi = ranges[name]
        diverging = name in ("TemperatureDifference", "NormalizedDifference", "SymmetryDeviation")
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
            win = vtkRenderWindow()
            win.SetOffScreenRendering(1)
            win.SetSize(*size)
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
            win.Finalize()
            paths[(name, ci)] = path
    return paths


def write_plots(fea, out_dir, *, axis, axis_point):
    """Scatter of predicted vs measured, histogram of the difference, profiles along the
    height and the angle; PNG paths by name."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .diagnosis import part_angle

    pd = fea.GetPointData()
    meas = vtk_to_numpy(pd.GetArray("MeasuredTemperature"))
    pred = vtk_to_numpy(pd.GetArray("PredictedTemperature"))
    diff = vtk_to_numpy(pd.GetArray("TemperatureDifference"))
    pts = vtk_to_numpy(fea.GetPoints().GetData())
    ok = np.isfinite(meas) & np.isfinite(pred)
    out_dir = Path(out_dir)
    paths = {}
    fig, ax = plt.subplots(figsize=(5, 4.5))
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
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(5, 4.5))
    ax.hist(diff[ok], bins=60, color="tab:blue")
    ax.set_xlabel("measured - predicted (°C)")
    ax.set_ylabel("points")
    ax.set_title("difference")
    fig.tight_layout()
    paths["histogram"] = out_dir / "histogram.png"
    fig.savefig(paths["histogram"], dpi=90)
    plt.close(fig)
    axis = np.asarray(axis, dtype=float)
    height = (pts - axis_point) @ axis
    angle = part_angle(pts, axis_point, axis)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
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
    plt.close(fig)
    return paths


def _img(path):
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(Path(path).stem)}">'


def _num(value, key, fmt="{:.2f}"):
    text = "—" if value is None or (isinstance(value, float) and not np.isfinite(value)) else fmt.format(value)
    return f'<span data-key="{html.escape(key)}">{text}</span>'


def write_report(out_dir, summary, renders, plots):
    """Write ``report.html`` (self-contained) and ``summary.json`` into ``out_dir``."""
    out_dir = Path(out_dir)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1), encoding="utf-8")
    s = summary
    reg = s["registration"]
    stats = s["statistics"]
    rows = []
    for i, r in enumerate(s["regions"]):
        c = r["centroid"]
        rows.append(
            f"<tr><td>R{r['id'] + 1}</td><td class='{r['class']}'>{r['class']}</td>"
            f"<td>({_num(c[0], f'regions.{i}.centroid.0', '{:.1f}')}, {_num(c[1], f'regions.{i}.centroid.1', '{:.1f}')}, {_num(c[2], f'regions.{i}.centroid.2', '{:.1f}')})</td>"
            f"<td>{_num(r.get('angle_deg'), f'regions.{i}.angle_deg', '{:.1f}')}</td><td>{_num(r['area'], f'regions.{i}.area', '{:.1f}')}</td>"
            f"<td>{_num(r['mean_difference'], f'regions.{i}.mean_difference')}</td><td>{_num(r['peak_difference'], f'regions.{i}.peak_difference')}</td></tr>"
        )
    regions_table = "".join(rows) or "<tr><td colspan='7'>no abnormal region: measured and predicted agree within the tolerance</td></tr>"
    hot_rows = "".join(
        f"<tr><td>H{i + 1}</td><td>({_num(h['centroid'][0], f'hot_spots.{i}.centroid.0', '{:.1f}')}, {_num(h['centroid'][1], f'hot_spots.{i}.centroid.1', '{:.1f}')}, "
        f"{_num(h['centroid'][2], f'hot_spots.{i}.centroid.2', '{:.1f}')})</td><td>{_num(h.get('angle_deg'), f'hot_spots.{i}.angle_deg', '{:.1f}')}</td>"
        f"<td>{_num(h['area'], f'hot_spots.{i}.area', '{:.1f}')}</td><td>{_num(h['peak'], f'hot_spots.{i}.peak')}</td><td>{_num(h['mean'], f'hot_spots.{i}.mean')}</td></tr>"
        for i, h in enumerate(s["hot_spots"][:10])
    )
    unit = html.escape(s.get("units", {}).get("length", ""))
    render_rows = []
    cams = sorted({ci for _, ci in renders})
    for ci in cams:
        cells = "".join(f"<td>{_img(renders[(name, ci)])}</td>" for name in ("MeasuredTemperature", "PredictedTemperature", "TemperatureDifference") if (name, ci) in renders)
        render_rows.append(f"<tr>{cells}</tr>")
    sym = s.get("symmetry") or {}
    inputs = "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>" for k, v in s.get("inputs", {}).items())
    settings = "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(json.dumps(v))}</td></tr>" for k, v in s.get("settings", {}).items())
    versions = "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>" for k, v in s.get("versions", {}).items())
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>ThermoCarve report: {html.escape(str(s.get('inputs', {}).get('measured', '')))}</title>
<style>
body {{ font-family: sans-serif; margin: 1.5em; color: #222; max-width: 1500px; }}
table {{ border-collapse: collapse; margin: 0.5em 0 1.5em; }}
td, th {{ border: 1px solid #ccc; padding: 3px 8px; text-align: left; vertical-align: top; }}
img {{ max-width: 100%; }}
.hotter {{ color: #b30000; font-weight: bold; }} .colder {{ color: #0050b3; font-weight: bold; }}
.renders td {{ border: none; padding: 0; }}
</style></head><body>
<h1>ThermoCarve: measured versus predicted temperature</h1>
<p>Measured: {html.escape(str(s.get('inputs', {}).get('measured', '')))} &nbsp; FEA: {html.escape(str(s.get('inputs', {}).get('fea', '')))} &nbsp;
Lengths in the FEA file's frame and unit ({unit}); temperatures in °C.</p>
<h2>Findings</h2>
<p><span data-key="n_regions">{len(s['regions'])}</span> abnormal region(s) beyond ±{_num(s['tolerance'], 'tolerance', '{:.1f}')} °C
(after removing the median offset {_num(s['offset_removed'], 'offset_removed')} °C). Hotter than predicted means more deformation or friction than designed; colder, less.</p>
<table><tr><th>region</th><th>class</th><th>centroid ({unit})</th><th>angle (°)</th><th>area ({unit}²)</th><th>mean ΔT (°C)</th><th>peak ΔT (°C)</th></tr>{regions_table}</table>
<h2>Fields on the FEA surface</h2>
<p>Measured, predicted (same colour scale) and their difference, from the same cameras. Grey: no measurement there.</p>
<table class="renders">{''.join(render_rows)}</table>
<h2>Statistics</h2>
<table>
<tr><th>points with both fields</th><td>{_num(stats.get('valid_points'), 'statistics.valid_points', '{:d}')} ({_num(100 * stats.get('valid_fraction', 0.0), 'statistics.valid_fraction_percent', '{:.1f}')} %)</td></tr>
<tr><th>difference mean / median / std / RMS (°C)</th><td>{_num(stats.get('difference_mean'), 'statistics.difference_mean')} / {_num(stats.get('difference_median'), 'statistics.difference_median')} / {_num(stats.get('difference_std'), 'statistics.difference_std')} / {_num(stats.get('difference_rms'), 'statistics.difference_rms')}</td></tr>
<tr><th>correlation: Pearson / Spearman</th><td>{_num(stats.get('pearson'), 'statistics.pearson', '{:.4f}')} / {_num(stats.get('spearman'), 'statistics.spearman', '{:.4f}')}</td></tr>
<tr><th>registration residual RMS ({unit})</th><td>{_num(reg['rms'], 'registration.rms', '{:.3f}')} (start: {html.escape(reg.get('initial', ''))}; unit scale {_num(reg['unit_scale'], 'registration.unit_scale', '{:g}')})</td></tr>
<tr><th>largest symmetry deviation (°C)</th><td>{_num(sym.get('max_deviation'), 'symmetry.max_deviation')} at angle {_num(sym.get('angle_deg'), 'symmetry.angle_deg', '{:.1f}')}°</td></tr>
</table>
<table><tr><td>{_img(plots['scatter'])}</td><td>{_img(plots['histogram'])}</td></tr><tr><td colspan="2">{_img(plots['profiles'])}</td></tr></table>
<h2>Hot spots (extreme temperatures measured)</h2>
<table><tr><th>spot</th><th>centroid ({unit})</th><th>angle (°)</th><th>area ({unit}²)</th><th>peak (°C)</th><th>mean (°C)</th></tr>{hot_rows}</table>
<h2>Reproduce</h2>
<table>{inputs}</table><table>{settings}</table><table>{versions}</table>
<p>Registration (measured → FEA): <code data-key="registration.transform">{html.escape(json.dumps(np.round(np.asarray(reg['transform']), 6).tolist()))}</code></p>
</body></html>
"""
    (out_dir / "report.html").write_text(page, encoding="utf-8")
    return out_dir / "report.html"
