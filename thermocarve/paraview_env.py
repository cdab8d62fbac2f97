"""Starting ParaView with ThermoCarve: the environment that ``thermocarve paraview`` and
``thermocarve pvpython`` (and the tests) give ParaView's own Python.

* ``PV_PLUGIN_PATH`` -> the plugin folder (ParaView loads ``ThermoCarve.py`` at start);
* ``PYTHONPATH`` starts with ``thermocarve/_paraview_site`` whose ``sitecustomize`` fixes
  ParaView 5.11 on Python 3.11 and adds ``THERMOCARVE_PV_SITE``;
* ``THERMOCARVE_PV_SITE`` -> the site-packages that hold ThermoCarve for ParaView: an
  environment made from ParaView's Python (never one with the PyPI ``vtk`` wheel).
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

from . import plugin
from .errors import ThermoCarveError

__all__ = ["ParaViewMissing", "plugin_folder", "paraview_site", "paraview_environment", "find_executable", "run"]

INSTALL_HINT = "install ParaView (Debian/Ubuntu: sudo apt-get install paraview python3-paraview xvfb), then run 'make setup-paraview' in a ThermoCarve checkout"


class ParaViewMissing(ThermoCarveError):
    """ParaView, or a ThermoCarve installation its Python can import, is missing."""


def plugin_folder():
    return Path(plugin.__file__).resolve().parent


def _shim_folder():
    return Path(__file__).resolve().parent / "_paraview_site"


def _has_vtk_wheel(site_dir):
    return any(Path(site_dir).glob("vtk-*.dist-info"))


def paraview_site():
    """The site-packages folder(s) that hold ThermoCarve for ParaView's Python."""
    env = os.environ.get("THERMOCARVE_PV_SITE")
    if env:
        return env
    here = sysconfig.get_paths()["purelib"]
    try:
        import paraview  # noqa: F401 - this interpreter is ParaView's (e.g. the .venv-pv)

        if not _has_vtk_wheel(here):
            return here
    except ImportError:
        pass
    checkout = Path(__file__).resolve().parents[1]
    for candidate in sorted(checkout.glob(".venv-pv/lib/python3*/site-packages")):
        return str(candidate)
    msg = (
        "ThermoCarve is not installed where ParaView's Python can import it (this Python has the PyPI vtk wheel, "
        "which must not reach ParaView). Create it with 'make setup-paraview', or set THERMOCARVE_PV_SITE to the "
        "site-packages of an environment made with ParaView's Python"
    )
    raise ParaViewMissing(msg)


def paraview_environment(base=None):
    env = dict(os.environ if base is None else base)
    env["PV_PLUGIN_PATH"] = os.pathsep.join(filter(None, [str(plugin_folder()), env.get("PV_PLUGIN_PATH", "")]))
    env["THERMOCARVE_PV_SITE"] = paraview_site()
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(_shim_folder()), env.get("PYTHONPATH", "")]))
    return env


def find_executable(name):
    path = shutil.which(name)
    if path is None:
        msg = f"'{name}' is not on PATH: {INSTALL_HINT}"
        raise ParaViewMissing(msg)
    return path


# Xvfb resets itself when its last client disconnects, and a client that connects during
# that reset is dropped: XOpenDisplay fails and VTK aborts ("bad X server connection").
# Programs that open and close render windows one after another hit it now and then.
XVFB_SERVER_ARGS = "-screen 0 1280x1024x24 -noreset"


def xvfb_command(xvfb="xvfb-run"):
    """``xvfb-run`` with a free display number and a server that never resets."""
    return [xvfb, "-a", "-s", XVFB_SERVER_ARGS]


def run(program, args, *, virtual_display=None):
    """Run ``pvpython``, ``pvbatch``, ``pvserver`` or ``paraview`` with ThermoCarve's
    environment; without a display (no ``DISPLAY``) it runs under ``xvfb-run`` when that
    exists (this ParaView renders through GLX only). Returns the exit code."""
    exe = find_executable(program)
    cmd = [exe, *args]
    headless = not os.environ.get("DISPLAY")
    if virtual_display is None:
        virtual_display = headless
    if virtual_display:
        xvfb = shutil.which("xvfb-run")
        if xvfb is None and program == "paraview":
            msg = f"no display and no xvfb-run to start the ParaView GUI: {INSTALL_HINT}"
            raise ParaViewMissing(msg)
        if xvfb is not None:
            cmd = [*xvfb_command(xvfb), *cmd]
    return subprocess.call(cmd, env=paraview_environment())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(run(sys.argv[1], sys.argv[2:]))
