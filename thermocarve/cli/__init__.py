"""The ``thermocarve`` command line: a thin layer over the Python API, one module per
command group (argument parsing and printing only). A command imports the stages it
runs when it runs: building the parser loads none of them (``thermocarve --help``
starts in about a second)."""
from __future__ import annotations

import argparse
import sys

from .._version import __version__
from ..errors import ThermoCarveError
from ..memory import set_budget
from . import acquisition, calibration, comparison, files, paraview, planning, reconstruction, simulation
from .progress import Progress

__all__ = ["main", "build_parser", "Progress"]

GROUPS = (simulation, acquisition, calibration, reconstruction, comparison, planning, files, paraview)


def build_parser():
    parser = argparse.ArgumentParser(prog="thermocarve", description="3D infrared thermography of stamped parts, compared with forming simulation.")
    parser.add_argument("--version", action="version", version=f"thermocarve {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for group in GROUPS:
        group.register(sub)
    return parser


def main(argv=None):
    """Run one subcommand; a user's error (:class:`~thermocarve.errors.ThermoCarveError`,
    ``OSError``) is printed with exit code 2, a bug raises with its traceback."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        set_budget(getattr(args, "memory_budget", None))
        return args.func(args)
    except (ThermoCarveError, OSError) as exc:
        print(f"thermocarve {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
