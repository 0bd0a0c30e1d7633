"""The analytic task Jacobian (:func:`cgaplan.model.dls.analytic_jacobian`) against its oracle, central
differences of FK, on random D-H arms and random general chains, for position, axis and pose tasks."""

from __future__ import annotations

import numpy as np
import pytest

from cgaplan.model import dls
from cgaplan.model.problem import OrientationTask, Problem
from cgaplan.model.robot import ChainPoint, DHRow, Link, Robot, SerialChain, matrix4, pose_matrix, revolute_about
from cgaplan.model.task import rpy_to_matrix


def random_dh(rng: np.random.Generator, m: int, convention: str) -> Robot:
    rows = tuple(DHRow(a=float(rng.uniform(-0.4, 0.4)), d=float(rng.uniform(-0.3, 0.3)),
                       alpha=float(rng.uniform(-np.pi, np.pi)), offset=float(rng.uniform(-1, 1)))
                 for _ in range(m))
    return Robot(f"dh{m}", rows=rows, convention=convention, tool=tuple(rng.uniform(-0.1, 0.2, 3)),
                 tool_rpy_rad=tuple(rng.uniform(-1, 1, 3)), base_rpy_rad=tuple(rng.uniform(-0.5, 0.5, 3)))


def random_chain(rng: np.random.Generator, m: int) -> Robot:
    """Joints about random axes, with random links between: a chain no D-H table wrote."""
    consts, before = [], pose_matrix(rng.uniform(-0.2, 0.2, 3), rng.uniform(-1, 1, 3))
    for _ in range(m):
        pre, post = revolute_about(rng.normal(size=3), before, np.eye(4))
        consts.append(matrix4(pre))
        before = post @ pose_matrix(rng.uniform(-0.3, 0.3, 3), rng.uniform(-1, 1, 3))
    consts.append(matrix4(before))
    points = (ChainPoint(0, (0.0, 0.0, 0.0)), ChainPoint(m, tuple(rng.uniform(-0.1, 0.1, 3))))
    chain = SerialChain(constants=tuple(consts), limits_rad=((-np.pi, np.pi),) * m, points=points,
                        links=(Link(0, 1, 0.0),), tool=matrix4(pose_matrix(points[1].vector_m, rng.uniform(-1, 1, 3))))
    return Robot(f"chain{m}", given_chain=chain)


def task_problem(robot: Robot, kind: str, task: tuple[int, ...], rng: np.random.Generator, n_k: int = 4) -> Problem:
    orientation = OrientationTask()
    if kind == "axis":
        orientation = OrientationTask("axis", axes=rng.normal(size=(n_k, 3)))
    elif kind == "pose":
        orientation = OrientationTask("pose", rotations=rpy_to_matrix(rng.uniform(-1, 1, (n_k, 3))))
    return Problem("p", robot, rng.uniform(-0.5, 0.5, (n_k, 3)), task, np.zeros((0, 3)), [],
                   orientation=orientation)


@pytest.mark.parametrize("kind", ["position", "axis", "pose"])
@pytest.mark.parametrize("build", ["standard", "modified", "chain"])
@pytest.mark.parametrize("m", [3, 6, 7])
def test_analytic_jacobian_is_the_central_differences(kind, build, m):
    rng = np.random.default_rng(100 * m + len(kind) + len(build))
    robot = random_chain(rng, m) if build == "chain" else random_dh(rng, m, build)
    task = (0, 1) if m == 3 and kind == "position" else (0, 1, 2)
    prob = task_problem(robot, kind, task, rng)
    q = rng.uniform(-np.pi, np.pi, (2, 5, m))
    knots = np.broadcast_to(np.arange(5) % prob.n_knots, (2, 5))
    r_fd, j_fd = dls.residual_and_jacobian(prob, q, knots)
    r_an, j_an = dls.residual_and_jacobian(prob, q, knots, analytic=True)
    assert j_an.shape == j_fd.shape
    np.testing.assert_allclose(r_an, r_fd, rtol=0, atol=1e-12)
    # a pose's rotation vector jumps at half a turn, where the differences straddle it: away from it only
    far = np.ones(q.shape[:-1], dtype=bool)
    if kind == "pose":
        far = np.linalg.norm(r_fd[..., 3:], axis=-1) / prob.orientation_scale_m_per_rad < np.pi - 1e-3
    scale = max(1.0, prob.orientation_scale_m_per_rad)
    np.testing.assert_allclose(j_an[far], j_fd[far], rtol=0, atol=1e-7 * scale)


def test_a_single_joint_vector_and_one_knot():
    rng = np.random.default_rng(5)
    prob = task_problem(random_dh(rng, 6, "standard"), "axis", (0, 1, 2), rng)
    q = rng.uniform(-np.pi, np.pi, 6)
    r_an, j_an = dls.residual_and_jacobian(prob, q, 2, analytic=True)
    r_fd, j_fd = dls.residual_and_jacobian(prob, q, 2)
    assert j_an.shape == (5, 6) and r_an.shape == (5,)
    np.testing.assert_allclose(j_an, j_fd, atol=1e-7 * prob.orientation_scale_m_per_rad)


def test_the_inverse_left_jacobian_near_zero_is_continuous():
    # its [phi]x^2 coefficient, by the series below 1e-4 rad and the closed form above, is 1/12 on both sides
    phi = np.array([[0.0, 0.99e-4, 0.0], [0.0, 1.01e-4, 0.0]])
    t2 = (phi ** 2).sum(axis=1)
    coef = (1.0 - dls.inverse_left_jacobian(phi)[:, 0, 0]) / t2  # (I + c K^2)_00 = 1 - c t^2 about y
    np.testing.assert_allclose(coef, 1.0 / 12.0, atol=1e-5)
