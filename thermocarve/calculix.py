"""The sheet's cooling solved by CalculiX (Debian's ``calculix-ccx``): the same shell heat
problem as :class:`~thermocarve.heat.ShellHeat`, written as a heat-transfer deck, run
with ``ccx`` and read back from its ``.frd`` with the ThermoCarve reader.

The deck is in SI units (metres): S3 shell triangles of the given thickness (CalculiX
expands them into wedges through the thickness), conductivity, specific heat and
density, the initial temperature per node, a transient ``*HEAT TRANSFER`` step with
increments of at most ``dt``, ``*FILM`` and ``*RADIATE`` to the ambient on both faces (labels
``F1``/``F2`` and ``R1``/``R2``), and ``NT`` written at the requested ``*TIME POINTS``.
"""
from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from .errors import InputError
from .heat import SIGMA
from .readers.frd import parse_frd

__all__ = ["ccx_available", "write_heat_deck", "solve_with_calculix"]


def ccx_available():
    """The path of ``ccx``, or ``None``."""
    return shutil.which("ccx")


def _rows(values, per_line=8):
    values = list(values)
    return "\n".join(", ".join(f"{v:.9g}" for v in values[i : i + per_line]) for i in range(0, len(values), per_line))


def write_heat_deck(path, points, triangles, thickness, initial, times, *, rho, c, conductivity, h, ambient, emissivity, dt=1.0, length_scale=1e-3):
    """Write the heat-transfer deck ``path`` (``.inp``). ``points`` in units of
    ``length_scale`` m, ``thickness`` one value in the same unit; ``times`` (s) are
    where ``NT`` is written."""
    points = np.asarray(points, dtype=float) * length_scale
    tris = np.asarray(triangles, dtype=np.int64)
    thick = float(np.mean(thickness)) * length_scale
    initial = np.asarray(initial, dtype=float)
    times = np.unique(np.asarray(times, dtype=float))
    if times.size == 0 or times.min() <= 0:
        msg = "CalculiX output times must be positive"
        raise InputError(msg)
    end = float(times.max())
    lines = ["*HEADING", "ThermoCarve: sheet cooling after forming",
             "*NODE, NSET=Nall"]
    lines += [f"{i + 1}, {p[0]:.12g}, {p[1]:.12g}, {p[2]:.12g}" for i, p in enumerate(points)]
    lines.append("*ELEMENT, TYPE=S3, ELSET=Eall")
    lines += [f"{k + 1}, {t[0] + 1}, {t[1] + 1}, {t[2] + 1}" for k, t in enumerate(tris)]
    lines += ["*MATERIAL, NAME=SHEET", "*CONDUCTIVITY", f"{conductivity:.9g}", "*SPECIFIC HEAT", f"{c:.9g}", "*DENSITY", f"{rho:.9g}",
              "*SHELL SECTION, ELSET=Eall, MATERIAL=SHEET", f"{thick:.9g}",
              "*PHYSICAL CONSTANTS, ABSOLUTE ZERO=-273.15, STEFAN BOLTZMANN=" + f"{SIGMA:.10g}",
              "*INITIAL CONDITIONS, TYPE=TEMPERATURE"]
    lines += [f"{i + 1}, {v:.9g}" for i, v in enumerate(initial)]
    lines += ["*TIME POINTS, NAME=OUT", _rows(times),
              f"*STEP, INC={int(np.ceil(end / dt)) * 4 + 100}", "*HEAT TRANSFER", f"{dt:.9g}, {end:.9g}, {dt * 1e-3:.9g}, {dt:.9g}",
              "*FILM", f"Eall, F1, {ambient:.9g}, {h:.9g}", f"Eall, F2, {ambient:.9g}, {h:.9g}"]
    if emissivity > 0:
        lines += ["*RADIATE", f"Eall, R1, {ambient:.9g}, {emissivity:.9g}", f"Eall, R2, {ambient:.9g}, {emissivity:.9g}"]
    lines += ["*NODE FILE, TIME POINTS=OUT", "NT", "*END STEP", ""]
    Path(path).write_text("\n".join(lines), encoding="ascii")
    return Path(path)


def solve_with_calculix(points, triangles, thickness, initial, times, *, rho, c, conductivity, h, ambient, emissivity, dt=1.0, length_scale=1e-3,
                        workdir=None, timeout=600):
    """The temperature (len(times), N) at ``times`` (s, > 0) from CalculiX; the arguments
    as :class:`~thermocarve.heat.ShellHeat` and its ``solve``."""
    exe = ccx_available()
    if exe is None:
        msg = "CalculiX (ccx) is not installed: 'apt-get install calculix-ccx'"
        raise InputError(msg)
    times = np.asarray(times, dtype=float)
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        deck = write_heat_deck(Path(tmp) / "cooling.inp", points, triangles, thickness, initial, times, rho=rho, c=c, conductivity=conductivity,
                               h=h, ambient=ambient, emissivity=emissivity, dt=dt, length_scale=length_scale)
        proc = subprocess.run([exe, "-i", deck.stem], cwd=tmp, capture_output=True, text=True, timeout=timeout, env={"OMP_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"})
        frd = Path(tmp) / "cooling.frd"
        if proc.returncode != 0 or not frd.exists():
            tail = (proc.stdout + proc.stderr)[-2000:]
            msg = f"CalculiX failed (exit {proc.returncode}):\n{tail}"
            raise InputError(msg)
        result = parse_frd(frd)
    # CalculiX expands each shell node i (1-based) into three through the thickness,
    # numbered after the last node: n + 3(i-1) + 1..3, and writes the two faces' (the
    # first and third); the mid-surface is their mean
    n = len(initial)
    order = np.argsort(result.node_ids)
    lookup = result.node_ids[order]
    faces = []
    for offset in (1, 3):
        wanted = n + 3 * np.arange(n) + offset
        if not np.all(np.isin(wanted, lookup)):
            wanted = np.arange(1, n + 1)  # not expanded: the nodes as written
        faces.append(order[np.searchsorted(lookup, wanted)])
    steps = [s for s in result.steps if "NDTEMP" in s["fields"]]
    step_times = np.array([s["time"] for s in steps])
    out = np.empty((len(times), n))
    for k, t in enumerate(times):
        j = int(np.argmin(np.abs(step_times - t)))
        if abs(step_times[j] - t) > 1e-6 * max(1.0, t):
            msg = f"CalculiX wrote no temperature at {t} s (it has {step_times.tolist()})"
            raise InputError(msg)
        values = np.asarray(steps[j]["fields"]["NDTEMP"]).reshape(len(result.node_ids), -1)[:, 0]
        out[k] = 0.5 * (values[faces[0]] + values[faces[1]])
    return out
