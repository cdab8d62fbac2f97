"""The readers' error: a ``ValueError`` whose message names the path and what is wrong."""


class ReadError(ValueError):
    """A file that cannot be read; the message names the path and what is wrong."""
