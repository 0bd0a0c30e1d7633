"""Pose tasks with analytic ground truth: the six-joint PUMA 560 (its closed-form IK gives the
8 branches exactly) holding the tool's orientation along lines and arcs, among obstacles.  The
planner (FK only) must find, in every seed alone, every branch that is a valid solution (the
branch census is complete), and select the safest; with a start pose, the one branch it allows."""

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cgaplan.analysis.ik import fit_limits
from cgaplan.analysis.labels import pose_difference
from cgaplan.cga.config import make_config
from cgaplan.model.kinematics import chain_points, tool_frame
from cgaplan.model.problem import OrientationTask, Problem
from cgaplan.model.robot import PUMA560_BRANCHES, puma560_full
from cgaplan.objective.objective import Objective
from cgaplan.planner.plan import solve

pytest.importorskip("roboticstoolbox")  # the closed-form IK oracle

ROBOT = puma560_full(link_radius=0.03)
SAME_BRANCH_RAD = 0.1  # branches lie > 1 rad apart; a solution may sit off its own inside the tolerance tube


def pose_problem(points, rotations, centres=(), radii=(), start=None) -> Problem:
    return Problem("puma6-pose", ROBOT, np.asarray(points, dtype=float), (0, 1, 2),
                   np.asarray(centres, dtype=float).reshape(-1, 3), list(radii),
                   orientation=OrientationTask("pose", rotations=np.asarray(rotations, dtype=float)),
                   start=None if start is None else tuple(float(a) for a in start))


def pose_line(centres, radii, n_knots=30) -> Problem:
    ref = tool_frame(ROBOT, np.array([0.2, 0.6, -2.2, 0.3, 0.8, -0.4]))
    points = ref[:3, 3] + np.linspace(0.0, 1.0, n_knots)[:, None] * np.array([0.0, 0.25, -0.1])
    return pose_problem(points, np.repeat(ref[None, :3, :3], n_knots, axis=0), centres, radii)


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


def valid_branches(problem: Problem) -> dict[str, tuple[np.ndarray, float]]:
    """The feasible branches that are solutions (no collision, the motion between knots included),
    each with its D_minAll."""
    objective = Objective(problem, backend="numpy")
    out = {}
    for label, path in feasible_branches(problem).items():
        c = objective.criteria(path)
        if c.valid:
            out[label] = (path, c.dmin_all_m)
    return out


def branch_of(joint_path_rad, truth) -> str | None:
    """The closed-form branch a joint path (N_k, M) lies on at every knot, if one: whole turns of a
    joint are the same branch (the same poses of every link)."""
    gaps = {k: np.abs(pose_difference(np.asarray(joint_path_rad).T, v[0])).max() for k, v in truth.items()}
    best = min(gaps, key=gaps.get) if gaps else None
    return best if best is not None and gaps[best] < SAME_BRANCH_RAD else None


def random_case(seed: int, min_branches: int, n_knots: int = 30) -> tuple[Problem, dict]:
    """A pose task built from ``seed`` alone, never looked at before it is solved: the tool frame at
    a joint vector drawn in the limits, moved along a line (0.15-0.3 m) or an arc (radius 0.1-0.2 m,
    0.6-1.5 rad) while turning by up to 0.4 rad about a drawn axis, with 1-3 spheres (radius 4-8 cm)
    drawn about the links of random branches; the first draw with ``min_branches`` valid branches."""
    rng = np.random.default_rng(seed)
    lim = ROBOT.limits
    while True:
        ref = tool_frame(ROBOT, rng.uniform(lim[:, 0], lim[:, 1]))
        s = np.linspace(0.0, 1.0, n_knots)[:, None]
        if rng.integers(2) == 0:
            d = rng.normal(size=3)
            points = ref[:3, 3] + s * d * rng.uniform(0.15, 0.3) / np.linalg.norm(d)
        else:
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            u = np.cross(axis, rng.normal(size=3))
            u /= np.linalg.norm(u)
            radius, angle = rng.uniform(0.1, 0.2), rng.uniform(0.6, 1.5)
            points = ref[:3, 3] - radius * u + radius * Rotation.from_rotvec(s * angle * axis).apply(u)
        turn = rng.normal(size=3) * rng.uniform(0.0, 0.4)
        rotations = ref[:3, :3] @ Rotation.from_rotvec(s * turn).as_matrix()
        branches = feasible_branches(pose_problem(points, rotations))
        if len(branches) < min_branches:
            continue
        centres, radii = [], []
        for _ in range(rng.integers(1, 4)):
            path = list(branches.values())[rng.integers(len(branches))]
            links = chain_points(ROBOT, path[:, rng.integers(n_knots)])
            centres.append(links[rng.integers(1, len(links))] + rng.normal(size=3) * 0.08)
            radii.append(float(rng.uniform(0.04, 0.08)))
        problem = pose_problem(points, rotations, centres, radii)
        truth = valid_branches(problem)
        if len(truth) >= min_branches:
            return problem, truth


def check_census(problem: Problem, truth: dict, seed: int):
    """One seed's plan: a success on a closed-form branch, every valid branch found, the safest selected."""
    plan = solve(problem, make_config("default"), seed=seed)
    assert plan.success
    c = plan.selected.criteria
    assert c.max_deviation_m <= problem.tolerance and c.max_orientation_error_deg <= 0.5
    valid = [s for s in plan.solutions if s.criteria.valid]
    found = {branch_of(s.joint_path_rad, truth) for s in valid}
    assert None not in found  # FK only, yet every solution is on one of the closed-form branches
    assert found == set(truth), (seed, sorted(truth), found)  # the census is complete
    # the safest: on a branch whose closed-form clearance is the largest (wrist flips tie, the
    # tool being at the wrist centre), and as clear as it (the tolerance tube may add a little)
    safest = max(d for _, d in truth.values())
    assert truth[branch_of(plan.selected.joint_path_rad, truth)][1] >= safest - 1e-3
    assert c.dmin_all_m >= safest - 1e-3
    assert c.dmin_all_m == max(s.criteria.dmin_all_m for s in valid)  # among what it found
    return plan


@pytest.mark.parametrize("seed", range(4))
def test_each_seed_finds_every_branch_of_the_line_and_selects_the_safest(seed):
    # a sphere over the arm's working space: the branches differ in how close their elbows pass
    problem = pose_line([[0.1, 0.45, 0.75]], [0.08])
    truth = valid_branches(problem)
    assert len(truth) >= 2, "the constructed case must have several feasible branches"
    plan = check_census(problem, truth, seed)
    branch = branch_of(plan.selected.joint_path_rad, truth)
    assert abs(plan.selected.criteria.dmin_all_m - truth[branch][1]) < 1e-3  # far above the safety distance


@pytest.mark.parametrize("case", [(101, 3), (102, 3), (103, 4)])
def test_each_seed_finds_every_branch_of_drawn_lines_and_arcs(case):
    problem, truth = random_case(*case)
    assert len(problem.obstacle_radii) >= 1
    for seed in range(2):
        check_census(problem, truth, seed)


def test_a_start_pose_allows_one_branch_and_the_plan_keeps_to_it():
    problem, truth = random_case(104, 3)
    # start on the least clear branch: the safest is then not allowed
    label = min(truth, key=lambda k: truth[k][1])
    started = dataclasses.replace(problem, start=tuple(truth[label][0][:, 0]))
    plan = solve(started, make_config("default"), seed=0)
    assert plan.success
    assert plan.selected.criteria.start_error_rad <= 1e-9
    valid = [s for s in plan.solutions if s.criteria.valid]
    assert {branch_of(s.joint_path_rad, truth) for s in valid} == {label}


def axis_task(problem: Problem) -> Problem:
    """The same points and obstacles, the tool's z axis as the pose task turns it, its spin free."""
    axes = problem.orientation.rotations[:, :, 2]
    return dataclasses.replace(problem, name="puma6-axis", orientation=OrientationTask("axis", axes=axes))


def branches_along(joint_path_rad: np.ndarray) -> set[str | None]:
    """At each knot, the closed-form branch of the path's own tool pose that its joints are on."""
    q = np.asarray(joint_path_rad)
    raw = ROBOT.analytic_ik(tool_frame(ROBOT, q))  # (N_k, 8, 6)
    gap = np.abs(pose_difference(raw, q[:, None])).max(axis=-1)
    return {PUMA560_BRANCHES[b] if gap[k, b] < 1e-6 else None for k, b in enumerate(np.nanargmin(gap, axis=1))}


@pytest.mark.parametrize("case, seed", [("line", 0), ((103, 4), 1)])
def test_on_an_axis_task_each_seed_finds_every_branch_valid_at_some_spin(case, seed):
    pose = pose_line([[0.1, 0.45, 0.75]], [0.08]) if case == "line" else random_case(*case)[0]
    problem = axis_task(pose)
    # the truth, a lower bound: the branches valid with the spin held at one of 24 angles
    truth: set[str] = set()
    for spin in np.linspace(-np.pi, np.pi, 24, endpoint=False):
        turned = pose.orientation.rotations @ Rotation.from_rotvec([0.0, 0.0, spin]).as_matrix()
        truth |= set(valid_branches(dataclasses.replace(pose, orientation=OrientationTask("pose", rotations=turned))))
    assert len(truth) >= 2
    plan = solve(problem, make_config("default"), seed=seed)
    assert plan.success
    along = [branches_along(s.joint_path_rad) for s in plan.solutions if s.criteria.valid]
    assert all(len(b) == 1 and None not in b for b in along)  # each on one closed-form branch throughout
    assert truth <= set().union(*along), (sorted(truth), along)
