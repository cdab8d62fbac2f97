"""Put on PYTHONPATH of ParaView's Python (pvpython, pvbatch, pvserver, the GUI) by
ThermoCarve (``thermocarve paraview``, ``thermocarve pvpython`` and the tests).

1. ParaView 5.11's ``paraview/detail/pythonalgorithm.py`` imports ``inspect.getargspec``,
   which Python 3.11 removed, so no Python plugin loads. This restores the name before
   ParaView imports that module; newer ParaView does not need it and is unaffected.
2. ``THERMOCARVE_PV_SITE`` (folders separated by ``os.pathsep``) names the
   site-packages of the environment that holds ThermoCarve for ParaView; they are added
   with ``site.addsitedir`` so that their ``.pth`` files (editable installs) work too.
"""
import inspect
import os
import site

if not hasattr(inspect, "getargspec"):
    inspect.getargspec = inspect.getfullargspec  # type: ignore[attr-defined]

for _folder in filter(None, os.environ.get("THERMOCARVE_PV_SITE", "").split(os.pathsep)):
    if os.path.isdir(_folder):
        site.addsitedir(_folder)
