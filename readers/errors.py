"""The readers' errors and warnings (see :mod:`thermocarve.errors`)."""
from pathlib import Path

from ..errors import ReadError

__all__ = ["ReadError", "FeaReadWarning", "read_file_bytes"]


class FeaReadWarning(UserWarning):
    """Something guessed or left out while reading an FEA result (a unit, steps of a file
    cut short)."""


def read_file_bytes(path):
    """The bytes of a file; a :class:`ReadError` naming it when it cannot be read."""
    try:
        return Path(path).read_bytes()
    except OSError as exc:
        msg = f"{path}: cannot read: {exc}"
        raise ReadError(msg) from exc
