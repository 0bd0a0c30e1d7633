"""Chained IK compiled (:func:`cgaplan.model.dls_kernel.follow_rows`) against its numpy reference,
:func:`cgaplan.cga.continuation.follow` with ``kernel="numpy"`` (and its Levenberg–Marquardt loop,
:func:`cgaplan.cga.continuation.converge`), on random D-H arms and general chains, position, axis and
pose tasks, and the PUMA."""

from __future__ import annotations

import numpy as np
import pytest

from cgaplan.cga.continuation import converge, follow
from cgaplan.model.dls import knot_residual
from cgaplan.model.kinematics import tool_frame
from cgaplan.model.problem import OrientationTask, Problem
from cgaplan.model.robot import into_limits, planar_2r, puma560_full
from cgaplan.model.task import rpy_to_matrix
from tests.test_dls_analytic import random_chain, random_dh


def reachable_problem(robot, kind: str, task: tuple[int, ...], rng: np.random.Generator, n_k: int = 6) -> Problem:
    """A task every knot of which some joint vector meets: the tool frames of random joint vectors."""
    frames = tool_frame(robot, rng.uniform(-np.pi, np.pi, (n_k, robot.n_joints)))
    orientation = OrientationTask()
    if kind == "axis":
        orientation = OrientationTask("axis", axes=frames[:, :3, 2])
    elif kind == "pose":
        orientation = OrientationTask("pose", rotations=frames[:, :3, :3])
    return Problem("p", robot, frames[:, :3, 3], task, np.zeros((0, 3)), [], orientation=orientation)


@pytest.mark.parametrize("kind", ["position", "axis", "pose"])
@pytest.mark.parametrize("build", ["standard", "modified", "chain"])
@pytest.mark.parametrize("m", [3, 6, 7])
def test_the_compiled_loop_is_the_reference(kind, build, m):
    """Knot 0 from random starts (free of the limits, then turned into them): the Levenberg–Marquardt
    loop alone, on random arms, against :func:`converge`."""
    rng = np.random.default_rng(1000 * m + 10 * len(kind) + len(build))
    robot = random_chain(rng, m) if build == "chain" else random_dh(rng, m, build)
    task = (0, 1) if m == 3 and kind == "position" else (0, 1, 2)
    prob = reachable_problem(robot, kind, task, rng, n_k=1)
    q0 = rng.uniform(-np.pi, np.pi, (80, m))
    precision = 1e-10
    for iterations in (0, 1, 3, 40):
        q_ref, ok_ref = converge(prob, q0, 0, iterations, precision, within_limits=False)
        cmp = follow(prob, q0, prob.max_joint_step, precision_m=precision, first_iterations=iterations)
        q_cmp = cmp.joint_path_rad[:, :, 0]
        ok_cmp = cmp.knots_followed == 1
        # the reference turned into the limits, as follow turns it, and kept where it fits them
        q_ref = into_limits(q_ref, prob.limits)
        ok_ref &= ((q_ref >= prob.limits[:, 0]) & (q_ref <= prob.limits[:, 1])).all(axis=-1)
        gap = np.abs(q_ref - q_cmp).max(axis=-1)
        # equal to rounding: a step's damped system is ill-conditioned where lambda is small and
        # J J^T short of rank (three joints, five or six rows), which later steps may amplify on a
        # row that never reaches the task; a single step, and every row both converge, stay close
        if iterations <= 1:
            assert gap.max() < 1e-8
        assert (ok_ref != ok_cmp).sum() <= 1
        both = ok_ref & ok_cmp
        assert (gap[both] >= 1e-8).sum() <= max(1, 0.05 * both.sum())
        if iterations == 40:
            assert ok_ref.sum() >= 2  # the test means something: rows reach the task
        # a converged row is on the task, by the reference's own residual
        r = knot_residual(prob, tool_frame(robot, q_cmp[ok_cmp]), 0)
        assert (np.abs(r).sum(axis=-1) <= precision).all()


@pytest.mark.parametrize("kind", ["position", "axis", "pose"])
@pytest.mark.parametrize("stride", [1, 3, 4])
def test_random_arms_follow_paths_as_the_reference_does(kind, stride):
    """Chained IK inside the limits along smooth random paths (FK of a straight joint curve) of arms
    with as many joints as the task has rows, from starts near the curve and anywhere (other
    branches, some of which meet a limit, a singularity or a jump): where each start stops, and
    the path up to there."""
    m = {"position": 3, "axis": 5, "pose": 6}[kind]
    rng = np.random.default_rng(20 + stride + m)
    robot = random_dh(rng, m, "standard")
    s = np.linspace(0.0, 1.0, 23)[:, None]
    curve = rng.uniform(-1, 1, (1, m)) + s * rng.uniform(-0.8, 0.8, (1, m))
    frames = tool_frame(robot, curve)
    orientation = {"position": OrientationTask(), "axis": OrientationTask("axis", axes=frames[:, :3, 2]),
                   "pose": OrientationTask("pose", rotations=frames[:, :3, :3])}[kind]
    prob = Problem("p", robot, frames[:, :3, 3], (0, 1, 2), np.zeros((0, 3)), [], orientation=orientation)
    starts = np.concatenate([curve[:1] + rng.normal(0, 0.3, (30, m)), rng.uniform(-np.pi, np.pi, (90, m))])
    seeding = 1e-6 * prob.tolerance  # as continuation seeds ask
    ref = follow(prob, starts, prob.max_joint_step, stride=stride, precision_m=seeding, next_iterations=20,
                 kernel="numpy")
    cmp = follow(prob, starts, prob.max_joint_step, stride=stride, precision_m=seeding, next_iterations=20,
                 kernel="numba")
    assert (ref.knots_followed == prob.n_knots).sum() >= 3 and (ref.knots_followed < prob.n_knots).sum() >= 3
    same = ref.knots_followed == cmp.knots_followed
    assert same.mean() >= 0.95
    # a start whose knot 0 never reached the task holds wherever its search wandered: the rest
    on = same & (ref.knots_followed > 0)
    np.testing.assert_allclose(cmp.joint_path_rad[on], ref.joint_path_rad[on], rtol=0, atol=1e-8)


def test_a_joint_on_its_limit_is_left_out_as_the_reference_leaves_it():
    # the tip along a path that q1 alone cannot follow past its upper limit: with q1 pinned there,
    # the compiled loop, like limited_step, lets q2 do the work rather than clip q1's step away
    robot = planar_2r()
    lim = robot.limits
    q_path = np.column_stack([np.full(9, lim[0, 1] - 0.02) + np.linspace(0, 0.2, 9), np.linspace(0.3, 0.8, 9)])
    prob = Problem("p", robot, tool_frame(robot, q_path)[:, :3, 3], (0, 1), np.zeros((0, 3)), [])
    starts = q_path[:1] + np.array([[0.0, 0.0], [1e-3, -1e-3]])
    ref = follow(prob, starts, prob.max_joint_step, stride=1, kernel="numpy")
    cmp = follow(prob, starts, prob.max_joint_step, stride=1, kernel="numba")
    assert ref.knots_followed.tolist() == cmp.knots_followed.tolist()
    np.testing.assert_allclose(cmp.joint_path_rad, ref.joint_path_rad, rtol=0, atol=1e-10)
    assert (cmp.joint_path_rad[:, 0] <= lim[0, 1]).all()


@pytest.mark.parametrize("pose", [False, True])
def test_chained_ik_is_the_same_with_either_loop(pose):
    robot = puma560_full()
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 1.0, 60)
    points = np.column_stack([0.45 + 0.1 * t, -0.2 + 0.4 * t, 0.3 + 0.05 * np.sin(3 * t)])
    orientation = OrientationTask("pose", rotations=rpy_to_matrix(np.column_stack([np.pi + 0 * t, 0.2 * t, t])))
    prob = Problem("line", robot, points, (0, 1, 2), np.zeros((0, 3)), [],
                   orientation=orientation if pose else OrientationTask("axis", axes=np.tile([0.0, 0.0, -1.0], (60, 1))))
    starts = rng.uniform(prob.limits[:, 0], prob.limits[:, 1], (64, 6))
    ref = follow(prob, starts, prob.max_joint_step, kernel="numpy")
    cmp = follow(prob, starts, prob.max_joint_step, kernel="numba")
    assert (ref.knots_followed == prob.n_knots).sum() >= 4  # several starts follow the whole path
    same = ref.knots_followed == cmp.knots_followed
    assert same.mean() >= 0.95
    # six joints on five task rows: the minimum-norm steps leave the spin to rounding, which the
    # secant predictor carries along sixty knots; the paths stay one, and both on the task
    np.testing.assert_allclose(cmp.joint_path_rad[same], ref.joint_path_rad[same], rtol=0, atol=1e-4)
    whole = cmp.knots_followed == prob.n_knots
    q = np.swapaxes(cmp.joint_path_rad[whole], 1, 2)
    r = knot_residual(prob, tool_frame(robot, q), np.arange(prob.n_knots))
    assert np.abs(r).sum(axis=-1).max() <= 1e-9 * prob.tolerance / 1e-3


def test_the_same_bits_on_any_thread_count():
    from cgaplan.model.threads import THREADED_FROM, set_threads
    from cgaplan.cga.continuation import projected

    robot = puma560_full()
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 1.0, 30)
    points = np.column_stack([0.45 + 0.1 * t, -0.2 + 0.4 * t, 0.3 + 0.0 * t])
    prob = Problem("line", robot, points, (0, 1, 2), np.zeros((0, 3)), [],
                   orientation=OrientationTask("axis", axes=np.tile([0.0, 0.0, -1.0], (30, 1))))
    starts = rng.uniform(prob.limits[:, 0], prob.limits[:, 1], (3 * THREADED_FROM, 6))
    knots = rng.integers(0, prob.n_knots, len(starts))
    before = set_threads(None)
    try:
        out = []
        for n in (1, 2, 3):
            set_threads(n)
            f = follow(prob, starts, prob.max_joint_step)
            # the projection onto the task too (the redundancy stage's and the polish's loop)
            q, err, tries = projected(prob, starts, knots, np.zeros(6, dtype=bool), 10, 1e-10, (1e-2, 1e-9, 1e3))
            out.append((f.joint_path_rad.tobytes(), f.knots_followed.tobytes(), q.tobytes(), err.tobytes(),
                        tries.tobytes()))
    finally:
        set_threads(before)
    assert out[0] == out[1] == out[2]


@pytest.mark.parametrize("kind", ["position", "axis", "pose"])
@pytest.mark.parametrize("m", [3, 6, 7])
def test_the_compiled_projection_is_the_reference(kind, m):
    """The redundancy stage's projection onto the task (:func:`cgaplan.planner.redundancy.project_to_task`)
    compiled (:func:`cgaplan.model.dls_kernel.project_rows`) against its numpy reference, on random
    arms (a joint frozen where one is spare), each row at its own knot, in the limits: equal to
    rounding, and the compiled E(i) is the reference's own :func:`task_error` of its result."""
    from cgaplan.planner.redundancy import project_to_task, task_error

    rng = np.random.default_rng(7000 + 10 * m + len(kind))
    robot = random_dh(rng, m, "standard")
    task = (0, 1) if m == 3 and kind == "position" else (0, 1, 2)
    prob = reachable_problem(robot, kind, task, rng, n_k=5)
    q0 = rng.uniform(prob.limits[:, 0], prob.limits[:, 1], (150, m))
    knots = rng.integers(0, prob.n_knots, len(q0))
    free = np.ones(m, dtype=bool)
    rows = len(task) + {"position": 0, "axis": 2, "pose": 3}[kind]
    if m > rows:  # a spare joint: frozen, the others still reach the task
        free[rng.integers(m)] = False
    precision = 1e-10
    for iterations in (0, 1, 4, 30):
        q_ref, e_ref = project_to_task(prob, q0, knots, free, iterations, precision, kernel="numpy")
        q_cmp, e_cmp = project_to_task(prob, q0, knots, free, iterations, precision, kernel="numba")
        assert (q_cmp[:, ~free] == np.clip(q0, prob.limits[:, 0], prob.limits[:, 1])[:, ~free]).all()
        assert ((q_cmp >= prob.limits[:, 0]) & (q_cmp <= prob.limits[:, 1])).all()
        gap = np.abs(q_ref - q_cmp).max(axis=-1)
        if iterations <= 1:
            assert gap.max() < 1e-8 and np.abs(e_ref - e_cmp).max() < 1e-9
        # as for chained IK: later steps may amplify a few ulps on a row that never reaches the task
        both = (e_ref <= precision) & (e_cmp <= precision)
        assert ((e_ref <= precision) != (e_cmp <= precision)).sum() <= 1
        assert (gap[both] >= 1e-8).sum() <= max(1, 0.05 * both.sum())
        assert np.allclose(e_cmp, task_error(prob, q_cmp, knots), rtol=1e-9, atol=1e-13)
        if iterations == 30:
            assert both.sum() >= 5  # the test means something: rows reach the task


@pytest.mark.parametrize("kind", ["position", "axis", "pose"])
def test_the_compiled_polish_is_the_reference(kind):
    """:func:`cgaplan.planner.polish.polish_path` on the compiled loop against its numpy reference (the
    Jacobian by central differences there, analytic here), from a millimetre off a reachable path of a
    seven-joint arm: the same knots, to a nanoradian, after as many steps, each on the task."""
    from cgaplan.planner.polish import polish_path, task_residual

    rng = np.random.default_rng(90 + len(kind))
    robot = random_dh(rng, 7, "standard")
    s = np.linspace(0.0, 1.0, 12)[:, None]
    curve = rng.uniform(-1, 1, (1, 7)) + s * rng.uniform(-0.5, 0.5, (1, 7))
    frames = tool_frame(robot, curve)
    orientation = {"position": OrientationTask(), "axis": OrientationTask("axis", axes=frames[:, :3, 2]),
                   "pose": OrientationTask("pose", rotations=frames[:, :3, :3])}[kind]
    prob = Problem("p", robot, frames[:, :3, 3], (0, 1, 2), np.zeros((0, 3)), [], orientation=orientation)
    off = np.clip(curve + rng.uniform(-1e-3, 1e-3, curve.shape), prob.limits[:, 0], prob.limits[:, 1])
    ref = polish_path(prob, off, kernel="numpy")
    cmp = polish_path(prob, off, kernel="numba")
    assert cmp.iterations == ref.iterations and 1 <= ref.iterations < 60
    np.testing.assert_allclose(cmp.joint_path_rad, ref.joint_path_rad, rtol=0, atol=1e-9)
    assert cmp.max_change_rad == pytest.approx(ref.max_change_rad, abs=1e-9)
    _, err = task_residual(prob, cmp.joint_path_rad, np.arange(prob.n_knots))
    assert err.max() <= 1e-9
