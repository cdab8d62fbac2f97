"""Acquisition: the synthetic rig (:mod:`.simulator`, :mod:`.objects`), and the
calibration and capture of real rigs."""
