"""Readers of thermal frames, scans, camera rigs and FEA results: one module per
format, one registry by file extension.

``thermocarve.readers.read(path, **options)`` returns a :class:`ThermalFrame`
(temperatures as float32 °C + metadata), a :class:`~thermocarve.scan.Scan`, or an
:class:`FeaResult` (a VTK dataset with the canonical arrays + metadata). Every failure
is a :class:`ReadError` (a ``ValueError``) naming the path.
"""
from __future__ import annotations

from pathlib import Path

from .errors import ReadError

__all__ = ["ReadError", "read", "kind_of", "REGISTRY"]

# extension -> kind; the kinds' readers are imported on use
REGISTRY = {}
for _ext in (".jpg", ".jpeg", ".fff", ".tif", ".tiff", ".csv", ".npy", ".raw", ".bin", ".png"):
    REGISTRY[_ext] = "thermal"
for _ext in (".vtu", ".vtp", ".vtk", ".pvtu", ".e", ".exo", ".ex2", ".exii", ".g", ".frd", ".rst", ".rth",
             ".inp", ".msh", ".med", ".xdmf", ".xmf", ".cgns", ".bdf", ".nas", ".f3grid", ".mesh", ".h5m", ".su2", ".vol"):
    REGISTRY[_ext] = "fea"
REGISTRY[".json"] = "scan"


def kind_of(path):
    """``thermal``, ``fea`` or ``scan`` for a path (a folder with scan.json is a scan)."""
    path = Path(path)
    if path.is_dir():
        if (path / "scan.json").is_file():
            return "scan"
        msg = f"{path}: a folder, but not a scan (no scan.json)"
        raise ReadError(msg)
    name = path.name.lower()
    if name.startswith("d3plot"):
        return "fea"
    kind = REGISTRY.get(path.suffix.lower())
    if kind is None:
        msg = f"{path}: unknown file type {path.suffix or path.name!r}; known: {', '.join(sorted(REGISTRY))}, d3plot"
        raise ReadError(msg)
    return kind


def read(path, **options):
    """Read any supported file (see the module docstring)."""
    kind = kind_of(path)
    if kind == "thermal":
        from .thermal import read_thermal

        return read_thermal(path, **options)
    if kind == "fea":
        from .fea import read_fea_result

        return read_fea_result(path, **options)
    from ..scan import ScanError, load_scan

    try:
        return load_scan(path, **options)
    except ScanError as exc:
        raise ReadError(str(exc)) from exc
