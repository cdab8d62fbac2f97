"""Put on PYTHONPATH of ParaView's Python (pvpython, pvbatch, the GUI) by ThermoCarve.

ParaView 5.11's ``paraview/detail/pythonalgorithm.py`` imports ``inspect.getargspec``,
which Python 3.11 removed, so no Python plugin loads. This restores the name before
ParaView imports that module; newer ParaView does not need it and is unaffected.
"""
import inspect

if not hasattr(inspect, "getargspec"):
    inspect.getargspec = inspect.getfullargspec  # type: ignore[attr-defined]
