"""Spare joints spent on clearance: planar-3R cases against the exhaustive oracle, 6-7 joint arms against chained IK.

    python benchmarks/redundancy.py --seeds 3                  # planar 3R (oracle: cgaplan.analysis.selfmotion)
                                                               # and PUMA axis tasks (cgaplan.analysis.axis_spin)
    python benchmarks/redundancy.py --check-fk                 # Panda (7) and UR5 (6) from rtb's D-H rows

Planar 3R: links 0.4, 0.35, 0.25 m (radius 0.02), tracking x-y among spheres, layouts
built from a few shapes (arcs, lines; 2-4 spheres), not tuned to any.  Reported per
seed: D_minAll / oracle optimum, joint travel (rad) of the selected path, and of the
least-travel path the oracle's grid finds at that clearance, solve wall time.

PUMA axis: the six-joint PUMA 560 (``puma560_full``, link radius 0.03 m) with a
bent-neck torch (tool 8 cm off the flange axis, 16 cm along it, rolled 0.4 rad),
on `task: axis` lines and an arc whose spin is free; spheres and a box beside the
circle the wrist sweeps as the spin turns (:func:`cgaplan.analysis.axis_spin.axis_task_case`).
Oracle: the spin on a grid x the eight closed-form branches, max-min DP; also the
best fixed-spin path (one spin, one branch, whole path).
Prints Markdown tables.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np

from cgaplan.analysis.axis_spin import axis_optimum, axis_task_case
from cgaplan.analysis.selfmotion import planar_3r_optimum
from cgaplan.apps.bench import PLANAR_3R_LINE
from cgaplan.cga import make_config
from cgaplan.model.dh_models import robot_from_rtb
from cgaplan.model.problem import Problem
from cgaplan.model.robot import planar_3r, puma560_full
from cgaplan.planner.plan import solve
from cgaplan.planner.redundancy import joint_travel


def arc(centre, radius_m, start_rad, end_rad, n_knots=30):
    a = np.linspace(start_rad, end_rad, n_knots)
    return np.column_stack([centre[0] + radius_m * np.cos(a), centre[1] + radius_m * np.sin(a), 0 * a])


def line(p0, p1, n_knots=30):
    t = np.linspace(0.0, 1.0, n_knots)[:, None]
    return np.column_stack([(1 - t) * np.asarray(p0) + t * np.asarray(p1), np.zeros(n_knots)])


def cases() -> dict[str, Problem]:
    """The planar-3R layouts: a path and 2-4 spheres placed around it."""
    spec = {
        "arc-3-spheres": (arc((0.0, 0.0), 0.6, -0.3, 1.2), [(0.25, 0.2, 0.04), (0.15, 0.45, 0.04), (0.45, -0.3, 0.04)]),
        "arc-2-spheres": (arc((0.1, 0.1), 0.45, 0.0, 1.5), [(0.3, 0.25, 0.04), (0.0, 0.45, 0.05)]),
        "line-2-spheres": (line(*PLANAR_3R_LINE[0]), PLANAR_3R_LINE[1]),  # bench (g)'s planar 3R too
        "line-4-spheres": (line((0.75, 0.0), (0.0, 0.75)), [(0.2, -0.05, 0.04), (-0.05, 0.2, 0.04),
                                                            (0.6, 0.45, 0.04), (0.45, 0.6, 0.04)]),
    }
    out = {}
    for name, (path, spheres) in spec.items():
        s = np.asarray(spheres, dtype=float)
        out[name] = Problem(name=name, robot=planar_3r(link_radius=0.02), desired=path, task=(0, 1),
                            obstacle_centres=np.column_stack([s[:, :2], np.zeros(len(s))]),
                            obstacle_radii=s[:, 2])
    return out


BENT_TORCH = dict(tool=(0.0, 0.08, 0.16), tool_rpy_rad=(0.4, 0.0, 0.0))


def axis_cases(n_knots: int = 20) -> dict[str, Problem]:
    """The PUMA axis layouts: (kind, path fraction, side angle deg about the axis, distance from it m, size m)."""
    puma = puma560_full(link_radius=0.03, **BENT_TORCH)
    q1, q2, q3 = [0.2, 0.6, -2.2, 0.3, 0.8, -0.4], [-0.5, 0.4, -2.6, -0.6, 1.1, 0.5], [0.9, 0.8, -2.0, 0.9, 0.6, 0.2]
    spec = {
        "line-1-sphere": (q1, [0.0, 0.25, -0.1], 0.0, [("sphere", 0.5, 0, 0.17, 0.05)]),
        "line-2-spheres": (q2, [0.2, 0.1, 0.0], 0.0, [("sphere", 0.0, 60, 0.16, 0.05), ("sphere", 1.0, 240, 0.16, 0.05)]),
        "line-2-boxes": (q1, [0.0, 0.25, -0.1], 0.0, [("box", 0.0, 90, 0.2, 0.08), ("box", 1.0, 270, 0.2, 0.08)]),
        "arc-sphere-box": (q3, [-0.1, 0.2, -0.1], 60.0, [("sphere", 0.2, 300, 0.18, 0.05), ("box", 0.8, 120, 0.3, 0.1)]),
        "arc-sphere-near-box": (q3, [-0.1, 0.2, -0.1], 60.0, [("sphere", 0.2, 300, 0.18, 0.05), ("box", 0.8, 120, 0.2, 0.08)]),
        "arc-2-spheres": (q3, [-0.1, 0.2, -0.1], 60.0, [("sphere", 0.0, 0, 0.17, 0.05), ("sphere", 1.0, 180, 0.17, 0.05)]),
    }
    return {name: axis_task_case(name, puma, q, move, n_knots, obstacles, bow)
            for name, (q, move, bow, obstacles) in spec.items()}


def fk_agreement_rows(n_configs: int = 50) -> list[str]:
    """Largest tool-point difference (m) between cgaplan's FK and rtb's fkine on random configurations."""
    import roboticstoolbox as rtb
    from cgaplan.model.kinematics import end_effector

    out = []
    for model in (rtb.models.DH.Panda(), rtb.models.DH.UR5()):
        robot = robot_from_rtb(model)
        q = np.random.default_rng(0).uniform(-np.pi, np.pi, (n_configs, model.n))
        theirs = np.array([model.fkine(qq).t for qq in q])
        out.append(f"| {model.name} | {model.n} | {np.abs(end_effector(robot, q) - theirs).max():.1e} |")
    return out


def planar_rows(seeds: int, max_generations: int, walls: list[float] | None = None) -> list[str]:
    """One Markdown row per case: ratio to the oracle, travel, time, over the seeds (each solve's
    wall time also appended to ``walls``)."""
    config = make_config("default", max_generations=max_generations)
    rows = []
    for name, prob in cases().items():
        oracle = planar_3r_optimum(prob)
        ratio, safest, travel, wall, valid = [], [], [], [], 0
        for seed in range(seeds):
            t0 = time.perf_counter()
            res = solve(prob, config, seed=seed)
            wall.append(time.perf_counter() - t0)
            sel = res.selected
            valid += res.success
            ratio.append(sel.criteria.dmin_all_m / oracle.dmin_all_m if res.success else float("nan"))
            safest.append(max((s.criteria.dmin_all_m for s in res.solutions if s.criteria.valid),
                              default=float("nan")) / oracle.dmin_all_m)
            travel.append(joint_travel(sel.joint_path_rad))
        rows.append(f"| {name} | {oracle.dmin_all_m * 1e3:.1f} ± {oracle.resolution_m * 1e3:.1f} | {valid}/{seeds} | "
                    f"{' / '.join(f'{r:.1%}' for r in safest)} | {' / '.join(f'{r:.1%}' for r in ratio)} | {' / '.join(f'{t:.2f}' for t in travel)} | "
                    f"{joint_travel(oracle.joint_path_rad):.2f} | {statistics.median(wall):.2f} / {max(wall):.2f} |")
        if walls is not None:
            walls.extend(wall)
    return rows


def axis_rows(seeds: int, max_generations: int, n_spin: int, walls: list[float] | None = None) -> list[str]:
    """One Markdown row per PUMA axis case: the oracle, the fixed-spin optimum, the planner per seed
    (each solve's wall time also appended to ``walls``)."""
    config = make_config("default", max_generations=max_generations)
    rows = []
    for name, prob in axis_cases().items():
        oracle = axis_optimum(prob, n_spin)
        safest, selected, travel, wall, valid = [], [], [], [], 0
        for seed in range(seeds):
            t0 = time.perf_counter()
            res = solve(prob, config, seed=seed)
            wall.append(time.perf_counter() - t0)
            valid += res.success
            selected.append(res.selected.criteria.dmin_all_m / oracle.best_m if res.success else float("nan"))
            safest.append(max((s.criteria.dmin_all_m for s in res.solutions if s.criteria.valid),
                              default=float("nan")) / oracle.best_m)
            travel.append(joint_travel(res.selected.joint_path_rad))
        rows.append(f"| {name} | {oracle.best_m * 1e3:.1f} (DP {oracle.dmin_all_m * 1e3:.1f} ± {oracle.resolution_m * 1e3:.1f}) | "
                    f"{oracle.fixed_dmin_all_m * 1e3:.1f} ± {oracle.fixed_resolution_m * 1e3:.1f} | {valid}/{seeds} | "
                    f"{' / '.join(f'{r:.1%}' for r in safest)} | {' / '.join(f'{r:.1%}' for r in selected)} | "
                    f"{' / '.join(f'{t:.2f}' for t in travel)} | {joint_travel(oracle.joint_path_rad):.2f} | "
                    f"{statistics.median(wall):.2f} / {max(wall):.2f} |")
        if walls is not None:
            walls.extend(wall)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--max-generations", type=int, default=300)
    ap.add_argument("--check-fk", action="store_true", help="only compare FK with rtb on Panda and UR5")
    ap.add_argument("--n-spin", type=int, default=180, help="the axis oracle's spin grid")
    ap.add_argument("--only", choices=["planar", "axis"], help="one section only")
    args = ap.parse_args()
    if args.check_fk:
        print("| arm | joints | max FK difference to rtb fkine (m) |\n|---|---|---|")
        print("\n".join(fk_agreement_rows()))
        return
    print(f"preset default, max_generations {args.max_generations}, seeds 0-{args.seeds - 1}; "
          f"{platform.processor() or platform.machine()}, {time.strftime('%Y-%m-%d')}\n")
    if args.only != "axis":
        print("| case | oracle D_minAll (mm) ± grid | valid | safest D_minAll / oracle per seed | selected D_minAll / oracle per seed | joint travel per seed (rad) | "
              "oracle path travel (rad) | solve s median / worst |\n|---|---|---|---|---|---|---|---|")
        walls: list[float] = []
        for r in planar_rows(args.seeds, args.max_generations, walls):
            print(r, flush=True)
        print(f"\nmedian solve {statistics.median(walls):.2f} s wall over {len(walls)} runs")
    if args.only != "planar":
        print(f"\nPUMA 560 axis tasks (bent torch, spin free), oracle spin grid {args.n_spin}:\n")
        print("| case | oracle best D_minAll (mm) | fixed-spin optimum (mm) ± | valid | safest D_minAll / oracle per seed | "
              "selected D_minAll / oracle per seed | joint travel per seed (rad) | oracle path travel (rad) | "
              "solve s median / worst |\n|---|---|---|---|---|---|---|---|---|")
        walls = []
        for r in axis_rows(args.seeds, args.max_generations, args.n_spin, walls):
            print(r, flush=True)
        print(f"\nmedian solve {statistics.median(walls):.2f} s wall over {len(walls)} runs")


if __name__ == "__main__":
    main()
