"""Subcommands that start ParaView with the plugin: ``pvpython``, ``pvbatch`` and ``paraview``."""
from __future__ import annotations

import argparse
import os

from .. import paraview_env


def main_pvpython(args):
    return paraview_env.run("pvpython", [args.script, *args.args])


def main_pvbatch(args):
    """pvbatch in this process' place (``os.execve``), so that under ``mpiexec`` each
    rank is the pvbatch process MPI started; a pipeline that renders nothing needs no
    display."""
    program = paraview_env.find_executable("pvbatch")
    os.execve(program, [program, args.script, *args.args], paraview_env.paraview_environment())


def main_paraview(args):
    return paraview_env.run("paraview", list(args.files), virtual_display=False if os.environ.get("DISPLAY") else None)


def register(sub):
    p = sub.add_parser("pvpython", help="run a pvpython script with the ThermoCarve plugin loaded",
                       description="Run a pvpython script with ThermoCarve's plugin and environment (the ParaView 5.11 fix, PV_PLUGIN_PATH).")
    p.add_argument("script", metavar="SCRIPT")
    p.add_argument("args", nargs=argparse.REMAINDER, metavar="ARGS")
    p.set_defaults(func=main_pvpython)
    p = sub.add_parser("pvbatch", help="run a pvbatch script with the ThermoCarve plugin loaded (under mpiexec: on N ranks)",
                       description="Run a pvbatch script with ThermoCarve's plugin and environment, e.g. "
                                   "'mpiexec -n 2 thermocarve pvbatch docs/examples/parallel.py SCAN_DIR OUT.vtp' (docs/paraview.md).")
    p.add_argument("script", metavar="SCRIPT")
    p.add_argument("args", nargs=argparse.REMAINDER, metavar="ARGS")
    p.set_defaults(func=main_pvbatch)
    p = sub.add_parser("paraview", help="open the ParaView GUI with the ThermoCarve plugin loaded",
                       description="Open ParaView with ThermoCarve's plugin (ThermoCarve menu) and environment.")
    p.add_argument("files", nargs="*", metavar="FILES")
    p.set_defaults(func=main_paraview)
