"""ThermoCarve's errors: one base class, one subclass per part of the pipeline.

Every error a user can cause (a bad file, a bad option, a calibration that cannot
proceed) is a :class:`ThermoCarveError` and also a ``ValueError``; its message names the
file and the field, or the argument and the rule. The command line prints these (and
``OSError``) as ``thermocarve CMD: error: ...`` with exit code 2; anything else is a bug
and raises with its traceback.
"""
from __future__ import annotations

__all__ = [
    "ThermoCarveError",
    "InputError",
    "ScanError",
    "ReadError",
    "CameraError",
    "CalibrationError",
    "CarvingError",
    "SimulationError",
    "ComparisonError",
    "DeviceError",
]


class ThermoCarveError(ValueError):
    """Base of every error a user's input can cause (also a ``ValueError``)."""


class InputError(ThermoCarveError):
    """An argument or option outside its rule; the message names it, its value and the rule."""


class ScanError(ThermoCarveError):
    """A scan folder or ``scan.json`` that cannot be used; the message names the file and field."""


class ReadError(ThermoCarveError):
    """A file that cannot be read; the message names the path and what is wrong."""


class CameraError(ThermoCarveError):
    """A camera, rig or ``camera.json``/``rig.json`` that is not valid."""


class CalibrationError(ThermoCarveError):
    """Calibration cannot proceed: no target found, too few images, sizes that differ, a
    target spec that does not parse."""


class CarvingError(ThermoCarveError):
    """The silhouettes and cameras do not define a hull."""


class SimulationError(ThermoCarveError):
    """A simulation setting outside its rule."""


class ComparisonError(ThermoCarveError):
    """Measured and predicted fields that cannot be compared."""


class DeviceError(ThermoCarveError):
    """A turntable or camera that does not answer, answers wrongly, or reports a fault;
    the message names the device and what it said."""
