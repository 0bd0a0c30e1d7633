"""Robots as data: revolute serial chains, given as D-H rows or as a general chain.

Every robot is, for forward kinematics and the kernel, one general chain
(:class:`SerialChain`)::

    world <- C_0 Rz(q_1 + o_1) C_1 Rz(q_2 + o_2) ... Rz(q_M + o_M) C_M T_tool

with constant rigid transforms ``C_k`` (4x4), joints that turn about their own
local z axis, joint offsets ``o_k`` and a tool transform ``T_tool``.  A joint about
another axis ``u`` is the same thing once a constant rotation ``R_u`` taking z to
``u`` is folded into the transform before it and ``R_u^T`` into the one after
(:func:`revolute_about`).  ``G_k = C_0 Rz(.) C_1 ... C_{k-1} Rz(q_k + o_k)`` is the
frame just after joint ``k``; ``G_0`` is the world.

The body is a list of chain points, each a constant vector in some ``G_k``, the
tracked tool point last, and links: cylispheres (capsules) between two chain
points with a radius each, the link of the paper's §2 distance model.

A robot given as D-H rows (the paper's form) keeps its rows, and its chain is
derived from them: fixed rows fold into the constants, the chain points are the
*distinct* frame origins, base origin first, then the tool point when there is a
tool, and the links join consecutive points.  Whether two consecutive origins
are distinct does not depend on the joint angles: the translation between frames
``j-1`` and ``j`` is zero exactly when the row has ``a == 0`` and ``d == 0`` in
either convention.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from cgaplan.model.closed_form import planar_2r_branches, puma_wrist_branches
from cgaplan.model.task import rpy_to_matrix

Convention = Literal["standard", "modified"]
Matrix4 = tuple[tuple[float, ...], ...]
"""A rigid transform as four rows of four floats: exact, immutable, comparable."""
AnalyticIK = Callable[[np.ndarray], np.ndarray]
"""Closed-form IK: tool poses ``(..., 4, 4)`` in the world to joint vectors ``(..., B, M)``,
one per branch in a fixed order, NaN where a branch does not reach the pose."""

IDENTITY4: Matrix4 = tuple(tuple(float(i == j) for j in range(4)) for i in range(4))


def vector3(v) -> tuple[float, float, float]:
    """Three floats of a 3-vector, as stored in the records.

    >>> vector3(np.array([1, 2, 3]))
    (1.0, 2.0, 3.0)
    """
    x, y, z = (float(c) for c in v)
    return (x, y, z)


def matrix4(transform) -> Matrix4:
    """``transform`` (4x4 array-like) as a :data:`Matrix4`, checked to be a rigid transform.

    The values are copied exactly; the rotation part must be orthonormal (to 1e-9)
    with determinant +1 and the last row ``0 0 0 1``.

    >>> matrix4(np.eye(4))[0]
    (1.0, 0.0, 0.0, 0.0)
    """
    t = np.asarray(transform, dtype=float)
    if t.shape != (4, 4):
        raise ValueError(f"transform: shape {t.shape}, expected (4, 4)")
    if not np.all(np.isfinite(t)):
        raise ValueError("transform: entries must be finite")
    if not np.array_equal(t[3], [0.0, 0.0, 0.0, 1.0]):
        raise ValueError(f"transform: last row is {t[3].tolist()}, expected [0, 0, 0, 1]")
    r = t[:3, :3]
    if not np.allclose(r.T @ r, np.eye(3), rtol=0.0, atol=1e-9) or np.linalg.det(r) < 0.0:
        raise ValueError("transform: the 3x3 part is not a rotation")
    return tuple(tuple(float(x) for x in row) for row in t)


def rpy_matrix(rpy_rad) -> np.ndarray:
    """Rotation of URDF roll-pitch-yaw angles: ``Rz(yaw) Ry(pitch) Rx(roll)`` (fixed axes x, y, z).

    >>> np.round(rpy_matrix([0.0, 0.0, np.pi / 2]) @ [1.0, 0.0, 0.0], 12).tolist()
    [0.0, 1.0, 0.0]
    >>> (np.round(rpy_matrix([np.pi / 2, 0.0, np.pi / 2]) @ [0.0, 1.0, 0.0], 12) + 0.0).tolist()
    [0.0, 0.0, 1.0]
    """
    return rpy_to_matrix(np.asarray(rpy_rad, dtype=float).reshape(3))


def pose_matrix(xyz_m, rpy_rad) -> np.ndarray:
    """The 4x4 transform ``Trans(xyz) Rot(rpy)`` of a URDF ``<origin xyz rpy>``.

    >>> pose_matrix([1.0, 2.0, 3.0], [0.0, 0.0, 0.0])[:3, 3].tolist()
    [1.0, 2.0, 3.0]
    """
    t = np.eye(4)
    t[:3, :3] = rpy_matrix(rpy_rad)
    t[:3, 3] = np.asarray(xyz_m, dtype=float)
    return t


@dataclass(frozen=True)
class Pose:
    """A transform given as a URDF ``<origin>``: translation ``xyz_m`` then roll-pitch-yaw ``rpy_rad``."""

    xyz_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def matrix(self) -> np.ndarray:
        return pose_matrix(self.xyz_m, self.rpy_rad)


def rotation_z_to(axis) -> np.ndarray:
    """A rotation ``R_u`` (3x3) taking the z axis to the unit vector along ``axis``.

    The smallest such rotation, ``I + [v]x + [v]x^2 / (1 + c)`` with ``v = z x u``,
    ``c = z . u``; for ``u_z < 0`` it is built for ``-u`` and followed by a half
    turn about x, so the division never loses precision.  Axes along x, y, z give
    exact matrices.

    >>> rotation_z_to([0.0, 1.0, 0.0]).tolist()
    [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]
    >>> rotation_z_to([0.0, 0.0, -2.0]).tolist()
    [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]
    """
    u = np.asarray(axis, dtype=float)
    norm = float(np.linalg.norm(u))
    if u.shape != (3,) or not np.isfinite(norm) or norm == 0.0:
        raise ValueError(f"axis: {u.tolist()} is not a direction")
    u = u / norm
    if u[2] < 0.0:
        return rotation_z_to(-u) @ np.diag([1.0, -1.0, -1.0])
    v = np.array([-u[1], u[0], 0.0])  # z x u
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + u[2])


def revolute_about(axis, before, after) -> tuple[np.ndarray, np.ndarray]:
    """The constants around a joint turning about ``axis``: ``(before R_u, R_u^T after)``.

    ``before Rot(u, q) after == (before R_u) Rz(q) (R_u^T after)`` since
    ``Rot(u, q) = R_u Rz(q) R_u^T``.

    >>> pre, post = revolute_about([1.0, 0.0, 0.0], np.eye(4), np.eye(4))
    >>> (pre[:3, :3] @ [0.0, 0.0, 1.0]).tolist()
    [1.0, 0.0, 0.0]
    """
    r = np.eye(4)
    r[:3, :3] = rotation_z_to(axis)
    return np.asarray(before, dtype=float) @ r, r.T @ np.asarray(after, dtype=float)


@dataclass(frozen=True)
class ChainPoint:
    """A point of the body: ``vector_m`` in the frame ``G_joint`` just after joint ``joint``.

    ``joint == 0``: the point is fixed to the world (base) frame.
    """

    joint: int
    vector_m: tuple[float, float, float]


@dataclass(frozen=True)
class Link:
    """A cylisphere between chain points ``start`` and ``end`` (the same point: a sphere).

    ``name`` says where it comes from (a URDF link and collision element), for reports.
    """

    start: int
    end: int
    radius_m: float = 0.0
    name: str = ""


@dataclass(frozen=True)
class SerialChain:
    """``C_0 Rz(q_1 + o_1) C_1 ... Rz(q_M + o_M) C_M`` then ``tool``, with the body on it.

    ``constants`` holds the M + 1 transforms ``C_k``; ``points`` the chain points in
    chain order (their joints never decrease: the kernel places each point as soon as
    its frame is known), the tracked tool point last; ``links`` the cylispheres.  ``offsets_rad`` and
    ``joint_names`` default to zeros and ``q1 .. qM``.
    """

    constants: tuple[Matrix4, ...]
    limits_rad: tuple[tuple[float, float], ...]
    points: tuple[ChainPoint, ...]
    links: tuple[Link, ...] = ()
    offsets_rad: tuple[float, ...] = ()
    joint_names: tuple[str, ...] = ()
    tool: Matrix4 = IDENTITY4

    def __post_init__(self) -> None:
        m = len(self.constants) - 1
        if m < 1:
            raise ValueError("chain: the robot needs at least one joint")
        for c in (*self.constants, self.tool):
            matrix4(c)
        if not self.offsets_rad:
            object.__setattr__(self, "offsets_rad", (0.0,) * m)
        if not self.joint_names:
            object.__setattr__(self, "joint_names", tuple(f"q{k}" for k in range(1, m + 1)))
        for what in ("limits_rad", "offsets_rad", "joint_names"):
            if len(getattr(self, what)) != m:
                raise ValueError(f"chain.{what}: {len(getattr(self, what))} values for {m} joints")
        if len(set(self.joint_names)) != m:
            raise ValueError(f"chain.joint_names: names repeat in {list(self.joint_names)}")
        for name, (lo, hi) in zip(self.joint_names, self.limits_rad):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"chain.limits_rad: joint {name!r} has limits [{lo}, {hi}]")
        if not self.points:
            raise ValueError("chain.points: the tracked point is needed")
        for n, p in enumerate(self.points):
            if not 0 <= p.joint <= m or len(p.vector_m) != 3 or not np.all(np.isfinite(p.vector_m)):
                raise ValueError(f"chain.points[{n}]: joint {p.joint} of 0..{m}, vector {p.vector_m}")
            if n and p.joint < self.points[n - 1].joint:
                raise ValueError(f"chain.points[{n}]: joint {p.joint} after joint "
                                 f"{self.points[n - 1].joint}: points go in chain order")
        for n, link in enumerate(self.links):
            ok = all(0 <= i < len(self.points) for i in (link.start, link.end))
            if not ok or not (math.isfinite(link.radius_m) and link.radius_m >= 0.0):
                raise ValueError(f"chain.links[{n}]: points {link.start}, {link.end} of "
                                 f"0..{len(self.points) - 1}, radius {link.radius_m}")

    @property
    def n_joints(self) -> int:
        return len(self.constants) - 1

    def placed(self, base) -> "SerialChain":
        """The same chain standing on ``base`` (4x4, the chain's root frame in the world):
        ``C_0`` and the points fixed to the root move with it.

        >>> c = SerialChain((IDENTITY4, IDENTITY4), ((-1.0, 1.0),), (ChainPoint(0, (1.0, 0.0, 0.0)),))
        >>> c.placed(pose_matrix((0.0, 0.0, 2.0), (0.0, 0.0, 0.0))).points[0].vector_m
        (1.0, 0.0, 2.0)
        """
        b = np.asarray(base, dtype=float)
        points = tuple(ChainPoint(p.joint, vector3(b[:3, :3] @ np.asarray(p.vector_m) + b[:3, 3]))
                       if p.joint == 0 else p for p in self.points)
        return SerialChain(constants=(matrix4(b @ np.asarray(self.constants[0])), *self.constants[1:]),
                           limits_rad=self.limits_rad, points=points, links=self.links,
                           offsets_rad=self.offsets_rad, joint_names=self.joint_names, tool=self.tool)

    def constants_array(self) -> np.ndarray:
        """``C_0 .. C_M`` as an array (M + 1, 4, 4)."""
        return np.array(self.constants, dtype=float)

    def tool_array(self) -> np.ndarray:
        return np.array(self.tool, dtype=float)

    @property
    def point_joints(self) -> np.ndarray:
        """For each chain point, the joint after which it is attached, (n_points,)."""
        return np.array([p.joint for p in self.points], dtype=np.int64)

    @property
    def point_vectors_m(self) -> np.ndarray:
        """Each chain point in its frame ``G_joint``, (n_points, 3)."""
        return np.array([p.vector_m for p in self.points], dtype=float).reshape(-1, 3)

    @property
    def link_ends(self) -> np.ndarray:
        """Chain point indices of each link's two ends, (n_links, 2)."""
        return np.array([(lk.start, lk.end) for lk in self.links], dtype=np.int64).reshape(-1, 2)

    @property
    def link_radii_m(self) -> tuple[float, ...]:
        return tuple(lk.radius_m for lk in self.links)


# --- D-H rows ---------------------------------------------------------------------------
@dataclass(frozen=True)
class DHRow:
    """One D-H row.  ``alpha``, ``theta`` values in radians, lengths in metres.

    In the ``standard`` convention the row is ``Rz(theta) Tz(d) Tx(a) Rx(alpha)``;
    in the ``modified`` (Craig) convention it is ``Rx(alpha) Tx(a) Rz(theta) Tz(d)``,
    i.e. ``alpha`` and ``a`` are the paper's ``alpha_{h-1}`` and ``a_{h-1}``.
    """

    alpha: float = 0.0
    a: float = 0.0
    d: float = 0.0
    offset: float = 0.0
    limits: tuple[float, float] = (-np.pi, np.pi)
    fixed: float | None = None

    @property
    def is_joint(self) -> bool:
        return self.fixed is None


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


def dh_row_parts(row: DHRow, convention: str) -> tuple[np.ndarray, np.ndarray]:
    """``(P, Q)`` with the row's transform ``P Rz(theta) Q``; a fixed row's angle is folded into ``P``.

    Standard: ``P = I``, ``Q = Tz(d) Tx(a) Rx(alpha)``; modified: ``P = Rx(alpha) Tx(a)``,
    ``Q = Tz(d)``.

    >>> p, q = dh_row_parts(DHRow(a=0.5, d=0.1), "standard")
    >>> (p[:3, 3].tolist(), q[:3, 3].tolist())
    ([0.0, 0.0, 0.0], [0.5, 0.0, 0.1])
    """
    ca, sa = math.cos(row.alpha), math.sin(row.alpha)
    angle = 0.0 if row.fixed is None else row.fixed
    rz = dh_transform(0.0, 0.0, 0.0, angle, "standard")
    if convention == "standard":
        q = np.array([[1.0, 0.0, 0.0, row.a], [0.0, ca, -sa, 0.0], [0.0, sa, ca, row.d],
                      [0.0, 0.0, 0.0, 1.0]])
        return rz, q
    pre = np.array([[1.0, 0.0, 0.0, row.a], [0.0, ca, -sa, 0.0], [0.0, sa, ca, 0.0],
                    [0.0, 0.0, 0.0, 1.0]])
    q = np.eye(4)
    q[2, 3] = row.d
    return pre @ rz, q


def dh_link_frames(rows: tuple[DHRow, ...]) -> tuple[int, ...]:
    """Indices of the distinct frame origins: frame 0 (the base), then each row with ``a`` or ``d``.

    >>> dh_link_frames((DHRow(a=0.5), DHRow(), DHRow(d=0.2)))
    (0, 1, 3)
    """
    return (0, *(j for j, row in enumerate(rows, start=1) if row.a != 0.0 or row.d != 0.0))


def chain_from_dh(rows: tuple[DHRow, ...], convention: str, base, tool, tool_rpy_rad,
                  link_radius: tuple[float, ...], base_rpy_rad=(0.0, 0.0, 0.0)) -> SerialChain:
    """The general chain of D-H rows: base folded into ``C_0``, fixed rows into the constants.

    Points: the distinct frame origins (:func:`dh_link_frames`), then the tool point
    when ``tool`` is not zero; links join consecutive points, ``link_radius`` one per link.
    The products are taken in the order the compiled kernel has always used, so its
    results on D-H robots do not move by a bit.
    """
    frames = set(dh_link_frames(rows))
    acc = np.eye(4)
    acc[:3, 3] = base
    if any(a != 0.0 for a in base_rpy_rad):  # a zero rotation stays the exact identity
        acc[:3, :3] = rpy_matrix(base_rpy_rad)
    k = 0
    consts = []
    offsets = []
    limits = []
    points = [ChainPoint(0, vector3(base))]
    for j, row in enumerate(rows, start=1):
        pre, post = dh_row_parts(row, convention)
        if row.is_joint:
            consts.append(acc @ pre)
            offsets.append(float(row.offset))
            limits.append((float(row.limits[0]), float(row.limits[1])))
            acc = post
            k += 1
        else:
            acc = acc @ pre @ post
        if j in frames:
            points.append(ChainPoint(k, vector3(acc[:3, 3])))
    if any(t != 0.0 for t in tool):
        tip = acc[:3, :3] @ np.asarray(tool, dtype=float) + acc[:3, 3]
        points.append(ChainPoint(k, vector3(tip)))
    if not consts:
        raise ValueError("rows: the robot needs at least one joint (a row without 'fixed')")
    consts.append(acc)
    links = tuple(Link(n, n + 1, r) for n, r in enumerate(link_radius))
    return SerialChain(constants=tuple(matrix4(c) for c in consts), limits_rad=tuple(limits),
                       points=tuple(points), links=links, offsets_rad=tuple(offsets),
                       tool=matrix4(pose_matrix(tool, tool_rpy_rad)))


@dataclass(frozen=True)
class Robot:
    """A revolute serial chain, from D-H rows (``rows`` ... ``tool_rpy_rad``) or ``given_chain``.

    A D-H robot: ``rows`` in ``convention``, ``base`` the base origin in the world,
    ``tool`` the tracked point in the last frame (metres) and ``tool_rpy_rad`` the
    tool frame's orientation there, ``link_radius`` one value or one per link.  A
    robot given as a chain (e.g. from a URDF) leaves those at their defaults: its
    chain carries base, tool and radii.  Either way ``chain`` is what FK, distances
    and the kernel read.  ``analytic_ik``, where a factory knows one, is the robot's
    closed-form IK (:data:`AnalyticIK`); it takes no part in equality or hashing.

    >>> r = planar_2r()
    >>> r.n_joints, r.link_frames, r.chain.link_ends.tolist()
    (2, (0, 1, 2), [[0, 1], [1, 2]])
    """

    name: str
    rows: tuple[DHRow, ...] = ()
    convention: Convention = "standard"
    link_radius: tuple[float, ...] = ()
    tool: tuple[float, float, float] = (0.0, 0.0, 0.0)
    base: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tool_rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    base_rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    given_chain: SerialChain | None = None
    # a capability the factory attaches, not part of what the robot is
    analytic_ik: AnalyticIK | None = field(default=None, compare=False, repr=False)
    # the closed-form branches along a path, (robot, desired (N_k, 3)) -> [(label, (M, N_k))]
    closed_form: Callable[["Robot", np.ndarray], list[tuple[str, np.ndarray]]] | None = field(
        default=None, compare=False, repr=False)
    chain: SerialChain = field(init=False, repr=False)
    link_frames: tuple[int, ...] = field(init=False)

    def __post_init__(self) -> None:
        if self.given_chain is not None:
            self._adopt_chain(self.given_chain)
            return
        if not self.rows:
            raise ValueError("robot: give D-H rows or a chain")
        frames = dh_link_frames(self.rows)
        n_links = len(frames) - 1 + (1 if self.has_tool else 0)
        radius = tuple(float(r) for r in self.link_radius) or (0.0,)
        if len(radius) == 1:
            radius = radius * n_links
        if len(radius) != n_links:
            raise ValueError(
                f"link_radius: {len(radius)} values given, but the robot has {n_links} links"
            )
        object.__setattr__(self, "link_frames", frames)
        object.__setattr__(self, "link_radius", radius)
        object.__setattr__(self, "chain", chain_from_dh(self.rows, self.convention, self.base,
                                                        self.tool, self.tool_rpy_rad, radius,
                                                        self.base_rpy_rad))

    def _adopt_chain(self, chain: SerialChain) -> None:
        if self.rows:
            raise ValueError("robot: give D-H rows or a chain, not both")
        if any(self.tool) or any(self.base) or any(self.tool_rpy_rad) or any(self.base_rpy_rad):
            raise ValueError("robot: a robot given as a chain carries its base and tool in the chain")
        if self.link_radius and tuple(self.link_radius) != chain.link_radii_m:
            raise ValueError("link_radius: a robot given as a chain takes its radii from chain.links")
        object.__setattr__(self, "link_frames", ())
        object.__setattr__(self, "link_radius", chain.link_radii_m)
        object.__setattr__(self, "chain", chain)

    # --- shape of the chain -------------------------------------------------
    @property
    def is_dh(self) -> bool:
        """Whether the robot was built from D-H rows (which it then remembers)."""
        return bool(self.rows)

    def dh_rows(self) -> tuple[DHRow, ...]:
        """The D-H rows the robot was built from, for export and closed-form IK."""
        if not self.rows:
            raise ValueError(f"robot: {self.name!r} was not built from D-H rows")
        return self.rows

    @property
    def n_rows(self) -> int:
        return len(self.rows)

    @property
    def joint_rows(self) -> tuple[int, ...]:
        """Indices of the D-H rows that are joints, in chain order."""
        return tuple(j for j, row in enumerate(self.rows) if row.is_joint)

    @property
    def n_joints(self) -> int:
        return self.chain.n_joints

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.chain.joint_names

    @property
    def has_tool(self) -> bool:
        """Whether a D-H robot has a tool point away from its last frame origin."""
        return any(t != 0.0 for t in self.tool)

    @property
    def n_points(self) -> int:
        """Number of chain points, the tracked point included."""
        return len(self.chain.points)

    @property
    def n_links(self) -> int:
        return len(self.chain.links)

    @property
    def limits(self) -> np.ndarray:
        """Joint limits, shape (M, 2), radians."""
        return np.array(self.chain.limits_rad, dtype=float).reshape(-1, 2)

    @property
    def reach_m(self) -> float:
        """The arm's length scale: an upper bound on how far the tracked point is from the first joint.

        For a chain, the lengths of the translations of ``C_1 .. C_M`` and of the tool
        (rotations do not lengthen them; ``C_0`` only places the first joint).  For a
        D-H robot, the sum of ``hypot(a, d)`` over the rows plus the tool offset, as the
        optimiser has always used, so that runs on D-H robots repeat.

        >>> planar_2r(0.3, 0.2).reach_m
        0.5
        """
        if self.rows:
            return float(sum(np.hypot(r.a, r.d) for r in self.rows) + np.linalg.norm(self.tool))
        c = self.chain.constants_array()
        steps = np.linalg.norm(c[1:, :3, 3], axis=1).sum()
        return float(steps + np.linalg.norm(self.chain.tool_array()[:3, 3]))


def planar_2r(l1: float = 0.5, l2: float = 0.5, link_radius: float = 0.0) -> Robot:
    """The paper's planar 2R arm (§5.1): L1 = L2 = 0.5 m, limits ±180°, standard D-H."""
    lim = (-np.pi, np.pi)
    return Robot(
        name="planar-2r",
        rows=(DHRow(a=l1, limits=lim), DHRow(a=l2, limits=lim)),
        convention="standard",
        link_radius=(link_radius,),
        closed_form=planar_2r_branches,
    )


def planar_3r(l1: float = 0.4, l2: float = 0.35, l3: float = 0.25, link_radius: float = 0.0) -> Robot:
    """A planar 3R arm, standard D-H, limits ±180°: on an x-y task one joint is spare (the
    redundancy benchmarks' arm, with its exhaustive oracle :mod:`cgaplan.analysis.selfmotion`).

    >>> planar_3r().reach_m, planar_3r().n_joints
    (1.0, 3)
    """
    return Robot(name="planar-3r", rows=tuple(DHRow(a=a) for a in (l1, l2, l3)), convention="standard",
                 link_radius=(link_radius,))


def puma560(link_radius: float = 0.0) -> Robot:
    """PUMA 560 rows 1-4 of the paper's Table 3, modified D-H.

    Joints 1-3 move; row 4 is fixed at 0 and its origin, the wrist centre, is
    the tracked point (digest item 5).
    """
    deg = np.deg2rad
    return Robot(
        name="puma560",
        rows=(
            DHRow(alpha=0.0, a=0.0, d=0.0, limits=(deg(-160), deg(160))),
            DHRow(alpha=deg(-90), a=0.0, d=0.0, limits=(deg(-225), deg(45))),
            DHRow(alpha=0.0, a=0.4318, d=0.14909, limits=(deg(-45), deg(225))),
            DHRow(alpha=deg(-90), a=0.02032, d=0.43307, fixed=0.0),
        ),
        convention="modified",
        link_radius=(link_radius,),
        closed_form=puma_wrist_branches,
    )


PUMA560_BRANCHES = ("lun", "luf", "ldn", "ldf", "run", "ruf", "rdn", "rdf")
"""The PUMA's eight IK branches in roboticstoolbox's letters: left/right arm, elbow
up/down, wrist not flipped/flipped."""


def into_limits(q_rad: np.ndarray, limits_rad: np.ndarray) -> np.ndarray:
    """Joint angles ``(..., M)`` turned by whole turns into their ``limits_rad`` (M, 2) where one lands inside.

    Angles already inside, or with no whole turn that fits, are kept as they are.

    >>> into_limits(np.array([-3.0, 1.0, 4.0]), np.array([[0.0, 4.0], [-1.0, 1.0], [-2.0, 2.0]])).round(6).tolist()
    [3.283185, 1.0, 4.0]
    """
    q = np.asarray(q_rad, dtype=float)
    lo, hi = limits_rad[:, 0], limits_rad[:, 1]
    turned = lo + np.mod(q - lo, 2 * np.pi)
    inside = (q >= lo) & (q <= hi)
    return np.where(~inside & (turned <= hi), turned, q)


@functools.lru_cache(maxsize=1)
def _rtb_puma560():
    import roboticstoolbox as rtb  # a test-only dependency: loaded when the IK is first asked for

    return rtb.models.DH.Puma560()


def puma560_ik(tool: Matrix4, limits_rad: np.ndarray, poses) -> np.ndarray:
    """The eight branches of the six-joint PUMA 560 for tool ``poses`` (..., 4, 4): ``(..., 8, 6)``.

    roboticstoolbox's closed form (Paul and Zhang 1986) on the flange pose
    ``pose tool^-1``, branch by branch (:data:`PUMA560_BRANCHES`); the rows of
    :func:`puma560_full` are its rows, so its joint angles are ours unchanged, then
    turned by whole turns into the limits where they fit (:func:`into_limits`).  NaN
    where a branch does not reach.
    """
    poses = np.asarray(poses, dtype=float)
    flange = (poses.reshape(-1, 4, 4) @ np.linalg.inv(np.array(tool, dtype=float)))
    puma = _rtb_puma560()
    out = np.empty((len(flange), len(PUMA560_BRANCHES), 6))
    for b, config in enumerate(PUMA560_BRANCHES):
        out[:, b] = np.asarray(puma.ikine_a(flange, config).q).reshape(-1, 6)
    return into_limits(out, limits_rad).reshape(poses.shape[:-2] + out.shape[1:])


def puma560_full(link_radius: float = 0.0, tool: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 tool_rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Robot:
    """The six-joint PUMA 560 of roboticstoolbox's ``models.DH.Puma560``, with its analytic IK.

    Standard D-H as roboticstoolbox gives it (Corke and Armstrong-Helouvry 1994): the
    pedestal of 26.45 in is row 1's ``d``, the shoulder offset ``d3 = 0.15005``, and the
    last frame's origin is the wrist centre, which is the tracked point without a
    ``tool``; joint limits are roboticstoolbox's.  (The three-joint :func:`puma560` is
    the paper's Table 3, whose lengths differ in the fourth digit.)  ``analytic_ik`` is
    :func:`puma560_ik` for this tool.
    """
    deg = math.pi / 180
    inch = 0.0254
    rows = (
        DHRow(alpha=math.pi / 2, d=26.45 * inch, limits=(-160 * deg, 160 * deg)),
        DHRow(a=0.4318, limits=(-45 * deg, 225 * deg)),
        DHRow(alpha=-math.pi / 2, a=0.0203, d=0.15005, limits=(-225 * deg, 45 * deg)),
        DHRow(alpha=math.pi / 2, d=0.4318, limits=(-110 * deg, 170 * deg)),
        DHRow(alpha=-math.pi / 2, limits=(-100 * deg, 100 * deg)),
        DHRow(limits=(-266 * deg, 266 * deg)),
    )
    limits = np.array([row.limits for row in rows])
    ik = functools.partial(puma560_ik, matrix4(pose_matrix(tool, tool_rpy_rad)), limits)
    return Robot(name="puma560-full", rows=rows, convention="standard", link_radius=(link_radius,),
                 tool=tool, tool_rpy_rad=tool_rpy_rad, analytic_ik=ik)


BUILTIN_ROBOTS: dict[str, Callable[..., Robot]] = {"planar-2r": planar_2r, "planar-3r": planar_3r,
                                                   "puma560": puma560,
                                                   "puma560-full": puma560_full}
