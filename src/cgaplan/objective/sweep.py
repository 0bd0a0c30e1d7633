"""Certified checks of the motion *between* knots (the swept check).

A controller moves the joints linearly from one knot to the next, so a joint
path ``(M, N_k)`` stands for the whole motion ``q_i + s (q_{i+1} - q_i)``,
``s`` in [0, 1], on every interval ``[i, i+1]``.  Checking the knots alone can
miss an obstacle the tool sweeps through between two of them.

The checks here are certified by a bound, never by a number of samples:

* every chain point lies within a constant distance ``R[n, k]`` of the axis of
  each joint ``k`` (:func:`point_reach_radii`), so along a straight joint move
  ``dq`` it travels at most ``sum_k |dq_k| R[n, k]`` (:func:`displacement_bound`);
* a link's clearance to a static world, and the tool's deviation from the
  desired path, change by at most that much, so a branch and bound on the
  interval parameter (:func:`certified_minimum`) brackets the least clearance
  (:func:`swept_clearance`) or the largest deviation
  (:func:`max_deviation_between_knots`) between a value actually attained and
  a bound at most ``resolution_m`` away;
* the tool frame turns at most ``sum_k |dq_k|`` radians along that move (each
  revolute joint turns everything after it by its own angle), so the tool's
  orientation error changes by at most that plus the desired orientation's own
  turn, and the same branch and bound brackets the largest orientation error
  between knots (:func:`max_orientation_error_between_knots`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from cgaplan.model.geometry import cylisphere_sphere_distance
from cgaplan.model.kinematics import chain_points, tool_frame
from cgaplan.model.problem import OrientationTask, Problem
from cgaplan.model.robot import Robot
from cgaplan.model.task import angle_between_axes, rotation_angle, slerp, slerp_axes
from cgaplan.objective.reference import orientation_error, point_deviation, self_clearance_of
from cgaplan.objective.kernel import shape_clearance_compiled

LinkClearance = Callable[[np.ndarray], np.ndarray]
"""Points ``(..., n_points, 3)`` -> clearance of each link to the static world ``(..., n_links)``,
then (for :func:`swept_clearance`'s ``pairs``) of each pair of links to each other ``(..., S)``."""

IntervalBound = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]
"""``(interval (K,), width (K,), f_a (K, C), f_b (K, C)) -> (K, C)``: for sub-intervals of the
parameter of the given widths, with the function's channels ``f_a``, ``f_b`` at their ends,
the least value each channel can take on them."""


def point_frames(robot: Robot) -> np.ndarray:
    """Index of the D-H frame each chain point belongs to, ``(n_points,)``.

    The tool point belongs to the last frame.

    >>> from cgaplan.model.robot import puma560
    >>> point_frames(puma560()).tolist()
    [0, 3, 4]
    """
    frames = list(robot.link_frames) + ([robot.n_rows] if robot.has_tool else [])
    return np.array(frames, dtype=np.int64)


def dh_reach_radii(robot: Robot) -> np.ndarray:
    """:func:`point_reach_radii` for a robot given by D-H rows, tighter than the chain's bound.

    Shape ``(n_points, M)``, metres.  ``R[n, k] = 0`` where joint ``k`` does
    not move point ``n`` (the point comes before the joint in the chain).

    Why it is an upper bound: the distance from a point to a line is at most
    its distance to any one point ``X_k`` of the line, and the distance
    between two points of the chain is at most the length of the chain of
    constant translations joining them.  Each D-H row translates by ``a`` and
    ``d`` along perpendicular axes, a constant length ``sqrt(a^2 + d^2)``
    whatever the angles; the tool offset adds its own length.  So R bounds
    the distance to ``X_k`` itself too, a point fixed to the link before
    joint k, which :func:`acceleration_bound` relies on.  For the joint of
    row ``j`` the point ``X_k`` is:

    * standard convention (``Rz(theta) Tz(d) Tx(a) Rx(alpha)``): the axis is
      ``z_{j-1}`` through origin ``O_{j-1}``; take X = ``O_{j-1} + d z_{j-1}``,
      so row ``j`` itself contributes only ``|a_j|``;
    * modified convention (``Rx(alpha) Tx(a) Rz(theta) Tz(d)``): the axis is
      ``z_j`` and passes through ``O_j``; take X = ``O_j``, so row ``j``
      contributes nothing.

    Later rows ``i > j`` up to the point's frame add ``sqrt(a_i^2 + d_i^2)``.

    >>> from cgaplan.model.robot import planar_2r
    >>> dh_reach_radii(planar_2r()).tolist()   # base, elbow, tool
    [[0.0, 0.0], [0.5, 0.0], [1.0, 0.5]]
    """
    rows = robot.rows
    row_length = np.array([np.hypot(row.a, row.d) for row in rows])
    reach_to_frame = np.concatenate([[0.0], np.cumsum(row_length)])  # from frame 0 to frame f
    joint_frame = np.array(robot.joint_rows, dtype=np.int64) + 1  # D-H frame number of row j
    if robot.convention == "standard":
        own = np.array([abs(rows[r].a) for r in robot.joint_rows])
    else:
        own = np.zeros(robot.n_joints)
    frames = point_frames(robot)
    tool_length = np.zeros(len(frames))
    if robot.has_tool:
        tool_length[-1] = float(np.linalg.norm(robot.tool))
    reach = (
        own[None, :]
        + reach_to_frame[frames][:, None]
        - reach_to_frame[joint_frame][None, :]
        + tool_length[:, None]
    )
    return np.where(frames[:, None] >= joint_frame[None, :], reach, 0.0)


def point_reach_radii(robot: Robot) -> np.ndarray:
    """R[n, k]: a bound, valid in every configuration, of the distance from chain point n to joint k's axis.

    Shape ``(n_points, M)``, metres.  ``R[n, k] = 0`` where joint ``k`` does
    not move point ``n`` (the point comes before the joint in the chain).

    The chain is ``C_0 Rz(q_1) C_1 ... Rz(q_M) C_M`` (:class:`~cgaplan.model.robot.SerialChain`):
    joint k turns about the z axis of the frame ``G_k`` in which it acts, whose
    origin ``o_k`` lies on that axis and is fixed to the body before joint k (it
    depends on ``q_1 .. q_{k-1}`` only, which :func:`acceleration_bound` relies
    on).  A point attached after joint ``j >= k`` with constant vector ``v`` is
    reached from ``o_k`` through the constant translations of ``C_k .. C_{j-1}``
    and then ``v``; rotations keep lengths, so its distance to ``o_k``, and hence
    to the axis, is at most ``|t(C_k)| + ... + |t(C_{j-1})| + |v|``.

    For a robot given by D-H rows :func:`dh_reach_radii` is used: it knows that a
    row's ``a`` and ``d`` are perpendicular, which the general chain's bound cannot.

    >>> from cgaplan.model.robot import planar_2r
    >>> point_reach_radii(planar_2r()).tolist()   # base, elbow, tool
    [[0.0, 0.0], [0.5, 0.0], [1.0, 0.5]]
    """
    if robot.is_dh:
        return dh_reach_radii(robot)
    chain = robot.chain
    m = chain.n_joints
    step = np.linalg.norm(chain.constants_array()[:, :3, 3], axis=1)  # |t(C_i)|, i = 0..M
    to_joint = np.concatenate([[0.0, 0.0], np.cumsum(step[1:m])])  # sum of |t(C_i)|, i = 1..j-1, at j
    joint_n = chain.point_joints
    vec_n = np.linalg.norm(chain.point_vectors_m, axis=1)
    k = np.arange(1, m + 1)
    reach = to_joint[joint_n][:, None] - to_joint[k][None, :] + vec_n[:, None]
    return np.where(joint_n[:, None] >= k[None, :], reach, 0.0)


def displacement_bound(radii: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Upper bound of the path length travelled by each chain point along a straight joint move ``dq``.

    ``radii`` is :func:`point_reach_radii` ``(n_points, M)``, ``dq`` is
    ``(..., M)`` (radians); the result is ``(..., n_points)`` in metres:
    ``sum_k |dq_k| R[n, k]``.  The velocity of a point is the sum over joints
    of ``qdot_k w_k x (p - X_k)`` (``w_k`` the unit axis), of length
    ``|qdot_k|`` times the point's distance to the axis, at most
    ``R[n, k]``; along a straight move ``qdot = dq`` per unit of the
    parameter, and the length of a sum is at most the sum of the lengths.

    A point of a link, ``(1 - t) P1 + t P2``, has velocity ``(1 - t) V1 + t V2``,
    so it travels at most the larger of its two end points' bounds
    (:func:`link_displacement_bound`).

    >>> from cgaplan.model.robot import planar_2r
    >>> displacement_bound(point_reach_radii(planar_2r()), np.array([0.2, -0.1])).round(12).tolist()
    [0.0, 0.1, 0.25]
    """
    return np.abs(np.asarray(dq, dtype=float)) @ np.asarray(radii, dtype=float).T


def acceleration_bound(radii: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Upper bound of ``|d^2 p / ds^2|`` of each chain point along ``q(s) = q_0 + s dq``, ``(..., n_points)``.

    With ``w_k`` joint k's unit axis, ``r_k = p - X_k`` (``X_k`` the point of
    the axis that :func:`point_reach_radii` measures from, fixed to the link
    before the joint) and ``W_k = sum_{l<k} dq_l w_l`` the angular velocity of
    that link, ``p' = sum_k dq_k w_k x r_k``, ``w_k' = W_k x w_k`` and
    ``r_k' = W_k x r_k + sum_{l>=k} dq_l w_l x r_l``.  So ``p''`` is
    ``sum_k dq_k ((W_k x w_k) x r_k + w_k x (W_k x r_k) + w_k x sum_{l>=k}
    dq_l w_l x r_l)``, and the first two terms add up to ``W_k x (w_k x r_k)``
    (Jacobi identity).
    With ``a = |dq|`` and ``C_k = a_1 + ... + a_k``::

        |p''| <= sum_k a_k ((C_k - a_k) R[n, k] + sum_{l>=k} a_l R[n, l])
              =  sum_k a_k R[n, k] (2 C_k - a_k).

    A single joint gives the centripetal ``dq^2 R`` of a circle, exactly:

    >>> acceleration_bound(np.array([[0.0], [1.0]]), np.array([0.5])).tolist()
    [0.0, 0.25]
    """
    a = np.abs(np.asarray(dq, dtype=float))
    weight = a * (2.0 * np.cumsum(a, axis=-1) - a)
    return weight @ np.asarray(radii, dtype=float).T


def link_displacement_bound(point_bound: np.ndarray, link_ends: np.ndarray) -> np.ndarray:
    """Bound of the motion of every point of each link: the larger of its two end points' bounds.

    ``point_bound`` is ``(..., n_points)``, ``link_ends`` the chain point indices of each
    link's ends ``(n_links, 2)``; the result is ``(..., n_links)``.

    >>> link_displacement_bound(np.array([0.0, 0.1, 0.25]), np.array([[0, 1], [1, 2]])).tolist()
    [0.1, 0.25]
    """
    ends = np.asarray(link_ends, dtype=np.int64).reshape(-1, 2)
    return np.maximum(point_bound[..., ends[:, 0]], point_bound[..., ends[:, 1]])


def pair_displacement_bound(link_bound: np.ndarray, pairs: npt.ArrayLike) -> np.ndarray:
    """Bound of the change of the distance between the two links of each pair: the SUM of their bounds.

    Moving every point of one link by at most ``d_a`` and of the other by at most ``d_b``
    moves the closest points apart or together by at most ``d_a + d_b``, so the distance
    between the two capsules is ``(d_a + d_b)``-Lipschitz in the motion.  ``link_bound``
    ``(..., n_links)``, ``pairs`` ``(S, 2)`` link indices; the result is ``(..., S)``.

    >>> pair_displacement_bound(np.array([0.1, 0.25, 0.5]), [[0, 2], [1, 2]]).tolist()
    [0.6, 0.75]
    """
    p = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    return link_bound[..., p[:, 0]] + link_bound[..., p[:, 1]]


def cone_lower_bound(f_a: np.ndarray, f_b: np.ndarray, drop: np.ndarray) -> np.ndarray:
    """Least value on [a, b] of a function with end values ``f_a``, ``f_b`` changing by at most ``drop``.

    The function lies above both cones ``f_a - drop (s - a)/(b - a)`` and
    ``f_b - drop (b - s)/(b - a)``; their upper envelope bottoms out at
    ``(f_a + f_b - drop)/2`` when ``|f_a - f_b| <= drop``.  Otherwise (only
    possible by rounding) the end values themselves are the safe answer.

    >>> cone_lower_bound(np.array([1.0, 1.0]), np.array([0.5, 0.0]), np.array([1.0, 0.5])).tolist()
    [0.25, 0.0]
    """
    return np.minimum(np.minimum(f_a, f_b), 0.5 * (f_a + f_b - drop))


@dataclass(frozen=True)
class CertifiedMinimum:
    """Least value of a function along a piecewise-parameterised motion.

    The true least value lies in ``[lower_bound, attained]``; ``attained`` is
    the value at interval ``interval``, parameter ``parameter``.
    ``within_resolution`` is False when the work limits stopped the search
    early: ``lower_bound`` is then still a valid lower bound, only further
    than the resolution from ``attained``.
    """

    lower_bound: float
    attained: float
    interval: int
    parameter: float
    evaluations: int
    within_resolution: bool


def _knot_location(knot: int, n_knots: int) -> tuple[int, float]:
    """Knot index as (interval, parameter): knot i is s = 0 of interval i, the last knot s = 1 of the last."""
    if knot < n_knots - 1 or n_knots == 1:
        return knot, 0.0
    return n_knots - 2, 1.0


def certified_minimum(
    values_at: Callable[[np.ndarray, np.ndarray], np.ndarray],
    knot_values: np.ndarray,
    bound: IntervalBound,
    resolution: float,
    max_depth: int = 40,
    max_evaluations: int = 1_000_000,
) -> CertifiedMinimum:
    """Branch and bound for the least value, over all channels and all of ``[0, 1]`` on every interval.

    ``knot_values`` ``(N_k, C)``: the function's channels at the knots (an
    interval's ends are its two knots, so the function is continuous there);
    ``values_at(interval (K,), s (K,)) -> (K, C)`` evaluates it inside
    intervals; ``bound`` gives, for sub-intervals of the parameter, the least
    value each channel can take on them (see :data:`IntervalBound`).

    Every sub-interval whose bound lies more than ``resolution`` below the
    least value found so far is bisected, all of them at once.  The bounds
    used here are at least ``min(f_a, f_b) - D/2`` on a sub-interval over
    which the function changes by at most ``D`` (:func:`cone_lower_bound`),
    so none stays open once ``D <= 2 resolution``: the search ends with the
    true minimum in ``[lower_bound, attained]`` and ``attained - lower_bound
    <= resolution``.  ``max_depth`` bisections and ``max_evaluations``
    evaluations bound the work; hitting either still returns a valid lower
    bound (the least bound of the open sub-intervals), with
    ``within_resolution = False``.

    >>> f = lambda i, s: np.abs(s - 0.3)[:, None]      # one interval, minimum 0 at s = 0.3
    >>> slope_1 = lambda i, h, f_a, f_b: cone_lower_bound(f_a, f_b, h[:, None])
    >>> m = certified_minimum(f, np.array([[0.3], [0.7]]), slope_1, 1e-3)
    >>> -1e-3 <= m.lower_bound <= 0.0 <= m.attained <= 1e-3, m.interval
    (True, 0)
    """
    if not resolution > 0.0:
        raise ValueError(f"resolution: must be positive, not {resolution}")
    knot_values = np.asarray(knot_values, dtype=float)
    n_knots = knot_values.shape[0]
    knot_least = knot_values.min(axis=1, initial=np.inf)
    best_knot = int(np.argmin(knot_least))
    attained = float(knot_least[best_knot])
    interval, parameter = _knot_location(best_knot, n_knots)
    evaluations = n_knots
    floor = np.inf  # least bound of the sub-intervals closed so far
    within_resolution = True

    idx = np.arange(n_knots - 1)
    a = np.zeros(n_knots - 1)
    b = np.ones(n_knots - 1)
    f_a, f_b = knot_values[:-1], knot_values[1:]
    for depth in range(max_depth + 1):
        least = bound(idx, b - a, f_a, f_b).min(axis=1, initial=np.inf)
        open_ = least < attained - resolution
        floor = min(floor, float(least[~open_].min(initial=np.inf)))
        n_open = int(np.count_nonzero(open_))
        if n_open == 0:
            break
        if depth == max_depth or evaluations + n_open > max_evaluations:
            floor = min(floor, float(least[open_].min()))
            within_resolution = False
            break
        idx, a, b, f_a, f_b = idx[open_], a[open_], b[open_], f_a[open_], f_b[open_]
        mid = 0.5 * (a + b)
        f_mid = np.asarray(values_at(idx, mid), dtype=float)
        evaluations += n_open
        mid_least = f_mid.min(axis=1, initial=np.inf)
        j = int(np.argmin(mid_least))
        if mid_least[j] < attained:
            attained, interval, parameter = float(mid_least[j]), int(idx[j]), float(mid[j])
        idx = np.concatenate([idx, idx])
        a, b = np.concatenate([a, mid]), np.concatenate([mid, b])
        f_a, f_b = np.concatenate([f_a, f_mid]), np.concatenate([f_mid, f_b])
    return CertifiedMinimum(
        lower_bound=min(attained, floor),
        attained=attained,
        interval=interval,
        parameter=parameter,
        evaluations=evaluations,
        within_resolution=within_resolution,
    )


def sphere_link_clearance(
    link_ends: npt.ArrayLike, robot_link_radii: npt.ArrayLike, centres: npt.ArrayLike, radii: npt.ArrayLike
) -> LinkClearance:
    """Callback for :func:`swept_clearance`: each link's least eq. 10 ``D_m - (R_L + R_O)`` over spheres.

    ``link_ends`` ``(n_links, 2)`` chain point indices, ``robot_link_radii`` ``(n_links,)``,
    ``centres`` ``(O, 3)``, ``radii`` ``(O,)``, all in metres.  With no sphere every
    clearance is infinite.

    >>> clear = sphere_link_clearance([[0, 1]], [0.1], [[0.5, 1.0, 0.0]], [0.2])
    >>> clear(np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])).round(12).tolist()
    [0.7]
    """
    ends = np.asarray(link_ends, dtype=np.int64).reshape(-1, 2)
    link_r = np.asarray(robot_link_radii, dtype=float)
    centre = np.asarray(centres, dtype=float).reshape(-1, 3)
    obstacle_r = np.asarray(radii, dtype=float).reshape(-1)

    def clearance(points: np.ndarray) -> np.ndarray:
        p1 = points[..., ends[:, 0], None, :]
        p2 = points[..., ends[:, 1], None, :]
        d = cylisphere_sphere_distance(p1, p2, link_r[:, None], centre, obstacle_r)
        return d.min(axis=-1, initial=np.inf)

    return clearance


def world_link_clearance(problem: Problem) -> LinkClearance:
    """Callback for :func:`swept_clearance` over the problem's whole world, with
    ``pairs=problem.self_pairs``: for each link its least signed distance to the spheres
    (eq. 10) and the search shapes (boxes, capsules, cylinders, planes, mesh cover boxes),
    then the distance of each checked self pair.  Every link channel is a distance to a
    static set (1-Lipschitz in the link's motion); each pair channel is the distance between
    two moving capsules, whose slope :func:`pair_displacement_bound` gives.

    A link above a floor and under a ball:

    >>> from cgaplan.model.robot import planar_2r
    >>> from cgaplan.model.shapes import Plane
    >>> pr = Problem("f", planar_2r(link_radius=0.1), np.zeros((1, 3)), (0,), [[0.5, 0, 1.0]], [0.2],
    ...              shapes=(Plane([0, 0, -0.5], [0, 0, 1]),))
    >>> world_link_clearance(pr)(np.array([[0.0, 0, 0], [1, 0, 0], [1, 0, 0]])).round(12).tolist()
    [0.4, 0.4]
    """
    chain = problem.robot.chain
    ends, link_r, pairs = chain.link_ends, problem.link_radii, problem.self_pairs
    spheres = sphere_link_clearance(ends, link_r, problem.obstacle_centres, problem.obstacle_radii)

    def clearance(points: np.ndarray) -> np.ndarray:
        # the reference's distances, compiled (tested equal): the bisection asks for thousands at once
        links = np.minimum(spheres(points), shape_clearance_compiled(problem, points).min(axis=-1, initial=np.inf))
        return np.concatenate([links, self_clearance_of(points, ends, link_r, pairs)], axis=-1)

    return clearance


def _interpolated(joint_path: np.ndarray, interval: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Joint vectors ``q_i + s (q_{i+1} - q_i)`` for intervals ``i`` and parameters ``s``: ``(K, M)``."""
    q0 = joint_path[:, interval].T
    q1 = joint_path[:, interval + 1].T
    return q0 + s[:, None] * (q1 - q0)


@dataclass(frozen=True)
class SweptClearance:
    """Least clearance over the whole motion, knots and everything in between.

    ``dmin_swept_m`` is a certified lower bound; ``attained_m`` is the
    clearance actually reached at interval ``interval`` (0-based knot index
    ``i`` of ``[i, i+1]``), parameter ``parameter`` (0 or 1 at a knot); the
    truth lies between.
    """

    dmin_swept_m: float
    attained_m: float
    interval: int
    parameter: float
    evaluations: int  # forward-kinematics evaluations
    within_resolution: bool


def swept_clearance(
    robot: Robot,
    joint_path: np.ndarray,
    link_clearance: LinkClearance,
    resolution_m: float = 1e-4,
    max_depth: int = 40,
    max_evaluations: int = 1_000_000,
    pairs: npt.ArrayLike = (),
) -> SweptClearance:
    """Certified least clearance of the links along the joint-interpolated motion of ``joint_path`` (M, N_k).

    ``link_clearance`` must be 1-Lipschitz in the links' positions: moving
    every point of a link by at most ``delta`` changes its clearance by at
    most ``delta`` (true of any distance to a static set, eq. 10 included).
    On interval ``i`` every point of link ``l`` moves by at most
    ``|s - s'|`` times the link's :func:`displacement_bound` for the whole
    step, which is the slope :func:`certified_minimum` needs.  The result is
    at most ``resolution_m`` below the clearance actually attained.

    With ``pairs`` ``(S, 2)`` (link indices), ``link_clearance`` returns ``n_links + S``
    channels, the last ``S`` the distances between the two links of each pair, whose
    slope is the sum of the two links' (:func:`pair_displacement_bound`).
    """
    joint_path = np.asarray(joint_path, dtype=float)
    radii = point_reach_radii(robot)
    per_link = link_displacement_bound(displacement_bound(radii, np.diff(joint_path, axis=1).T),
                                       robot.chain.link_ends)
    slopes = np.concatenate([per_link, pair_displacement_bound(per_link, pairs)], axis=-1)

    def bound(interval: np.ndarray, width: np.ndarray, f_a: np.ndarray, f_b: np.ndarray) -> np.ndarray:
        return cone_lower_bound(f_a, f_b, slopes[interval] * width[:, None])

    def values_at(interval: np.ndarray, s: np.ndarray) -> np.ndarray:
        return link_clearance(chain_points(robot, _interpolated(joint_path, interval, s)))

    knot_values = link_clearance(chain_points(robot, joint_path.T))
    m = certified_minimum(values_at, knot_values, bound, resolution_m, max_depth, max_evaluations)
    return SweptClearance(
        dmin_swept_m=m.lower_bound,
        attained_m=m.attained,
        interval=m.interval,
        parameter=m.parameter,
        evaluations=m.evaluations,
        within_resolution=m.within_resolution,
    )


@dataclass(frozen=True)
class SweptDeviation:
    """Largest deviation E of the tool from the desired path over the whole motion.

    ``max_deviation_m`` is a certified upper bound; ``attained_m`` is the
    deviation actually reached at interval ``interval``, parameter
    ``parameter``; the truth lies between.
    """

    max_deviation_m: float
    attained_m: float
    interval: int
    parameter: float
    evaluations: int  # forward-kinematics evaluations
    within_resolution: bool


def chord_bulge(curvature: np.ndarray, width: np.ndarray) -> np.ndarray:
    """Largest distance of a curve from its chord over a parameter span ``width`` if ``|e''| <= curvature``.

    Interpolation error: ``|e(s) - chord(s)| <= curvature (s - a)(b - s) / 2
    <= curvature width^2 / 8`` (for a vector curve, apply the scalar bound
    to the component along the error).  A unit circle swept through 0.5 rad
    (curvature 0.25 per unit parameter squared) has sagitta
    ``1 - cos(0.25) = 0.0311 <= 0.03125``:

    >>> float(chord_bulge(np.array(0.25), np.array(1.0)))
    0.03125
    """
    return np.asarray(curvature) * np.asarray(width) ** 2 / 8.0


def deviation_upper_bound(
    e_a: np.ndarray, e_b: np.ndarray, change: np.ndarray, bulge: np.ndarray
) -> np.ndarray:
    """Largest deviation E on a sub-interval given its end values ``e_a``, ``e_b``: the smaller of two bounds.

    * E changes by at most ``change`` over the sub-interval: the cone bound
      (:func:`cone_lower_bound`, mirrored).
    * The error vector ``desired - tool`` strays at most ``bulge`` (in the L1
      norm) from its chord, and E, a norm, is convex, so it is at most
      ``max(e_a, e_b)`` on the chord and ``bulge`` more off it.

    The first is what makes the bisection converge; the second, quadratic in
    the width, is what makes it fast on a path that follows the desired one.

    >>> deviation_upper_bound(np.array([0.0, 0.0]), np.array([0.0, 0.002]), np.array([0.1, 0.001]),
    ...                       np.array([0.001, 0.01])).round(12).tolist()
    [0.001, 0.002]
    """
    return np.minimum(-cone_lower_bound(-e_a, -e_b, change), np.maximum(e_a, e_b) + bulge)


def deviation_rates(
    radii: np.ndarray, joint_path: np.ndarray, desired_task: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per interval ``(N_k - 1,)``: the slope of E and the curvature of the error vector, both in L1.

    Slope: the desired point moves by ``||d_{i+1} - d_i||_1`` over the step;
    the tool point travels at most its :func:`displacement_bound` ``B`` in the
    Euclidean norm, at most ``sqrt(N) B`` in the L1 norm over ``N`` tracked
    coordinates.  Curvature: the desired path is straight, so the error
    vector's second derivative is the tool's, at most ``sqrt(N)`` times
    :func:`acceleration_bound` in L1.

    >>> from cgaplan.model.robot import planar_2r
    >>> r = point_reach_radii(planar_2r())
    >>> q, d = np.array([[0.0, 0.2], [0.0, -0.1]]), np.array([[0.0, 0.0], [0.03, 0.04]])
    >>> slope, curv = deviation_rates(r, q, d)
    >>> # slope 0.07 + sqrt(2) (0.2 * 1.0 + 0.1 * 0.5); curvature sqrt(2) (0.2 * 0.2 * 1.0 + 0.1 * 0.5 * 0.5)
    >>> slope.round(12).tolist(), curv.round(12).tolist()
    ([0.423553390593], [0.091923881554])
    """
    dq = np.diff(joint_path, axis=1).T
    root_n = np.sqrt(desired_task.shape[1])
    desired_step = np.abs(np.diff(desired_task, axis=0)).sum(axis=1)
    slope = desired_step + root_n * displacement_bound(radii, dq)[:, -1]
    return slope, root_n * acceleration_bound(radii, dq)[:, -1]


def max_deviation_between_knots(
    robot: Robot,
    joint_path: np.ndarray,
    desired_task: np.ndarray,
    task_index: npt.ArrayLike,
    resolution_m: float = 1e-5,
    max_depth: int = 40,
    max_evaluations: int = 1_000_000,
) -> SweptDeviation:
    """Certified largest deviation E of the interpolated tool point from the interpolated desired path.

    ``joint_path`` ``(M, N_k)``; ``desired_task`` ``(N_k, N)``: the desired
    knots on the tracked coordinates ``task_index``.  Between knots the
    desired point is the linear interpolation of the desired knots at the
    same parameter; E is eq. 13's L1 norm (:func:`point_deviation`).  The
    result is at most ``resolution_m`` above the deviation actually attained.
    """
    joint_path = np.asarray(joint_path, dtype=float)
    desired_task = np.asarray(desired_task, dtype=float)
    task = np.asarray(task_index, dtype=np.int64)
    slope, curvature = deviation_rates(point_reach_radii(robot), joint_path, desired_task)

    def bound(interval: np.ndarray, width: np.ndarray, f_a: np.ndarray, f_b: np.ndarray) -> np.ndarray:
        # f is -E: the least -E is minus the largest E
        change = (slope[interval] * width)[:, None]
        bulge = chord_bulge(curvature[interval], width)[:, None]
        return -deviation_upper_bound(-f_a, -f_b, change, bulge)

    def negative_deviation(q: np.ndarray, desired: np.ndarray) -> np.ndarray:
        tool = chain_points(robot, q)[..., -1, :][..., task]
        return -point_deviation(desired, tool)[:, None]

    def values_at(interval: np.ndarray, s: np.ndarray) -> np.ndarray:
        d0, d1 = desired_task[interval], desired_task[interval + 1]
        return negative_deviation(_interpolated(joint_path, interval, s), d0 + s[:, None] * (d1 - d0))

    knot_values = negative_deviation(joint_path.T, desired_task)
    m = certified_minimum(values_at, knot_values, bound, resolution_m, max_depth, max_evaluations)
    return SweptDeviation(
        max_deviation_m=-m.lower_bound,
        attained_m=-m.attained,
        interval=m.interval,
        parameter=m.parameter,
        evaluations=m.evaluations,
        within_resolution=m.within_resolution,
    )


@dataclass(frozen=True)
class SweptOrientationError:
    """Largest orientation error over the whole motion: ``max_error_rad`` is a certified upper
    bound, ``attained_rad`` an error actually reached (interval, parameter as for
    :class:`SweptClearance`); the truth lies between."""

    max_error_rad: float
    attained_rad: float
    interval: int
    parameter: float
    evaluations: int  # forward-kinematics evaluations
    within_resolution: bool


def desired_turns(task: OrientationTask) -> np.ndarray:
    """Per interval ``(N_k - 1,)``: the angle the desired orientation turns through, radians
    (between consecutive rotations for a pose, consecutive axes for an axis; 0 when free).

    >>> from cgaplan.model.task import rpy_to_matrix
    >>> pose = OrientationTask("pose", rotations=rpy_to_matrix([[0.0, 0.0, 0.0], [0.0, 0.0, 0.3]]))
    >>> desired_turns(pose).round(12).tolist()
    [0.3]
    """
    if task.rotations is not None:
        return rotation_angle(task.rotations[:-1], task.rotations[1:])
    if task.axes is not None:
        return angle_between_axes(task.axes[:-1], task.axes[1:])
    return np.zeros(0)


def desired_between(task: OrientationTask, interval: np.ndarray, s: np.ndarray) -> OrientationTask:
    """The desired orientation at parameters ``s`` of ``interval``: the shortest turn from one
    knot's to the next at constant speed (:func:`~cgaplan.model.task.slerp`, as the path is
    resampled), as a task of ``len(s)`` knots."""
    if task.rotations is not None:
        return OrientationTask("pose", rotations=slerp(task.rotations[interval], task.rotations[interval + 1], s),
                               tolerance_rad=task.tolerance_rad)
    assert task.axes is not None
    return OrientationTask("axis", axes=slerp_axes(task.axes[interval], task.axes[interval + 1], s),
                           tolerance_rad=task.tolerance_rad)


def turn_chord_bound(error_a: np.ndarray, error_b: np.ndarray, bulge: np.ndarray) -> np.ndarray:
    """Largest angle error on a sub-interval whose ends have errors ``error_a``, ``error_b``
    (radians), when the error's chord ``c = 2 sin(angle / 2)`` strays at most ``bulge`` from
    its linear interpolation.

    The chord is the distance between the tool's and the desired z axes (an axis task), or
    ``||R - R_d||_F / sqrt(2)`` (a pose): the norm of a smooth vector curve, convex, so it is at
    most ``max(c_a, c_b)`` on the straight line between its ends and the curve's bulge more off
    it (:func:`chord_bulge`).  The curvature behind the bulge: the tool frame turns at angular
    velocity ``w`` with ``|w| <= W`` and ``|w'| <= W^2 / 2`` (each joint axis turns with the joints
    before it), so ``|R''| <= |w'| + |w|^2 <= 1.5 W^2`` per unit parameter squared (Frobenius
    ``/ sqrt(2)``, and for the z axis alone); the desired orientation turns at a constant rate
    ``t``, ``|R_d''| = t^2``.

    >>> turn_chord_bound(np.array([0.0, 0.1]), np.array([0.0, 0.2]), np.array([0.0, 0.0])).round(12).tolist()
    [0.0, 0.2]
    >>> float(turn_chord_bound(np.array(0.0), np.array(0.0), np.array(2 * np.sin(0.05))).round(12))
    0.1
    """
    chord = 2.0 * np.sin(0.5 * np.maximum(error_a, error_b)) + bulge
    return 2.0 * np.arcsin(np.minimum(1.0, 0.5 * chord))


def max_orientation_error_between_knots(
    robot: Robot,
    joint_path: np.ndarray,
    task: OrientationTask,
    resolution_rad: float = 1e-5,
    max_depth: int = 40,
    max_evaluations: int = 1_000_000,
) -> SweptOrientationError:
    """Certified largest orientation error of the interpolated tool against the interpolated
    desired orientation (:func:`desired_between`), radians; 0 where the orientation is free.

    The error is the knots' own (:func:`~cgaplan.objective.reference.orientation_error`):
    the geodesic angle for a pose, the angle between the z axes for an axis; both are
    distances on a sphere or on SO(3), so by the triangle inequality they change no faster
    than the tool frame turns plus the desired orientation turns.  Along ``q_i + s dq`` the
    tool frame's angular velocity is ``sum_k dq_k w_k`` with unit joint axes ``w_k``, at
    most ``W = sum_k |dq_k|`` per unit ``s``.  That slope gives the cone bound of
    :func:`cone_lower_bound`; :func:`turn_chord_bound` gives a second one, quadratic in the
    width, which keeps the bisection short where the tool follows the desired orientation
    closely.  The result is at most ``resolution_rad`` above an error actually attained.
    """
    joint_path = np.asarray(joint_path, dtype=float)
    n_knots = joint_path.shape[1]
    if not task.tracked or n_knots < 2:
        return SweptOrientationError(0.0, 0.0, 0, 0.0, 0, True)
    tool_turn = np.abs(np.diff(joint_path, axis=1)).sum(axis=0)
    desired_turn = desired_turns(task)
    slope = tool_turn + desired_turn
    curvature = 1.5 * tool_turn ** 2 + desired_turn ** 2

    def bound(interval: np.ndarray, width: np.ndarray, f_a: np.ndarray, f_b: np.ndarray) -> np.ndarray:
        # f is minus the error: the least -error is minus the largest error
        cone = cone_lower_bound(f_a, f_b, (slope[interval] * width)[:, None])
        return np.maximum(cone, -turn_chord_bound(-f_a, -f_b, chord_bulge(curvature[interval], width)[:, None]))

    def values_at(interval: np.ndarray, s: np.ndarray) -> np.ndarray:
        rotations = tool_frame(robot, _interpolated(joint_path, interval, s))[..., :3, :3]
        return -orientation_error(desired_between(task, interval, s), rotations)[:, None]

    knot_values = -orientation_error(task, tool_frame(robot, joint_path.T)[..., :3, :3])[:, None]
    m = certified_minimum(values_at, knot_values, bound, resolution_rad, max_depth, max_evaluations)
    return SweptOrientationError(
        max_error_rad=-m.lower_bound,
        attained_rad=-m.attained,
        interval=m.interval,
        parameter=m.parameter,
        evaluations=m.evaluations,
        within_resolution=m.within_resolution,
    )
