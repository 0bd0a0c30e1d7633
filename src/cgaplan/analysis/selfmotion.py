"""Exhaustive ground truth for a planar 3R arm tracking x-y: the best D_minAll of any path.

A planar 3R arm whose tool tracks a point has one spare degree of freedom, the
end-link angle ``phi = q1 + q2 + q3``.  At every knot we lay ``phi`` on a fine
grid, solve the 2R that reaches the wrist point ``p - l3 (cos phi, sin phi)`` in
closed form (both elbows, :func:`cgaplan.analysis.ik.ik_2r`), apply the joint
limits, and take each configuration's clearance with cgaplan's own eq. 10 on the
robot's link capsules.  A max-min dynamic programme over the knots, with the
step limit ``|q_{k+1} - q_k| <= max_joint_step`` on commanded angles (no
wrapping), then gives the best D_minAll of any feasible path on the grid, and
the path.  The planner never calls this; the tests and benchmarks do.

Resolution: the grid optimum is attained by a real path, so it is a lower bound
of the true optimum; it lies below it by at most the largest change of a knot's
clearance between neighbouring grid values (``resolution_m``, measured on the
grid at the optimum's nodes), apart from paths the grid cannot follow within the
step limit.  For 720 values (0.5 degree) that is about a millimetre on the cases
of benchmarks/redundancy.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cgaplan.analysis.ik import ik_2r
from cgaplan.model.problem import Problem
from cgaplan.objective.reference import knot_clearance


def into_limits(angle_rad: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The representative ``angle + 2 pi k`` at or above ``lo``; NaN where it lies above ``hi``.

    For a range wider than 2 pi this keeps the lowest representative only.

    >>> into_limits(np.array([3.5, -0.5]), np.array([-np.pi, 0.0]), np.array([np.pi, 1.0])).round(4).tolist()
    [-2.7832, nan]
    """
    a = lo + np.mod(np.asarray(angle_rad, dtype=float) - lo, 2 * np.pi)
    return np.where(a <= hi + 1e-12, a, np.nan)


def planar_3r_configurations(problem: Problem, n_phi: int = 720) -> np.ndarray:
    """Every grid configuration at every knot: ``(N_k, 2 n_phi, 3)``, NaN where unreachable or outside the limits.

    Columns ``0 .. n_phi-1`` are elbow ``+1``, the rest elbow ``-1``; ``phi`` runs over
    ``-pi + 2 pi j / n_phi``.  The robot must be three standard D-H rows with only ``a``
    (a planar 3R in the x-y plane, base at the origin, no tool offset).
    """
    rows = problem.robot.dh_rows()
    if (len(rows) != 3 or problem.robot.convention != "standard" or problem.robot.has_tool
            or any(r.alpha or r.d or r.offset or not r.is_joint for r in rows) or any(problem.robot.base)):
        raise ValueError("robot: the oracle needs a planar 3R (three standard D-H rows with only 'a')")
    l1, l2, l3 = (r.a for r in rows)
    phi = -np.pi + 2 * np.pi * np.arange(n_phi) / n_phi
    x = problem.desired[:, 0, None] - l3 * np.cos(phi)
    y = problem.desired[:, 1, None] - l3 * np.sin(phi)
    lim = problem.limits
    out = []
    for elbow in (+1, -1):
        t1, t2 = ik_2r(x, y, l1, l2, elbow)
        q = np.stack([t1, t2, phi - t1 - t2], axis=-1)
        out.append(into_limits(q, lim[:, 0], lim[:, 1]))
    return np.concatenate(out, axis=1)


def configuration_clearance(problem: Problem, q_rad: np.ndarray) -> np.ndarray:
    """Least clearance over links and obstacles of every kind (and self pairs) of configurations
    ``(N_k, G, M)`` at their knots, as the objective counts it: ``(N_k, G)``.

    ``-inf`` where a configuration is NaN (no configuration there), ``inf`` without obstacles.
    """
    population = np.nan_to_num(np.transpose(q_rad, (1, 2, 0)))  # (G, M, N_k): one "path" per grid column
    c = knot_clearance(problem, population).T
    return np.where(np.isnan(q_rad).any(axis=-1), -np.inf, c)


def step_within(a_rad: np.ndarray, b_rad: np.ndarray, max_step_rad: float) -> np.ndarray:
    """Whether each node of ``a_rad`` (A, M) is within ``max_step_rad`` of each of ``b_rad`` (B, M) in every joint: (A, B).

    >>> step_within(np.array([[0.0, 0.0]]), np.array([[0.1, -0.2], [0.1, 0.6]]), 0.5).tolist()
    [[True, False]]
    """
    ok = np.ones((len(a_rad), len(b_rad)), dtype=bool)
    for h in range(a_rad.shape[1]):  # one joint at a time: no (A, B, M) temporary
        ok &= np.abs(a_rad[:, None, h] - b_rad[None, :, h]) <= max_step_rad
    return ok


def maxmin_path(q_rad: np.ndarray, clearance_m: np.ndarray, max_step_rad: float) -> tuple[float, np.ndarray]:
    """Max over paths of the min over knots of ``clearance_m``, one node per knot, steps within the limit.

    ``q_rad`` ``(N_k, G, M)`` nodes, ``clearance_m`` ``(N_k, G)`` (``-inf``: no node); consecutive
    nodes must differ by at most ``max_step_rad`` in every joint.  Returns the value and the
    chosen node per knot ``(N_k,)``; ``-inf`` and ``-1`` everywhere when no path exists.

    >>> q = np.array([[[0.0], [1.0]], [[0.1], [1.1]]])
    >>> maxmin_path(q, np.array([[0.3, 0.5], [0.4, 0.2]]), 0.5)
    (0.3, array([0, 0]))
    """
    n_k = q_rad.shape[0]
    value = clearance_m[0].astype(float)
    back = np.zeros(clearance_m.shape, dtype=np.int64)
    for k in range(1, n_k):
        # only nodes that exist and are reached: the pairwise step test is the whole cost
        here = np.flatnonzero(clearance_m[k] > -np.inf)
        there = np.flatnonzero(value > -np.inf)
        new = np.full(clearance_m.shape[1], -np.inf)
        if here.size and there.size:
            near = step_within(q_rad[k, here], q_rad[k - 1, there], max_step_rad)
            reach = np.where(near, value[there][None, :], -np.inf)
            pick = np.argmax(reach, axis=1)
            back[k, here] = there[pick]
            new[here] = np.minimum(clearance_m[k, here], reach[np.arange(here.size), pick])
        value = new
    end = int(np.argmax(value))
    if not np.isfinite(value[end]) and value[end] < 0:
        return -np.inf, np.full(n_k, -1)
    nodes = np.empty(n_k, dtype=np.int64)
    nodes[-1] = end
    for k in range(n_k - 1, 0, -1):
        nodes[k - 1] = back[k, nodes[k]]
    return float(value[end]), nodes


@dataclass(frozen=True)
class SelfMotionOptimum:
    """The oracle's answer: the best D_minAll on the grid, its joint path, and the grid's resolution."""

    dmin_all_m: float
    joint_path_rad: np.ndarray  # (N_k, 3)
    resolution_m: float  # the true optimum lies about this far above dmin_all_m at most
    n_phi: int


def planar_3r_optimum(problem: Problem, n_phi: int = 720) -> SelfMotionOptimum:
    """The exhaustive optimum of D_minAll over step-limited paths of a planar 3R (see the module docstring)."""
    q = planar_3r_configurations(problem, n_phi)
    c = configuration_clearance(problem, q)
    value, nodes = maxmin_path(q, c, problem.max_joint_step)
    if nodes[0] < 0:
        raise ValueError("problem: no step-limited path exists on the grid")
    # the clearance change to the neighbouring phi (same elbow) at the optimum's nodes: how much a
    # knot's best can hide between grid values there
    elbow, j = np.divmod(nodes, n_phi)
    knots = np.arange(q.shape[0])
    around = np.stack([c[knots, elbow * n_phi + (j + d) % n_phi] for d in (-1, 1)])
    with np.errstate(invalid="ignore"):  # a missing neighbour (-inf) bounds nothing
        gap = np.abs(around - c[knots, nodes])
    resolution = float(gap[np.isfinite(gap)].max(initial=0.0))
    path = q[np.arange(q.shape[0]), nodes]
    return SelfMotionOptimum(dmin_all_m=value, joint_path_rad=path, resolution_m=resolution, n_phi=n_phi)
