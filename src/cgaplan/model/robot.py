"""Robots as data: revolute serial chains from D-H rows.

A robot is an immutable list of D-H rows.  A row is either a revolute joint
(its angle is a variable, plus an optional ``offset``) or ``fixed`` (a constant
angle: a fixed transform, no joint).  Angles are stored in radians.

The links used for obstacle distances (paper §2) are cylispheres: the segments
joining consecutive *distinct* frame origins, base origin first.  Whether two
consecutive origins are distinct does not depend on the joint angles: the
translation between frames ``j-1`` and ``j`` is zero exactly when the row has
``a == 0`` and ``d == 0`` in either convention.

The tracked point is the origin of the last frame, moved by ``tool`` (expressed
in the last frame) when one is given.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Convention = Literal["standard", "modified"]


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


@dataclass(frozen=True)
class Robot:
    """A revolute serial chain.

    >>> r = planar_2r()
    >>> r.n_joints, r.link_frames
    (2, (0, 1, 2))
    """

    name: str
    rows: tuple[DHRow, ...]
    convention: Convention = "standard"
    link_radius: tuple[float, ...] = ()
    tool: tuple[float, float, float] = (0.0, 0.0, 0.0)
    base: tuple[float, float, float] = (0.0, 0.0, 0.0)
    link_frames: tuple[int, ...] = field(init=False)

    def __post_init__(self) -> None:
        frames = [0]
        for j, row in enumerate(self.rows, start=1):
            if row.a != 0.0 or row.d != 0.0:
                frames.append(j)
        object.__setattr__(self, "link_frames", tuple(frames))
        n_links = self.n_links
        radius = tuple(float(r) for r in self.link_radius) or (0.0,)
        if len(radius) == 1:
            radius = radius * n_links
        if len(radius) != n_links:
            raise ValueError(
                f"link_radius: {len(radius)} values given, but the robot has {n_links} links"
            )
        object.__setattr__(self, "link_radius", radius)

    # --- shape of the chain -------------------------------------------------
    @property
    def n_rows(self) -> int:
        return len(self.rows)

    @property
    def joint_rows(self) -> tuple[int, ...]:
        """Indices of the rows that are joints, in chain order."""
        return tuple(j for j, row in enumerate(self.rows) if row.is_joint)

    @property
    def n_joints(self) -> int:
        return len(self.joint_rows)

    @property
    def has_tool(self) -> bool:
        return any(t != 0.0 for t in self.tool)

    @property
    def n_points(self) -> int:
        """Number of chain points: distinct frame origins, plus the tool point."""
        return len(self.link_frames) + (1 if self.has_tool else 0)

    @property
    def n_links(self) -> int:
        return self.n_points - 1

    @property
    def limits(self) -> np.ndarray:
        """Joint limits, shape (M, 2), radians."""
        return np.array([self.rows[j].limits for j in self.joint_rows], dtype=float)

    # --- arrays for the kernels -------------------------------------------
    def dh_table(self) -> np.ndarray:
        """Rows as an array (n_rows, 5): alpha, a, d, offset-or-fixed, joint index (-1: fixed)."""
        table = np.zeros((self.n_rows, 5))
        k = 0
        for j, row in enumerate(self.rows):
            table[j, :3] = row.alpha, row.a, row.d
            if row.is_joint:
                table[j, 3] = row.offset
                table[j, 4] = k
                k += 1
            else:
                table[j, 3] = row.fixed
                table[j, 4] = -1
        return table


def planar_2r(l1: float = 0.5, l2: float = 0.5, link_radius: float = 0.0) -> Robot:
    """The paper's planar 2R arm (§5.1): L1 = L2 = 0.5 m, limits ±180°, standard D-H."""
    lim = (-np.pi, np.pi)
    return Robot(
        name="planar-2r",
        rows=(DHRow(a=l1, limits=lim), DHRow(a=l2, limits=lim)),
        convention="standard",
        link_radius=(link_radius,),
    )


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
    )


BUILTIN_ROBOTS = {"planar-2r": planar_2r, "puma560": puma560}
