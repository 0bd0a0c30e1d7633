"""Continuity of a joint path: knot-to-knot steps that no joint can follow; its joint travel and roughness; the
redundancy stage's step test and least-travel programme over sampled nodes (numpy references, compiled twins).

A step is the difference of the angles the robot is commanded at two
consecutive knots, never the wrapped one: a joint with a range beyond 2 pi
that goes from -3.7 to 2.6 rad turns almost a full turn, even though both
angles are nearly the same pose.  Wrapping is only right when a whole branch is
shifted by 2 pi k to fit the limits (:func:`cgaplan.analysis.ik.fit_limits`).
"""

from __future__ import annotations

import numpy as np
from numba import njit


def joint_steps(pop: np.ndarray) -> np.ndarray:
    """Largest joint step between consecutive knots, ``(..., N_k - 1)`` from ``(..., M, N_k)``.

    >>> joint_steps(np.array([[0.0, 0.1, 2.0], [0.0, -0.3, -0.3]])).round(6).tolist()
    [0.3, 1.9]
    """
    return np.abs(np.diff(pop, axis=-1)).max(axis=-2)


def jump_counts(pop: np.ndarray, max_step: float) -> np.ndarray:
    """Number of knot-to-knot steps in which some joint moves more than ``max_step`` (numpy reference).

    >>> jump_counts(np.array([[[0.0, 0.1, 2.0, 2.1]]]), 0.5).tolist()
    [1]
    >>> jump_counts(np.array([[[-3.1, 3.1]]]), 0.5).tolist()   # a full turn is a jump
    [1]
    """
    return (joint_steps(pop) > max_step).sum(axis=-1)


def joint_travel(joint_path_rad: np.ndarray) -> float:
    """Total joint travel ``sum_i sum_h |q_h(i+1) - q_h(i)|`` of a path ``(N_k, M)``, radians.

    >>> joint_travel(np.array([[0.0, 0.0], [0.1, -0.2], [0.3, -0.2]]))
    0.5
    """
    return float(np.abs(np.diff(np.asarray(joint_path_rad, dtype=float), axis=0)).sum())


def roughness(joint_path_rad: np.ndarray) -> float:
    """Sum of squared second differences of a path ``(N_k, M)``, rad^2: what "smoothest" ranks by
    once the joint travel is equal (accelerations, for knots at equal times).

    >>> roughness(np.array([[0.0], [0.1], [0.2]])), roughness(np.array([[0.0], [0.2], [0.2]]))
    (0.0, 0.04000000000000001)
    """
    return float((np.diff(np.asarray(joint_path_rad, dtype=float), n=2, axis=0) ** 2).sum())


@njit(cache=True, nogil=True)
def jump_counts_fused(pop, max_step):
    """:func:`jump_counts`, compiled (it runs on every evaluation).  One thread: it reads each
    angle once, far less work than a thread costs to start, and ``parallel=True`` would cost
    seconds of compile on a cold cache."""
    n_p, m, n_k = pop.shape
    out = np.zeros(n_p, dtype=np.int64)
    for p in range(n_p):
        cnt = 0
        for i in range(n_k - 1):
            big = False
            for h in range(m):
                if abs(pop[p, h, i + 1] - pop[p, h, i]) > max_step:
                    big = True
            if big:
                cnt += 1
        out[p] = cnt
    return out


def steps_within(q_rad: np.ndarray, max_step_rad) -> np.ndarray:
    """``ok[k, i, j]``: node ``i`` at knot ``k + 1`` and node ``j`` at knot ``k`` of samples ``(S, N_k, M)``
    differ by at most ``max_step_rad`` (one for all joints, or one each) in every joint:
    ``(N_k - 1, S, S)`` (numpy reference of :func:`steps_within_fused`).

    >>> q = np.array([[[0.0], [0.4]], [[0.1], [1.0]]])
    >>> steps_within(q, 0.5)[0].tolist()   # 0.4 is within 0.5 of both 0.0 and 0.1; 1.0 of neither
    [[True, True], [False, False]]
    """
    a, b = q_rad[:, 1:], q_rad[:, :-1]
    return (np.abs(np.swapaxes(a, 0, 1)[:, :, None] - np.swapaxes(b, 0, 1)[:, None, :]) <= max_step_rad).all(axis=-1)


@njit(cache=True, nogil=True)
def steps_within_fused(q_rad, max_step_rad):
    """:func:`steps_within`, compiled, with one limit per joint ``max_step_rad`` (M,): the redundancy
    stage asks it of hundreds of self-motion samples a knot, (N_k - 1) S^2 pairs.  Each knot's
    joints are copied out joint by joint (M, S), and each node's test runs joint by joint over
    every node of the knot before, without branches: a loop the compiler vectorises (a loop that
    stopped at the first joint out of reach mispredicted a branch on every other pair)."""
    s, n_k, m = q_rad.shape
    ok = np.empty((max(n_k - 1, 0), s, s), dtype=np.bool_)
    before = np.empty((m, s))
    for k in range(n_k - 1):
        for h in range(m):
            for j in range(s):
                before[h, j] = q_rad[j, k, h]
        for i in range(s):
            row = ok[k, i]
            # "within" as a comparison that a NaN (a node off the task) never passes
            a, step = q_rad[i, k + 1, 0], max_step_rad[0]
            for j in range(s):
                row[j] = abs(a - before[0, j]) <= step
            for h in range(1, m):
                a, step = q_rad[i, k + 1, h], max_step_rad[h]
                for j in range(s):
                    row[j] &= abs(a - before[h, j]) <= step
    return ok


def least_travel_costs(q_rad: np.ndarray, allowed: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The least-travel programme over node paths (numpy reference of :func:`least_travel_costs_fused`):
    for each set of ``allowed`` nodes ``(F, S, N_k)`` of samples ``q_rad`` ``(S, N_k, M)``, steps
    ``ok`` ``(N_k - 1, S, S)`` (:func:`steps_within`), the least L1 joint travel reaching each node at
    the last knot ``(F, S)`` (inf: none) and each node's predecessor ``(F, N_k, S)``.

    Ties go to the lowest-numbered predecessor.

    >>> q = np.array([[[0.0], [0.0]], [[1.0], [0.2]]])
    >>> cost, back = least_travel_costs(q, np.ones((1, 2, 2), dtype=bool), np.ones((1, 2, 2), dtype=bool))
    >>> cost.tolist(), back[0, 1].tolist()
    ([[0.0, 0.2]], [0, 0])
    """
    n_f, s, n_k = allowed.shape
    cost = np.where(allowed[:, :, 0], 0.0, np.inf)
    back = np.zeros((n_f, n_k, s), dtype=np.int64)
    move, d = np.empty((s, s)), np.empty((s, s))
    for k in range(1, n_k):
        # every node's L1 step from every node of the knot before, one joint at a time, in joint order
        a, b = q_rad[:, k], q_rad[:, k - 1]
        np.abs(np.subtract(a[:, :1], b[:, 0][None, :], out=move), out=move)
        for h in range(1, q_rad.shape[2]):
            np.abs(np.subtract(a[:, h][:, None], b[:, h][None, :], out=d), out=d)
            move += d
        np.copyto(move, np.inf, where=~ok[k - 1])
        for f in range(n_f):
            rows = np.flatnonzero(allowed[f, :, k])
            reached = np.full(s, np.inf)
            if rows.size and np.isfinite(cost[f]).any():
                total = cost[f][None, :] + move[rows]
                best = np.argmin(total, axis=1)
                reached[rows] = total[np.arange(rows.size), best]
                back[f, k, rows] = best
            cost[f] = reached
    return cost, back


@njit(cache=True, nogil=True)
def least_travel_costs_fused(q_rad, allowed, ok):
    """:func:`least_travel_costs`, compiled: the same sums in the same order (so the same bits), each
    step's travel worked out once for all the sets.  The knot before's joints are copied out joint
    by joint (M, S); the steps ``ok`` allows into each node, a small share of the S, are listed
    in order without a branch, and only their travel is summed and compared (ties go to the
    lowest-numbered predecessor, as before)."""
    n_f, s, n_k = allowed.shape
    m = q_rad.shape[2]
    cost = np.empty((n_f, s))
    for f in range(n_f):
        for i in range(s):
            cost[f, i] = 0.0 if allowed[f, i, 0] else np.inf
    back = np.zeros((n_f, n_k, s), dtype=np.int64)
    new = np.empty((n_f, s))
    before = np.empty((m, s))
    move = np.empty(s)
    came = np.empty(s, dtype=np.int64)
    for k in range(1, n_k):
        for h in range(m):
            for j in range(s):
                before[h, j] = q_rad[j, k - 1, h]
        for i in range(s):
            # the nodes a step may come from, in order, listed without a branch, and the travel from each
            steps = ok[k - 1, i]
            n_from = 0
            for j in range(s):
                came[n_from] = j
                n_from += steps[j]
            for t in range(n_from):
                move[t] = abs(q_rad[i, k, 0] - before[0, came[t]])
            for h in range(1, m):
                a = q_rad[i, k, h]
                for t in range(n_from):
                    move[t] += abs(a - before[h, came[t]])
            for f in range(n_f):
                if not allowed[f, i, k]:
                    new[f, i] = np.inf
                    continue
                best = np.inf
                arg = 0
                for t in range(n_from):
                    total = cost[f, came[t]] + move[t]
                    if total < best:
                        best = total
                        arg = came[t]
                new[f, i] = best
                back[f, k, i] = arg
        # swapped, not copied: an array assignment compiles numba's shape-mismatch message, seconds of it
        cost, new = new, cost
    return cost, back
