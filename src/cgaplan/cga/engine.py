"""The CGA loop (§4 steps 1–7), with niches that keep several solution branches alive.

A *niche* is the set of individuals nearest to one *leader*.  Leaders are
picked greedily in fitness order, each at least ``niche_radius`` (mean joint
angle distance) from the better ones, at most ``niches`` of them.  Each niche
gets an equal share of the population, keeps its elites and mates only within
itself, so a safer branch is not crowded out by a branch that happens to be
fitter early on.  With ``niches = 1`` this is exactly the paper's generational
CGA with elitism.

A niche that has gone ``niche_patience`` generations without improving is
archived (its leader is one distinct solution) and its share is refilled with
immigrants, so the search keeps looking for other branches.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..objective import Evaluation
from ..problem import Problem
from . import operators as op
from .config import CGAConfig

HISTORY_KNOTS = (0.0, 0.5, 1.0)  # path points 1, 50 and 100 of 100 (figures 14, 21, 31, 40)


@dataclass
class Candidate:
    """One distinct solution: a joint path with its objective values."""

    joint_path: np.ndarray  # (M, N_k)
    values: dict
    found_generation: int
    origin: str  # "niche" (alive at the end) or "archive"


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
    }


def within_tolerance(values: dict, tolerance: float, needs_clearance: bool = True) -> bool:
    ok = values["max_deviation"] <= tolerance
    return ok and (values["n_col"] == 0 or not needs_clearance)


class CGA:
    def __init__(self, problem: Problem, config: CGAConfig, rng: np.random.Generator,
                 evaluate: Callable[[np.ndarray], Evaluation] | None = None,
                 progress: Callable[[int, dict], None] | None = None):
        if evaluate is None:
            from ..kernel import FastEvaluator
            evaluate = FastEvaluator(problem)
        self.problem = problem
        self.cfg = config
        self.rng = rng
        self.evaluate = evaluate
        self.progress = progress
        self.needs_clearance = config.stop_needs_clearance
        self.limits = problem.limits
        self.n_k = problem.n_knots
        self.sigma_max = max(1.0, config.sigma_max_fraction * self.n_k)
        self.widths = (config.mutation_sigma_min, self.sigma_max, config.mutation_sigma_log)
        self.repair = op.REPAIRS[config.repair]
        rows = problem.robot.rows
        self.reach = float(sum(np.hypot(r.a, r.d) for r in rows) + np.linalg.norm(problem.robot.tool))
        # niche distances on a subsample of knots: branches differ everywhere
        self.sub = np.unique(np.linspace(0, self.n_k - 1, min(self.n_k, 16)).round().astype(int))

    # --- pieces -------------------------------------------------------------
    def _immigrants(self, n: int) -> np.ndarray:
        return self.repair(op.random_curves(self.rng, n, self.limits, self.n_k, self.cfg.init,
                                            self.sigma_max), self.limits)

    def _leaders(self, pop: np.ndarray, order: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Greedy leaders in fitness order and the nearest-leader label of every individual."""
        x = pop[:, :, self.sub]
        leaders = [order[0]]
        dist = op.curve_distance(x, x[order[0]][None])
        while len(leaders) < self.cfg.niches:
            far = dist.min(axis=1)[order] > self.cfg.niche_radius
            if not far.any():
                break
            nxt = order[np.argmax(far)]
            leaders.append(nxt)
            dist = np.concatenate([dist, op.curve_distance(x, x[nxt][None])], axis=1)
        return np.array(leaders), np.argmin(dist, axis=1)

    def _offspring(self, pop, ev, order, labels, n_leaders, slots):
        """Elites and children of every niche, crossover and mutation done in one batch.

        Returns the new population and, for each new individual, its niche.
        """
        cfg = self.cfg
        rng = self.rng
        elites, owner_e, owner_c = [], [], []
        pa, pb, take, da, db, composites = [], [], [], [], [], []
        n_pairs_total = 0
        for s in range(n_leaders):
            members = order[labels[order] == s]
            n_e = min(len(members), max(1, int(round(cfg.elite_fraction * slots[s]))))
            elites.append(members[:n_e])
            owner_e.append(np.full(n_e, s))
            n_c = int(slots[s] - n_e)
            if n_c <= 0:
                continue
            owner_c.append(np.full(n_c, s))
            pool = op.rank_based_pool(members, cfg.selection_ratio)
            n_pairs = (n_c + 1) // 2
            pa.append(rng.choice(pool, size=n_pairs))
            pb.append(rng.choice(pool, size=n_pairs))
            pairs = np.arange(n_pairs_total, n_pairs_total + n_pairs)
            take.append(np.stack([pairs, -1 - pairs], axis=1).ravel()[:n_c])
            n_pairs_total += n_pairs
            da.append(rng.choice(pool, size=n_c))
            db.append(rng.choice(pool, size=n_c))
            if cfg.knotwise_elite:
                composites.append(op.knotwise_elite(pop[pool], ev.point_deviation[pool],
                                                    ev.knot_clearance[pool],
                                                    self.problem.safety_distance,
                                                    cfg.knotwise_radius))
        elites = np.concatenate(elites)
        owner = np.concatenate(owner_e + owner_c)
        if not pa:
            return pop[elites].copy(), owner
        pa, pb, take, da, db = (np.concatenate(v) for v in (pa, pb, take, da, db))
        c1, c2 = op.crossover(rng, pop[pa], pop[pb], cfg.p_ci, cfg.p_cj, self.sigma_max)
        if cfg.knotwise_rate > 0:
            kw = rng.random(len(pa)) < cfg.knotwise_rate
            dev = ev.point_deviation
            k1, k2 = op.knotwise_crossover(pop[pa[kw]], pop[pb[kw]], dev[pa[kw]], dev[pb[kw]],
                                           cfg.knotwise_radius)
            c1[kw], c2[kw] = k1, k2
        # children L and L+1 of pair j sit at j and -1 - j of [c1, reversed c2]
        both = np.concatenate([c1, c2[::-1]])
        kids = both[take]
        dev = ev.point_deviation
        dev = np.concatenate([dev[pa], dev[pb][::-1]])[take]  # each child's first parent's E(i)
        weights = dev if cfg.mutation_centre == "deviation" else None
        kids = op.mutate(rng, kids, cfg.p_mi, cfg.p_mj, self.widths, cfg.mutation_amplitude,
                         cfg.mutation_min_amplitude, weights, cfg.mutation_coupled, dev,
                         self.reach)
        if cfg.differential_rate > 0:
            kids = op.differential_bump(rng, kids, pop[da], pop[db], cfg.differential_rate,
                                        self.widths, weights)
        kids = self.repair(kids, self.limits)
        if composites:
            # each niche's composite replaces its last child (children are in niche order)
            ends = np.cumsum([len(o) for o in owner_c]) - 1
            kids[ends] = np.stack(composites)
        return np.concatenate([pop[elites], kids]), owner

    # --- the loop -----------------------------------------------------------
    def run(self) -> RunResult:
        cfg, prob = self.cfg, self.problem
        t0 = time.perf_counter()
        n_p = cfg.population
        pop = self._immigrants(n_p)
        ev = self.evaluate(pop)
        hist = History(knots=tuple(int(round(f * (self.n_k - 1))) for f in HISTORY_KNOTS))
        archive: list[Candidate] = []
        best_trace: list[float] = []
        tracked: list = []  # per live niche: (leader curve, best cost, generation of last progress)
        last_new_success = None
        successes: list[tuple[np.ndarray, float]] = []
        termination = "max-generations"
        gen = 0
        try:
            while True:
                order = np.argsort(-ev.fitness, kind="stable")
                leaders, labels = self._leaders(pop, order)
                best = order[0]
                bv = _values(ev, best)
                best_trace.append(bv["fitness"])
                hist.best_fitness.append(bv["fitness"])
                hist.best_max_deviation.append(bv["max_deviation"])
                hist.best_dmin_all.append(bv["dmin_all"])
                hist.n_niches.append(len(leaders))
                hist.knot_angles.append(pop[best][:, list(hist.knots)].T.copy())
                if self.progress is not None:
                    self.progress(gen, bv)

                # distinct solutions within tolerance seen so far
                for k in leaders:
                    v = _values(ev, k)
                    if within_tolerance(v, prob.tolerance, self.needs_clearance) and \
                            not self._near_any(pop[k], [c for c, _ in successes]):
                        successes.append((pop[k].copy(), v["dmin_all"]))
                        last_new_success = gen

                # termination (§5), checked on the state just evaluated; a run that has
                # a solution goes on while a niche near the path that could be safer
                # still improves (a stale one is archived after niche_patience)
                if successes and cfg.early_stop and gen - last_new_success >= cfg.niche_patience \
                        and not self._safer_pending(ev, leaders, max(d for _, d in successes)):
                    termination = "tolerance"
                    break
                if cfg.early_stop and bv["fitness"] >= cfg.target_fitness:
                    termination = "target-fitness"
                    break
                if gen >= cfg.max_generations:
                    termination = "max-generations"
                    break
                w = cfg.stall_window
                if cfg.early_stop and gen >= w and best_trace[-1] - best_trace[-1 - w] < cfg.stall_threshold:
                    termination = "stall"
                    break

                # niches that stopped improving are archived and refilled with immigrants
                refill = np.zeros(len(leaders), dtype=bool)
                if cfg.niche_patience > 0 and cfg.niches > 1:
                    tracked = self._track(pop, ev, leaders, tracked, gen)
                    for s, k in enumerate(leaders):
                        v = _values(ev, k)
                        if gen - tracked[s][2] >= cfg.niche_patience and \
                                not within_tolerance(v, prob.tolerance, self.needs_clearance):
                            archive.append(Candidate(pop[k].copy(), v, gen, "archive"))
                            refill[s] = True
                    tracked = [t for t, r in zip(tracked, refill) if not r]

                slots = self._shares(ev, leaders, n_p)
                new_pop, owner = self._offspring(pop, ev, order, labels, len(leaders), slots)
                # extinction and immigration (§4): whole population, or stale niches only
                w = cfg.immigration_window
                if gen >= w and best_trace[-1] - best_trace[-1 - w] < cfg.immigration_threshold \
                        and (gen % w == 0):
                    new_pop = self._extinction(pop, ev, leaders, n_p)
                elif refill.any():
                    stale = refill[owner]
                    new_pop[stale] = self._immigrants(int(stale.sum()))
                pop = new_pop
                ev = self.evaluate(pop)
                gen += 1
        except KeyboardInterrupt:
            termination = "interrupted"

        order = np.argsort(-ev.fitness, kind="stable")
        leaders, _ = self._leaders(pop, order)
        alive = [Candidate(pop[k].copy(), _values(ev, k), gen, "niche") for k in leaders]
        return RunResult(
            termination=termination,
            generations=gen,
            wall_time_s=time.perf_counter() - t0,
            candidates=alive + archive,
            history=hist,
            population_best=alive[0],
        )

    # --- helpers -------------------------------------------------------------
    def _shares(self, ev, leaders, n_p: int) -> np.ndarray:
        """Population share of each niche: a niche already within tolerance needs only a
        ``converged_share`` of a full one to stay alive; the rest goes to the search."""
        tol = self.problem.tolerance
        w = np.array([self.cfg.converged_share if within_tolerance(_values(ev, k), tol, self.needs_clearance)
                      else 1.0 for k in leaders])
        slots = np.floor(n_p * w / w.sum()).astype(int)
        slots = np.maximum(slots, 2)
        while slots.sum() > n_p:
            slots[np.argmax(slots)] -= 1
        slots[np.argsort(-w, kind="stable")[: n_p - slots.sum()]] += 1
        return slots

    def _safer_pending(self, ev, leaders, best_dmin: float) -> bool:
        """Is a live niche close to the path, not yet within tolerance, but safer?"""
        tol = self.problem.tolerance
        watch = self.cfg.watch_factor * tol
        for k in leaders:
            v = _values(ev, k)
            if v["max_deviation"] <= watch and v["dmin_all"] > best_dmin and \
                    not within_tolerance(v, tol, self.needs_clearance):
                return True
        return False

    def _near_any(self, curve: np.ndarray, others: list) -> bool:
        if not others:
            return False
        d = op.curve_distance(curve[None][:, :, self.sub], np.stack(others)[:, :, self.sub])
        return bool((d < self.cfg.niche_radius).any())

    def _track(self, pop, ev, leaders, tracked, gen):
        """Follow niches across generations: (leader curve, best cost, last progress), per leader.

        Progress is a drop of the cost E + P = 1/F - 1 by more than 1 %: fitness
        itself moves too little near convergence to tell progress from noise.
        """
        out = []
        for k in leaders:
            cost = 1.0 / float(ev.fitness[k]) - 1.0
            curve = pop[k][:, self.sub]
            match = None
            if tracked:
                d = op.curve_distance(curve[None], np.stack([t[0] for t in tracked]))[0]
                j = int(np.argmin(d))
                if d[j] < self.cfg.niche_radius:
                    match = tracked[j]
            if match is None:
                out.append((curve, cost, gen))
            elif cost < match[1] * 0.99:
                out.append((curve, cost, gen))
            else:
                out.append((curve, match[1], match[2]))
        return out

    def _extinction(self, pop, ev, leaders, n_p):
        """Keep the leaders; refill half with immigrants, half with mutated leaders."""
        cfg = self.cfg
        keep = pop[leaders]
        n_new = n_p - len(keep)
        n_imm = n_new // 2
        pick = leaders[self.rng.integers(0, len(keep), size=n_new - n_imm)]
        dev = ev.point_deviation[pick]
        mutated = op.mutate(self.rng, pop[pick], 1.0, cfg.p_mj, self.widths,
                            cfg.mutation_amplitude, cfg.mutation_min_amplitude,
                            dev if cfg.mutation_centre == "deviation" else None,
                            cfg.mutation_coupled, dev, self.reach)
        return np.concatenate([keep, self._immigrants(n_imm), self.repair(mutated, self.limits)])
