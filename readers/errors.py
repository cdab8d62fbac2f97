"""The readers' errors and warnings (see :mod:`thermocarve.errors`)."""
from ..errors import ReadError

__all__ = ["ReadError", "FeaReadWarning"]


class FeaReadWarning(UserWarning):
    """Something guessed or left out while reading an FEA result (a unit, steps of a file
    cut short)."""
