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
``numba``, the fused breeding (with the knot-wise elites, where on) when the breeder
uses it, chained IK where continuation seeds or the redundancy stage follow the task, the
branch extension when ``extend_rate > 0``, the compiled shape distances of the swept check
when the world holds shapes other than spheres, and the redundancy stage's kernels on a
redundant task.  :func:`main_share` and :func:`worker_share` split them.
Their draws come from a generator of their own, so the run's random stream is untouched.

Compiling in two processes: numba compiles one function at a time in a process
(its compiler lock), so on a cold cache the moment compiling starts, :func:`warm_up`
starts one worker process (:mod:`cgaplan.cga.compile_worker`) that makes the
worker share's first calls, which only fills numba's on-disk cache, while this
process compiles the main share; then it waits for the worker and makes the worker
share's calls itself, which load from the cache.  A worker that fails, crashes or
times out costs nothing but the time: this process then compiles its share itself.
A warm cache starts no worker (nothing compiles); nor does ``NUMBA_DISABLE_JIT``,
a machine without a core to spare (one core, or other processes keeping them busy),
or ``CGAPLAN_COMPILE_WORKER=0`` (``1``: a worker whatever the load).
"""

from __future__ import annotations

import logging
import os
import pickle
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numba
import numpy as np
from numba.core import event

from cgaplan.cga.breed import breed_fused, draw_breeding, extend_branch, knotwise_elites_fused
from cgaplan.cga.config import PlannerConfig
from cgaplan.cga.continuation import follow, projected
from cgaplan.cga.offspring import make_breeder
from cgaplan.model.problem import Problem
from cgaplan.objective.continuity import jump_counts_fused, least_travel_costs_fused, steps_within_fused
from cgaplan.objective.kernel import FastEvaluator, shape_clearance_compiled
from cgaplan.objective.objective import Objective

# called with None when compiling starts, then with the seconds the warm-up took
CompileNotice = Callable[[float | None], None]

log = logging.getLogger(__name__)

# the worker's time limit, counted from the end of this process's share: this long at least,
# or WORKER_PATIENCE times what this process's share took
WORKER_TIMEOUT_S = 60.0
WORKER_PATIENCE = 3.0
# the idle share of a core, beside the one this process compiles on, that a worker needs
SPARE_CORE = 0.5
IDLE_WINDOW_S = 0.1  # how long the idle cores are measured (on a cold cache only)


@dataclass(frozen=True)
class Warmup:
    """What preparing the kernels cost: ``seconds`` in all (compiling them, or loading them
    from numba's cache), and whether any had to be compiled.  ``worker``: ``"none"`` (none
    started), ``"used"`` (the worker share then loaded from the cache it filled), ``"failed"``
    (it failed or timed out: this process compiled them) or ``"recompiled"`` (it ended well,
    yet something of its share still compiled here)."""

    seconds: float
    compiled: bool
    worker: str = "none"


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


def worker_command() -> list[str]:
    """The worker process's command line; it reads the pickled ``(problem, config)`` on stdin."""
    return [sys.executable, "-m", "cgaplan.cga.compile_worker"]


def _worker_env() -> dict[str, str]:
    env = dict(os.environ)
    # the worker imports this very package and writes the same cache, however this process found them
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join([root] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    cache_dir = str(getattr(numba.config, "CACHE_DIR", "") or "")
    if cache_dir:
        env["NUMBA_CACHE_DIR"] = cache_dir
    return env


class Worker:
    """One worker process, fed ``payload`` on stdin; its output is kept, never shown."""

    def __init__(self, command: list[str], payload: bytes):
        self.rc: int | None = None
        self.stderr = b""
        self.error: str | None = None
        self.thread: threading.Thread | None = None
        try:
            self.proc: subprocess.Popen[bytes] | None = subprocess.Popen(
                command, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                env=_worker_env(), close_fds=True)
        except (OSError, ValueError, subprocess.SubprocessError) as exc:
            self.proc, self.error = None, f"cannot start: {exc}"
            return
        # a thread feeds stdin and drains stderr, so that neither pipe can block this process
        self.thread = threading.Thread(target=self._talk, args=(payload,), daemon=True,
                                       name="cgaplan-compile-worker")
        self.thread.start()

    def _talk(self, payload: bytes) -> None:
        assert self.proc is not None
        try:
            _, err = self.proc.communicate(payload)
            self.stderr, self.rc = err or b"", self.proc.returncode
        except Exception as exc:  # a broken pipe: the worker died early
            self.error = f"{type(exc).__name__}: {exc}"

    def wait(self, timeout: float) -> bool:
        """Whether the worker ended well within ``timeout`` seconds; else it is ended."""
        if self.proc is None or self.thread is None:
            return False
        self.thread.join(timeout)
        if self.thread.is_alive():
            self.error = f"timed out after {timeout:.0f} s"
            self.stop()
            self.thread.join(5.0)
        ok = self.error is None and self.rc == 0
        if not ok:
            tail = self.stderr.decode(errors="replace").strip()[-2000:]
            log.debug("compile worker failed (%s, rc %s): %s", self.error, self.rc, tail)
        return ok

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _cpu_times() -> tuple[float, float] | None:
    """(idle, total) jiffies of all cores since boot, from Linux's /proc/stat; None elsewhere."""
    try:
        with open("/proc/stat", encoding="ascii") as f:
            fields = [float(v) for v in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    if len(fields) < 5:
        return None
    # user nice system idle iowait irq softirq steal (guest time is inside user already)
    return fields[3] + fields[4], sum(fields[:8])


def _idle_cores(window_s: float = IDLE_WINDOW_S) -> float:
    """How many cores no process is using now: measured over ``window_s`` on Linux, else what the
    load average leaves."""
    cores = _cores()
    first = _cpu_times()
    if first is not None:
        time.sleep(window_s)
        second = _cpu_times()
        if second is not None and second[1] > first[1]:
            return cores * (second[0] - first[0]) / (second[1] - first[1])
    try:
        return cores - os.getloadavg()[0]
    except (AttributeError, OSError):
        return float(cores)


def _worker_wanted() -> bool:
    """``CGAPLAN_COMPILE_WORKER``: ``0`` never, ``1`` always (with the JIT on), else (``auto``)
    when a core is to spare beside this process's: on a busy machine a worker only takes
    time from this process."""
    if numba.config.DISABLE_JIT:  # type: ignore[attr-defined]
        return False
    mode = os.environ.get("CGAPLAN_COMPILE_WORKER", "auto").strip().lower()
    if mode in ("0", "no", "off", "false"):
        return False
    if mode in ("1", "yes", "on", "true"):
        return True
    # asked while this process waits (the moment compiling starts), so its own use is not counted
    return _cores() >= 2 and _idle_cores() - 1.0 >= SPARE_CORE


def warm_up(problem: Problem, config: PlannerConfig, notice: CompileNotice | None = None) -> Warmup:
    """Compile (or load) every kernel a run of ``config`` on ``problem`` calls; ``notice(None)``
    when compiling starts, ``notice(seconds)`` when it is over (only if something compiled)."""
    t0 = time.perf_counter()
    workers: list[Worker] = []
    outcome = "none"

    def started(arg: float | None) -> None:
        # compiling starts in this process's share: the cache is cold, hand the worker its share
        if _worker_wanted() and not workers:
            try:
                workers.append(Worker(worker_command(), pickle.dumps((problem, config))))
            except Exception as exc:  # never let the helper break the run
                log.debug("compile worker not started: %s", exc)
        if notice is not None:
            notice(arg)

    try:
        with CompileWatch(started) as watch:
            main_share(problem, config)
            t_main = time.perf_counter() - t0
            if workers:
                ok = workers[0].wait(max(WORKER_TIMEOUT_S, WORKER_PATIENCE * t_main))
                log.debug("warm-up: this process's share took %.2f s, then %.2f s waiting for the worker",
                          t_main, time.perf_counter() - t0 - t_main)
                with CompileWatch() as rest:
                    worker_share(problem, config)
                outcome = "failed" if not ok else "recompiled" if rest.compiled else "used"
            else:
                worker_share(problem, config)
    finally:
        for w in workers:
            w.stop()
    seconds = time.perf_counter() - t0
    if watch.compiled and notice is not None:
        notice(seconds)
    return Warmup(seconds, watch.compiled, outcome)


def _population(problem: Problem) -> np.ndarray:
    lim = problem.limits
    return np.broadcast_to(lim.mean(axis=1)[None, :, None], (2, problem.n_joints, problem.n_knots)).copy()


def follows_task(problem: Problem, config: PlannerConfig) -> bool:
    """Whether the run calls chained IK: continuation seeds (numba kernel), or the redundancy
    stage's seeds (whatever the kernel)."""
    seeded = config.kernel == "numba" and config.islands.continuation_share > 0
    return seeded or config.redundancy.applies_to(problem)


def compiles_projection(problem: Problem, config: PlannerConfig) -> bool:
    """Whether the run compiles the projection onto the task (:func:`cgaplan.model.dls_kernel.project_rows`):
    where the redundancy stage runs, which projects thousands of configurations with it (whatever
    the kernel); a run of the numba kernel then polishes with it too."""
    return config.redundancy.applies_to(problem)


def breeding_in_worker(problem: Problem, config: PlannerConfig) -> bool:
    """Whether the worker compiles the breeding: where the run does not follow the task, or where
    the world holds shapes other than spheres (their distances compile with the evaluation, in
    this process: about a second more for the weld cell's boxes) and the worker has no projection
    to compile (:func:`compiles_projection`: a redundant task's, 1.8 s on the weld cell's arm,
    which would leave the worker the longer share: there, serially on a cold cache, this process's
    share took 8.1 s and the worker's 12.2 s with the breeding's 3.5 s)."""
    return not follows_task(problem, config) or (bool(problem.search_shapes)
                                                 and not compiles_projection(problem, config))


def main_share(problem: Problem, config: PlannerConfig) -> None:
    """The first calls this process makes while a worker makes :func:`worker_share`'s.

    The two shares are split to end about together.  Measured one by one on a cold cache (numba's
    compile events, each share in a fresh process): on puma-path1 chained IK compiled in 6.8 s with
    its helpers, the evaluation in 5.2 s, the breeding in 4.1 s, the extension in 0.8 s and the jump
    count in 0.5 s; the worker first spends a second or more starting.  So this process always
    compiles the evaluation, the shape distances (the swept check's; their folds are the
    evaluation's) and the redundancy stage's kernels but the projection, and the worker chained
    IK with the jump count where the run follows the task, the projection on a redundant task
    (it shares chained IK's helpers), and the extension.  The breeding (and the knot-wise elites'
    kernel with it) goes where it evens them out (:func:`breeding_in_worker`): here where the run
    follows the task in a world of spheres (on a cold puma-path1 7.4 s against 10.0 s with chained
    IK here, in alternating pairs), to the worker where the world holds other shapes (a
    non-redundant task's: the weld cell's boxes and planes took 11.1 s here against 5.7 s in the
    worker with the breeding here, before the projection was compiled), here again where the
    worker also compiles the projection (the weld cell's spare joint: its cold compile 13.7 and
    17.4 s with the breeding in the worker, 10.6 and 15.1 s with it here, in alternating pairs on
    a slow machine).
    """
    pop = _population(problem)
    follows = follows_task(problem, config)
    if config.kernel == "numba":
        if follows:
            FastEvaluator(problem)(pop[:1])
        else:
            Objective(problem, config.objective.jump_penalty, config.kernel)(pop[:1])
        if not breeding_in_worker(problem, config):
            _breeding(problem, config)
    if problem.search_shapes:
        shape_clearance_compiled(problem, np.zeros((1, problem.robot.n_points, 3)))
    if config.redundancy.applies_to(problem):
        # the redundancy stage: the evaluation's knot clearances (whatever the run's kernel), its
        # step test and its least-travel programme, with the argument types it passes
        if config.kernel != "numba":
            FastEvaluator(problem)(pop[:1])
        q = np.ascontiguousarray(np.swapaxes(pop, 1, 2))
        ok = steps_within_fused(q, np.full(problem.n_joints, problem.max_joint_step))
        least_travel_costs_fused(q, np.ones((1,) + q.shape[:2], dtype=np.bool_), ok)


def worker_share(problem: Problem, config: PlannerConfig) -> None:
    """Chained IK's first calls and the jump count's (where the run follows the task), the
    projection's (on a redundant task), the breeding's and the knot-wise elites' (where
    :func:`breeding_in_worker`) and the extension's: functions disjoint from :func:`main_share`'s,
    so that the two processes never write the same function's cache index."""
    if follows_task(problem, config):
        pop = _population(problem)
        # chained IK: the continuation's seeds, and the redundancy stage's (compiled whatever the kernel)
        follow(problem, pop[:1, :, 0], problem.max_joint_step, first_iterations=1, next_iterations=1)
        if config.kernel == "numba":
            jump_counts_fused(np.ascontiguousarray(pop[:1]), problem.max_joint_step)
        if compiles_projection(problem, config):
            # the redundancy stage's projection and the polish: chained IK's helpers, so compiled beside it
            projected(problem, pop[:1, :, 0], np.zeros(1, dtype=np.int64), np.zeros(problem.n_joints, dtype=bool),
                      1, 1e-10, (1e-2, 1e-9, 1e3))
    if breeding_in_worker(problem, config):
        _breeding(problem, config)
    if config.operators.extend_rate > 0:
        extend_branch(_population(problem), np.zeros((2, problem.n_knots)), np.zeros(1, dtype=np.int64),
                      np.zeros(1), limits=problem.limits, outside=np.zeros(1, dtype=bool))


def _breeding(problem: Problem, config: PlannerConfig) -> None:
    breeder = make_breeder(problem, config)
    if breeder.fused:
        m, n_k = problem.n_joints, problem.n_knots
        dev = np.zeros((2, n_k))
        one = np.zeros(1, dtype=np.int64)
        draws = draw_breeding(np.random.default_rng(0), 1, 1, m, n_k, config.operators, breeder.sigma_max)
        breed_fused(_population(problem), dev, dev, one, one + 1, one, draws, breeder.params, problem.limits)
        if config.operators.knotwise_elite:
            knotwise_elites_fused(_population(problem), dev, dev, one, one, one + 1, breeder.safety_m,
                                  config.operators.knotwise_radius, _population(problem), one)


def _first_calls(problem: Problem, config: PlannerConfig) -> None:
    """One call of each kernel the run will call, with the argument types it will pass."""
    main_share(problem, config)
    worker_share(problem, config)
