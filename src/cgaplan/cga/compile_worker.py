"""The compile worker of :func:`cgaplan.cga.warmup.warm_up`: ``python -m cgaplan.cga.compile_worker``
reads the pickled ``(problem, config)`` on stdin and makes :func:`~cgaplan.cga.warmup.worker_share`'s
first calls, so that their compiled code lands in numba's on-disk cache for the process that
started it.  It prints nothing; its exit status says whether it succeeded."""

from __future__ import annotations

import pickle
import sys


def main() -> int:
    from cgaplan.cga.warmup import worker_share

    problem, config = pickle.loads(sys.stdin.buffer.read())
    worker_share(problem, config)
    return 0


if __name__ == "__main__":
    sys.exit(main())
