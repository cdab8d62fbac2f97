"""Threads for the work that numpy and the compiled kernels do without Python's lock:
how many (``THERMOCARVE_THREADS``, default the machine's cores up to 4) and an ordered
map over them. Results never depend on the number of threads."""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

__all__ = ["worker_count", "ordered_map"]


def worker_count(n_tasks):
    """Threads for ``n_tasks`` independent tasks: ``THERMOCARVE_THREADS`` (1: one task at a
    time) or the machine's cores, at most 4, and never more than the tasks."""
    wanted = os.environ.get("THERMOCARVE_THREADS")
    n = int(wanted) if wanted and wanted.isdigit() and int(wanted) > 0 else min(4, os.cpu_count() or 1)
    return max(1, min(n, n_tasks))


def ordered_map(fn, items):
    """``[fn(x) for x in items]``, the calls shared among :func:`worker_count` threads."""
    items = list(items)
    workers = worker_count(len(items))
    if workers == 1:
        return [fn(x) for x in items]
    with ThreadPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(fn, items))
