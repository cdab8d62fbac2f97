"""Readers of thermal frames, scans, rigs and FEA results."""
