"""FEA results in VTK's own formats (.vtu .vtp .vtk .pvtu), with the canonical array
names: ``PredictedTemperature`` (°C), ``EffectivePlasticStrain``, ``Thickness``."""
from __future__ import annotations

from pathlib import Path

from .rigs import ReadError

__all__ = ["read_vtk_dataset", "read_fea", "FEA_EXTENSIONS"]

FEA_EXTENSIONS = (".vtu", ".vtp", ".vtk", ".pvtu")


def read_vtk_dataset(path):
    from vtkmodules.vtkIOLegacy import vtkDataSetReader
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader, vtkXMLPUnstructuredGridReader, vtkXMLUnstructuredGridReader

    path = Path(path)
    if not path.is_file():
        msg = f"{path}: no such file"
        raise ReadError(msg)
    ext = path.suffix.lower()
    readers = {".vtu": vtkXMLUnstructuredGridReader, ".vtp": vtkXMLPolyDataReader, ".pvtu": vtkXMLPUnstructuredGridReader, ".vtk": vtkDataSetReader}
    if ext not in readers:
        msg = f"{path}: not a VTK file ({', '.join(FEA_EXTENSIONS)})"
        raise ReadError(msg)
    reader = readers[ext]()
    if ext != ".vtk" and not reader.CanReadFile(str(path)):
        msg = f"{path}: not a readable {ext} file"
        raise ReadError(msg)
    reader.SetFileName(str(path))
    reader.Update()
    out = reader.GetOutput()
    if out is None or out.GetNumberOfPoints() == 0:
        msg = f"{path}: no points could be read"
        raise ReadError(msg)
    result = out.NewInstance()
    result.ShallowCopy(out)
    return result


def read_fea(path):
    """An FEA result as a VTK dataset; the canonical arrays are added where the file names
    them differently (``equivalent plastic strain``, ``EQPS``, ``PEEQ`` ...)."""
    data = read_vtk_dataset(path)
    pd = data.GetPointData()
    aliases = {
        "EffectivePlasticStrain": ("EffectivePlasticStrain", "equivalent plastic strain", "EquivalentPlasticStrain", "EQPS", "PEEQ", "eqps", "plastic_strain"),
        "Thickness": ("Thickness", "thickness", "THICKNESS"),
    }
    for canonical, names in aliases.items():
        if pd.GetArray(canonical) is not None:
            continue
        for name in names:
            arr = pd.GetArray(name)
            if arr is not None:
                copy = arr.NewInstance()
                copy.DeepCopy(arr)
                copy.SetName(canonical)
                pd.AddArray(copy)
                break
    return data
