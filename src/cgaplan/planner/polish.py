"""Polish: damped least squares per knot on forward kinematics and its Jacobian.

After the CGA has put a solution on its branch within about a millimetre, a
few Levenberg–Marquardt steps per knot take it to the path to machine
precision.  Only FK is used (the Jacobian is FK's central difference), the
damping keeps steps bounded near singularities, and each knot only accepts a
step that lowers its deviation, so a knot never wanders to another branch.

Where the task tracks the tool's orientation, the residual gains its rows
(:func:`orientation_residual`), scaled like the objective's orientation term, and
a knot's deviation is the objective's E(i), position and orientation together.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cgaplan.cga.continuation import projected
from cgaplan.model.kinematics import end_effector, jacobian_position, tool_frame
from cgaplan.model.dls import damped_least_squares, orientation_residual
from cgaplan.model.problem import Problem
from cgaplan.objective.reference import knot_deviation, orientation_error

POLISH_DAMPING = (1e-3, 1e-9, 1e3)  # Levenberg–Marquardt lambda: start, floor, ceiling


@dataclass(frozen=True)
class PolishOutcome:
    joint_path_rad: np.ndarray  # (N_k, M)
    iterations: int
    max_change_rad: float


def task_residual(problem: Problem, q: np.ndarray, knots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(r, E(i))`` at joint vectors ``q`` (n, M) of ``knots`` (n,): the residual
    ``desired - generated`` of the tracked coordinates, then ``-scale`` times the
    orientation residual, and each knot's deviation as the objective counts it."""
    generated = end_effector(problem.robot, q)[:, list(problem.task)]
    r = problem.desired_task[knots] - generated
    err = np.abs(r).sum(axis=1)
    task = problem.orientation
    if not task.tracked:
        return r, err
    rotations = tool_frame(problem.robot, q)[:, :3, :3]
    scale = problem.orientation_scale_m_per_rad
    r_o = -scale * orientation_residual(task, rotations, knots)
    angle = orientation_error(task, rotations, knots)
    return np.concatenate([r, r_o], axis=1), knot_deviation(err, angle, scale)


def orientation_jacobian(problem: Problem, q: np.ndarray, knots: np.ndarray, step: float = 1e-7) -> np.ndarray:
    """The scaled orientation residual's Jacobian ``(n, 3 or 2, M)`` by central differences of FK."""
    task, robot = problem.orientation, problem.robot
    m = q.shape[-1]
    cols = []
    for k in range(m):
        dq = np.zeros(m)
        dq[k] = step
        ahead = orientation_residual(task, tool_frame(robot, q + dq)[:, :3, :3], knots)
        behind = orientation_residual(task, tool_frame(robot, q - dq)[:, :3, :3], knots)
        cols.append((ahead - behind) / (2 * step))
    return problem.orientation_scale_m_per_rad * np.stack(cols, axis=-1)


def polish_path(problem: Problem, joint_path_rad: np.ndarray, target: float = 1e-9,
                max_iterations: int = 60, kernel: str = "numpy") -> PolishOutcome:
    """Refine a joint path ``(N_k, M)`` knot by knot until every E(i) <= ``target`` (metres).

    E(i) includes the orientation term where the task tracks it, so with the default
    target the angle errors fall below ``target / orientation_scale_m_per_rad`` too.

    ``kernel``: ``"numpy"``, this reference (the Jacobian by central differences of FK);
    ``"numba"``, the compiled loop of :func:`cgaplan.cga.continuation.projected` on the analytic Jacobian, the same
    steps knot by knot (its result agrees to the precision, not to the bit), on a path within
    its limits.  The caller picks it where the run compiles that loop anyway
    (:func:`cgaplan.cga.warmup.compiles_projection`); a numpy polish takes a millisecond on a
    path tracked without a free spin, tens where the orientation's Jacobian is differenced.
    """
    robot = problem.robot
    task = list(problem.task)
    lo, hi = problem.limits[:, 0], problem.limits[:, 1]
    q0 = np.array(joint_path_rad, dtype=float, order="C")
    q = q0.copy()
    knots = np.arange(len(q))
    if kernel == "numba":
        # the robot stands at the start: knot 0 is not ours to move
        rows = knots[1:] if problem.start is not None else knots
        it = 0
        if rows.size:
            q[rows], _, tries = projected(problem, q0[rows], rows, np.zeros(problem.n_joints, dtype=bool),
                                          max_iterations, target, POLISH_DAMPING)
            it = int(tries.max())
        return PolishOutcome(joint_path_rad=q, iterations=it,
                             max_change_rad=float(np.abs(q - q0).max()) if q.size else 0.0)
    _, err = task_residual(problem, q, knots)
    start, floor, ceiling = POLISH_DAMPING
    lam = np.full(len(q), start)
    it = 0
    for it in range(1, max_iterations + 1):
        active = err > target
        active[0] &= problem.start is None  # the robot stands at the start: knot 0 is not ours to move
        if not active.any():
            it -= 1
            break
        qa, ka = q[active], knots[active]
        r, _ = task_residual(problem, qa, ka)
        jac = jacobian_position(robot, qa)[:, task, :]
        if problem.orientation.tracked:
            jac = np.concatenate([jac, orientation_jacobian(problem, qa, ka)], axis=1)
        trial = np.clip(qa + damped_least_squares(jac, r, lam[active]), lo, hi)
        _, new_err = task_residual(problem, trial, ka)
        better = new_err < err[active]
        idx = np.flatnonzero(active)
        q[idx[better]] = trial[better]
        err[idx[better]] = new_err[better]
        # Levenberg–Marquardt: trust more after a success, less after a failure
        lam[idx] = np.where(better, lam[idx] * 0.3, lam[idx] * 10.0)
        lam = np.clip(lam, floor, ceiling)
    change = float(np.abs(q - q0).max()) if q.size else 0.0
    return PolishOutcome(joint_path_rad=q, iterations=it, max_change_rad=change)
