"""Forward kinematics (eq. 12) for whole populations, plain numpy.

This is the reference implementation: the compiled kernel in
:mod:`cgaplan.kernel` computes the same quantities and is tested against it.
"""

from __future__ import annotations

import numpy as np

from cgaplan.model.robot import Robot


def dh_transform(alpha, a, d, theta, convention: str) -> np.ndarray:
    """Homogeneous transform of one D-H row, broadcast over ``theta``.

    Standard: ``Rz(theta) Tz(d) Tx(a) Rx(alpha)``.
    Modified (Craig): ``Rx(alpha) Tx(a) Rz(theta) Tz(d)``.

    >>> T = dh_transform(0.0, 0.5, 0.0, np.pi / 2, "standard")
    >>> np.round(T[:3, 3], 12).tolist()
    [0.0, 0.5, 0.0]
    """
    theta = np.asarray(theta, dtype=float)
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    T = np.zeros(theta.shape + (4, 4))
    T[..., 3, 3] = 1.0
    if convention == "standard":
        T[..., 0, 0] = ct
        T[..., 0, 1] = -st * ca
        T[..., 0, 2] = st * sa
        T[..., 0, 3] = a * ct
        T[..., 1, 0] = st
        T[..., 1, 1] = ct * ca
        T[..., 1, 2] = -ct * sa
        T[..., 1, 3] = a * st
        T[..., 2, 1] = sa
        T[..., 2, 2] = ca
        T[..., 2, 3] = d
    elif convention == "modified":
        T[..., 0, 0] = ct
        T[..., 0, 1] = -st
        T[..., 0, 3] = a
        T[..., 1, 0] = st * ca
        T[..., 1, 1] = ct * ca
        T[..., 1, 2] = -sa
        T[..., 1, 3] = -sa * d
        T[..., 2, 0] = st * sa
        T[..., 2, 1] = ct * sa
        T[..., 2, 2] = ca
        T[..., 2, 3] = ca * d
    else:
        raise ValueError(f"convention: unknown D-H convention {convention!r}")
    return T


def chain_points(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Chain points (distinct frame origins, then the tool point) for joint vectors ``q``.

    ``q`` has shape ``(..., M)``; the result has shape ``(..., n_points, 3)``.
    The last point is the tracked end-effector point.

    >>> from cgaplan.model.robot import planar_2r
    >>> np.round(chain_points(planar_2r(), np.array([0.0, np.pi / 2])), 12).tolist()
    [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.5, 0.5, 0.0]]
    """
    q = np.asarray(q, dtype=float)
    batch = q.shape[:-1]
    T = np.broadcast_to(np.eye(4), batch + (4, 4)).copy()
    T[..., :3, 3] = robot.base
    points = [T[..., :3, 3].copy()]
    k = 0
    for j, row in enumerate(robot.rows, start=1):
        if row.is_joint:
            theta = q[..., k] + row.offset
            k += 1
        else:
            theta = np.full(batch, row.fixed)
        T = T @ dh_transform(row.alpha, row.a, row.d, theta, robot.convention)
        if j in robot.link_frames:
            points.append(T[..., :3, 3].copy())
    if robot.has_tool:
        points.append(T[..., :3, :3] @ np.asarray(robot.tool) + T[..., :3, 3])
    return np.stack(points, axis=-2)


def end_effector(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Tracked point for joint vectors ``q`` of shape ``(..., M)``: shape ``(..., 3)``."""
    return chain_points(robot, q)[..., -1, :]


def population_points(robot: Robot, population: np.ndarray) -> np.ndarray:
    """Chain points for a population of joint paths ``(N_p, M, N_k)``.

    Returns ``(N_p, N_k, n_points, 3)``: one vectorised call, no Python loop over
    individuals or path points.
    """
    return chain_points(robot, np.swapaxes(population, -1, -2))


def jacobian_position(robot: Robot, q: np.ndarray, step: float = 1e-7) -> np.ndarray:
    """Position Jacobian of the tracked point, ``(..., 3, M)``, by central differences of FK.

    Only forward kinematics is used (the planner never needs an analytic model).
    """
    q = np.asarray(q, dtype=float)
    m = q.shape[-1]
    cols = []
    for k in range(m):
        dq = np.zeros(m)
        dq[k] = step
        cols.append((end_effector(robot, q + dq) - end_effector(robot, q - dq)) / (2 * step))
    return np.stack(cols, axis=-1)
