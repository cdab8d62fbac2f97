"""Outputs that never destroy inputs and are never found half written.

- :func:`check_outputs` refuses an output path that is one of the inputs (or inside an
  input folder where it would replace an input file);
- :func:`folder_written_whole` writes a folder aside and puts it in place only when it
  is complete: a run that is interrupted leaves the previous folder as it was, never a
  mix of old and new files.
"""
from __future__ import annotations

import os
import shutil
from contextlib import contextmanager
from pathlib import Path

from .errors import InputError

__all__ = ["check_outputs", "folder_written_whole", "write_bytes_atomic"]


def _resolved(path):
    return Path(path).expanduser().resolve()


def check_outputs(*, inputs, files=None, folders=None):
    """Raise :class:`~thermocarve.errors.InputError` when an output would destroy an
    input: an output file that is an input file, an output folder (replaced whole) that
    is or holds an input, or two output files that are one. Each argument maps a label
    (``"-o"``, ``"the scan"``) to a path."""
    ins = {k: _resolved(v) for k, v in inputs.items() if v is not None}
    outs = {k: _resolved(v) for k, v in (files or {}).items() if v is not None}
    for o_label, o in outs.items():
        for i_label, i in ins.items():
            if o == i:
                msg = f"{o_label} {o} is {i_label}: the output would overwrite it; write it somewhere else"
                raise InputError(msg)
    for o_label, o in ((k, _resolved(v)) for k, v in (folders or {}).items() if v is not None):
        for i_label, i in ins.items():
            if i == o or i.is_relative_to(o):
                msg = f"{o_label} {o} holds {i_label} {i}: the folder is replaced whole; write it somewhere else"
                raise InputError(msg)
    labels = list(outs)
    for a in range(len(labels)):
        for b in range(a + 1, len(labels)):
            if outs[labels[a]] == outs[labels[b]]:
                msg = f"{labels[a]} and {labels[b]} are the same file ({outs[labels[a]]}): give them different names"
                raise InputError(msg)


@contextmanager
def folder_written_whole(folder):
    """Yield a staging folder beside ``folder``; when the block ends without an error the
    staging folder replaces ``folder`` (the old one removed after the swap); on an error
    the staging folder is removed and ``folder`` stays as it was."""
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    staging = folder.with_name(f".{folder.name}.partial")
    old = folder.with_name(f".{folder.name}.old")
    for leftover in (staging, old):
        if leftover.exists():
            shutil.rmtree(leftover)
    staging.mkdir()
    try:
        yield staging
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    if folder.exists():
        folder.rename(old)
    staging.rename(folder)
    shutil.rmtree(old, ignore_errors=True)


def write_bytes_atomic(path, data):
    """``data`` (bytes) under ``path``: written to a temporary name in the same folder,
    flushed to disk, renamed (and the folder's entry flushed)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    try:
        fd = os.open(path.parent, os.O_RDONLY)
    except OSError:
        return path
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    return path
