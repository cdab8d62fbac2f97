"""Threads for the work that numpy and the compiled kernels do without Python's lock:
how many (``THERMOCARVE_THREADS``, default the machine's cores up to 4) and an ordered
map over them. Results never depend on the number of threads."""
from __future__ import annotations

import os
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from functools import cache

try:
    from threadpoolctl import ThreadpoolController
except ImportError:  # (a dependency, but without it BLAS only keeps its own threads)
    ThreadpoolController = None

__all__ = ["worker_count", "ordered_map", "ordered_imap", "blas_on_one_thread"]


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


@cache
def _blas_controller():
    return None if ThreadpoolController is None else ThreadpoolController()


@contextmanager
def blas_on_one_thread():
    """BLAS (OpenBLAS, MKL, ...) on one thread a call while ours work side by side on
    what calls it (SuperLU's factorisations): Debian's OpenBLAS starts threads of its own
    in each call, and two of ours then fight over the cores (six factorisations of the demo
    cup's heat matrix: 0.23 s one after the other, 0.47-0.66 s side by side, 0.21-0.28 s
    side by side with this). The same results; BLAS's own setting is back afterwards.
    Nothing where threadpoolctl is missing."""
    controller = _blas_controller()
    if controller is None:
        yield
        return
    with controller.limit(limits=1, user_api="blas"):
        yield
