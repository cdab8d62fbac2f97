"""The comparison stages as VTK algorithms: thermal from strain, registration, the
same-grid difference, fusion onto a reference mesh, and diagnosis. Options as the core
functions; results in point arrays and field data (``ComparisonSummary`` holds the
summary as JSON text)."""
from __future__ import annotations

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
from vtkmodules.vtkCommonDataModel import vtkDataObject
from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline
from vtkmodules.vtkFiltersCore import vtkCellDataToPointData

from ..errors import ComparisonError
from ..heat import ShellHeat, film_coefficient
from ..vtkglue.algorithm import ThermoCarveAlgorithm, input_data, publish_time_steps
from ..vtkglue.arrays import add_array, get_array, make_points, polydata_arrays
from ..vtkglue.views import get_field, multiblock_views, set_json
from .comparison import apply_transform
from .coverage import COVERAGE_MIN_COSINE, coverage
from .diagnosis import abnormal_regions, diagnose_surface, hot_spots, symmetry_deviation
from .frame_comparison import compare_frame
from .mesh_comparison import _placement, compare_meshes, fuse_onto_reference, outer_surface
from .registration import register_meshes
from .strain_heat import material_from_options, predicted_temperature, predicted_temperature_of

__all__ = ["ThermalFromStrainFilter", "RegistrationFilter", "DifferenceFilter", "ReferenceFusionFilter", "DiagnosisFilter", "FrameComparisonFilter",
           "CoolingFEAFilter", "SymmetryDiagnosisFilter"]


def _transform_field(data):
    arr = data.GetFieldData().GetArray("RegistrationTransform")
    return None if arr is None else vtk_to_numpy(arr).reshape(4, 4).astype(float)


class ThermalFromStrainFilter(ThermoCarveAlgorithm):
    """Adds ``PredictedTemperature`` = ambient + eq. (5) of the selected strain array
    (default ``EffectivePlasticStrain``, point or cell data)."""

    def __init__(self):
        super().__init__(inputType="vtkDataSet", outputType="vtkDataSet")
        self.material = "DC04"
        self.ambient = 22.0
        self.strain_array = "EffectivePlasticStrain"
        self.constants = {}

    def SetMaterial(self, value):
        self._set("material", str(value))

    def SetAmbient(self, value):
        self._set("ambient", float(value))

    def SetStrainArray(self, value):
        self._set("strain_array", str(value))

    def SetConstant(self, key, value):
        if key not in ("rho", "c", "K", "n", "eta"):
            msg = f"unknown material constant {key!r} (rho, c, K, n, eta)"
            raise ComparisonError(msg)
        value = None if value is None or value <= 0 and key != "n" else float(value)
        if self.constants.get(key) != value:
            self.constants[key] = value
            self.Modified()

    def RequestDataObject(self, request, inInfo, outInfo):
        inp = inInfo[0].GetInformationObject(0).Get(vtkDataObject.DATA_OBJECT())
        out = outInfo.GetInformationObject(0).Get(vtkDataObject.DATA_OBJECT())
        if inp is not None and (out is None or not out.IsA(inp.GetClassName())):
            outInfo.GetInformationObject(0).Set(vtkDataObject.DATA_OBJECT(), inp.NewInstance())
        return 1

    def execute(self, inInfo, output):
        data = input_data(inInfo)
        output.ShallowCopy(data)
        arr = data.GetPointData().GetArray(self.strain_array)
        if arr is None and data.GetCellData().GetArray(self.strain_array) is not None:
            c2p = vtkCellDataToPointData()
            c2p.SetInputData(data)
            c2p.Update()
            arr = c2p.GetOutput().GetPointData().GetArray(self.strain_array)
        if arr is None:
            msg = f"the input has no array {self.strain_array!r} (point or cell data)"
            raise ComparisonError(msg)
        material = material_from_options(self.material, **{k: v for k, v in self.constants.items() if v is not None})
        strain = vtk_to_numpy(arr).astype(np.float64)
        temp = predicted_temperature(np.clip(strain, 0.0, None), material=material, ambient=self.ambient)
        out = numpy_to_vtk(np.ascontiguousarray(temp), deep=True)
        out.SetName("PredictedTemperature")
        output.GetPointData().AddArray(out)
        set_json(output.GetFieldData(), "ThermalMaterial", material.to_dict())


class RegistrationFilter(ThermoCarveAlgorithm):
    """Measured mesh (port 0) onto the FEA mesh (port 1, ``Reference``): the measured mesh
    moved into the FEA frame, with ``RegistrationTransform`` (16) and ``RegistrationRMS``."""

    def __init__(self):
        super().__init__(nInputPorts=2, inputType="vtkDataSet", outputType="vtkPolyData")
        self.use_placement = True

    def SetUsePlacement(self, value):
        self._set("use_placement", bool(value))

    def execute(self, inInfo, output):
        measured = outer_surface(input_data(inInfo, 0))
        fea = outer_surface(input_data(inInfo, 1))
        m_pts, _ = polydata_arrays(measured)
        f_pts, f_tris = polydata_arrays(fea)
        obs = measured.GetPointData().GetArray("Observed")
        keep = np.ones(len(m_pts), bool) if obs is None else vtk_to_numpy(obs).astype(bool)
        placement = _placement(measured) if self.use_placement else None
        initial = None if placement is None else np.linalg.inv(placement)
        reg = register_meshes(m_pts[keep], f_pts, f_tris, initial=initial, lock_axial=initial is not None)
        output.ShallowCopy(measured)

        output.SetPoints(make_points(apply_transform(m_pts, reg.transform)))
        add_array(output.GetFieldData(), "RegistrationTransform", reg.transform.ravel())
        add_array(output.GetFieldData(), "RegistrationRMS", [reg.rms])
        set_json(output.GetFieldData(), "Registration", reg.to_dict())


class DifferenceFilter(ThermoCarveAlgorithm):
    """Fused measured mesh (port 0) and FEA (port 1, ``Reference``) -> the FEA surface with
    ``MeasuredTemperature``, ``PredictedTemperature``, ``TemperatureDifference``,
    ``NormalizedDifference``, ``Valid``, ``RegionId``, ``SymmetryDeviation``; the summary in
    ``ComparisonSummary``. Registration, mapping and diagnosis as ``thermocarve compare``."""

    def __init__(self):
        super().__init__(nInputPorts=2, inputType="vtkDataSet", outputType="vtkPolyData")
        self.material = "DC04"
        self.tolerance = 3.0
        self.min_region_area = 20.0

    def SetMaterial(self, value):
        self._set("material", str(value))

    def SetTolerance(self, value):
        self._set("tolerance", float(value))

    def SetMinRegionArea(self, value):
        self._set("min_region_area", float(value))

    def execute(self, inInfo, output):
        measured = outer_surface(input_data(inInfo, 0))
        fea = input_data(inInfo, 1)
        result = compare_meshes(measured, fea, material=self.material, tolerance=self.tolerance, min_region_area=self.min_region_area)
        output.ShallowCopy(result.fea)
        set_json(output.GetFieldData(), "ComparisonSummary", result.summary)


class _SurfaceAndViews(ThermoCarveAlgorithm):
    """A part's surface (port 0, any dataset) and a scan's views (port 1), with the
    smallest cosine of a view that counts (0.25, as the fusion onto the FEA surface)."""

    def __init__(self):
        super().__init__(nInputPorts=2, inputType="vtkDataObject", outputType="vtkPolyData")
        self.min_cosine = COVERAGE_MIN_COSINE

    def SetMinCosine(self, value):
        self._set("min_cosine", float(value))

    def FillInputPortInformation(self, port, info):
        info.Set(self.INPUT_REQUIRED_DATA_TYPE(), "vtkDataSet" if port == 0 else "vtkMultiBlockDataSet")
        return 1


class ReferenceFusionFilter(_SurfaceAndViews):
    """Reference surface (port 0: FEA or CAD) + views (port 1) -> the reference with the
    fused ``Temperature`` arrays, treated as a two-sided shell. A ``RegistrationTransform``
    in the reference's field data (scan -> reference frame) is applied; otherwise the
    reference must already be in the scan's frame."""

    def execute(self, inInfo, output):
        reference = input_data(inInfo, 0)
        T = _transform_field(reference)
        surface = outer_surface(reference)
        pts, tris = polydata_arrays(surface)
        views = multiblock_views(input_data(inInfo, 1))
        temperature, arrays = fuse_onto_reference(pts, tris, np.eye(4) if T is None else T, views, min_cosine=self.min_cosine)
        output.ShallowCopy(surface)
        for name, values in arrays.items():
            add_array(output.GetPointData(), name, values)
        output.GetPointData().SetActiveScalars("Temperature")


class CoverageFilter(_SurfaceAndViews):
    """Part surface (port 0: FEA or CAD, in its own frame) + a scan's views (port 1, for
    their cameras) -> the surface with ``ViewCount`` (views that see each point, as the
    comparison counts it), ``BestCosine`` and ``Footprint`` (:func:`~.coverage.coverage`).
    The part is placed by the scan's ``PartPlacement``, else by a ``RegistrationTransform``
    in its field data (scan -> part), else taken as already in the scan's frame; the
    field data ``CoveredFraction`` holds the share seen."""

    def execute(self, inInfo, output):
        reference = input_data(inInfo, 0)
        views_mb = input_data(inInfo, 1)
        surface = outer_surface(reference)
        pts, tris = polydata_arrays(surface)
        placement = get_field(views_mb.GetFieldData(), "PartPlacement") if views_mb is not None else None
        T = _transform_field(reference)
        if placement is not None:
            world = apply_transform(pts, placement.reshape(4, 4))
        elif T is not None:
            world = apply_transform(pts, np.linalg.inv(T))
        else:
            world = pts
        cameras = [v.camera for v in multiblock_views(views_mb)]
        arrays = coverage(world, tris, cameras, min_cosine=self.min_cosine)
        output.ShallowCopy(surface)
        for name, values in arrays.items():
            add_array(output.GetPointData(), name, values)
        add_array(output.GetFieldData(), "CoveredFraction", [float(np.mean(arrays["ViewCount"] > 0))])
        output.GetPointData().SetActiveScalars("ViewCount")


class DiagnosisFilter(ThermoCarveAlgorithm):
    """Abnormal regions (``RegionId``) of the selected difference array (default
    ``TemperatureDifference``), hot spots of ``MeasuredTemperature`` and the symmetry
    deviation about a given axis (default z through the centroid); the regions are in
    the field data ``Diagnosis`` (JSON)."""

    def __init__(self):
        super().__init__(inputType="vtkDataSet", outputType="vtkPolyData")
        self.difference_array = "TemperatureDifference"
        self.temperature_array = "MeasuredTemperature"
        self.tolerance = 3.0
        self.min_region_area = 20.0
        self.axis = (0.0, 0.0, 1.0)

    def SetDifferenceArray(self, value):
        self._set("difference_array", str(value))

    def SetTemperatureArray(self, value):
        self._set("temperature_array", str(value))

    def SetTolerance(self, value):
        self._set("tolerance", float(value))

    def SetMinRegionArea(self, value):
        self._set("min_region_area", float(value))

    def SetAxis(self, x, y, z):
        self._set("axis", (float(x), float(y), float(z)))

    def execute(self, inInfo, output):
        surface = outer_surface(input_data(inInfo))
        pts, tris = polydata_arrays(surface)
        pd = surface.GetPointData()
        diff = pd.GetArray(self.difference_array)
        if diff is None:
            msg = f"the input has no point array {self.difference_array!r}"
            raise ComparisonError(msg)
        d = vtk_to_numpy(diff).astype(np.float64)
        axis = np.asarray(self.axis, dtype=float)
        if not np.linalg.norm(axis) > 0:
            msg = "the axis must be non-zero"
            raise ComparisonError(msg)
        centre = pts.mean(axis=0)
        regions, region_id, offset = abnormal_regions(pts, tris, d, tolerance=self.tolerance, min_area=self.min_region_area, axis_point=centre, axis=axis)
        temp = pd.GetArray(self.temperature_array)
        values = d if temp is None else vtk_to_numpy(temp).astype(np.float64)
        spots = hot_spots(pts, tris, values, min_area=self.min_region_area, axis_point=centre, axis=axis)
        sym = symmetry_deviation(pts, values, mode="axial", axis_point=centre, axis=axis)
        output.ShallowCopy(surface)
        add_array(output.GetPointData(), "RegionId", region_id)
        add_array(output.GetPointData(), "SymmetryDeviation", sym)
        set_json(output.GetFieldData(), "Diagnosis", {"regions": regions, "hot_spots": spots, "offset_removed": offset})


class FrameComparisonFilter(ThermoCarveAlgorithm):
    """The 2-D mode: one view of the scan (port 0, the views; ``ViewIndex``) against the
    FEA (port 1, ``Reference``) rendered into that view's camera -> the view's image with
    ``PredictedTemperature``, ``TemperatureDifference`` (NaN off the part) and
    ``RegionId`` (-1 outside any region) point arrays, the regions and hot spots in field
    data ``FrameComparison`` (JSON). The FEA is placed by its ``RegistrationTransform``
    (scan -> FEA, from the registration filter) when it has one, else by the scan's
    recorded ``PartPlacement``."""

    def __init__(self):
        super().__init__(nInputPorts=2, inputType="vtkDataObject", outputType="vtkImageData")
        self.view_index = 0
        self.material = "DC04"
        self.tolerance = 3.0
        self.min_pixels = 20

    def SetViewIndex(self, value):
        self._set("view_index", int(value))

    def SetMaterial(self, value):
        self._set("material", str(value))

    def SetTolerance(self, value):
        self._set("tolerance", float(value))

    def SetMinPixels(self, value):
        self._set("min_pixels", int(value))

    def FillInputPortInformation(self, port, info):
        info.Set(self.INPUT_REQUIRED_DATA_TYPE(), "vtkMultiBlockDataSet" if port == 0 else "vtkDataSet")
        return 1

    def execute(self, inInfo, output):
        mb = input_data(inInfo, 0)
        views = multiblock_views(mb)
        if not 0 <= self.view_index < len(views):
            msg = f"ViewIndex {self.view_index} is not a view of the scan (0..{len(views) - 1})"
            raise ComparisonError(msg)
        view = views[self.view_index]
        if view.modality != "thermal":
            msg = f"view {view.id} is not a thermal view"
            raise ComparisonError(msg)
        fea = input_data(inInfo, 1)
        T = _transform_field(fea)
        if T is not None:
            T = np.linalg.inv(T)
        else:
            placement = get_field(mb.GetFieldData(), "PartPlacement")
            if placement is None:
                msg = "the FEA has no RegistrationTransform and the scan records no PartPlacement: register the FEA first"
                raise ComparisonError(msg)
            T = placement.reshape(4, 4)
        surface = outer_surface(fea)
        pts, tris = polydata_arrays(surface)
        ambient = get_field(mb.GetFieldData(), "Ambient", [22.0])[0]
        predicted, _ = predicted_temperature_of(surface, material=self.material, ambient=ambient)
        result = compare_frame(view.frame, view.camera, pts, tris, predicted, T, tolerance=self.tolerance, min_pixels=self.min_pixels)
        output.ShallowCopy(mb.GetBlock(self.view_index))
        for name, values in (("PredictedTemperature", result["predicted"]), ("TemperatureDifference", result["difference"]),
                             ("RegionId", result["region_labels"].astype(np.float64))):
            add_array(output.GetPointData(), name, np.ascontiguousarray(values).ravel())
        set_json(output.GetFieldData(), "FrameComparison", {"view": view.id, "regions": result["regions"], "hot_spots": result["hot_spots"],
                                                            "offset_removed": result["offset"], "fea_to_world": T.tolist()})


class CoolingFEAFilter(ThermoCarveAlgorithm):
    """The FEA run forward in time after the press opens (the sheet's heat equation,
    :mod:`thermocarve.heat`): FEA dataset in (``PredictedTemperature``, else
    ``EffectivePlasticStrain`` through eq. 5; ``Thickness`` per point when it has one)
    -> its outer surface with ``PredictedTemperature`` at the requested time and
    ``PredictedTemperatureAtPressOpening``. Publishes time steps (``0 .. EndTime`` by
    ``TimeStep`` s after the press opened) for ParaView's time controls."""

    def __init__(self):
        super().__init__(inputType="vtkDataSet", outputType="vtkPolyData")
        self.material = "DC04"
        self.ambient = 22.0
        self.tau = 185.0
        self.emissivity = 0.95
        self.end_time = 400.0
        self.time_step = 20.0
        self.thickness = 1.0
        self.length_unit_m = 1e-3
        self._cache = None
        self._out_info = None

    def SetMaterial(self, value):
        self._set("material", str(value))

    def SetAmbient(self, value):
        self._set("ambient", float(value))

    def SetTau(self, value):
        self._set("tau", float(value))

    def SetEmissivity(self, value):
        self._set("emissivity", float(value))

    def SetEndTime(self, value):
        self._set("end_time", float(value))

    def SetTimeStep(self, value):
        self._set("time_step", float(value))

    def SetThickness(self, value):
        """The sheet thickness (FEA length unit) where the FEA has no ``Thickness`` array."""
        self._set("thickness", float(value))

    def SetLengthUnitMetres(self, value):
        """Metres per FEA length unit (1e-3: mm)."""
        self._set("length_unit_m", float(value))

    def Modified(self):
        self._cache = None
        super().Modified()

    def times(self):
        if not (self.time_step > 0 and self.end_time >= 0):
            return [0.0]
        return [float(t) for t in np.arange(0.0, self.end_time + 1e-9, self.time_step)]

    def RequestInformation(self, request, inInfo, outInfo):
        publish_time_steps(outInfo.GetInformationObject(0), self.times())
        return 1

    def RequestUpdateExtent(self, request, inInfo, outInfo):
        # the FEA's own (forming) steps are not these times: ask the input for its default
        info = inInfo[0].GetInformationObject(0)
        if info is not None:
            info.Remove(vtkStreamingDemandDrivenPipeline.UPDATE_TIME_STEP())
        return 1

    def RequestData(self, request, inInfo, outInfo):
        self._out_info = outInfo.GetInformationObject(0)
        return super().RequestData(request, inInfo, outInfo)

    def execute(self, inInfo, output):
        surface = outer_surface(input_data(inInfo))
        pts, tris = polydata_arrays(surface)
        material = material_from_options(self.material)
        times = self.times()
        if self._cache is None:
            initial, _ = predicted_temperature_of(surface, material=material, ambient=self.ambient)
            thick = get_array(surface.GetPointData(), "Thickness")
            heat = ShellHeat(pts, tris, self.thickness if thick is None else thick, rho=material.rho, c=material.c, conductivity=material.conductivity,
                             emissivity=self.emissivity, length_scale=self.length_unit_m)
            h = film_coefficient(self.tau, rho=material.rho, c=material.c, thickness_m=heat.mean_thickness(), emissivity=self.emissivity, ambient_c=self.ambient)
            self._cache = (initial, heat.solve(initial, times, h=h, ambient=self.ambient, progress=self.progress), h)
        initial, fields, h = self._cache
        k = 0
        info = self._out_info
        if info is not None and info.Has(vtkStreamingDemandDrivenPipeline.UPDATE_TIME_STEP()):
            t = info.Get(vtkStreamingDemandDrivenPipeline.UPDATE_TIME_STEP())
            k = int(np.argmin(np.abs(np.asarray(times) - t)))
        output.ShallowCopy(surface)
        add_array(output.GetPointData(), "PredictedTemperatureAtPressOpening", initial)
        add_array(output.GetPointData(), "PredictedTemperature", fields[k])
        output.GetPointData().SetActiveScalars("PredictedTemperature")
        output.GetInformation().Set(vtkDataObject.DATA_TIME_STEP(), times[k])
        set_json(output.GetFieldData(), "Cooling", {"model": "heat", "tau_s": self.tau, "h_convection": h, "ambient_c": self.ambient,
                                                    "emissivity": self.emissivity, "time_since_press_s": times[k]})


class SymmetryDiagnosisFilter(ThermoCarveAlgorithm):
    """Diagnosis without an FEA (:func:`~.diagnosis.diagnose_surface`): a fused mesh
    (``Temperature``, ``Observed``) -> the mesh with ``AxialDeviation``,
    ``MirrorDeviation`` and ``RegionId``; the axis, plane, regions and hot spots in the
    field data ``Diagnosis`` (JSON)."""

    def __init__(self):
        super().__init__(inputType="vtkDataSet", outputType="vtkPolyData")
        self.temperature_array = "Temperature"
        self.tolerance = 3.0
        self.min_region_area = 50.0

    def SetTemperatureArray(self, value):
        self._set("temperature_array", str(value))

    def SetTolerance(self, value):
        self._set("tolerance", float(value))

    def SetMinRegionArea(self, value):
        self._set("min_region_area", float(value))

    def execute(self, inInfo, output):
        surface = outer_surface(input_data(inInfo))
        pts, tris = polydata_arrays(surface)
        temps = get_array(surface.GetPointData(), self.temperature_array)
        if temps is None:
            msg = f"the input has no point array {self.temperature_array!r}"
            raise ComparisonError(msg)
        observed = get_array(surface.GetPointData(), "Observed")
        seen = np.isfinite(temps) if observed is None else observed.astype(bool) & np.isfinite(temps)
        arrays, summary = diagnose_surface(pts, tris, np.where(seen, temps, np.nan), tolerance=self.tolerance, min_area=self.min_region_area)
        output.ShallowCopy(surface)
        for name, values in arrays.items():
            add_array(output.GetPointData(), name, values)
        set_json(output.GetFieldData(), "Diagnosis", summary)
