"""The kernel threads: a compiled kernel's work items shared by a pool of Python threads.

The compiled kernels (the evaluation, :mod:`cgaplan.objective.kernel`; the breeding,
:mod:`cgaplan.cga.breed`; chained IK and the projection, :mod:`cgaplan.model.dls_kernel`) are
plain numba functions compiled with ``nogil=True``.  :func:`run_shared` runs one on the
calling thread and the pool's at once, on all the items, and each thread claims the next
``chunk`` of them from a shared counter as it goes (:func:`fetch_add`, one atomic step),
until none are left.  Waking a pool thread takes 80–140 µs here (median; 260–370 µs at the
90th percentile), a tenth of an evaluation, and with fixed halves the calling thread
waited that long for the pool's half; with claims it does the items the pool thread has
not reached, and it returns once every claimed item is done, without waiting for a pool
thread that claimed none.  :func:`run_rows` keeps a call of few rows in this thread.

Why not ``prange``: ``parallel=True`` costs 2–3 s of compile per kernel on a cold
cache (the parfor passes, then a second LLVM pass over the outlined loop and all it
calls), most of a fresh install's first run, for nothing the pool does not do.

The thread count is numba's, per calling thread: :func:`set_threads`, or
``numba.set_num_threads`` (a Dask worker sets 1 for itself), default
``NUMBA_NUM_THREADS`` or every core.  Each work item is computed by one thread, by the
same code whichever thread that is and apart from every other item, so results do not
depend on the count or on which thread claimed what.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, Callable

import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.core.extending import intrinsic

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
            # the calling thread claims its share itself
            _pool = ThreadPoolExecutor(max_workers=max(1, _max_threads() - 1),
                                       thread_name_prefix="cgaplan-kernel")
        return _pool


CLAIMED, DONE = 0, 1  # the two counters of a :func:`run_shared` call's state


@intrinsic
def fetch_add(typingctx, counters, i, v):  # type: ignore[no-untyped-def]
    """``counters[i] += v`` as one atomic step (sequentially consistent); the value before.

    For a 1-d int64 array.  An intrinsic, not a jitted function: it is emitted into each
    kernel that calls it (LLVM's ``atomicrmw add``), so it has no compile or cache of its own.
    """
    if not (isinstance(counters, types.Array) and counters.dtype == types.int64 and counters.ndim == 1):
        return None
    sig = types.int64(counters, types.intp, types.int64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [args[1]])
        return builder.atomic_rmw("add", ptr, args[2], "seq_cst")
    return sig, codegen


def run_shared(kernel: Callable[..., Any], n_items: int, chunk: int, *args: Any) -> None:
    """``kernel(state, n_items, chunk, *args)`` on every kernel thread at once.

    ``kernel`` must release the GIL and claim its items ``chunk`` at a time: ``lo =
    fetch_add(state, CLAIMED, chunk)`` until ``lo >= n_items``, adding the count of each
    claim it finished to ``state[DONE]``, and return ``fetch_add(state, DONE, 0)`` on leaving
    (the count it then saw done).  Each item's results go to arrays among ``args``, apart
    from every other item's.
    """
    state = np.zeros(2, dtype=np.int64)
    n_threads = min(numba.get_num_threads(), -(-n_items // max(1, chunk)))
    if n_threads <= 1:
        kernel(state, n_items, chunk, *args)
        return
    pool = _get_pool()
    futures: list[Future] = [pool.submit(kernel, state, n_items, chunk, *args) for _ in range(n_threads - 1)]
    try:
        done = kernel(state, n_items, chunk, *args)
    except BaseException:  # a Ctrl-C as the kernel returned: the pool's threads end before the arrays go
        for f in futures:
            f.cancel() or f.result()
        raise
    if done < n_items:
        # a pool thread is still on items it claimed: wait for it (which also passes on its error)
        for f in futures:
            f.result()
    # else every item is done; a pool thread that claimed none may still start, find none left and
    # return, touching nothing (it holds ``state`` and ``args`` alive until then)


THREADED_FROM = 64  # :func:`run_rows` splits its rows over the kernel threads from this many on


def run_rows(kernel: Callable[..., Any], n_rows: int, chunk: int, *args: Any) -> None:
    """:func:`run_shared`, but fewer than :data:`THREADED_FROM` rows in this thread alone: they
    cost less than waking another (tens of microseconds or more)."""
    if n_rows >= THREADED_FROM:
        run_shared(kernel, n_rows, chunk, *args)
    else:
        kernel(np.zeros(2, dtype=np.int64), n_rows, chunk, *args)
