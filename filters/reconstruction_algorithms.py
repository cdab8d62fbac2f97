"""The reconstruction stages as VTK algorithms (VTKPythonAlgorithmBase), chained as a
VTK pipeline: scan views -> :class:`SilhouetteFilter` -> :class:`OctreeCarvingFilter`
-> :class:`SurfaceFilter` -> :class:`FusionFilter` (second input: the views).

Each converts its input, calls the core function and writes output arrays; none
modifies its input. An error leaves an empty output (never a stale one); it is raised
(VTK reports it) or, with ``quiet = True``, kept in ``last_error`` for the caller.
"""
from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
from vtkmodules.vtkCommonDataModel import vtkDataObject, vtkHyperTreeGrid, vtkImageData
from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline
from vtkmodules.vtkFiltersCore import vtkPolyDataNormals, vtkTriangleFilter

from ..errors import InputError
from ..parallel import carving_exchange, samples_exchange, world
from ..threads import ordered_imap
from ..vtkglue.algorithm import ThermoCarveAlgorithm, input_data
from ..vtkglue.arrays import add_array, polydata, polydata_arrays
from ..vtkglue.views import get_field, multiblock_views, read_view, set_field, set_json
from .carving import CarveResult, bounds_from_cameras, octree_carve
from .cooling import COOLING_MIN_SPAN_S, Observations, compensate_newton, frames_ambient
from .fusion import FusionOptions, FusionView, fuse_colours, fuse_temperatures
from .octree_output import carve_result_from_tree_grid, fill_tree_grid
from .silhouettes import PIPELINE_METHODS, extract_silhouette
from .surface import band_surface, clean_mesh, extract_surface, occupancy_image

DENSE_MAX_LEVEL = 9  # above it the carving filter outputs its octree (output type "auto")

__all__ = ["ThermoCarveAlgorithm", "SilhouetteFilter", "OctreeCarvingFilter", "SurfaceFilter", "FusionFilter", "carve_result_from_image"]


class SilhouetteFilter(ThermoCarveAlgorithm):
    """Adds a ``Mask`` point array (uint8 0/1) to every view, and ``SilhouetteArea``,
    ``TouchesBorder`` field data; the multiblock's field data ``SilhouetteStats`` (JSON)
    holds every view's statistics. Method and options as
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
        if str(value) not in PIPELINE_METHODS:
            msg = f"silhouette method {value!r} is not one a pipeline can use; use one of {PIPELINE_METHODS}"
            raise InputError(msg)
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
        mb = input_data(inInfo)
        output.ShallowCopy(mb)
        n = mb.GetNumberOfBlocks()
        if n == 0:
            msg = "the scan has no views"
            raise InputError(msg)
        stats_of_views = []
        blocks = [(i, mb.GetBlock(i)) for i in range(n)]
        blocks = [(i, block, read_view(block, i)) for i, block in blocks if isinstance(block, vtkImageData)]

        def silhouette(item):  # numpy and OpenCV: the views side by side
            view = item[2]
            return extract_silhouette(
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

        for (i, block, view), (mask, stats) in zip(blocks, ordered_imap(silhouette, blocks)):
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
            stats_of_views.append({"id": view.id, **stats.to_dict()})
            self.progress(i + 1, n)
        set_json(output.GetFieldData(), "SilhouetteStats", stats_of_views)


class OctreeCarvingFilter(ThermoCarveAlgorithm):
    """Views with ``Mask`` -> the carved hull, as an occupancy vtkImageData (point array
    ``Occupancy`` uint8 at voxel centres, cropped to the hull) or as VTK's octree, a
    vtkHyperTreeGrid (cell array ``Occupancy``, the outside leaves masked;
    :mod:`~thermocarve.filters.octree_output`), with field data ``CarvingLevel``,
    ``CarvingStats`` (rows: level, tested, outside, inside, ambiguous), ``GridOffset``,
    ``GridSize``, ``CarvingBounds``, ``VoxelSize`` and ``CarvedVolume``. Options as
    :func:`~thermocarve.filters.carving.octree_carve`; ``bounds`` default to the scan's,
    else are derived from the viewing cones. ``output_type``: ``image``,
    ``hypertreegrid`` or ``auto`` (the image up to level :data:`DENSE_MAX_LEVEL`, the
    octree above it, where a dense grid would outgrow the memory: the octree's memory
    follows the hull's surface)."""

    OUTPUT_TYPES = ("auto", "image", "hypertreegrid")

    def __init__(self):
        super().__init__(inputType="vtkMultiBlockDataSet", outputType="vtkDataObject")
        self.max_level = 8
        self.tolerance = 1
        self.outside_image = "auto"
        self.bounds = None
        self.output_type = "auto"

    def SetMaxLevel(self, value):
        self._set("max_level", int(value))

    def SetTolerance(self, value):
        self._set("tolerance", int(value))

    def SetOutsideImage(self, value):
        self._set("outside_image", str(value))

    def SetOutputType(self, value):
        value = str(value).lower()
        if value not in self.OUTPUT_TYPES:
            msg = f"output type must be one of {self.OUTPUT_TYPES}, got {value!r}"
            raise InputError(msg)
        self._set("output_type", value)

    def tree_output(self):
        """Whether the output is the hyper tree grid (else the image)."""
        if self.output_type == "auto":
            return int(self.max_level) > DENSE_MAX_LEVEL
        return self.output_type == "hypertreegrid"

    def SetBounds(self, *bounds):
        b = None if not bounds or bounds[0] is None else [float(x) for x in np.ravel(bounds)]
        self._set("bounds", b)

    def RequestDataObject(self, request, inInfo, outInfo):
        kind = vtkHyperTreeGrid if self.tree_output() else vtkImageData
        info = outInfo.GetInformationObject(0)
        current = info.Get(vtkDataObject.DATA_OBJECT())
        if current is None or type(current) is not kind:
            info.Set(vtkDataObject.DATA_OBJECT(), kind())
        return 1

    def FillInputPortInformation(self, port, info):
        info.Set(self.INPUT_REQUIRED_DATA_TYPE(), "vtkMultiBlockDataSet")
        return 1

    def RequestInformation(self, request, inInfo, outInfo):
        # the image is a crop of the level's full grid of 2**level voxels a side
        if not self.tree_output():
            n = 2 ** int(self.max_level)
            outInfo.GetInformationObject(0).Set(vtkStreamingDemandDrivenPipeline.WHOLE_EXTENT(), 0, n - 1, 0, n - 1, 0, n - 1)
        return 1

    def execute(self, inInfo, output):
        mb = input_data(inInfo)
        views = multiblock_views(mb)
        if not views:
            msg = "carving needs at least one view; the input has none"
            raise InputError(msg)
        missing = [v.id for v in views if v.mask is None]
        if missing:
            msg = f"views without a Mask array (run the silhouette filter first): {missing[:5]}"
            raise InputError(msg)
        masks = [v.mask for v in views]
        cams = [v.camera for v in views]
        bounds = self.bounds
        if bounds is None:
            b = get_field(mb.GetFieldData(), "Bounds")
            bounds = None if b is None else b.tolist()
        if bounds is None:
            bounds = bounds_from_cameras(cams, masks)
        tree = self.tree_output()
        comm, rank, ranks = world()  # under MPI the ranks share the first level's cubes
        result = octree_carve(
            masks, cams, bounds, max_level=self.max_level, tolerance=self.tolerance, outside_image=self.outside_image,
            progress=self.progress, dense=not tree, record_tree=tree, resting_face=get_field(mb.GetFieldData(), "TableFace"),
            piece=(rank, ranks) if comm is not None else None, gather=carving_exchange(comm) if comm is not None else None,
        )
        if tree:
            fill_tree_grid(output, result)
            _stats_field(output.GetFieldData(), result.stats)
            set_field(output.GetFieldData(), "CarvingRanks", [ranks])
            return
        occ = result.occupancy
        # the hull's crop of the level's full grid, in the grid's own index space (the
        # extent published by RequestInformation)
        i, j, k = (int(x) for x in result.offset)
        a, b, c = occ.shape
        extent = (i, i + a - 1, j, j + b - 1, k, k + c - 1)
        output.SetExtent(*extent)
        # the hull's crop is the whole of what there is: consumers that ask for the whole
        # extent from now on ask for it (else each of their updates would carve again)
        self.GetOutputInformation(0).Set(vtkStreamingDemandDrivenPipeline.WHOLE_EXTENT(), *extent)
        output.SetSpacing(result.spacing, result.spacing, result.spacing)
        output.SetOrigin(*(np.asarray(result.origin, dtype=float) - np.array([i, j, k]) * result.spacing))
        arr = numpy_to_vtk(np.ascontiguousarray(occ.transpose(2, 1, 0)).view(np.uint8).ravel(), deep=True)  # x fastest: no copy before VTK's
        arr.SetName("Occupancy")
        output.GetPointData().SetScalars(arr)
        fd = output.GetFieldData()
        set_field(fd, "CarvingLevel", [result.level])
        set_field(fd, "GridOffset", result.offset)
        set_field(fd, "GridSize", [result.grid_size])
        set_field(fd, "CarvingBounds", result.bounds)
        set_field(fd, "CarvedVolume", [result.volume])
        set_field(fd, "VoxelSize", [result.spacing])
        set_field(fd, "CarvingRanks", [ranks])
        _stats_field(fd, result.stats)


def _stats_field(fd, stats):
    rows = np.array([[s["level"], s["tested"], s["outside"], s["inside"], s["ambiguous"]] for s in stats], dtype=float)
    arr = numpy_to_vtk(rows, deep=True)
    arr.SetName("CarvingStats")
    fd.AddArray(arr)


def carve_result_from_image(image):
    """A :class:`~thermocarve.filters.carving.CarveResult` from the carving filter's output."""
    nx, ny, nz = image.GetDimensions()
    occ = vtk_to_numpy(image.GetPointData().GetArray("Occupancy")).reshape(nz, ny, nx).transpose(2, 1, 0).astype(bool)
    fd = image.GetFieldData()
    level = int(get_field(fd, "CarvingLevel", [0])[0])
    spacing = image.GetSpacing()[0]
    first = np.array(image.GetExtent()[::2], dtype=float)
    origin = np.array(image.GetOrigin()) + first * spacing  # the crop's first voxel
    return CarveResult(occ, origin, spacing, level, get_field(fd, "GridOffset", np.zeros(3)).astype(int), int(get_field(fd, "GridSize", [0])[0]))


class SurfaceFilter(ThermoCarveAlgorithm):
    """Occupancy vtkImageData -> closed, outward-oriented triangle mesh (flying edges,
    windowed-sinc smoothing, normals), with an optional pymeshlab clean-up."""

    def __init__(self):
        super().__init__(inputType="vtkDataObject", outputType="vtkPolyData")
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
        if int(value) < 0:
            msg = f"the face budget must be >= 0 (0: no decimation), got {value}"
            raise InputError(msg)
        self._set("face_budget", int(value))

    def FillInputPortInformation(self, port, info):
        info.Remove(self.INPUT_REQUIRED_DATA_TYPE())
        info.Append(self.INPUT_REQUIRED_DATA_TYPE(), "vtkImageData")
        info.Append(self.INPUT_REQUIRED_DATA_TYPE(), "vtkHyperTreeGrid")
        return 1

    def execute(self, inInfo, output):
        data = input_data(inInfo)
        if isinstance(data, vtkHyperTreeGrid):
            # the octree: the surface from its boundary band, brick by brick
            mesh = band_surface(carve_result_from_tree_grid(data), mode=self.mode, smoothing_iterations=self.smoothing_iterations,
                                passband=self.passband, progress=lambda done, total: self.progress(2 * done / max(total, 1), 3))
        else:
            if data.GetPointData().GetArray("Occupancy") is None:
                msg = "the input has no Occupancy point array (connect the octree carving filter)"
                raise InputError(msg)
            # pad one empty voxel on every side so that the surface closes
            padded = occupancy_image(carve_result_from_image(data))
            self.progress(1, 3)
            mesh = extract_surface(padded, mode=self.mode, smoothing_iterations=self.smoothing_iterations, passband=self.passband)
        self.progress(2, 3)
        if self.cleanup or self.face_budget:
            pts, tris = polydata_arrays(mesh)
            pts, tris = clean_mesh(pts, tris, face_budget=self.face_budget or None)

            normals = vtkPolyDataNormals()
            normals.SetInputData(polydata(pts, tris))
            normals.SplittingOff()
            normals.ConsistencyOn()
            normals.AutoOrientNormalsOn()
            normals.Update()
            mesh = normals.GetOutput()
        if mesh.GetNumberOfPoints() == 0:
            msg = "the surface is empty: the occupancy holds no voxel"
            raise InputError(msg)
        output.ShallowCopy(mesh)
        ranks = data.GetFieldData().GetAbstractArray("CarvingRanks")
        if ranks is not None:  # how many MPI ranks carved it, passed on
            output.GetFieldData().AddArray(ranks)
        self.progress(3, 3)


class FusionFilter(ThermoCarveAlgorithm):
    """Mesh (port 0, vtkPolyData with normals) + views (port 1, vtkMultiBlockDataSet)
    -> the mesh with point arrays ``Temperature``, ``TemperatureStd``, ``ViewCount``,
    ``WeightSum``, ``MeanTime``, ``Observed`` (thesis eq. 13); for views that are all
    visual, ``Color`` (RGB, 0 where unseen), ``ColorStd``, ``ViewCount``, ``Observed``
    with the same visibility and weights (thesis chapter 5).

    Cooling (``SetCooling``: ``"auto"``, the default, ``"off"`` or a time constant in s):
    when the views span more than 10 s and a cooling fitted from the overlaps explains
    them better than one instant, ``Temperature`` is brought to the reference time
    (``SetReference``: ``"first"`` shot or ``"mid"``-scan; :func:`~.cooling.compensate_newton`),
    the plain fusion kept as ``TemperatureUncompensated``; field data ``Cooling`` (JSON)
    and ``ReferenceTime``."""

    def __init__(self):
        super().__init__(nInputPorts=2, inputType="vtkDataObject", outputType="vtkPolyData")
        self.options = FusionOptions()
        self.cooling = "auto"
        self.reference = "first"

    def SetCooling(self, value):
        value = value if isinstance(value, str) else float(value)
        if isinstance(value, str) and value not in ("auto", "off"):
            value = float(value)
        if isinstance(value, float) and not (np.isfinite(value) and value > 0):
            msg = f"cooling must be 'auto', 'off' or a positive time constant in s, got {value!r}"
            raise InputError(msg)
        self._set("cooling", value)

    def SetReference(self, value):
        if value not in ("first", "mid"):
            msg = f"the reference time must be 'first' or 'mid', got {value!r}"
            raise InputError(msg)
        self._set("reference", value)

    def _option(self, **change):
        options = replace(self.options, **change)
        if options != self.options:
            self.options = options
            self.Modified()

    def SetMinCosine(self, value):
        self._option(min_cosine=float(value))

    def SetBorderMargin(self, value):
        self._option(border_margin=float(value))

    def SetSilhouetteMargin(self, value):
        self._option(silhouette_margin=float(value))

    def SetDepthTolerance(self, value):
        """World units; 0 (or None) for the default."""
        self._option(depth_tolerance=float(value) if value else None)

    def SetCullBackfaces(self, value):
        self._option(cull_backfaces=bool(value))

    def SetSurface(self, surface, reflected=None):
        """The directional emissivity's class (``none``, ``oxidised``, ``bare-metal``) and
        the reflected temperature (°C) its correction needs."""
        self._option(surface=str(surface), reflected=None if reflected is None else float(reflected))

    def SetViewsConnection(self, port):
        self.SetInputConnection(1, port)

    def FillInputPortInformation(self, port, info):
        info.Set(self.INPUT_REQUIRED_DATA_TYPE(), "vtkPolyData" if port == 0 else "vtkMultiBlockDataSet")
        return 1

    def execute(self, inInfo, output):


        mesh = input_data(inInfo, 0)
        views_mb = input_data(inInfo, 1)
        views = multiblock_views(views_mb)
        thermal = [v for v in views if v.modality == "thermal"]
        visual = [v for v in views if v.modality == "visual"]
        if not thermal and not visual:
            msg = "fusion needs thermal (Temperature) or visual (RGB) views; the input has none"
            raise InputError(msg)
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
        comm, rank, ranks = world()  # under MPI the ranks share the views; rank 0 hands on the mesh
        share = samples_exchange(comm) if comm is not None else None
        pts, tris = polydata_arrays(work)
        nrm = vtk_to_numpy(work.GetPointData().GetNormals()).astype(np.float64)
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
        if not thermal:
            # a visual scan: the views' colour, with the same visibility and weights
            out = fuse_colours(pts, tris, nrm, [FusionView(v.frame, v.camera, v.time, v.mask) for v in visual], self.options, progress=self.progress,
                               share=share)
            if rank == 0:
                self._write_arrays(output, work, out, "Color")
                self._pass_field_data(views_mb, output, mesh, ranks)
            return
        fviews = [FusionView(v.frame, v.camera, v.time, v.mask) for v in thermal]
        span = max(v.time for v in thermal) - min(v.time for v in thermal)
        obs = Observations() if self.cooling != "off" and span >= COOLING_MIN_SPAN_S else None
        out = fuse_temperatures(pts, tris, nrm, fviews, self.options, progress=self.progress, observations=obs, share=share)
        cooling = {"model": "off", "source": "off" if self.cooling == "off" else f"off: the views span {span:.3g} s, one instant"}
        if obs is not None and obs.nodes:
            t0 = time.perf_counter()
            compensated, cooling = compensate_newton(obs, len(pts), ambient=frames_ambient(thermal), tau_s=None if self.cooling == "auto" else self.cooling,
                                                     reference=self.reference, only_if_better=0.8 if self.cooling == "auto" else None)
            cooling["fit_s"] = time.perf_counter() - t0  # (the reconstruction's timings give it apart from the fusion's)
            if compensated is not None:
                out["TemperatureUncompensated"] = out["Temperature"]
                out["Temperature"] = np.where(out["Observed"], compensated, np.nan)
        if rank != 0:
            return  # the other ranks' pieces are empty: the pieces assemble to the one-rank mesh
        self._write_arrays(output, work, out, "Temperature")
        set_json(output.GetFieldData(), "Cooling", cooling)
        if cooling["model"] != "off":
            add_array(output.GetFieldData(), "ReferenceTime", [cooling["reference_time_s"]])
        self._pass_field_data(views_mb, output, mesh, ranks)

    @staticmethod
    def _write_arrays(output, work, arrays, active):
        output.ShallowCopy(work)
        pd = output.GetPointData()
        for name, values in arrays.items():
            arr = numpy_to_vtk(np.ascontiguousarray(values.astype(np.uint8) if values.dtype == bool else values), deep=True)
            arr.SetName(name)
            pd.AddArray(arr)
        pd.SetActiveScalars(active)

    @staticmethod
    def _pass_field_data(views_mb, output, mesh=None, ranks=1):
        fd = views_mb.GetFieldData() if views_mb is not None else None
        for name in ("Ambient", "PartPlacement", "LengthUnit"):
            arr = None if fd is None else fd.GetAbstractArray(name)
            if arr is not None:
                output.GetFieldData().AddArray(arr)
        carved = None if mesh is None else mesh.GetFieldData().GetAbstractArray("CarvingRanks")
        if carved is not None:
            output.GetFieldData().AddArray(carved)
        set_field(output.GetFieldData(), "FusionRanks", [ranks])
