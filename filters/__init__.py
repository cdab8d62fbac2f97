"""Reconstruction and comparison stages: each a core function (numpy, no VTK) and a
VTK algorithm around it."""
