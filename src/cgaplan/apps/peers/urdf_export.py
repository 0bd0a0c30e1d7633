"""A URDF written from a cgaplan robot, so that other planners (Drake) plan for the same arm.

The file spells out the robot's :class:`~cgaplan.model.robot.SerialChain`
``C_0 Rz(q_1 + o_1) C_1 ... Rz(q_M + o_M) C_M T_tool`` one factor per joint::

    base --C0 (fixed)--> mount1 --q1 (revolute about z, origin Rz(o_1))--> body1
         --C1 (fixed)--> mount2 --q2--> body2 ... bodyM --CM (fixed)--> flange --tool (fixed)--> tool

so link ``body<k>`` is the frame ``G_k`` just after joint ``k`` (``base`` is ``G_0``) and
the origin of link ``tool`` is the tracked point.  Each link of the robot becomes one
collision element, a ``<capsule>`` on the segment between its two chain points (a
``<sphere>`` when they coincide), on the body both points are fixed to.  Joint
names are the robot's own.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from cgaplan.model.robot import Robot, SerialChain, rotation_z_to

BASE_LINK = "base"
TOOL_LINK = "tool"
AXIS_TOLERANCE_M = 1e-9  # a chain point this close to a joint axis counts as on it


def body_link(k: int) -> str:
    """The URDF link of frame ``G_k``: ``base`` for ``k = 0``, else ``body<k>``.

    >>> body_link(0), body_link(2)
    ('base', 'body2')
    """
    return BASE_LINK if k == 0 else f"body{k}"


def matrix_rpy(rotation) -> tuple[float, float, float]:
    """URDF roll, pitch, yaw of a rotation matrix ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    Pitch comes from the well-conditioned ``atan2(-R_20, hypot(R_00, R_10))`` and yaw from
    the first column; roll is then read off the rest ``(Rz(yaw) Ry(pitch))^T R``, so an
    ill-conditioned yaw near pitch = ±90° (gimbal lock) is absorbed by the roll and the
    angles give back ``R`` to rounding, at the lock too.

    >>> [round(a, 12) + 0.0 for a in matrix_rpy([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])]
    [0.0, 0.0, 1.570796326795]
    >>> [round(a, 12) + 0.0 for a in matrix_rpy([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])]
    [0.0, 1.570796326795, 0.0]
    """
    r = np.asarray(rotation, dtype=float)
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    yaw = math.atan2(r[1, 0], r[0, 0])
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    zy = np.array([[cy * cp, -sy, cy * sp], [sy * cp, cy, sy * sp], [-sp, 0.0, cp]])  # Rz(yaw) Ry(pitch)
    rest = zy.T @ r
    roll = math.atan2(rest[2, 1], rest[1, 1])
    return (roll, pitch, yaw)


def _up(chain: SerialChain, v: np.ndarray, joint: int, to: int, tol_m: float) -> np.ndarray | None:
    """Point ``v`` of ``G_joint`` in ``G_to`` (``to >= joint``), or None when it moves there.

    Across joint ``i + 1`` the point is first written in the joint's own frame
    ``G_i C_i``; ``Rz`` leaves it where it is only when it lies on the z axis.
    """
    consts = chain.constants_array()
    for i in range(joint, to):
        rot, shift = consts[i][:3, :3], consts[i][:3, 3]
        v = rot.T @ (v - shift)
        if math.hypot(v[0], v[1]) > tol_m:
            return None
    return v


def _down(chain: SerialChain, v: np.ndarray, joint: int, to: int, tol_m: float) -> np.ndarray | None:
    """Point ``v`` of ``G_joint`` in ``G_to`` (``to <= joint``), or None when joint motion moves it."""
    consts = chain.constants_array()
    for i in range(joint, to, -1):
        if math.hypot(v[0], v[1]) > tol_m:
            return None
        v = consts[i - 1][:3, :3] @ v + consts[i - 1][:3, 3]
    return v


@dataclass(frozen=True)
class BodySegment:
    """Link ``link`` of the robot as the segment ``a_m`` -> ``b_m`` fixed in frame ``G_body``."""

    link: int
    body: int
    a_m: tuple[float, float, float]
    b_m: tuple[float, float, float]
    radius_m: float


def link_segments(chain: SerialChain, tol_m: float = AXIS_TOLERANCE_M) -> tuple[BodySegment, ...]:
    """Each link's segment on the body that carries both its chain points.

    The two points hang on frames ``G_j`` and ``G_k`` (``j <= k``); the segment is rigid
    on ``G_b`` for some ``b`` in ``j..k`` when the lower point lies on the axes of
    joints ``j + 1 .. b`` and the upper one on those of ``b + 1 .. k``.  The highest such
    ``b`` is taken.  A D-H link always has one (a frame origin lies on the next
    joint's axis in the standard convention, on its own in the modified one); a link
    whose ends move apart with a joint has none, which is a ValueError.

    >>> from cgaplan.model.robot import planar_2r
    >>> [(s.body, s.a_m, s.b_m) for s in link_segments(planar_2r().chain)]
    [(1, (0.0, 0.0, 0.0), (0.5, 0.0, 0.0)), (2, (0.0, 0.0, 0.0), (0.5, 0.0, 0.0))]
    """
    out = []
    for n, link in enumerate(chain.links):
        pa, pb = chain.points[link.start], chain.points[link.end]
        va, vb = np.array(pa.vector_m), np.array(pb.vector_m)
        lo, hi = sorted((pa.joint, pb.joint))
        for b in range(hi, lo - 1, -1):
            a_b = (_up if pa.joint <= b else _down)(chain, va, pa.joint, b, tol_m)
            b_b = (_up if pb.joint <= b else _down)(chain, vb, pb.joint, b, tol_m)
            if a_b is not None and b_b is not None:
                out.append(BodySegment(n, b, tuple(a_b.tolist()), tuple(b_b.tolist()), link.radius_m))
                break
        else:
            raise ValueError(f"link {n} ({link.name or 'unnamed'}): its ends, on joints {pa.joint} and "
                             f"{pb.joint}, move apart with the joints between: no rigid body carries it")
    return tuple(out)


def _origin(parent: ET.Element, transform) -> None:
    t = np.asarray(transform, dtype=float)
    ET.SubElement(parent, "origin", xyz=" ".join(repr(float(x)) for x in t[:3, 3]),
                  rpy=" ".join(repr(float(a)) for a in matrix_rpy(t[:3, :3])))


def _fixed(robot_el: ET.Element, name: str, parent: str, child: str, transform) -> None:
    j = ET.SubElement(robot_el, "joint", name=name, type="fixed")
    ET.SubElement(j, "parent", link=parent)
    ET.SubElement(j, "child", link=child)
    _origin(j, transform)


def robot_urdf(robot: Robot, radius_margin_m: float = 0.0) -> str:
    """The URDF text of ``robot`` (see the module docstring for its layout).

    ``radius_margin_m`` is added to every collision radius: Drake's capsules need a
    radius above zero, and a peer that grows the links by a margin and shrinks the
    obstacles by the same keeps every link–obstacle distance exactly.
    """
    chain = robot.chain
    m = chain.n_joints
    fixed_names = [f"C{k}" for k in range(m + 1)] + [TOOL_LINK]
    clash = set(chain.joint_names) & set(fixed_names)
    if clash:
        raise ValueError(f"robot {robot.name!r}: joint names {sorted(clash)} are the export's own fixed joints")
    root = ET.Element("robot", name=robot.name)
    links = [BASE_LINK] + [n for k in range(1, m + 1) for n in (f"mount{k}", body_link(k))]
    link_el = {name: ET.SubElement(root, "link", name=name) for name in links + ["flange", TOOL_LINK]}
    consts = chain.constants_array()
    for k in range(1, m + 1):
        _fixed(root, f"C{k - 1}", body_link(k - 1), f"mount{k}", consts[k - 1])
        j = ET.SubElement(root, "joint", name=chain.joint_names[k - 1], type="revolute")
        ET.SubElement(j, "parent", link=f"mount{k}")
        ET.SubElement(j, "child", link=body_link(k))
        offset = np.eye(4)
        c, s = math.cos(chain.offsets_rad[k - 1]), math.sin(chain.offsets_rad[k - 1])
        offset[:2, :2] = [[c, -s], [s, c]]
        _origin(j, offset)
        ET.SubElement(j, "axis", xyz="0 0 1")
        lo, hi = chain.limits_rad[k - 1]
        ET.SubElement(j, "limit", lower=repr(float(lo)), upper=repr(float(hi)), effort="0", velocity="0")
    _fixed(root, f"C{m}", body_link(m), "flange", consts[m])
    _fixed(root, TOOL_LINK, "flange", TOOL_LINK, chain.tool_array())
    for seg in link_segments(chain):
        a, b = np.array(seg.a_m), np.array(seg.b_m)
        length = float(np.linalg.norm(b - a))
        col = ET.SubElement(link_el[body_link(seg.body)], "collision", name=f"link{seg.link}")
        place = np.eye(4)
        place[:3, 3] = 0.5 * (a + b)
        if length > 0.0:
            place[:3, :3] = rotation_z_to(b - a)
        _origin(col, place)
        geometry = ET.SubElement(col, "geometry")
        radius = repr(float(seg.radius_m + radius_margin_m))
        if length > 0.0:
            ET.SubElement(geometry, "capsule", radius=radius, length=repr(length))
        else:
            ET.SubElement(geometry, "sphere", radius=radius)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"
