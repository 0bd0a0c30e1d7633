"""Closed-form inverse kinematics of the built-in robots: a capability their factories attach.

The planner never calls it (it is FK only).  It builds the paper's Tables 1–5 (every
solution branch along the desired path) and is an independent check of the
planner's choice.  A robot has it when its factory set ``Robot.closed_form``; a
robot a user describes has none, whatever its name.
"""

from __future__ import annotations

import numpy as np


def ik_2r(x, y, l1: float, l2: float, elbow: int):
    """Both branches of the planar 2R arm: ``elbow = +1`` (theta2 > 0) or ``-1``.

    Returns ``(theta1, theta2)`` arrays; NaN where the point is out of reach.

    >>> t1, t2 = ik_2r(0.5, 0.5, 0.5, 0.5, +1)
    >>> round(float(t1), 12), round(float(t2), 12)
    (0.0, 1.570796326795)
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    c2 = (x**2 + y**2 - l1**2 - l2**2) / (2 * l1 * l2)
    with np.errstate(invalid="ignore"):
        t2 = elbow * np.arccos(np.where(np.abs(c2) <= 1, c2, np.nan))
    t1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(t2), l1 + l2 * np.cos(t2))
    return t1, t2


def ik_puma_wrist(p, a2: float, a3: float, d3: float, d4: float, shoulder: int, elbow: int):
    """Joints 1–3 of the PUMA 560 (modified D-H, Craig's §4.7) placing the wrist centre at ``p``.

    ``shoulder`` and ``elbow`` (each ±1) pick the sign of the two square roots;
    the four combinations are the four branches.  Returns ``(N, 3)``; NaN where
    out of reach.
    """
    p = np.atleast_2d(np.asarray(p, dtype=float))
    px, py, pz = p[:, 0], p[:, 1], p[:, 2]
    with np.errstate(invalid="ignore"):
        r2 = px**2 + py**2 - d3**2
        t1 = np.arctan2(py, px) - np.arctan2(d3, shoulder * np.sqrt(np.where(r2 >= 0, r2, np.nan)))
        k = (px**2 + py**2 + pz**2 - a2**2 - a3**2 - d3**2 - d4**2) / (2 * a2)
        q = a3**2 + d4**2 - k**2
        t3 = np.arctan2(a3, d4) - np.arctan2(k, elbow * np.sqrt(np.where(q >= 0, q, np.nan)))
    c1, s1 = np.cos(t1), np.sin(t1)
    c3, s3 = np.cos(t3), np.sin(t3)
    u = c1 * px + s1 * py
    t23 = np.arctan2((-a3 - a2 * c3) * pz + u * (a2 * s3 - d4), (a2 * s3 - d4) * pz + (a3 + a2 * c3) * u)
    return np.column_stack([t1, t23 - t3, t3])


def planar_2r_branches(robot, desired: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """Both branches of a planar 2R along ``desired`` (N_k, 3): ``(label, (2, N_k))``, raw angles."""
    r = robot.dh_rows()
    out = []
    for label, elbow in (("elbow-up", +1), ("elbow-down", -1)):
        t1, t2 = ik_2r(desired[:, 0], desired[:, 1], r[0].a, r[1].a, elbow)
        out.append((label, np.vstack([t1, t2])))
    return out


def puma_wrist_branches(robot, desired: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """The four branches of the PUMA 560's joints 1–3 placing its wrist centre on ``desired``."""
    r = robot.dh_rows()
    a2, d3, a3, d4 = r[2].a, r[2].d, r[3].a, r[3].d
    out = []
    for sh_label, sh in (("right", +1), ("left", -1)):
        for el_label, el in (("up", +1), ("down", -1)):
            q = ik_puma_wrist(desired, a2, a3, d3, d4, sh, el)
            out.append((f"{sh_label}-arm/elbow-{el_label}", q.T))
    return out
