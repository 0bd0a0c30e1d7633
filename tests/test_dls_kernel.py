"""The compiled Levenberg–Marquardt loop (:mod:`cgaplan.model.dls_kernel`) against its numpy reference,
:func:`cgaplan.cga.continuation.converge`, on random D-H arms and general chains, position, axis and pose
tasks, inside the joint limits and free of them; and chained IK (:func:`follow`) with either."""

from __future__ import annotations

import numpy as np
import pytest

from cgaplan.cga.continuation import converge, follow
from cgaplan.model.dls import knot_residual
from cgaplan.model.dls_kernel import ConvergeArrays
from cgaplan.model.kinematics import tool_frame
from cgaplan.model.problem import OrientationTask, Problem
from cgaplan.model.robot import planar_2r, puma560_full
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
@pytest.mark.parametrize("within_limits", [False, True])
def test_the_compiled_loop_is_the_reference(kind, build, m, within_limits):
    rng = np.random.default_rng(1000 * m + 10 * len(kind) + len(build) + within_limits)
    robot = random_chain(rng, m) if build == "chain" else random_dh(rng, m, build)
    task = (0, 1) if m == 3 and kind == "position" else (0, 1, 2)
    prob = reachable_problem(robot, kind, task, rng)
    q0 = rng.uniform(-np.pi, np.pi, (80, m))
    knots = np.arange(80) % prob.n_knots
    precision = 1e-10
    for iterations in (0, 1, 3, 40):
        q_ref, ok_ref = converge(prob, q0, knots, iterations, precision, within_limits)
        q_cmp, ok_cmp = converge(prob, q0, knots, iterations, precision, within_limits,
                                 compiled=ConvergeArrays(prob))
        gap = np.abs(q_ref - q_cmp).max(axis=-1)
        # equal to rounding: a step's damped system is ill-conditioned where lambda is small and
        # J J^T short of rank (three joints, five or six rows), which a few steps may amplify on a
        # row still searching; a single step, and every row both converge, stay close
        assert np.median(gap) < 1e-9
        if iterations <= 1:
            assert gap.max() < 1e-8
        assert (ok_ref != ok_cmp).sum() <= 1
        both = ok_ref & ok_cmp
        assert (gap[both] < 1e-6).all()
        if iterations == 40:
            assert ok_ref.sum() >= 2  # the test means something: rows reach the task
        if within_limits:
            assert ((q_cmp >= prob.limits[:, 0]) & (q_cmp <= prob.limits[:, 1])).all()
        # a converged row is on the task, by the reference's own residual
        r = knot_residual(prob, tool_frame(robot, q_cmp[ok_cmp]), knots[ok_cmp])
        assert (np.abs(r).sum(axis=-1) <= precision).all()


def test_a_joint_on_its_limit_is_left_out_as_the_reference_leaves_it():
    # x = q1 + q2 reached with q1 pinned at its upper limit: the compiled loop, like limited_step,
    # lets q2 do the work rather than clip q1's step away
    robot = planar_2r()
    prob = Problem("p", robot, np.array([[0.3, 0.85, 0.0]]), (0, 1), np.zeros((0, 3)), [])
    lim = prob.limits.copy()
    q0 = np.array([[lim[0, 1], 0.2], [lim[0, 1] - 1e-3, -0.4]])
    q_ref, ok_ref = converge(prob, q0, 0, 30, 1e-12)
    q_cmp, ok_cmp = converge(prob, q0, 0, 30, 1e-12, compiled=ConvergeArrays(prob))
    np.testing.assert_allclose(q_cmp, q_ref, rtol=0, atol=1e-12)
    assert ok_cmp.tolist() == ok_ref.tolist()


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
