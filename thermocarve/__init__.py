"""ThermoCarve: the 3D temperature of a freshly stamped part from infrared images,
compared with what the forming simulation predicts.

Subpackages: :mod:`thermocarve.acquisition` (simulator, calibration, devices),
:mod:`thermocarve.filters` (reconstruction and comparison stages),
:mod:`thermocarve.readers` (file formats), :mod:`thermocarve.plugin` (ParaView).
This package holds the shared vocabulary: camera and rig model, scan format, CLI.
"""
from ._version import __version__
from .camera import Camera, Ring, TurntableRig, decompose_projection
from .scan import Scan, ScanError, View, load_scan, save_scan

__all__ = ["__version__", "Camera", "Ring", "TurntableRig", "decompose_projection", "Scan", "ScanError", "View", "load_scan", "save_scan"]
