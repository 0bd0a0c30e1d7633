"""A pose task with analytic ground truth: the six-joint PUMA 560 (its closed-form IK gives the
8 branches exactly) holding the tool's orientation along a line, among obstacles.  The planner
(FK only) must find every feasible branch and select the safest."""

import numpy as np
import pytest

from cgaplan.analysis.ik import fit_limits
from cgaplan.cga.config import make_config
from cgaplan.model.kinematics import tool_frame
from cgaplan.model.problem import OrientationTask, Problem
from cgaplan.model.robot import PUMA560_BRANCHES, puma560_full
from cgaplan.objective.objective import Objective
from cgaplan.planner.plan import solve

pytest.importorskip("roboticstoolbox")  # the closed-form IK oracle


def pose_line(centres, radii, n_knots=30) -> Problem:
    robot = puma560_full(link_radius=0.03)
    ref = tool_frame(robot, np.array([0.2, 0.6, -2.2, 0.3, 0.8, -0.4]))
    points = ref[:3, 3] + np.linspace(0.0, 1.0, n_knots)[:, None] * np.array([0.0, 0.25, -0.1])
    rotations = np.repeat(ref[None, :3, :3], n_knots, axis=0)
    return Problem("puma6-pose-line", robot, points, (0, 1, 2), np.asarray(centres, dtype=float), radii,
                   orientation=OrientationTask("pose", rotations=rotations))


def feasible_branches(problem: Problem) -> dict[str, np.ndarray]:
    """Each closed-form branch that stays continuous (steps within max_joint_step) inside the limits."""
    poses = np.repeat(np.eye(4)[None], problem.n_knots, axis=0)
    poses[:, :3, :3], poses[:, :3, 3] = problem.orientation.rotations, problem.desired
    raw = problem.robot.analytic_ik(poses)  # (N_k, 8, 6)
    out = {}
    for b, label in enumerate(PUMA560_BRANCHES):
        q = raw[:, b, :]
        if not np.all(np.isfinite(q)):
            continue
        fitted = [fit_limits(q[:, h], *problem.limits[h]) for h in range(problem.n_joints)]
        if any(f is None for f in fitted):
            continue
        path = np.stack(fitted)  # (M, N_k)
        if np.abs(np.diff(path, axis=1)).max() <= problem.max_joint_step:
            out[label] = path
    return out


def branch_of(path_mk: np.ndarray, branches: dict[str, np.ndarray]) -> str | None:
    gaps = {k: np.abs(path_mk - v).max() for k, v in branches.items()}
    best = min(gaps, key=gaps.get) if gaps else None
    return best if best is not None and gaps[best] < 1e-3 else None


def test_pose_task_lands_on_closed_form_branches_and_finds_them_all_across_seeds():
    # a sphere over the arm's working space: the branches differ in how close their elbows pass
    problem = pose_line([[0.1, 0.45, 0.75]], [0.08])
    truth = feasible_branches(problem)
    assert len(truth) >= 2, "the constructed case must have several feasible branches"
    objective = Objective(problem, backend="numpy")
    clearance = {k: objective.criteria(v).dmin_all_m for k, v in truth.items()}
    found: set[str | None] = set()
    for seed in range(4):
        plan = solve(problem, make_config("default"), seed=seed)
        assert plan.success
        c = plan.selected.criteria
        assert c.max_deviation_m <= problem.tolerance and c.max_orientation_error_deg <= 0.5
        branch = branch_of(np.asarray(plan.selected.joint_path_rad).T, truth)
        assert branch is not None  # FK only, yet exactly on one of the closed-form branches
        assert abs(c.dmin_all_m - clearance[branch]) < 1e-3
        # among what it found, it selected the safest
        valid = [s for s in plan.solutions if s.criteria.valid]
        assert c.dmin_all_m == max(s.criteria.dmin_all_m for s in valid)
        found |= {branch_of(np.asarray(s.joint_path_rad).T, truth) for s in valid}
    # one seed may stop before it has seen every branch (see issue notes); four together see them all
    assert set(truth) <= found, (sorted(truth), found)
