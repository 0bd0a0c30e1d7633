"""Path points no joint configuration can reach: certain infeasibility, found before any generation.

Only sound bounds are used, so a point flagged here cannot be tracked within
tolerance whatever the joint angles and whatever the limits:

* Every robot is the chain ``C_0 Rz(q_1) C_1 ... Rz(q_M) C_M``
  (:class:`~cgaplan.model.robot.SerialChain`), the tracked point a constant
  vector ``v`` in the frame after its joint ``j``.  A joint turns about an axis
  through its frame's origin, so the origin of the first joint frame, ``t(C_0)``,
  never moves (the *anchor*), and the tracked point is the anchor plus the
  rotated translations of ``C_1 .. C_{j-1}`` and ``v``: vectors whose lengths are
  constant whatever the angles.  For D-H rows these are the rows' offsets, each
  of length ``sqrt(a^2 + d^2)``, grouped by the joints between them, and the
  tool offset.
* By the triangle inequality the tracked point's distance from the anchor lies
  in ``[max(0, 2 l_max - sum l), sum l]``.
* E(i) (eq. 13) is the L1 norm over the tracked coordinates, never below their
  Euclidean distance; a desired point farther than the tolerance outside that
  interval can therefore not be within tolerance.  When only some of x, y, z are
  tracked the projected distance can be anything up to the 3-D one, so only the
  outer bound holds there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from cgaplan.model.problem import Problem
from cgaplan.model.robot import Robot


@dataclass(frozen=True)
class ReachViolation:
    """A desired path point outside the arm's reach: 0-based ``knot``, its distance from the
    anchor (the first joint's origin) in the tracked coordinates, and the bound it breaks
    (``outer``: beyond the longest reach; ``inner``: inside the hollow no configuration enters)."""

    knot: int
    distance_m: float
    reach_m: float
    kind: Literal["outer", "inner"]


def tracked_point_steps_m(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """The anchor (the fixed origin of the first joint frame, world coordinates) and the constant
    lengths of the steps from it to the tracked point (see the module).

    A tracked point fixed to the world (attached before any joint) is its own anchor, with no steps.

    >>> from cgaplan.model.robot import planar_2r, puma560
    >>> anchor, steps = tracked_point_steps_m(planar_2r(0.5, 0.2))
    >>> anchor.tolist(), steps.tolist()
    ([0.0, 0.0, 0.0], [0.5, 0.2])
    >>> tracked_point_steps_m(puma560())[1].round(5).tolist()   # joints 1-2, 2-3, 3 to the wrist
    [0.0, 0.4318, 0.45847]

    (Table 3: a2 = 0.4318 between joints 2 and 3; |(a3, d4, d3)| = |(0.02032, 0.43307, 0.14909)|
    from joint 3 to the wrist centre.)
    """
    chain = robot.chain
    tracked = chain.points[-1]
    vector = np.asarray(tracked.vector_m, dtype=float)
    if tracked.joint == 0:
        return vector, np.zeros(0)
    consts = chain.constants_array()
    between = np.linalg.norm(consts[1:tracked.joint, :3, 3], axis=1)
    return consts[0, :3, 3].copy(), np.append(between, np.linalg.norm(vector))


def reach_interval_m(lengths_m: np.ndarray) -> tuple[float, float]:
    """Distances from the base a chain of these link lengths can put its tip at, by the triangle
    inequality: ``(max(0, 2 l_max - sum l), sum l)``.

    >>> [round(r, 12) for r in reach_interval_m(np.array([0.5, 0.2]))]   # a ring from 0.3 to 0.7 m
    [0.3, 0.7]
    >>> reach_interval_m(np.array([0.5, 0.5]))
    (0.0, 1.0)
    """
    total = float(np.sum(lengths_m))
    longest = float(np.max(lengths_m, initial=0.0))
    return max(0.0, 2.0 * longest - total), total


def unreachable_points(problem: Problem) -> list[ReachViolation]:
    """Every desired point farther than the tolerance outside the reach interval (see the module).

    The distance is measured from the anchor (for a D-H robot, the base point or the
    first joint's origin) in the tracked coordinates; the inner bound is checked only
    when x, y and z are all tracked.
    """
    anchor, steps = tracked_point_steps_m(problem.robot)
    inner, outer = reach_interval_m(steps)
    task = list(problem.task)
    dist = np.linalg.norm(problem.desired[:, task] - anchor[task], axis=1)
    tol = problem.tolerance
    out = [ReachViolation(int(k), float(dist[k]), outer, "outer")
           for k in np.flatnonzero(dist > outer + tol)]
    if len(set(task)) == 3:
        out += [ReachViolation(int(k), float(dist[k]), inner, "inner")
                for k in np.flatnonzero(dist < inner - tol)]
    return sorted(out, key=lambda v: v.knot)
