"""One generation of blocks of the population (§4 steps 3–7): elites, selection, children.

A block is an island (or the whole population).  Each keeps its elites and
fills the rest with children of rank-selected parents; the children of every
block bred in a generation are made in one batch (:func:`cgaplan.cga.breed`),
so the random draws come block by block for the parents, then once for the
crossover and mutation of them all.

:meth:`Breeder.next_blocks` has two ways to the same generation: the chain
(:meth:`Breeder.select` block by block, then :meth:`Breeder.children`: numpy
operators around the breeding kernel, or around its numpy reference), and, with
the numba kernel and no differential bump, the fused one: what the blocks fix is
worked out once per set of blocks (:func:`block_layout`), the parents of every
block come from one draw and the children, their branch extension, the knot-wise
elites and the start pose from one kernel call (:func:`cgaplan.cga.breed.breed_generation`);
the draws are the chain's, in its order, and the tests hold the two equal to the bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from cgaplan.cga import operators as op
from cgaplan.cga.breed import (BreedParams, breed_fused, breed_generation, breed_params, breed_reference,
                               breeding_draws, draw_breeding, extend_branch, pair_slots, repair_fused,
                               split_draws)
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


def elites_and_pool(size: int, ops: OperatorsConfig) -> tuple[int, int]:
    """A block of ``size``: how many elites it keeps, and how many of its best form the
    rank-based pool (:func:`.operators.rank_based_pool`).

    >>> elites_and_pool(125, OperatorsConfig()), elites_and_pool(1, OperatorsConfig())
    ((12, 63), (1, 1))
    """
    n_e = min(size, max(1, int(round(ops.elite_fraction * size))))
    return n_e, max(1, int(np.ceil(ops.selection_ratio * size)))


@dataclass(frozen=True, eq=False)
class BlockLayout:
    """What a generation's blocks fix before any draw (:func:`block_layout`), for the fused path.

    The ranking is every block's members, best first, block after block; positions in it
    are ranks.  The selection draws come block by block, as :meth:`Breeder.select` draws
    them: each pair's first parents, their second, then two donors per child.
    """

    members: np.ndarray  # every block's indices, block after block
    block_of: np.ndarray  # each member's block: the ranking's first key
    block_size: int  # the blocks' one size, or 0 where they differ
    draw_runs: tuple[tuple[int, int], ...]  # the selection draws: (how many, from a pool of how many), in turn
    base: np.ndarray  # each selection draw's block's best's rank
    pa_pos: np.ndarray  # where each pair's two parents are among the selection draws
    pb_pos: np.ndarray
    take: np.ndarray  # :func:`child_order`, int64
    slots: np.ndarray  # :func:`cgaplan.cga.breed.pair_slots`
    slot_ptr: np.ndarray
    rows: np.ndarray  # each child slot's row in the next population; -1: a knot-wise elite's
    elite_dst: np.ndarray  # the rows of the elites
    elite_src: np.ndarray  # their ranks
    pool_lo: np.ndarray  # per breeding block, with knot-wise elites: its pool's ranks [lo, hi),
    pool_hi: np.ndarray
    elite_row: np.ndarray  # and the row of its knot-wise elite
    no_picks: np.ndarray  # -1 per child slot: none extended

    @property
    def n_pairs(self) -> int:
        return len(self.pa_pos)

    @property
    def n_children(self) -> int:
        return len(self.take)


def block_layout(blocks: Sequence[tuple[int, int]], ops: OperatorsConfig) -> BlockLayout:
    """The :class:`BlockLayout` of ``blocks``, as :meth:`Breeder.select` and :meth:`Breeder.children`
    would lay them out; a block's knot-wise elite (``ops.knotwise_elite``) takes its last child slot.

    >>> lay = block_layout([(0, 10), (10, 14)], OperatorsConfig(knotwise_elite=True))
    >>> lay.n_pairs, lay.rows.tolist(), lay.elite_row.tolist(), lay.elite_dst.tolist()
    (7, [1, 2, 3, 4, 5, 6, 7, 8, -1, 11, 12, -1], [9, 13], [0, 10])
    """
    i64 = np.int64
    members, block_of, base, pa_pos, pb_pos, rows = [], [], [], [], [], []
    runs: list[tuple[int, int]] = []
    elite_dst, elite_src, pool_lo, pool_hi, pairs, children = [], [], [], [], [], []
    rank = draw = 0
    for b, (start, stop) in enumerate(blocks):
        size = stop - start
        n_e, k = elites_and_pool(size, ops)
        n_c = size - n_e
        members.append(np.arange(start, stop))
        block_of.append(np.full(size, b))
        elite_dst.append(np.arange(start, start + n_e))
        elite_src.append(np.arange(rank, rank + n_e))
        if n_c > 0:
            n_pairs = (n_c + 1) // 2
            n_draws = 2 * n_pairs + 2 * n_c
            if runs and runs[-1][1] == k:  # blocks of one size draw from pools of one size: one call
                runs[-1] = (runs[-1][0] + n_draws, k)
            else:
                runs.append((n_draws, k))
            base.append(np.full(n_draws, rank))
            pa_pos.append(draw + np.arange(n_pairs))
            pb_pos.append(draw + n_pairs + np.arange(n_pairs))
            rows.append(np.arange(start + n_e, stop))
            pool_lo.append(rank)
            pool_hi.append(rank + k)
            pairs.append(n_pairs)
            children.append(n_c)
            draw += n_draws
        rank += size

    def cat(parts: list) -> np.ndarray:
        return np.concatenate(parts).astype(i64) if parts else np.zeros(0, dtype=i64)

    take = child_order(pairs, children).astype(i64) if pairs else np.zeros(0, dtype=i64)
    row = cat(rows)
    lo, hi, elite_row = np.array(pool_lo, dtype=i64), np.array(pool_hi, dtype=i64), np.zeros(0, dtype=i64)
    if ops.knotwise_elite and pairs:
        last = np.cumsum(children) - 1
        elite_row = row[last].copy()
        row[last] = -1
    else:
        lo = hi = elite_row
    slots, slot_ptr = pair_slots(take, sum(pairs))
    sizes = {stop - start for start, stop in blocks}
    return BlockLayout(cat(members), cat(block_of), sizes.pop() if len(sizes) == 1 else 0, tuple(runs), cat(base), cat(pa_pos), cat(pb_pos), take, slots,
                       slot_ptr, row, cat(elite_dst), cat(elite_src), lo, hi, elite_row,
                       np.full(len(take), -1, dtype=i64))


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
    layouts: dict = field(default_factory=dict, repr=False)  # blocks -> their BlockLayout, for the fused path

    @property
    def fuses(self) -> bool:
        """Whether :meth:`next_blocks` takes the fused path: the numba kernel, no differential bump."""
        return self.fused and not self.ops.differential_rate > 0

    @property
    def lo(self) -> np.ndarray:
        return np.ascontiguousarray(self.limits[:, 0], dtype=float)

    @property
    def hi(self) -> np.ndarray:
        return np.ascontiguousarray(self.limits[:, 1], dtype=float)

    @property
    def widths(self) -> tuple[float, float, bool]:
        """The mutation bump widths: least, largest, and whether drawn log-uniformly."""
        return (self.ops.mutation_sigma_min, self.sigma_max, self.ops.mutation_sigma_log)

    def repair(self, pop: np.ndarray) -> np.ndarray:
        """``pop`` inside the limits (:data:`.operators.REPAIRS`; with the numba kernel, compiled)."""
        if self.fused:
            return repair_fused(pop, self.limits, self.ops.repair)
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
        n_e, _ = elites_and_pool(size, ops)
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
        if self.fuses:
            self.next_blocks_fused(rng, pop, ev, blocks, out)
        else:
            self.next_blocks_chain(rng, pop, ev, blocks, out)

    def next_blocks_chain(self, rng: np.random.Generator, pop: np.ndarray, ev: Evaluation,
                          blocks: Sequence[tuple[int, int]], out: np.ndarray) -> None:
        """:meth:`next_blocks` block by block: :meth:`select`, then :meth:`children`."""
        chosen = [self.select(rng, start, stop, ev.fitness) for start, stop in blocks]
        breeding = [p for p in chosen if p.n_children > 0]
        kids = self.children(rng, pop, ev, breeding) if breeding else np.empty((0,) + pop.shape[1:])
        first_kid = 0
        for p in chosen:
            split = p.start + len(p.elites)
            out[p.start:split] = pop[p.elites]
            out[split:p.stop] = kids[first_kid:first_kid + p.n_children]
            first_kid += p.n_children

    def layout(self, blocks: Sequence[tuple[int, int]]) -> BlockLayout:
        """:func:`block_layout` of ``blocks``, kept: a run breeds the same few sets of blocks again and again."""
        key = tuple((int(a), int(b)) for a, b in blocks)
        lay = self.layouts.get(key)
        if lay is None:
            if len(self.layouts) >= 64:
                self.layouts.clear()
            lay = self.layouts[key] = block_layout(key, self.ops)
        return lay

    def next_blocks_fused(self, rng: np.random.Generator, pop: np.ndarray, ev: Evaluation,
                          blocks: Sequence[tuple[int, int]], out: np.ndarray) -> None:
        """:meth:`next_blocks_chain`'s generation, to the bit, with the same draws in the same order,
        from one ranking, one draw of every parent and one kernel call (:attr:`fuses` only)."""
        ops, lay = self.ops, self.layout(blocks)
        # each block's members best first, equals in index order (the chain's stable argsort, block by block)
        fit = ev.fitness[lay.members]
        if lay.block_size:  # blocks of one size: a row each
            rows = lay.members.reshape(-1, lay.block_size)
            order = np.argsort(-fit.reshape(rows.shape), axis=1, kind="stable")
            ranked = np.take_along_axis(rows, order, axis=1).ravel()
        else:
            ranked = lay.members[np.lexsort((-fit, lay.block_of))]
        out[lay.elite_dst] = pop[ranked[lay.elite_src]]
        n_pairs, n_kids = lay.n_pairs, lay.n_children
        if not n_kids:
            return
        # rng.choice(pool, n) is pool[rng.integers(0, len(pool), n)], and calls one after the other draw
        # what one call for all of them draws: pools of one size take one call
        picked = [rng.integers(0, k, size=n) for n, k in lay.draw_runs]
        chosen = ranked[lay.base + (picked[0] if len(picked) == 1 else np.concatenate(picked))]
        m, n_k = pop.shape[1], pop.shape[2]
        n_u = breeding_draws(n_pairs, n_kids, m, ops)
        extend = ops.extend_rate > 0
        u = rng.random(n_u + (n_kids if extend else 0))
        draws = split_draws(u[:n_u], n_pairs, n_kids, m, n_k, ops, self.sigma_max)
        pick_of, u_ext = lay.no_picks, np.zeros(0)
        if extend:
            picks = np.flatnonzero(u[n_u:] < ops.extend_rate)
            if len(picks):
                u_ext = rng.random(len(picks))
                pick_of = lay.no_picks.copy()
                pick_of[picks] = np.arange(len(picks))
        start = self.start if self.start is not None else np.zeros(0)
        decay = op.start_decay(START_WIDTH_KNOTS, n_k) if self.start is not None else np.zeros(0)
        dev = np.ascontiguousarray(ev.point_deviation, dtype=float)
        breed_generation(out, np.ascontiguousarray(pop), dev, np.ascontiguousarray(ev.knot_clearance, dtype=float),
                         float(self.safety_m), chosen[lay.pa_pos], chosen[lay.pb_pos], lay.take, lay.slots,
                         lay.slot_ptr, lay.rows, draws, self.params, self.lo, self.hi, pick_of, u_ext, ranked,
                         lay.pool_lo, lay.pool_hi, lay.elite_row, start, decay)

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
