"""ThermoCarve for notebooks and scripts: the main job's steps returning pyvista datasets
that wrap (never copy) the VTK outputs, and :func:`plot` with the report's colour maps.

    import thermocarve.notebook as tc
    mesh, summary = tc.reconstruct("scan")
    fea, measured, summary = tc.compare("scan", "scan/fea_nominal.vtu")
    tc.plot(fea, "TemperatureDifference", screenshot="difference.png")
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .filters.diagnosis import diagnose_surface
from .filters.mesh_comparison import compare_meshes
from .filters.pipeline import reconstruct as run
from .readers.fea import read_fea
from .readers.vtk_files import read_vtk_dataset
from .scan import load_scan
from .vtkglue.arrays import add_array, get_array, import_pyvista, polydata_arrays
from .vtkglue.views import multiblock_views, scan_multiblock

__all__ = ["reconstruct", "compare", "diagnose", "plot", "wrap"]

DIVERGING = ("TemperatureDifference", "NormalizedDifference", "SymmetryDeviation", "AxialDeviation", "MirrorDeviation")


def wrap(vtk_dataset):
    """A pyvista view of a VTK dataset: the same object's memory, no copy."""
    return import_pyvista().wrap(vtk_dataset)


def reconstruct(scan, **options):
    """:func:`thermocarve.filters.pipeline.reconstruct` as ``(pyvista.PolyData, summary)``."""
    mesh, summary = run(scan, **options)
    return wrap(mesh), summary


def compare(measured, fea, *, views=None, **options):
    """Compare a fused mesh (a pyvista/VTK mesh or a ``.vtp``) or a scan folder (reconstructed
    first, its frames fused onto the FEA, the cooling followed in time) with an FEA (a
    dataset or a file): ``(FEA surface, measured mesh in the FEA frame, summary)``, the
    first two pyvista datasets. Options as :func:`~thermocarve.filters.mesh_comparison.compare_meshes`."""
    if isinstance(measured, (str, Path)):
        path = Path(measured)
        if path.is_dir() or path.name == "scan.json":
            scan = load_scan(path)
            mb = scan_multiblock(scan)
            measured, _ = run(scan, multiblock=mb)
            views = multiblock_views(mb) if views is None else views
            options.setdefault("emissivity", float(scan.environment.get("emissivity", 0.95)))
        else:
            measured = read_vtk_dataset(path)
    if isinstance(fea, (str, Path)):
        fea = read_fea(fea)
    result = compare_meshes(measured, fea, views=views, **options)
    return wrap(result.fea), wrap(result.measured), result.summary


def diagnose(measured, **options):
    """The diagnosis without an FEA (:func:`~thermocarve.filters.diagnosis.diagnose_surface`)
    of a fused mesh or a scan folder: ``(pyvista.PolyData with the deviations, summary)``."""

    if isinstance(measured, (str, Path)):
        path = Path(measured)
        measured = reconstruct(path)[0] if path.is_dir() or path.name == "scan.json" else read_vtk_dataset(path)
    mesh = wrap(measured)
    pts, tris = polydata_arrays(mesh)
    temps = get_array(mesh.GetPointData(), "Temperature")
    observed = get_array(mesh.GetPointData(), "Observed")
    seen = np.isfinite(temps) if observed is None else observed.astype(bool) & np.isfinite(temps)
    arrays, summary = diagnose_surface(pts, tris, np.where(seen, temps, np.nan), **options)
    for name, values in arrays.items():
        add_array(mesh.GetPointData(), name, values)
    return mesh, summary


def plot(dataset, array="Temperature", *, screenshot=None, off_screen=None, window_size=(800, 600), up=None, **kwargs):
    """Show (or with ``screenshot``, save) a dataset coloured by ``array`` with the
    report's colour maps: inferno for temperatures, coolwarm symmetric about 0 for
    differences; points without a value in grey; seen from the side with ``up`` (default:
    the part's own z, through the scan's recorded placement). Returns the plotter's screenshot array
    when ``screenshot`` is given, else the plotter."""
    pv = import_pyvista()
    mesh = wrap(dataset) if not isinstance(dataset, pv.DataSet) else dataset
    values = np.asarray(mesh.point_data[array], dtype=float)
    finite = values[np.isfinite(values)]
    if array in DIVERGING:
        m = float(np.abs(finite).max()) if finite.size else 1.0
        clim, cmap = (-m, m), "coolwarm"
    else:
        clim, cmap = ((float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)), "inferno"
    off = bool(screenshot) if off_screen is None else off_screen
    plotter = pv.Plotter(off_screen=off, window_size=list(window_size))
    plotter.add_mesh(mesh, scalars=array, cmap=cmap, clim=clim, nan_color="lightgrey", scalar_bar_args={"title": array}, **kwargs)
    plotter.set_background("white")
    # looking from the side and a little above the part: its own z up, turned into the
    # scan's frame by the recorded placement when the mesh is in the scan's frame
    placement = mesh.GetFieldData().GetArray("PartPlacement")
    up = np.asarray(up if up is not None else (np.array([placement.GetValue(k) for k in range(16)]).reshape(4, 4)[:3, 2] if placement is not None
                                               else (0.0, 0.0, 1.0)), dtype=float)
    side = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
    plotter.view_vector(tuple(side + 0.3 * np.cross(up, side) + 0.5 * up), viewup=tuple(up))
    if screenshot:
        image = plotter.screenshot(str(screenshot))
        plotter.close()
        return image
    return plotter
