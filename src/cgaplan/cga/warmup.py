"""Compile a run's kernels before it starts, and say whether that meant compiling.

numba compiles a kernel on its first call with new argument types and keeps it
in its on-disk cache (``__pycache__`` beside the sources, or ``NUMBA_CACHE_DIR``);
later processes load it from there in a fraction of a second.  The first run
after an install (or after an edit of a kernel's source) compiles for seconds.
:func:`warm_up` makes those first calls on a one-individual population before
the run, so that the planning time excludes compiling, and the caller can tell
the user that it is compiling while it does.

Which calls: the fused evaluation (:class:`cgaplan.objective.kernel.FastEvaluator`,
specialised by the world's features) and the jump count when ``kernel`` is
``numba``, the fused breeding when the breeder uses it, the branch extension
when ``extend_rate > 0``, the compiled shape distances of the swept check when the world holds
shapes other than spheres.  Their draws come from a generator of their own, so the
run's random stream is untouched.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
from numba.core import event

from cgaplan.cga.breed import breed_fused, draw_breeding, extend_branch
from cgaplan.cga.config import PlannerConfig
from cgaplan.cga.offspring import make_breeder
from cgaplan.model.problem import Problem
from cgaplan.objective.kernel import shape_clearance_compiled
from cgaplan.objective.objective import Objective

# called with None when compiling starts, then with the seconds the warm-up took
CompileNotice = Callable[[float | None], None]


@dataclass(frozen=True)
class Warmup:
    """What preparing the kernels cost: ``seconds`` in all (compiling them, or loading them
    from numba's cache), and whether any had to be compiled."""

    seconds: float
    compiled: bool


class CompileWatch(event.Listener):
    """While entered, notes numba compiling anything (a cache miss; a cache load is no
    compile) and calls ``notice(None)`` the first time."""

    def __init__(self, notice: CompileNotice | None = None):
        self.notice = notice
        self.compiled = False

    def on_start(self, ev: event.Event) -> None:
        if not self.compiled:
            self.compiled = True
            if self.notice is not None:
                self.notice(None)

    def on_end(self, ev: event.Event) -> None:
        pass

    def __enter__(self) -> CompileWatch:
        event.register("numba:compile", self)
        return self

    def __exit__(self, *exc: object) -> None:
        event.unregister("numba:compile", self)


def warm_up(problem: Problem, config: PlannerConfig, notice: CompileNotice | None = None) -> Warmup:
    """Compile (or load) every kernel a run of ``config`` on ``problem`` calls; ``notice(None)``
    when compiling starts, ``notice(seconds)`` when it is over (only if something compiled)."""
    t0 = time.perf_counter()
    with CompileWatch(notice) as watch:
        _first_calls(problem, config)
    seconds = time.perf_counter() - t0
    if watch.compiled and notice is not None:
        notice(seconds)
    return Warmup(seconds, watch.compiled)


def _first_calls(problem: Problem, config: PlannerConfig) -> None:
    """One call of each kernel the run will call, with the argument types it will pass."""
    m, n_k = problem.n_joints, problem.n_knots
    lim = problem.limits
    pop = np.broadcast_to(lim.mean(axis=1)[None, :, None], (2, m, n_k)).copy()
    if config.kernel == "numba":
        Objective(problem, config.objective.jump_penalty, config.kernel)(pop[:1])
    breeder = make_breeder(problem, config)
    ops = config.operators
    dev = np.zeros((2, n_k))
    one = np.zeros(1, dtype=np.int64)
    if breeder.fused:
        draws = draw_breeding(np.random.default_rng(0), 1, 1, m, n_k, ops, breeder.sigma_max)
        breed_fused(pop, dev, dev, one, one + 1, one, draws, breeder.params, lim)
    if ops.extend_rate > 0:
        extend_branch(pop.copy(), dev, one, np.zeros(1))
    if problem.search_shapes:
        # the swept check and the redundancy stage measure the shapes with these
        shape_clearance_compiled(problem, np.zeros((1, problem.robot.n_points, 3)))
