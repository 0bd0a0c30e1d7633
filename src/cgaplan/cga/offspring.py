"""One generation of blocks of the population (§4 steps 3–7): elites, selection, children.

A block is an island (or the whole population).  Each keeps its elites and
fills the rest with children of rank-selected parents; the children of every
block bred in a generation are made in one batch (:func:`cgaplan.cga.breed`),
so the random draws come block by block for the parents, then once for the
crossover and mutation of them all.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from cgaplan.cga import operators as op
from cgaplan.cga.breed import (BreedParams, breed_fused, breed_params, breed_reference, draw_breeding,
                               extend_branch, knotwise_elites_fused, pair_slots)
from cgaplan.cga.config import OperatorsConfig, PlannerConfig
from cgaplan.model.problem import Problem
from cgaplan.objective.reference import Evaluation

# knots over which a curve moved off the start pose is drawn back to it (:func:`.operators.restore_start`):
# wide enough to leave no kink, narrow enough not to undo what breeding changed further on
START_WIDTH_KNOTS = 3.0
MAX_LAYOUTS = 64  # sets of blocks a breeder keeps the layout of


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
class BlockLayout:
    """What a set of blocks fixes for every generation it breeds, whatever the fitness
    (:func:`block_layout`): each block keeps its ``n_e`` best, and its other rows are
    children of pairs drawn from its pool, its best ``k`` (rank-based selection, §4 step 3).

    Blocks are ranked best first, equals in index order, and each block's parents
    are drawn from its pool in turn: first parents, second parents, then a pair of
    donors per child (for the differential bump).
    """

    starts: np.ndarray  # (B,) each block's first row
    sizes: np.ndarray  # (B,) its rows
    n_elites: np.ndarray  # (B,)
    pool_sizes: np.ndarray  # (B,) k
    n_pairs: np.ndarray  # (B,) 0 for a block of elites only
    n_children: np.ndarray  # (B,)
    rank_of: np.ndarray  # (B,) where each block's best is in the ranking
    draw_runs: tuple[tuple[int, int], ...]  # the parents' draws: (how many, from a pool of how many), in turn
    first_pos: np.ndarray  # where each pair's first parent is among the draws
    second_pos: np.ndarray
    donor_a_pos: np.ndarray  # where each child's donors are
    donor_b_pos: np.ndarray
    pair_rank: np.ndarray  # each pair's block's rank_of
    child_rank: np.ndarray  # each child's block's rank_of
    take: np.ndarray  # :func:`child_order`, int64
    slots: tuple[np.ndarray, np.ndarray]  # :func:`.breed.pair_slots` of take
    child_rows: np.ndarray  # each child's row of the next population
    last_child: np.ndarray  # each breeding block's last child (a knot-wise elite where those are on)
    pool_first: np.ndarray  # each breeding block's pool: where it starts in the ranking
    pool_size: np.ndarray  # and its k
    elite_rows: np.ndarray  # the elites' rows of the next population, block after block
    elite_ranks: np.ndarray  # their places in the ranking

    @property
    def one_size(self) -> bool:
        """Blocks all of one size: ranked as rows of one array."""
        return len(self.sizes) > 0 and bool((self.sizes == self.sizes[0]).all())


def block_layout(blocks: Sequence[tuple[int, int]], ops: OperatorsConfig) -> BlockLayout:
    """The :class:`BlockLayout` of ``blocks`` (``[start, stop)`` each).

    >>> lay = block_layout([(0, 10), (10, 15)], OperatorsConfig(population=15))
    >>> lay.n_elites.tolist(), lay.pool_sizes.tolist(), lay.take.tolist(), lay.child_rows.tolist()
    ([1, 1], [5, 3], [0, -1, 1, -2, 2, -3, 3, -4, 4, 5, -6, 6, -7], [1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14])
    """
    i64 = np.int64
    starts = np.array([a for a, _ in blocks], dtype=i64)
    sizes = np.array([b - a for a, b in blocks], dtype=i64)
    n_e = np.array([min(n, max(1, int(round(ops.elite_fraction * n)))) for n in sizes.tolist()], dtype=i64)
    n_c = sizes - n_e
    pool = np.array([len(op.rank_based_pool(np.arange(n), ops.selection_ratio)) for n in sizes.tolist()], dtype=i64)
    n_pairs = np.where(n_c > 0, (n_c + 1) // 2, 0)
    rank_of = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(i64)
    runs: list[tuple[int, int]] = []
    first, second, don_a, don_b, pair_rank, child_rank = [], [], [], [], [], []
    draw = 0
    for b in range(len(blocks)):
        if n_c[b] <= 0:
            continue
        p, c, k = int(n_pairs[b]), int(n_c[b]), int(pool[b])
        n_draws = 2 * p + 2 * c
        if runs and runs[-1][1] == k:  # pools of one size, one after the other: one call draws them all
            runs[-1] = (runs[-1][0] + n_draws, k)
        else:
            runs.append((n_draws, k))
        first.append(draw + np.arange(p))
        second.append(draw + p + np.arange(p))
        don_a.append(draw + 2 * p + np.arange(c))
        don_b.append(draw + 2 * p + c + np.arange(c))
        pair_rank.append(np.full(p, rank_of[b]))
        child_rank.append(np.full(c, rank_of[b]))
        draw += n_draws
    breeding = n_c > 0

    def cat(parts: list) -> np.ndarray:
        return np.concatenate(parts).astype(i64) if parts else np.empty(0, dtype=i64)

    take = child_order(n_pairs[breeding].tolist(), n_c[breeding].tolist()).astype(i64) if breeding.any() \
        else np.empty(0, dtype=i64)
    child_rows = cat([np.arange(a + e, a + n) for a, n, e in zip(starts, sizes, n_e) if n > e])
    elite_rows = cat([np.arange(a, a + e) for a, e in zip(starts, n_e)])
    elite_ranks = cat([np.arange(r, r + e) for r, e in zip(rank_of, n_e)])
    return BlockLayout(starts, sizes, n_e, pool, n_pairs, n_c, rank_of, tuple(runs), cat(first), cat(second),
                       cat(don_a), cat(don_b), cat(pair_rank), cat(child_rank), take,
                       pair_slots(take, int(n_pairs.sum())), child_rows,
                       (np.cumsum(n_c[breeding]) - 1).astype(i64), rank_of[breeding], pool[breeding],
                       elite_rows, elite_ranks)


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
    layouts: dict = field(default_factory=dict, repr=False)  # :meth:`layout`'s, by blocks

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

    def layout(self, blocks: Sequence[tuple[int, int]]) -> BlockLayout:
        """:func:`block_layout` of ``blocks``, kept: a run breeds few sets of blocks."""
        key = tuple((int(a), int(b)) for a, b in blocks)
        lay = self.layouts.get(key)
        if lay is None:
            if len(self.layouts) >= MAX_LAYOUTS:
                self.layouts.clear()
            lay = self.layouts[key] = block_layout(key, self.ops)
        return lay

    def next_blocks(self, rng: np.random.Generator, pop: np.ndarray, ev: Evaluation,
                    blocks: Sequence[tuple[int, int]], out: np.ndarray) -> None:
        """Write into ``out`` the next generation of each block ``[start, stop)`` of ``pop``:
        its elites, then its children (§4 steps 3–7)."""
        lay = self.layout(blocks)
        ranked = ranking(lay, ev.fitness)
        out[lay.elite_rows] = pop[ranked[lay.elite_ranks]]
        if not len(lay.take):
            return
        # rng.choice(pool, n) is pool[rng.integers(0, len(pool), n)], and calls one after the
        # other draw what one call for all of them draws: pools of one size take one call
        runs = [rng.integers(0, k, size=n) for n, k in lay.draw_runs]
        picked = runs[0] if len(runs) == 1 else np.concatenate(runs)
        self.children(rng, pop, ev, lay, ranked, picked, out)

    def children(self, rng: np.random.Generator, pop: np.ndarray, ev: Evaluation, lay: BlockLayout,
                 ranked: np.ndarray, picked: np.ndarray, out: np.ndarray) -> None:
        """The children of every block of ``lay``, in one batch, into their rows of ``out``
        (§4 steps 4–6); ``picked`` are the parents' draws, ranks within each pool.

        With a start pose, knot 0 is restored once here, after every operator and
        repair, so the numba and numpy breeding give the same children.
        """
        ops, rows = self.ops, lay.child_rows
        pa = ranked[lay.pair_rank + picked[lay.first_pos]]
        pb = ranked[lay.pair_rank + picked[lay.second_pos]]
        draws = draw_breeding(rng, len(pa), len(rows), pop.shape[1], self.n_knots, ops, self.sigma_max)
        late = ops.differential_rate > 0  # the differential bump comes before the repair
        # mutation aims at, and scales its steps by, how far each knot is from being
        # right: off the path (E(i)) or closer than epsilon to an obstacle, both in metres
        err = np.subtract(self.safety_m, ev.knot_clearance)
        np.maximum(err, 0.0, out=err)  # in place: each temporary of the population's knots costs more than its sum
        err += ev.point_deviation
        params = self.params_late if late else self.params
        if self.fused:
            breed_fused(pop, ev.point_deviation, err, pa, pb, lay.take, draws, params, self.limits,
                        out=out, rows=rows, slots=lay.slots)
        else:
            out[rows] = breed_reference(pop, ev.point_deviation, err, pa, pb, lay.take, draws, params, self.limits)
        if late:
            weights = err[first_parents(pa, pb, lay.take)] if ops.mutation_centre == "deviation" else None
            donors_a = ranked[lay.child_rank + picked[lay.donor_a_pos]]
            donors_b = ranked[lay.child_rank + picked[lay.donor_b_pos]]
            out[rows] = self.repair(op.differential_bump(rng, out[rows], pop[donors_a], pop[donors_b],
                                                         ops.differential_rate, self.widths, weights))
        if ops.extend_rate > 0:
            picks = np.flatnonzero(rng.random(len(rows)) < ops.extend_rate)
            if len(picks):
                at = rows[picks]
                outside = np.zeros(len(picks), dtype=bool)
                extend_branch(out, err, at, rng.random(len(picks)), err_rows=first_parents(pa, pb, lay.take[picks]),
                              limits=self.limits, outside=outside)
                if outside.any():  # the repairs change only curves outside the limits: the others need no copy
                    bad = at[outside]
                    out[bad] = self.repair(out[bad])
        if ops.knotwise_elite:
            # each block's last child is its knot-by-knot best instead
            if self.fused:
                knotwise_elites_fused(pop, ev.point_deviation, ev.knot_clearance, ranked, lay.pool_first,
                                      lay.pool_size, self.safety_m, ops.knotwise_radius, out, rows[lay.last_child])
            else:
                out[rows[lay.last_child]] = self.knotwise_elites(pop, ev, lay, ranked)
        if self.start is not None:
            out[rows] = self.hold_start(out[rows])

    def knotwise_elites(self, pop: np.ndarray, ev: Evaluation, lay: BlockLayout, ranked: np.ndarray) -> np.ndarray:
        """Each breeding block's :func:`.operators.knotwise_elite` of its pool (numpy: the reference
        for :func:`.breed.knotwise_elites_fused`)."""
        pools = [ranked[f:f + k] for f, k in zip(lay.pool_first.tolist(), lay.pool_size.tolist())]
        return np.stack([op.knotwise_elite(pop[q], ev.point_deviation[q], ev.knot_clearance[q], self.safety_m,
                                           self.ops.knotwise_radius) for q in pools])


def ranking(lay: BlockLayout, fitness: np.ndarray) -> np.ndarray:
    """Every block's rows best first, equals in index order (a stable sort), block after block;
    blocks of one size as the rows of one array."""
    if not len(lay.sizes):
        return np.empty(0, dtype=np.int64)
    if lay.one_size:
        order = np.argsort(-fitness[lay.starts[:, None] + np.arange(lay.sizes[0])], axis=1, kind="stable")
        return (lay.starts[:, None] + order).ravel()
    return np.concatenate([a + np.argsort(-fitness[a:a + n], kind="stable")
                           for a, n in zip(lay.starts.tolist(), lay.sizes.tolist())])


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
