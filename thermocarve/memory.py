"""How much memory a run may take, checked before it starts.

Every view's frame, mask and carving tables are held while the scan is reconstructed:
about :data:`BYTES_PER_PIXEL` bytes a pixel a view (measured: 12.5 after carving, 15 at
its peak, on 320x240 frames from 72 to 216 views), so a stage that would not fit says
so before it reads the first frame. The budget is, in this order, what
:func:`set_budget` was given (``--memory-budget`` on the command line), the environment
variable ``THERMOCARVE_MEMORY_BUDGET`` (GB), or 80 % of the memory available now.
"""
from __future__ import annotations

import os

from .errors import InputError

__all__ = ["BYTES_PER_PIXEL", "available_bytes", "budget_bytes", "set_budget", "check_frames_fit"]

BYTES_PER_PIXEL = 16
_BUDGET = None


def available_bytes():
    """The memory available now (``MemAvailable``; else free pages), in bytes."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def set_budget(gigabytes):
    """The budget for the runs that follow, in GB (``None``: the default)."""
    global _BUDGET  # one setting for the process, like the command line
    if gigabytes is not None and not (isinstance(gigabytes, (int, float)) and gigabytes > 0 and gigabytes == gigabytes):
        msg = f"the memory budget must be a positive number of GB, got {gigabytes!r}"
        raise InputError(msg)
    _BUDGET = None if gigabytes is None else float(gigabytes) * 1e9


def budget_bytes():
    """``(bytes, where the budget comes from)``."""
    if _BUDGET is not None:
        return _BUDGET, "--memory-budget"
    env = os.environ.get("THERMOCARVE_MEMORY_BUDGET")
    if env:
        try:
            value = float(env)
        except ValueError:
            value = float("nan")
        if not value > 0:
            msg = f"THERMOCARVE_MEMORY_BUDGET must be a positive number of GB, got {env!r}"
            raise InputError(msg)
        return value * 1e9, "THERMOCARVE_MEMORY_BUDGET"
    available = available_bytes()
    return (None, "unknown") if available is None else (0.8 * available, "80 % of the memory available")


def check_frames_fit(sizes, what="the scan"):
    """Refuse, before anything is read, views whose frames would not fit the budget.
    ``sizes``: ``(width, height)`` of every view."""
    pixels = sum(int(w) * int(h) for w, h in sizes)
    need = BYTES_PER_PIXEL * pixels
    budget, source = budget_bytes()
    if budget is not None and need > budget:
        per_view = need / max(1, len(sizes))
        msg = (f"{what}: {len(sizes)} views of {pixels / max(1, len(sizes)) / 1e6:.2g} Mpixel need about {need / 1e9:.3g} GB "
               f"({BYTES_PER_PIXEL} bytes a pixel a view), more than the budget of {budget / 1e9:.3g} GB ({source}); "
               f"at most {int(budget // per_view)} such views fit: use fewer views (every k-th), smaller frames, or "
               f"--memory-budget GB on a machine with more memory")
        raise InputError(msg)
    return need
