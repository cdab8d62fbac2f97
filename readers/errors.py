"""The readers' error (see :mod:`thermocarve.errors`)."""
from ..errors import ReadError

__all__ = ["ReadError"]
