"""Islands: the population split into fixed shares that each run the CGA, to find several branches.

- Each island starts around an *anchor*: end points picked, among a few random
  candidates, as far as possible (in joint space) from every solution and
  island known so far, so that fresh islands cover the branches systematically
  rather than in proportion to how easy each branch is to fall into.
- An island whose leader comes within ``niche_radius`` of a better island or of
  a solution already found is recycled (a new anchor, new individuals).
- An island that makes no progress for ``niche_patience`` generations is
  archived (its leader is reported) and recycled; so is one that has been
  within tolerance that long (its solution is kept).
- Each fresh island's continuation seeds (:mod:`.continuation`) land on several branches;
  every one followed along the whole task that is a solution is offered to the archive
  (the branch census), not only the island's leader, which alone would keep one of them.
- The run ends, once it has a solution, when a full round of fresh islands
  (``niches`` of them) has found nothing new and no island close to the path
  could still turn out safer (:class:`.termination.ToleranceExplored`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import numpy as np

from cgaplan.cga import operators as op
from cgaplan.cga.archive import Archive
from cgaplan.cga.continuation import Continuation
from cgaplan.cga.offspring import Breeder
from cgaplan.cga.state import Island, PopulationBuffers, SearchState, settle, values_of, within_tolerance_each
from cgaplan.objective.reference import Evaluation

ANCHOR_CANDIDATES = 16  # random end-point pairs an anchor is picked from
ANCHOR_SPREAD = 0.15  # share of each joint's range that an island's end points scatter by
PROGRESS_RATIO = 0.99  # progress: the leader's cost E + P down by 1 %


def layout(population: int, niches: int) -> tuple[Island, ...]:
    """Equal shares of the population, one per island, each of at least 2 individuals.

    >>> [(i.start, i.stop) for i in layout(10, 3)], len(layout(5, 4)), len(layout(10, 1))
    ([(0, 3), (3, 7), (7, 10)], 2, 1)
    """
    n = min(niches, population // 2) if niches > 1 else 1
    bounds = np.linspace(0, population, n + 1).round().astype(int)
    return tuple(Island(int(a), int(b), 0) for a, b in zip(bounds[:-1], bounds[1:]))


def anchored(breeder: Breeder, rng: np.random.Generator, n: int, known: Sequence[np.ndarray],
             knots: np.ndarray) -> np.ndarray:
    """``n`` smooth individuals (eq. 21) around an anchor far from every ``known`` curve.

    The anchor is the pair of end points, of :data:`ANCHOR_CANDIDATES` drawn, whose
    curve lies farthest (on ``knots``) from the nearest known one; the individuals
    scatter their end points around it by :data:`ANCHOR_SPREAD` of each joint's range.
    With a start pose every one starts there: only the final end point is drawn
    and scattered.
    """
    lo, hi = breeder.limits[:, 0], breeder.limits[:, 1]
    m, n_k = len(lo), breeder.n_knots
    start = breeder.start
    th0 = np.broadcast_to(start, (ANCHOR_CANDIDATES, m)) if start is not None else \
        rng.uniform(lo, hi, size=(ANCHOR_CANDIDATES, m))
    th1 = rng.uniform(lo, hi, size=(ANCHOR_CANDIDATES, m))
    pick = 0
    if known:
        cand = op.tanh_curves(th0, th1, n_k / 2, breeder.sigma_max, n_k)[:, :, knots]
        d = op.curve_distance(cand, np.stack([k[:, knots] for k in known])).min(axis=1)
        pick = int(np.argmax(d))
    spread = ANCHOR_SPREAD * (hi - lo)
    a0 = th0[pick] if start is not None else th0[pick] + rng.normal(size=(n, m)) * spread
    a1 = th1[pick] + rng.normal(size=(n, m)) * spread
    mu = rng.uniform(0, n_k - 1, size=(n, m))
    sigma = rng.uniform(1.0, breeder.sigma_max, size=(n, m))
    return breeder.hold_start(breeder.repair(op.tanh_curves(a0, a1, mu, sigma, n_k)))


def progressed(island: Island, fitness: float, generation: int) -> Island:
    """The island with its progress updated: its leader's cost E + P = 1/F - 1 (eq. 13)
    fell below :data:`PROGRESS_RATIO` of the best so far.

    >>> progressed(Island(0, 4, 0, best_cost=1.0), 0.6, 7).last_progress  # cost 2/3
    7
    >>> progressed(Island(0, 4, 0, best_cost=1.0), 0.5025, 7).last_progress  # cost 0.99
    0
    """
    cost = 1.0 / fitness - 1.0
    if cost < island.best_cost * PROGRESS_RATIO:
        return replace(island, best_cost=cost, last_progress=generation)
    return island


def retirement(island: Island, merged: bool, generation: int, patience: int) -> str | None:
    """Why an island is recycled this generation, if it is.

    ``merged``: its leader is near a better island's or another solution;
    ``done``: it has been within tolerance for ``patience`` generations (its solution
    is kept); ``stale``: it has not progressed for ``patience`` generations.

    >>> retirement(Island(0, 4, 0, last_progress=3), False, 10, 7), retirement(Island(0, 4, 0), False, 6, 7)
    ('stale', None)
    >>> retirement(Island(0, 4, 0, within_since=2), False, 9, 7), retirement(Island(0, 4, 0), True, 0, 7)
    ('done', 'merged')
    """
    if merged:
        return "merged"
    if island.within_since is not None:
        return "done" if generation - island.within_since >= patience else None
    return "stale" if generation - island.last_progress >= patience else None


@dataclass(frozen=True, eq=False)
class Review:
    """The islands after one generation's review: progress updated, and those to recycle."""

    islands: tuple[Island, ...]
    retired: dict[int, str]  # island index -> why, fittest leader first
    archive: Archive  # with the leaders of stale islands added


def review(state: SearchState, patience: int) -> Review:
    """Each island's progress, and which to recycle, fittest leader first.

    An island is compared with the fitter islands kept before it and with every
    solution but its own; a stale one's leader goes to the archive.
    """
    gen, pop, archive = state.generation, state.population, state.archive
    islands = list(state.islands)
    order = np.argsort([-v["fitness"] for v in state.leader_values], kind="stable").tolist()
    # every leader's distance to every leader and solution at once: the numbers :func:`.archive.near`
    # takes one by one (retiring a stale leader changes no solution)
    n, knots = len(islands), archive.knots
    leaders = pop[list(state.leaders)][:, :, knots]
    solutions = [s.joint_path[:, knots] for s in archive.solutions]
    close = (op.curve_distance(leaders, np.concatenate([leaders, np.stack(solutions)]) if solutions else leaders)
             < archive.radius_rad).tolist()
    retired: dict[int, str] = {}
    kept: list[int] = []
    for i in order:
        k, v = state.leaders[i], state.leader_values[i]
        islands[i] = progressed(islands[i], v["fitness"], gen)
        own = islands[i].solution
        merged = any(close[i][o] for o in kept) or \
            any(close[i][n + j] for j in range(len(solutions)) if j != own)
        why = retirement(islands[i], merged, gen, patience)
        if why is None:
            kept.append(i)
            continue
        retired[i] = why
        if why == "stale":
            archive = archive.retire(pop[k], v, gen)
    return Review(tuple(islands), retired, archive)


@dataclass(frozen=True, eq=False)
class Islands:
    """Islands that breed side by side and are recycled when merged, stale or done."""

    breeder: Breeder
    rng: np.random.Generator
    evaluate: Callable[[np.ndarray], Evaluation]
    population: int
    layout: tuple[Island, ...]  # from :func:`layout`
    archive: Archive  # the empty archive the run starts with
    patience: int  # generations an island may go without progress, or stay done
    tolerance_m: float
    needs_clearance: bool
    continuation: Continuation | None = None  # seeds a share of each fresh island on the task
    buffers: PopulationBuffers = field(default_factory=PopulationBuffers, repr=False)  # to breed into

    def start(self) -> SearchState:
        """Each island anchored away from those before it, evaluated."""
        pop = np.empty((self.population, self.breeder.limits.shape[0], self.breeder.n_knots))
        for isl in self.layout:
            known = [pop[o.start] for o in self.layout if o.stop <= isl.start]
            pop[isl.start:isl.stop] = anchored(self.breeder, self.rng, isl.size, known, self.archive.knots)
        census = self._seed(pop, self.layout)
        return self._census(self._settle(0, pop, self.layout, self.archive, None, 0), census)

    def step(self, state: SearchState) -> SearchState:
        """One generation: kept islands breed, retired ones are re-seeded away from all known."""
        gen, pop = state.generation, state.population
        rev = review(state, self.patience)
        last_new = state.archive.last_new if state.archive.last_new is not None else -1
        fresh = state.fresh_retired + sum(rev.islands[i].born > last_new for i in rev.retired)
        kept = [i for i in range(len(rev.islands)) if i not in rev.retired]
        new = self.buffers.like(pop)  # every row is written: kept islands bred, retired anchored
        self.breeder.next_blocks(self.rng, pop, state.evaluation,
                                 [(rev.islands[i].start, rev.islands[i].stop) for i in kept], new)
        known = [pop[state.leaders[i]] for i in kept] + rev.archive.paths()
        islands = list(rev.islands)
        for i in rev.retired:
            isl = islands[i]
            new[isl.start:isl.stop] = anchored(self.breeder, self.rng, isl.size, known, self.archive.knots)
            known.append(new[isl.start])
            islands[i] = Island(isl.start, isl.stop, gen + 1, last_progress=gen + 1)
        census = self._seed(new, [islands[i] for i in rev.retired])
        return self._census(self._settle(gen + 1, new, tuple(islands), rev.archive, state, fresh), census)

    def _seed(self, pop: np.ndarray, fresh: Sequence[Island]) -> np.ndarray:
        """The continuation's share of each ``fresh`` island of ``pop`` seeded on the task, in place;
        the rows followed along the whole task."""
        if self.continuation is not None and fresh:
            return self.continuation.seed(pop, [(isl.start, isl.stop) for isl in fresh])
        return np.zeros(0, dtype=int)

    def _census(self, state: SearchState, rows: np.ndarray) -> SearchState:
        """The state with every seeded row that is a solution offered to the archive, fittest first.

        One island's seeds fall into several branches, but it breeds towards its leader and
        the others are lost within a few generations: offered here, every branch a seed
        followed is kept, not only the leader's (an island later bred onto one of them is
        merged, as onto any solution, and sent elsewhere).  A new one restarts the count of
        fresh islands retired, as a leader's would: exploring goes on while seeds find more.
        """
        if not rows.size:
            return state
        ev, gen = state.evaluation, state.generation
        ks = rows.tolist()
        seeds = values_of(ev, ks)
        found = [(k, v) for k, v, ok in zip(ks, seeds, within_tolerance_each(seeds, self.tolerance_m,
                                                                             self.needs_clearance)) if ok]
        if not found:
            return state
        found.sort(key=lambda kv: -kv[1]["fitness"])  # stable: equals keep their row order
        archive = state.archive.add_distinct([state.population[k] for k, _ in found], [v for _, v in found], gen)
        if archive is state.archive or len(archive.solutions) == len(state.archive.solutions):
            return state
        return replace(state, archive=archive, fresh_retired=0 if archive.last_new == gen else state.fresh_retired)

    def _settle(self, generation: int, pop: np.ndarray, islands: tuple[Island, ...], archive: Archive,
                before: SearchState | None, fresh_retired: int) -> SearchState:
        return settle(generation, pop, self.evaluate(pop), islands, archive, before, fresh_retired,
                      self.tolerance_m, self.needs_clearance)
