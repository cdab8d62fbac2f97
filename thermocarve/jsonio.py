"""Strict JSON out: every JSON file ThermoCarve writes is standard JSON (no ``NaN`` or
``Infinity``, which strict parsers refuse: a value that is not a finite number is
written as ``null``), and a file is written under a temporary name and renamed, so that
it is never found half written."""
from __future__ import annotations

import json
import math

import numpy as np

from .outputs import write_bytes_atomic

__all__ = ["strict", "dumps", "write_json"]


def strict(value):
    """``value`` with every non-finite float (and numpy scalar or array) made JSON:
    NaN and ±inf become ``None``."""
    if isinstance(value, dict):
        return {str(k): strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    if isinstance(value, np.ndarray):
        return strict(value.tolist())
    if isinstance(value, (np.floating, float)):
        x = float(value)
        return x if math.isfinite(x) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def dumps(value, **options):
    """Standard JSON text of ``value`` (see :func:`strict`)."""
    return json.dumps(strict(value), allow_nan=False, **options)


def write_json(path, value, *, indent=1):
    """Write ``value`` as standard JSON to ``path``: a temporary name in the same folder,
    flushed to disk, then renamed."""
    return write_bytes_atomic(path, dumps(value, indent=indent).encode("utf-8"))
