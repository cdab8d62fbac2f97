"""FEA results -> vtkUnstructuredGrid (or its outer surface) with the canonical arrays.

Canonical point arrays: ``PredictedTemperature`` (°C) where the file has temperatures,
``EffectivePlasticStrain``, ``Thickness`` where present; the original arrays stay. A
generically named temperature (an Exodus variable ``u``) is chosen with
``temperature_array=``; its unit with ``temperature_unit=`` ('C' or 'K'; guessed with a
warning otherwise). Lengths: ``length_unit=`` declares the file's unit (default mm),
``to_length_unit=`` converts. Multi-step files: ``step=`` (index, default the last);
every step's time is in the metadata.

The formats and their readers (one module per family: :mod:`.vtk_files`,
:mod:`.exodus`, :mod:`.lsdyna`, :mod:`.frd`, :mod:`.ansys`, :mod:`.meshio_files`) are
listed once, in :mod:`thermocarve.readers.formats`.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
from vtkmodules.vtkFiltersCore import vtkCellDataToPointData

from ..vtkglue.arrays import make_points, outer_surface
from .errors import FeaReadWarning, ReadError
from .formats import extensions, format_of

__all__ = ["FeaResult", "read_fea_result", "read_fea", "FeaReadWarning", "LENGTH_SCALE"]

LENGTH_SCALE = {"mm": 1.0, "m": 1000.0, "cm": 10.0, "in": 25.4}

TEMPERATURE_NAMES = ("PredictedTemperature", "NDTEMP", "Temperature", "TEMPERATURE", "temperature", "Temp", "TEMP", "temp", "NT11")
STRAIN_NAMES = ("EffectivePlasticStrain", "PE", "EffPlastStrn", "PlasticStrain", "equivalent plastic strain", "EquivalentPlasticStrain",
                "EQPS", "PEEQ", "eqps", "plastic_strain", "EPS")
THICKNESS_NAMES = ("Thickness", "thickness", "THICKNESS", "THK")


@dataclass
class FeaResult:
    data: object  # vtkUnstructuredGrid (or vtkPolyData for surface=True)
    metadata: dict = field(default_factory=dict)


def _find(attrs, names, chosen=None):
    if chosen is not None:
        return chosen if attrs.GetArray(chosen) is not None else None
    for name in names:
        arr = attrs.GetArray(name)
        if arr is not None and arr.GetNumberOfComponents() == 1:
            return name
    return None


def _canonical(grid, path, *, temperature_array=None, temperature_unit=None, strain_array=None):
    pd, cd = grid.GetPointData(), grid.GetCellData()
    info = {}

    def point_values(name):
        if pd.GetArray(name) is not None:
            return vtk_to_numpy(pd.GetArray(name)).astype(np.float64)
        c2p = vtkCellDataToPointData()
        c2p.SetInputData(grid)
        c2p.PassCellDataOff()
        c2p.Update()
        arr = c2p.GetOutput().GetPointData().GetArray(name)
        return None if arr is None else vtk_to_numpy(arr).astype(np.float64)

    tname = _find(pd, TEMPERATURE_NAMES, temperature_array) or (None if temperature_array is None else _find(cd, (), temperature_array))
    if temperature_array is not None and tname is None:
        msg = f"{path}: no array {temperature_array!r} to read as the temperature"
        raise ReadError(msg)
    if tname is not None and tname != "PredictedTemperature" or (tname == "PredictedTemperature" and temperature_unit is not None):
        values = point_values(tname)
        unit = temperature_unit
        if unit is None:
            low = float(np.nanmin(values))
            # no forming process runs below -70 °C: a field that stays above 200 is in kelvin
            unit = "K" if low >= 200.0 else "C"
            warnings.warn(f"{path}: temperature {tname!r} taken as {'kelvin' if unit == 'K' else 'degrees Celsius'} (minimum {low:.4g}); "
                          "declare temperature_unit to be sure", FeaReadWarning, stacklevel=3)
            info["temperature_unit_guessed"] = True
        if unit not in ("C", "K"):
            msg = f"{path}: temperature_unit must be 'C' or 'K', got {unit!r}"
            raise ReadError(msg)
        celsius = values - 273.15 if unit == "K" else values
        arr = numpy_to_vtk(np.ascontiguousarray(celsius), deep=True)
        arr.SetName("PredictedTemperature")
        pd.RemoveArray("PredictedTemperature")
        pd.AddArray(arr)
        info.update(temperature_source=tname, temperature_unit=unit)
    elif tname == "PredictedTemperature":
        info.update(temperature_source=tname, temperature_unit="C")
    for canonical, names, chosen in (("EffectivePlasticStrain", STRAIN_NAMES, strain_array), ("Thickness", THICKNESS_NAMES, None)):
        if pd.GetArray(canonical) is not None:
            info[f"{canonical}_source"] = canonical
            continue
        name = _find(pd, names, chosen) or _find(cd, names, chosen)
        if name is None:
            continue
        values = point_values(name)
        if values is None:
            continue
        arr = numpy_to_vtk(np.ascontiguousarray(values), deep=True)
        arr.SetName(canonical)
        pd.AddArray(arr)
        if pd.GetArray(name) is None and cd.GetArray(name) is not None and cd.GetArray(canonical) is None:
            # cell results keep their own values under the canonical name too
            copy = cd.GetArray(name).NewInstance()
            copy.DeepCopy(cd.GetArray(name))
            copy.SetName(canonical)
            cd.AddArray(copy)
        info[f"{canonical}_source"] = name + (" (cell data, averaged to the points)" if pd.GetArray(name) is None else "")
    return info


def read_fea_result(path, *, step=None, temperature_array=None, temperature_unit=None, strain_array=None,
                    length_unit=None, to_length_unit=None, surface=False):
    """Read an FEA result (see the module table) as a :class:`FeaResult`.

    Raises :class:`ReadError` naming the path.
    """
    path = Path(path)
    if not path.exists():
        msg = f"{path}: no such file"
        raise ReadError(msg)
    if path.is_dir():
        msg = f"{path}: is a folder, not an FEA file"
        raise ReadError(msg)
    fmt = format_of(path)
    if fmt.kind != "fea":
        msg = f"{path}: a {fmt.name} file ({fmt.kind}), not an FEA result; FEA formats: {', '.join(extensions('fea'))}"
        raise ReadError(msg)
    grid, times, index = fmt.reader(path, step)
    if grid.GetNumberOfPoints() == 0:
        msg = f"{path}: the file holds no points"
        raise ReadError(msg)
    info = _canonical(grid, path, temperature_array=temperature_array, temperature_unit=temperature_unit, strain_array=strain_array)
    unit = length_unit or "mm"
    if unit not in LENGTH_SCALE:
        msg = f"{path}: length_unit must be one of {sorted(LENGTH_SCALE)}, got {unit!r}"
        raise ReadError(msg)
    if to_length_unit is not None and to_length_unit != unit:
        if to_length_unit not in LENGTH_SCALE:
            msg = f"{path}: to_length_unit must be one of {sorted(LENGTH_SCALE)}, got {to_length_unit!r}"
            raise ReadError(msg)

        factor = LENGTH_SCALE[unit] / LENGTH_SCALE[to_length_unit]
        pts = vtk_to_numpy(grid.GetPoints().GetData()).astype(np.float64) * factor

        grid.SetPoints(make_points(pts))
        unit = to_length_unit
    if surface:
        grid = outer_surface(grid)
    meta = {"format": fmt.name, "time_steps": times, "step": index, "time": times[index] if times else None, "length_unit": unit, **info}
    return FeaResult(grid, meta)


def read_fea(path, **options):
    """The dataset of :func:`read_fea_result` (canonical arrays added)."""
    return read_fea_result(path, **options).data
