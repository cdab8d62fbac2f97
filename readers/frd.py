"""CalculiX ``.frd`` results, ASCII and binary (CalculiX/cgx result format).

Blocks: ``2C`` nodes (format 0/1 ASCII short/long, 2 binary int+3 float32, 3 binary
int+3 float64), ``3C`` elements (ASCII, or format 2 binary: number, type, group,
material, then the nodes as int32), ``100C`` results per increment (a ``-4`` line names
the dataset and its number of components, ``-5`` lines the components; data ASCII, or
format 2 binary: node + float32 per stored component, 3: float64), ``9999`` the end.

Quadratic elements are read as their linear corner cells (results at every node are
kept).
"""
from __future__ import annotations

import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk
from vtkmodules.vtkCommonDataModel import vtkUnstructuredGrid

from ..vtkglue.arrays import cell_array, make_points
from .errors import ReadError, read_file_bytes
from .vtk_support import step_index

__all__ = ["FrdResult", "parse_frd", "read_frd"]

# CalculiX element type -> (number of nodes, VTK linear cell type, corner node positions)
ELEMENTS = {
    1: (8, 12, list(range(8))),  # C3D8 -> hexahedron
    2: (6, 13, list(range(6))),  # C3D6 -> wedge
    3: (4, 10, list(range(4))),  # C3D4 -> tetra
    4: (20, 12, list(range(8))),  # C3D20 -> hexahedron (corners)
    5: (15, 13, list(range(6))),  # C3D15 -> wedge (corners)
    6: (10, 10, list(range(4))),  # C3D10 -> tetra (corners)
    7: (3, 5, [0, 1, 2]),  # S3 -> triangle
    8: (6, 5, [0, 1, 2]),  # S6 -> triangle (corners)
    9: (4, 9, [0, 1, 2, 3]),  # S4 -> quad
    10: (8, 9, [0, 1, 2, 3]),  # S8 -> quad (corners)
    11: (2, 3, [0, 1]),  # B31 -> line
    12: (3, 3, [0, 2]),  # B32 -> line (ends)
}

MAX_COUNT = 50_000_000


@dataclass
class FrdResult:
    node_ids: np.ndarray
    points: np.ndarray
    cells: list  # (vtk type, corner node indices (into points))
    steps: list = field(default_factory=list)  # [{"time": t, "step": k, "fields": {name: (N, comps)}}]


class _Cursor:
    def __init__(self, data, path):
        self.data, self.pos, self.path = data, 0, path

    def line(self):
        if self.pos >= len(self.data):
            return None
        end = self.data.find(b"\n", self.pos)
        if end < 0:
            end = len(self.data)
        text = self.data[self.pos : end].decode("latin-1").rstrip("\r")
        self.pos = end + 1
        return text

    def take(self, n):
        if n < 0 or self.pos + n > len(self.data):
            msg = f"{self.path}: truncated binary block ({n} bytes wanted at byte {self.pos}, {len(self.data)} in the file)"
            raise ReadError(msg)
        chunk = self.data[self.pos : self.pos + n]
        self.pos += n
        return chunk


def _int(text, path, what):
    try:
        return int(text)
    except ValueError as exc:
        msg = f"{path}: bad {what}: {text!r}"
        raise ReadError(msg) from exc


def _floats(text, width, path):
    out = []
    for i in range(0, len(text), width):
        chunk = text[i : i + width].strip()
        if chunk:
            try:
                out.append(float(chunk))
            except ValueError as exc:
                msg = f"{path}: bad number {chunk!r}"
                raise ReadError(msg) from exc
    return out


def _count(text, path, what, limit=MAX_COUNT):
    n = _int(text, path, what)
    if n < 0 or n > limit:
        msg = f"{path}: absurd {what} {n}"
        raise ReadError(msg)
    return n


def parse_frd(path):
    """Parse a ``.frd`` file (ASCII or binary) into an :class:`FrdResult`."""
    path = Path(path)
    data = read_file_bytes(path)
    if not data.lstrip()[:2] == b"1C":
        msg = f"{path}: not a CalculiX .frd file (no '1C' header)"
        raise ReadError(msg)
    cur = _Cursor(data, path)
    node_ids, coords, elems, steps = None, None, [], []
    ended = False
    while True:
        line = cur.line()
        if line is None:
            break
        key = line[:6].strip()
        if key == "9999":
            ended = True
            break
        if key == "2C":
            tokens = line[6:].split()
            n = _count(tokens[0] if tokens else "", path, "node count")
            fmt = _int(tokens[-1] if len(tokens) > 1 else "0", path, "node block format")
            node_ids, coords = _read_nodes(cur, n, fmt, path)
        elif key == "3C":
            tokens = line[6:].split()
            n = _count(tokens[0] if tokens else "", path, "element count")
            fmt = _int(tokens[-1] if len(tokens) > 1 else "0", path, "element block format")
            elems = _read_elements(cur, n, fmt, path, node_ids)
        elif key.startswith("100C") or line[2:6] == "100C":
            steps.append(_read_results(cur, line, path, node_ids))
    if node_ids is None:
        msg = f"{path}: no node block (2C)"
        raise ReadError(msg)
    if not ended:
        warnings.warn(f"{path}: no end record (9999): the file may have been cut after its last complete block", UserWarning, stacklevel=2)
    grouped = {}
    for time, stepno, name, values in steps:
        grouped.setdefault((stepno, time), {})[name] = values
    out_steps = [{"step": k[0], "time": k[1], "fields": v} for k, v in sorted(grouped.items(), key=lambda kv: (kv[0][1], kv[0][0]))]
    return FrdResult(node_ids, coords, elems, out_steps)


def _read_nodes(cur, n, fmt, path):
    if fmt in (2, 3):
        rec = np.dtype([("id", "<i4"), ("xyz", "<f4" if fmt == 2 else "<f8", (3,))])
        arr = np.frombuffer(cur.take(n * rec.itemsize), dtype=rec)
        return arr["id"].astype(np.int64), arr["xyz"].astype(np.float64)
    width = 5 if fmt == 0 else 10
    ids, xyz = [], []
    while True:
        line = cur.line()
        if line is None:
            msg = f"{path}: truncated node block"
            raise ReadError(msg)
        if line.startswith(" -3"):
            break
        if not line.startswith(" -1"):
            msg = f"{path}: unexpected line in the node block: {line[:40]!r}"
            raise ReadError(msg)
        ids.append(_int(line[3 : 3 + width], path, "node number"))
        vals = _floats(line[3 + width :], 12, path)
        if len(vals) != 3:
            msg = f"{path}: node {ids[-1]} has {len(vals)} coordinates"
            raise ReadError(msg)
        xyz.append(vals)
    if len(ids) != n:
        msg = f"{path}: node block announces {n} nodes, holds {len(ids)}"
        raise ReadError(msg)
    return np.array(ids, dtype=np.int64), np.array(xyz, dtype=np.float64).reshape(-1, 3)


def _index_of(node_ids, path):
    if node_ids is None:
        msg = f"{path}: elements before the node block"
        raise ReadError(msg)
    lookup = {int(k): i for i, k in enumerate(node_ids)}
    return lookup


def _cell(etype, nodes, lookup, path):
    if etype not in ELEMENTS:
        msg = f"{path}: unknown CalculiX element type {etype}"
        raise ReadError(msg)
    count, vtk_type, corners = ELEMENTS[etype]
    if len(nodes) != count:
        msg = f"{path}: element of type {etype} needs {count} nodes, got {len(nodes)}"
        raise ReadError(msg)
    try:
        return vtk_type, [lookup[int(nodes[c])] for c in corners]
    except KeyError as exc:
        msg = f"{path}: element refers to the unknown node {exc.args[0]}"
        raise ReadError(msg) from exc


def _read_elements(cur, n, fmt, path, node_ids):
    lookup = _index_of(node_ids, path)
    out = []
    if fmt == 2:
        for _ in range(n):
            head = np.frombuffer(cur.take(16), dtype="<i4")
            etype = int(head[1])
            if etype not in ELEMENTS:
                msg = f"{path}: unknown CalculiX element type {etype}"
                raise ReadError(msg)
            nodes = np.frombuffer(cur.take(4 * ELEMENTS[etype][0]), dtype="<i4")
            out.append(_cell(etype, nodes, lookup, path))
        return out
    width = 5 if fmt == 0 else 10
    etype, nodes = None, []
    while True:
        line = cur.line()
        if line is None:
            msg = f"{path}: truncated element block"
            raise ReadError(msg)
        if line.startswith(" -3"):
            break
        if line.startswith(" -1"):
            if etype is not None:
                out.append(_cell(etype, nodes, lookup, path))
            etype = _int(line[3 + width : 3 + width + 5], path, "element type")
            nodes = []
        elif line.startswith(" -2"):
            nodes.extend(_int(line[i : i + width], path, "element node") for i in range(3, len(line.rstrip()), width) if line[i : i + width].strip())
        else:
            msg = f"{path}: unexpected line in the element block: {line[:40]!r}"
            raise ReadError(msg)
    if etype is not None:
        out.append(_cell(etype, nodes, lookup, path))
    if len(out) != n:
        msg = f"{path}: element block announces {n} elements, holds {len(out)}"
        raise ReadError(msg)
    return out


def _read_results(cur, header, path, node_ids):
    if node_ids is None:
        msg = f"{path}: results before the node block"
        raise ReadError(msg)
    try:
        time = float(header[12:24])
    except ValueError as exc:
        msg = f"{path}: bad time value in {header[:40]!r}"
        raise ReadError(msg) from exc
    n = _count(header[24:36], path, "result node count")
    tail = header[36:].split()
    stepno = _int(tail[-2], path, "step number") if len(tail) >= 2 else 0
    fmt = _int(tail[-1], path, "result format") if tail else 1
    line4 = cur.line()
    if line4 is None or not line4.startswith(" -4"):
        msg = f"{path}: result block without its -4 line"
        raise ReadError(msg)
    name = line4[5:13].strip()
    ncomp = _count(line4[13:18], path, "component count", 1000)
    stored = 0
    for _ in range(ncomp):
        line5 = cur.line()
        if line5 is None or not line5.startswith(" -5"):
            msg = f"{path}: result block {name}: missing -5 component lines"
            raise ReadError(msg)
        fields = line5[13:].split()
        digits = re.match(r"\d+", fields[4]) if len(fields) > 4 else None
        exists = int(digits.group()) if digits else 0  # 1: derived by the post-processor (e.g. ALL), not stored
        if exists == 0:
            stored += 1
    index = {int(k): i for i, k in enumerate(node_ids)}
    values = np.full((len(node_ids), stored), np.nan)
    if fmt in (2, 3):
        rec = np.dtype([("id", "<i4"), ("v", "<f4" if fmt == 2 else "<f8", (stored,))])
        arr = np.frombuffer(cur.take(n * rec.itemsize), dtype=rec)
        for nid, v in zip(arr["id"], arr["v"].reshape(n, stored)):
            i = index.get(int(nid))
            if i is None:
                msg = f"{path}: result for the unknown node {nid}"
                raise ReadError(msg)
            values[i] = v
    else:
        width = 5 if fmt == 0 else 10
        current, buf = None, []
        count = 0
        while True:
            line = cur.line()
            if line is None:
                msg = f"{path}: truncated result block {name}"
                raise ReadError(msg)
            if line.startswith(" -3"):
                break
            if line.startswith(" -1"):
                if current is not None:
                    values[current, : len(buf[:stored])] = buf[:stored]
                nid = _int(line[3 : 3 + width], path, "result node")
                current = index.get(nid)
                if current is None:
                    msg = f"{path}: result for the unknown node {nid}"
                    raise ReadError(msg)
                buf = _floats(line[3 + width :], 12, path)
                count += 1
            elif line.startswith(" -2"):
                buf.extend(_floats(line[3 + width :], 12, path))
        if current is not None:
            values[current, : len(buf[:stored])] = buf[:stored]
        if count != n:
            msg = f"{path}: result block {name} announces {n} nodes, holds {count}"
            raise ReadError(msg)
    return time, stepno, name, values


def read_frd(path, step):
    """A CalculiX .frd as a vtkUnstructuredGrid of step ``step`` (default the last): ``(grid, times, index)``."""


    res = parse_frd(path)
    times = [s["time"] for s in res.steps]
    index = step_index(step, times, path)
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
