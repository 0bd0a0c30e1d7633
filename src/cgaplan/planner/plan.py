"""Plan a path: run the CGA, gather the distinct solutions, polish, pick the safest.

The safest solution (digest item 9) is the one with the largest D_minAll among
those within tolerance, collision-free, within the joint limits and without
jumps; eq. 15's fitness alone cannot tell two branches apart once both clear
the safety distance.  On a redundant task, a path may give up a little of that
clearance for less joint travel (:func:`choose`, in the order that
:class:`~cgaplan.cga.config.RedundancyConfig` documents).
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Callable

import numpy as np

from cgaplan.cga import CGA, PlannerConfig
from cgaplan.cga.config import RedundancyConfig
from cgaplan.cga.engine import History as EngineHistory
from cgaplan.cga.operators import distinct
from cgaplan.cga.state import within_tolerance
from cgaplan.cga.warmup import CompileNotice, compiles_projection, warm_up
from cgaplan.objective.objective import Objective
from cgaplan.planner.polish import polish_path
from cgaplan.planner.redundancy import SELECTABLE, clearance_slack, joint_travel, redundancy_front, roughness
from cgaplan.planner.timing import keeps_limits, limit_use_rule
from cgaplan.model.problem import Problem
from cgaplan.records import History, PlanResult, PolishVerdict, RunSummary, Solution, pareto_front


def assess(problem: Problem, joint_path_rad: np.ndarray, found_generation: int = 0,
           jump_penalty: float = 0.0) -> Solution:
    """All criteria of one joint path ``(N_k, M)``, from the run's objective on the numpy reference."""
    q = np.asarray(joint_path_rad, dtype=float)
    c = Objective(problem, jump_penalty, backend="numpy").criteria(np.ascontiguousarray(q.T))  # (M, N_k) curves
    return Solution(q, c, found_generation)


def try_polish(problem: Problem, sol: Solution, config: PlannerConfig) -> Solution:
    """Polish one solution; keep the result only if it stays on its branch and as safe."""
    t0 = time.perf_counter()
    out = polish_path(problem, sol.joint_path_rad,
                      kernel="numba" if config.kernel == "numba" and compiles_projection(problem, config) else "numpy")
    # a path every knot of which meets the polish's target already (a continuation seed's) is
    # returned as it came: its criteria are the ones it has
    unchanged = out.iterations == 0 and np.array_equal(out.joint_path_rad, sol.joint_path_rad)
    new = sol if unchanged else assess(problem, out.joint_path_rad, sol.found_generation,
                                       config.objective.jump_penalty)
    before, after = sol.criteria, new.criteria
    reason = None
    if out.max_change_rad > config.polish.max_change_rad:
        reason = "would leave its branch"
    elif after.collisions > before.collisions:
        reason = "would touch an obstacle"
    elif after.dmin_all_m < before.dmin_all_m - config.polish.max_clearance_loss_m:
        reason = f"would lose more than {config.polish.max_clearance_loss_m * 1e3:g} mm of clearance"
    elif not after.within_limits:
        reason = "would leave the joint limits"
    elif after.max_deviation_m > before.max_deviation_m or (
            after.max_deviation_m == before.max_deviation_m and after.total_deviation_m >= before.total_deviation_m):
        # equal worst knots count as no loss: with a start pose, knot 0 is held and may be the worst
        reason = "no improvement"
    verdict = PolishVerdict(
        accepted=reason is None, reason=reason, iterations=out.iterations, max_change_rad=out.max_change_rad,
        max_deviation_before_m=before.max_deviation_m, max_deviation_after_m=after.max_deviation_m,
        dmin_all_before_m=before.dmin_all_m, dmin_all_after_m=after.dmin_all_m,
        wall_time_s=time.perf_counter() - t0)
    return replace(new if reason is None else sol, polish=verdict, cga=before)


def spare_joint_solutions(problem: Problem, sols: list[Solution], config: PlannerConfig,
                          rng: np.random.Generator) -> list[Solution]:
    """The redundancy stage's front, seeded by the solutions near the path; valid ones only.

    The safest and the smoothest as the stage gives them; of the rest of its front, only the paths
    below the selection's slack floor (of the best valid D_minAll, :func:`choose`'s, all by this
    assessment) that no valid solution dominates (:func:`~cgaplan.records.pareto_front`): so that
    :func:`choose` picks what it would without them."""
    seeds = [s.joint_path_rad for s in sols if s.criteria.within_limits
             and s.criteria.max_deviation_m <= config.polish.eligible_factor * problem.tolerance]
    if not seeds:
        return []
    rc = config.redundancy
    front = redundancy_front(problem, np.stack(seeds), rng, rc)
    out = [replace(assess(problem, f.joint_path_rad, 0, config.objective.jump_penalty), label=f.label)
           for f in front]
    ends = [s for s in out if s.label in SELECTABLE and s.criteria.valid]  # what the selection weighs
    rest = [s for s in out if s.label not in SELECTABLE and s.criteria.valid]
    valid = [s for s in sols if s.criteria.valid] + ends
    if not rest or not valid:  # without a valid solution besides them, the front has no safe end: none
        return ends
    top = max(s.criteria.dmin_all_m for s in valid)
    floor = top - clearance_slack(top, rc.clearance_slack_m, rc.clearance_slack_fraction)
    rest = [s for s in rest if s.criteria.dmin_all_m < floor]
    pool = valid + rest
    on = set(pareto_front([s.criteria.dmin_all_m for s in pool], [s.joint_travel_rad for s in pool]))
    return ends + [s for k, s in enumerate(rest, start=len(valid)) if k in on]


def choose(valid: list[Solution], redundancy: RedundancyConfig | None = None,
           within_motion_limits: Callable[[np.ndarray], bool] | None = None) -> Solution:
    """The safest valid solution; on a redundant task (``redundancy`` given), the order of
    :class:`~cgaplan.cga.config.RedundancyConfig`: within the slack (:func:`clearance_slack`) of
    the best D_minAll, those keeping the joint velocity and acceleration limits first where the
    timing is known (``within_motion_limits``, from :func:`cgaplan.planner.timing.limit_use_rule`), the least joint travel,
    then the smoothest (:func:`roughness`).

    Exact ties keep the first in ``valid``'s order."""
    best = max(valid, key=lambda s: s.criteria.dmin_all_m)
    if redundancy is None:
        return best
    top = best.criteria.dmin_all_m
    floor = top - clearance_slack(top, redundancy.clearance_slack_m, redundancy.clearance_slack_fraction)
    near = [s for s in valid if s.criteria.dmin_all_m >= floor]
    if within_motion_limits is not None:
        # where none keeps them, the rest of the order still picks one (the trajectory reports the breach)
        near = [s for s in near if within_motion_limits(s.joint_path_rad)] or near
    return min(near, key=lambda s: (joint_travel(s.joint_path_rad), roughness(s.joint_path_rad)))


def history_record(h: EngineHistory, n_joints: int) -> History:
    """The engine's trace of the best individual per generation, as a record."""
    return History(best_fitness=np.asarray(h.best_fitness, dtype=float),
                   best_max_deviation_m=np.asarray(h.best_max_deviation, dtype=float),
                   best_dmin_all_m=np.asarray(h.best_dmin_all, dtype=float), niches=np.asarray(h.n_niches),
                   knots=h.knots,
                   knot_angles_rad=np.reshape(np.asarray(h.knot_angles, dtype=float), (-1, len(h.knots), n_joints)))


def solve(problem: Problem, config: PlannerConfig, seed: int = 0, *,
          progress: Callable[[int, dict], None] | None = None,
          evaluator=None, on_compile: CompileNotice | None = None) -> PlanResult:
    """Plan one scenario: the whole pipeline behind ``cgaplan solve``.

    ``on_compile(None)`` is called if the kernels must be compiled (a cold numba cache),
    ``on_compile(seconds)`` once they are."""
    # before the timer: wall_time_s is the planning, compile_time_s the kernels' preparation
    warm = warm_up(problem, config, on_compile)
    t0 = time.perf_counter()
    polish = config.polish.enabled
    rng = np.random.default_rng(seed)
    run = CGA(problem, config, rng, evaluate=evaluator, progress=progress).run()
    # solutions before the rest, each by fitness: an island leader off the path but fitter (clearer)
    # must not shadow, as its near duplicate, a solution on the same branch
    needs_clearance = config.termination.stop_needs_clearance
    cands = sorted(run.candidates, key=lambda c: (not within_tolerance(c.values, problem.tolerance, needs_clearance),
                                                  -c.values["fitness"]))
    keep = distinct([c.joint_path for c in cands], config.islands.niche_radius)
    # the engine's (M, N_k) curves become (N_k, M) joint paths here, once
    sols = [assess(problem, cands[k].joint_path.T, cands[k].found_generation, config.objective.jump_penalty)
            for k in keep]
    near_path = config.polish.eligible_factor * problem.tolerance
    if polish:
        sols = [try_polish(problem, s, config)
                if s.criteria.max_deviation_m <= near_path and s.criteria.within_limits else s for s in sols]
    spare = config.redundancy.applies_to(problem)
    if spare:
        sols = sols + spare_joint_solutions(problem, sols, config, rng)
    # islands abandoned far from the path are search history, not solution branches
    near = [s for s in sols if s.criteria.max_deviation_m <= near_path]
    discarded = len(sols) - len(near)
    sols = near or [max(sols, key=lambda s: s.criteria.fitness)]
    valid = [s for s in sols if s.criteria.valid]
    if valid:
        if spare:
            use = limit_use_rule(problem)
            chosen = choose(valid, config.redundancy, None if use is None else lambda q: keeps_limits(use(q)))
        else:
            chosen = choose(valid)
    else:
        chosen = max(sols, key=lambda s: s.criteria.fitness)
    # most useful first: valid ones by clearance, then the rest by fitness
    sols.sort(key=lambda s: (not s.criteria.valid,
                             -s.criteria.dmin_all_m if s.criteria.valid else -s.criteria.fitness))
    return PlanResult(
        scenario=problem.name, seed=seed, config=config,
        solutions=tuple(replace(s, selected=s is chosen) for s in sols),
        run=RunSummary(termination=run.termination, generations=run.generations,
                       wall_time_s=time.perf_counter() - t0, cga_wall_time_s=run.wall_time_s,
                       candidates_discarded=discarded, compile_time_s=warm.seconds,
                       kernels_compiled=warm.compiled),
        history=history_record(run.history, problem.n_joints), n_knots=problem.n_knots,
        n_joints=problem.n_joints, tolerance_m=problem.tolerance, safety_distance_m=problem.safety_distance,
        knot_times_s=problem.times(),
    )
