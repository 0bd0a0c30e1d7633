"""The six-joint PUMA 560 holding a constant tool orientation along a straight line (a pose task).

    python benchmarks/puma_pose.py --seeds 3
    python benchmarks/puma_pose.py --seeds 3 --cga '{"continuation_share": 0}'

For each seed: whether the selected solution is valid (max deviation <= 1 mm, orientation
error <= 0.5 deg, no collision, within limits, no jumps), its errors, the wall time, and
which of the eight closed-form branches (``robot.analytic_ik``) the valid solutions follow.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from cgaplan.cga.config import make_config
from cgaplan.model.kinematics import tool_frame
from cgaplan.model.problem import OrientationTask, Problem
from cgaplan.model.robot import PUMA560_BRANCHES, puma560_full
from cgaplan.planner.plan import solve


def pose_line(n_knots: int = 100) -> Problem:
    """The tool frame at a comfortable joint vector, moved 0.27 m along a straight line, turning not."""
    robot = puma560_full()
    ref = tool_frame(robot, np.array([0.2, 0.6, -2.2, 0.3, 0.8, -0.4]))
    points = ref[:3, 3] + np.linspace(0.0, 1.0, n_knots)[:, None] * np.array([0.0, 0.25, -0.1])
    rotations = np.repeat(ref[None, :3, :3], n_knots, axis=0)
    return Problem("puma6-pose-line", robot, points, (0, 1, 2), np.zeros((0, 3)), [],
                   orientation=OrientationTask("pose", rotations=rotations))


def branch_of(problem: Problem, joint_path_rad: np.ndarray) -> str | None:
    """The closed-form branch a path (N_k, 6) is on at every knot (to 1e-3 rad), if one."""
    poses = np.repeat(np.eye(4)[None], problem.n_knots, axis=0)
    poses[:, :3, :3], poses[:, :3, 3] = problem.orientation.rotations, problem.desired
    branches = problem.robot.analytic_ik(poses)  # (N_k, 8, 6)
    gap = np.abs(np.angle(np.exp(1j * (branches - joint_path_rad[:, None])))).max(axis=-1).max(axis=0)
    return PUMA560_BRANCHES[int(np.nanargmin(gap))] if np.nanmin(gap) < 1e-3 else None


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--cga", default="{}", help="CGA overrides as JSON")
    args = ap.parse_args()
    prob = pose_line()
    cfg = make_config("default", **json.loads(args.cga))
    print(f"default preset, continuation_share {cfg.islands.continuation_share}")
    for seed in range(args.seeds):
        r = solve(prob, cfg, seed=seed)
        sel = next(s for s in r.solutions if s.selected)
        c = sel.criteria
        found = sorted({b for s in r.solutions if s.criteria.valid
                        for b in [branch_of(prob, np.asarray(s.joint_path_rad))] if b})
        print(f"seed {seed}: valid {c.valid}, max dev {c.max_deviation_m * 1e3:.3g} mm, "
              f"orientation {c.max_orientation_error_deg:.3g} deg, generations {r.run.generations}, "
              f"wall {r.run.wall_time_s:.2f} s, valid solutions {sum(s.criteria.valid for s in r.solutions)}, "
              f"branches {len(found)}/8 {found}")


if __name__ == "__main__":
    main()
