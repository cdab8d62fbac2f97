"""The ParaView plugin (``ThermoCarve.py``): decorated subclasses of the VTK algorithms."""
