"""One generation of blocks of the population (§4 steps 3–7): elites, selection, children.

A block is an island (or the whole population).  Each keeps its elites and
fills the rest with children of rank-selected parents; the children of every
block bred in a generation are made in one batch (:func:`cgaplan.cga.breed`),
so the random draws come block by block for the parents, then once for the
crossover and mutation of them all.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from cgaplan.cga import operators as op
from cgaplan.cga.breed import (BreedParams, breed_fused, breed_params, breed_reference, draw_breeding,
                               extend_branch)
from cgaplan.cga.config import OperatorsConfig, PlannerConfig
from cgaplan.model.problem import Problem
from cgaplan.objective.reference import Evaluation

# knots over which a curve moved off the start pose is drawn back to it (:func:`.operators.restore_start`):
# wide enough to leave no kink, narrow enough not to undo what breeding changed further on
START_WIDTH_KNOTS = 3.0


def sigma_max_knots(n_knots: int, fraction: float) -> float:
    """The widest crossover and mutation width sigma, in knots: ``fraction * N_k``, at least 1.

    >>> sigma_max_knots(100, 1 / 6), sigma_max_knots(4, 1 / 6)
    (16.666666666666664, 1.0)
    """
    return max(1.0, fraction * n_knots)


def child_order(pairs: Sequence[int], children: Sequence[int]) -> np.ndarray:
    """Which child of which pair fills each child slot, in :func:`.breed.breed_reference`'s
    code: ``j`` is pair ``j``'s first child, ``-1 - j`` its second.

    Blocks number their pairs one after the other; a block's slots take its pairs'
    first and second children in turn, as many as the block has slots.

    >>> child_order([2, 1], [3, 2]).tolist()
    [0, -1, 1, 2, -3]
    """
    out, first = [], 0
    for n_pairs, n_children in zip(pairs, children):
        pair = np.arange(first, first + n_pairs)
        out.append(np.stack([pair, -1 - pair], axis=1).ravel()[:n_children])
        first += n_pairs
    return np.concatenate(out)


def first_parents(pa: np.ndarray, pb: np.ndarray, take: np.ndarray) -> np.ndarray:
    """Each child's first parent: ``pa`` of its pair for a first child, ``pb`` for a second
    (eq. 22 and 23 weigh that parent by w).

    >>> first_parents(np.array([5, 6]), np.array([7, 8]), np.array([0, -1, 1, -2])).tolist()
    [5, 7, 6, 8]
    """
    pair = np.where(take >= 0, take, -1 - take)
    return np.where(take >= 0, pa[pair], pb[pair])


@dataclass(frozen=True, eq=False)
class Parents:
    """One block's elites and the parents of its children, drawn for one generation."""

    start: int
    stop: int
    elites: np.ndarray  # indices, best first
    pool: np.ndarray  # the rank-based pool the parents come from
    first: np.ndarray  # each pair's two parents
    second: np.ndarray
    donors_a: np.ndarray  # one pair of donors per child, for the differential bump
    donors_b: np.ndarray

    @property
    def n_children(self) -> int:
        return self.stop - self.start - len(self.elites)


@dataclass(frozen=True, eq=False)
class Breeder:
    """The operators of §4 with what a run derives once from its problem and config
    (:func:`make_breeder`)."""

    ops: OperatorsConfig
    limits: np.ndarray  # (M, 2) radians
    n_knots: int
    sigma_max: float  # knots
    reach_m: float
    safety_m: float  # epsilon of eq. 16-17
    fused: bool  # the numba breeding kernel, or the numpy chain
    params: BreedParams
    params_late: BreedParams  # the same, leaving the repair to after the differential bump
    start: np.ndarray | None = None  # (M,) radians: the robot's current joints, every curve's knot 0

    @property
    def widths(self) -> tuple[float, float, bool]:
        """The mutation bump widths: least, largest, and whether drawn log-uniformly."""
        return (self.ops.mutation_sigma_min, self.sigma_max, self.ops.mutation_sigma_log)

    def repair(self, pop: np.ndarray) -> np.ndarray:
        return op.REPAIRS[self.ops.repair](pop, self.limits)

    def hold_start(self, pop: np.ndarray) -> np.ndarray:
        """``pop`` with every curve's knot 0 back at the start pose, if the problem has one
        (:func:`.operators.restore_start`); without one, ``pop`` itself."""
        if self.start is None:
            return pop
        return op.restore_start(pop, self.start, self.limits, START_WIDTH_KNOTS)

    def immigrants(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` random smooth individuals (§4 step 1, and the paper's immigration), from the start pose
        if there is one."""
        return self.hold_start(self.repair(op.random_curves(rng, n, self.limits, self.n_knots, self.ops.init,
                                                            self.sigma_max, self.start)))

    def mutants(self, rng: np.random.Generator, curve: np.ndarray, deviation: np.ndarray, n: int) -> np.ndarray:
        """``n`` copies of ``curve``, every one mutated, repaired (the paper's extinction)."""
        ops = self.ops
        src = np.repeat(curve[None], n, axis=0)
        dev = np.repeat(deviation[None], n, axis=0)
        mutated = op.mutate(rng, src, 1.0, ops.p_mj, self.widths, ops.mutation_amplitude,
                            ops.mutation_min_amplitude, dev if ops.mutation_centre == "deviation" else None,
                            ops.mutation_coupled, dev, self.reach_m, ops.mutation_decades)
        return self.hold_start(self.repair(mutated))

    def select(self, rng: np.random.Generator, start: int, stop: int, fitness: np.ndarray) -> Parents:
        """The block's elites, and its parents drawn from the rank-based pool (§4 step 3)."""
        ops = self.ops
        idx = np.arange(start, stop)
        members = idx[np.argsort(-fitness[idx], kind="stable")]
        size = len(members)
        n_e = min(size, max(1, int(round(ops.elite_fraction * size))))
        n_c = size - n_e
        if n_c <= 0:
            none = np.empty(0, dtype=int)
            return Parents(start, stop, members[:n_e], none, none, none, none, none)
        pool = op.rank_based_pool(members, ops.selection_ratio)
        n_pairs = (n_c + 1) // 2
        first = rng.choice(pool, size=n_pairs)
        second = rng.choice(pool, size=n_pairs)
        donors_a = rng.choice(pool, size=n_c)
        donors_b = rng.choice(pool, size=n_c)
        return Parents(start, stop, members[:n_e], pool, first, second, donors_a, donors_b)

    def next_blocks(self, rng: np.random.Generator, pop: np.ndarray, ev: Evaluation,
                    blocks: Sequence[tuple[int, int]], out: np.ndarray) -> None:
        """Write into ``out`` the next generation of each block ``[start, stop)`` of ``pop``."""
        chosen = [self.select(rng, start, stop, ev.fitness) for start, stop in blocks]
        breeding = [p for p in chosen if p.n_children > 0]
        kids = self.children(rng, pop, ev, breeding) if breeding else np.empty((0,) + pop.shape[1:])
        first_kid = 0
        for p in chosen:
            split = p.start + len(p.elites)
            out[p.start:split] = pop[p.elites]
            out[split:p.stop] = kids[first_kid:first_kid + p.n_children]
            first_kid += p.n_children

    def children(self, rng: np.random.Generator, pop: np.ndarray, ev: Evaluation,
                 parents: Sequence[Parents]) -> np.ndarray:
        """The children of every block in ``parents``, in one batch (§4 steps 4–6).

        With a start pose, knot 0 is restored once here, after every operator and
        repair, so the numba and numpy breeding give the same children.
        """
        ops = self.ops
        pa = np.concatenate([p.first for p in parents])
        pb = np.concatenate([p.second for p in parents])
        take = child_order([len(p.first) for p in parents], [p.n_children for p in parents])
        draws = draw_breeding(rng, len(pa), len(take), pop.shape[1], self.n_knots, ops, self.sigma_max)
        breed = breed_fused if self.fused else breed_reference
        late = ops.differential_rate > 0  # the differential bump comes before the repair
        # mutation aims at, and scales its steps by, how far each knot is from being
        # right: off the path (E(i)) or closer than epsilon to an obstacle, both in metres
        err = ev.point_deviation + np.maximum(self.safety_m - ev.knot_clearance, 0.0)
        kids = breed(pop, ev.point_deviation, err, pa, pb, take, draws,
                     self.params_late if late else self.params, self.limits)
        kid_err = err[first_parents(pa, pb, take)]
        if late:
            weights = kid_err if ops.mutation_centre == "deviation" else None
            donors_a = np.concatenate([p.donors_a for p in parents])
            donors_b = np.concatenate([p.donors_b for p in parents])
            kids = self.repair(op.differential_bump(rng, kids, pop[donors_a], pop[donors_b],
                                                    ops.differential_rate, self.widths, weights))
        if ops.extend_rate > 0:
            picks = np.flatnonzero(rng.random(len(kids)) < ops.extend_rate)
            if len(picks):
                extend_branch(kids, kid_err, picks, rng.random(len(picks)))
                kids[picks] = self.repair(kids[picks])
        if ops.knotwise_elite:
            # each block's last child is its knot-by-knot best instead
            last = np.cumsum([p.n_children for p in parents]) - 1
            kids[last] = np.stack([op.knotwise_elite(pop[p.pool], ev.point_deviation[p.pool],
                                                     ev.knot_clearance[p.pool], self.safety_m,
                                                     ops.knotwise_radius) for p in parents])
        return self.hold_start(kids)


def make_breeder(problem: Problem, config: PlannerConfig) -> Breeder:
    """The run's :class:`Breeder`."""
    ops = config.operators
    sigma_max = sigma_max_knots(problem.n_knots, ops.sigma_max_fraction)
    reach = problem.robot.reach_m
    return Breeder(ops=ops, limits=problem.limits, n_knots=problem.n_knots, sigma_max=sigma_max,
                   reach_m=reach, safety_m=problem.safety_distance, fused=config.kernel == "numba",
                   params=breed_params(ops, sigma_max, reach),
                   params_late=breed_params(ops, sigma_max, reach, repair=False),
                   start=None if problem.start is None else np.asarray(problem.start, dtype=float))
