"""Six- and seven-joint arms on position-only tasks: cgaplan's selected path against many chained-IK paths.

    python benchmarks/redundant_arms.py --seeds 3
    python benchmarks/redundant_arms.py --seeds 1 --cases panda-seam,ur5-arc   # a few cases

The arms are roboticstoolbox's D-H models (:func:`cgaplan.model.dh_models.robot_from_rtb`;
``benchmarks/redundancy.py --check-fk`` compares the FK with rtb's ``fkine``), links as
capsules of one radius.  Each case is a path shape (a straight seam, a horizontal arc about
the base, a seam with a sine wave in height) scaled by the arm's reach, and 1-3 spheres
placed by fixed rules near the arm, never moved to suit a case:

* ``under``: below the path's middle point, ``PATH_GAP_M`` clear of the tool's capsule (a fixture under the seam);
* ``elbow``, ``elbow-other``: beside the elbow (the chain point nearest the middle of the chain) of a
  reference path at its middle knot, ``GAP_M`` off its links, on either side of the plane of base,
  elbow and tool; the reference is the least-travel chained-IK path without obstacles (the pose an
  arm would take without them is where one stands);
* ``upper-arm``: beside the middle of the reference's link into the elbow at its quarter knot, the same way.

A sphere near the path bounds D_minAll by the tool point's own distance to it, which no joint
can change (reported as "tool cap"); the spheres near the arm's body are what its posture decides.

Baseline, "many chained-IK paths": ``--starts`` random knot-0 configurations in the limits,
each followed along the path by chained damped least squares on FK
(:func:`cgaplan.cga.continuation.follow`), kept when the one definition of a solution
(:mod:`cgaplan.objective.criteria`, via :func:`cgaplan.planner.plan.assess`) calls it valid.
Its best D_minAll, and the least joint travel among the kept paths within ``CHAIN_SLACK_M`` of it.

Reported per case and seed (issue 10's targets): D_minAll of cgaplan's selected path less the
chained-IK best (mm; target >= -2), joint travel / (2 x least chained travel + 0.5 rad)
(target <= 1), the largest joint step / ``max_joint_step`` (target <= 1), solve wall time
(target: median <= 3 s; and the CPU time of all its threads, which other work on the cores does not inflate).
Prints a Markdown table and PASS/FAIL per target.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from dataclasses import dataclass

import numpy as np

from cgaplan.cga import make_config
from cgaplan.cga.continuation import follow
from cgaplan.model.dh_models import robot_from_rtb
from cgaplan.model.kinematics import chain_points
from cgaplan.model.problem import Problem
from cgaplan.model.robot import Robot
from cgaplan.planner.plan import assess, solve
from cgaplan.planner.redundancy import joint_travel

N_KNOTS = 30
LINK_RADIUS_M = 0.04
SPHERE_RADIUS_M = 0.06
GAP_M = 0.03  # between the elbow sphere and the reference path's links (capsules)
PATH_GAP_M = 0.15  # the under sphere to the tool's capsule: above what the posture decides, mostly
CHAIN_SLACK_M = 0.002  # the target's "reaches that clearance": within 2 mm of the best chained-IK path
TRAVEL_FACTOR, TRAVEL_ALLOWANCE_RAD = 2.0, 0.5  # the target: travel <= 2 x least + 0.5 rad
MAX_JOINT_STEP_RAD = 0.2  # per knot, on 30 knots: 6 rad over the path; chained IK steps 0.02-0.1

# arm name -> (roboticstoolbox D-H model, tool point in the last frame; None: the model's own)
ARMS = {
    "panda": ("Panda", None),
    "lwr4": ("LWR4", None),
    "ur5": ("UR5", None),
    "ur10-torch": ("UR10", (0.08, 0.0, 0.15)),
    "puma-torch": ("Puma560", (0.05, 0.0, 0.2)),
}
# case -> (arm, path shape, obstacle rules)
CASES = {
    "panda-seam": ("panda", "seam", ("under", "elbow")),
    "panda-arc": ("panda", "arc", ("elbow", "elbow-other")),
    "lwr4-sine": ("lwr4", "sine", ("under", "elbow", "upper-arm")),
    "ur5-arc": ("ur5", "arc", ("elbow", "upper-arm")),
    "ur10-torch-seam": ("ur10-torch", "seam", ("elbow", "elbow-other")),
    "puma-torch-sine": ("puma-torch", "sine", ("under", "upper-arm")),
}


def arm(name: str) -> Robot:
    import roboticstoolbox as rtb

    model_name, tool = ARMS[name]
    return robot_from_rtb(getattr(rtb.models.DH, model_name)(), LINK_RADIUS_M, tool)


def reach_m(robot: Robot) -> float:
    """The sum of the arm's row lengths and its tool: a bound on how far the tool gets from the first joint."""
    rows = sum(float(np.hypot(r.a, r.d)) for r in robot.rows)
    return rows + float(np.linalg.norm(robot.tool))


def path_of(shape: str, robot: Robot, n_knots: int = N_KNOTS) -> np.ndarray:
    """The path shapes, in the arm's reach ``R``, in front of it (+x) at the height of its first row."""
    r, h = reach_m(robot), float(robot.rows[0].d)
    t = np.linspace(0.0, 1.0, n_knots)
    if shape == "seam":  # a straight seam across the front
        return np.column_stack([0.45 * r + 0 * t, 0.3 * r * (2 * t - 1), h + 0.1 * r + 0 * t])
    if shape == "arc":  # a horizontal arc about the first joint's axis
        a = 0.8 * (2 * t - 1)
        return np.column_stack([0.5 * r * np.cos(a), 0.5 * r * np.sin(a), h + 0.05 * r + 0 * t])
    if shape == "sine":  # a seam across the front, waving in height
        z = h + 0.15 * r + 0.05 * r * np.sin(4 * np.pi * t)
        return np.column_stack([0.4 * r + 0 * t, 0.3 * r * (2 * t - 1), z])
    raise ValueError(shape)


def reference_path(problem: Problem, rng: np.random.Generator, n_starts: int = 64) -> np.ndarray | None:
    """A chained-IK path without obstacles (the least-travel one of many followed): (N_k, M), or None."""
    free = Problem(name=problem.name, robot=problem.robot, desired=problem.desired, task=problem.task,
                   obstacle_centres=np.zeros((0, 3)), obstacle_radii=np.zeros(0),
                   max_joint_step=problem.max_joint_step)
    lo, hi = free.limits[:, 0], free.limits[:, 1]
    f = follow(free, rng.uniform(lo, hi, (n_starts, free.n_joints)), free.max_joint_step)
    whole = np.flatnonzero(f.knots_followed == free.n_knots)
    if not whole.size:
        return None
    paths = np.swapaxes(f.joint_path_rad[whole], 1, 2)
    return paths[int(np.argmin([joint_travel(p) for p in paths]))]


def spheres_for(problem: Problem, rules: tuple[str, ...], rng: np.random.Generator) -> np.ndarray:
    """Sphere centres ``(O, 3)`` by the module docstring's rules."""
    path = problem.desired
    body = SPHERE_RADIUS_M + LINK_RADIUS_M + GAP_M  # centre to a link's axis
    ref = reference_path(problem, rng)
    if ref is None:
        raise RuntimeError(f"{problem.name}: no chained-IK path to place the spheres by")

    def beside(knot: int, point_of, side: float) -> np.ndarray:
        pts = chain_points(problem.robot, ref[knot])
        across = np.cross(pts[len(pts) // 2] - pts[0], pts[-1] - pts[0])
        return point_of(pts) + side * body * across / max(float(np.linalg.norm(across)), 1e-12)

    out = []
    for rule in rules:
        if rule == "under":
            out.append(path[len(path) // 2] - [0.0, 0.0, SPHERE_RADIUS_M + LINK_RADIUS_M + PATH_GAP_M])
        elif rule in ("elbow", "elbow-other"):
            out.append(beside(len(path) // 2, lambda p: p[len(p) // 2], 1.0 if rule == "elbow" else -1.0))
        elif rule == "upper-arm":
            out.append(beside(len(path) // 4, lambda p: 0.5 * (p[len(p) // 2 - 1] + p[len(p) // 2]), 1.0))
        else:
            raise ValueError(rule)
    return np.array(out)


def tool_cap_m(problem: Problem) -> float:
    """The clearance no posture can beat: the tool point's capsule end to the spheres, over the path."""
    d = np.linalg.norm(problem.desired[:, None] - problem.obstacle_centres[None], axis=-1)
    return float((d - problem.obstacle_radii[None] - LINK_RADIUS_M).min())


def case(name: str) -> Problem:
    arm_name, shape, rules = CASES[name]
    robot = arm(arm_name)
    bare = Problem(name=name, robot=robot, desired=path_of(shape, robot), task=(0, 1, 2),
                   obstacle_centres=np.zeros((0, 3)), obstacle_radii=np.zeros(0), max_joint_step=MAX_JOINT_STEP_RAD)
    centres = spheres_for(bare, rules, np.random.default_rng(0))
    return Problem(name=name, robot=robot, desired=bare.desired, task=bare.task, obstacle_centres=centres,
                   obstacle_radii=np.full(len(centres), SPHERE_RADIUS_M), max_joint_step=MAX_JOINT_STEP_RAD)


@dataclass(frozen=True)
class ChainedIK:
    """The baseline of many chained-IK paths (module docstring)."""

    starts: int
    valid: int
    best_dmin_all_m: float  # -inf: none valid
    least_travel_rad: float  # among the valid within CHAIN_SLACK_M of the best
    max_step_rad: float  # of that least-travel path


def chained_ik(problem: Problem, starts: int, rng: np.random.Generator) -> ChainedIK:
    lo, hi = problem.limits[:, 0], problem.limits[:, 1]
    f = follow(problem, rng.uniform(lo, hi, (starts, problem.n_joints)), problem.max_joint_step)
    whole = np.flatnonzero(f.knots_followed == problem.n_knots)
    sols = [assess(problem, f.joint_path_rad[i].T) for i in whole]
    valid = [s for s in sols if s.criteria.valid]
    if not valid:
        return ChainedIK(starts, 0, -np.inf, np.nan, np.nan)
    best = max(s.criteria.dmin_all_m for s in valid)
    near = [s.joint_path_rad for s in valid if s.criteria.dmin_all_m >= best - CHAIN_SLACK_M]
    light = min(near, key=joint_travel)
    return ChainedIK(starts, len(valid), best, joint_travel(light), float(np.abs(np.diff(light, axis=0)).max()))


@dataclass(frozen=True)
class Run:
    valid: bool
    dmin_gap_mm: float  # selected D_minAll - chained-IK best
    travel_ratio: float  # travel / (2 x least + 0.5)
    step_ratio: float  # largest step / max_joint_step
    travel_rad: float
    safest_gap_mm: float  # the safest valid solution's D_minAll - chained-IK best
    wall_s: float
    cpu_s: float  # this process's CPU time: what the solve costs whatever else shares the cores


def run_case(problem: Problem, base: ChainedIK, seed: int, max_generations: int) -> Run:
    config = make_config("default", max_generations=max_generations)
    t0, c0 = time.perf_counter(), time.process_time()
    res = solve(problem, config, seed=seed)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    q = res.selected.joint_path_rad
    travel = joint_travel(q)
    safest = max((s.criteria.dmin_all_m for s in res.solutions if s.criteria.valid), default=-np.inf)
    return Run(valid=res.success, dmin_gap_mm=(res.selected.criteria.dmin_all_m - base.best_dmin_all_m) * 1e3,
               travel_ratio=travel / (TRAVEL_FACTOR * base.least_travel_rad + TRAVEL_ALLOWANCE_RAD),
               step_ratio=float(np.abs(np.diff(q, axis=0)).max()) / problem.max_joint_step,
               travel_rad=travel, safest_gap_mm=(safest - base.best_dmin_all_m) * 1e3, wall_s=wall, cpu_s=cpu)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--starts", type=int, default=200, help="chained-IK starts of the baseline")
    ap.add_argument("--max-generations", type=int, default=300)
    ap.add_argument("--cases", default=",".join(CASES), help="comma-separated case names")
    args = ap.parse_args()
    names = [n for n in args.cases.split(",") if n]
    print(f"preset default, max_generations {args.max_generations}, seeds 0-{args.seeds - 1}, "
          f"{args.starts} chained-IK starts, max_joint_step {MAX_JOINT_STEP_RAD} rad; "
          f"{platform.processor() or platform.machine()}, {time.strftime('%Y-%m-%d')}\n")
    print("| case | joints | tool cap (mm) | chained IK valid / starts | chained best D_minAll (mm) | "
          "least chained travel (rad) | valid | D_minAll - chained best (mm) per seed | safest - chained best (mm) | "
          "travel (rad) | travel / (2 x least + 0.5) | max step / max_joint_step | solve s | solve CPU s |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    runs: list[Run] = []
    for name in names:
        prob = case(name)
        base = chained_ik(prob, args.starts, np.random.default_rng(1))
        if not base.valid:
            print(f"| {name} | {prob.n_joints} | {tool_cap_m(prob) * 1e3:.1f} | 0/{base.starts} | - | - | "
                  "(no valid chained-IK path: skipped) |")
            continue
        rs = [run_case(prob, base, seed, args.max_generations) for seed in range(args.seeds)]
        # at the tool cap, no posture does better: the case tests the travel, not the search for clearance
        capped = " (cap)" if base.best_dmin_all_m >= tool_cap_m(prob) - 1e-4 else ""
        runs += rs

        def per(f, fmt):
            return " / ".join(format(f(r), fmt) for r in rs)
        print(f"| {name} | {prob.n_joints} | {tool_cap_m(prob) * 1e3:.1f} | {base.valid}/{base.starts} | "
              f"{base.best_dmin_all_m * 1e3:.1f}{capped} | {base.least_travel_rad:.2f} | "
              f"{sum(r.valid for r in rs)}/{len(rs)} | {per(lambda r: r.dmin_gap_mm, '+.1f')} | "
              f"{per(lambda r: r.safest_gap_mm, '+.1f')} | {per(lambda r: r.travel_rad, '.2f')} | "
              f"{per(lambda r: r.travel_ratio, '.2f')} | {per(lambda r: r.step_ratio, '.2f')} | "
              f"{per(lambda r: r.wall_s, '.1f')} | {per(lambda r: r.cpu_s, '.1f')} |", flush=True)
    if not runs:
        return
    targets = {
        "every run valid": all(r.valid for r in runs),
        # to a nanometre: a path on the slack's floor is exactly 2 mm below a best of 100 mm
        "D_minAll >= chained-IK best - 2 mm": all(r.dmin_gap_mm >= -2.0 - 1e-6 for r in runs),
        "travel <= 2 x least chained travel + 0.5 rad": all(r.travel_ratio <= 1.0 for r in runs),
        "no step above max_joint_step": all(r.step_ratio <= 1.0 for r in runs),
        "median solve <= 3 s": statistics.median(r.wall_s for r in runs) <= 3.0,
    }
    print(f"\nmedian solve {statistics.median(r.wall_s for r in runs):.2f} s wall, "
          f"{statistics.median(r.cpu_s for r in runs):.2f} s CPU over {len(runs)} runs")
    for label, ok in targets.items():
        print(f"{'PASS' if ok else 'FAIL'}  {label}")


if __name__ == "__main__":
    main()
