"""Continuation seeding (chained IK on FK): the DLS pieces against hand-worked Jacobians, the 2R
following its closed-form branches, where it stops, the six-joint PUMA reproducing a pose path
on the analytic IK's branches, and the engine's hook."""

import doctest
import math

import numpy as np
import pytest

from cgaplan.analysis.ik import ik_2r
from cgaplan.cga import CGA, make_config
from cgaplan.cga import continuation as cont
from cgaplan.cga.continuation import Continuation, follow, make_continuation
from cgaplan.model import dls
from cgaplan.model.kinematics import tool_frame
from cgaplan.model.problem import OrientationTask, Problem
from cgaplan.model.robot import planar_2r, puma560_full
from cgaplan.model.task import rotation_angle


def wrapped(a):
    """Angles folded into (-pi, pi]: whole turns are the same joint angle."""
    return np.angle(np.exp(1j * np.asarray(a)))


def arc_problem(angles_rad, radius_m=0.7, pose=False):
    """The 2R tip on a circle about the base at ``angles_rad``; with ``pose``, the tool turned
    as the elbow-up branch turns it there (so that branch holds the pose, the other does not)."""
    p = radius_m * np.column_stack([np.cos(angles_rad), np.sin(angles_rad), np.zeros_like(angles_rad)])
    task = OrientationTask()
    if pose:
        t1, t2 = ik_2r(p[:, 0], p[:, 1], 0.5, 0.5, +1)
        task = OrientationTask("pose", rotations=tool_frame(planar_2r(), np.column_stack([t1, t2]))[:, :3, :3])
    return Problem("arc", planar_2r(), p, (0, 1), np.zeros((0, 3)), [], orientation=task)


def test_worked_examples():
    assert doctest.testmod(cont).failed == 0
    assert doctest.testmod(dls).failed == 0


def test_the_jacobian_is_the_2r_closed_form(rng):
    prob = arc_problem(np.array([0.3]), pose=True)
    scale = prob.orientation_scale_m_per_rad
    q = rng.uniform(-np.pi, np.pi, (5, 2))
    r, jac = dls.residual_and_jacobian(prob, q, 0)
    s1, c1 = np.sin(q[:, 0]), np.cos(q[:, 0])
    s12, c12 = np.sin(q.sum(1)), np.cos(q.sum(1))
    by_hand = np.zeros((5, 5, 2))
    by_hand[:, 0] = np.column_stack([-0.5 * s1 - 0.5 * s12, -0.5 * s12])  # dx/dq
    by_hand[:, 1] = np.column_stack([0.5 * c1 + 0.5 * c12, 0.5 * c12])  # dy/dq
    by_hand[:, 4] = scale  # the tool turns about z by q1 + q2
    np.testing.assert_allclose(jac, by_hand, rtol=0, atol=1e-8)
    tip = np.column_stack([0.5 * c1 + 0.5 * c12, 0.5 * s1 + 0.5 * s12])
    np.testing.assert_allclose(r[:, :2], prob.desired[0, :2] - tip, rtol=0, atol=1e-15)
    # the turn from the desired rotation to the tool's, about z, costs -scale times its angle
    desired_turn = math.atan2(prob.orientation.rotations[0, 1, 0], prob.orientation.rotations[0, 0, 0])
    np.testing.assert_allclose(r[:, 4], -scale * wrapped(q.sum(1) - desired_turn), rtol=0, atol=1e-12)


@pytest.mark.parametrize("elbow", [+1, -1])
def test_the_2r_follows_its_closed_form_branch(elbow):
    angles = np.linspace(0.1, 1.4, 40)
    prob = arc_problem(angles)
    t1, t2 = ik_2r(prob.desired[:, 0], prob.desired[:, 1], 0.5, 0.5, elbow)
    start = np.array([[t1[0] + 0.2, t2[0] - 0.15]])  # near the branch, off the task
    f = follow(prob, start, prob.max_joint_step)
    assert f.knots_followed.tolist() == [40]
    np.testing.assert_allclose(wrapped(f.joint_path_rad[0] - np.stack([t1, t2])), 0.0, rtol=0, atol=1e-9)


def test_following_stops_before_a_step_too_large_and_holds():
    # on the circle only the shoulder turns, by the angle between knots: 0.01 (2k - 1) rad at knot k,
    # so with at most 0.1 rad per knot, knot 6 (0.11 rad) is the first it may not take
    angles = 0.2 + 0.01 * np.arange(12) ** 2
    prob = arc_problem(angles)
    t1, t2 = ik_2r(prob.desired[:, 0], prob.desired[:, 1], 0.5, 0.5, +1)
    f = follow(prob, np.array([[t1[0], t2[0]]]), 0.1, stride=1)
    assert f.knots_followed.tolist() == [6]
    # following every 4th knot, 4 -> 8 (0.48 rad) is more than 4 steps may be: it stops after knot 4
    assert follow(prob, np.array([[t1[0], t2[0]]]), 0.1).knots_followed.tolist() == [5]
    path = f.joint_path_rad[0]
    np.testing.assert_allclose(path[:, :6], np.stack([t1, t2])[:, :6], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(path[:, 6:], np.repeat(path[:, 5:6], 6, axis=1))


def test_the_pose_picks_the_branch_and_a_start_off_it_is_not_followed():
    prob = arc_problem(np.linspace(0.1, 1.4, 20), pose=True)
    up = ik_2r(prob.desired[:, 0], prob.desired[:, 1], 0.5, 0.5, +1)
    down = ik_2r(prob.desired[:, 0], prob.desired[:, 1], 0.5, 0.5, -1)
    # the tip alone has two solutions, the pose only the elbow-up one: a start near it follows it;
    # one on the elbow-down solution has the tip right, the tool turned off, and does not converge
    f = follow(prob, np.array([[up[0][0] - 0.3, up[1][0] + 0.3], [down[0][0], down[1][0]]]),
               prob.max_joint_step)
    assert f.knots_followed.tolist() == [20, 0]
    np.testing.assert_allclose(wrapped(f.joint_path_rad[0] - np.stack(up)), 0.0, rtol=0, atol=1e-9)
    far = arc_problem(np.array([0.1, 0.2]), radius_m=1.5)  # out of reach: knot 0 never converges
    assert follow(far, np.zeros((1, 2)), far.max_joint_step).knots_followed.tolist() == [0]


def puma_pose_line(n_knots=40):
    """The six-joint PUMA's tool held at one orientation along a 0.27 m straight line."""
    robot = puma560_full()
    ref = tool_frame(robot, np.array([0.2, 0.6, -2.2, 0.3, 0.8, -0.4]))
    s = np.linspace(0.0, 1.0, n_knots)[:, None]
    points = ref[:3, 3] + s * np.array([0.0, 0.25, -0.1])
    rotations = np.repeat(ref[None, :3, :3], n_knots, axis=0)
    return Problem("puma-pose-line", robot, points, (0, 1, 2), np.zeros((0, 3)), [],
                   orientation=OrientationTask("pose", rotations=rotations))


def test_the_puma_reproduces_the_pose_at_every_knot_on_an_analytic_branch():
    prob = puma_pose_line()
    robot, lim = prob.robot, prob.limits
    q0 = np.random.default_rng(0).uniform(lim[:, 0], lim[:, 1], (40, 6))
    f = follow(prob, q0, prob.max_joint_step)
    whole = np.flatnonzero(f.knots_followed == prob.n_knots)
    assert len(whole) >= 3
    for k in whole:
        path = f.joint_path_rad[k].T  # (N_k, 6)
        reached = tool_frame(robot, path)
        assert np.abs(reached[:, :3, 3] - prob.desired).sum(axis=1).max() <= 1e-9
        assert rotation_angle(reached[:, :3, :3], prob.orientation.rotations).max() <= 1e-8
        assert np.all((path >= lim[:, 0]) & (path <= lim[:, 1]))
        assert np.abs(np.diff(path, axis=0)).max() <= prob.max_joint_step
    # every followed path is one of the eight closed-form branches at every knot
    poses = np.repeat(np.eye(4)[None], prob.n_knots, axis=0)
    poses[:, :3, :3], poses[:, :3, 3] = prob.orientation.rotations, prob.desired
    branches = robot.analytic_ik(poses)  # (N_k, 8, 6)
    gap = np.abs(wrapped(branches[None] - f.joint_path_rad[whole].transpose(0, 2, 1)[:, :, None])).max(axis=-1)
    assert np.nanmax(np.nanmin(gap, axis=2)) < 1e-7
    on = np.nanargmin(gap, axis=2)
    assert np.all(on == on[:, :1])  # one branch along the whole path


def seeded(c, pop, blocks):
    out = pop.copy()
    c.seed(out, blocks)
    return out


def test_seeding_replaces_the_share_that_reaches_the_task():
    prob = arc_problem(np.linspace(0.1, 1.4, 10))
    block = np.zeros((4, 2, 10))
    block[:, 0, :] = 0.4
    block[:, 1, :] = 1.2
    out = seeded(Continuation(prob, 0.5), block, [(0, 4)])
    t1, t2 = ik_2r(prob.desired[:, 0], prob.desired[:, 1], 0.5, 0.5, +1)
    np.testing.assert_allclose(out[:2], np.broadcast_to(np.stack([t1, t2]), (2, 2, 10)), rtol=0, atol=1e-5)
    np.testing.assert_array_equal(out[2:], block[2:])
    # two blocks of two: the first of each
    np.testing.assert_array_equal(seeded(Continuation(prob, 0.5), block, [(0, 2), (2, 4)])[[0, 2]], out[[0, 1]])
    np.testing.assert_array_equal(seeded(Continuation(prob, 0.1), block, [(0, 4)]), block)  # round(0.4) = 0 seeded
    far = arc_problem(np.linspace(0.1, 1.4, 10), radius_m=1.5)
    np.testing.assert_array_equal(seeded(Continuation(far, 1.0), block, [(0, 4)]), block)  # nothing reached: kept


def test_the_share_is_configured_and_seeds_the_engine(seed_problems):
    assert make_config("default").islands.continuation_share > 0
    assert make_config("paper").islands.continuation_share == 0
    prob = seed_problems["2r-path2"]
    assert make_continuation(prob, 0.0) is None
    for niches in (1, 4):
        cfg = make_config("default", population=40, niches=niches, continuation_share=0.5)
        state = CGA(prob, cfg, np.random.default_rng(0)).strategy.start()
        # some first individuals are on the path throughout (it is reachable along a branch)
        assert state.evaluation.max_deviation.min() <= 1e-6


def test_seeding_returns_the_rows_followed_to_the_last_knot():
    # with the pose, only the elbow-up branch is on the task (see the test above)
    prob = arc_problem(np.linspace(0.1, 1.4, 10), pose=True)
    up = np.stack(ik_2r(prob.desired[:, 0], prob.desired[:, 1], 0.5, 0.5, +1))
    down = np.stack(ik_2r(prob.desired[:, 0], prob.desired[:, 1], 0.5, 0.5, -1))
    pop = np.zeros((4, 2, 10))
    pop[0, :, 0], pop[1, :, 0], pop[2, :, 0] = up[:, 0] + 0.1, down[:, 0], up[:, 0] - 0.2
    pop[3, :, 0] = up[:, 0]
    rows = Continuation(prob, 0.75).seed(pop, [(0, 4)])
    assert rows.tolist() == [0, 2]  # row 1 does not converge, row 3 is not in the share
    for k in rows:
        np.testing.assert_allclose(wrapped(pop[k] - up), 0.0, rtol=0, atol=1e-5)


def test_fresh_islands_keep_every_branch_their_seeds_followed_not_only_the_leaders():
    # one island, every individual seeded: its leader is one branch, the census keeps the others
    from cgaplan.cga.archive import Archive, comparison_knots
    from cgaplan.cga.islands import Islands
    from cgaplan.cga.offspring import make_breeder
    from cgaplan.cga.state import Island
    from cgaplan.objective.objective import Objective

    prob = arc_problem(np.linspace(0.1, 1.4, 20))
    cfg = make_config("default", population=40, continuation_share=1.0)
    strategy = Islands(make_breeder(prob, cfg), np.random.default_rng(3), Objective(prob, 0.5, "numpy"), 40,
                       (Island(0, 40, 0),), Archive(0.3, comparison_knots(prob.n_knots)), 40, prob.tolerance,
                       True, Continuation(prob, 1.0))
    state = strategy.start()
    elbow = lambda path: int(np.sign(wrapped(path[1]).mean()))  # noqa: E731  q2's sign: the 2R's two branches
    followed = {elbow(p) for p, ev in zip(state.population, state.evaluation.max_deviation) if ev <= 1e-6}
    assert followed == {-1, 1}  # the seeds fell into both
    assert {elbow(s.joint_path) for s in state.archive.solutions} == followed
    assert len(state.archive.solutions) == 2 and state.archive.last_new == 0
