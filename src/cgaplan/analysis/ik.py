"""Closed-form branches of the built-in robots along a path, for analysis only.

The planner never calls this: it is what the paper's Tables 1–5 are built from
(every solution branch along the desired path), and an independent check of
the planner's choice.
"""

from __future__ import annotations

import numpy as np

from cgaplan.model.closed_form import ik_2r, ik_puma_wrist  # noqa: F401  (the formulas, re-exported)
from cgaplan.model.robot import Robot


def fit_limits(curve: np.ndarray, lo: float, hi: float) -> np.ndarray | None:
    """The representative of a continuous joint curve that lies inside [lo, hi], if any.

    theta and theta + 2 pi k are the same pose (digest item 7): the curve is
    unwrapped along the path, then shifted by the one multiple of 2 pi, if there
    is one, that puts all of it inside the limits.

    >>> fit_limits(np.deg2rad([170.0, 190.0]), np.deg2rad(-45), np.deg2rad(225)).round(4).tolist()
    [2.9671, 3.3161]
    >>> fit_limits(np.deg2rad([170.0, -170.0]), -np.pi, np.pi) is None
    True
    """
    c = np.unwrap(curve)
    if not np.all(np.isfinite(c)):
        return None
    k_lo = np.ceil((lo - c.min()) / (2 * np.pi) - 1e-12)
    shifted = c + 2 * np.pi * k_lo
    if shifted.max() <= hi + 1e-12:
        return shifted
    return None


def branch_paths(robot: Robot, desired: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """Every closed-form branch of a robot along ``desired`` (N_k, 3), from the capability its
    factory attached (``Robot.closed_form``).

    Returns ``(label, raw joint path (M, N_k))`` pairs, angles as the formula gives
    them (not yet fitted to the limits).
    """
    if robot.closed_form is None:
        raise ValueError(f"robot: {robot.name!r} has no closed-form IK (the built-ins planar-2r and "
                         "puma560 have one)")
    return robot.closed_form(robot, desired)
