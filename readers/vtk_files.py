"""VTK's own files (.vtu .vtp .vtk .pvtu) through VTK's readers."""
from __future__ import annotations

from pathlib import Path

from vtkmodules.vtkIOLegacy import vtkDataSetReader
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader, vtkXMLPUnstructuredGridReader, vtkXMLUnstructuredGridReader

from .errors import ReadError
from .vtk_support import quiet_update

__all__ = ["read_vtk_dataset", "read_vtk", "VTK_EXTENSIONS"]


VTK_EXTENSIONS = (".vtu", ".vtp", ".vtk", ".pvtu")


def read_vtk_dataset(path):
    path = Path(path)
    if not path.is_file():
        msg = f"{path}: no such file"
        raise ReadError(msg)
    ext = path.suffix.lower()
    readers = {".vtu": vtkXMLUnstructuredGridReader, ".vtp": vtkXMLPolyDataReader, ".pvtu": vtkXMLPUnstructuredGridReader, ".vtk": vtkDataSetReader}
    if ext not in readers:
        msg = f"{path}: not a VTK file ({', '.join(VTK_EXTENSIONS)})"
        raise ReadError(msg)
    head = path.read_bytes()[:256]
    if ext == ".vtk" and not head.startswith(b"# vtk DataFile"):
        msg = f"{path}: not a legacy VTK file (no '# vtk DataFile' header)"
        raise ReadError(msg)
    if ext != ".vtk" and b"<VTKFile" not in head and b"<?xml" not in head:
        msg = f"{path}: not a VTK XML file"
        raise ReadError(msg)
    reader = readers[ext]()
    reader.SetFileName(str(path))
    out = quiet_update(reader, path)
    if out is None or out.GetNumberOfPoints() == 0:
        msg = f"{path}: no points could be read (truncated or corrupted file?)"
        raise ReadError(msg)
    result = out.NewInstance()
    result.ShallowCopy(out)
    return result


def read_vtk(path, step=None):
    """A VTK file as ``(dataset, times, index)``: one step, no times."""
    return read_vtk_dataset(path), [], 0
