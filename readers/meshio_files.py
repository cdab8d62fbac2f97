"""Every other mesh format that meshio reads (Abaqus .inp, Gmsh .msh, MED, XDMF, CGNS,
Nastran, STL, PLY, OBJ, ...), converted by pyvista's ``from_meshio`` (point and cell
data kept). meshio is an optional extra."""
from __future__ import annotations

from vtkmodules.vtkCommonDataModel import vtkUnstructuredGrid

from ..vtkglue.arrays import import_pyvista
from .errors import ReadError

__all__ = ["read_meshio", "meshio_extensions"]

# read by ThermoCarve's own readers, or not meshes
_NOT_HERE = {".vtk", ".vtu", ".e", ".exo", ".ex2", ".svg", ".wkt"}
# meshio's own table, when meshio is not installed (meshio 5.3)
_FALLBACK = (".msh", ".f3grid", ".mdpa", ".ply", ".stl", ".xdmf", ".xmf", ".cgns", ".h5m", ".inp", ".avs", ".hmf", ".med", ".mesh",
             ".meshb", ".bdf", ".fem", ".nas", ".vol", ".obj", ".off", ".post", ".dato", ".su2", ".dat", ".tec", ".ele", ".node", ".ugrid")


def meshio_extensions():
    """The file extensions meshio reads (its own ``extension_to_filetypes``), less those
    that ThermoCarve reads itself."""
    try:
        import meshio
    except ImportError:
        return _FALLBACK
    return tuple(e for e in meshio.extension_to_filetypes if e not in _NOT_HERE and "." not in e[1:])


def read_meshio(path, step=None):
    """A mesh through meshio as ``(vtkUnstructuredGrid, times, index)``: one step."""
    try:
        import meshio
    except ImportError as exc:
        msg = f"{path}: this format is read through meshio: pip install meshio"
        raise ReadError(msg) from exc
    try:
        mesh = meshio.read(str(path))
    except Exception as exc:
        msg = f"{path}: meshio could not read this file: {exc}"
        raise ReadError(msg) from exc
    pv = import_pyvista()
    try:
        converted = pv.from_meshio(mesh)
    except Exception as exc:
        msg = f"{path}: meshio read the file, but its cells could not be converted: {exc}"
        raise ReadError(msg) from exc
    grid = vtkUnstructuredGrid()
    grid.ShallowCopy(converted)
    return grid, [], 0
