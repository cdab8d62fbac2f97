"""Threads for the work that numpy and the compiled kernels do without Python's lock:
how many (``THERMOCARVE_THREADS``, default the machine's cores up to 4) and an ordered
map over them. Results never depend on the number of threads."""
from __future__ import annotations

import os
from collections import deque
from concurrent.futures import ThreadPoolExecutor

__all__ = ["worker_count", "ordered_map", "ordered_imap"]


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


def ordered_imap(fn, items):
    """``fn(x) for x in items`` as a generator, in order, the calls shared among
    :func:`worker_count` threads; at most two calls a thread run ahead of the consumer
    (so that a scan's frames are not all held twice while they are handed on)."""
    items = list(items)
    workers = worker_count(len(items))
    if workers == 1:
        for x in items:
            yield fn(x)
        return
    with ThreadPoolExecutor(max_workers=workers) as pool:
        rest = iter(items)
        pending = deque(pool.submit(fn, x) for _, x in zip(range(2 * workers), rest))
        try:
            while pending:
                result = pending.popleft().result()
                for x in rest:
                    pending.append(pool.submit(fn, x))
                    break
                yield result
        finally:
            for future in pending:
                future.cancel()
