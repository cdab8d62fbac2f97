import threading
import time

import pytest

from thermocarve.threads import ordered_imap, ordered_map, worker_count


@pytest.mark.parametrize("threads", ["1", "2", "4"])
def test_ordered_imap_gives_the_calls_in_order(monkeypatch, threads):
    monkeypatch.setenv("THERMOCARVE_THREADS", threads)
    items = list(range(23))

    def slow_square(x):
        time.sleep(0.001 * ((7 * x) % 5))  # finished out of order
        return x * x

    assert list(ordered_imap(slow_square, items)) == [x * x for x in items]
    assert ordered_map(slow_square, items) == [x * x for x in items]
    assert worker_count(len(items)) == int(threads)


def test_ordered_imap_runs_at_most_two_calls_a_thread_ahead(monkeypatch):
    monkeypatch.setenv("THERMOCARVE_THREADS", "2")
    started = []
    lock = threading.Lock()

    def record(x):
        with lock:
            started.append(x)
        return x

    results = ordered_imap(record, range(20))
    for expected in range(20):
        assert next(results) == expected
        time.sleep(0.01)  # the threads have had time to run what they were given
        with lock:
            assert len(started) <= expected + 1 + 4  # the one handed on, and at most 2 x 2 ahead
    assert sorted(started) == list(range(20))


def test_ordered_imap_raises_the_first_failure_in_order(monkeypatch):
    monkeypatch.setenv("THERMOCARVE_THREADS", "2")

    def fails_at_five(x):
        if x == 5:
            msg = "frame 5"
            raise ValueError(msg)
        return x

    got = []
    with pytest.raises(ValueError, match="frame 5"):
        for x in ordered_imap(fails_at_five, range(12)):
            got.append(x)
    assert got == [0, 1, 2, 3, 4]


def test_blas_runs_on_one_thread_inside_and_as_before_after():
    """BLAS on one thread a call inside ``blas_on_one_thread`` (the factorisations side by
    side), and its own setting back afterwards."""
    import scipy.sparse.linalg  # noqa: F401  (scipy's BLAS loaded, as where the heat solver uses it)
    from threadpoolctl import threadpool_info, threadpool_limits

    from thermocarve.threads import blas_on_one_thread

    def blas():
        return {i["filepath"]: i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}

    with threadpool_limits(limits=2, user_api="blas"):  # (two threads, whatever this machine's cores)
        before = blas()
        assert 2 in before.values()  # numpy's and scipy's BLAS are seen (a build without threads stays at 1)
        with blas_on_one_thread():
            assert set(blas().values()) == {1}
        assert blas() == before
