"""The whole reconstruction as one VTK pipeline, and :func:`reconstruct` that runs it:
scan -> silhouettes -> octree carving -> surface -> fusion."""
from __future__ import annotations

import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkCommonExecutionModel import vtkTrivialProducer
from vtkmodules.vtkFiltersCore import vtkReverseSense
from vtkmodules.vtkIOXML import vtkXMLHyperTreeGridWriter, vtkXMLPolyDataWriter

from ..errors import InputError
from ..jsonio import write_json
from ..outputs import check_outputs
from ..scan import Scan, load_scan
from ..vtkglue.views import get_field, get_json, scan_multiblock
from .reconstruction_algorithms import FusionFilter, OctreeCarvingFilter, SilhouetteFilter, SurfaceFilter
from .surface import mesh_volume_area

__all__ = ["ReconstructionPipeline", "reconstruct", "reconstruct_to_file", "write_polydata", "write_hyper_tree_grid", "mirror_to_user_frame"]


@dataclass
class ReconstructionPipeline:
    """The connected VTK algorithms of one reconstruction (inspect or change any stage)."""

    source: object
    silhouettes: SilhouetteFilter
    carving: OctreeCarvingFilter
    surface: SurfaceFilter
    fusion: FusionFilter
    stages: list = field(default_factory=list)

    @classmethod
    def build(cls, source, *, level=8, tolerance=1, outside_image="auto", silhouette_method="auto", silhouette_options=None,
              smoothing_iterations=20, cleanup=False, face_budget=0, min_cosine=0.1, border_margin=2.0, silhouette_margin=1.5,
              depth_tolerance=0.0, bounds=None, cooling="auto", reference="first", surface="none", reflected=None,
              carving_output="auto"):
        sil = SilhouetteFilter()
        sil.SetInputConnection(source.GetOutputPort())
        sil.SetMethod(silhouette_method)
        for key, value in (silhouette_options or {}).items():
            setter = "Set" + "".join(part.capitalize() for part in key.split("_"))
            if not hasattr(sil, setter):
                msg = f"unknown silhouette option {key!r}"
                raise InputError(msg)
            getattr(sil, setter)(value)
        carve = OctreeCarvingFilter()
        carve.SetInputConnection(sil.GetOutputPort())
        carve.SetMaxLevel(level)
        carve.SetTolerance(tolerance)
        carve.SetOutsideImage(outside_image)
        carve.SetOutputType(carving_output)
        if bounds is not None:
            carve.SetBounds(*bounds)
        surf = SurfaceFilter()
        surf.SetInputConnection(carve.GetOutputPort())
        surf.SetSmoothingIterations(smoothing_iterations)
        surf.SetCleanup(cleanup)
        surf.SetFaceBudget(face_budget)
        fus = FusionFilter()
        fus.SetInputConnection(0, surf.GetOutputPort())
        fus.SetInputConnection(1, sil.GetOutputPort())
        fus.SetMinCosine(min_cosine)
        fus.SetBorderMargin(border_margin)
        fus.SetSilhouetteMargin(silhouette_margin)
        fus.SetDepthTolerance(depth_tolerance)
        fus.SetCooling(cooling)
        fus.SetReference(reference)
        fus.SetSurface(surface, reflected)
        return cls(source, sil, carve, surf, fus, [("silhouettes", sil), ("carving", carve), ("surface", surf), ("fusion", fus)])


def _run(alg):
    alg.quiet = True
    alg.Update()
    if alg.last_error is not None:
        raise alg.last_error

    for w in getattr(alg, "caught_warnings", []):
        warnings.warn(w, type(w) if isinstance(w, Warning) else UserWarning, stacklevel=3)


TIMINGS = ("read", "silhouettes", "carving", "surface", "fusion", "cooling", "total")  # summary["timings"], seconds


def reconstruct(scan, *, level=8, progress=None, multiblock=None, _keep_octree=False, **options):
    """Reconstruct a scan: silhouettes, octree carving, surface, vertex fusion.

    Parameters
    ----------
    scan : a :class:`~thermocarve.scan.Scan` or a scan folder / ``scan.json``.
    level : octree depth (``2**level`` voxels along the bounds' longest side).
    progress : callable ``progress(stage_index, 4)``.
    multiblock : the scan's views already read (:func:`~thermocarve.vtkglue.views.scan_multiblock`),
        so that a caller that needs them too decodes the frames once.
    options : passed to :meth:`ReconstructionPipeline.build` (``tolerance``,
        ``outside_image``, ``silhouette_method``, ``min_cosine``, ``cooling``
        (``"auto"``, ``"off"`` or a time constant in s: the fused temperatures brought to
        the ``reference`` time, ``"first"`` shot or ``"mid"``-scan), ...).

    Returns
    -------
    ``(mesh, summary)``: the fused vtkPolyData and a dict with ``timings`` (seconds:
    read, silhouettes, carving, surface, fusion (visibility and sampling), cooling (the
    fit that brings the temperatures to one time), total), ``volume``, ``area``, ``n_points``,
    ``observed_fraction``, ``level``, ``views`` (per-view silhouette statistics) and
    ``carving_stats``.
    """
    t_start = time.perf_counter()
    if not isinstance(scan, Scan):
        scan = load_scan(scan)
    if not scan.views:
        msg = "the scan has no views"
        raise InputError(msg)
    t0 = time.perf_counter()
    mb = scan_multiblock(scan) if multiblock is None else multiblock
    t_read = time.perf_counter() - t0
    source = vtkTrivialProducer()
    source.SetOutput(mb)
    if "surface" not in options and scan.environment.get("surface", "none") != "none":
        # the scan's surface class: each observation corrected for its viewing angle
        options = {**options, "surface": scan.environment["surface"], "reflected": float(scan.environment["reflected"])}
    pipe = ReconstructionPipeline.build(source, level=level, **options)
    timings = {"read": t_read}
    stages = pipe.stages
    thermal = any(scan.modality(v) == "thermal" for v in scan.views)
    if not thermal:
        warnings.warn("the scan has no thermal views: the mesh is reconstructed without temperatures (with the views' colour, "
                      "point array Color)", UserWarning, stacklevel=2)
    for i, (name, alg) in enumerate(stages):
        t0 = time.perf_counter()
        _run(alg)
        timings[name] = time.perf_counter() - t0
        if progress is not None:
            progress(i + 1, len(pipe.stages))
    timings["total"] = time.perf_counter() - t_start
    mesh = stages[-1][1].GetOutputDataObject(0)
    cooling = get_json(mesh.GetFieldData(), "Cooling", None) if thermal else None
    # the fusion filter's cooling fit, given apart: "fusion" is the visibility and the sampling
    timings["cooling"] = float((cooling or {}).get("fit_s", 0.0))
    timings["fusion"] = max(timings["fusion"] - timings["cooling"], 0.0)
    timings = {k: timings[k] for k in TIMINGS}
    occupancy = pipe.carving.GetOutputDataObject(0)
    rows = get_field(occupancy.GetFieldData(), "CarvingStats", np.zeros(0)).reshape(-1, 5)
    carving_stats = [dict(zip(("level", "tested", "outside", "inside", "ambiguous"), (int(x) for x in row))) for row in rows]
    volume, area = mesh_volume_area(mesh)
    observed = vtk_to_numpy(mesh.GetPointData().GetArray("Observed")).astype(bool)
    if thermal:
        temps = vtk_to_numpy(mesh.GetPointData().GetArray("Temperature"))
    else:
        temps = np.full(mesh.GetNumberOfPoints(), np.nan)
    summary = {
        "scan": scan.name,
        "timings": timings,
        "volume": volume,
        "area": area,
        "n_points": int(mesh.GetNumberOfPoints()),
        "n_triangles": int(mesh.GetNumberOfCells()),
        "observed_fraction": float(observed.mean()) if observed.size else 0.0,
        "temperature": {
            "min": float(np.nanmin(temps)) if thermal and observed.any() else None,
            "max": float(np.nanmax(temps)) if thermal and observed.any() else None,
            "mean": float(np.nanmean(temps)) if thermal and observed.any() else None,
        },
        "fused": "temperature" if thermal else "colour",
        "level": int(level),
        "voxel_size": float(get_field(occupancy.GetFieldData(), "VoxelSize")[0]),
        "carving_output": occupancy.GetClassName(),
        "carved_volume": float(get_field(occupancy.GetFieldData(), "CarvedVolume")[0]),
        "length_unit": scan.units.get("length", "mm"),
        "views": get_json(pipe.silhouettes.GetOutputDataObject(0).GetFieldData(), "SilhouetteStats", []),
        "carving_stats": carving_stats,
        "cooling": cooling,
    }
    if _keep_octree:
        summary["_octree"] = occupancy
    result_mesh = type(mesh)()
    result_mesh.ShallowCopy(mesh)
    return result_mesh, summary


def write_hyper_tree_grid(grid, path):
    """Write a vtkHyperTreeGrid (``.htg``) as :func:`write_polydata` writes a mesh."""
    writer = vtkXMLHyperTreeGridWriter()
    writer.SetDataModeToAppended()
    return _write_whole(writer, grid, path, "the octree")


def mirror_to_user_frame(mesh):
    """A mesh of a scan worked on mirrored (P matrices of the other handedness) given back
    in the user's frame: z negated in the points and the normals, the
    triangles' order reversed so that they face outwards again."""
    out = type(mesh)()
    out.DeepCopy(mesh)
    pts = vtk_to_numpy(out.GetPoints().GetData())
    pts[:, 2] *= -1.0
    out.GetPoints().Modified()
    normals = out.GetPointData().GetNormals()  # the one vector array (Color is not a vector)
    if normals is not None:
        vtk_to_numpy(normals)[:, 2] *= -1.0
        normals.Modified()
    rev = vtkReverseSense()
    rev.SetInputData(out)
    rev.ReverseCellsOn()
    rev.ReverseNormalsOff()
    rev.Update()
    result = type(mesh)()
    result.ShallowCopy(rev.GetOutput())
    return result


def write_polydata(mesh, path):
    """Write a ``.vtp`` under a temporary name beside ``path``, then rename it: a run
    killed while writing leaves the previous file (or none), never a truncated one."""
    writer = vtkXMLPolyDataWriter()
    writer.SetDataModeToBinary()
    writer.SetCompressorTypeToLZ4()  # several times faster to write than zlib, a little larger
    return _write_whole(writer, mesh, path, "the mesh")


def _write_whole(writer, data, path, what):
    """``writer`` writes ``data`` under a temporary name beside ``path``, flushed to disk,
    then renamed to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    writer.SetFileName(str(tmp))
    writer.SetInputData(data)
    if writer.Write() != 1:
        tmp.unlink(missing_ok=True)
        msg = f"{path}: could not write {what}"
        raise OSError(msg)
    with open(tmp, "rb") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return path


def reconstruct_to_file(scan, out_path, *, summary_path=None, octree_path=None, progress=None, **options):
    """Run :func:`reconstruct` and write the fused mesh (``.vtp``), the summary JSON and,
    with ``octree_path``, the carved octree as a hyper tree grid (``.htg``, ParaView's
    octree); none may be one of the scan's own files, nor two of them one file."""
    if not isinstance(scan, Scan):
        scan = load_scan(scan)
    inputs = {"the scan's scan.json": scan.root / "scan.json"}
    for v in scan.views:
        inputs[f"frame {v.image}"] = scan.root / v.image
        if v.mask:
            inputs[f"mask {v.mask}"] = scan.root / v.mask
    check_outputs(inputs=inputs, files={"the mesh": out_path, "the summary": summary_path, "the octree": octree_path})
    if octree_path is not None:
        if Path(octree_path).suffix.lower() != ".htg":
            msg = f"the octree file must end in .htg, got {octree_path}"
            raise InputError(msg)
        options = {**options, "carving_output": "hypertreegrid"}
    mesh, summary = reconstruct(scan, progress=progress, _keep_octree=octree_path is not None, **options)
    octree = summary.pop("_octree", None)
    world = scan.extra.get("world") or {}
    if world.get("mirrored"):
        mesh = mirror_to_user_frame(mesh)
        summary["world"] = dict(world, output="the mesh is in the views' own (mirrored) frame, its triangles turned to face outwards")
    write_polydata(mesh, out_path)
    summary["output"] = str(out_path)
    if octree is not None:
        write_hyper_tree_grid(octree, octree_path)
        summary["octree"] = str(octree_path)
    if summary_path is not None:
        write_json(summary_path, summary)
    return summary
