"""The kernel threads (:mod:`cgaplan.model.threads`): claims from a shared counter do every
item once, whatever the thread count, the chunk, or how late a pool thread starts."""

import doctest
import threading

import numba
import numpy as np
import pytest
from numba import njit

from cgaplan.model import threads
from cgaplan.model.threads import CLAIMED, DONE, fetch_add, run_shared, set_threads


@njit(nogil=True, cache=False)
def _count_many(counters, times):
    for _ in range(times):
        fetch_add(counters, 1, 1)
    return fetch_add(counters, 0, 3)  # the value before: a plain read would not tell


@njit(nogil=True, cache=False)
def _mark(state, n, chunk, hits, who, tag, work):
    # every item: one hit, the tag of the thread that did it, and some work to interleave the threads
    while True:
        lo = fetch_add(state, CLAIMED, chunk)
        if lo >= n:
            break
        hi = min(lo + chunk, n)
        for p in range(lo, hi):
            acc = 0.0
            for k in range(work):
                acc += np.sqrt(p + k)
            hits[p] += 1
            who[p] = tag[0] if acc >= 0.0 else -1
        fetch_add(state, DONE, hi - lo)
    return fetch_add(state, DONE, 0)


def test_fetch_add_is_one_atomic_step():
    counters = np.zeros(2, dtype=np.int64)
    assert _count_many(counters, 0) == 0 and counters.tolist() == [3, 0]
    workers = [threading.Thread(target=_count_many, args=(counters, 200_000)) for _ in range(4)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    assert counters.tolist() == [3 + 4 * 3, 800_000]  # a plain += would lose increments


@pytest.mark.parametrize("n_threads", [1, 2, 3])
@pytest.mark.parametrize("n, chunk", [(0, 4), (1, 8), (37, 1), (500, 8), (501, 64)])
def test_every_item_is_done_once(n_threads, n, chunk):
    before = numba.get_num_threads()
    try:
        set_threads(n_threads)
        hits = np.zeros(n, dtype=np.int64)
        who = np.zeros(n, dtype=np.int64)
        run_shared(_mark, n, chunk, hits, who, np.array([7]), 2000)
        assert hits.tolist() == [1] * n and (who == 7).all()
    finally:
        numba.set_num_threads(before)


def test_the_call_returns_with_every_item_done_even_when_the_pool_is_busy(monkeypatch):
    """With the pool thread held up (it starts after the call has returned), the calling thread
    claims every item and returns with all of them done; the late call then claims none and
    writes nothing."""
    if threads._max_threads() < 2:
        pytest.skip("one core: no pool thread")
    before = numba.get_num_threads()
    gate = threading.Event()
    pool = threads._get_pool()
    blocker = pool.submit(gate.wait, 30)  # the pool's one thread is busy until the gate opens
    try:
        set_threads(2)
        hits = np.zeros(300, dtype=np.int64)
        who = np.zeros(300, dtype=np.int64)
        run_shared(_mark, 300, 8, hits, who, np.array([1]), 100)
        assert hits.tolist() == [1] * 300  # done before the pool thread could start
        snapshot = hits.copy()
    finally:
        gate.set()
        blocker.result()
        numba.set_num_threads(before)
    pool.submit(lambda: None).result()  # the late call has run by now
    np.testing.assert_array_equal(hits, snapshot)


def test_worked_examples():
    assert doctest.testmod(threads).failed == 0
