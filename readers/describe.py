"""What a file holds: the description that ``thermocarve info`` prints."""
from __future__ import annotations

import numpy as np
from vtkmodules.util.numpy_support import vtk_to_numpy

from . import kind_of, read

__all__ = ["describe"]


def _arrays(data):
    out = {}
    for assoc, attrs in (("point", data.GetPointData()), ("cell", data.GetCellData()), ("field", data.GetFieldData())):
        for i in range(attrs.GetNumberOfArrays()):
            arr = attrs.GetArray(i)
            if arr is None:
                continue
            values = vtk_to_numpy(arr).astype(np.float64)
            finite = values[np.isfinite(values)]
            out[arr.GetName()] = {"association": assoc, "components": arr.GetNumberOfComponents(),
                                  "range": [float(finite.min()), float(finite.max())] if finite.size else None}
    return out


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items() if not isinstance(v, np.ndarray) or v.size < 100}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def describe(path, **options):
    """What a file holds, as the dict that ``thermocarve info --json`` prints."""

    kind = kind_of(path)
    obj = read(path, **options)
    if kind == "thermal":
        t = obj.temperature
        finite = t[np.isfinite(t)]
        meta = {k: v for k, v in obj.metadata.items() if k != "raw"}
        return {"format": meta.get("format", "thermal frame"), "points": int(t.size), "cells": 0, "time_steps": [],
                "arrays": {"Temperature": {"association": "point", "components": 1, "range": [float(finite.min()), float(finite.max())]}},
                "metadata": _jsonable({**meta, "shape": list(t.shape)})}
    if kind == "sequence":
        t = obj.temperatures
        finite = t[np.isfinite(t)]
        return {"format": "FLIR radiometric sequence", "points": int(t[0].size), "cells": 0, "time_steps": [float(x) for x in obj.times],
                "arrays": {"Temperature": {"association": "point", "components": 1, "range": [float(finite.min()), float(finite.max())]}},
                "metadata": _jsonable({"frames": len(t), "shape": list(t.shape[1:]), **(obj.metadata[0] if obj.metadata else {})})}
    if kind == "fea":
        data = obj.data
        return {"format": obj.metadata["format"], "points": int(data.GetNumberOfPoints()), "cells": int(data.GetNumberOfCells()),
                "time_steps": obj.metadata.get("time_steps", []), "arrays": _arrays(data), "metadata": _jsonable(obj.metadata)}
    scan = obj
    return {"format": "thermocarve.scan", "points": 0, "cells": 0, "time_steps": sorted({v.time for v in scan.views}),
            "arrays": {}, "metadata": {"name": scan.name, "views": len(scan.views), "cameras": {k: v.to_dict() for k, v in scan.cameras.items()},
                                       "units": scan.units, "bounds": scan.bounds, "environment": scan.environment}}
