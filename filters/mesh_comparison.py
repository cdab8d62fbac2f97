"""FEA versus measurement on VTK datasets (the core on arrays is
:func:`~.comparison.compare_fields`): register, map onto the same grid, difference, diagnose.

:func:`compare_meshes` takes the fused (measured) mesh and the FEA result (any VTK
dataset with ``PredictedTemperature`` or ``EffectivePlasticStrain``) and returns the FEA
surface carrying ``MeasuredTemperature``, ``PredictedTemperature``,
``TemperatureDifference``, ``NormalizedDifference``, ``Valid``, ``RegionId`` and
``SymmetryDeviation``, the measured mesh in the FEA frame carrying the prediction, and
the summary.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from vtkmodules.util.numpy_support import vtk_to_numpy

from ..errors import ComparisonError
from ..vtkglue.arrays import add_array, get_array, outer_surface, polydata, polydata_arrays
from ..vtkglue.views import get_json
from .comparison import compare_fields, fuse_onto_reference, verdict
from .cooling import frames_ambient
from .strain_heat import material_from_options, predicted_temperature_of

__all__ = ["ComparisonResult", "compare_meshes", "fuse_onto_reference"]


@dataclass
class ComparisonResult:
    fea: object  # vtkPolyData, FEA frame
    measured: object  # vtkPolyData, measured mesh moved into the FEA frame
    summary: dict


def _placement(mesh):
    arr = mesh.GetFieldData().GetArray("PartPlacement")
    if arr is None:
        return None
    return vtk_to_numpy(arr).reshape(4, 4).astype(float)


def _cooling_options(cooling, measured, views, material, emissivity, ambient, surface, delay_s, fea_series=None):
    """The ``cooling`` dict of :func:`~.comparison.compare_fields`, or ``None``."""
    if cooling == "off":
        return None
    options = {"mode": cooling, "material": material, "emissivity": emissivity, "ambient": ambient,
               "thickness": get_array(surface.GetPointData(), "Thickness"), "delay_s": delay_s, "series": fea_series}
    if views:
        return options
    fused = get_json(measured.GetFieldData(), "Cooling", None)
    if fused and fused.get("model") == "newton":
        # the fused mesh is at its reference time: the FEA is run forward to it
        # (the time constant and the delay fitted to the field: the fusion's per-point
        # time constant is biased by the heat that flowed along the sheet)
        return {**options, "mode": "fit" if cooling == "auto" else cooling, "from_mesh": True}
    return None


def compare_meshes(
    measured,
    fea,
    *,
    material="DC04",
    ambient=None,
    tolerance=3.0,
    min_region_area=20.0,
    initial_transform=None,
    max_distance=None,
    remove_offset=True,
    hot_quantile=0.97,
    views=None,
    fusion_options=None,
    cooling="auto",
    emissivity=0.95,
    delay_s=None,
    fea_series=None,
):
    """Compare a fused measured mesh with an FEA result (VTK datasets around
    :func:`~.comparison.compare_fields`).

    Parameters
    ----------
    measured : vtkPolyData with ``Temperature`` (and ``Observed``), scan frame.
    fea : FEA vtkDataSet (its frame and length unit are the report's).
    material, ambient : used when the FEA has only ``EffectivePlasticStrain``
        (thermal from strain, eq. 5); ambient defaults to the measured mesh's field data
        ``Ambient`` or 22 °C.
    tolerance : °C beyond which a difference is abnormal (after removing the median
        offset when ``remove_offset``).
    initial_transform : 4x4 measured -> FEA start; default: the inverse of the scan's
        recorded part placement (field data ``PartPlacement``), else automatic.
    max_distance : a point farther than this (FEA units) from the other mesh has no
        counterpart; default 2.5 x the measured mesh's median edge length.
    views : optional list of :class:`~thermocarve.vtkglue.views.ViewData` (the scan's thermal
        views): the frames are then fused directly onto the registered FEA surface
        (``MeasuredTemperature``), which sidesteps the visual hull's blind spots
        (concavities); without them the fused mesh's temperatures are mapped across.
    cooling : with ``views``, the comparison in time (see :func:`~.comparison.compare_fields`):
        ``"auto"`` (default), ``"off"`` or a time constant in s; ``emissivity`` and
        ``delay_s`` (press opening to the first shot, fitted when ``None``) go with it.
    fea_series : a thermal FEA's own time steps, ``(times (S,), PredictedTemperature on
        the FEA's outer surface (S, P))``, time 0 the press opening: interpolated at each
        view's time instead of the heat solver (with ``views``, unless ``cooling="off"``).
    """
    if not (np.isfinite(tolerance) and tolerance > 0):
        msg = f"the tolerance must be a positive number of °C, got {tolerance}"
        raise ComparisonError(msg)
    if not (np.isfinite(min_region_area) and min_region_area >= 0):
        msg = f"the smallest region area must be a non-negative number, got {min_region_area}"
        raise ComparisonError(msg)
    m_pts, m_tris = polydata_arrays(measured)
    m_temp = get_array(measured.GetPointData(), "Temperature")
    if m_temp is None:
        msg = "the measured mesh has no Temperature point array (run the fusion first)"
        raise ComparisonError(msg)
    m_temp = m_temp.astype(float)
    observed = get_array(measured.GetPointData(), "Observed")
    observed = np.isfinite(m_temp) if observed is None else (observed.astype(bool) & np.isfinite(m_temp))
    if observed.sum() < 10:
        msg = f"only {int(observed.sum())} measured vertices carry a temperature: nothing to compare"
        raise ComparisonError(msg)
    surface = outer_surface(fea)
    f_pts, f_tris = polydata_arrays(surface)
    if len(f_tris) == 0:
        msg = "the FEA result has no surface cells"
        raise ComparisonError(msg)
    mat = material_from_options(material)
    ambient_source = "given"
    if ambient is None and views and any(v.modality == "thermal" for v in views):
        ambient, ambient_source = frames_ambient([v for v in views if v.modality == "thermal"]), "the frames' background"
    elif ambient is None:
        amb = measured.GetFieldData().GetArray("Ambient")
        ambient, ambient_source = (float(vtk_to_numpy(amb)[0]), "the scan") if amb is not None else (22.0, "default")
    predicted, thermal_source = predicted_temperature_of(surface, material=mat, ambient=ambient)
    placement = _placement(measured)
    initial = initial_transform if initial_transform is not None else (None if placement is None else np.linalg.inv(placement))
    lock = initial_transform is None and placement is not None
    res = compare_fields(m_pts, m_tris, m_temp, observed, f_pts, f_tris, predicted, tolerance=tolerance, min_region_area=min_region_area,
                         initial=initial, lock_axial=lock, max_distance=max_distance, remove_offset=remove_offset, hot_quantile=hot_quantile,
                         views=views, fusion_options=fusion_options,
                         cooling=_cooling_options(cooling, measured, views, mat, emissivity, ambient, surface, delay_s, fea_series))
    predicted = res["predicted"]
    T, reg = res["transform"], res["registration"]
    out = polydata(f_pts, f_tris)
    opd, pd = out.GetPointData(), surface.GetPointData()
    for i in range(pd.GetNumberOfArrays()):
        arr = pd.GetArray(i)
        if arr is not None and arr.GetName() != "PredictedTemperature":
            opd.AddArray(arr)
    add_array(opd, "PredictedTemperature", predicted)
    for name, values in res["fea"].items():
        add_array(opd, name, values)
    add_array(out.GetFieldData(), "RegistrationTransform", T.ravel())
    m_out = polydata(res["measured"]["points"], m_tris)
    mpd, src = m_out.GetPointData(), measured.GetPointData()
    for i in range(src.GetNumberOfArrays()):
        arr = src.GetArray(i)
        if arr is not None and arr.GetName() != "Normals":
            mpd.AddArray(arr)
    predicted_on_measured = res["measured"]["PredictedTemperature"]
    add_array(mpd, "PredictedTemperature", predicted_on_measured)
    add_array(mpd, "TemperatureDifference", m_temp - predicted_on_measured)
    add_array(m_out.GetFieldData(), "RegistrationTransform", T.ravel())
    summary = {
        "registration": {**reg.to_dict(), "initial": "given" if initial_transform is not None else ("scan placement" if placement is not None else "automatic"),
                         "axial_position": "from the placement" if lock and reg.round_part else "from ICP"},
        **res["summary"],
        "thermal": {"source": thermal_source, "material": mat.to_dict(), "ambient": ambient, "ambient_source": ambient_source},
    }
    summary = {k: summary[k] for k in ("registration", "statistics", "offset_removed", "tolerance", "min_region_area", "min_region_area_fea_units", "max_distance", "regions",
                                       "hot_spots", "symmetry", "thermal", "measured_on_fea", "cooling", "consistency")}
    summary["verdict"] = verdict(summary, f_pts, predicted, T)
    if reg.rms > 5 * res["edge"]:
        warnings.warn(f"registration residual {reg.rms:.3g} is large compared with the mesh's edge length {res['edge']:.3g}", UserWarning, stacklevel=2)
    return ComparisonResult(out, m_out, summary)
