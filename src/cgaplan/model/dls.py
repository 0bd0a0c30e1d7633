"""Damped least squares on forward kinematics, at one knot of a task, for stacks of joint vectors.

The pieces an FK-only Gauss–Newton step needs, below the optimiser so that every
layer may use them: the task residual at a knot (tracked coordinates and, where the
task tracks it, the tool's orientation scaled to metres as the objective weighs it),
its Jacobian by central differences of FK (one FK call for a joint vector and its
2M neighbours) or, the same derivative in closed form, from the joint frames of one
FK call (:func:`analytic_jacobian`), and the damped step.  :mod:`cgaplan.planner.polish` has the same
maths per knot of a whole path.
"""

from __future__ import annotations

import numpy as np

from cgaplan.model.kinematics import joint_frames, tool_frame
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
    b = np.broadcast_to(residual[..., None], a.shape[:-1] + (1,))
    try:
        y = np.linalg.solve(a, b)[..., 0]
    except np.linalg.LinAlgError:
        # a system singular to the last bit (lambda at its floor, joints left out) has no step:
        # NaN, which the callers refuse as they refuse a step that does not lower the residual
        y = np.empty(a.shape[:-1])
        for i in np.ndindex(a.shape[:-2]):
            try:
                y[i] = np.linalg.solve(a[i], b[i])[..., 0]
            except np.linalg.LinAlgError:
                y[i] = np.nan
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
                          step: float = JACOBIAN_STEP_RAD, analytic: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The residual ``r`` (..., D) at ``knots`` (an index, or one per joint vector) for joint vectors
    ``q`` (..., M), and the Jacobian of
    the generated side, ``-dr/dq`` (..., D, M), by central differences: one FK call over ``q``
    and its 2M neighbours ``q +- step e_k``.

    ``q + damped_least_squares(J, r, lambda)`` is then the Gauss–Newton (Levenberg–Marquardt) step.
    ``analytic``: the same Jacobian from one FK call on ``q`` alone, not on 2M + 1 joint vectors
    (:func:`analytic_jacobian`); equal to the differences to ~1e-9, not to the bit, so the
    callers whose results tests pin keep the differences.

    >>> from cgaplan.model.robot import planar_2r
    >>> p = Problem("p", planar_2r(), np.array([[1.0, 0.0, 0.0]]), (0, 1), np.zeros((0, 3)), [])
    >>> r, J = residual_and_jacobian(p, np.zeros(2), 0)   # at q = 0: d(x, y)/dq = [[0, 0], [1, 0.5]]
    >>> r.round(12).tolist(), J.round(6).tolist()
    ([0.0, 0.0], [[0.0, 0.0], [1.0, 0.5]])
    """
    q = np.asarray(q, dtype=float)
    if analytic:
        return analytic_jacobian(problem, q, knots)
    m = q.shape[-1]
    shifts = np.concatenate([np.zeros((1, m)), step * np.eye(m), -step * np.eye(m)])
    r = knot_residual(problem, tool_frame(problem.robot, q[..., None, :] + shifts), np.asarray(knots)[..., None])
    jac = (r[..., 1 + m:, :] - r[..., 1:1 + m, :]) / (2 * step)  # -(r(q + h) - r(q - h)) / 2h
    return r[..., 0, :], np.swapaxes(jac, -1, -2)


def inverse_left_jacobian(phi: np.ndarray) -> np.ndarray:
    """``d phi / d omega`` for the rotation vector ``phi`` (..., 3) of a rotation ``E`` moved by
    ``dE = [omega]x E``: ``I - [phi]x / 2 + (1/t^2 - (1 + cos t) / (2 t sin t)) [phi]x^2``, ``t = |phi|``
    (the inverse left Jacobian of SO(3); its coefficient tends to 1/12 at ``t = 0``).

    >>> inverse_left_jacobian(np.zeros(3)).tolist() == np.eye(3).tolist()
    True
    """
    phi = np.asarray(phi, dtype=float)
    t = np.linalg.norm(phi, axis=-1)
    small = t < 1e-4
    ts = np.where(small, 1.0, t)
    with np.errstate(invalid="ignore", divide="ignore"):
        coef = np.where(small, 1.0 / 12.0 + t * t / 720.0,
                        1.0 / ts ** 2 - (1.0 + np.cos(ts)) / (2.0 * ts * np.sin(ts)))
    k = np.zeros(phi.shape + (3,))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -phi[..., 2], phi[..., 1], -phi[..., 0]
    k = k - np.swapaxes(k, -1, -2)  # [phi]x
    return np.eye(3) - 0.5 * k + coef[..., None, None] * (k @ k)


def analytic_jacobian(problem: Problem, q: np.ndarray, knots) -> tuple[np.ndarray, np.ndarray]:
    """:func:`residual_and_jacobian` (its residual, and ``-dr/dq``) from one FK call: ``(..., D)``, ``(..., D, M)``.

    Joint ``k`` turns the chain beyond it about the axis ``z_k`` through ``o_k``, the z
    axis and origin of the frame ``G_k`` just after it (``Rz`` leaves both in place), so
    the tool point moves by ``z_k x (p - o_k)`` and the tool turns at the angular
    velocity ``z_k``; the task's rows follow by the chain rule: an axis task's
    ``B (z x a)`` by ``B ((z_k x z) x a)``, a pose's rotation vector by the inverse left
    Jacobian (:func:`inverse_left_jacobian`).  Central differences are its test oracle.

    >>> from cgaplan.model.robot import planar_2r
    >>> p = Problem("p", planar_2r(), np.array([[1.0, 0.0, 0.0]]), (0, 1), np.zeros((0, 3)), [])
    >>> r, J = analytic_jacobian(p, np.zeros(2), 0)
    >>> r.round(12).tolist(), J.round(12).tolist()
    ([0.0, 0.0], [[0.0, 0.0], [1.0, 0.5]])
    """
    _, r, jac = tool_residual_and_jacobian(problem, q, knots)
    return r, jac


def tool_residual_and_jacobian(problem: Problem, q: np.ndarray, knots) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`analytic_jacobian` with the tool frame it comes from (``(..., 4, 4)``, the bits of
    :func:`cgaplan.model.kinematics.tool_frame`): a caller that also needs the frame at ``q``
    makes one FK call, not two."""
    q = np.asarray(q, dtype=float)
    chain = problem.robot.chain
    frames = list(joint_frames(problem.robot, q))  # G_0 .. G_M
    tool = frames[-1] @ (chain.constants_array()[-1] @ chain.tool_array())  # as tool_frame computes it
    knots = np.asarray(knots)
    r = knot_residual(problem, tool, knots)
    g = np.stack(np.broadcast_arrays(*frames[1:]), axis=-3)  # (..., M, 4, 4)
    z, o = g[..., :3, 2], g[..., :3, 3]
    rows = [np.cross(z, tool[..., None, :3, 3] - o)[..., list(problem.task)]]  # (..., M, N)
    task = problem.orientation
    scale = problem.orientation_scale_m_per_rad
    if task.tracked and task.rotations is not None:
        phi = rotation_vector(tool[..., :3, :3] @ np.swapaxes(task.rotations[knots], -1, -2))
        rows.append(scale * np.einsum("...ij,...mj->...mi", inverse_left_jacobian(phi), z))
    elif task.tracked and task.axes is not None:
        a = task.axes[knots]
        dz = np.cross(z, tool[..., None, :3, 2])  # how the tool axis turns with each joint
        rows.append(scale * np.einsum("...ij,...mj->...mi", normal_basis(a), np.cross(dz, a[..., None, :])))
    return tool, r, np.swapaxes(np.concatenate(rows, axis=-1), -1, -2)
