"""The CGA loop (§4 steps 1–7), run as islands so that it finds several solution branches.

With ``niches = 1`` this is the paper's generational CGA with elitism and
extinction/immigration.  With more, the population is split into *islands*:
fixed shares that each run that same CGA on their own individuals.

- Each island starts around an *anchor*: end points picked, among a few random
  candidates, as far as possible (in joint space) from every solution and
  island known so far, so that fresh islands cover the branches systematically
  rather than in proportion to how easy each branch is to fall into.
- An island whose leader comes within ``niche_radius`` of a better island or of
  a solution already found is recycled (a new anchor, new individuals).
- An island that makes no progress for ``niche_patience`` generations is
  archived (its leader is reported) and recycled; so is one that has been
  within tolerance that long (its solution is kept).
- The run ends, once it has a solution, when a full round of fresh islands
  (``niches`` of them) has found nothing new and no island close to the path
  could still turn out safer.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from cgaplan.objective.criteria import acceptable
from cgaplan.objective.objective import Objective
from cgaplan.objective.reference import Evaluation
from cgaplan.model.problem import Problem
from cgaplan.cga import operators as op
from cgaplan.cga.breed import breed_fused, breed_params, breed_reference, draw_breeding, extend_branch
from cgaplan.cga.config import PlannerConfig

ANCHOR_CANDIDATES = 16
ANCHOR_SPREAD = 0.15  # share of each joint's range that an island's end points scatter by


def history_knots(n_k: int) -> tuple[int, ...]:
    """0-based knots whose angles the history follows: the paper's path points 1, 50 and 100
    of 100 (figures 14, 21, 31, 40), i.e. the first, the middle and the last."""
    return tuple(sorted({0, max(0, round(n_k / 2) - 1), n_k - 1}))


@dataclass
class Candidate:
    """One distinct solution: a joint path with its objective values."""

    joint_path: np.ndarray  # (M, N_k)
    values: dict
    found_generation: int
    origin: str  # "island" (alive at the end), "solution" or "archive"


@dataclass
class History:
    best_fitness: list = field(default_factory=list)
    best_max_deviation: list = field(default_factory=list)
    best_dmin_all: list = field(default_factory=list)
    n_niches: list = field(default_factory=list)
    knot_angles: list = field(default_factory=list)  # (3 knots, M) per generation
    knots: tuple = ()


@dataclass
class RunResult:
    termination: str
    generations: int
    wall_time_s: float
    candidates: list
    history: History
    population_best: Candidate


@dataclass
class Island:
    start: int
    stop: int
    born: int
    best_cost: float = np.inf
    last_progress: int = 0
    within_since: int | None = None
    solution: int | None = None  # index into the solutions it found


def _values(ev: Evaluation, k: int) -> dict:
    return {
        "fitness": float(ev.fitness[k]),
        "total_deviation": float(ev.total_deviation[k]),
        "max_deviation": float(ev.max_deviation[k]),
        "penalty": float(ev.penalty[k]),
        "dmin_all": float(ev.dmin_all[k]),
        "dmin_point": int(ev.dmin_point[k]),
        "n_col": int(ev.n_col[k]),
        "dcentre_all": float(ev.dcentre_all[k]),
        "dcentre_point": int(ev.dcentre_point[k]),
        "jumps": int(ev.jumps[k]) if ev.jumps is not None else 0,
    }


def within_tolerance(values: dict, tolerance: float, needs_clearance: bool = True) -> bool:
    """A solution by the one definition (:func:`cgaplan.objective.criteria.acceptable`)."""
    return bool(acceptable(values["max_deviation"], values["n_col"], values["jumps"], tolerance,
                           require_clearance=needs_clearance))


class CGA:
    def __init__(self, problem: Problem, config: PlannerConfig, rng: np.random.Generator,
                 evaluate: Callable[[np.ndarray], Evaluation] | None = None,
                 progress: Callable[[int, dict], None] | None = None):
        self.evaluate = evaluate or Objective(problem, config.objective.jump_penalty, config.kernel)
        self.problem = problem
        self.cfg = config
        self.rng = rng
        self.progress = progress
        self.needs_clearance = config.termination.stop_needs_clearance
        self.limits = problem.limits
        self.n_k = problem.n_knots
        self.sigma_max = max(1.0, config.operators.sigma_max_fraction * self.n_k)
        self.widths = (config.operators.mutation_sigma_min, self.sigma_max, config.operators.mutation_sigma_log)
        self.repair = op.REPAIRS[config.operators.repair]
        self.reach = problem.robot.reach_m
        self.breed_params = breed_params(config.operators, self.sigma_max, self.reach)
        self.breed_late = breed_params(config.operators, self.sigma_max, self.reach, repair=False)
        # distances between curves on a subsample of knots: branches differ everywhere
        self.sub = np.unique(np.linspace(0, self.n_k - 1, min(self.n_k, 16)).round().astype(int))
        self.islands: list[Island] = []

    def _layout(self) -> list[Island]:
        """Equal shares of the population, one per island (each at least 2 individuals)."""
        cfg = self.cfg
        n = min(cfg.islands.niches, cfg.operators.population // 2) if cfg.islands.niches > 1 else 1
        bounds = np.linspace(0, cfg.operators.population, n + 1).round().astype(int)
        return [Island(int(a), int(b), 0) for a, b in zip(bounds[:-1], bounds[1:])]

    # --- making individuals -----------------------------------------------------
    def _immigrants(self, n: int) -> np.ndarray:
        return self.repair(op.random_curves(self.rng, n, self.limits, self.n_k, self.cfg.operators.init,
                                            self.sigma_max), self.limits)

    def _anchored(self, n: int, known: list[np.ndarray]) -> np.ndarray:
        """``n`` smooth individuals around an anchor far from every ``known`` curve."""
        lo, hi = self.limits[:, 0], self.limits[:, 1]
        m = len(lo)
        th0 = self.rng.uniform(lo, hi, size=(ANCHOR_CANDIDATES, m))
        th1 = self.rng.uniform(lo, hi, size=(ANCHOR_CANDIDATES, m))
        pick = 0
        if known:
            cand = op.tanh_curves(th0, th1, self.n_k / 2, self.sigma_max, self.n_k)[:, :, self.sub]
            d = op.curve_distance(cand, np.stack([k[:, self.sub] for k in known])).min(axis=1)
            pick = int(np.argmax(d))
        spread = ANCHOR_SPREAD * (hi - lo)
        a0 = th0[pick] + self.rng.normal(size=(n, m)) * spread
        a1 = th1[pick] + self.rng.normal(size=(n, m)) * spread
        mu = self.rng.uniform(0, self.n_k - 1, size=(n, m))
        sigma = self.rng.uniform(1.0, self.sigma_max, size=(n, m))
        return self.repair(op.tanh_curves(a0, a1, mu, sigma, self.n_k), self.limits)

    # --- one generation of one batch of islands --------------------------------------
    def _offspring(self, pop, ev, blocks, out):
        """Elites and children of every island in ``blocks``, one batch of crossover and
        mutation, written into those blocks of ``out``."""
        cfg = self.cfg
        rng = self.rng
        elites, pa, pb, take, da, db, composites, ends = [], [], [], [], [], [], [], []
        n_pairs_total = 0
        n_kids = 0
        for isl in blocks:
            idx = np.arange(isl.start, isl.stop)
            members = idx[np.argsort(-ev.fitness[idx], kind="stable")]
            size = len(members)
            n_e = min(size, max(1, int(round(cfg.operators.elite_fraction * size))))
            elites.append(members[:n_e])
            n_c = size - n_e
            if n_c <= 0:
                ends.append(None)
                continue
            pool = op.rank_based_pool(members, cfg.operators.selection_ratio)
            n_pairs = (n_c + 1) // 2
            pa.append(rng.choice(pool, size=n_pairs))
            pb.append(rng.choice(pool, size=n_pairs))
            pairs = np.arange(n_pairs_total, n_pairs_total + n_pairs)
            take.append(np.stack([pairs, -1 - pairs], axis=1).ravel()[:n_c])
            n_pairs_total += n_pairs
            da.append(rng.choice(pool, size=n_c))
            db.append(rng.choice(pool, size=n_c))
            n_kids += n_c
            ends.append(n_kids - 1)
            if cfg.operators.knotwise_elite:
                composites.append(op.knotwise_elite(pop[pool], ev.point_deviation[pool],
                                                    ev.knot_clearance[pool],
                                                    self.problem.safety_distance,
                                                    cfg.operators.knotwise_radius))
        kids = None
        if pa:
            pa, pb, take, da, db = (np.concatenate(v) for v in (pa, pb, take, da, db))
            m = pop.shape[1]
            draws = draw_breeding(rng, len(pa), len(take), m, self.n_k, cfg.operators, self.sigma_max)
            breed = breed_fused if cfg.kernel == "numba" else breed_reference
            late = cfg.operators.differential_rate > 0  # the differential bump comes before the repair
            # mutation aims at, and scales its steps by, how far each knot is from being
            # right: off the path (E(i)) or closer than epsilon to an obstacle, both in metres
            err = ev.point_deviation + np.maximum(self.problem.safety_distance - ev.knot_clearance, 0.0)
            kids = breed(pop, ev.point_deviation, err, pa, pb, take, draws,
                         self.breed_late if late else self.breed_params, self.limits)
            kid_err = np.concatenate([err[pa], err[pb][::-1]])[take]  # each child's first parent's
            if late:
                weights = kid_err if cfg.operators.mutation_centre == "deviation" else None
                kids = op.differential_bump(rng, kids, pop[da], pop[db], cfg.operators.differential_rate,
                                            self.widths, weights)
                kids = self.repair(kids, self.limits)
            if cfg.operators.extend_rate > 0:
                picks = np.flatnonzero(rng.random(len(kids)) < cfg.operators.extend_rate)
                if len(picks):
                    extend_branch(kids, kid_err, picks, rng.random(len(picks)))
                    kids[picks] = self.repair(kids[picks], self.limits)
            if composites:
                kids[[e for e in ends if e is not None]] = np.stack(composites)
        k = 0
        for isl, el, end in zip(blocks, elites, ends):
            split = isl.start + len(el)
            out[isl.start:split] = pop[el]
            if end is not None:
                out[split:isl.stop] = kids[k:k + isl.stop - split]
                k += isl.stop - split

    # --- the loop -----------------------------------------------------------
    def run(self) -> RunResult:
        cfg, prob = self.cfg, self.problem
        t0 = time.perf_counter()
        n_p = cfg.operators.population
        islands = self.islands = self._layout()
        multi = len(islands) > 1
        if multi:
            pop = np.empty((n_p, self.problem.n_joints, self.n_k))
            for isl in islands:
                known = [pop[o.start] for o in islands if o.stop <= isl.start]
                pop[isl.start:isl.stop] = self._anchored(isl.stop - isl.start, known)
        else:
            pop = self._immigrants(n_p)
        ev = self.evaluate(pop)
        hist = History(knots=history_knots(self.n_k))
        archive: list[Candidate] = []
        solutions: list[Candidate] = []
        best_trace = hist.best_fitness  # the best of each generation (what elitism keeps)
        best_ever: list[float] = []
        last_new = None
        fresh_done = 0  # islands born after the last new solution that have since retired
        termination = "max-generations"
        gen = 0
        try:
            while True:
                leaders = np.array([isl.start + int(np.argmax(ev.fitness[isl.start:isl.stop]))
                                    for isl in islands])
                best = int(leaders[np.argmax(ev.fitness[leaders])])
                bv = _values(ev, best)
                hist.best_fitness.append(bv["fitness"])
                hist.best_max_deviation.append(bv["max_deviation"])
                hist.best_dmin_all.append(bv["dmin_all"])
                hist.n_niches.append(len(islands))
                hist.knot_angles.append(pop[best][:, list(hist.knots)].T.copy())
                if self.progress is not None:
                    self.progress(gen, bv)

                # solutions within tolerance: a new one, or the finder's better copy
                for isl, k in zip(islands, leaders):
                    v = _values(ev, k)
                    if not within_tolerance(v, prob.tolerance, self.needs_clearance):
                        isl.within_since = None
                        continue
                    if isl.within_since is None:
                        isl.within_since = gen
                    if isl.solution is not None:
                        solutions[isl.solution] = Candidate(pop[k].copy(), v, solutions[isl.solution].found_generation, "solution")
                    elif not self._near(pop[k], [s.joint_path for s in solutions]):
                        solutions.append(Candidate(pop[k].copy(), v, gen, "solution"))
                        isl.solution = len(solutions) - 1
                        last_new = gen
                        fresh_done = 0

                # termination (§5), checked on the state just evaluated
                explored = (not multi) or fresh_done >= len(islands)
                if solutions and cfg.termination.early_stop and explored and \
                        not self._safer_pending(ev, leaders, max(s.values["dmin_all"] for s in solutions)):
                    termination = "tolerance"
                    break
                if cfg.termination.early_stop and bv["fitness"] >= cfg.termination.target_fitness:
                    termination = "target-fitness"
                    break
                if gen >= cfg.termination.max_generations:
                    termination = "max-generations"
                    break
                # stall (§5): the best so far has not improved enough in a window.  With
                # islands the best so far includes what recycled islands found, and a run
                # with no solution yet goes on searching (fresh islands) to max_generations
                w = cfg.termination.stall_window
                ever = max(best_trace[-1], max((s.values["fitness"] for s in solutions), default=0.0))
                best_ever.append(max(ever, best_ever[-1]) if best_ever else ever)
                if cfg.termination.early_stop and gen >= w and best_ever[-1] - best_ever[-1 - w] < cfg.termination.stall_threshold \
                        and (solutions or not multi):
                    termination = "stall"
                    break

                # islands to recycle: merged, stale, or done
                retire = self._to_retire(pop, ev, leaders, solutions, archive, gen) if multi else []
                for i in retire:
                    if islands[i].born > (last_new if last_new is not None else -1):
                        fresh_done += 1

                # every block is rewritten: kept islands breed, retired ones are re-seeded
                keep = [isl for i, isl in enumerate(islands) if i not in retire]
                new_pop = np.empty_like(pop)
                if keep:
                    self._offspring(pop, ev, keep, new_pop)
                known = [pop[k] for i, k in enumerate(leaders) if i not in retire] + \
                    [s.joint_path for s in solutions] + [a.joint_path for a in archive]
                for i in retire:
                    isl = islands[i]
                    new_pop[isl.start:isl.stop] = self._anchored(isl.stop - isl.start, known)
                    known.append(new_pop[isl.start])
                    islands[i] = Island(isl.start, isl.stop, gen + 1, last_progress=gen + 1)
                # the paper's extinction and immigration, for a single population
                w = cfg.operators.immigration_window
                if not multi and gen >= w and gen % w == 0 and \
                        best_trace[-1] - best_trace[-1 - w] < cfg.operators.immigration_threshold:
                    new_pop = self._extinction(pop, ev, best, n_p)
                pop = new_pop
                ev = self.evaluate(pop)
                gen += 1
        except KeyboardInterrupt:
            termination = "interrupted"

        leaders = [isl.start + int(np.argmax(ev.fitness[isl.start:isl.stop])) for isl in islands]
        alive = [Candidate(pop[k].copy(), _values(ev, k), gen, "island") for k in leaders]
        best = max(alive, key=lambda c: c.values["fitness"])
        # an island that found a solution is already there, as that solution's latest copy
        alive = [c for c, isl in zip(alive, islands) if isl.solution is None]
        return RunResult(
            termination=termination,
            generations=gen,
            wall_time_s=time.perf_counter() - t0,
            candidates=solutions + alive + archive,
            history=hist,
            population_best=best,
        )

    # --- helpers -------------------------------------------------------------
    def _near(self, curve: np.ndarray, others: list) -> bool:
        if not others:
            return False
        d = op.curve_distance(curve[None][:, :, self.sub], np.stack(others)[:, :, self.sub])
        return bool((d < self.cfg.islands.niche_radius).any())

    def _to_retire(self, pop, ev, leaders, solutions, archive, gen) -> list[int]:
        """Indices of the islands to recycle this generation (archiving what they found)."""
        cfg = self.cfg
        order = np.argsort(-ev.fitness[leaders], kind="stable")
        retire: list[int] = []
        kept: list[np.ndarray] = []
        for i in order:
            isl = self.islands[i]
            k = leaders[i]
            v = _values(ev, k)
            cost = 1.0 / v["fitness"] - 1.0
            if cost < isl.best_cost * 0.99:  # progress: cost E + P down by 1 %
                isl.best_cost, isl.last_progress = cost, gen
            others = kept + [s.joint_path for j, s in enumerate(solutions) if j != isl.solution]
            if self._near(pop[k], others):
                retire.append(i)  # duplicate of a better island or a known solution
                continue
            if isl.within_since is not None and gen - isl.within_since >= cfg.islands.niche_patience:
                retire.append(i)  # done: its solution is kept
                continue
            if isl.within_since is None and gen - isl.last_progress >= cfg.islands.niche_patience:
                archive.append(Candidate(pop[k].copy(), v, gen, "archive"))
                retire.append(i)  # stuck (another branch's limits, an obstacle, ...)
                continue
            kept.append(pop[k])
        return retire

    def _safer_pending(self, ev, leaders, best_dmin: float) -> bool:
        """Is an island close to the path, not yet within tolerance, but safer?"""
        tol = self.problem.tolerance
        watch = self.cfg.islands.watch_factor * tol
        for k in leaders:
            v = _values(ev, k)
            if v["max_deviation"] <= watch and v["dmin_all"] > best_dmin and \
                    not within_tolerance(v, tol, self.needs_clearance):
                return True
        return False

    def _extinction(self, pop, ev, best, n_p):
        """Keep the best; refill half with immigrants, half with mutated copies of it (§4)."""
        cfg = self.cfg
        n_new = n_p - 1
        n_imm = n_new // 2
        src = np.repeat(pop[best][None], n_new - n_imm, axis=0)
        dev = np.repeat(ev.point_deviation[best][None], n_new - n_imm, axis=0)
        mutated = op.mutate(self.rng, src, 1.0, cfg.operators.p_mj, self.widths, cfg.operators.mutation_amplitude,
                            cfg.operators.mutation_min_amplitude,
                            dev if cfg.operators.mutation_centre == "deviation" else None,
                            cfg.operators.mutation_coupled, dev, self.reach, cfg.operators.mutation_decades)
        return np.concatenate([pop[best][None], self._immigrants(n_imm), self.repair(mutated, self.limits)])
