"""The reconstruction stages as VTK algorithms (VTKPythonAlgorithmBase), chained as a
VTK pipeline: scan views -> :class:`SilhouetteFilter` -> :class:`OctreeCarvingFilter`
-> :class:`SurfaceFilter` -> :class:`FusionFilter` (second input: the views).

Each converts its input, calls the core function and writes output arrays; none
modifies its input. An error leaves an empty output (never a stale one); it is raised
(VTK reports it) or, with ``quiet = True``, kept in ``last_error`` for the caller.
"""
from __future__ import annotations

import warnings

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
from vtkmodules.util.vtkAlgorithm import VTKPythonAlgorithmBase
from vtkmodules.vtkCommonDataModel import vtkImageData

from ..views import get_field, multiblock_views, read_view, set_field
from ..vtk_utils import run_guarded
from .carving import bounds_from_cameras, octree_carve
from .fusion import FusionView, fuse_temperatures
from .silhouettes import extract_silhouette

__all__ = ["ThermoCarveAlgorithm", "SilhouetteFilter", "OctreeCarvingFilter", "SurfaceFilter", "FusionFilter", "carve_result_from_image"]


class ThermoCarveAlgorithm(VTKPythonAlgorithmBase):
    """Common behaviour: settable options that call Modified() only on change, error
    handling that empties the output, and progress through UpdateProgress."""

    def __init__(self, nInputPorts=1, nOutputPorts=1, inputType="vtkDataObject", outputType="vtkDataObject"):
        super().__init__(nInputPorts=nInputPorts, nOutputPorts=nOutputPorts, inputType=inputType, outputType=outputType)
        self.quiet = False
        self.last_error = None
        self.caught_warnings = []

    def _set(self, name, value):
        if getattr(self, name, object()) != value:
            setattr(self, name, value)
            self.Modified()

    def progress(self, done, total):
        self.UpdateProgress(min(1.0, done / max(total, 1)))

    def RequestData(self, request, inInfo, outInfo):
        output = self.GetOutputData(outInfo, 0)

        def work():
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                self.execute(inInfo, output)
            self.caught_warnings = [w.message for w in caught]
            for w in caught:
                if not self.quiet:
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)

        return run_guarded(self, output, work)


def _input(inInfo, port=0):
    from vtkmodules.vtkCommonDataModel import vtkDataObject

    info = inInfo[port].GetInformationObject(0)
    if info is None:
        msg = f"input port {port} is not connected"
        raise ValueError(msg)
    return info.Get(vtkDataObject.DATA_OBJECT())


class SilhouetteFilter(ThermoCarveAlgorithm):
    """Adds a ``Mask`` point array (uint8 0/1) to every view, and ``SilhouetteArea``,
    ``TouchesBorder`` field data. Method and options as
    :func:`~thermocarve.filters.silhouettes.extract_silhouette`."""

    def __init__(self):
        super().__init__(inputType="vtkMultiBlockDataSet", outputType="vtkMultiBlockDataSet")
        self.method = "auto"
        self.margin = 1.0
        self.threshold = None
        self.expression = None
        self.opening = 1
        self.closing = 2
        self.fill_holes = True
        self.keep_largest = False
        self.dilate = 0
        self.erode = 0

    def SetDilate(self, value):
        self._set("dilate", int(value))

    def SetErode(self, value):
        self._set("erode", int(value))

    def SetMethod(self, value):
        self._set("method", str(value))

    def SetMargin(self, value):
        self._set("margin", float(value))

    def SetThreshold(self, value):
        self._set("threshold", None if value is None else float(value))

    def SetExpression(self, value):
        self._set("expression", value or None)

    def SetOpening(self, value):
        self._set("opening", int(value))

    def SetClosing(self, value):
        self._set("closing", int(value))

    def SetFillHoles(self, value):
        self._set("fill_holes", bool(value))

    def SetKeepLargest(self, value):
        self._set("keep_largest", bool(value))

    def FillInputPortInformation(self, port, info):
        info.Set(self.INPUT_REQUIRED_DATA_TYPE(), "vtkMultiBlockDataSet")
        return 1

    def execute(self, inInfo, output):
        mb = _input(inInfo)
        output.ShallowCopy(mb)
        n = mb.GetNumberOfBlocks()
        if n == 0:
            msg = "the scan has no views"
            raise ValueError(msg)
        self.stats = []
        for i in range(n):
            block = mb.GetBlock(i)
            if not isinstance(block, vtkImageData):
                continue
            view = read_view(block, i)
            mask, stats = extract_silhouette(
                view.frame,
                method=self.method,
                modality=view.modality,
                ambient=view.ambient,
                threshold=self.threshold,
                margin=self.margin,
                expression=self.expression,
                mask=view.mask,
                opening=self.opening,
                closing=self.closing,
                dilate=self.dilate,
                erode=self.erode,
                fill_holes=self.fill_holes,
                keep_largest=self.keep_largest,
                view_id=view.id,
            )
            copy = vtkImageData()
            copy.ShallowCopy(block)
            fd_copy = copy.GetFieldData().NewInstance()
            fd_copy.DeepCopy(block.GetFieldData())
            copy.SetFieldData(fd_copy)
            arr = numpy_to_vtk(np.ascontiguousarray(mask, dtype=np.uint8).ravel(), deep=True)
            arr.SetName("Mask")
            copy.GetPointData().RemoveArray("Mask")
            copy.GetPointData().AddArray(arr)
            set_field(copy.GetFieldData(), "SilhouetteArea", [stats.area])
            set_field(copy.GetFieldData(), "TouchesBorder", [float(stats.touches_border)])
            output.SetBlock(i, copy)
            self.stats.append({"id": view.id, **stats.to_dict()})
            self.progress(i + 1, n)


class OctreeCarvingFilter(ThermoCarveAlgorithm):
    """Views with ``Mask`` -> occupancy vtkImageData (point array ``Occupancy`` uint8 at
    voxel centres, cropped to the hull) with field data ``CarvingLevel``,
    ``CarvingStats`` (rows: level, tested, outside, inside, ambiguous) and
    ``GridOffset``. Options as :func:`~thermocarve.filters.carving.octree_carve`;
    ``bounds`` default to the scan's, else are derived from the viewing cones."""

    def __init__(self):
        super().__init__(inputType="vtkMultiBlockDataSet", outputType="vtkImageData")
        self.max_level = 8
        self.tolerance = 1
        self.outside_image = "auto"
        self.bounds = None

    def SetMaxLevel(self, value):
        self._set("max_level", int(value))

    def SetTolerance(self, value):
        self._set("tolerance", int(value))

    def SetOutsideImage(self, value):
        self._set("outside_image", str(value))

    def SetBounds(self, *bounds):
        b = None if not bounds or bounds[0] is None else [float(x) for x in np.ravel(bounds)]
        self._set("bounds", b)

    def FillInputPortInformation(self, port, info):
        info.Set(self.INPUT_REQUIRED_DATA_TYPE(), "vtkMultiBlockDataSet")
        return 1

    def execute(self, inInfo, output):
        mb = _input(inInfo)
        views = multiblock_views(mb)
        if not views:
            msg = "carving needs at least one view; the input has none"
            raise ValueError(msg)
        missing = [v.id for v in views if v.mask is None]
        if missing:
            msg = f"views without a Mask array (run the silhouette filter first): {missing[:5]}"
            raise ValueError(msg)
        masks = [v.mask for v in views]
        cams = [v.camera for v in views]
        bounds = self.bounds
        if bounds is None:
            b = get_field(mb.GetFieldData(), "Bounds")
            bounds = None if b is None else b.tolist()
        if bounds is None:
            bounds = bounds_from_cameras(cams, masks)
        result = octree_carve(
            masks, cams, bounds, max_level=self.max_level, tolerance=self.tolerance, outside_image=self.outside_image,
            progress=self.progress,
        )
        self.result = result
        occ = result.occupancy
        output.SetDimensions(*occ.shape)
        output.SetSpacing(result.spacing, result.spacing, result.spacing)
        output.SetOrigin(*result.origin)
        arr = numpy_to_vtk(np.ascontiguousarray(occ.transpose(2, 1, 0), dtype=np.uint8).ravel(), deep=True)
        arr.SetName("Occupancy")
        output.GetPointData().SetScalars(arr)
        fd = output.GetFieldData()
        set_field(fd, "CarvingLevel", [result.level])
        set_field(fd, "GridOffset", result.offset)
        set_field(fd, "GridSize", [result.grid_size])
        set_field(fd, "CarvingBounds", result.bounds)
        rows = np.array([[s["level"], s["tested"], s["outside"], s["inside"], s["ambiguous"]] for s in result.stats], dtype=float)
        stats = numpy_to_vtk(rows, deep=True)
        stats.SetName("CarvingStats")
        fd.AddArray(stats)


def carve_result_from_image(image):
    """A :class:`~thermocarve.filters.carving.CarveResult` from the carving filter's output."""
    from .carving import CarveResult

    nx, ny, nz = image.GetDimensions()
    occ = vtk_to_numpy(image.GetPointData().GetArray("Occupancy")).reshape(nz, ny, nx).transpose(2, 1, 0).astype(bool)
    fd = image.GetFieldData()
    level = int(get_field(fd, "CarvingLevel", [0])[0])
    return CarveResult(occ, np.array(image.GetOrigin()), image.GetSpacing()[0], level, get_field(fd, "GridOffset", np.zeros(3)).astype(int), int(get_field(fd, "GridSize", [0])[0]))


class SurfaceFilter(ThermoCarveAlgorithm):
    """Occupancy vtkImageData -> closed, outward-oriented triangle mesh (flying edges,
    windowed-sinc smoothing, normals), with an optional pymeshlab clean-up."""

    def __init__(self):
        super().__init__(inputType="vtkImageData", outputType="vtkPolyData")
        self.mode = "continuous"
        self.smoothing_iterations = 20
        self.passband = 0.1
        self.cleanup = False
        self.face_budget = 0

    def SetMode(self, value):
        self._set("mode", str(value))

    def SetSmoothingIterations(self, value):
        self._set("smoothing_iterations", int(value))

    def SetPassBand(self, value):
        self._set("passband", float(value))

    def SetCleanup(self, value):
        self._set("cleanup", bool(value))

    def SetFaceBudget(self, value):
        self._set("face_budget", int(value))

    def execute(self, inInfo, output):
        from ..vtk_utils import polydata, polydata_arrays
        from .surface import clean_mesh, extract_surface

        image = _input(inInfo)
        if image.GetPointData().GetArray("Occupancy") is None:
            msg = "the input has no Occupancy point array (connect the octree carving filter)"
            raise ValueError(msg)
        from .surface import occupancy_image

        # pad one empty voxel on every side so that the surface closes
        padded = occupancy_image(carve_result_from_image(image))
        self.progress(1, 3)
        mesh = extract_surface(padded, mode=self.mode, smoothing_iterations=self.smoothing_iterations, passband=self.passband)
        self.progress(2, 3)
        if self.cleanup or self.face_budget:
            pts, tris = polydata_arrays(mesh)
            pts, tris = clean_mesh(pts, tris, face_budget=self.face_budget or None)
            from vtkmodules.vtkFiltersCore import vtkPolyDataNormals

            normals = vtkPolyDataNormals()
            normals.SetInputData(polydata(pts, tris))
            normals.SplittingOff()
            normals.ConsistencyOn()
            normals.AutoOrientNormalsOn()
            normals.Update()
            mesh = normals.GetOutput()
        if mesh.GetNumberOfPoints() == 0:
            msg = "the surface is empty: the occupancy holds no voxel"
            raise ValueError(msg)
        output.ShallowCopy(mesh)
        self.progress(3, 3)


class FusionFilter(ThermoCarveAlgorithm):
    """Mesh (port 0, vtkPolyData with normals) + views (port 1, vtkMultiBlockDataSet)
    -> the mesh with point arrays ``Temperature``, ``TemperatureStd``, ``ViewCount``,
    ``WeightSum``, ``MeanTime``, ``Observed`` (thesis eq. 13)."""

    def __init__(self):
        super().__init__(nInputPorts=2, inputType="vtkDataObject", outputType="vtkPolyData")
        self.min_cosine = 0.1
        self.border_margin = 2.0
        self.silhouette_margin = 1.5
        self.depth_tolerance = 0.0
        self.cull_backfaces = True

    def SetMinCosine(self, value):
        self._set("min_cosine", float(value))

    def SetBorderMargin(self, value):
        self._set("border_margin", float(value))

    def SetSilhouetteMargin(self, value):
        self._set("silhouette_margin", float(value))

    def SetDepthTolerance(self, value):
        self._set("depth_tolerance", float(value))

    def SetCullBackfaces(self, value):
        self._set("cull_backfaces", bool(value))

    def SetViewsConnection(self, port):
        self.SetInputConnection(1, port)

    def FillInputPortInformation(self, port, info):
        info.Set(self.INPUT_REQUIRED_DATA_TYPE(), "vtkPolyData" if port == 0 else "vtkMultiBlockDataSet")
        return 1

    def execute(self, inInfo, output):
        from vtkmodules.vtkFiltersCore import vtkPolyDataNormals, vtkTriangleFilter

        from ..vtk_utils import polydata_arrays

        mesh = _input(inInfo, 0)
        views_mb = _input(inInfo, 1)
        views = multiblock_views(views_mb)
        thermal = [v for v in views if v.modality == "thermal"]
        if not thermal:
            msg = "fusion needs thermal views (Temperature arrays); the input has none"
            raise ValueError(msg)
        polys = mesh.GetPolys()
        only_triangles = (
            mesh.GetNumberOfCells() == polys.GetNumberOfCells()
            and polys.GetNumberOfConnectivityIds() == 3 * polys.GetNumberOfCells()
        )
        if only_triangles:
            work = mesh
        else:
            tri = vtkTriangleFilter()
            tri.SetInputData(mesh)
            tri.PassLinesOff()
            tri.PassVertsOff()
            tri.Update()
            work = tri.GetOutput()
        if work.GetPointData().GetNormals() is None:
            normals = vtkPolyDataNormals()
            normals.SetInputData(work)
            normals.SplittingOff()
            normals.Update()
            work = normals.GetOutput()
        pts, tris = polydata_arrays(work)
        nrm = vtk_to_numpy(work.GetPointData().GetNormals()).astype(np.float64)
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
        fviews = [FusionView(v.frame, v.camera, v.time, v.mask) for v in thermal]
        out = fuse_temperatures(
            pts, tris, nrm, fviews, min_cosine=self.min_cosine, border_margin=self.border_margin,
            silhouette_margin=self.silhouette_margin, depth_tolerance=self.depth_tolerance or None,
            cull_backfaces=self.cull_backfaces, progress=self.progress,
        )
        output.ShallowCopy(work)
        pd = output.GetPointData()
        for name, values in out.items():
            arr = numpy_to_vtk(np.ascontiguousarray(values.astype(np.uint8) if values.dtype == bool else values), deep=True)
            arr.SetName(name)
            pd.AddArray(arr)
        pd.SetActiveScalars("Temperature")
        fd = views_mb.GetFieldData() if views_mb is not None else None
        for name in ("Ambient", "PartPlacement", "LengthUnit"):
            arr = None if fd is None else fd.GetAbstractArray(name)
            if arr is not None:
                output.GetFieldData().AddArray(arr)
