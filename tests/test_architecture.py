"""The package's layout: no module imports another that (through any chain of imports,
module-level or inside functions) imports it back, and the layers hold: the core
stages do not import VTK, the readers do not import the filters."""
import ast
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]


def _modules():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    mapping = cfg["tool"]["setuptools"]["package-dir"]
    mods = {}
    for pkg, folder in mapping.items():
        base = ROOT / folder
        for path in base.rglob("*.py"):
            rel = path.relative_to(base).with_suffix("").parts
            if any(p.startswith((".", "_")) and p != "__init__" for p in rel) or "templates" in rel:
                continue
            sub = [p for p in rel if p != "__init__"]
            if sub and ".".join([pkg, sub[0]]) in mapping and pkg == "thermocarve":
                continue  # a mapped sub-package is walked on its own
            mods[".".join([pkg, *sub])] = path
    return mods


def _imports(name, path, mods):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    is_pkg = path.name == "__init__.py"
    out = set()
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = name.split(".") if is_pkg else name.split(".")[:-1]
                parts = parts[: len(parts) - (node.level - 1)]
                mod = ".".join(parts + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
        for t in targets:
            while t and t not in mods:
                t = t.rpartition(".")[0]
            if t and t != name and not name.startswith(t + "."):
                out.add(t)
    return out


def _graph():
    mods = _modules()
    return {m: _imports(m, p, mods) for m, p in mods.items()}


def _cycles(graph):
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_cycle():
    # known answer: a -> b -> c -> a is one cycle, d stands alone
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycle():
    graph = _graph()
    assert len(graph) > 60, "the package's modules were not found"
    assert _cycles(graph) == []


def test_layers():
    graph = _graph()
    core = ["thermocarve.filters.carving", "thermocarve.filters.fusion", "thermocarve.filters.silhouettes", "thermocarve.filters.rasterise",
            "thermocarve.filters.comparison", "thermocarve.filters.diagnosis", "thermocarve.calibration.target"]
    for name in core:
        source = _modules()[name].read_text(encoding="utf-8")
        assert "vtkmodules" not in source, f"{name} is a core module: numpy in, numpy out, no VTK"
    readers = [m for m in graph if m.startswith("thermocarve.readers")]
    for m in readers:
        assert not any(t.startswith(("thermocarve.filters", "thermocarve.report", "thermocarve.cli")) for t in graph[m]), (m, graph[m])
    for m in [m for m in graph if m.startswith("thermocarve.calibration")]:
        assert not any(t.startswith(("thermocarve.filters", "thermocarve.simulation", "thermocarve.cli")) for t in graph[m]), (m, graph[m])
