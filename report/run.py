"""``thermocarve compare``: reconstruct when needed, register, difference, diagnose, and
write the report."""
from __future__ import annotations

import platform
import time
import warnings
from pathlib import Path

import cv2
import numpy as np
import scipy
import vtkmodules
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkCommonDataModel import vtkPolyData

from .._version import __version__
from ..errors import ComparisonError
from ..filters.comparison import apply_transform
from ..filters.coverage import plan_rings, rig_of_scan
from ..filters.mesh_comparison import compare_meshes
from ..filters.pipeline import reconstruct, write_polydata
from ..outputs import check_outputs, folder_written_whole
from ..readers.fea import read_fea, read_fea_result
from ..readers.vtk_files import read_vtk_dataset
from ..scan import load_scan
from ..vtkglue.arrays import get_array, outer_surface, polydata_arrays
from ..vtkglue.views import multiblock_views, scan_multiblock
from .page import render_fields, write_cooling_plot, write_plots, write_report

__all__ = ["run_compare", "report_cameras"]


def report_cameras(points, axis, axis_point, angle_deg=0.0):
    """Two cameras around the part: from the side, a little above, facing ``angle_deg``;
    and from above-inclined on the opposite side."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    ref = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = ref - axis * (ref @ axis)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    centre = points.mean(axis=0)
    size = np.linalg.norm(np.ptp(points, axis=0))
    a = np.deg2rad(angle_deg)
    side = np.cos(a) * e1 + np.sin(a) * e2
    return [
        (tuple(centre + 2.0 * size * (side + 0.35 * axis)), tuple(centre), tuple(axis)),
        (tuple(centre + 2.0 * size * (-side + 1.2 * axis)), tuple(centre), tuple(axis)),
    ]


def _fea_unit(scan_unit, scale):
    """The FEA's length unit (the report's) from the scan's and the detected unit scale."""
    if scale == 1.0:
        return scan_unit
    to_mm = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
    if scan_unit in to_mm:
        for name, mm in to_mm.items():
            if abs(to_mm[scan_unit] / scale - mm) < 1e-9 * mm:
                return name
    return f"FEA units (1 {scan_unit} = {scale:g})"


def read_measured_mesh(path):
    """A fused mesh (``.vtp``, the output of ``thermocarve reconstruct``) as vtkPolyData."""
    mesh = read_vtk_dataset(path)
    if not isinstance(mesh, vtkPolyData):
        msg = f"{path}: the measured mesh must be a .vtp surface (the output of 'thermocarve reconstruct')"
        raise ComparisonError(msg)
    return mesh


def thermal_series(fea_path, read):
    """A thermal FEA's own time steps: ``(times, PredictedTemperature on the outer surface
    (S, P))`` when the file has two or more steps of temperatures, else ``None``. ``read``
    is the file's :class:`~thermocarve.readers.fea.FeaResult` already read (its step is
    not read again)."""
    times = read.metadata.get("time_steps") or []
    if len(times) < 2 or get_array(read.data.GetPointData(), "PredictedTemperature") is None:
        return None
    values = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the reader's notes were given once, for the first read
        for k in range(len(times)):
            data = read.data if k == read.metadata.get("step") else read_fea(fea_path, step=k)
            values.append(get_array(outer_surface(data).GetPointData(), "PredictedTemperature"))
    return np.asarray(times, dtype=float), np.vstack(values)


def reference_readings(fea, readings):
    """Contact or spot thermometer readings ``[(x, y, z, °C), ...]`` (the FEA's frame and
    unit) against the fused ``MeasuredTemperature`` at the nearest observed FEA point."""
    if not readings:
        return []
    pts = vtk_to_numpy(fea.GetPoints().GetData()).astype(float)
    meas = vtk_to_numpy(fea.GetPointData().GetArray("MeasuredTemperature")).astype(float)
    ok = np.isfinite(meas)
    out = []
    for x, y, z, t in readings:
        p = np.array([x, y, z], dtype=float)
        if not ok.any():
            out.append({"at": p.tolist(), "reading": float(t), "fused": None, "difference": None, "distance": None})
            continue
        d = np.linalg.norm(pts[ok] - p, axis=1)
        k = int(np.argmin(d))
        fused = float(meas[ok][k])
        out.append({"at": p.tolist(), "reading": float(t), "fused": fused, "difference": fused - float(t), "distance": float(d[k])})
    return out


def run_compare(measured, fea_path, out_dir, **options):
    """Compare ``measured`` (a fused ``.vtp`` or a scan folder) with an FEA file and write
    ``report.html`` and ``summary.json`` into ``out_dir``. Returns the summary.

    The report folder is written aside and put in place whole when it is complete (an
    interrupted run leaves the previous report as it was); it may not be, or hold, an
    input. Options: ``material``, ``tolerance``, ``min_region_area``, ``level``,
    ``initial_transform``, ``progress``, ``references`` (thermometer readings
    ``[(x, y, z, °C)]`` in the FEA's frame, compared with the fused field), ``cooling`` (``"auto"``, ``"off"`` or a time
    constant in s) and ``delay_s`` (press opening to the first shot; fitted when ``None``).
    """
    check_outputs(inputs={"the measured": measured, "the FEA": fea_path}, folders={"the report folder": out_dir})
    with folder_written_whole(out_dir) as staging:
        summary = _compare_into(measured, fea_path, staging, **options)
    return summary


def _coverage_hint(scan, result):
    """The share of the FEA surface the scan's rig sees (as compared) and what one more
    ring would add (a few elevations tried; ``thermocarve plan`` tries them all)."""
    rig = rig_of_scan(scan)
    if rig is None:
        return None
    f_pts, f_tris = polydata_arrays(result.fea)
    world = apply_transform(f_pts, np.linalg.inv(np.asarray(result.summary["registration"]["transform"], float)))
    plan = plan_rings(world, f_tris, rig, target=1.0, elevations=(30, 60), max_rings=1)
    step = plan["steps"][0] if plan["steps"] else None
    return {"seen": plan["base"], "with_one_more_ring": None if step is None else {"elevation_deg": step["elevation_deg"], "share": step["share"],
                                                                                    "views": step["views"]}}


def _compare_into(measured, fea_path, out, *, material="DC04", tolerance=3.0, min_region_area=20.0, level=8, initial_transform=None, progress=None,
                  cooling="auto", delay_s=None, references=None):
    t0 = time.perf_counter()
    measured = Path(measured)
    views = None
    timings = {}
    length_unit = "mm"
    emissivity = 0.95
    fusion_options = None
    if measured.is_dir() or measured.name == "scan.json":
        scan = load_scan(measured)
        emissivity = float(scan.environment.get("emissivity", emissivity))
        if scan.environment.get("surface", "none") != "none":
            fusion_options = {"surface": scan.environment["surface"], "reflected": float(scan.environment["reflected"])}
        length_unit = scan.units.get("length", "mm")
        t = time.perf_counter()
        multiblock = scan_multiblock(scan)  # the frames decoded once, for the reconstruction and the fusion onto the FEA
        t_read = time.perf_counter() - t
        mesh, rsummary = reconstruct(scan, level=level, multiblock=multiblock)
        stages = dict(rsummary["timings"], read=t_read)
        stages["total"] += t_read
        write_polydata(mesh, out / "measured-fused.vtp")
        views = multiblock_views(multiblock)
        timings["reconstruct"] = stages["total"]
        timings["reconstruct_stages"] = stages
    else:
        mesh = read_measured_mesh(measured)
    if progress:
        progress(1, 4)
    read = read_fea_result(fea_path)
    fea = read.data
    series = thermal_series(fea_path, read) if views and cooling != "off" else None
    t = time.perf_counter()
    result = compare_meshes(mesh, fea, material=material, tolerance=tolerance, min_region_area=min_region_area, initial_transform=initial_transform, views=views,
                            cooling=cooling, emissivity=emissivity, delay_s=delay_s, fusion_options=fusion_options, fea_series=series)
    timings["compare"] = time.perf_counter() - t
    if progress:
        progress(2, 4)
    s = result.summary
    s["references"] = reference_readings(result.fea, references or [])
    if views:
        t = time.perf_counter()
        s["coverage"] = _coverage_hint(scan, result)
        timings["coverage"] = time.perf_counter() - t
    write_polydata(result.fea, out / "fea-compared.vtp")
    write_polydata(result.measured, out / "measured-in-fea-frame.vtp")
    pd = result.fea.GetPointData()

    meas = vtk_to_numpy(pd.GetArray("MeasuredTemperature"))
    pred = vtk_to_numpy(pd.GetArray("PredictedTemperature"))
    diff = vtk_to_numpy(pd.GetArray("TemperatureDifference"))
    both = np.concatenate([meas[np.isfinite(meas)], pred[np.isfinite(pred)]])
    lo, hi = (float(both.min()), float(both.max())) if both.size else (0.0, 1.0)
    dmax = float(np.nanmax(np.abs(diff))) if np.isfinite(diff).any() else 1.0
    ranges = {"MeasuredTemperature": (lo, hi), "PredictedTemperature": (lo, hi), "TemperatureDifference": (-dmax, dmax)}
    titles = {"MeasuredTemperature": "measured (°C)", "PredictedTemperature": "predicted (°C)", "TemperatureDifference": "measured - predicted (°C)"}
    reg = s["registration"]
    pts = vtk_to_numpy(result.fea.GetPoints().GetData())
    angle = s["regions"][0]["angle_deg"] if s["regions"] and "angle_deg" in s["regions"][0] else 0.0
    cams = report_cameras(pts, reg["axis"], reg["axis_point"], angle)
    figures = out / "figures"
    t = time.perf_counter()
    renders = render_fields(result.fea, list(ranges), figures, ranges=ranges, titles=titles, camera_positions=cams, regions=s["regions"])
    plots = write_plots(result.fea, figures, axis=np.array(reg["axis"]), axis_point=np.array(reg["axis_point"]))
    cooling_plot = write_cooling_plot(s.get("cooling"), figures)
    if cooling_plot is not None:
        plots["cooling"] = cooling_plot
    timings["report"] = time.perf_counter() - t
    if progress:
        progress(3, 4)

    s["units"] = {"length": _fea_unit(length_unit, s["registration"]["unit_scale"]), "temperature": "degC"}
    s["inputs"] = {"measured": str(measured), "fea": str(fea_path)}
    s["settings"] = {"material": material, "tolerance": tolerance, "min_region_area": min_region_area, "level": level, "cooling": cooling, "delay_s": delay_s,
                     "initial_transform": None if initial_transform is None else np.asarray(initial_transform).tolist()}
    s["versions"] = {"thermocarve": __version__, "vtk": vtkmodules.__version__ if hasattr(vtkmodules, "__version__") else "", "numpy": np.__version__,
                     "scipy": scipy.__version__, "opencv": cv2.__version__, "python": platform.python_version()}
    s["outputs"] = {"fea": "fea-compared.vtp", "measured": "measured-in-fea-frame.vtp",
                    "figures": sorted(str(p.relative_to(out)) for p in list(renders.values()) + list(plots.values()))}
    timings["total"] = time.perf_counter() - t0
    s["timings"] = timings
    write_report(out, s, renders, plots)
    if progress:
        progress(4, 4)
    return s
