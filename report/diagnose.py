"""``thermocarve diagnose``: a fused mesh (or a scan, reconstructed first) diagnosed
without an FEA — hot spots, the symmetry axis and mirror plane found from the shape,
each point against the part's own symmetric expectation — written as ``report.html``,
``summary.json`` and ``diagnosed.vtp``."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .._version import __version__
from ..errors import ComparisonError
from ..filters.diagnosis import diagnose_surface
from ..filters.pipeline import reconstruct, write_polydata
from ..jsonio import write_json
from ..outputs import check_outputs, folder_written_whole
from ..scan import load_scan
from ..vtkglue.arrays import add_array, get_array, polydata_arrays
from ..vtkglue.views import get_json
from .page import TEMPLATES, render_fields
from .run import read_measured_mesh, report_cameras

__all__ = ["run_diagnose"]

MIN_OBSERVED_FRACTION = 0.2


def run_diagnose(measured, out_dir, *, tolerance=3.0, min_region_area=50.0, level=8, cooling="auto", progress=None):
    """Diagnose ``measured`` (a fused ``.vtp`` or a scan folder) into ``out_dir`` (written
    aside and put in place whole). Returns the summary."""
    check_outputs(inputs={"the measured": measured}, folders={"the report folder": out_dir})
    if not (np.isfinite(tolerance) and tolerance > 0):
        msg = f"the tolerance must be a positive number of °C, got {tolerance}"
        raise ComparisonError(msg)
    with folder_written_whole(out_dir) as staging:
        return _diagnose_into(Path(measured), Path(staging), tolerance=tolerance, min_region_area=min_region_area, level=level, cooling=cooling,
                              progress=progress)


def _diagnose_into(measured, out, *, tolerance, min_region_area, level, cooling, progress):
    t0 = time.perf_counter()
    unit = "mm"
    if measured.is_dir() or measured.name == "scan.json":
        scan = load_scan(measured)
        unit = scan.units.get("length", "mm")
        mesh, _ = reconstruct(scan, level=level, cooling=cooling)
        write_polydata(mesh, out / "measured-fused.vtp")
    else:
        mesh = read_measured_mesh(measured)
    if progress:
        progress(1, 3)
    pts, tris = polydata_arrays(mesh)
    temps = get_array(mesh.GetPointData(), "Temperature")
    if temps is None:
        msg = "the measured mesh has no Temperature point array (run the fusion first)"
        raise ComparisonError(msg)
    observed = get_array(mesh.GetPointData(), "Observed")
    seen = np.isfinite(temps) if observed is None else (observed.astype(bool) & np.isfinite(temps))
    arrays, summary = diagnose_surface(pts, tris, np.where(seen, temps, np.nan), tolerance=tolerance, min_area=min_region_area)
    for name, values in arrays.items():
        add_array(mesh.GetPointData(), name, values)
    write_polydata(mesh, out / "diagnosed.vtp")
    if progress:
        progress(2, 3)
    reasons = []
    if seen.mean() < MIN_OBSERVED_FRACTION:
        reasons.append(f"only {100 * seen.mean():.1f} % of the surface was observed; at least {100 * MIN_OBSERVED_FRACTION:.0f} % is needed")
    summary["verdict"] = {"given": not reasons, "reasons": reasons}
    summary["observed_fraction"] = float(seen.mean())
    summary["cooling"] = get_json(mesh.GetFieldData(), "Cooling", None)
    summary["units"] = {"length": unit, "temperature": "degC"}
    summary["inputs"] = {"measured": str(measured)}
    summary["settings"] = {"tolerance": tolerance, "min_region_area": min_region_area, "level": level, "cooling": cooling}
    summary["versions"] = {"thermocarve": __version__}
    field = "AxialDeviation" if summary["axis"]["round_part"] else "MirrorDeviation"
    t = temps[seen]
    dev = arrays[field]
    dmax = float(np.nanmax(np.abs(dev))) if np.isfinite(dev).any() else 1.0
    ranges = {"Temperature": (float(t.min()), float(t.max())) if t.size else (0.0, 1.0), field: (-dmax, dmax)}
    titles = {"Temperature": "temperature (°C)", field: "against the symmetric expectation (°C)"}
    angle = summary["regions"][0]["angle_deg"] if summary["regions"] else 0.0
    cams = report_cameras(pts, summary["axis"]["direction"], np.array(summary["axis"]["point"]), angle)
    renders = render_fields(mesh, list(ranges), out / "figures", ranges=ranges, titles=titles, camera_positions=cams, regions=summary["regions"])
    summary["outputs"] = {"mesh": "diagnosed.vtp", "figures": sorted(str(p.relative_to(out)) for p in renders.values())}
    summary["timings"] = {"total": time.perf_counter() - t0}
    write_json(out / "summary.json", summary)
    rows = [[renders[(name, ci)] for name in ranges] for ci in range(len(cams))]
    page = TEMPLATES.get_template("diagnosis.html.j2").render(s=summary, render_rows=rows, field=field)
    (out / "report.html").write_text(page, encoding="utf-8")
    if progress:
        progress(3, 3)
    return summary
