"""FEA results -> vtkUnstructuredGrid (or its outer surface) with the canonical arrays.

Canonical point arrays: ``PredictedTemperature`` (°C) where the file has temperatures,
``EffectivePlasticStrain``, ``Thickness`` where present; the original arrays stay. A
generically named temperature (an Exodus variable ``u``) is chosen with
``temperature_array=``; its unit with ``temperature_unit=`` ('C' or 'K'; guessed with a
warning otherwise). Lengths: ``length_unit=`` declares the file's unit (default mm),
``to_length_unit=`` converts. Multi-step files: ``step=`` (index, default the last);
every step's time is in the metadata.

| extension | format | via |
|---|---|---|
| .vtu .vtp .vtk .pvtu | VTK XML / legacy | VTK's readers |
| .e .exo .ex2 .exii | Exodus II | vtkExodusIIReader |
| d3plot (and its family d3plot01, ...) | LS-DYNA | lasso-python |
| .frd | CalculiX, ASCII or binary | :mod:`thermocarve.readers.frd` |
| .rst .rth | Ansys MAPDL | ansys-mapdl-reader (optional extra) |
| .inp .msh .med .xdmf .xmf .cgns .bdf .f3grid ... | other meshes | meshio (optional) |
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ReadError

__all__ = ["FeaResult", "read_fea_result", "read_fea", "read_vtk_dataset", "FEA_EXTENSIONS", "FeaReadWarning"]

VTK_EXTENSIONS = (".vtu", ".vtp", ".vtk", ".pvtu")
EXODUS_EXTENSIONS = (".e", ".exo", ".ex2", ".exii", ".g")
MESHIO_EXTENSIONS = (".inp", ".msh", ".med", ".xdmf", ".xmf", ".cgns", ".bdf", ".nas", ".f3grid", ".mesh", ".off", ".ply", ".stl", ".obj", ".dat", ".h5m", ".su2", ".vol")
FEA_EXTENSIONS = VTK_EXTENSIONS + EXODUS_EXTENSIONS + (".frd", ".rst", ".rth", "d3plot") + MESHIO_EXTENSIONS
LENGTH_SCALE = {"mm": 1.0, "m": 1000.0, "cm": 10.0, "in": 25.4}

TEMPERATURE_NAMES = ("PredictedTemperature", "NDTEMP", "Temperature", "TEMPERATURE", "temperature", "Temp", "TEMP", "temp", "NT11")
STRAIN_NAMES = ("EffectivePlasticStrain", "PE", "EffPlastStrn", "PlasticStrain", "equivalent plastic strain", "EquivalentPlasticStrain", "EQPS", "PEEQ", "eqps", "plastic_strain", "EPS")
THICKNESS_NAMES = ("Thickness", "thickness", "THICKNESS", "THK")


class FeaReadWarning(UserWarning):
    """A unit was guessed while reading an FEA result."""


@dataclass
class FeaResult:
    data: object  # vtkUnstructuredGrid (or vtkPolyData for surface=True)
    metadata: dict = field(default_factory=dict)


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
    out = _quiet_update(reader, path)
    if out is None or out.GetNumberOfPoints() == 0:
        msg = f"{path}: no points could be read (truncated or corrupted file?)"
        raise ReadError(msg)
    result = out.NewInstance()
    result.ShallowCopy(out)
    return result


def _quiet_update(reader, path):
    """Update a VTK reader, turning its error messages into a ReadError."""
    from vtkmodules.vtkCommonCore import vtkCommand

    errors, notes = [], []

    def on_error(obj, event):
        errors.append(event)

    def on_warning(obj, event):  # observed, so VTK does not print it; harmless notes such as unknown information keys
        notes.append(event)

    tags = [reader.AddObserver(vtkCommand.ErrorEvent, on_error), reader.AddObserver(vtkCommand.WarningEvent, on_warning)]
    executive = reader.GetExecutive()
    tags_exec = executive.AddObserver(vtkCommand.ErrorEvent, on_error)
    try:
        reader.Update()
    finally:
        for t in tags:
            reader.RemoveObserver(t)
        executive.RemoveObserver(tags_exec)
    if errors:
        msg = f"{path}: the VTK reader could not read this file (truncated or corrupted?)"
        raise ReadError(msg)
    return reader.GetOutputDataObject(0)


def _merge(mb):
    """The leaves of a composite dataset as one vtkUnstructuredGrid (coincident points merged)."""
    from vtkmodules.vtkCommonDataModel import vtkDataSet
    from vtkmodules.vtkFiltersCore import vtkAppendFilter

    if isinstance(mb, vtkDataSet):
        leaves = [mb]
    else:
        leaves = []
        it = mb.NewIterator()
        it.InitTraversal()
        while not it.IsDoneWithTraversal():
            obj = it.GetCurrentDataObject()
            if isinstance(obj, vtkDataSet) and obj.GetNumberOfPoints():
                leaves.append(obj)
            it.GoToNextItem()
    append = vtkAppendFilter()
    append.MergePointsOn()
    for leaf in leaves:
        append.AddInputData(leaf)
    if not leaves:
        return None
    append.Update()
    out = append.GetOutput()
    result = out.NewInstance()
    result.ShallowCopy(out)
    return result


def _time_steps(reader):
    from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline as S

    info = reader.GetExecutive().GetOutputInformation(0)
    steps = info.Get(S.TIME_STEPS())
    return [float(t) for t in steps] if steps else []


def _read_exodus(path, step):
    from vtkmodules.vtkIOExodus import vtkExodusIIReader

    head = Path(path).read_bytes()[:4]
    if head[:3] not in (b"CDF", b"\x89HD"):
        msg = f"{path}: not an Exodus II (netCDF/HDF5) file"
        raise ReadError(msg)
    reader = vtkExodusIIReader()
    reader.SetFileName(str(path))
    reader.UpdateInformation()
    if reader.GetErrorCode():
        msg = f"{path}: the Exodus reader could not open this file"
        raise ReadError(msg)
    for otype in (reader.NODAL, reader.ELEM_BLOCK, reader.GLOBAL):
        reader.SetAllArrayStatus(otype, 1)
    times = _time_steps(reader)
    index = _step_index(step, times, path)
    if times:
        reader.SetTimeStep(index)
    out = _merge(_quiet_update(reader, path))
    if out is None:
        msg = f"{path}: no element blocks could be read"
        raise ReadError(msg)
    return out, times, index


def _read_lsdyna(path, step):
    """A d3plot family through lasso-python (VTK's own LS-DYNA reader crashes on some
    families). Coordinates are the deformed ones of the chosen state; the effective
    plastic strain of an element is the largest over its integration points (the worst
    through the thickness; cell data ``EffPlastStrn``), then averaged onto the nodes."""
    import sys

    try:
        if "paraview" in sys.modules:
            # inside ParaView, h5py (which lasso needs) clashes with ParaView's own HDF5
            raise ImportError("h5py cannot load inside ParaView")
        from lasso.dyna import ArrayType, D3plot
    except (ImportError, ValueError):
        return _read_lsdyna_vtk(path, step)
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonDataModel import vtkUnstructuredGrid

    from ..vtk_utils import cell_array, make_points

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            plot = D3plot(str(path))
    except Exception as exc:  # noqa: BLE001 - lasso raises many kinds on bad files
        msg = f"{path}: not a readable LS-DYNA d3plot family: {type(exc).__name__}: {exc}"
        raise ReadError(msg) from exc
    arrays = plot.arrays
    if ArrayType.node_coordinates not in arrays:
        msg = f"{path}: the d3plot holds no nodes"
        raise ReadError(msg)
    times = [float(t) for t in arrays.get(ArrayType.global_timesteps, [])]
    index = _step_index(step, times, path)
    coords = np.asarray(arrays[ArrayType.node_coordinates], dtype=np.float64)
    if ArrayType.node_displacement in arrays and len(arrays[ArrayType.node_displacement]):
        coords = np.asarray(arrays[ArrayType.node_displacement][index], dtype=np.float64)
    cells, types = [], []
    blocks = (
        (ArrayType.element_solid_node_indexes, 12, ArrayType.element_solid_effective_plastic_strain, None),
        (ArrayType.element_shell_node_indexes, 9, ArrayType.element_shell_effective_plastic_strain, ArrayType.element_shell_thickness),
        (ArrayType.element_tshell_node_indexes, 12, ArrayType.element_tshell_effective_plastic_strain, None),
        (ArrayType.element_beam_node_indexes, 3, None, None),
    )
    strain_parts, thick_parts = [], []
    for conn_key, vtk_type, strain_key, thick_key in blocks:
        if conn_key not in arrays:
            continue
        conn = np.asarray(arrays[conn_key], dtype=np.int64)
        if conn.size == 0:
            continue
        if vtk_type == 3:
            conn = conn[:, :2]
        n = len(conn)
        if conn.max() >= len(coords) or conn.min() < 0:
            msg = f"{path}: element connectivity refers to nodes that do not exist"
            raise ReadError(msg)
        cells.extend(conn.tolist())
        types.extend([vtk_type] * n)
        strain = np.full(n, np.nan)
        if strain_key is not None and strain_key in arrays and len(arrays[strain_key]):
            strain = np.asarray(arrays[strain_key][index], dtype=np.float64).reshape(n, -1).max(axis=1)
        strain_parts.append(strain)
        thick = np.full(n, np.nan)
        if thick_key is not None and thick_key in arrays and len(arrays[thick_key]):
            thick = np.asarray(arrays[thick_key][index], dtype=np.float64).reshape(n)
        thick_parts.append(thick)
    grid = vtkUnstructuredGrid()
    grid.SetPoints(make_points(coords))
    if cells:
        grid.SetCells(numpy_to_vtk(np.array(types, dtype=np.uint8), deep=True, array_type=3), cell_array(cells))
        for name, parts in (("EffPlastStrn", strain_parts), ("Thickness", thick_parts)):
            values = np.concatenate(parts)
            if np.isfinite(values).any():
                arr = numpy_to_vtk(np.ascontiguousarray(values), deep=True)
                arr.SetName(name)
                grid.GetCellData().AddArray(arr)
    if ArrayType.node_temperature in arrays and len(arrays[ArrayType.node_temperature]):
        temp = np.asarray(arrays[ArrayType.node_temperature][index], dtype=np.float64).reshape(len(coords), -1)[:, 0]
        arr = numpy_to_vtk(np.ascontiguousarray(temp), deep=True)
        arr.SetName("Temperature")
        grid.GetPointData().AddArray(arr)
    return grid, times, index


def _read_lsdyna_vtk(path, step):
    """A d3plot family through VTK's LS-DYNA reader (used inside ParaView, where lasso's
    h5py cannot load; that reader fails on some families that lasso reads)."""
    from vtkmodules.vtkIOLSDyna import vtkLSDynaReader

    reader = vtkLSDynaReader()
    if not reader.CanReadFile(str(path)):
        msg = f"{path}: not an LS-DYNA d3plot (or its family is incomplete)"
        raise ReadError(msg)
    reader.SetFileName(str(path))
    reader.UpdateInformation()
    for i in range(reader.GetNumberOfPointArrays()):
        reader.SetPointArrayStatus(i, 1)
    for ctype in range(8):
        for i in range(reader.GetNumberOfCellArrays(ctype)):
            name = reader.GetCellArrayName(ctype, i)
            reader.SetCellArrayStatus(ctype, i, 1 if name in ("EffPlastStrn", "Thickness") else 0)
    times = [float(reader.GetTimeValue(i)) for i in range(reader.GetNumberOfTimeSteps())]
    index = _step_index(step, times, path)
    reader.SetTimeStep(index)
    out = _merge(_quiet_update(reader, path))
    if out is None:
        msg = f"{path}: no parts could be read"
        raise ReadError(msg)
    return out, times, index


def _step_index(step, times, path):
    if not times:
        return 0
    if step is None:
        return len(times) - 1
    step = int(step)
    if not -len(times) <= step < len(times):
        msg = f"{path}: step {step} does not exist; the file has {len(times)} steps"
        raise ReadError(msg)
    return step % len(times)


def _read_frd(path, step):
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonDataModel import vtkUnstructuredGrid

    from ..vtk_utils import cell_array, make_points
    from .frd import parse_frd

    res = parse_frd(path)
    times = [s["time"] for s in res.steps]
    index = _step_index(step, times, path)
    grid = vtkUnstructuredGrid()
    grid.SetPoints(make_points(res.points))
    if res.cells:
        types = np.array([c[0] for c in res.cells], dtype=np.uint8)
        grid.SetCells(numpy_to_vtk(types, deep=True, array_type=3), cell_array([c[1] for c in res.cells]))
    if res.steps:
        for name, values in res.steps[index]["fields"].items():
            arr = numpy_to_vtk(np.ascontiguousarray(values if values.shape[1] > 1 else values[:, 0]), deep=True)
            arr.SetName(name)
            grid.GetPointData().AddArray(arr)
    return grid, times, index


def _read_ansys(path, step):
    try:
        from ansys.mapdl import reader as pymapdl_reader
    except ImportError as exc:
        msg = f"{path}: reading Ansys results needs the optional extra: pip install ansys-mapdl-reader"
        raise ReadError(msg) from exc
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the library's own deprecation notices
        try:
            result = pymapdl_reader.read_binary(str(path))
            n = result.nsets
            times = [float(t) for t in result.time_values] if hasattr(result, "time_values") else list(range(n))
            index = _step_index(step, times, path)
            grid = result.grid.copy()
        except ReadError:
            raise
        except Exception as exc:  # noqa: BLE001 - the library raises many kinds
            msg = f"{path}: not a readable Ansys result file: {type(exc).__name__}: {exc}"
            raise ReadError(msg) from exc
        from vtkmodules.util.numpy_support import numpy_to_vtk
        from vtkmodules.vtkCommonDataModel import vtkUnstructuredGrid

        out = vtkUnstructuredGrid()
        out.DeepCopy(grid)
        try:
            _, temp = result.nodal_temperature(index)
        except (ValueError, KeyError, IndexError, AttributeError):
            temp = None  # a structural result: no temperature stored
        if temp is not None:
            arr = numpy_to_vtk(np.ascontiguousarray(temp, dtype=np.float64), deep=True)
            arr.SetName("TEMP")
            out.GetPointData().AddArray(arr)
    return out, times, index


def _read_meshio(path, step):
    try:
        import meshio
    except ImportError as exc:
        msg = f"{path}: this format is read through meshio: pip install meshio"
        raise ReadError(msg) from exc
    try:
        mesh = meshio.read(str(path))
    except Exception as exc:  # noqa: BLE001 - meshio raises many kinds
        msg = f"{path}: meshio could not read this file: {exc}"
        raise ReadError(msg) from exc
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonDataModel import vtkUnstructuredGrid

    from ..vtk_utils import cell_array, make_points

    vtk_types = {"vertex": 1, "line": 3, "triangle": 5, "quad": 9, "tetra": 10, "hexahedron": 12, "wedge": 13, "pyramid": 14,
                 "line3": 21, "triangle6": 22, "quad8": 23, "tetra10": 24, "hexahedron20": 25}
    pts = np.asarray(mesh.points, dtype=np.float64)
    if pts.shape[1] == 2:
        pts = np.column_stack([pts, np.zeros(len(pts))])
    cells, types = [], []
    for block in mesh.cells:
        if block.type not in vtk_types:
            continue
        for c in block.data:
            cells.append(list(c))
            types.append(vtk_types[block.type])
    grid = vtkUnstructuredGrid()
    grid.SetPoints(make_points(pts))
    if cells:
        grid.SetCells(numpy_to_vtk(np.array(types, dtype=np.uint8), deep=True, array_type=3), cell_array(cells))
    for name, values in mesh.point_data.items():
        arr = numpy_to_vtk(np.ascontiguousarray(values), deep=True)
        arr.SetName(name)
        grid.GetPointData().AddArray(arr)
    return grid, [], 0


def _find(attrs, names, chosen=None):
    if chosen is not None:
        return chosen if attrs.GetArray(chosen) is not None else None
    for name in names:
        arr = attrs.GetArray(name)
        if arr is not None and arr.GetNumberOfComponents() == 1:
            return name
    return None


def _canonical(grid, path, *, temperature_array=None, temperature_unit=None, strain_array=None):
    from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
    from vtkmodules.vtkFiltersCore import vtkCellDataToPointData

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
    name = path.name.lower()
    ext = path.suffix.lower()
    if not path.exists():
        msg = f"{path}: no such file"
        raise ReadError(msg)
    if path.is_dir():
        msg = f"{path}: is a folder, not an FEA file"
        raise ReadError(msg)
    times, index = [], 0
    if ext in VTK_EXTENSIONS:
        grid, fmt = read_vtk_dataset(path), "VTK"
    elif ext in EXODUS_EXTENSIONS:
        (grid, times, index), fmt = _read_exodus(path, step), "Exodus II"
    elif name.startswith("d3plot") or ext == ".d3plot":
        (grid, times, index), fmt = _read_lsdyna(path, step), "LS-DYNA d3plot"
    elif ext == ".frd":
        (grid, times, index), fmt = _read_frd(path, step), "CalculiX frd"
    elif ext in (".rst", ".rth"):
        (grid, times, index), fmt = _read_ansys(path, step), "Ansys MAPDL"
    elif ext in MESHIO_EXTENSIONS:
        (grid, times, index), fmt = _read_meshio(path, step), "meshio"
    else:
        msg = f"{path}: unknown FEA format {ext or name!r}; known: {', '.join(FEA_EXTENSIONS)}"
        raise ReadError(msg)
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
        from vtkmodules.util.numpy_support import vtk_to_numpy

        factor = LENGTH_SCALE[unit] / LENGTH_SCALE[to_length_unit]
        pts = vtk_to_numpy(grid.GetPoints().GetData()).astype(np.float64) * factor
        from ..vtk_utils import make_points

        grid.SetPoints(make_points(pts))
        unit = to_length_unit
    if surface:
        from ..filters.compare import fea_surface

        grid = fea_surface(grid)
    meta = {"format": fmt, "time_steps": times, "step": index, "time": times[index] if times else None, "length_unit": unit, **info}
    return FeaResult(grid, meta)


def read_fea(path, **options):
    """The dataset of :func:`read_fea_result` (canonical arrays added)."""
    return read_fea_result(path, **options).data
