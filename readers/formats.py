"""The one table of file formats ThermoCarve reads.

Each :class:`Format` has a name, a kind (``thermal`` frame, ``fea`` result or ``scan``),
the extensions (and name prefixes, as LS-DYNA's ``d3plot``) it is known by, and its
reader. :func:`thermocarve.readers.read`, :func:`thermocarve.readers.kind_of`,
``thermocarve info``, the FEA reader's dispatch and the ParaView plugin's file dialogs
are all derived from it.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import ScanError
from ..scan import load_scan
from .ansys import read_ansys
from .errors import ReadError
from .exodus import read_exodus
from .flir_sequence import read_seq
from .frd import read_frd
from .lsdyna import read_lsdyna
from .meshio_files import meshio_extensions, read_meshio
from .thermal_frames import CSV_EXTENSIONS, FLIR_EXTENSIONS, IMAGE_EXTENSIONS, NPY_EXTENSIONS, RAW_EXTENSIONS, read_thermal
from .vtk_files import VTK_EXTENSIONS, read_vtk

__all__ = ["Format", "FORMATS", "format_of", "kind_of", "extensions", "plugin_extensions", "KINDS"]

KINDS = ("thermal", "sequence", "fea", "scan")


@dataclass(frozen=True)
class Format:
    """A file format: ``reader(path, ...)``; for ``fea`` formats ``reader(path, step)``
    returns ``(dataset, times, index)``, for thermal frames a ``ThermalFrame``, for a
    scan a ``Scan``."""

    name: str
    kind: str
    extensions: tuple
    reader: object
    prefixes: tuple = ()
    needs: str | None = None  # the optional extra that reads it


def _read_scan(path, **options):
    try:
        return load_scan(path, **options)
    except ScanError as exc:
        raise ReadError(str(exc)) from exc


FORMATS = (
    Format("FLIR radiometric JPEG / FFF", "thermal", FLIR_EXTENSIONS, read_thermal),
    Format("radiometric TIFF / PNG (float °C or 16-bit counts)", "thermal", IMAGE_EXTENSIONS, read_thermal),
    Format("CSV temperature export", "thermal", CSV_EXTENSIONS, read_thermal),
    Format("numpy array", "thermal", NPY_EXTENSIONS, read_thermal),
    Format("headerless raw frame", "thermal", RAW_EXTENSIONS, read_thermal),
    Format("FLIR radiometric sequence", "sequence", (".seq", ".csq"), read_seq),
    Format("VTK", "fea", VTK_EXTENSIONS, read_vtk),
    Format("Exodus II", "fea", (".e", ".exo", ".ex2", ".exii", ".g"), read_exodus),
    Format("LS-DYNA d3plot", "fea", (".d3plot",), read_lsdyna, prefixes=("d3plot",)),
    Format("CalculiX frd", "fea", (".frd",), read_frd),
    Format("Ansys MAPDL", "fea", (".rst", ".rth"), read_ansys, needs="ansys-mapdl-reader"),
    Format("meshio", "fea", meshio_extensions(), read_meshio, needs="meshio"),
    Format("ThermoCarve scan", "scan", (".json",), _read_scan),
)


def extensions(kind=None):
    """Every extension known (of one kind), sorted."""
    return sorted({e for f in FORMATS if kind in (None, f.kind) for e in f.extensions})


def plugin_extensions(kind):
    """The extensions of one kind as ParaView's reader hints want them: ``"vtu frd ..."``."""
    return " ".join(e.lstrip(".") for e in extensions(kind))


def format_of(path):
    """The :class:`Format` of a path (a folder with ``scan.json`` is a scan); a
    :class:`ReadError` naming the path and the known extensions otherwise."""
    path = Path(path)
    if path.is_dir():
        if (path / "scan.json").is_file():
            return FORMATS[-1]
        msg = f"{path}: a folder, but not a scan (no scan.json)"
        raise ReadError(msg)
    name, ext = path.name.lower(), path.suffix.lower()
    for f in FORMATS:
        if any(name.startswith(p) for p in f.prefixes):
            return f
    for f in FORMATS:
        if ext in f.extensions:
            return f
    prefixes = sorted({p for f in FORMATS for p in f.prefixes})
    msg = f"{path}: unknown file type {path.suffix or path.name!r}; known: {', '.join(extensions())}, {', '.join(prefixes)}"
    raise ReadError(msg)


def kind_of(path):
    """``thermal``, ``sequence``, ``fea`` or ``scan`` for a path."""
    return format_of(path).kind
