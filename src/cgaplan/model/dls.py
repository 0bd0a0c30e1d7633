"""Damped least squares on forward kinematics, at one knot of a task, for stacks of joint vectors.

The pieces an FK-only Gauss–Newton step needs, below the optimiser so that every
layer may use them: the task residual at a knot (tracked coordinates and, where the
task tracks it, the tool's orientation scaled to metres as the objective weighs it),
its Jacobian by central differences of FK (one FK call for a joint vector and its
2M neighbours), and the damped step.  :mod:`cgaplan.planner.polish` has the same
maths per knot of a whole path.
"""

from __future__ import annotations

import numpy as np

from cgaplan.model.kinematics import tool_frame
from cgaplan.model.problem import OrientationTask, Problem
from cgaplan.model.task import normal_basis, rotation_vector

JACOBIAN_STEP_RAD = 1e-7  # central differences: truncation ~ step^2, rounding ~ 1e-16 / step


def damped_least_squares(jac: np.ndarray, residual: np.ndarray, damping: np.ndarray) -> np.ndarray:
    """Step ``J^T (J J^T + lambda^2 I)^-1 r`` for stacks of ``J`` (..., D, M), ``r`` (..., D), ``lambda`` (...).

    >>> J = np.array([[[1.0, 0.0], [0.0, 2.0]]])
    >>> damped_least_squares(J, np.array([[1.0, 2.0]]), np.array([0.0])).round(12).tolist()
    [[1.0, 1.0]]
    >>> damped_least_squares(np.array([[1.0, 0.0]]), np.array([2.0]), np.array(1.0)).tolist()  # 1 / (1 + 1)
    [1.0, 0.0]
    """
    d = jac.shape[-2]
    a = jac @ np.swapaxes(jac, -1, -2) + (np.asarray(damping) ** 2)[..., None, None] * np.eye(d)
    y = np.linalg.solve(a, residual[..., None])[..., 0]
    return np.einsum("...dm,...d->...m", jac, y)


def orientation_residual(task: OrientationTask, rotations: np.ndarray, knots) -> np.ndarray:
    """What tool rotations ``(..., 3, 3)`` lack of the desired orientation at ``knots`` (an index, or
    indices broadcasting with the rotations' leading shape): ``(..., 3 | 2 | 0)``.

    A pose: the rotation vector of ``R R_d^T``; an axis: ``z x a_d`` in the two
    directions normal to ``a_d`` (the spin about the axis is free); a position task:
    nothing.  Zero where the orientation is met.

    >>> from cgaplan.model.task import rpy_to_matrix
    >>> axis = OrientationTask("axis", axes=np.array([[0.0, 0.0, 1.0]]))
    >>> orientation_residual(axis, rpy_to_matrix([0.0, 0.1, 0.0]), 0).round(12).tolist()
    [-0.099833416647, 0.0]
    >>> pose = OrientationTask("pose", rotations=np.eye(3)[None])
    >>> orientation_residual(pose, rpy_to_matrix([0.0, 0.0, 0.2]), 0).round(12).tolist()
    [0.0, 0.0, 0.2]
    """
    if task.rotations is not None:
        return rotation_vector(rotations @ np.swapaxes(task.rotations[knots], -1, -2))
    if task.axes is not None:
        a = task.axes[knots]
        return np.einsum("...ij,...j->...i", normal_basis(a), np.cross(rotations[..., :, 2], a))
    return np.zeros(rotations.shape[:-2] + (0,))


def knot_residual(problem: Problem, frames: np.ndarray, knots) -> np.ndarray:
    """``desired - generated`` at ``knots`` (as :func:`orientation_residual` takes them) for tool
    frames ``(..., 4, 4)``: ``(..., N + 3 | 2 | 0)``.

    The tracked coordinates in metres, then ``-scale`` times the orientation residual
    (``scale = problem.orientation_scale_m_per_rad``, as E(i) weighs an angle).

    >>> from cgaplan.model.robot import planar_2r
    >>> p = Problem("p", planar_2r(), np.array([[1.0, 0.2, 0.0]]), (0, 1), np.zeros((0, 3)), [])
    >>> knot_residual(p, tool_frame(p.robot, np.zeros(2)), 0).round(12).tolist()
    [0.0, 0.2]
    """
    r = problem.desired_task[knots] - frames[..., list(problem.task), 3]
    if not problem.orientation.tracked:
        return r
    r_o = orientation_residual(problem.orientation, frames[..., :3, :3], knots)
    return np.concatenate([r, -problem.orientation_scale_m_per_rad * r_o], axis=-1)


def residual_and_jacobian(problem: Problem, q: np.ndarray, knots,
                          step: float = JACOBIAN_STEP_RAD) -> tuple[np.ndarray, np.ndarray]:
    """The residual ``r`` (..., D) at ``knots`` (an index, or one per joint vector) for joint vectors
    ``q`` (..., M), and the Jacobian of
    the generated side, ``-dr/dq`` (..., D, M), by central differences: one FK call over ``q``
    and its 2M neighbours ``q +- step e_k``.

    ``q + damped_least_squares(J, r, lambda)`` is then the Gauss–Newton (Levenberg–Marquardt) step.

    >>> from cgaplan.model.robot import planar_2r
    >>> p = Problem("p", planar_2r(), np.array([[1.0, 0.0, 0.0]]), (0, 1), np.zeros((0, 3)), [])
    >>> r, J = residual_and_jacobian(p, np.zeros(2), 0)   # at q = 0: d(x, y)/dq = [[0, 0], [1, 0.5]]
    >>> r.round(12).tolist(), J.round(6).tolist()
    ([0.0, 0.0], [[0.0, 0.0], [1.0, 0.5]])
    """
    q = np.asarray(q, dtype=float)
    m = q.shape[-1]
    shifts = np.concatenate([np.zeros((1, m)), step * np.eye(m), -step * np.eye(m)])
    r = knot_residual(problem, tool_frame(problem.robot, q[..., None, :] + shifts), np.asarray(knots)[..., None])
    jac = (r[..., 1 + m:, :] - r[..., 1:1 + m, :]) / (2 * step)  # -(r(q + h) - r(q - h)) / 2h
    return r[..., 0, :], np.swapaxes(jac, -1, -2)
