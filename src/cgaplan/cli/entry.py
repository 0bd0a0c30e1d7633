"""The ``cgaplan`` console script: the command line, and Ctrl-C while it is still importing.

Importing the command line (numpy, numba, pydantic, typer, rich) takes a second or
more; a Ctrl-C then would print a KeyboardInterrupt traceback from deep inside an
import.  This module imports nothing heavy itself, so the ``try`` below covers the
whole start.

The cyclic garbage collector, for this process only (a library caller's process is
left as it is):

* off while the command line and the command's module are imported: that start
  allocates some 80 000 objects (modules, classes, functions, numba's and
  pydantic's tables) that live until the process ends, and the collector would
  walk them again and again (about 50 ms) without freeing any;
* then those objects are frozen (:func:`gc.freeze`: never walked again) and the
  collector is on for the command itself, so that a long run's garbage is collected
  as ever, at the cost of walking only what the command allocates;
* a young collection every ``YOUNG_THRESHOLD`` allocations (Python's default: 700):
  loading the first kernel makes numba's typing and lowering tables, another
  60 000 long-lived objects, which made some 130 collections (about 30 ms, with
  full ones among them) and now make a few; the command's own garbage waits at
  most that many allocations longer (its arrays and records are freed as ever,
  when the last reference goes);
* frozen again at exit, so that the interpreter's last collections do not walk
  every object just before the process frees them all (another 50 ms or more).

OpenBLAS (numpy's, and scipy's, which numba loads with its first kernel): each of
its threads busy-waits for work for a while after it starts and after each call
it helps with: a core's worth of spinning for 50–130 ms per library at every
start, taken from this process's own threads wherever cores are few or busy.
Most of the command line's matrix products are small enough to stay on the
calling thread, so here OpenBLAS's threads sleep at once instead
(``OPENBLAS_THREAD_TIMEOUT``, its shortest wait): a larger product still has them
do their share, woken from sleep; their number, and every result, stay as they
were.  A value the user set is kept; child processes inherit it.
"""

from __future__ import annotations

import gc
import os
import signal
import sys

YOUNG_THRESHOLD = 10_000  # allocations between young collections while a command runs


# what numba's kernels module imports, only to learn whether np.dot could call a BLAS
SCIPY_BLAS = ("scipy.linalg.cython_blas", "scipy.linalg.cython_lapack")


def numba_without_scipy_blas() -> None:
    """Load numba's array kernels (:mod:`numba.np.arraymath`) without scipy.linalg.

    On loading, that module asks whether scipy's BLAS is there (it decides whether
    ``np.correlate`` may use it), and the asking imports scipy.linalg and its
    OpenBLAS: some 120 ms of this process's start, for nothing, as cgaplan's kernels
    call no BLAS.  Here the question is answered "no" (the modules stand as absent
    while numba asks), then scipy is left importable as ever: anything that imports
    it later (toppra, for a trajectory's timing) gets all of it, and numba's ``np.dot``
    and ``np.linalg`` still import it when a kernel uses them.
    """
    hidden = [name for name in SCIPY_BLAS if name not in sys.modules]
    for name in hidden:
        sys.modules[name] = None  # type: ignore[assignment]  # import machinery: "not installed"
    try:
        import numba.np.arraymath  # noqa: F401
    finally:
        for name in hidden:
            if name in sys.modules and sys.modules[name] is None:
                del sys.modules[name]


def entry() -> None:
    """Run ``cgaplan`` with the arguments of this process and exit with its status."""
    # 2**4 cycles, OpenBLAS's least; read when numpy (and later scipy) loads it
    os.environ.setdefault("OPENBLAS_THREAD_TIMEOUT", "4")
    gc.disable()
    try:
        from cgaplan.cli.app import load_command, main

        if len(sys.argv) > 1:
            load_command(sys.argv[1])  # as running it would, while the collector is off
        if "numba" in sys.modules:
            numba_without_scipy_blas()
        gc.freeze()
        gc.set_threshold(YOUNG_THRESHOLD, *gc.get_threshold()[1:])
        gc.enable()
        status = main()
    except KeyboardInterrupt:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not interrupt the message
        sys.stderr.write("error: interrupted\n")
        sys.stderr.flush()
        status = 130
    gc.freeze()
    sys.exit(status)
