"""Path points no joint configuration can reach: certain infeasibility, found before any generation.

Only sound bounds are used, so a point flagged here cannot be tracked within
tolerance whatever the joint angles and whatever the limits:

* Consecutive chain points of a D-H chain are a constant distance apart.  The
  translation a row adds is ``(a cos theta, a sin theta, d)`` (standard) or
  ``(a, -d sin alpha, d cos alpha)`` (modified), both of length
  ``sqrt(a^2 + d^2)`` for every ``theta``; the tool offset adds ``|tool|``.
* The tool point is the base point plus the sum of these vectors, so by the
  triangle inequality its distance from the base lies in
  ``[max(0, 2 l_max - sum l), sum l]``.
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
    base point in the tracked coordinates, and the bound it breaks (``outer``: beyond the
    longest reach; ``inner``: inside the hollow no configuration enters)."""

    knot: int
    distance_m: float
    reach_m: float
    kind: Literal["outer", "inner"]


def link_lengths_m(robot: Robot) -> np.ndarray:
    """The constant distances between consecutive chain points: ``sqrt(a^2 + d^2)`` for each row
    that moves the origin, then ``|tool|`` when there is a tool.

    >>> from cgaplan.model.robot import puma560
    >>> link_lengths_m(puma560()).round(5).tolist()   # sqrt(0.4318^2 + 0.14909^2), sqrt(0.02032^2 + 0.43307^2)
    [0.45681, 0.43355]
    """
    rows = [np.hypot(row.a, row.d) for row in robot.rows if row.a != 0.0 or row.d != 0.0]
    tool = [float(np.linalg.norm(robot.tool))] if robot.has_tool else []
    return np.array(rows + tool, dtype=float)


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

    The distance is measured from the base point in the tracked coordinates; the inner
    bound is checked only when x, y and z are all tracked.
    """
    inner, outer = reach_interval_m(link_lengths_m(problem.robot))
    task = list(problem.task)
    base = np.asarray(problem.robot.base, dtype=float)[task]
    dist = np.linalg.norm(problem.desired[:, task] - base, axis=1)
    tol = problem.tolerance
    out = [ReachViolation(int(k), float(dist[k]), outer, "outer")
           for k in np.flatnonzero(dist > outer + tol)]
    if len(set(task)) == 3:
        out += [ReachViolation(int(k), float(dist[k]), inner, "inner")
                for k in np.flatnonzero(dist < inner - tol)]
    return sorted(out, key=lambda v: v.knot)
