"""Spend the spare joints on clearance: when the arm has more joints than the task has coordinates.

Eq. 15 stops rewarding clearance beyond the safety distance, so among the
continuum of paths that track the task the CGA's are only a few.  This stage,
FK only (Jacobians from the FK frames, :func:`cgaplan.model.dls.analytic_jacobian`,
projections by the polish's damped least squares), works on that continuum
directly.  "The task" is its rows in :mod:`cgaplan.model.dls`: the tracked
coordinates, and for an axis task the two directions normal to the tool axis,
so an axis task's self-motion (the null space of those five rows on a six-joint
arm) is the spin about the axis:

1. sample each knot's self-motion from the CGA's solutions and from chained-IK
   paths out of random starts (every branch chained IK falls into, not only
   those the CGA kept): null-space steps of many sizes and directions,
   re-projected onto the task, re-projected random configurations, and walks
   along the self-motion from the most spread seeds; one step (one direction,
   one size) is shared by all knots of a sample, so samples form
   near-continuous strands;
2. a max-min dynamic programme over the knots on those samples, under the step
   limit (:func:`cgaplan.analysis.selfmotion.maxmin_path` is the same
   programme on the oracle's grid), lifts D_minAll to the best the samples hold;
3. a null-space ascent of the clearance at the bottleneck knots refines it;
4. a least-travel programme among the samples whose clearance stays within the
   slack of the best gives the smoothest path, then null-space smoothing;
5. the same programme under lower clearance floors, on the same samples, gives the
   rest of the front of clearance against joint travel (:func:`front_floors`): a few
   paths between the smoothest and the safety distance, and the least-travel one
   that is merely collision-free at the knots.  They are below the selection's slack
   by construction, so they are reported, never selected.

Joints that cannot move the tool stay at their first value.  Every result is a
candidate only: the caller assesses it by the one definition of valid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cgaplan.cga.config import IslandsConfig, RedundancyConfig
from cgaplan.cga.continuation import follow, projected
from cgaplan.cga.operators import curve_distance, distinct
from cgaplan.model.dls import damped_least_squares, residual_and_jacobian, tool_residual_and_jacobian
from cgaplan.model.dls_kernel import FollowArrays
from cgaplan.model.kinematics import tool_frame
from cgaplan.model.problem import Problem, is_redundant, task_dof  # noqa: F401  (re-exported: plan.py and tests ask here)
from cgaplan.objective import reference
from cgaplan.objective.continuity import least_travel_costs_fused, steps_within_fused
# one definition each, at the objective's layer (records.py reports the travel): re-exported for plan.py and tests
from cgaplan.objective.continuity import joint_travel, roughness  # noqa: F401
from cgaplan.objective.kernel import FastEvaluator
from cgaplan.planner.timing import arc_length_m, keeps_limits, limit_use_rule

_DEFAULTS = RedundancyConfig()  # the stage's parameters are the config's: one default each
# the labels of the stage's paths that the selection weighs (the rest of the front lies below its slack)
SELECTABLE = ("safest", "smoothest", "within-limits")
# seeds as close as the CGA's niches are one branch's same path: walking both would only double the cost
WALK_DISTINCT_RAD = IslandsConfig().niche_radius
PROJECTION_DAMPING = (1e-2, 1e-9, 1e3)  # Levenberg–Marquardt lambda of a projection: start, floor, ceiling


def task_error(problem: Problem, q_rad: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """E(i) of configurations ``(K, M)``, each at its knot ``knots`` (K,): eq. 13's deviation, plus the
    orientation term where the task tracks it (the objective's own functions, :mod:`cgaplan.objective.reference`)."""
    return task_error_of(problem, tool_frame(problem.robot, q_rad), knots)


def task_error_of(problem: Problem, frames: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """:func:`task_error` from the tool frames ``(K, 4, 4)`` of the configurations."""
    e = reference.point_deviation(problem.desired_task[knots], frames[..., list(problem.task), 3])
    if not problem.orientation.tracked:
        return e
    angle = reference.orientation_error(problem.orientation, frames[..., :3, :3], knots)
    return reference.knot_deviation(e, angle, problem.orientation_scale_m_per_rad)


def task_jacobian(problem: Problem, q_rad: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """The task's rows (tracked coordinates, and the orientation rows of an axis or a pose) of
    configurations ``(..., M)`` at ``knots``, differentiated by FK: ``(..., D, M)``
    (:func:`cgaplan.model.dls.residual_and_jacobian`, the one definition, from the FK frames:
    one FK call, not 2M + 1; no result this stage gives is pinned to the differences' bits)."""
    return residual_and_jacobian(problem, q_rad, knots, analytic=True)[1]


def clearance_slack(best_m: float, slack_m: float, slack_fraction: float) -> float:
    """How much D_minAll a path may give up below the best found, ``best_m``, for less joint travel:
    the smaller of ``slack_m`` and ``slack_fraction`` of the best (the one rule; the selection and
    the front's smoothest path both use it).

    >>> clearance_slack(0.3, 0.005, 0.02), clearance_slack(0.1, 0.005, 0.02), clearance_slack(0.02, 0.005, 0.02)
    (0.005, 0.002, 0.0004)
    """
    return min(slack_m, slack_fraction * max(best_m, 0.0))


def null_space_basis(jac: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Orthonormal basis of the task Jacobian's null space within the ``free`` joints: ``(..., M, M_free - N)``.

    ``jac`` is ``(..., N, M)``; frozen joints get zero rows.  The basis is the last
    right-singular vectors of ``J`` restricted to the free columns.

    >>> b = null_space_basis(np.array([[1.0, 0.0, 0.0]]), np.array([True, True, False]))
    >>> np.abs(b).round(12).tolist()
    [[0.0], [1.0], [0.0]]
    """
    n = jac.shape[-2]
    _, _, vt = np.linalg.svd(jac[..., free], full_matrices=True)
    basis = np.zeros(jac.shape[:-2] + (jac.shape[-1], int(free.sum()) - n))
    basis[..., free, :] = np.swapaxes(vt[..., n:, :], -1, -2)
    return basis


def align_bases(basis: np.ndarray) -> np.ndarray:
    """Null-space bases along the knots ``(..., N_k, M, D)`` rotated to follow one another (orthogonal Procrustes).

    SVD picks each knot's basis up to a rotation (or a sign): the same null-space
    coordinates would point anywhere from knot to knot.  Each knot's basis is turned
    by the rotation that brings it closest to the previous knot's.  The knots go in
    order; the leading axes (samples) are one batched SVD per knot.
    """
    out = basis.copy()
    for k in range(1, out.shape[-3]):
        u, _, vt = np.linalg.svd(np.swapaxes(out[..., k, :, :], -1, -2) @ out[..., k - 1, :, :])
        out[..., k, :, :] = out[..., k, :, :] @ (u @ vt)
    return out


def project_to_task(problem: Problem, q_rad: np.ndarray, knots: np.ndarray, free: np.ndarray,
                    iterations: int = 25, precision_m: float = 1e-10, kernel: str = "numba",
                    compiled: FollowArrays | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Damped least squares (as the polish does) taking configurations ``(K, M)`` onto the task at ``knots`` (K,),
    until each E(i) is at most ``precision_m`` or the ``iterations`` are spent.

    Frozen joints do not move; steps are clipped to the limits.  Returns the
    configurations and their E(i) (:func:`task_error`).

    ``kernel``: ``"numpy"``, this numpy reference; ``"numba"``, its compiled twin
    (:func:`cgaplan.model.dls_kernel.project_rows`, equal to rounding), one row at a time over
    the kernel threads, on the problem's arrays ``compiled`` (built here if not given): the
    stage projects thousands of configurations a few at a time, where numpy's overhead on
    each small product was most of its time.
    """
    knots = np.asarray(knots)
    lo, hi = problem.limits[:, 0], problem.limits[:, 1]
    if kernel == "numba":
        q, err, _ = projected(problem, q_rad, knots, ~np.asarray(free, dtype=bool), iterations, precision_m,
                              PROJECTION_DAMPING, compiled)
        return q, err
    q = np.clip(np.array(q_rad, dtype=float), lo, hi)
    # one FK call an iteration: a trial's frames give its E(i) and, if it is kept, the next step's
    # residual and Jacobian (a refused trial leaves the row's as they were)
    tool, r, jac = tool_residual_and_jacobian(problem, q, knots)
    err = task_error_of(problem, tool, knots)
    start, floor, ceiling = PROJECTION_DAMPING
    lam = np.full(len(q), start)
    for _ in range(iterations):
        active = np.flatnonzero(err > precision_m)
        if not active.size:
            break
        trial = np.clip(q[active] + damped_least_squares(jac[active] * free, r[active], lam[active]), lo, hi)
        tool_t, r_t, jac_t = tool_residual_and_jacobian(problem, trial, knots[active])
        new_err = task_error_of(problem, tool_t, knots[active])
        better = new_err < err[active]
        kept = active[better]
        q[kept], r[kept], jac[kept], err[kept] = trial[better], r_t[better], jac_t[better], new_err[better]
        lam[active] = np.clip(np.where(better, lam[active] * 0.3, lam[active] * 10.0), floor, ceiling)
    return q, err


def on_task_m(problem: Problem) -> float:
    """The E(i) at most which a configuration counts as on the task here: a thousandth of the
    tolerance, so that what the stage moves along is the task itself, not the tolerance band."""
    return problem.tolerance * 1e-3


def knot_clearance(problem: Problem, q_rad: np.ndarray) -> np.ndarray:
    """Least clearance of configurations ``(S, N_k, M)``, each at its knot, as the objective counts it (every
    obstacle kind, self pairs): ``(S, N_k)`` (inf: no obstacle)."""
    # the fused evaluation's own knot clearances (tested equal to the reference's): thousands of samples
    return FastEvaluator(problem)(np.swapaxes(q_rad, 1, 2)).knot_clearance


def steps_within(q_rad: np.ndarray, max_step_rad) -> np.ndarray:
    """``ok[k, i, j]``: node ``i`` at knot ``k + 1`` and node ``j`` at knot ``k`` of samples ``(S, N_k, M)``
    differ by at most ``max_step_rad`` (one for all joints, or one each) in every joint: ``(N_k - 1, S, S)``
    (:func:`cgaplan.objective.continuity.steps_within_fused`; NaN nodes, off the task, never are).

    >>> q = np.array([[[0.0], [0.4]], [[0.1], [1.0]]])
    >>> steps_within(q, 0.5)[0].tolist()   # 0.4 is within 0.5 of both 0.0 and 0.1; 1.0 of neither
    [[True, True], [False, False]]
    """
    step = np.ascontiguousarray(np.broadcast_to(np.asarray(max_step_rad, dtype=np.float64), q_rad.shape[-1:]))
    return steps_within_fused(np.ascontiguousarray(q_rad, dtype=np.float64), step)


def knot_step_limits(problem: Problem) -> np.ndarray | None:
    """Per joint, the most it may move from knot to knot where joint velocity limits are given and the
    task fixes the knots' times: the velocity limit times the shortest knot interval, at most
    ``max_joint_step`` (rad, (M,)); None otherwise.  The intervals are the knot times', or, with a tool
    speed, the desired path's arc length at that speed (the timing's ramps at the ends only lengthen
    them).  A path within them keeps the velocity limits at the knots' differences (the timed
    spline between them may still peak higher: the trajectory's check is the word on it).

    >>> from cgaplan.model.robot import planar_2r
    >>> p = Problem("p", planar_2r(), np.zeros((3, 3)), (0, 1), np.zeros((0, 3)), [], update_rate_hz=10.0,
    ...             velocity_limits=(1.0, 20.0), max_joint_step=0.5)
    >>> knot_step_limits(p).tolist()
    [0.1, 0.5]
    >>> line = np.array([[0.5, 0.0, 0.0], [0.5, 0.02, 0.0], [0.5, 0.05, 0.0]])   # knots 20 and 30 mm apart
    >>> knot_step_limits(Problem("p", planar_2r(), line, (0, 1), np.zeros((0, 3)), [], tool_speed=0.1,
    ...                          velocity_limits=(1.0, 20.0), max_joint_step=0.5)).round(12).tolist()
    [0.2, 0.5]
    """
    if problem.velocity_limits is None or problem.n_knots < 2:
        return None
    times = problem.times()
    if times is not None:
        interval = float(np.diff(times).min())
    elif problem.tool_speed is not None:
        interval = float(np.diff(arc_length_m(problem.desired)).min()) / problem.tool_speed
    else:
        return None
    return np.minimum(np.asarray(problem.velocity_limits, dtype=float) * interval, problem.max_joint_step)


def maxmin_nodes(value_m: np.ndarray, ok: np.ndarray) -> tuple[float, np.ndarray]:
    """Max over node paths of the least ``value_m`` (S, N_k) along them, consecutive nodes ``ok``: value, nodes.

    >>> ok = np.ones((1, 2, 2), dtype=bool); ok[0, 0, 1] = False
    >>> maxmin_nodes(np.array([[0.3, 0.4], [0.5, 0.2]]), ok)
    (0.3, array([0, 0]))
    """
    n_k = value_m.shape[1]
    best = value_m[:, 0].copy()
    back = np.zeros((n_k, value_m.shape[0]), dtype=np.int64)
    for k in range(1, n_k):
        reach = np.where(ok[k - 1], best[None, :], -np.inf)
        back[k] = np.argmax(reach, axis=1)
        best = np.minimum(value_m[:, k], reach[np.arange(len(best)), back[k]])
    return float(best.max()), _trace(back, int(np.argmax(best)))


def least_travel_nodes(q_rad: np.ndarray, allowed: np.ndarray, ok: np.ndarray) -> np.ndarray | None:
    """The node path of least joint travel (L1) through ``allowed`` nodes (S, N_k), steps ``ok``; None: none.

    >>> q = np.array([[[0.0], [0.0]], [[1.0], [0.2]]])
    >>> least_travel_nodes(q, np.ones((2, 2), dtype=bool), np.ones((1, 2, 2), dtype=bool)).tolist()
    [0, 0]
    """
    return least_travel_paths(q_rad, allowed[None], ok)[0]


def least_travel_paths(q_rad: np.ndarray, allowed: np.ndarray, ok: np.ndarray) -> list[np.ndarray | None]:
    """:func:`least_travel_nodes` for several sets of ``allowed`` nodes (F, S, N_k) at once (the front's
    floors): each knot's step travels are worked out once for all of them.

    >>> q = np.array([[[0.0], [0.0]], [[1.0], [0.2]]])
    >>> allowed = np.ones((2, 2, 2), dtype=bool); allowed[1, 0, 1] = False   # the second: node 0 not at knot 1
    >>> [p.tolist() for p in least_travel_paths(q, allowed, np.ones((1, 2, 2), dtype=bool))]
    [[0, 0], [0, 1]]
    """
    n_f = allowed.shape[0]
    cost, back = least_travel_costs_fused(np.ascontiguousarray(q_rad, dtype=np.float64),
                                          np.ascontiguousarray(allowed), np.ascontiguousarray(ok))
    out: list[np.ndarray | None] = []
    for f in range(n_f):
        end = int(np.argmin(cost[f]))
        out.append(None if not np.isfinite(cost[f, end]) else _trace(back[f], end))
    return out


def _trace(back: np.ndarray, end: int) -> np.ndarray:
    nodes = np.empty(back.shape[0], dtype=np.int64)
    nodes[-1] = end
    for k in range(back.shape[0] - 1, 0, -1):
        nodes[k - 1] = back[k, nodes[k]]
    return nodes


def free_joints(problem: Problem, q_rad: np.ndarray, knots: np.ndarray | None = None,
                threshold: float = 1e-9) -> np.ndarray:
    """Joints whose task-Jacobian column is non-zero somewhere on ``q_rad`` (K, M) at ``knots`` (K,; default:
    knot ``i mod N_k`` for row ``i``): the others cannot move the tool (nor, on an axis task, its axis)."""
    if knots is None:
        knots = np.arange(len(q_rad)) % problem.n_knots
    jac = task_jacobian(problem, q_rad, knots)
    return np.abs(jac).max(axis=(0, 1)) > threshold


@dataclass(frozen=True)
class SelfMotionSamples:
    """Configurations on the task at every knot: ``q_rad`` (S, N_k, M), their clearance (S, N_k), -inf: off the task."""

    q_rad: np.ndarray
    clearance_m: np.ndarray


def walk_self_motion(problem: Problem, seeds_rad: np.ndarray, free: np.ndarray, rng: np.random.Generator,
                     step_rad: float, n_steps: int, keep_every: int = 2) -> np.ndarray:
    """Strands that walk along the self-motion from seed paths ``(P, N_k, M)`` on the task: ``(S, N_k, M)``,
    NaN where a knot fell off the task.

    Two strands per seed, opposite ways along one null-space direction (random where the null
    space has more than one; the bases aligned along the knots), every knot stepping ``step_rad``
    and projected back, ``n_steps`` times, each step along the last one's secant (the self-motion's
    tangent to first order); every ``keep_every``-th step is kept.  A
    single step of any size from a seed (:func:`sample_self_motion`) reaches only part of a
    curved self-motion; a walk covers it evenly, so a thin safe stretch of it (a spin that only
    just clears two obstacles) is not missed.
    """
    n_k, m = problem.n_knots, problem.n_joints
    q = np.repeat(seeds_rad, 2, axis=0)
    s = len(q)
    knots = np.tile(np.arange(n_k), s)
    basis = align_bases(null_space_basis(task_jacobian(problem, np.nan_to_num(q).reshape(-1, m), knots)
                                         .reshape(s, n_k, -1, m), free))
    z = rng.normal(size=(len(seeds_rad), basis.shape[-1]))
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    z = np.repeat(z, 2, axis=0) * np.tile([1.0, -1.0], len(seeds_rad))[:, None]
    direction = np.einsum("sknd,sd->skn", basis, z)
    out = []
    on_task = on_task_m(problem)
    for j in range(n_steps):
        alive = np.flatnonzero(~np.isnan(q).any(axis=-1).ravel())  # a knot off the task stays off: not projected
        if not alive.size:
            break
        flat_q, flat_d = q.reshape(-1, m), direction.reshape(-1, m)
        # after a short step along the tangent the projection converges in two or three iterations; a
        # knot that needs more is at a limit or a singularity, where the strand ends anyway
        new_a, err = project_to_task(problem, flat_q[alive] + step_rad * flat_d[alive], knots[alive], free,
                                     iterations=5, precision_m=0.1 * on_task)
        on = err <= on_task
        # the secant of the step just taken is the self-motion's tangent to first order: no new basis
        turned = new_a - flat_q[alive]
        norm = np.linalg.norm(turned, axis=-1, keepdims=True)
        flat_d = flat_d.copy()
        flat_d[alive] = np.where(on[:, None] & (norm > 1e-9), turned / np.maximum(norm, 1e-12), flat_d[alive])
        new = np.full_like(flat_q, np.nan)
        new[alive[on]] = new_a[on]
        q, direction = new.reshape(s, n_k, m), flat_d.reshape(s, n_k, m)
        if (j + 1) % keep_every == 0:
            out.append(q)
    return np.concatenate(out) if out else np.empty((0, n_k, m))


def followed_seeds(problem: Problem, free: np.ndarray, fixed_rad: np.ndarray, n_starts: int,
                   rng: np.random.Generator) -> np.ndarray:
    """Chained-IK paths ``(F, N_k, M)`` from ``n_starts`` random starts in the limits, those followed along
    the whole task (:func:`cgaplan.cga.continuation.follow`); the joints not ``free`` held at ``fixed_rad``.

    The CGA's solutions cover the branches it kept; a branch whose every path is below the safety
    distance at the CGA's spin is penalised there and may be dropped, though the self-motion
    may lift it clear: these seeds give the stage every branch chained IK falls into."""
    lo, hi = problem.limits[:, 0], problem.limits[:, 1]
    starts = np.where(free, rng.uniform(lo, hi, (n_starts, problem.n_joints)), fixed_rad)
    f = follow(problem, starts, problem.max_joint_step)
    return np.swapaxes(f.joint_path_rad[f.knots_followed == problem.n_knots], 1, 2)


def spread_paths(paths_rad: np.ndarray, n: int) -> np.ndarray:
    """``n`` of the paths ``(P, N_k, M)``, each next the farthest (:func:`cgaplan.cga.operators.curve_distance`)
    from those picked, from the first: branches before spins of one branch, which lie nearer one another.

    >>> spread_paths(np.array([[[0.0]], [[0.1]], [[1.0]], [[0.5]]]), 2)[:, 0, 0].tolist()
    [0.0, 1.0]
    """
    if len(paths_rad) <= n:
        return paths_rad
    picked = [0]
    gap = curve_distance(paths_rad, paths_rad[:1])[:, 0]
    while len(picked) < n:
        i = int(np.argmax(gap))
        picked.append(i)
        gap = np.minimum(gap, curve_distance(paths_rad, paths_rad[i:i + 1])[:, 0])
    return paths_rad[picked]


def sample_self_motion(problem: Problem, seeds_rad: np.ndarray, free: np.ndarray, n_samples: int,
                       rng: np.random.Generator, rounds: int = 3, follow_starts: int = _DEFAULTS.follow_starts,
                       walk_seeds: int = _DEFAULTS.walk_seeds, walk_steps: int = _DEFAULTS.walk_steps,
                       walk_step_rad: float = _DEFAULTS.walk_step_rad) -> SelfMotionSamples:
    """Self-motion samples grown from seed paths ``(P, N_k, M)`` (see the module docstring, step 1).

    The seeds are joined by chained-IK paths from ``follow_starts`` random starts
    (:func:`followed_seeds`), the near duplicates dropped.  Each round takes
    ``n_samples`` parents among the samples so far, steps each by one null-space
    direction and one size (log-uniform, 0.02 to 1.5 rad) shared by its knots, and
    projects back; a quarter of the last round is random configurations (one per
    strand) projected instead.  Walks along the self-motion from the ``walk_seeds`` most
    spread seeds (:func:`spread_paths`, :func:`walk_self_motion`) are added.
    """
    n_k, m = problem.n_knots, problem.n_joints
    if follow_starts > 0:
        extra = followed_seeds(problem, free, seeds_rad[0, 0], follow_starts, rng)
        pooled = np.concatenate([seeds_rad, extra])
        seeds_rad = pooled[distinct(pooled, WALK_DISTINCT_RAD)]
    knots = np.tile(np.arange(n_k), n_samples)
    lo, hi = problem.limits[:, 0], problem.limits[:, 1]
    # the seeds are nodes too, so on the task first: a CGA path may lie off it (a clearance below the safety
    # distance is penalised, so its best paths may trade deviation for clearance), and an off-task node would
    # carry a clearance no path on the task has
    on, err = project_to_task(problem, seeds_rad.reshape(-1, m), np.tile(np.arange(n_k), len(seeds_rad)), free)
    on = on.reshape(seeds_rad.shape)
    on[err.reshape(seeds_rad.shape[:2]) > on_task_m(problem)] = np.nan
    pool: list[np.ndarray] = [on]
    for r in range(rounds):
        have = np.concatenate(pool)
        parents = have[rng.integers(len(have), size=n_samples)]
        # a parent off the task at a knot grows from the first seed there instead
        parents = np.where(np.isnan(parents), seeds_rad[0], parents)
        flat = parents.reshape(-1, m)
        jac = task_jacobian(problem, flat, knots).reshape(n_samples, n_k, -1, m)
        basis = align_bases(null_space_basis(jac, free))  # (S, N_k, M, D)
        z = rng.normal(size=(n_samples, basis.shape[-1]))
        z /= np.linalg.norm(z, axis=1, keepdims=True)
        size = np.exp(rng.uniform(np.log(0.02), np.log(1.5), n_samples))
        trial = parents + np.einsum("sknd,sd->skn", basis, z * size[:, None])
        if r == rounds - 1:
            fresh = rng.uniform(lo, hi, (n_samples // 4, 1, m)) * free + parents[: n_samples // 4, :1] * ~free
            trial[: n_samples // 4] = fresh
        q, err = project_to_task(problem, trial.reshape(-1, m), knots, free)
        q = q.reshape(n_samples, n_k, m)
        err = err.reshape(n_samples, n_k)
        # a sample off the task at some knot is kept for the others
        q[err > on_task_m(problem)] = np.nan
        pool.append(q)
    if walk_steps > 0:
        whole = on[~np.isnan(on).any(axis=(1, 2))]
        pool.append(walk_self_motion(problem, spread_paths(whole, walk_seeds), free, rng, walk_step_rad, walk_steps))
    q = np.concatenate(pool)
    c = np.where(np.isnan(q).any(axis=-1), -np.inf, knot_clearance(problem, np.nan_to_num(q)))
    return SelfMotionSamples(q_rad=q, clearance_m=c)


def clearance_gradient(problem: Problem, q_rad: np.ndarray, step_rad: float = 1e-6) -> np.ndarray:
    """Central-difference gradient of each knot's clearance in its own configuration, path ``(N_k, M)``: ``(N_k, M)``."""
    m = q_rad.shape[1]
    dq = step_rad * np.eye(m)[:, None, :]
    c = knot_clearance(problem, np.concatenate([q_rad + dq, q_rad - dq]))  # one call for the 2M shifted paths
    return ((c[:m] - c[m:]) / (2 * step_rad)).T


def null_space_move(problem: Problem, q_rad: np.ndarray, direction: np.ndarray, free: np.ndarray,
                    floor_m: np.ndarray, max_step_rad) -> np.ndarray:
    """Move each knot of a path ``(N_k, M)`` along ``direction`` projected on the null space, back onto the task.

    A knot keeps its move only where it stays on the task, at or above its ``floor_m``
    clearance, and within the step limit of both neighbours' new and old values.
    """
    knots = np.arange(len(q_rad))
    basis = null_space_basis(task_jacobian(problem, q_rad, knots), free)
    move = np.einsum("knd,kmd,km->kn", basis, basis, direction)
    trial, err = project_to_task(problem, q_rad + move, knots, free, iterations=10)
    c = knot_clearance(problem, trial[None])[0]
    keep = (err <= on_task_m(problem)) & (c >= floor_m)
    out = np.where(keep[:, None], trial, q_rad)
    for _ in range(len(out)):  # undo moves that break the step limit until none does
        bad = (np.abs(np.diff(out, axis=0)) > max_step_rad).any(axis=1)
        if not bad.any():
            break
        undo = np.zeros(len(out), dtype=bool)
        undo[:-1] |= bad
        undo[1:] |= bad
        out[undo] = q_rad[undo]
    return out


def ascend_clearance(problem: Problem, q_rad: np.ndarray, free: np.ndarray, iterations: int) -> np.ndarray:
    """Null-space gradient ascent of the clearance at the knots near the path's least (step 3)."""
    q = q_rad.copy()
    rate = 0.05
    for _ in range(iterations):
        c = knot_clearance(problem, q[None])[0]
        least = c.min()
        grad = clearance_gradient(problem, q)
        norm = np.linalg.norm(grad, axis=1, keepdims=True)
        # only the bottleneck matters for D_minAll; the others move only to make room for it
        near = (c <= least + 0.01)[:, None]
        direction = np.where(near & (norm > 0), rate * grad / np.maximum(norm, 1e-12), 0.0)
        new = null_space_move(problem, q, direction, free, np.where(near[:, 0], c, least), problem.max_joint_step)
        if knot_clearance(problem, new[None])[0].min() <= least:
            rate *= 0.5
        q = new
    return q


def smooth(problem: Problem, q_rad: np.ndarray, free: np.ndarray, floor_m: float, iterations: int,
           max_step_rad=None) -> np.ndarray:
    """Null-space Laplacian smoothing: each knot drawn toward its neighbours' mean, clearance kept >= ``floor_m``,
    steps within ``max_step_rad`` (one, or one per joint; default ``max_joint_step``), for as long as it
    shortens the joint travel."""
    q = q_rad.copy()
    for _ in range(iterations):
        mean = q.copy()
        mean[1:-1] = 0.5 * (q[:-2] + q[2:])
        new = null_space_move(problem, q, 0.5 * (mean - q), free, np.full(len(q), floor_m),
                              problem.max_joint_step if max_step_rad is None else max_step_rad)
        # the Laplacian shortens squared steps, not always the L1 travel: stop when it no longer does
        if joint_travel(new) >= joint_travel(q):
            break
        q = new
    return q


def within_limits_path(problem: Problem, samples: SelfMotionSamples, free: np.ndarray, floor_m: float,
                       smoothing_iterations: int, smoothest_rad: np.ndarray, tries: int = 3) -> np.ndarray | None:
    """The least-travel path through the samples at or above ``floor_m`` whose timed trajectory keeps
    the joint velocity and acceleration limits, found through :func:`knot_step_limits`; None where
    the knots' times (knot times or a tool speed) or the velocity limits are unknown, or no sampled
    path is found to keep them.

    Steps within the velocity limits at the knots are not enough: the timed spline starts and ends
    at rest and peaks between knots.  Where it still breaks the limits (the trajectory's own check,
    :func:`cgaplan.planner.timing.limit_use_rule`), the step limits shrink by the share it uses and
    the programme runs again, up to ``tries`` times; a path is given only once it keeps them.  (The
    knot steps alone where scipy, which the check needs, is missing.)  None too where the smoothest
    path ``smoothest_rad`` keeps them already: it travels no more than any path this would find."""
    limits = knot_step_limits(problem)
    if limits is None:
        return None
    use = limit_use_rule(problem)

    def keeps(q: np.ndarray) -> bool:
        return keeps_limits(use(q) if use is not None else float((np.abs(np.diff(q, axis=0)) / limits).max()))

    if keeps(smoothest_rad):
        return None
    knots = np.arange(problem.n_knots)
    for _ in range(tries):
        nodes = least_travel_nodes(samples.q_rad, samples.clearance_m >= floor_m, steps_within(samples.q_rad, limits))
        if nodes is None:
            return None
        found = smooth(problem, samples.q_rad[nodes, knots], free, floor_m, smoothing_iterations, limits)
        if use is None or keeps(found):  # without scipy, the knot steps (kept by construction) are all it checks
            return found
        ratio = use(found)
        if not np.isfinite(ratio):
            return None
        limits = limits / ratio
    return None


@dataclass(frozen=True)
class FrontPoint:
    """One path on the front of clearance against joint travel (``label``: "safest", "smoothest",
    "within-limits" for the least-travel one within the slack that keeps the knot step limits of
    :func:`knot_step_limits`, "front" for the paths under the lower floors, "lightest" for the
    least-travel collision-free one)."""

    label: str
    joint_path_rad: np.ndarray  # (N_k, M)
    dmin_all_m: float  # knot-wise, as the DP saw it; the caller's assessment is the word on it
    joint_travel_rad: float


def redundancy_front(problem: Problem, seeds_rad: np.ndarray, rng: np.random.Generator,
                     config: RedundancyConfig = _DEFAULTS) -> tuple[FrontPoint, ...]:
    """The safest path found and the least-travel one within the slack of it (:func:`clearance_slack`),
    from seed paths (P, N_k, M), then the rest of the front (step 5): the least-travel paths under
    ``config.front_points`` lower floors and the lightest collision-free one, each smoothed under its floor.

    The first two are always "safest" and "smoothest", then "within-limits" where knot times and
    velocity limits are known and a sampled path keeps them; the others follow in descending floor, with
    no two from the same sample path.  Every point is a candidate: the caller assesses it and keeps
    the non-dominated ones."""
    seeds = np.asarray(seeds_rad, dtype=float)
    knots = np.tile(np.arange(problem.n_knots), len(seeds))
    free = free_joints(problem, seeds.reshape(-1, problem.n_joints), knots)
    # a joint that cannot move the tool stays still, at the first seed's first value
    seeds = np.where(free, seeds, seeds[0, 0])
    samples = sample_self_motion(problem, seeds, free, config.self_motion_samples, rng,
                                 follow_starts=config.follow_starts, walk_seeds=config.walk_seeds,
                                 walk_steps=config.walk_steps, walk_step_rad=config.walk_step_rad)
    ok = steps_within(np.nan_to_num(samples.q_rad, nan=1e9), problem.max_joint_step)
    best_m, nodes = maxmin_nodes(samples.clearance_m, ok)
    knots = np.arange(problem.n_knots)
    # the least-travel path among those as safe as the best: the max-min path's other knots are arbitrary
    safe_nodes = least_travel_nodes(samples.q_rad, samples.clearance_m >= best_m, ok)
    safest = samples.q_rad[safe_nodes if safe_nodes is not None else nodes, knots]
    safest = ascend_clearance(problem, safest, free, config.ascent_iterations)
    safest_m = float(knot_clearance(problem, safest[None])[0].min())
    top_m = max(safest_m, best_m)
    floor_m = top_m - clearance_slack(top_m, config.clearance_slack_m, config.clearance_slack_fraction)
    # the smoothest's floor, then the front's (step 5), in one programme: descending floors, the lightest last
    floors = [("front", f) for f in front_floors(floor_m, problem.safety_distance, config.front_points)]
    floors += [("lightest", 0.0)] if config.front_points and np.isfinite(floor_m) and floor_m > 0 else []
    masks = np.stack([samples.clearance_m >= floor_m] + [samples.clearance_m > f for _, f in floors])
    # floors that let the same nodes through give the same path: one programme for each set of nodes
    unique, which = distinct_masks(masks)
    found = least_travel_paths(samples.q_rad, unique, ok)
    light, *lower = [found[i] for i in which]
    # the refined safest path may itself travel less than the samples' lightest: smooth both, keep the lighter
    starts = [safest] + ([samples.q_rad[light, knots]] if light is not None else [])
    smoothest = min((smooth(problem, q, free, floor_m, config.smoothing_iterations) for q in starts),
                    key=lambda q: (joint_travel(q), roughness(q)))  # the selection's order (3), (4)
    paths = [("safest", safest), ("smoothest", smoothest)]
    # where knot times and velocity limits are known: the least-travel path within the slack whose knot
    # steps keep them, for the selection's order (3) (the smoothest may not; none may, then none is given)
    timed = within_limits_path(problem, samples, free, floor_m, config.smoothing_iterations, smoothest)
    if timed is not None:
        paths.append(("within-limits", timed))
    # the front below the slack: the samples and their step graph are drawn already, so each floor
    # costs one least-travel programme and a few smoothing steps (no random draws: the two above are
    # the same with or without it)
    seen = {light.tobytes()} if light is not None else set()
    for (label, f), at in zip(floors, lower):
        if at is None or at.tobytes() in seen:
            continue
        seen.add(at.tobytes())
        paths.append((label, smooth(problem, samples.q_rad[at, knots], free, f, config.front_smoothing_iterations)))
    return tuple(FrontPoint(label, q, float(knot_clearance(problem, q[None])[0].min()), joint_travel(q))
                 for label, q in paths)


def distinct_masks(masks: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """The distinct ones of boolean ``masks`` (F, ...), in order of first appearance, and each mask's
    index among them (``np.unique(axis=0)`` sorts a few rows of thousands of entries, which cost more
    than the programme it spares).

    >>> m = np.array([[True, False], [False, False], [True, False]])
    >>> u, which = distinct_masks(m)
    >>> u.tolist(), which
    ([[True, False], [False, False]], [0, 1, 0])
    """
    keys = [np.ascontiguousarray(mask).tobytes() for mask in masks]
    first: dict[bytes, int] = {}
    for i, key in enumerate(keys):
        first.setdefault(key, i)
    slot = {key: n for n, key in enumerate(first)}
    return masks[list(first.values())], [slot[key] for key in keys]


def front_floors(floor_m: float, safety_distance_m: float, n: int) -> np.ndarray:
    """``n`` clearance floors evenly spaced strictly between the smoothest path's ``floor_m`` and the
    front's low end, descending: the safety distance, the least clearance the objective asks for (eq. 15
    stops rewarding clearance beyond it, so below it the trade is no longer for safety), or 0 m where the
    floor is below it already.  None without a finite, positive floor (no obstacle: nothing to trade).

    >>> front_floors(0.05, 0.01, 3).round(12).tolist(), front_floors(0.008, 0.01, 1).tolist()
    ([0.04, 0.03, 0.02], [0.004])
    >>> front_floors(float("inf"), 0.01, 4).size, front_floors(0.05, 0.01, 0).size
    (0, 0)
    """
    if not (np.isfinite(floor_m) and floor_m > 0 and n > 0):
        return np.zeros(0)
    low = safety_distance_m if safety_distance_m < floor_m else 0.0
    return np.linspace(floor_m, low, n + 2)[1:-1]
