"""FEA versus measurement: register, map onto the same grid, difference, diagnose.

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

from ..vtk_utils import add_array, get_array, polydata, polydata_arrays
from .comparison import apply_transform, difference_fields, field_statistics, map_field
from .diagnosis import abnormal_regions, hot_spots, symmetry_deviation
from .registration import register_meshes
from .thermal import material_from_options, predicted_temperature

__all__ = ["ComparisonResult", "fea_surface", "compare_meshes", "fuse_onto_reference"]


def fuse_onto_reference(points, triangles, transform, views, *, min_cosine=0.25, border_margin=2.0, silhouette_margin=1.5, depth_tolerance=None):
    """Fuse thermal views onto a reference surface (FEA or CAD) given in its own frame;
    ``transform`` maps scan (world) coordinates into that frame. The surface is treated
    as a two-sided shell. Returns ``(Temperature (N,), all fusion arrays)``."""
    from .fusion import FusionView, fuse_temperatures

    inv = np.linalg.inv(transform)
    world = apply_transform(points, inv)
    normals = _vertex_normals(world, triangles)
    thermal = [v for v in views if v.modality == "thermal"]
    if not thermal:
        msg = "fusion onto the reference needs thermal views"
        raise ValueError(msg)
    fviews = [FusionView(v.frame, v.camera, v.time, v.mask) for v in thermal]
    out = fuse_temperatures(world, triangles, normals, fviews, min_cosine=min_cosine, border_margin=border_margin,
                            silhouette_margin=silhouette_margin, depth_tolerance=depth_tolerance, two_sided=True)
    return out["Temperature"], out


def _vertex_normals(points, triangles):
    a, b, c = (points[triangles[:, k]] for k in range(3))
    fn = np.cross(b - a, c - a)
    n = np.zeros_like(points)
    for k in range(3):
        np.add.at(n, triangles[:, k], fn)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(norm > 0, norm, 1.0)


@dataclass
class ComparisonResult:
    fea: object  # vtkPolyData, FEA frame
    measured: object  # vtkPolyData, measured mesh moved into the FEA frame
    summary: dict


def fea_surface(dataset):
    """The outer surface of an FEA dataset as a triangle vtkPolyData (point data kept)."""
    from vtkmodules.vtkFiltersCore import vtkTriangleFilter
    from vtkmodules.vtkFiltersGeometry import vtkDataSetSurfaceFilter

    surf = vtkDataSetSurfaceFilter()
    surf.SetInputData(dataset)
    tri = vtkTriangleFilter()
    tri.SetInputConnection(surf.GetOutputPort())
    tri.PassLinesOff()
    tri.PassVertsOff()
    tri.Update()
    out = tri.GetOutput()
    result = type(out)()
    result.ShallowCopy(out)
    return result


def _placement(mesh):
    arr = mesh.GetFieldData().GetArray("PartPlacement")
    if arr is None:
        return None
    return vtk_to_numpy(arr).reshape(4, 4).astype(float)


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
):
    """Compare a fused measured mesh with an FEA result.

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
    views : optional list of :class:`~thermocarve.views.ViewData` (the scan's thermal
        views): the frames are then fused directly onto the registered FEA surface
        (``MeasuredTemperature``), which sidesteps the visual hull's blind spots
        (concavities); without them the fused mesh's temperatures are mapped across.
    """
    m_pts, m_tris = polydata_arrays(measured)
    m_temp = get_array(measured.GetPointData(), "Temperature")
    if m_temp is None:
        msg = "the measured mesh has no Temperature point array (run the fusion first)"
        raise ValueError(msg)
    m_temp = m_temp.astype(float)
    observed = get_array(measured.GetPointData(), "Observed")
    observed = np.isfinite(m_temp) if observed is None else (observed.astype(bool) & np.isfinite(m_temp))
    if observed.sum() < 10:
        msg = f"only {int(observed.sum())} measured vertices carry a temperature: nothing to compare"
        raise ValueError(msg)
    surface = fea_surface(fea)
    f_pts, f_tris = polydata_arrays(surface)
    if len(f_tris) == 0:
        msg = "the FEA result has no surface cells"
        raise ValueError(msg)
    pd = surface.GetPointData()
    predicted = get_array(pd, "PredictedTemperature")
    thermal_source = "file"
    mat = material_from_options(material)
    if ambient is None:
        amb = measured.GetFieldData().GetArray("Ambient")
        ambient = float(vtk_to_numpy(amb)[0]) if amb is not None else 22.0
    if predicted is None:
        strain = get_array(pd, "EffectivePlasticStrain")
        if strain is None:
            msg = "the FEA result has neither PredictedTemperature nor EffectivePlasticStrain"
            raise ValueError(msg)
        predicted = predicted_temperature(np.clip(strain, 0.0, None), material=mat, ambient=ambient)
        thermal_source = "eq5"
    predicted = predicted.astype(float)

    initial = initial_transform
    placement = _placement(measured)
    if initial is None and placement is not None:
        initial = np.linalg.inv(placement)
    lock = initial_transform is None and placement is not None
    reg = register_meshes(m_pts[observed], f_pts, f_tris, initial=initial, lock_axial=lock)
    T = reg.transform
    m_fea = apply_transform(m_pts, T)
    edge = np.median(np.linalg.norm(m_fea[m_tris[:, 0]] - m_fea[m_tris[:, 1]], axis=1))
    if max_distance is None:
        max_distance = max(2.5 * edge, 1e-9)
    masked = np.where(observed, m_temp, np.nan)
    mapped, dist = map_field(f_pts, m_fea, m_tris, masked, max_distance=max_distance)
    method = "mapped from the fused mesh"
    if views:
        measured_on_fea, reference_fusion = fuse_onto_reference(f_pts, f_tris, T, views, **(fusion_options or {}))
        method = "fused onto the registered FEA surface"
    else:
        measured_on_fea, reference_fusion = mapped, None
    predicted_on_measured, _ = map_field(m_fea, f_pts, f_tris, predicted, max_distance=max_distance)
    diff, norm, valid = difference_fields(measured_on_fea, predicted)
    stats = field_statistics(measured_on_fea, predicted)
    regions, region_id, offset = abnormal_regions(
        f_pts, f_tris, diff, tolerance=tolerance, min_area=min_region_area, remove_offset=remove_offset, axis_point=reg.axis_point, axis=reg.axis
    )
    spots = hot_spots(f_pts, f_tris, measured_on_fea, quantile=hot_quantile, min_area=min_region_area, axis_point=reg.axis_point, axis=reg.axis)
    sym = symmetry_deviation(f_pts, measured_on_fea, mode="axial", axis_point=reg.axis_point, axis=reg.axis, bin_size=max(2.0 * edge, 1e-9)) if reg.round_part else np.full(len(f_pts), np.nan)
    symmetry = {}
    if np.isfinite(sym).any():
        k = int(np.nanargmax(sym))
        from .diagnosis import part_angle

        symmetry = {"max_deviation": float(sym[k]), "at": f_pts[k].tolist(), "angle_deg": float(part_angle(f_pts[k][None], reg.axis_point, reg.axis)[0]),
                    "rms_deviation": float(np.sqrt(np.nanmean(sym**2)))}
    out = polydata(f_pts, f_tris)
    opd = out.GetPointData()
    for i in range(pd.GetNumberOfArrays()):
        arr = pd.GetArray(i)
        if arr is not None and arr.GetName() not in ("PredictedTemperature",):
            opd.AddArray(arr)
    add_array(opd, "PredictedTemperature", predicted)
    add_array(opd, "MeasuredTemperature", measured_on_fea)
    add_array(opd, "TemperatureDifference", diff)
    add_array(opd, "NormalizedDifference", norm)
    add_array(opd, "Valid", valid)
    add_array(opd, "RegionId", region_id)
    add_array(opd, "SymmetryDeviation", sym)
    add_array(opd, "DistanceToMeasured", dist)
    add_array(opd, "MappedTemperature", mapped)
    if reference_fusion is not None:
        for name in ("ViewCount", "WeightSum", "MeanTime", "TemperatureStd"):
            add_array(opd, name, reference_fusion[name])
    add_array(out.GetFieldData(), "RegistrationTransform", T.ravel())
    m_out = polydata(m_fea, m_tris)
    mpd = m_out.GetPointData()
    src = measured.GetPointData()
    for i in range(src.GetNumberOfArrays()):
        arr = src.GetArray(i)
        if arr is not None and arr.GetName() != "Normals":
            mpd.AddArray(arr)
    add_array(mpd, "PredictedTemperature", predicted_on_measured)
    add_array(mpd, "TemperatureDifference", m_temp - predicted_on_measured)
    add_array(m_out.GetFieldData(), "RegistrationTransform", T.ravel())
    summary = {
        "registration": {**reg.to_dict(), "initial": "given" if initial_transform is not None else ("scan placement" if placement is not None else "automatic"),
                         "axial_position": "from the placement" if lock and reg.round_part else "from ICP"},
        "statistics": stats,
        "offset_removed": offset,
        "tolerance": tolerance,
        "min_region_area": min_region_area,
        "max_distance": float(max_distance),
        "regions": regions,
        "hot_spots": spots,
        "symmetry": symmetry,
        "thermal": {"source": thermal_source, "material": mat.to_dict(), "ambient": ambient},
        "measured_on_fea": method,
    }
    if reg.rms > 5 * edge:
        warnings.warn(f"registration residual {reg.rms:.3g} is large compared with the mesh's edge length {edge:.3g}", UserWarning, stacklevel=2)
    return ComparisonResult(out, m_out, summary)
