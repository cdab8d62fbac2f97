"""Acquisition hardware: turntable and camera drivers, capture sessions, and their
emulators (the calibration lives in :mod:`thermocarve.calibration`, the synthetic rig in
:mod:`thermocarve.simulation`)."""
