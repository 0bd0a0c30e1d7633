"""Tracking the tool's orientation: the task on the Problem, E(i) worked by hand, the criteria,
the engine's stopping rule, the polish, and the six-joint PUMA 560 against roboticstoolbox."""

import dataclasses
import math
import pickle

import numpy as np
import pytest

from cgaplan.cga.state import values, within_tolerance
from cgaplan.model.kinematics import tool_frame
from cgaplan.model.problem import OrientationTask, Problem
from cgaplan.model.robot import PUMA560_BRANCHES, Robot, planar_2r, puma560_full
from cgaplan.model.task import angle_between_axes, rotation_angle, rpy_to_matrix
from cgaplan.objective.criteria import Criteria, acceptable
from cgaplan.objective.kernel import FastEvaluator
from cgaplan.objective.objective import Objective
from cgaplan.objective.reference import evaluate
from cgaplan.planner.polish import polish_path


def rot_z(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def two_r_problem(kind: str, tolerance_deg: float = 0.5) -> Problem:
    """The 2R arm asked to hold the tip at (0.5, 0.5) pointing along +y at both knots.

    At q = (0, 90 deg) the tool frame is Rz(90 deg): its x axis along +y.  For an axis
    task the tool's z axis is turned onto its x axis (tool pitch 90 deg), so the tracked
    axis lies in the plane and turns with the arm.
    """
    desired = np.array([[0.5, 0.5, 0.0]] * 2)
    if kind == "pose":
        robot = planar_2r()
        task = OrientationTask("pose", rotations=np.stack([rot_z(np.pi / 2)] * 2),
                               tolerance_rad=math.radians(tolerance_deg))
    else:
        robot = Robot("2r-tool", planar_2r().rows, tool_rpy_rad=(0.0, np.pi / 2, 0.0))
        task = OrientationTask("axis", axes=np.array([[0.0, 1.0, 0.0]] * 2),
                               tolerance_rad=math.radians(tolerance_deg))
    return Problem("hand", robot, desired, (0, 1), np.zeros((0, 3)), [], orientation=task)


@pytest.mark.parametrize("kind", ["pose", "axis"])
def test_hand_worked_knot_deviation(kind):
    # knot 1 on the pose; knot 2 has the elbow 0.1 rad further: the tip moves and the tool turns by 0.1 rad
    prob = two_r_problem(kind)
    q = np.array([[[0.0, 0.0], [np.pi / 2, np.pi / 2 + 0.1]]])
    tip2 = np.array([0.5 + 0.5 * np.cos(np.pi / 2 + 0.1), 0.5 * np.sin(np.pi / 2 + 0.1)])
    position = np.abs(tip2 - [0.5, 0.5]).sum()
    scale = 0.001 / math.radians(0.5)  # 1 mm per 0.5 deg: 0.11459 m per rad
    e2 = position + scale * 0.1
    for ev in (evaluate(prob, q), FastEvaluator(prob)(q)):
        np.testing.assert_allclose(ev.orientation_error[0], [0.0, 0.1], atol=1e-15)
        np.testing.assert_allclose(ev.point_deviation[0], [0.0, e2], atol=1e-15)
        assert ev.max_orientation_error[0] == pytest.approx(0.1, abs=1e-15)
        assert ev.max_deviation[0] == pytest.approx(position, abs=1e-15)  # the position part alone
        assert ev.total_deviation[0] == pytest.approx(e2, abs=1e-15)
        assert ev.fitness[0] == pytest.approx(1 / (1 + e2), abs=1e-15)
        assert ev.orientation_tolerance_rad == math.radians(0.5)


def test_position_tasks_carry_no_orientation(seed_problems):
    prob = seed_problems["2r-path2"]
    assert prob.task_kind == "position" and not prob.orientation.tracked
    q = np.zeros((3, prob.n_joints, prob.n_knots))
    for ev in (evaluate(prob, q), FastEvaluator(prob)(q)):
        assert ev.orientation_tolerance_rad is None
        assert not ev.orientation_error.any() and not ev.max_orientation_error.any()
        np.testing.assert_array_equal(ev.max_deviation, ev.point_deviation.max(axis=1))
    ev = evaluate(prob, q)
    ev.jumps = np.zeros(3, dtype=int)
    assert "max_orientation_error" not in values(ev, 0)  # the engine's records stay as they were


def test_the_task_is_checked():
    with pytest.raises(ValueError, match="rotations and no axes"):
        OrientationTask("pose")
    with pytest.raises(ValueError, match="neither"):
        OrientationTask(axes=np.zeros((1, 3)) + 1.0)
    with pytest.raises(ValueError, match="unknown kind"):
        OrientationTask("spin")
    with pytest.raises(ValueError, match="rotation"):
        OrientationTask("pose", rotations=np.diag([1.0, 1.0, -1.0])[None])
    with pytest.raises(ValueError, match="directions"):
        OrientationTask("axis", axes=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="orientation_tolerance"):
        OrientationTask("axis", axes=np.ones((2, 3)), tolerance_rad=0.0)
    with pytest.raises(ValueError, match="2 given for 3"):
        Problem("p", planar_2r(), np.zeros((3, 3)), (0, 1), np.zeros((0, 3)), [],
                orientation=OrientationTask("axis", axes=np.ones((2, 3))))


def test_acceptable_judges_position_and_angle_apart():
    tol, tol_o = 0.001, math.radians(0.5)
    # 0.8 mm and 0.4 deg: each within its own tolerance, though the combined E(i) is 1.6 mm
    assert acceptable(0.0008, 0, 0, tol, max_orientation_error_rad=math.radians(0.4), orientation_tolerance_rad=tol_o)
    assert not acceptable(0.0008, 0, 0, tol, max_orientation_error_rad=math.radians(0.6),
                          orientation_tolerance_rad=tol_o)
    assert not acceptable(0.0011, 0, 0, tol, max_orientation_error_rad=0.0, orientation_tolerance_rad=tol_o)
    # no orientation tolerance: the angle is not tracked and does not count
    assert acceptable(0.0008, 0, 0, tol, max_orientation_error_rad=3.0)


def test_criteria_with_orientation():
    base = dict(fitness=0.9, total_deviation_m=0.01, max_deviation_m=0.0008, penalty=0.0, dmin_all_m=0.1,
                dmin_all_knot=0, dmin_all_center_m=0.2, dmin_all_center_knot=0, collisions=0, jumps=0,
                max_joint_step_rad=0.01, within_limits=True, tolerance_m=0.001, dmin_swept_m=0.05,
                max_deviation_between_knots_m=0.0)
    ok = Criteria(**base, max_orientation_error_deg=0.4, orientation_tolerance_deg=0.5)
    off = ok.replace(max_orientation_error_deg=0.6)
    assert ok.valid and ok.within_tolerance
    assert not off.valid and not off.within_tolerance and not off.within_orientation_tolerance
    free = Criteria(**base)  # a position task: nothing tracked, nothing judged
    assert free.valid and free.max_orientation_error_deg == 0.0 and free.orientation_tolerance_deg is None
    for c in (ok, off, free):
        assert Criteria.from_json(c.to_json()) == c
    assert off.to_json()["max_orientation_error_deg"] == 0.6 and off.to_json()["valid"] is False


def test_objective_criteria_report_the_angle():
    prob = two_r_problem("pose")
    q = np.array([[0.0, 0.0], [np.pi / 2, np.pi / 2 + 0.004]])  # 0.004 rad = 0.229 deg
    c = Objective(prob, backend="numpy").criteria(q)
    assert c.max_orientation_error_deg == pytest.approx(math.degrees(0.004), abs=1e-12)
    assert c.orientation_tolerance_deg == pytest.approx(0.5)
    assert c.within_orientation_tolerance
    loose = Objective(dataclasses.replace(prob, orientation=dataclasses.replace(prob.orientation,
                                                                                 tolerance_rad=0.003)),
                      backend="numpy").criteria(q)
    assert not loose.within_orientation_tolerance and not loose.valid


def test_the_orientation_between_knots_is_judged_when_asked():
    prob = two_r_problem("pose")
    # the planar tool turns linearly with the joints, so its largest error between the knots is the
    # larger knot's: 0.001 rad at the second (where the tip is 0.5 mm off, within tolerance)
    q = np.array([[0.0, 0.0], [np.pi / 2, np.pi / 2 + 0.001]])
    c = Objective(prob, backend="numpy").criteria(q)
    # a certified bound, within its resolution (1e-5 rad) of the truth
    assert -1e-9 <= c.max_orientation_error_between_knots_deg - math.degrees(0.001) <= math.degrees(1e-5)
    assert c.between_knots_orientation_tolerance_deg is None and c.valid
    strict = Objective(dataclasses.replace(prob, between_knots_orientation_tolerance=0.0008),
                       backend="numpy").criteria(q)
    assert strict.between_knots_orientation_tolerance_deg == pytest.approx(math.degrees(0.0008))
    assert strict.within_orientation_tolerance and not strict.valid
    assert Criteria.from_json(strict.to_json()) == strict


def test_the_stopping_rule_sees_the_angle():
    # the engine's tolerance rule reads the leader's values.  Both elbows put the 2R tip on
    # (0.5, 0.5); elbow down, q = (90, -90) deg, leaves the tool a quarter turn off
    prob = two_r_problem("pose", tolerance_deg=100.0)
    q = np.array([[[0.0, 0.0], [np.pi / 2, np.pi / 2]], [[np.pi / 2, np.pi / 2], [-np.pi / 2, -np.pi / 2]]])
    ev = Objective(prob)(q)
    up, down = values(ev, 0), values(ev, 1)
    assert down["max_deviation"] < 1e-15 and down["max_orientation_error"] == pytest.approx(np.pi / 2)
    assert within_tolerance(up, prob.tolerance)
    assert within_tolerance(down, prob.tolerance)  # a quarter turn is within 100 deg
    strict = dataclasses.replace(prob, orientation=dataclasses.replace(prob.orientation,
                                                                       tolerance_rad=math.radians(60.0)))
    assert not within_tolerance(values(Objective(strict)(q), 1), prob.tolerance)
    assert within_tolerance(values(Objective(strict)(q), 0), prob.tolerance)


# --- the six-joint PUMA 560 -------------------------------------------------------------------
@pytest.fixture
def rtb():
    """roboticstoolbox: the oracle of the PUMA's FK and the source of its analytic IK (a test-only dependency)."""
    return pytest.importorskip("roboticstoolbox")


def test_puma560_full_is_roboticstoolbox_puma(rng, rtb):
    ours = puma560_full()
    theirs = rtb.models.DH.Puma560()
    np.testing.assert_array_equal(ours.limits, np.asarray(theirs.qlim).T)
    q = rng.uniform(ours.limits[:, 0], ours.limits[:, 1], (40, 6))
    np.testing.assert_allclose(tool_frame(ours, q), np.array([theirs.fkine(x).A for x in q]), rtol=0, atol=1e-12)
    # the tracked point is the wrist centre, frame 6's origin
    np.testing.assert_allclose(tool_frame(ours, q)[:, :3, 3], tool_frame(ours, q * [1, 1, 1, 0, 0, 0])[:, :3, 3],
                               atol=1e-15)


def test_the_analytic_ik_is_a_capability_not_part_of_the_robot():
    a, b = puma560_full(), puma560_full()
    assert a.analytic_ik is not b.analytic_ik and a == b and hash(a) == hash(b)
    assert planar_2r().analytic_ik is None
    assert pickle.loads(pickle.dumps(a)).analytic_ik is not None  # batch runs send robots to workers


@pytest.mark.parametrize("tool", [((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), ((0.02, -0.01, 0.15), (0.3, -0.2, 1.0))])
def test_every_branch_reaches_the_pose(rng, rtb, tool):
    robot = puma560_full(tool=tool[0], tool_rpy_rad=tool[1])
    lim = robot.limits
    q = rng.uniform(lim[:, 0], lim[:, 1], (25, 6))
    q[:, 4] = rng.choice([-1, 1], 25) * rng.uniform(0.2, 1.5, 25)  # away from the wrist singularity q5 = 0
    poses = tool_frame(robot, q)
    branches = robot.analytic_ik(poses)
    assert branches.shape == (25, len(PUMA560_BRANCHES), 6) and not np.isnan(branches).any()
    np.testing.assert_allclose(tool_frame(robot, branches), np.broadcast_to(poses[:, None], (25, 8, 4, 4)),
                               rtol=0, atol=1e-9)
    # the joint vector the pose came from is one of the branches, up to whole turns
    turns = np.angle(np.exp(1j * (branches - q[:, None])))
    assert np.abs(turns).max(axis=-1).min(axis=-1).max() < 1e-9
    # and the branches are eight different joint vectors
    assert np.all(np.abs(turns[:, :, None] - turns[:, None]).max(axis=-1)[:, ~np.eye(8, dtype=bool)] > 1e-3)


def reachable_pose_path(robot, n_knots=30):
    """Poses along a straight joint motion well inside the limits, away from singularities."""
    qa = np.array([0.2, 0.6, -2.2, 0.3, 0.8, -0.4])
    qb = np.array([0.7, 0.9, -2.6, -0.2, 1.2, 0.5])
    q = qa + np.linspace(0.0, 1.0, n_knots)[:, None] * (qb - qa)
    return q, tool_frame(robot, q)


@pytest.mark.parametrize("kernel", ["numpy", "numba"])
@pytest.mark.parametrize("kind", ["pose", "axis"])
def test_polish_reaches_the_pose_path_from_the_analytic_ik(rtb, kind, kernel):
    robot = puma560_full()
    q_path, poses = reachable_pose_path(robot)
    # the branch the CGA would have found: the IK's branch through the path's first knot
    branches = robot.analytic_ik(poses)
    b = int(np.argmin(np.abs(branches[0] - q_path[0]).max(axis=-1)))
    start = branches[:, b] + np.random.default_rng(3).uniform(-1e-3, 1e-3, q_path.shape)
    rotations = poses[:, :3, :3]
    task = (OrientationTask("pose", rotations=rotations) if kind == "pose"
            else OrientationTask("axis", axes=rotations[:, :, 2]))
    prob = Problem("pose-path", robot, poses[:, :3, 3], (0, 1, 2), np.zeros((0, 3)), [], orientation=task)
    before = evaluate(prob, start.T[None])
    assert before.max_orientation_error[0] > 1e-4 and before.max_deviation[0] > 1e-4
    out = polish_path(prob, start, kernel=kernel)
    reached = tool_frame(robot, out.joint_path_rad)
    assert np.abs(reached[:, :3, 3] - poses[:, :3, 3]).sum(axis=1).max() <= 1e-9
    angle = (rotation_angle(rotations, reached[:, :3, :3]) if kind == "pose"
             else angle_between_axes(reached[:, :3, 2], rotations[:, :, 2]))
    assert angle.max() <= 1e-6
    assert out.max_change_rad < 5e-3  # it stayed on its branch
