"""Forward kinematics (eq. 12) for whole populations, plain numpy, from the general chain.

This is the reference implementation: the compiled kernel in
:mod:`cgaplan.objective.kernel` computes the same quantities and is tested against it.
Every robot, D-H or URDF, is read through its :class:`~cgaplan.model.robot.SerialChain`
``C_0 Rz(q_1 + o_1) C_1 ... Rz(q_M + o_M) C_M`` and tool transform.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from cgaplan.model.robot import Robot


def rot_z(angle_rad) -> np.ndarray:
    """``Rz(angle)`` as 4x4 transforms, broadcast over ``angle_rad``: shape ``(..., 4, 4)``.

    >>> np.round(rot_z(np.pi / 2)[:3, :3] @ [1.0, 0.0, 0.0], 12).tolist()
    [0.0, 1.0, 0.0]
    """
    angle_rad = np.asarray(angle_rad, dtype=float)
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    t = np.zeros(angle_rad.shape + (4, 4))
    t[..., 0, 0] = c
    t[..., 0, 1] = -s
    t[..., 1, 0] = s
    t[..., 1, 1] = c
    t[..., 2, 2] = 1.0
    t[..., 3, 3] = 1.0
    return t


def joint_frames(robot: Robot, q: np.ndarray) -> Iterator[np.ndarray]:
    """The frames ``G_0 .. G_M`` for joint vectors ``q`` (..., M), one at a time, each ``(..., 4, 4)``.

    ``G_0`` is the world; ``G_k = C_0 Rz(q_1 + o_1) ... C_{k-1} Rz(q_k + o_k)`` is the frame
    just after joint ``k``, in which the chain points attached to joint ``k`` are constant.

    >>> from cgaplan.model.robot import planar_2r
    >>> g = list(joint_frames(planar_2r(), np.array([np.pi / 2, 0.0])))
    >>> np.round(g[2][:3, 3], 12).tolist()   # joint 2 sits at the end of link 1
    [0.0, 0.5, 0.0]
    """
    chain = robot.chain
    q = np.asarray(q, dtype=float)
    batch = q.shape[:-1]
    consts = chain.constants_array()
    yield np.broadcast_to(np.eye(4), batch + (4, 4))
    g = np.broadcast_to(consts[0], batch + (4, 4))
    for k in range(chain.n_joints):
        if k:
            g = _times_constant(g, consts[k])
        g = g @ rot_z(q[..., k] + chain.offsets_rad[k])
        yield g


def _times_constant(g: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``g @ c`` for a stack of frames ``g`` (..., 4, 4) and one constant ``c`` (4, 4), as one
    matrix product of all their rows: numpy's stacked matmul calls BLAS once per 4x4 frame,
    which for the thousands of frames of a continuation step cost ten times more.  Each
    entry is the same four-term dot product either way (tests/test_kernel.py holds the
    two equal to the bit)."""
    if g.ndim == 2:
        return g @ c
    return (np.ascontiguousarray(g).reshape(-1, 4) @ c).reshape(g.shape)


def chain_points(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Chain points for joint vectors ``q``: each point's constant vector carried by its frame.

    ``q`` has shape ``(..., M)``; the result has shape ``(..., n_points, 3)``.
    The last point is the tracked end-effector point.  For a D-H robot the points
    are the distinct frame origins, then the tool point.

    >>> from cgaplan.model.robot import planar_2r
    >>> np.round(chain_points(planar_2r(), np.array([0.0, np.pi / 2])), 12).tolist()
    [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.5, 0.5, 0.0]]
    """
    q = np.asarray(q, dtype=float)
    joints = robot.chain.point_joints
    v = robot.chain.point_vectors_m
    out = np.empty(q.shape[:-1] + (len(joints), 3))
    for k, g in enumerate(joint_frames(robot, q)):
        on = joints == k
        if on.any():
            out[..., on, :] = np.einsum("...ij,nj->...ni", g[..., :3, :3], v[on]) + g[..., None, :3, 3]
    return out


def tool_frame(robot: Robot, q: np.ndarray) -> np.ndarray:
    """The tool frame ``G_M C_M T_tool`` in the world for joint vectors ``q`` (..., M): ``(..., 4, 4)``.

    Its origin is the tracked point; its rotation is the tool's orientation.

    >>> from cgaplan.model.robot import planar_2r
    >>> t = tool_frame(planar_2r(), np.array([np.pi / 2, 0.0]))
    >>> np.round(t[:3, 3], 12).tolist(), np.round(t[:3, 0], 12).tolist()
    ([0.0, 1.0, 0.0], [0.0, 1.0, 0.0])
    """
    chain = robot.chain
    *_, end = joint_frames(robot, q)
    return _times_constant(end, chain.constants_array()[-1] @ chain.tool_array())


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
