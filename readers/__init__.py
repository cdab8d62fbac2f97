"""Readers of thermal frames, scans, camera rigs and FEA results: one module per
format family, one table of formats (:mod:`.formats`).

``thermocarve.readers.read(path, **options)`` returns a :class:`ThermalFrame`
(temperatures as float32 °C + metadata), a :class:`~thermocarve.scan.Scan`, or an
:class:`FeaResult` (a VTK dataset with the canonical arrays + metadata). Every failure
is a :class:`ReadError` (a ``ValueError``) naming the path.
"""
from __future__ import annotations

from .errors import ReadError
from .fea import FeaResult, read_fea_result
from .formats import FORMATS, extensions, format_of, kind_of
from .thermal_frames import ThermalFrame

__all__ = ["ReadError", "read", "kind_of", "format_of", "extensions", "FORMATS", "FeaResult", "ThermalFrame"]


def read(path, **options):
    """Read any supported file (see the module docstring)."""
    fmt = format_of(path)
    if fmt.kind == "fea":
        return read_fea_result(path, **options)
    return fmt.reader(path, **options)
