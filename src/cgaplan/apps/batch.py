"""Many runs at once on Dask: (scenario, seed) pairs streamed to JSON Lines as they finish.

The paper reports every result as the average of 12 runs with different seeds
(§5); this module is the machinery behind ``cgaplan batch`` and ``cgaplan
reproduce``.  Scenario files are read and compiled on the client and each run is
sent as data (a compiled :class:`~cgaplan.problem.Problem` and a
:class:`~cgaplan.cga.PlannerConfig`), so the workers need ``cgaplan`` installed but
no shared filesystem.  Without a scheduler address a local cluster is started:
one process per core, one thread each (the kernel is told to use one thread
too, so runs do not fight over cores), no dashboard.

Every line has ``scenario`` (the scenario's name, the field ``cgaplan solve
--json`` writes; for a file that did not load, the file as named), ``source``
(the scenario as named on the command line: a built-in name or a file path),
``seed`` and ``ok``.  ``ok: true``: the run ran, and the line holds the run
summary of ``cgaplan solve --json`` (whose ``success`` says whether it found a
valid solution).  A run that fails (an exception on the worker, a lost worker, a
scenario that would not load) becomes ``ok: false`` with ``error``, one line
saying why, and never stops the others.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import signal
import sys
import threading
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Iterable, Iterator

import numpy as np

from cgaplan.outputs.io import _default, finite_or_none
from cgaplan.outputs.progress import TerminalBar

if TYPE_CHECKING:  # cgaplan.cga loads numba: only run_one needs it at run time
    from cgaplan.cga.config import PlannerConfig
    from cgaplan.model.problem import Problem


CONNECT_TIMEOUT_S = 10  # how long to try reaching a --scheduler address


class SchedulerError(Exception):
    """The Dask scheduler given by address could not be reached (a usage error)."""


@dataclass(frozen=True)
class RunSpec:
    """One run to do: a compiled problem, its CGA parameters and a seed.

    ``error`` is set instead of ``problem`` when the scenario did not load on the client.
    """

    scenario: str  # as the user named it: a built-in name or a file path
    seed: int
    preset: str = "default"
    problem: Problem | None = None
    config: PlannerConfig | None = None
    with_history: bool = False
    error: str | None = None

    @property
    def key(self) -> str:
        return f"{self.scenario}#{self.seed}"


def one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def failure(spec: RunSpec, message: str) -> dict:
    name = getattr(spec.problem, "name", None)
    return {"scenario": name if isinstance(name, str) else spec.scenario, "source": spec.scenario,
            "seed": spec.seed, "ok": False, "error": " ".join(message.split())}


def plan_specs(refs: Iterable[str], seeds: Iterable[int], preset: str = "default", overrides: dict | None = None,
               with_history: bool = False) -> list[RunSpec]:
    """Read and compile every scenario here, on the client; one spec per (scenario, seed)."""
    from cgaplan.scenario import ScenarioError, check_run_size, load_scenario

    seeds = list(seeds)
    specs: list[RunSpec] = []
    population_field = "--population" if "population" in (overrides or {}) else "cga.population"
    for ref in refs:
        try:
            sc, base = load_scenario(ref)
            problem = sc.compile(base)
            config = sc.config(preset, **(overrides or {}))
            check_run_size(problem, config, population_field)
        except ScenarioError as exc:
            specs += [RunSpec(ref, s, preset, error=" ".join(str(exc).split())) for s in seeds]
            continue
        except Exception as exc:  # noqa: BLE001 - one bad scenario must not stop the batch
            specs += [RunSpec(ref, s, preset, error=one_line(exc)) for s in seeds]
            continue
        specs += [RunSpec(ref, s, preset, problem, config, with_history) for s in seeds]
    return specs


def writable(problem: Problem) -> Problem:
    """The same problem with arrays of its own.

    Dask hands arrays over as read-only views of the message; the compiled kernel
    would see a new argument type (readonly array) and compile again, for 15 s.
    """
    return dataclasses.replace(problem, desired=np.array(problem.desired),
                               obstacle_centres=np.array(problem.obstacle_centres),
                               obstacle_radii=np.array(problem.obstacle_radii))


def run_one(spec: RunSpec) -> dict:
    """Runs on a worker: one plan, returned as plain data (the run summary of ``cgaplan solve --json``)."""
    from cgaplan.objective.kernel import set_threads
    from cgaplan.planner.plan import solve

    if spec.error is not None:
        return failure(spec, spec.error)
    import numba

    before = numba.get_num_threads()
    try:
        set_threads(1)  # one Dask thread per core already: more kernel threads would only contend
        if spec.problem is None or spec.config is None:
            raise ValueError("the run spec has neither a problem and a config nor an error")
        result = solve(writable(spec.problem), spec.config, seed=spec.seed)
        data = result.to_json(include_history=spec.with_history)
    except Exception as exc:  # noqa: BLE001 - a failed run must never stop the others
        return failure(spec, one_line(exc))
    finally:
        set_threads(before)  # called in-process (tests, a notebook), leave the process as it was
    return {**data, "source": spec.scenario, "ok": True}


def record_ok(record: dict) -> bool:
    """A run counts as succeeded when it ran and found a valid solution."""
    return bool(record.get("ok")) and bool(record.get("success"))


def local_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextmanager
def sigint_ignored_by_children():
    """Processes started inside the block ignore SIGINT: Ctrl-C reaches the whole foreground
    process group, and Dask workers that got it would print KeyboardInterrupt and
    CancelledError tracebacks while this process shuts them down.

    An ignored disposition survives fork and exec; a Python handler would not.  This process
    blocks SIGINT meanwhile, so a Ctrl-C during the start is not ignored but kept pending
    (Linux keeps a blocked signal even while it is ignored) and arrives when the block ends,
    unless another of its threads (a progress bar's) takes it first.  Only the main thread
    may change signal handling, and only POSIX has signal masks; elsewhere the block does nothing.
    """
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    handler = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, handler)
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


@contextmanager
def dask_client(scheduler: str | None = None):
    """A client of the scheduler at ``scheduler``, or of a new local cluster (processes, 1 thread each)."""
    from dask.distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise SchedulerError(f"--scheduler: cannot connect to {scheduler!r}: {one_line(exc)}") from None
        try:
            yield client
        finally:
            client.close()
        return
    cluster = None
    try:
        with sigint_ignored_by_children():
            cluster = LocalCluster(n_workers=local_workers(), threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR,
                                   # the scheduler's small HTTP server (health, metrics) stays on even
                                   # with the dashboard off: a free local port, so two batches do not
                                   # fight for 8787
                                   scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        if cluster is not None:  # a Ctrl-C kept pending during the start arrives once it is done
            cluster.close()


def stream(specs: list[RunSpec], scheduler: str | None = None) -> Iterator[dict]:
    """Yield one record per spec, in the order the runs finish (``as_completed``).

    Specs that failed on the client are yielded first, without a worker.  On
    ``KeyboardInterrupt`` (or when the consumer stops early) the pending runs are
    cancelled and the cluster is shut down.
    """
    from dask.distributed import as_completed

    for spec in specs:
        if spec.error is not None:
            yield failure(spec, spec.error)
    todo = [s for s in specs if s.error is None]
    if not todo:
        return
    with dask_client(scheduler) as client:
        futures = {client.submit(run_one, s, pure=False, key=f"cgaplan-{s.key}-{id(s):x}"): s for s in todo}
        try:
            for fut in as_completed(futures):
                spec = futures[fut]
                try:
                    record = fut.result()
                except Exception as exc:  # noqa: BLE001 - e.g. the worker died
                    record = failure(spec, one_line(exc))
                fut.release()
                yield record
        finally:
            pending = [f for f in futures if not f.done()]
            if pending:
                client.cancel(pending)


def jsonl_line(record: dict) -> str:
    return json.dumps(finite_or_none(record), default=_default, allow_nan=False, separators=(",", ":")) + "\n"


class JsonlWriter:
    """JSON Lines written line by line, flushed after each, so Ctrl-C keeps every finished run.

    To a file: lines go to ``FILE.partial``, renamed to ``FILE`` once every run
    has finished, so ``FILE`` is always complete (the project's "whole or not at
    all" rule); an interrupted batch leaves ``FILE.partial``.  ``-`` or ``None``
    writes to standard output.
    """

    def __init__(self, target: str | Path | None):
        self.target = None if target in (None, "-") else Path(target)
        if self.target is None:
            self.fh = sys.stdout
            self.partial = None
        else:
            self.target.parent.mkdir(parents=True, exist_ok=True)
            self.partial = self.target.with_name(self.target.name + ".partial")
            self.fh = open(self.partial, "w", encoding="utf-8")
        self.lines = 0

    def write(self, record: dict) -> None:
        self.fh.write(jsonl_line(record))
        self.fh.flush()
        self.lines += 1

    def finish(self) -> None:
        """Every run is in: the file is complete."""
        if self.partial is not None:
            assert self.target is not None  # __init__ sets partial exactly when target is a file
            self.fh.close()
            os.replace(self.partial, self.target)

    def abandon(self) -> None:
        """Interrupted: keep what finished in ``FILE.partial``."""
        if self.partial is not None and not self.fh.closed:
            self.fh.close()
            if not self.lines:
                self.partial.unlink(missing_ok=True)


class RunProgress(TerminalBar):
    """Runs done out of runs planned, on stderr, only when stderr is a terminal."""

    def __init__(self, total: int, label: str = "runs"):
        from rich.progress import MofNCompleteColumn
        # JSON Lines on stdout must reach it byte for byte, not re-wrapped by rich
        super().__init__(label, total, MofNCompleteColumn(), redirect_stdout=False,
                         redirect_stderr=False)
        self.failed = 0

    def advance(self, record: dict) -> None:
        if not record_ok(record):
            self.failed += 1
        last = f"{record.get('scenario')} seed {record.get('seed')}"
        self.update(advance=1,
                    status=f"last: {last}" + (f"  unsuccessful: {self.failed}" if self.failed else ""))


def run_batch(specs: list[RunSpec], out: str | Path | None, scheduler: str | None = None) -> list[dict]:
    """Run every spec, streaming each record to ``out`` as it finishes; returns the records.

    Records carry no history (``with_history`` is for :mod:`cgaplan.reproduce`).
    """
    writer = JsonlWriter(out)
    records: list[dict] = []
    try:
        with RunProgress(len(specs)) as progress:
            for record in stream(specs, scheduler):
                writer.write(record)
                records.append(record)
                progress.advance(record)
    except BaseException:
        writer.abandon()
        if writer.partial is not None and writer.lines:
            sys.stderr.write(f"kept {writer.lines} finished run(s) in {writer.partial}\n")
        raise
    writer.finish()
    return records
