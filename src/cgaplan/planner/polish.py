"""Polish: damped least squares per knot on forward kinematics and its Jacobian.

After the CGA has put a solution on its branch within about a millimetre, a
few Levenberg–Marquardt steps per knot take it to the path to machine
precision.  Only FK is used (the Jacobian is FK's central difference), the
damping keeps steps bounded near singularities, and each knot only accepts a
step that lowers its deviation, so a knot never wanders to another branch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cgaplan.model.kinematics import end_effector, jacobian_position
from cgaplan.model.problem import Problem


@dataclass(frozen=True)
class PolishOutcome:
    joint_path_rad: np.ndarray  # (N_k, M)
    iterations: int
    max_change_rad: float


def damped_least_squares(jac: np.ndarray, residual: np.ndarray, damping: np.ndarray) -> np.ndarray:
    """Step ``J^T (J J^T + lambda^2 I)^-1 r`` for stacks of ``J`` (..., N, M) and ``r`` (..., N).

    >>> J = np.array([[[1.0, 0.0], [0.0, 2.0]]])
    >>> damped_least_squares(J, np.array([[1.0, 2.0]]), np.array([0.0])).round(12).tolist()
    [[1.0, 1.0]]
    """
    n = jac.shape[-2]
    a = jac @ np.swapaxes(jac, -1, -2) + (damping**2)[..., None, None] * np.eye(n)
    y = np.linalg.solve(a, residual[..., None])[..., 0]
    return np.einsum("...nm,...n->...m", jac, y)


def polish_path(problem: Problem, joint_path_rad: np.ndarray, target: float = 1e-9,
                max_iterations: int = 60) -> PolishOutcome:
    """Refine a joint path ``(N_k, M)`` knot by knot until every E(i) <= ``target`` (metres)."""
    robot = problem.robot
    task = list(problem.task)
    desired = problem.desired_task
    lo, hi = problem.limits[:, 0], problem.limits[:, 1]
    q0 = np.array(joint_path_rad, dtype=float, order="C")
    q = q0.copy()
    err = np.abs(desired - end_effector(robot, q)[:, task]).sum(axis=1)
    lam = np.full(len(q), 1e-3)
    it = 0
    for it in range(1, max_iterations + 1):
        active = err > target
        active[0] &= problem.start is None  # the robot stands at the start: knot 0 is not ours to move
        if not active.any():
            it -= 1
            break
        qa = q[active]
        r = desired[active] - end_effector(robot, qa)[:, task]
        jac = jacobian_position(robot, qa)[:, task, :]
        trial = np.clip(qa + damped_least_squares(jac, r, lam[active]), lo, hi)
        new_err = np.abs(desired[active] - end_effector(robot, trial)[:, task]).sum(axis=1)
        better = new_err < err[active]
        idx = np.flatnonzero(active)
        q[idx[better]] = trial[better]
        err[idx[better]] = new_err[better]
        # Levenberg–Marquardt: trust more after a success, less after a failure
        lam[idx] = np.where(better, lam[idx] * 0.3, lam[idx] * 10.0)
        lam = np.clip(lam, 1e-9, 1e3)
    change = float(np.abs(q - q0).max()) if q.size else 0.0
    return PolishOutcome(joint_path_rad=q, iterations=it, max_change_rad=change)
