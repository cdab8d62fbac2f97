"""Occupancy to surface: VTK's flying edges, windowed-sinc smoothing, normals, and an
optional pymeshlab clean-up. This stage is VTK by nature (it is VTK's algorithms);
:func:`occupancy_image` and :func:`extract_surface` take and give VTK objects.
"""
from __future__ import annotations

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk
from vtkmodules.vtkCommonDataModel import vtkDataObject, vtkImageData
from vtkmodules.vtkFiltersCore import (
    vtkFlyingEdges3D,
    vtkMassProperties,
    vtkPolyDataNormals,
    vtkReverseSense,
    vtkTriangleFilter,
    vtkWindowedSincPolyDataFilter,
)
from vtkmodules.vtkFiltersGeneral import vtkDiscreteFlyingEdges3D

from thermocarve.vtkglue.arrays import polydata_arrays

from ..errors import InputError

__all__ = ["occupancy_image", "extract_surface", "clean_mesh", "mesh_volume_area"]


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
    mode : ``continuous`` (vtkFlyingEdges3D at 0.5 of the occupancy) or ``discrete``
        (vtkDiscreteFlyingEdges3D of label 1).
    smoothing_iterations : vtkWindowedSincPolyDataFilter iterations (0: none); the
        windowed-sinc filter is a low-pass that does not shrink the part.
    passband : its pass band (0..2; smaller smooths more).

    Returns
    -------
    vtkPolyData of triangles with point ``Normals`` pointing outwards.
    """

    if mode not in ("continuous", "discrete"):
        msg = f"mode must be 'continuous' or 'discrete', got {mode!r}"
        raise InputError(msg)
    if mode == "continuous":
        contour = vtkFlyingEdges3D()
        contour.SetValue(0, 0.5)
    else:
        contour = vtkDiscreteFlyingEdges3D()
        contour.SetValue(0, 1)
    contour.SetInputData(image)
    contour.SetInputArrayToProcess(0, 0, 0, vtkDataObject.FIELD_ASSOCIATION_POINTS, array)
    contour.ComputeNormalsOff()
    contour.ComputeGradientsOff()
    contour.ComputeScalarsOff()
    last = contour
    if smoothing_iterations and smoothing_iterations > 0:
        smooth = vtkWindowedSincPolyDataFilter()
        smooth.SetInputConnection(last.GetOutputPort())
        smooth.SetNumberOfIterations(int(smoothing_iterations))
        smooth.SetPassBand(float(passband))
        smooth.NormalizeCoordinatesOn()
        smooth.BoundarySmoothingOff()
        smooth.FeatureEdgeSmoothingOff()
        smooth.NonManifoldSmoothingOn()
        last = smooth
    tri = vtkTriangleFilter()
    tri.SetInputConnection(last.GetOutputPort())
    normals = vtkPolyDataNormals()
    normals.SetInputConnection(tri.GetOutputPort())
    normals.ComputePointNormalsOn()
    normals.ComputeCellNormalsOff()
    normals.SplittingOff()
    # flying edges already orients every triangle consistently (outwards for a solid whose
    # inside is above the iso-value); the signed volume checks it instead of the far
    # costlier consistency traversal
    normals.ConsistencyOff()
    normals.AutoOrientNormalsOff()
    normals.Update()
    out = normals.GetOutput()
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


def _signed_volume(poly):
    """Signed volume of a closed triangle mesh: positive when its triangles wind outwards."""

    pts, tris = polydata_arrays(poly)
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
    """(volume, area) of a closed triangle mesh (vtkMassProperties)."""

    mp = vtkMassProperties()
    mp.SetInputData(poly)
    mp.Update()
    return float(mp.GetVolume()), float(mp.GetSurfaceArea())
