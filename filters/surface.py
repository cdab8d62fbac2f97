"""Occupancy to surface: VTK's flying edges, windowed-sinc smoothing, normals, and an
optional pymeshlab clean-up. This stage is VTK by nature (it is VTK's algorithms);
:func:`occupancy_image` and :func:`extract_surface` take and give VTK objects.
"""
from __future__ import annotations

import ctypes
import math
import os
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager, nullcontext
from functools import cache

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
from vtkmodules.vtkCommonCore import VTK_DOUBLE, VTK_FLOAT, vtkPoints, vtkSMPTools, vtkVersion
from vtkmodules.vtkCommonDataModel import vtkDataObject, vtkImageData, vtkPolyData
from vtkmodules.vtkCommonTransforms import vtkTransform
from vtkmodules.vtkFiltersCore import (
    vtkAppendPolyData,
    vtkMassProperties,
    vtkPolyDataNormals,
    vtkReverseSense,
    vtkStaticCleanPolyData,
    vtkTriangleFilter,
    vtkWindowedSincPolyDataFilter,
)
from vtkmodules.vtkFiltersGeneral import vtkDiscreteFlyingEdges3D, vtkTransformFilter

from thermocarve.vtkglue.arrays import cell_array, polydata_arrays

from ..errors import InputError
from ..kernels import library, pointer
from ..threads import worker_count
from .flying_edges import arrays_contourer, contour_polydata, flying_edges, volume_image

__all__ = ["occupancy_image", "extract_surface", "band_surface", "smooth_windowed_sinc", "point_normals", "BrickGrid", "clean_mesh", "mesh_volume_area"]


def occupancy_image(result, *, pad=1):
    """A vtkImageData (point data ``Occupancy``, uint8 0/1, at voxel centres) of a
    :class:`~thermocarve.filters.carving.CarveResult`, padded with empty voxels so that
    the surface is closed."""

    occ = np.pad(result.occupancy, pad).astype(np.uint8)
    image = vtkImageData()
    image.SetDimensions(*occ.shape)
    image.SetSpacing(result.spacing, result.spacing, result.spacing)
    o = np.asarray(result.origin) - pad * result.spacing
    image.SetOrigin(*o)
    arr = numpy_to_vtk(np.ascontiguousarray(occ.transpose(2, 1, 0)).ravel(), deep=True)
    arr.SetName("Occupancy")
    image.GetPointData().SetScalars(arr)
    return image


def extract_surface(image, *, mode="continuous", smoothing_iterations=20, passband=0.1, array="Occupancy"):
    """Closed, outward-oriented triangle mesh of the occupancy image.

    Parameters
    ----------
    image : vtkImageData with a 0/1 point array ``array``.
    mode : ``continuous`` (vtkFlyingEdges3D at 0.5 of the occupancy: its points and
        triangles, by the compiled kernel of :mod:`.flying_edges` where built) or
        ``discrete`` (vtkDiscreteFlyingEdges3D of label 1).
    smoothing_iterations : vtkWindowedSincPolyDataFilter iterations (0: none); the
        windowed-sinc filter is a low-pass that does not shrink the part.
    passband : its pass band (0..2; smaller smooths more).

    Returns
    -------
    vtkPolyData of triangles with point ``Normals`` pointing outwards.
    """
    with vtk_threads():
        contour = _contour(image, mode, array)
    return _finish(contour, smoothing_iterations, passband)


def _contour(image, mode, array="Occupancy"):
    """The contour (vtkPolyData, points only) of a 0/1 occupancy image's point array
    ``array``: flying edges at 0.5 (``continuous``: VTK's filter's output, by the kernel
    of :mod:`.flying_edges` where built) or VTK's discrete flying edges of label 1
    (``discrete``)."""
    if mode not in ("continuous", "discrete"):
        msg = f"mode must be 'continuous' or 'discrete', got {mode!r}"
        raise InputError(msg)
    if mode == "continuous":
        return flying_edges(image, array, 0.5)
    contour = vtkDiscreteFlyingEdges3D()
    contour.SetValue(0, 1)
    contour.SetInputData(image)
    contour.ComputeNormalsOff()
    contour.ComputeGradientsOff()
    contour.ComputeScalarsOff()
    contour.SetInputArrayToProcess(0, 0, 0, vtkDataObject.FIELD_ASSOCIATION_POINTS, array)
    contour.Update()
    out = vtkPolyData()
    out.ShallowCopy(contour.GetOutput())
    return out


@contextmanager
def vtk_threads():
    """VTK's own threads for the surface filters (vtkSMPTools' ``STDThread`` backend) where
    VTK runs them on one (the default ``Sequential`` of the PyPI wheel and of ParaView
    5.11's VTK 9.2): flying edges and VTK's smoothing about twice as fast on two cores,
    their output the same on any number of threads (VTK 9.2's normals are not: they run
    on one, :func:`_vtk_point_normals`). Never over a backend chosen by the environment
    (``VTK_SMP_BACKEND_IN_USE``) or with ``THERMOCARVE_THREADS=1``. The previous backend
    is restored."""
    before = vtkSMPTools.GetBackend()
    threads = worker_count(64)
    new = before == "Sequential" and "VTK_SMP_BACKEND_IN_USE" not in os.environ and threads > 1
    if new and vtkSMPTools.SetBackend("STDThread"):
        vtkSMPTools.Initialize(threads)
        try:
            yield
        finally:
            vtkSMPTools.SetBackend(before)
    else:
        yield


@contextmanager
def _one_vtk_thread():
    """VTK's ``Sequential`` backend for the while (restored after)."""
    before = vtkSMPTools.GetBackend()
    if before == "Sequential" or not vtkSMPTools.SetBackend("Sequential"):
        yield
        return
    try:
        yield
    finally:
        vtkSMPTools.SetBackend(before)


def _finish(last, smoothing_iterations, passband):
    """Windowed-sinc smoothing, triangles and outward point normals of a contour (a
    vtkPolyData, or the algorithm that makes it)."""
    with vtk_threads():
        return _smooth_and_orient(last, smoothing_iterations, passband)


def _smooth_and_orient(last, smoothing_iterations, passband):
    """``last``: a contour (vtkPolyData) or the algorithm that makes it."""
    if isinstance(last, vtkPolyData):
        mesh = last
    else:
        last.Update()
        mesh = last.GetOutputDataObject(0)
    if smoothing_iterations and smoothing_iterations > 0:
        mesh = smooth_windowed_sinc(mesh, smoothing_iterations, passband)
    if not _triangles_only(mesh):
        tri = vtkTriangleFilter()
        tri.SetInputData(mesh)
        tri.Update()
        mesh = tri.GetOutput()
    # flying edges already orients every triangle consistently (outwards for a solid whose
    # inside is above the iso-value); the signed volume checks it instead of the far
    # costlier consistency traversal
    out = point_normals(mesh)
    if out.GetNumberOfPoints() and _signed_volume(out) < 0:
        rev = vtkReverseSense()
        rev.SetInputData(out)
        rev.ReverseCellsOn()
        rev.ReverseNormalsOn()
        rev.Update()
        out = rev.GetOutput()
    result = type(out)()
    result.ShallowCopy(out)
    return result


def _triangles_only(poly):
    """Whether a vtkPolyData's cells are all triangles (polygons of three points), and it
    has some."""
    n = poly.GetNumberOfPolys()
    return n > 0 and poly.GetNumberOfCells() == n and poly.GetPolys().GetNumberOfConnectivityIds() == 3 * n


def point_normals(poly, *, compiled=None):
    """Outward point ``Normals`` of a closed, consistently wound mesh: vtkPolyDataNormals
    with Splitting, Consistency and AutoOrientNormals off (each point's normal the
    normalised sum of its triangles' unit normals). A mesh of triangles is done by the
    compiled kernel where it is built and gives the running VTK's bits (its arithmetic
    changed in 9.3: which one is found once, on a small mesh, against VTK's own filter;
    where neither matches, VTK's filter is used); ``compiled=False``, or other cells:
    VTK's filter. Returns a new vtkPolyData (the input's points, cells and data, and
    the normals)."""
    lib = library() if compiled is None or compiled else None
    style = _normals_style() if lib is not None else None
    points = poly.GetPoints()
    if style is None or points is None or points.GetDataType() not in (VTK_FLOAT, VTK_DOUBLE) or not _triangles_only(poly):
        return _vtk_point_normals(poly)
    out = vtkPolyData()
    out.ShallowCopy(poly)
    normals = _point_normals_compiled(lib, vtk_to_numpy(points.GetData()), vtk_to_numpy(poly.GetPolys().GetConnectivityArray()), style)
    arr = numpy_to_vtk(normals, deep=True)
    arr.SetName("Normals")
    out.GetPointData().SetNormals(arr)
    return out


def _vtk_point_normals(poly):
    # VTK 9.2 adds a point's triangle normals in the order its threads reach them: one thread
    with _one_vtk_thread() if _vtk_version() < (9, 3) else nullcontext():
        return _vtk_point_normals_here(poly)


def _vtk_version():
    return vtkVersion.GetVTKMajorVersion(), vtkVersion.GetVTKMinorVersion()


def _vtk_point_normals_here(poly):
    normals = vtkPolyDataNormals()
    normals.SetInputData(poly)
    normals.ComputePointNormalsOn()
    normals.ComputeCellNormalsOff()
    normals.SplittingOff()
    normals.ConsistencyOff()
    normals.AutoOrientNormalsOff()
    normals.Update()
    out = vtkPolyData()
    out.ShallowCopy(normals.GetOutput())
    return out


def _point_normals_compiled(lib, x, connectivity, style):
    x = np.ascontiguousarray(x)
    tri = np.ascontiguousarray(connectivity, dtype=np.int64)
    out = np.empty((len(x), 3), dtype=np.float32)
    f32 = x.dtype == np.float32
    fn = lib.tc_point_normals_f32 if f32 else lib.tc_point_normals_f64
    x = x if f32 else x.astype(np.float64, copy=False)
    fn(len(x), len(tri) // 3, pointer(x, ctypes.c_float if f32 else ctypes.c_double), pointer(tri, ctypes.c_int64), int(style), pointer(out, ctypes.c_float))
    return out


@cache
def _normals_style():
    """Which arithmetic of vtkPolyDataNormals the running VTK has (0: VTK 9.3 and later, 1:
    VTK 9.2), found on a bumpy float32 sheet whose normals tell them apart; ``None`` where
    the kernel matches neither (VTK's filter is then used)."""
    rng = np.random.default_rng(11)
    n = 24
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    # (about the origin: the differences of coordinates of either sign are rounded in float)
    pts = np.column_stack([(i.ravel() - 11.3) * 0.37, (j.ravel() - 12.1) * 0.41, rng.normal(0, 0.3, n * n)]).astype(np.float32)
    a = (i[:-1, :-1] * n + j[:-1, :-1]).ravel()
    tris = np.concatenate([np.column_stack([a, a + n, a + n + 1]), np.column_stack([a, a + n + 1, a + 1])])
    sheet = vtkPolyData()
    points = vtkPoints()
    points.SetData(numpy_to_vtk(pts, deep=True))
    sheet.SetPoints(points)
    sheet.SetPolys(cell_array(tris))
    reference = vtk_to_numpy(_vtk_point_normals(sheet).GetPointData().GetNormals())
    lib = library()
    styles = [_point_normals_compiled(lib, pts, tris.ravel(), style) for style in (0, 1)]
    if np.array_equal(styles[0], styles[1]):
        return None  # (the sheet would not tell them apart)
    matches = [style for style in (0, 1) if np.array_equal(styles[style], reference)]
    return matches[0] if matches else None


def _sinc_filter(iterations, passband):
    smooth = vtkWindowedSincPolyDataFilter()
    smooth.SetNumberOfIterations(int(iterations))
    smooth.SetPassBand(float(passband))
    smooth.NormalizeCoordinatesOn()
    smooth.BoundarySmoothingOff()
    smooth.FeatureEdgeSmoothingOff()
    smooth.NonManifoldSmoothingOn()
    return smooth


def smooth_windowed_sinc(poly, iterations=20, passband=0.1, *, compiled=None):
    """VTK's windowed-sinc smoothing (vtkWindowedSincPolyDataFilter: a low-pass filter that
    does not shrink the part; ``NormalizeCoordinates`` and ``NonManifoldSmoothing`` on,
    ``BoundarySmoothing`` and ``FeatureEdgeSmoothing`` off) of a vtkPolyData.

    A mesh of triangles only (what flying edges gives) is smoothed by the compiled kernel
    where it is built: the VTK filter's stencils, coefficients (the running VTK's window
    function: Hamming before 9.3, Nuttall from 9.3) and arithmetic, to the bit, faster
    (on 93 k points 2.4x VTK 9.7's filter on one thread, 1.9x on two). Other meshes, or
    ``compiled=False``, go through VTK's filter.
    Returns a new vtkPolyData (the input's cells and point data, the smoothed points).
    """
    lib = library() if compiled is None or compiled else None
    points = poly.GetPoints()
    simple = lib is not None and iterations >= 1 and points is not None and points.GetDataType() in (VTK_FLOAT, VTK_DOUBLE) and _triangles_only(poly)
    simple = simple and poly.GetNumberOfPoints() < 2**31  # (the kernel's point ids are int32)
    if not simple:
        smooth = _sinc_filter(iterations, passband)
        smooth.SetInputData(poly)
        smooth.Update()
        out = vtkPolyData()
        out.ShallowCopy(smooth.GetOutput())
        return out
    x = _smooth_compiled(lib, poly, int(iterations), float(passband))
    out = vtkPolyData()
    out.CopyStructure(poly)
    out.GetPointData().PassData(poly.GetPointData())
    out.GetCellData().PassData(poly.GetCellData())
    new = vtkPoints()
    new.SetData(numpy_to_vtk(x, deep=True))
    out.SetPoints(new)
    return out


SMOOTH_POINTS_A_THREAD = 20_000  # a mesh's points from which its smoothing passes take a second thread (and so on)


def _smooth_compiled(lib, poly, iterations, passband):
    """The smoothed points ((N, 3), the points' own type) of a triangle-only vtkPolyData
    by the kernels: the stencils, the coefficients, the normalisation into the unit cube
    about the bounds' centre (``NormalizeCoordinates``), Taubin's three-term recurrence
    (the point ranges side by side on a few threads; each pass needs the last one whole)
    and back."""
    x = vtk_to_numpy(poly.GetPoints().GetData())
    dtype, ct = x.dtype, (ctypes.c_float if x.dtype == np.float32 else ctypes.c_double)
    tri = np.ascontiguousarray(vtk_to_numpy(poly.GetPolys().GetConnectivityArray()), dtype=np.int64)
    n = len(x)
    i64, dp, u8 = ctypes.c_int64, ctypes.c_double, ctypes.c_uint8
    offsets, edges, count = np.empty(n + 1, dtype=np.int64), np.empty(2 * len(tri), dtype=np.int64), np.empty(n, dtype=np.uint8)
    ids, reps, runs = np.empty(len(edges), dtype=np.int32), np.empty(len(edges), dtype=np.uint8), np.empty(n, dtype=np.uint8)
    if lib.tc_sinc_edges(n, len(tri) // 3, pointer(tri, i64), pointer(offsets, i64), pointer(edges, i64)) != 0:
        raise MemoryError("the smoothing kernel could not allocate its edge lists")
    c = np.empty(iterations + 1)
    lib.tc_sinc_coefficients(iterations, passband, _window_function(), pointer(c, dp))
    centre, length = np.array(poly.GetCenter(), dtype=np.float64), float(poly.GetLength())
    x0 = ((x.astype(np.float64) - centre) / length).astype(dtype)
    x1, x2, s3 = (np.empty_like(x0) for _ in range(3))
    step = lib.tc_sinc_pass_f32 if dtype == np.float32 else lib.tc_sinc_pass_f64
    p_offsets, p_count = pointer(offsets, i64), pointer(count, u8)
    p_runs = (pointer(ids, ctypes.c_int32), pointer(reps, u8), pointer(runs, u8))  # the stencils as runs of one id
    stencil = (p_offsets, pointer(edges, i64), p_count, *p_runs)  # what the classification writes
    passes = (p_offsets, *p_runs, p_count)  # what the passes read
    ranges = _ranges(n, worker_count(max(1, n // SMOOTH_POINTS_A_THREAD)))
    with ThreadPoolExecutor(len(ranges)) if len(ranges) > 1 else nullcontext() as pool:

        def side_by_side(fn, calls):  # (the kernels release Python's lock)
            if pool is None:
                fn(*calls[0])
            else:
                list(pool.map(lambda call: fn(*call), calls))

        xd = np.ascontiguousarray(x, dtype=np.float64)
        side_by_side(lib.tc_sinc_classify, [(lo, hi, pointer(xd, dp), math.cos(math.radians(15.0)), *stencil) for lo, hi in ranges])

        def one_pass(first, ca, cb, a, b, out):
            side_by_side(step, [(lo, hi, *passes, first, ca, cb, pointer(a, ct), pointer(b, ct), pointer(out, ct), pointer(s3, ct)) for lo, hi in ranges])

        one_pass(1, c[0], c[1], x0, x1, x2)
        bufs = [x0, x1, x2]
        for it in range(2, iterations + 1):
            one_pass(0, c[it], 0.0, *bufs)
            bufs = bufs[1:] + bufs[:1]
    return (s3.astype(np.float64) * length + centre).astype(dtype)


def _ranges(n, parts):
    """``parts`` ranges ``(lo, hi)`` of about equal length covering ``range(n)``."""
    cuts = np.linspace(0, n, parts + 1).astype(np.int64)
    return [(int(a), int(b)) for a, b in zip(cuts[:-1], cuts[1:])]


@cache
def _window_function():
    """The running VTK's window of the windowed-sinc filter (VTK's numbering: 0 Nuttall,
    the default from 9.3; 3 Hamming, the only one before)."""
    smooth = vtkWindowedSincPolyDataFilter()
    return int(smooth.GetWindowFunction()) if hasattr(smooth, "GetWindowFunction") else 3


def band_surface(result, *, mode="continuous", smoothing_iterations=20, passband=0.1, brick=32, progress=None):
    """The surface of a sparse carving (:class:`~thermocarve.filters.carving.CarveResult`
    with ``cubes``), extracted from its boundary band only: the finest grid is cut into
    bricks of ``brick`` voxels a side; a brick whose voxels (and the first layer of its
    upper neighbours) are all occupied or all empty holds no surface and is never built;
    each other brick is expanded densely on its own, contoured by flying edges (VTK's
    filter's output, :mod:`.flying_edges`) in the grid's own index space, and the pieces
    are merged (points on the bricks' shared faces are identical, so the merge is
    exact). The result equals
    :func:`extract_surface` of the dense occupancy (the same triangles), at a memory that
    follows the surface: one brick at a time, never the finest grid.
    """
    if mode not in ("continuous", "discrete"):
        msg = f"mode must be 'continuous' or 'discrete', got {mode!r}"
        raise InputError(msg)
    if result.cubes is None:
        msg = "band_surface needs the carving's cubes (octree_carve(..., dense=False))"
        raise InputError(msg)
    bricks = BrickGrid(result.cubes, result.level, brick)
    # the kernel's pieces as arrays (no VTK objects a brick), appended as vtkAppendPolyData
    # appends VTK's filters' pieces
    contour_arrays = arrays_contourer() if mode == "continuous" else None
    pieces = []
    todo = bricks.surface_bricks()
    for done, b in enumerate(todo):
        block = np.ascontiguousarray(bricks.region(b).transpose(2, 1, 0))
        lo = np.asarray(b) * bricks.size
        if contour_arrays is not None:
            piece = contour_arrays(block, 0.5, lo)
            if len(piece[1]):
                pieces.append(piece)
        else:
            piece = _contour(volume_image(block, lo=tuple(int(x) for x in lo)), mode)
            if piece.GetNumberOfCells():
                pieces.append(piece)
        if progress is not None and (done + 1) % 64 == 0:
            progress(done + 1, len(todo))
    if not pieces:
        return vtkPolyData()
    merge = vtkStaticCleanPolyData()
    if contour_arrays is not None:
        starts = np.cumsum([0] + [len(p) for p, _ in pieces[:-1]])
        merge.SetInputData(contour_polydata(np.concatenate([p for p, _ in pieces]), np.concatenate([t + s for (_, t), s in zip(pieces, starts)])))
    else:
        append = vtkAppendPolyData()
        for piece in pieces:
            append.AddInputData(piece)
        merge.SetInputConnection(append.GetOutputPort())
    merge.ToleranceIsAbsoluteOn()
    merge.SetAbsoluteTolerance(0.0)
    merge.ConvertLinesToPointsOff()
    merge.ConvertPolysToLinesOff()
    merge.ConvertStripsToPolysOff()
    # from index space to the world: voxel (i, j, k) has its centre at cube_origin + (ijk + 0.5) * spacing
    transform = vtkTransform()
    o = result.cube_origin + 0.5 * result.spacing
    transform.Translate(*o)
    transform.Scale(result.spacing, result.spacing, result.spacing)
    place = vtkTransformFilter()
    place.SetTransform(transform)
    place.SetInputConnection(merge.GetOutputPort())
    return _finish(place, smoothing_iterations, passband)


class BrickGrid:
    """The kept cubes of a sparse carving sorted into bricks of ``size`` finest voxels a
    side (``size`` a power of two): per brick its occupied-voxel count (full, empty or
    mixed), and for a mixed brick its cubes, expanded on demand."""

    def __init__(self, cubes, max_level, size=32):
        size = int(size)
        if size < 2 or size & (size - 1):
            msg = f"the brick size must be a power of two >= 2, got {size}"
            raise InputError(msg)
        self.max_level = int(max_level)
        self.size = min(size, 2**self.max_level)
        self.brick_level = self.max_level - int(np.log2(self.size))
        nb = 2**self.brick_level
        self.nb = nb
        count = np.zeros((nb, nb, nb), dtype=np.int64)
        self.fine = {}  # brick id -> [(level, ijk local to the brick's level grid)]
        for level, c in cubes:
            c = np.asarray(c, dtype=np.int64)
            if not len(c):
                continue
            if level <= self.brick_level:
                k = 2 ** (self.brick_level - level)  # bricks a side of one cube
                r = np.arange(k)
                block = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
                for chunk in range(0, len(c), max(1, 1_000_000 // k**3)):
                    p = (c[chunk : chunk + max(1, 1_000_000 // k**3)][:, None, :] * k + block[None]).reshape(-1, 3)
                    count[p[:, 0], p[:, 1], p[:, 2]] = self.size**3
                continue
            shift = level - self.brick_level
            owner = c >> shift
            np.add.at(count, (owner[:, 0], owner[:, 1], owner[:, 2]), 8 ** (self.max_level - level))
            ids = (owner[:, 0] * nb + owner[:, 1]) * nb + owner[:, 2]
            order = np.argsort(ids, kind="stable")
            ids, local = ids[order], c[order] - (owner[order] << shift)
            starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
            ends = np.r_[starts[1:], len(ids)]
            for s_, e_ in zip(starts, ends):
                self.fine.setdefault(int(ids[s_]), []).append((level, local[s_:e_]))
        self.count = count
        self.full = count == self.size**3
        self._cache = {}

    def state(self, b):
        """0 empty, 1 full, 2 mixed; bricks outside the grid are empty."""
        i, j, k = b
        if min(b) < 0 or max(b) >= self.nb:
            return 0
        c = self.count[i, j, k]
        return 0 if c == 0 else (1 if c == self.size**3 else 2)

    def surface_bricks(self):
        """The bricks (i, j, k), from -1 (the empty layer below the grid) to nb - 1, whose
        region (the brick and the first voxel layer of its upper neighbours) is not of
        one value: only they hold surface."""
        nb = self.nb
        state = np.zeros((nb + 2,) * 3, dtype=np.int8)  # index 0 and nb + 1: empty layers around the grid
        state[1:-1, 1:-1, 1:-1] = np.where(self.count == 0, 0, np.where(self.full, 1, 2))
        base = state[:-1, :-1, :-1]
        uniform = base != 2
        for d in ((1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, 0, 1), (0, 1, 1), (1, 1, 1)):
            uniform &= state[d[0] : d[0] + nb + 1, d[1] : d[1] + nb + 1, d[2] : d[2] + nb + 1] == base
        return [tuple(int(x) - 1 for x in b) for b in np.argwhere(~uniform)]

    def block(self, b):
        """The brick's occupancy (size, size, size) uint8."""
        state = self.state(b)
        if state != 2:
            return np.full((self.size,) * 3, state, dtype=np.uint8)
        key = tuple(b)
        if key in self._cache:
            return self._cache[key]
        i, j, k = b
        grid = np.zeros((1, 1, 1), dtype=np.uint8)
        levels = dict()
        for level, local in self.fine.get((i * self.nb + j) * self.nb + k, []):
            levels.setdefault(level, []).append(local)
        for level in range(self.brick_level + 1, self.max_level + 1):
            grid = grid.repeat(2, axis=0).repeat(2, axis=1).repeat(2, axis=2)
            for local in levels.get(level, []):
                grid[local[:, 0], local[:, 1], local[:, 2]] = 1
        if len(self._cache) > 4096:
            self._cache.clear()
        self._cache[key] = grid
        return grid

    def region(self, b):
        """The voxels ``b * size .. b * size + size`` (size + 1 a side) uint8: the brick
        and the first layer of its upper neighbours."""
        s = self.size
        out = np.empty((s + 1,) * 3, dtype=np.uint8)
        i, j, k = b
        for di in (0, 1):
            for dj in (0, 1):
                for dk in (0, 1):
                    blk = self.block((i + di, j + dj, k + dk))
                    out[di * s : s + 1 if di else s, dj * s : s + 1 if dj else s, dk * s : s + 1 if dk else s] = blk[
                        : 1 if di else s, : 1 if dj else s, : 1 if dk else s]
        return out


def _signed_volume(poly):
    """Signed volume of a closed triangle mesh: positive when its triangles wind outwards
    (the compiled kernel, or its numpy reference: the same sum of a . (b x c) / 6 in
    another order)."""
    pts, tris = polydata_arrays(poly)
    lib = library()
    if lib is not None:
        return float(lib.tc_signed_volume(len(tris), pointer(pts, ctypes.c_double), pointer(np.ascontiguousarray(tris), ctypes.c_int64)))
    a, b, c = pts[tris[:, 0]], pts[tris[:, 1]], pts[tris[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def clean_mesh(points, triangles, *, min_component_fraction=0.01, close_holes=True, face_budget=None):
    """pymeshlab clean-up: drop components with fewer than ``min_component_fraction`` of
    the faces, close holes, and decimate to ``face_budget`` faces (quadric edge collapse).

    Returns ``(points (N, 3), triangles (M, 3))``. pymeshlab is imported here only
    (its Qt clashes with ParaView's GUI when imported early).
    """
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=np.asarray(points, dtype=np.float64), face_matrix=np.asarray(triangles, dtype=np.int32)))
    n_faces = ms.current_mesh().face_number()
    if min_component_fraction and min_component_fraction > 0:
        ms.meshing_remove_connected_component_by_face_number(mincomponentsize=max(1, int(min_component_fraction * n_faces)))
    ms.meshing_remove_unreferenced_vertices()
    if close_holes:
        ms.meshing_close_holes(maxholesize=1000)
    if face_budget and ms.current_mesh().face_number() > face_budget:
        ms.meshing_decimation_quadric_edge_collapse(targetfacenum=int(face_budget), preservenormal=True, preservetopology=True, planarquadric=True)
    m = ms.current_mesh()
    return np.asarray(m.vertex_matrix(), dtype=np.float64), np.asarray(m.face_matrix(), dtype=np.int64)


def mesh_volume_area(poly):
    """(volume, area) of a closed triangle mesh: the compiled sums of a . (b x c) / 6 and
    of the triangles' areas, or vtkMassProperties (their reference, to rounding; it takes
    30-40 ms for the 200 k triangles of a level-8 surface, the kernels 1-2 ms)."""
    lib = library()
    n = poly.GetNumberOfCells()
    if lib is not None and n and n == poly.GetNumberOfPolys() and poly.GetPolys().IsHomogeneous() == 3:
        pts, tris = polydata_arrays(poly)
        tp, dp = pointer(np.ascontiguousarray(tris), ctypes.c_int64), pointer(np.ascontiguousarray(pts), ctypes.c_double)
        return abs(float(lib.tc_signed_volume(len(tris), dp, tp))), float(lib.tc_mesh_area(len(tris), dp, tp))
    mp = vtkMassProperties()
    mp.SetInputData(poly)
    mp.Update()
    return float(mp.GetVolume()), float(mp.GetSurfaceArea())
