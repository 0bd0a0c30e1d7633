"""The state of a run after one generation has been evaluated, and how it is reached.

A strategy (:mod:`.single`, :mod:`.islands`) makes the next population; the
state is then settled the same way whatever made it (:func:`settle`): each
island's leader, the solutions among the leaders (§5's tolerance criterion),
and the traces the stopping rules read (:mod:`.termination`).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field, replace
from typing import Iterable, Sequence

import numpy as np

from cgaplan.cga.archive import Archive
from cgaplan.objective.criteria import acceptable
from cgaplan.objective.reference import Evaluation


@dataclass(frozen=True)
class Island:
    """A block ``[start, stop)`` of the population that runs its own CGA.

    A single population is one island over all of it.
    """

    start: int
    stop: int
    born: int  # the first generation it bred
    best_cost: float = np.inf  # E + P of its leader when it last made progress
    last_progress: int = 0
    within_since: int | None = None  # since when its leader is a solution
    solution: int | None = None  # index into the archive's solutions of the one it found

    @property
    def size(self) -> int:
        return self.stop - self.start


@dataclass(frozen=True, eq=False)
class Trace:
    """One number per generation, up to a state's own, for the rules that look back.

    A state's trace is a prefix of one list that the states after it append to,
    so a run keeps its traces in linear time (a tuple per state would copy the
    whole past every generation); appending to a trace that is no longer the
    longest copies its prefix first.

    >>> a = Trace.of([0.1, 0.2])
    >>> b = a.then(0.3)
    >>> b[-1], b[-3], len(a), a[-1]
    (0.3, 0.1, 2, 0.2)
    >>> a.then(0.4)[-1], b[-1]
    (0.4, 0.3)
    """

    values: list[float] = field(default_factory=list)
    length: int = 0

    @classmethod
    def of(cls, values: Iterable[float]) -> "Trace":
        v = list(values)
        return cls(v, len(v))

    def then(self, value: float) -> "Trace":
        """This trace with ``value`` appended."""
        shared = self.values if len(self.values) == self.length else self.values[:self.length]
        shared.append(value)
        return Trace(shared, self.length + 1)

    def __len__(self) -> int:
        return self.length

    def __getitem__(self, i: int) -> float:
        """Entry ``i`` of this state's trace; a negative ``i`` counts back from its last."""
        if not -self.length <= i < self.length:
            raise IndexError(i)
        return self.values[i if i >= 0 else self.length + i]


@dataclass(frozen=True, eq=False)
class SearchState:
    """A generation's evaluated population and what the run knows after it."""

    generation: int
    population: np.ndarray  # (N_p, M, N_k)
    evaluation: Evaluation
    islands: tuple[Island, ...]
    leaders: tuple[int, ...]  # each island's best individual
    leader_values: tuple[dict, ...]  # their objective values (:func:`values`)
    archive: Archive
    best_fitness: Trace  # per generation: the best of the population
    best_so_far: Trace  # per generation: the best yet, solutions of retired islands included
    fresh_retired: int = 0  # islands born after the newest solution that have since retired

    @property
    def best_leader(self) -> int:
        """Which island's leader is the population's best (the first of equals)."""
        return int(np.argmax([v["fitness"] for v in self.leader_values]))


class PopulationBuffers:
    """Arrays to breed the next population into, each handed out again once nothing else holds it.

    A run keeps only its last state, so two arrays serve it all, and their memory is not
    faulted in afresh every generation (a fresh ``np.empty_like`` of the population cost
    ~300 page faults a generation at N_p = 500, N_k = 100, M = 3: glibc gives memory of
    that size back to the system when it is freed).  Whether anything holds an array is
    CPython's reference count of it (a view counts, holding its base): an array that a
    state, a view or anyone else still holds is never handed out.
    """

    def __init__(self, keep: int = 3):
        self.keep = keep
        self.arrays: list[np.ndarray] = []

    def like(self, pop: np.ndarray) -> np.ndarray:
        """An array of ``pop``'s shape and type that nothing else holds (its content is anything)."""
        for a in self.arrays:
            # held by this list, the loop's name and getrefcount's argument only: by no one else
            if a.shape == pop.shape and a.dtype == pop.dtype and sys.getrefcount(a) <= 3:
                return a
        new = np.empty_like(pop, order="C")
        if len(self.arrays) < self.keep:
            self.arrays.append(new)
        return new


# a candidate's values: each field of the evaluation, as what (in this order)
VALUE_FIELDS = (("fitness", float), ("total_deviation", float), ("max_deviation", float), ("penalty", float),
                ("dmin_all", float), ("dmin_point", int), ("n_col", int), ("dcentre_all", float),
                ("dcentre_point", int))


def values(ev: Evaluation, k: int) -> dict:
    """Individual ``k``'s objective values as plain numbers (what a :class:`Candidate` holds)."""
    return values_of(ev, [k])[0]


def values_of(ev: Evaluation, ks: Sequence[int]) -> tuple[dict, ...]:
    """:func:`values` of each of the individuals ``ks``, from one index of each field for them all."""
    idx = [int(k) for k in ks]
    cols = [(name, kind, getattr(ev, name)[idx].tolist()) for name, kind in VALUE_FIELDS]
    jumps = ev.jumps[idx].tolist() if ev.jumps is not None else [0] * len(idx)
    tol = ev.orientation_tolerance_rad  # only with one: position runs keep their values
    o_max = ev.max_orientation_error[idx].tolist() if tol is not None else []
    out = []
    for j in range(len(idx)):
        v: dict = {name: kind(col[j]) for name, kind, col in cols}
        v["jumps"] = int(jumps[j])
        if tol is not None:
            v["max_orientation_error"] = float(o_max[j])
            v["orientation_tolerance"] = tol
        out.append(v)
    return tuple(out)


def within_tolerance(values: dict, tolerance: float, needs_clearance: bool = True) -> bool:
    """A solution by the one definition (:func:`cgaplan.objective.criteria.acceptable`).

    >>> v = {"max_deviation": 0.0005, "n_col": 2, "jumps": 0}
    >>> within_tolerance(v, 0.001), within_tolerance(v, 0.001, needs_clearance=False)
    (False, True)
    """
    return bool(acceptable(values["max_deviation"], values["n_col"], values["jumps"], tolerance,
                           require_clearance=needs_clearance,
                           max_orientation_error_rad=values.get("max_orientation_error", 0.0),
                           orientation_tolerance_rad=values.get("orientation_tolerance")))


def within_tolerance_each(values: Sequence[dict], tolerance: float, needs_clearance: bool = True) -> list[bool]:
    """:func:`within_tolerance` of each of ``values``, from one call of the definition on arrays.

    >>> within_tolerance_each([{"max_deviation": 0.0005, "n_col": 0, "jumps": 0},
    ...                        {"max_deviation": 0.002, "n_col": 0, "jumps": 0}], 0.001)
    [True, False]
    """
    tol = {v.get("orientation_tolerance") for v in values}
    if len(tol) != 1:  # none, or tasks of several tolerances: one at a time
        return [within_tolerance(v, tolerance, needs_clearance) for v in values]

    def col(key: str) -> np.ndarray:
        return np.array([v.get(key, 0.0) for v in values])
    return acceptable(col("max_deviation"), col("n_col"), col("jumps"), tolerance, require_clearance=needs_clearance,
                      max_orientation_error_rad=col("max_orientation_error"),
                      orientation_tolerance_rad=tol.pop()).tolist()


def island_leaders(fitness: np.ndarray, islands: Sequence[Island]) -> tuple[int, ...]:
    """The index of each island's fittest individual (the first of equals).

    >>> island_leaders(np.array([0.1, 0.3, 0.3, 0.2]), [Island(0, 3, 0), Island(3, 4, 0)])
    (1, 3)
    """
    return tuple(isl.start + int(np.argmax(fitness[isl.start:isl.stop])) for isl in islands)


def discover(islands: Sequence[Island], leaders: Sequence[int], leader_values: Sequence[dict],
             population: np.ndarray, archive: Archive, generation: int, tolerance_m: float,
             needs_clearance: bool) -> tuple[tuple[Island, ...], Archive]:
    """The solutions among the leaders, offered to the archive island by island.

    Each island's ``within_since`` follows whether its leader is a solution; one
    that already found a solution updates it, another adds its leader if distinct.
    """
    out = []
    within = within_tolerance_each(leader_values, tolerance_m, needs_clearance)
    for isl, k, v, ok in zip(islands, leaders, leader_values, within):
        if not ok:
            out.append(isl if isl.within_since is None else replace(isl, within_since=None))
            continue
        archive, solution = archive.offer(population[k], v, generation, isl.solution)
        since = generation if isl.within_since is None else isl.within_since
        out.append(isl if (since, solution) == (isl.within_since, isl.solution) else
                   replace(isl, within_since=since, solution=solution))
    return tuple(out), archive


def settle(generation: int, population: np.ndarray, evaluation: Evaluation, islands: Sequence[Island],
           archive: Archive, before: SearchState | None, fresh_retired: int, tolerance_m: float,
           needs_clearance: bool) -> SearchState:
    """The state after ``generation``'s population has been evaluated.

    ``before`` is the previous generation's state (None for the first); a new
    distinct solution restarts the count of fresh islands retired.
    """
    leaders = island_leaders(evaluation.fitness, islands)
    leader_values = values_of(evaluation, leaders)
    islands, archive = discover(islands, leaders, leader_values, population, archive, generation,
                                tolerance_m, needs_clearance)
    if archive.last_new == generation:
        fresh_retired = 0
    best = max(v["fitness"] for v in leader_values)
    now = max(best, archive.best_fitness())
    best_fitness = (before.best_fitness if before else Trace()).then(best)
    so_far = before.best_so_far if before else Trace()
    return SearchState(generation, population, evaluation, islands, leaders, leader_values, archive,
                       best_fitness, so_far.then(max(now, so_far[-1]) if len(so_far) else now), fresh_retired)
