"""Continuation: individuals that follow one IK branch along the task, by damped least squares on FK.

The CGA is good at choosing among branches and trading clearance against
smoothness, poor at fine-tuning many coupled joints onto the path.  A memetic
seed does the fine-tuning: from a joint vector at knot 0, Levenberg–Marquardt
steps on FK (:mod:`cgaplan.model.dls`) converge it onto the task there; each next
knot starts from the previous two (a secant predictor) and is refined by a few
steps.  The result is chained IK, FK only, on the branch the start fell into:
vectorised over many individuals at once, knot by knot.

Every few knots are followed in turn and those between refined together, so
that a whole path costs a few dozen vectorised FK calls.  A path stops being
followed where a knot does not converge, or would step more than the problem's
``max_joint_step`` (a jump: the branch ends or turns back there); the rest of it
holds the last knot followed, which the GA then repairs.

The numpy code here is the reference.  Runs use its compiled twin
(:func:`cgaplan.model.dls_kernel.follow_rows`, ``kernel="numba"``), which follows each
start by itself, knot after knot, in a few microseconds a knot: numpy's overhead on
the small arrays of each step had made chained IK most of a seeded run's time.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Sequence

import numpy as np

from cgaplan.cga.offspring import START_WIDTH_KNOTS
from cgaplan.cga.operators import restore_start
from cgaplan.model.dls import damped_least_squares, residual_and_jacobian
from cgaplan.model.dls_kernel import FOLLOW_CHUNK, PROJECT_CHUNK, FollowArrays, follow_rows, project_rows
from cgaplan.model.problem import Problem
from cgaplan.model.robot import into_limits
from cgaplan.model.threads import run_rows

FIRST_ITERATIONS = 60  # knot 0 starts anywhere in the limits
NEXT_ITERATIONS = 8  # a later knot starts within a step of its solution
BATCH_ROWS = 256  # joint vectors refined at once between the knots followed in turn (bounds the memory)
STRIDE = 4  # knots followed in turn are this far apart; those between are refined all at once
SEED_PRECISION_FRACTION = 1e-6  # what seeding asks: 1 nm for a tolerance of 1 mm
PRECISION_FRACTION = 1e-9  # converged: the residual (L1, metres) below this share of the tolerance (1e-12 m for 1 mm)
DAMPING_START = 1e-3  # Levenberg–Marquardt lambda, in the residual's metres
DAMPING_RANGE = (1e-9, 1e3)
DAMPING = (DAMPING_START, *DAMPING_RANGE)  # as the compiled loop takes them


def limited_step(q: np.ndarray, jac: np.ndarray, r: np.ndarray, damping: np.ndarray, lo: np.ndarray,
                 hi: np.ndarray) -> np.ndarray:
    """The damped least-squares step (n, M) with the joints that sit on a limit and would step past
    it left out (their Jacobian columns zeroed, the step solved again), so that the other joints
    do the work instead of the clip undoing it.

    >>> jac = np.array([[[1.0, 1.0]]])   # x = q1 + q2, q1 already at its upper limit 0
    >>> limited_step(np.zeros((1, 2)), jac, np.array([[1.0]]), np.zeros(1), np.full(2, -1.0), np.array([0.0, 1.0]))
    array([[0., 1.]])
    """
    step = damped_least_squares(jac, r, damping)
    blocked = ((q <= lo) & (step < 0)) | ((q >= hi) & (step > 0))
    if not blocked.any():
        return step
    return damped_least_squares(np.where(blocked[:, None, :], 0.0, jac), r, damping)


def converge(problem: Problem, q: np.ndarray, knots, iterations: int, precision_m: float,
             within_limits: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Joint vectors ``q`` (n, M) refined onto the task at ``knots`` (one, or one each):
    ``(q, converged (n,))``.

    Each row takes damped least-squares steps (the task Jacobian in closed form,
    :func:`cgaplan.model.dls.analytic_jacobian`) and keeps a step only when it lowers the
    residual's L1 norm (its lambda falls after a kept step and rises after a refused
    one), until that norm is at most ``precision_m`` or the ``iterations`` are spent.
    ``within_limits``: the steps are kept inside the joint limits (:func:`limited_step`,
    then clipped); otherwise they are free.  The compiled twin of this loop runs inside
    :func:`cgaplan.model.dls_kernel.follow_rows`.

    >>> from cgaplan.model.robot import planar_2r
    >>> p = Problem("p", planar_2r(), np.array([[0.5, 0.5, 0.0]]), (0, 1), np.zeros((0, 3)), [])
    >>> q, ok = converge(p, np.array([[0.3, 1.2], [-0.5, -1.2]]), 0, 30, 1e-12)
    >>> ok.tolist(), (q.round(9) + 0.0).tolist()   # the elbow-up and elbow-down solutions
    ([True, True], [[0.0, 1.570796327], [1.570796327, -1.570796327]])
    """
    free = np.full(problem.n_joints, np.inf)
    lo, hi = (problem.limits[:, 0], problem.limits[:, 1]) if within_limits else (-free, free)
    q = np.clip(np.array(q, dtype=float), lo, hi)
    knots = np.broadcast_to(np.asarray(knots), (len(q),))
    r, jac = residual_and_jacobian(problem, q, knots, analytic=True)
    err = np.abs(r).sum(axis=-1)
    lam = np.full(len(q), DAMPING_START)
    for _ in range(iterations):
        active = np.flatnonzero(err > precision_m)
        if not active.size:
            break
        step = limited_step(q[active], jac[active], r[active], lam[active], lo, hi)
        trial = np.clip(q[active] + step, lo, hi)
        r_t, jac_t = residual_and_jacobian(problem, trial, knots[active], analytic=True)
        err_t = np.abs(r_t).sum(axis=-1)
        better = err_t < err[active]
        kept = active[better]
        q[kept], r[kept], jac[kept], err[kept] = trial[better], r_t[better], jac_t[better], err_t[better]
        lam[active] = np.clip(np.where(better, lam[active] * 0.3, lam[active] * 10.0), *DAMPING_RANGE)
    return q, err <= precision_m


def projected(problem: Problem, q_rad: np.ndarray, knots: np.ndarray, frozen: np.ndarray, iterations: int,
              precision_m: float, damping: tuple[float, float, float],
              compiled: FollowArrays | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Configurations ``(K, M)`` taken onto the task, each at its knot ``knots`` (K,), by the compiled
    Levenberg–Marquardt loop (:func:`cgaplan.model.dls_kernel.project_rows`) over the kernel threads,
    the ``frozen`` joints (M,) left where they are: ``(q, E(i), steps tried)``, each row's.  The
    redundancy stage's projection and the polish call it (their numpy references are
    :func:`cgaplan.planner.redundancy.project_to_task` and :func:`cgaplan.planner.polish.polish_path`
    with ``kernel="numpy"``), and so does the warm-up, with the same argument types.

    ``compiled``: the problem's arrays in the kernel's layout (built here if not given)."""
    arrays = FollowArrays(problem) if compiled is None else compiled
    q_in = np.ascontiguousarray(q_rad, dtype=float)
    lo, hi = problem.limits[:, 0], problem.limits[:, 1]
    out_q, out_err, out_tries = np.empty_like(q_in), np.empty(len(q_in)), np.empty(len(q_in), dtype=np.int64)
    run_rows(project_rows, len(q_in), PROJECT_CHUNK, q_in, np.ascontiguousarray(knots, dtype=np.int64),
             np.ascontiguousarray(frozen, dtype=np.bool_), int(iterations), float(precision_m),
             tuple(float(d) for d in damping), np.ascontiguousarray(lo), np.ascontiguousarray(hi), arrays.task,
             out_q, out_err, out_tries)
    return out_q, out_err, out_tries


@dataclass(frozen=True, eq=False)
class Followed:
    """Joint paths followed along the task from their knot 0, one per start."""

    joint_path_rad: np.ndarray  # (n, M, N_k): each holds its last knot followed to the end
    knots_followed: np.ndarray  # (n,) how many knots, from knot 0, are on the task (0: knot 0 did not converge)


def stride_knots(n_knots: int, stride: int) -> np.ndarray:
    """The knots followed in turn: every ``stride``-th, and the last.

    >>> stride_knots(10, 4).tolist(), stride_knots(9, 4).tolist(), stride_knots(1, 4).tolist()
    ([0, 4, 8, 9], [0, 4, 8], [0])
    """
    return np.unique(np.r_[np.arange(0, n_knots, stride), n_knots - 1])


def first_failure(ok: np.ndarray) -> np.ndarray:
    """Per row of ``ok`` (n, K), the index of its first False, or K where there is none.

    >>> first_failure(np.array([[True, False, True], [True, True, True], [False, True, True]])).tolist()
    [1, 3, 0]
    """
    return np.where(ok.all(axis=-1), ok.shape[-1], np.argmin(ok, axis=-1))


def follow(problem: Problem, q_start: np.ndarray, max_joint_step_rad: float, stride: int = STRIDE,
           precision_m: float | None = None, first_iterations: int = FIRST_ITERATIONS,
           next_iterations: int = NEXT_ITERATIONS, kernel: str = "numba",
           compiled: FollowArrays | None = None) -> Followed:
    """Chained IK from joint vectors ``q_start`` (n, M), up to the first knot that does not
    converge or that steps more than ``max_joint_step_rad`` in some joint from the one before.

    Knot 0 is converged from the starts free of the limits, then turned by whole turns
    into them (a start whose solution does not fit is not followed): clipped steps from a
    start anywhere in the limits end on a limit far more often than on the task.  Every
    ``stride``-th knot (:func:`stride_knots`) is then converged in turn from the secant
    prediction of the two before it; the knots between start from the joint-space
    interpolation of their neighbours and are refined all at once.  Where a knot followed in
    turn fails, the path stops at the one before it, up to ``stride - 1`` knots earlier than
    following every knot would (the GA carries it on from there).  A knot is on the task when
    its residual's L1 norm is at most ``precision_m`` (default: :data:`PRECISION_FRACTION` of
    the tolerance).

    ``kernel``: ``"numpy"``, this numpy reference; ``"numba"``, its compiled twin
    (:func:`cgaplan.model.dls_kernel.follow_rows`, equal to rounding), which follows each
    start by itself (they are independent), on the problem's arrays ``compiled`` (built here
    if not given), over the kernel threads.
    """
    n, m = q_start.shape
    n_k, lim = problem.n_knots, problem.limits
    precision_m = PRECISION_FRACTION * problem.tolerance if precision_m is None else precision_m
    if kernel == "numba":
        # each start is followed by itself, so the compiled twin follows them one at a time
        arrays = FollowArrays(problem) if compiled is None else compiled
        path = np.empty((n, m, n_k))
        count = np.empty(n, dtype=np.int64)
        run_rows(follow_rows, n, FOLLOW_CHUNK, np.ascontiguousarray(q_start, dtype=float), stride_knots(n_k, stride),
                 float(max_joint_step_rad), int(first_iterations), int(next_iterations), float(precision_m),
                 np.ascontiguousarray(lim[:, 0]), np.ascontiguousarray(lim[:, 1]), DAMPING, arrays.task, path, count)
        return Followed(path, count)
    free, ok = converge(problem, q_start, 0, first_iterations, precision_m, within_limits=False)
    prev = into_limits(free, lim)
    ok &= ((prev >= lim[:, 0]) & (prev <= lim[:, 1])).all(axis=-1)
    coarse = stride_knots(n_k, stride)
    at = np.repeat(prev[:, :, None], len(coarse), axis=2)  # the coarse knots' joints, held past the last reached
    reached = ok.astype(int)  # coarse knots reached
    before = prev.copy()
    alive = np.flatnonzero(ok)
    for j in range(1, len(coarse)):
        if not alive.size:
            break
        gap = coarse[j] - coarse[j - 1]
        ratio = gap / (coarse[j - 1] - coarse[j - 2]) if j > 1 else 0.0  # the last gap may be shorter
        guess = prev[alive] + ratio * (prev[alive] - before[alive])
        q_j, converged = converge(problem, guess, int(coarse[j]), next_iterations, precision_m)
        good = converged & (np.abs(q_j - prev[alive]).max(axis=-1) <= gap * max_joint_step_rad)
        alive = alive[good]
        before[alive] = prev[alive]
        prev[alive] = q_j[good]
        at[alive, :, j:] = q_j[good][:, :, None]
        reached[alive] += 1
    seg = np.clip(np.searchsorted(coarse, np.arange(n_k), side="right") - 1, 0, max(len(coarse) - 2, 0))
    nxt = np.minimum(seg + 1, len(coarse) - 1)
    w = (np.arange(n_k) - coarse[seg]) / np.maximum(coarse[nxt] - coarse[seg], 1)
    path = at[:, :, seg] * (1.0 - w) + at[:, :, nxt] * w
    last = coarse[np.maximum(reached - 1, 0)]  # each start's last coarse knot reached
    on = (np.arange(n_k) <= last[:, None]) & ok[:, None]
    between = on & ~np.isin(np.arange(n_k), coarse)
    rows, knots = np.nonzero(between)
    # in batches: the arrays of frames and Jacobians grow with the rows
    for first in range(0, rows.size, BATCH_ROWS):
        r_p, k_p = rows[first:first + BATCH_ROWS], knots[first:first + BATCH_ROWS]
        q_b, converged_b = converge(problem, path[r_p, :, k_p], k_p, next_iterations, precision_m)
        path[r_p, :, k_p] = q_b
        on[r_p[~converged_b], k_p[~converged_b]] = False
    on[:, 1:] &= np.abs(np.diff(path, axis=2)).max(axis=1) <= max_joint_step_rad
    count = first_failure(on)
    held = np.arange(n_k) >= np.maximum(count, 1)[:, None]
    path = np.where(held[:, None, :], path[np.arange(n), :, np.maximum(count - 1, 0)][:, :, None], path)
    return Followed(path, count)


@dataclass(frozen=True, eq=False)
class Continuation:
    """Seeds a share of fresh individuals with followed paths (:func:`follow`)."""

    problem: Problem
    share: float  # of each block seeded, in [0, 1]
    kernel: str = "numba"  # chained IK's loop compiled, or its numpy reference

    @cached_property
    def arrays(self) -> FollowArrays | None:
        """The problem in the compiled loop's layout, built once for the run."""
        return FollowArrays(self.problem) if self.kernel == "numba" else None

    def seed(self, pop: np.ndarray, blocks: Sequence[tuple[int, int]]) -> np.ndarray:
        """Write into ``pop`` (N_p, M, N_k), in place of the first ``round(share * size)`` individuals
        of each block ``[start, stop)``, the paths followed from their own knot 0 (an anchor draw),
        where knot 0 converged; all blocks in one batch.

        Returns the rows followed to the last knot: each lies on one whole branch, whichever
        its start fell into, and several of one block may lie on different branches (the
        islands offer every one that is a solution, not only the block's leader)."""
        rows = np.concatenate([np.arange(a, a + int(round(self.share * (b - a)))) for a, b in blocks]
                              + [np.zeros(0, dtype=int)])
        if not rows.size:
            return rows
        f = follow(self.problem, pop[rows, :, 0], self.problem.max_joint_step, precision_m=self.precision_m,
                   kernel=self.kernel, compiled=self.arrays)
        took = f.knots_followed > 0
        paths = f.joint_path_rad[took]
        if self.problem.start is not None:
            # knot 0 belongs to the robot, not to the search: a seed converged beside the start is
            # pulled back to it as every other individual is (a start off the path stays off it)
            paths = restore_start(paths, np.asarray(self.problem.start), self.problem.limits, START_WIDTH_KNOTS)
        pop[rows[took]] = paths
        return rows[f.knots_followed == self.problem.n_knots]

    @property
    def precision_m(self) -> float:
        """How close a seed's knots come to the task: far below the tolerance, which is all the GA
        and the polish need of them (a tighter one only costs iterations)."""
        return SEED_PRECISION_FRACTION * self.problem.tolerance


def make_continuation(problem: Problem, share: float, kernel: str = "numba") -> Continuation | None:
    """The run's continuation seeding, or None where the share is 0 (the engine then runs as before it)."""
    return Continuation(problem, share, kernel) if share > 0 else None
