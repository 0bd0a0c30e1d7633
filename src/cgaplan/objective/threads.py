"""The kernel threads: a compiled kernel's work items split over a pool of Python threads.

The fused kernels (:mod:`cgaplan.objective.kernel`, :mod:`cgaplan.cga.breed`) are
plain numba functions compiled with ``nogil=True`` that do the work items
``lo .. hi - 1``; :func:`run_chunks` cuts ``0 .. n - 1`` into one contiguous chunk
per thread (the static schedule numba's ``prange`` uses) and runs them at once,
the first chunk in the calling thread.

Why not ``prange``: ``parallel=True`` costs 2–3 s of compile per kernel on a cold
cache (the parfor passes, then a second LLVM pass over the outlined loop and all it
calls), most of a fresh install's first run, for nothing the pool does not do.

The thread count is numba's, per calling thread: :func:`set_threads`, or
``numba.set_num_threads`` (a Dask worker sets 1 for itself), default
``NUMBA_NUM_THREADS`` or every core.  Each work item is computed by one thread in a
fixed order, so results do not depend on the count.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, Callable

import numba

_pool: ThreadPoolExecutor | None = None
_pool_lock = threading.Lock()


def _max_threads() -> int:
    # numba.config sets its attributes at import from the environment, out of mypy's sight
    return int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]


def set_threads(n: int | None) -> int:
    """Use ``n`` threads (default: NUMBA_NUM_THREADS if set, else every core); returns the count."""
    if n is None:
        env = os.environ.get("NUMBA_NUM_THREADS")
        n = int(env) if env else _max_threads()
    n = max(1, min(int(n), _max_threads()))
    numba.set_num_threads(n)
    return n


def _get_pool() -> ThreadPoolExecutor:
    global _pool
    with _pool_lock:
        if _pool is None:
            # the calling thread does one chunk itself
            _pool = ThreadPoolExecutor(max_workers=max(1, _max_threads() - 1),
                                       thread_name_prefix="cgaplan-kernel")
        return _pool


def chunks(n_items: int, n_threads: int) -> list[tuple[int, int]]:
    """``0 .. n_items - 1`` in ``n_threads`` contiguous chunks as even as can be, none empty.

    >>> chunks(10, 3)
    [(0, 4), (4, 7), (7, 10)]
    >>> chunks(2, 4)
    [(0, 1), (1, 2)]
    """
    n = max(1, min(n_threads, n_items))
    base, extra = divmod(n_items, n)
    out, lo = [], 0
    for k in range(n):
        hi = lo + base + (1 if k < extra else 0)
        out.append((lo, hi))
        lo = hi
    return out


def run_chunks(kernel: Callable[..., Any], n_items: int, *args: Any) -> None:
    """``kernel(lo, hi, *args)`` over ``0 .. n_items - 1``, one chunk per kernel thread.

    ``kernel`` must release the GIL (``nogil=True``) and write its results into arrays
    among ``args``, each item's apart from the others'.
    """
    parts = chunks(n_items, numba.get_num_threads())
    if len(parts) <= 1:
        kernel(0, n_items, *args)
        return
    pool = _get_pool()
    futures: list[Future] = [pool.submit(kernel, lo, hi, *args) for lo, hi in parts[1:]]
    try:
        kernel(parts[0][0], parts[0][1], *args)
    finally:
        for f in futures:
            f.result()


THREADED_FROM = 64  # :func:`run_rows` splits its rows over the kernel threads from this many on


def run_rows(kernel: Callable[..., Any], n_rows: int, *args: Any) -> None:
    """:func:`run_chunks` for a kernel of independent rows, but fewer than :data:`THREADED_FROM`
    rows in this thread alone: they cost less than handing a chunk to another (tens of microseconds)."""
    if n_rows >= THREADED_FROM:
        run_chunks(kernel, n_rows, *args)
    else:
        kernel(0, n_rows, *args)
