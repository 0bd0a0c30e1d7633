"""Plan a path: run the CGA, gather the distinct solutions, polish, pick the safest.

The safest solution (digest item 9) is the one with the largest D_minAll among
those within tolerance, collision-free, within the joint limits and without
jumps; eq. 15's fitness alone cannot tell two branches apart once both clear
the safety distance.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from cgaplan.cga import CGA, PlannerConfig, RunResult
from cgaplan.cga.operators import curve_distance
from cgaplan.objective.criteria import Criteria
from cgaplan.objective.objective import Objective
from cgaplan.planner.polish import polish_path
from cgaplan.model.problem import Problem


@dataclass
class Solution:
    """One distinct solution: a joint path ``(M, N_k)`` and its criteria (the paper's Tables 1–5)."""

    joint_path: np.ndarray  # (M, N_k) radians
    criteria: Criteria
    found_generation: int = 0
    selected: bool = False
    polish: dict | None = None
    cga: dict | None = None  # the CGA's own criteria, before polish

    @property
    def fitness(self) -> float:
        return self.criteria.fitness

    @property
    def total_deviation_m(self) -> float:
        return self.criteria.total_deviation_m

    @property
    def max_deviation_m(self) -> float:
        return self.criteria.max_deviation_m

    @property
    def penalty(self) -> float:
        return self.criteria.penalty

    @property
    def dmin_all_m(self) -> float:
        return self.criteria.dmin_all_m

    @property
    def dmin_all_center_m(self) -> float:
        return self.criteria.dmin_all_center_m

    @property
    def collisions(self) -> int:
        return self.criteria.collisions

    @property
    def within_limits(self) -> bool:
        return self.criteria.within_limits

    @property
    def within_tolerance(self) -> bool:
        return self.criteria.within_tolerance

    @property
    def max_joint_step_rad(self) -> float:
        return self.criteria.max_joint_step_rad

    @property
    def continuous(self) -> bool:
        return self.criteria.continuous

    @property
    def collision_free(self) -> bool:
        return self.criteria.collision_free

    @property
    def valid(self) -> bool:
        return self.criteria.valid

    @property
    def dmin_all_point(self) -> int:
        """1-based, as written out."""
        return self.criteria.dmin_all_knot + 1

    @property
    def dmin_all_center_point(self) -> int:
        return self.criteria.dmin_all_center_knot + 1

    def summary(self) -> dict:
        return self.criteria.to_json()

    def to_json(self) -> dict:
        out = {"selected": self.selected, **self.summary(), "found_generation": self.found_generation,
               "joint_limit_feasible": self.within_limits, "polish": self.polish, "cga": self.cga,
               "joint_path_rad": self.joint_path.T.tolist()}
        return out


def assess(problem: Problem, joint_path: np.ndarray, found_generation: int = 0,
           jump_penalty: float = 0.0) -> Solution:
    """All criteria of one joint path ``(M, N_k)``, from the run's objective on the numpy reference."""
    c = Objective(problem, jump_penalty, backend="numpy").criteria(joint_path)
    return Solution(np.asarray(joint_path, dtype=float).copy(), c, found_generation)


def distinct(curves: list[np.ndarray], radius: float) -> list[int]:
    """Indices of the curves kept when each must be ``radius`` away from those kept before it."""
    kept: list[int] = []
    for i, c in enumerate(curves):
        if kept and (curve_distance(c[None], np.stack([curves[k] for k in kept]))[0] < radius).any():
            continue
        kept.append(i)
    return kept


def try_polish(problem: Problem, sol: Solution, config: PlannerConfig) -> Solution:
    """Polish one solution; keep the result only if it stays on its branch and as safe."""
    t0 = time.perf_counter()
    out = polish_path(problem, sol.joint_path)
    new = assess(problem, out.joint_path, sol.found_generation, config.objective.jump_penalty)
    reason = None
    if out.max_change_rad > config.polish.max_change_rad:
        reason = "would leave its branch"
    elif new.collisions > sol.collisions:
        reason = "would touch an obstacle"
    elif new.dmin_all_m < sol.dmin_all_m - config.polish.max_clearance_loss_m:
        reason = f"would lose more than {config.polish.max_clearance_loss_m * 1e3:g} mm of clearance"
    elif not new.within_limits:
        reason = "would leave the joint limits"
    elif new.max_deviation_m >= sol.max_deviation_m:
        reason = "no improvement"
    info = {
        "ran": True,
        "accepted": reason is None,
        "reason": reason,
        "iterations": out.iterations,
        "max_change_rad": out.max_change_rad,
        "max_deviation_before_m": sol.max_deviation_m,
        "max_deviation_after_m": new.max_deviation_m,
        "dmin_all_before_m": sol.dmin_all_m,
        "dmin_all_after_m": new.dmin_all_m,
        "wall_time_s": time.perf_counter() - t0,
    }
    chosen = new if reason is None else sol
    chosen.polish = info
    chosen.cga = sol.summary()
    return chosen


@dataclass
class PlanResult:
    scenario: str
    seed: int
    preset: str
    config: PlannerConfig
    problem: Problem
    run: RunResult
    solutions: list[Solution]
    selected: Solution
    polish_enabled: bool
    wall_time_s: float
    extra: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.selected.valid

    def to_json(self, include_history: bool = True) -> dict:
        s = self.selected
        h = self.run.history
        out = {
            "scenario": self.scenario,
            "seed": self.seed,
            "preset": self.preset,
            "success": self.success,
            "termination": self.run.termination,
            "generations": self.run.generations,
            "wall_time_s": self.wall_time_s,
            "cga_wall_time_s": self.run.wall_time_s,
            **s.summary(),  # the selected solution's criteria, as in each `solutions` entry
            "polish": {"enabled": self.polish_enabled, **(s.polish or {"ran": False})},
            "cga": s.cga or s.summary(),
            "n_knots": self.problem.n_knots,
            "n_joints": self.problem.n_joints,
            "tolerance_m": self.problem.tolerance,
            "safety_distance_m": self.problem.safety_distance,
            "knot_times_s": None if self.problem.times() is None else self.problem.times().tolist(),
            "joint_path_rad": s.joint_path.T.tolist(),
            "solutions": [x.to_json() for x in self.solutions],
            "config": self.config.model_dump(),
        }
        if include_history:
            out["history"] = {
                "best_fitness": h.best_fitness,
                "best_max_deviation_m": h.best_max_deviation,
                "best_dmin_all_m": h.best_dmin_all,
                "niches": h.n_niches,
                "knots": [k + 1 for k in h.knots],
                "knot_angles_rad": [a.tolist() for a in h.knot_angles],
            }
        out.update(self.extra)
        return out


def solve(problem: Problem, config: PlannerConfig, seed: int = 0, *,
          progress: Callable[[int, dict], None] | None = None,
          evaluator=None) -> PlanResult:
    """Plan one scenario: the whole pipeline behind ``cgaplan solve``."""
    t0 = time.perf_counter()
    polish = config.polish.enabled
    rng = np.random.default_rng(seed)
    run = CGA(problem, config, rng, evaluate=evaluator, progress=progress).run()
    cands = sorted(run.candidates, key=lambda c: -c.values["fitness"])
    keep = distinct([c.joint_path for c in cands], config.islands.niche_radius)
    sols = [assess(problem, cands[k].joint_path, cands[k].found_generation, config.objective.jump_penalty) for k in keep]
    near_path = config.polish.eligible_factor * problem.tolerance
    if polish:
        sols = [try_polish(problem, s, config) if s.max_deviation_m <= near_path and s.within_limits else s
                for s in sols]
    # islands abandoned far from the path are search history, not solution branches
    near = [s for s in sols if s.max_deviation_m <= near_path]
    discarded = len(sols) - len(near)
    sols = near or [max(sols, key=lambda s: s.fitness)]
    valid = [s for s in sols if s.valid]
    if valid:
        chosen = max(valid, key=lambda s: s.dmin_all_m)
    else:
        chosen = max(sols, key=lambda s: s.fitness)
    chosen.selected = True
    # most useful first: valid ones by clearance, then the rest by fitness
    sols.sort(key=lambda s: (not s.valid, -s.dmin_all_m if s.valid else -s.fitness))
    return PlanResult(
        scenario=problem.name, seed=seed, preset=config.preset, config=config, problem=problem,
        run=run, solutions=sols, selected=chosen, polish_enabled=polish,
        wall_time_s=time.perf_counter() - t0, extra={"candidates_discarded": discarded},
    )
