"""Time parametrisation: a joint path at knots becomes a trajectory a controller can run.

Every trajectory here is the composition ``q(t) = p(s(t))`` of

* a *geometric path* ``p(s)``: one cubic spline (C2) per joint through the
  knots, over a path parameter ``s`` (knot index, tool arc length or time), and
* a *time law* ``s(t)`` (:class:`TimeLaw`): constant path acceleration on each
  interval of a grid, which is the form TOPP-RA's solution takes and the form
  of a trapezoidal speed profile,

so that ``qd = p'(s) sd`` and ``qdd = p''(s) sd^2 + p'(s) sdd`` (chain rule).
Three ways to choose them (:func:`time_parametrise`):

``'duration'``
    the knot times are given; ``s`` is time, the spline is clamped (zero
    velocity at both ends: the robot starts and ends at rest) and the limits are
    only checked.
``'tool-speed'``
    ``s`` is the tool's Cartesian arc length through the knots (the speed along a
    weld seam is what matters), driven at the given speed with a constant
    acceleration ramp at each end.
``'time-optimal'``
    ``s`` is the knot index (scaled) and toppra finds the fastest ``s(t)``, at
    rest at both ends, under the joint velocity and acceleration limits.

Between knots the spline is not the straight joint-space chord that the swept
collision check certifies; :func:`chord_deviation_rad` gives how far it strays
per joint (``Trajectory.max_chord_deviation_rad``), to be added as a margin.

Limits are checked on the output, densely between knots and grid points
(:data:`CHECK_SAMPLES`), not only at the knots.  Needs the ``trajectory`` extra
(toppra, and scipy through it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Literal

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    # imported where a path is timed: a solve without timing never pays for scipy.interpolate
    from scipy.interpolate import CubicSpline

    from cgaplan.model.problem import Problem

Method = Literal["time-optimal", "tool-speed", "duration"]

# Samples per interval between consecutive knot/grid times in the dense limit
# check: the interval's two ends plus this many minus one inside, then each
# peak re-evaluated where a parabola through its neighbours puts it, which leaves
# an error of fourth order in the spacing (see tests/test_timing.py).
CHECK_SAMPLES = 16

# Ratios up to this above 1 are rounding (a time-optimal result is stretched to
# a ratio of exactly 1), not a limit broken.
RATIO_ROUNDING = 1e-9


def keeps_limits(ratio: float) -> bool:
    """Whether a limit use ``ratio`` (the share of a limit used) keeps the limit: at most 1, up to
    :data:`RATIO_ROUNDING`.

    >>> keeps_limits(1.0 + 1e-12), keeps_limits(1.001)
    (True, False)
    """
    return ratio <= 1.0 + RATIO_ROUNDING

# TOPP-RA grid: at least this many intervals, and at least GRID_PER_KNOT per knot
# interval, evenly spaced so that the knots are grid points.  toppra holds the
# constraints at grid points with a constant path acceleration between; the
# output is re-checked densely and stretched to hold everywhere, so the grid only
# sets how close to the true optimum the duration comes: the excess falls as
# 1 / intervals, about 0.1-0.3 % at 400 on the test paths.
GRID_INTERVALS = 400
GRID_PER_KNOT = 4


@dataclass(frozen=True)
class TimeLaw:
    """Path parameter ``s(t)`` with a constant path acceleration on each grid interval.

    ``grid_s`` (G,) path parameter, ``grid_t_s`` (G,) times, ``grid_sd`` (G,)
    path speed ds/dt at the grid points, ``segment_sdd`` (G - 1,) the constant
    d2s/dt2 on each interval.  On interval ``i``, with ``tau = t - grid_t_s[i]``:
    ``s = s_i + sd_i tau + sdd_i tau^2 / 2``.
    """

    grid_s: np.ndarray
    grid_t_s: np.ndarray
    grid_sd: np.ndarray
    segment_sdd: np.ndarray

    def segment_of(self, time_s: np.ndarray) -> np.ndarray:
        """Index of the grid interval holding each time (the later one at a grid time)."""
        idx = np.searchsorted(self.grid_t_s, time_s, side="right") - 1
        return np.clip(idx, 0, len(self.segment_sdd) - 1)

    def state(self, time_s: np.ndarray, segment: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(s, sd, sdd)`` at each time, on the given grid interval of each.

        >>> law = constant_acceleration_law(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 0.0]))
        >>> [v.tolist() for v in law.state(np.array([1.0, 3.0]), np.array([0, 1]))]
        [[0.25, 1.75], [0.5, 0.5], [0.5, -0.5]]
        """
        tau = time_s - self.grid_t_s[segment]
        sd0 = self.grid_sd[segment]
        sdd = self.segment_sdd[segment]
        s = self.grid_s[segment] + sd0 * tau + 0.5 * sdd * tau**2
        # rounding must not carry s past the ends of the spline
        return np.clip(s, self.grid_s[0], self.grid_s[-1]), sd0 + sdd * tau, sdd

    def at(self, time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(s, sd, sdd)`` at each time; at a grid time, sdd is the following interval's."""
        time_s = np.asarray(time_s, dtype=float)
        return self.state(time_s, self.segment_of(time_s))

    def time_at(self, s: np.ndarray) -> np.ndarray:
        """The time at which the path parameter reaches each ``s`` (the inverse of :meth:`at`).

        On an interval where the path speed grows, ``tau`` after its start solves
        ``sdd tau^2 / 2 + sd_0 tau = ds``: ``tau = 2 ds / (sd_0 + sqrt(sd_0^2 + 2 sdd ds))``;
        where it falls, the same form runs back from the interval's end with
        ``sd_1`` and ``|sdd|``.  Both add positive terms only, so a point near a
        stop (speed 0) keeps its digits; the square root of a difference that
        should vanish would lose half of them.

        >>> law = constant_acceleration_law(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 0.0]))
        >>> law.time_at(np.array([0.25, 1.0, 1.75, 2.0])).tolist()
        [1.0, 2.0, 3.0, 4.0]
        """
        s = np.clip(np.asarray(s, dtype=float), self.grid_s[0], self.grid_s[-1])
        i = np.clip(np.searchsorted(self.grid_s, s, side="right") - 1, 0, len(self.segment_sdd) - 1)
        sdd = self.segment_sdd[i]
        rising = sdd >= 0.0
        ds = np.where(rising, s - self.grid_s[i], self.grid_s[i + 1] - s)
        sd = np.where(rising, self.grid_sd[i], self.grid_sd[i + 1])
        with np.errstate(invalid="ignore", divide="ignore"):
            tau = np.where(ds > 0.0, 2.0 * ds / (sd + np.sqrt(sd**2 + 2.0 * np.abs(sdd) * ds)), 0.0)
        return np.where(rising, self.grid_t_s[i] + tau, self.grid_t_s[i + 1] - tau)

    def stretched(self, factor: float) -> TimeLaw:
        """The same path run ``factor`` times slower: t -> factor t, sd / factor, sdd / factor^2.

        >>> law = constant_acceleration_law(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 0.0]))
        >>> law.stretched(2.0).grid_t_s.tolist(), law.stretched(2.0).segment_sdd.tolist()
        ([0.0, 4.0, 8.0], [0.125, -0.125])
        """
        return TimeLaw(self.grid_s, self.grid_t_s * factor, self.grid_sd / factor,
                       self.segment_sdd / factor**2)


def constant_acceleration_law(grid_s: np.ndarray, grid_sd: np.ndarray) -> TimeLaw:
    """The time law through path speeds ``grid_sd`` at ``grid_s``, constant acceleration between.

    Per interval: ``sdd = (sd_1^2 - sd_0^2) / (2 ds)`` and ``dt = 2 ds / (sd_0 + sd_1)``
    (uniform acceleration), times from 0.  Speed 0 at both ends of an interval
    would never leave it, so it is refused.

    >>> law = constant_acceleration_law(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 0.0]))
    >>> law.grid_t_s.tolist(), law.segment_sdd.tolist()
    ([0.0, 2.0, 4.0], [0.5, -0.5])
    """
    grid_s = np.asarray(grid_s, dtype=float)
    grid_sd = np.asarray(grid_sd, dtype=float)
    ds = np.diff(grid_s)
    pair = grid_sd[:-1] + grid_sd[1:]
    if np.any(pair <= 0.0):
        raise ValueError("grid_sd: the path speed is zero at both ends of an interval")
    dt = 2.0 * ds / pair
    sdd = (grid_sd[1:] ** 2 - grid_sd[:-1] ** 2) / (2.0 * ds)
    return TimeLaw(grid_s, np.concatenate([[0.0], np.cumsum(dt)]), grid_sd, sdd)


def identity_law(time_s: np.ndarray) -> TimeLaw:
    """``s = t`` on the given times: for a geometric path already parametrised by time.

    >>> identity_law(np.array([0.0, 0.5, 2.0])).at(np.array([1.25]))[0].tolist()
    [1.25]
    """
    time_s = np.asarray(time_s, dtype=float)
    return TimeLaw(time_s, time_s, np.ones_like(time_s), np.zeros(len(time_s) - 1))


def arc_length_m(points_m: np.ndarray) -> np.ndarray:
    """Cumulative length of the polyline through ``points_m`` (N, 3), starting at 0.

    >>> arc_length_m(np.array([[0.0, 0, 0], [3, 4, 0], [3, 4, 12]])).tolist()
    [0.0, 5.0, 17.0]
    """
    seg = np.linalg.norm(np.diff(points_m, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def chord_deviation_rad(path: CubicSpline) -> np.ndarray:
    """Largest ``|spline - straight chord|`` per joint over all knot intervals, (M,).

    On an interval of width ``h`` the difference ``e(x)`` between the cubic and
    the chord is a cubic with ``e(0) = e(h) = 0``: ``e = c3 x^3 + c2 x^2 + (c1 - m) x``
    with ``m`` the chord's slope, so its extreme lies at a root of the quadratic
    ``e'(x)`` in ``[0, h]``; it is evaluated there exactly (no sampling).

    >>> from scipy.interpolate import CubicSpline
    >>> p = CubicSpline([0.0, 1.0, 2.0], [[0.0], [1.0], [0.0]])  # not-a-knot: y = 2x - x^2
    >>> chord_deviation_rad(p).tolist()
    [0.25]
    """
    c = np.asarray(path.c, dtype=float)  # (4, intervals, M): c[0] x^3 + c[1] x^2 + c[2] x + c[3]
    h = np.diff(path.x)[:, None]
    e3, e2 = c[0], c[1]
    e1 = -(e3 * h**2 + e2 * h)  # c[2] - m, the chord's slope being m = c[0] h^2 + c[1] h + c[2]
    # roots of e' = 3 e3 x^2 + 2 e2 x + e1, the linear case where e3 vanishes included
    a, b = 3.0 * e3, 2.0 * e2
    disc = np.sqrt(np.maximum(b**2 - 4.0 * a * e1, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        roots = np.where(np.abs(a) > 0.0, [(-b + disc) / (2.0 * a), (-b - disc) / (2.0 * a)],
                         np.where(b != 0.0, -e1 / b, 0.0))
    x = np.clip(np.nan_to_num(roots, nan=0.0), 0.0, h)
    return np.abs(e3 * x**3 + e2 * x**2 + e1 * x).max(axis=(0, 1))


def limit_ratios(values: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """``|value| / limit`` per sample and joint, values (S, M), limits (M,).

    >>> limit_ratios(np.array([[1.0, -3.0]]), np.array([2.0, 2.0])).tolist()
    [[0.5, 1.5]]
    """
    return np.abs(values) / limits


@dataclass(frozen=True)
class LimitUse:
    """The largest share of a limit the trajectory uses: which joint (0-based), where, how much."""

    joint: int
    knot: int  # the knot nearest in time (0-based)
    time_s: float
    quantity: Literal["velocity", "acceleration"]
    ratio: float  # |value| / limit; above 1 the limit is broken


@dataclass(frozen=True)
class Trajectory:
    """A joint trajectory at the knots (knots x joints) and the continuous one behind it.

    ``path`` is the geometric spline ``p(s)`` and ``law`` the time law ``s(t)``;
    :meth:`sample` evaluates their composition anywhere in ``[time_s[0], time_s[-1]]``.
    Accelerations at a knot are the ones just after it (a time-optimal or
    tool-speed law changes its path acceleration at grid points).
    ``limits_hold`` is True when no limit is given.
    """

    time_s: np.ndarray  # (N_k,)
    positions_rad: np.ndarray  # (N_k, M)
    velocities_rad_s: np.ndarray  # (N_k, M)
    accelerations_rad_s2: np.ndarray  # (N_k, M)
    duration_s: float
    method: Method
    limits_hold: bool
    worst: LimitUse | None
    velocity_limits_rad_s: np.ndarray | None
    acceleration_limits_rad_s2: np.ndarray | None
    max_chord_deviation_rad: np.ndarray  # (M,) spline vs straight joint chord between knots
    path: CubicSpline
    law: TimeLaw

    def sample(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, qd, qdd)``, each (S, M), at the given times (seconds from the same origin as ``time_s``)."""
        times_s = np.atleast_1d(np.asarray(times_s, dtype=float))
        span = self.time_s[-1] - self.time_s[0]
        if np.any(times_s < self.time_s[0] - 1e-12 * span) or np.any(times_s > self.time_s[-1] + 1e-12 * span):
            raise ValueError(f"times_s: outside the trajectory's [{self.time_s[0]}, {self.time_s[-1]}] s")
        return _compose(self.path, self.law, times_s, self.law.segment_of(times_s))


def _compose(path: CubicSpline, law: TimeLaw, time_s: np.ndarray,
             segment: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Chain rule: ``q = p(s)``, ``qd = p'(s) sd``, ``qdd = p''(s) sd^2 + p'(s) sdd``."""
    s, sd, sdd = law.state(time_s, segment)
    dp = path(s, 1)
    return path(s), dp * sd[:, None], path(s, 2) * (sd**2)[:, None] + dp * sdd[:, None]


def parabolic_peaks(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Where the parabola through each column's largest sample and its two neighbours peaks, (P, M).

    ``x`` (P, S) evenly spaced points of P pieces, ``y`` (P, S, M) samples there.
    Re-evaluating a smooth function at the vertex leaves an error of fourth
    order in the spacing, where the largest sample alone leaves one of second
    order.  The largest sample itself stands where the samples around it are not
    concave; a largest sample at a piece end is taken as is (a neighbouring piece
    holds that side).

    >>> x = np.array([[0.0, 1.0, 2.0, 3.0]])
    >>> parabolic_peaks(x, -((x[..., None] - 1.25) ** 2)).tolist()  # a parabola: exact
    [[1.25]]
    """
    n = y.shape[1]
    k = np.clip(np.argmax(y, axis=1), 1, n - 2)[:, None, :]  # (P, 1, M)
    lo, mid, hi = (np.take_along_axis(y, k + d, axis=1)[:, 0, :] for d in (-1, 0, 1))
    curve = lo - 2.0 * mid + hi
    with np.errstate(invalid="ignore", divide="ignore"):
        shift = np.where(curve < 0.0, 0.5 * (lo - hi) / curve, 0.0)
    step = (x[:, 1] - x[:, 0])[:, None]
    return np.take_along_axis(x, k[:, 0, :], axis=1) + np.clip(shift, -1.0, 1.0) * step


def peak_limit_uses(path: CubicSpline, law: TimeLaw, knot_time_s: np.ndarray,
                    velocity_limits: np.ndarray | None, acceleration_limits: np.ndarray | None,
                    per_interval: int = CHECK_SAMPLES) -> list[LimitUse]:
    """The largest share of each given limit the trajectory uses, one :class:`LimitUse` per limit.

    Sampled at ``per_interval + 1`` evenly spaced times on every interval between
    consecutive knot and grid times, both ends included and each end taken with its
    interval's own path acceleration (both one-sided values at a grid point are
    seen), then refined at each interval's and joint's peak (:func:`parabolic_peaks`).
    """
    cuts = np.unique(np.concatenate([law.grid_t_s, knot_time_s]))
    t = cuts[:-1, None] + np.diff(cuts)[:, None] * np.linspace(0.0, 1.0, per_interval + 1)  # (P, S)
    segment = law.segment_of(cuts[:-1])
    n_p, n_s = t.shape
    _, qd, qdd = _compose(path, law, t.ravel(), np.repeat(segment, n_s))
    uses = []
    Quantity = Literal["velocity", "acceleration"]
    checks: tuple[tuple[Quantity, int, np.ndarray, np.ndarray | None], ...] = (
        ("velocity", 1, qd, velocity_limits), ("acceleration", 2, qdd, acceleration_limits))
    for quantity, order, values, limits in checks:
        if limits is None:
            continue
        m = len(limits)
        ratio = limit_ratios(values, limits).reshape(n_p, n_s, m)
        t_peak = parabolic_peaks(t, ratio)  # (P, M)
        at_peak = _compose(path, law, t_peak.ravel(), np.repeat(segment, m))[order]
        peak = limit_ratios(at_peak, limits)[np.arange(n_p * m), np.tile(np.arange(m), n_p)].reshape(n_p, m)
        cand_t = np.concatenate([np.repeat(t.ravel(), m), t_peak.ravel()])
        cand_j = np.concatenate([np.tile(np.arange(m), n_p * n_s), np.tile(np.arange(m), n_p)])
        cand_r = np.concatenate([ratio.ravel(), peak.ravel()])
        i = int(np.argmax(cand_r))
        knot = int(np.argmin(np.abs(knot_time_s - cand_t[i])))
        uses.append(LimitUse(joint=int(cand_j[i]), knot=knot, time_s=float(cand_t[i]), quantity=quantity,
                             ratio=float(cand_r[i])))
    return uses


def _assemble(method: Method, path: CubicSpline, law: TimeLaw, knot_s: np.ndarray,
              velocity_limits: np.ndarray | None, acceleration_limits: np.ndarray | None,
              knot_time_s: np.ndarray | None = None) -> Trajectory:
    """Knot states, the dense limit check and the chord deviation of one (path, law) pair."""
    t_k = law.time_at(knot_s) if knot_time_s is None else knot_time_s
    _, qd_k, qdd_k = _compose(path, law, t_k, law.segment_of(t_k))
    uses = peak_limit_uses(path, law, t_k, velocity_limits, acceleration_limits)
    worst = max(uses, key=lambda u: u.ratio) if uses else None
    return Trajectory(
        time_s=t_k, positions_rad=path(knot_s), velocities_rad_s=qd_k, accelerations_rad_s2=qdd_k,
        duration_s=float(t_k[-1] - t_k[0]), method=method,
        limits_hold=worst is None or keeps_limits(worst.ratio), worst=worst,
        velocity_limits_rad_s=velocity_limits, acceleration_limits_rad_s2=acceleration_limits,
        max_chord_deviation_rad=chord_deviation_rad(path), path=path, law=law)


def _checked_limits(value: ArrayLike | None, name: str, n_joints: int) -> np.ndarray | None:
    if value is None:
        return None
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n_joints,) or not np.all(np.isfinite(arr)) or not np.all(arr > 0.0):
        raise ValueError(f"{name}: give {n_joints} positive finite values, one per joint, not {value!r}")
    return arr


def _increasing(value: ArrayLike, name: str, n_knots: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n_knots,) or not np.all(np.isfinite(arr)) or not np.all(np.diff(arr) > 0.0):
        raise ValueError(f"{name}: give {n_knots} finite, strictly increasing values, one per knot")
    return arr


def time_parametrise(joint_path: ArrayLike, *, velocity_limits: ArrayLike | None = None,
                     acceleration_limits: ArrayLike | None = None, tool_path: ArrayLike | None = None,
                     tool_speed_m_s: float | None = None, knot_times_s: ArrayLike | None = None) -> Trajectory:
    """Time a joint path ``(N_k, M)`` (radians): duration, tool-speed or time-optimal (module doc).

    * ``knot_times_s`` (N_k,): those times exactly; limits are checked, not imposed.
    * ``tool_path`` (N_k, 3, metres) with ``tool_speed_m_s``: constant speed along
      the tool's arc length, ramps at the ends within ``acceleration_limits``.
    * otherwise: time-optimal under ``velocity_limits`` (rad/s) and
      ``acceleration_limits`` (rad/s^2), both needed, each (M,).
    """
    q = np.asarray(joint_path, dtype=float)
    if q.ndim != 2 or q.shape[0] < 2 or not np.all(np.isfinite(q)):
        raise ValueError("joint_path: give finite joint angles as (N_k knots, M joints), N_k >= 2")
    n_k, m = q.shape
    vmax = _checked_limits(velocity_limits, "velocity_limits", m)
    amax = _checked_limits(acceleration_limits, "acceleration_limits", m)
    if (tool_path is None) != (tool_speed_m_s is None):
        missing = "tool_speed_m_s" if tool_speed_m_s is None else "tool_path"
        raise ValueError(f"{missing}: tool_path and tool_speed_m_s go together")
    if knot_times_s is not None and tool_speed_m_s is not None:
        raise ValueError("knot_times_s: give either knot times or a tool speed, not both")
    if knot_times_s is not None:
        return _duration_timing(q, _increasing(knot_times_s, "knot_times_s", n_k), vmax, amax)
    if tool_path is not None and tool_speed_m_s is not None:
        return _tool_speed_timing(q, tool_path, tool_speed_m_s, vmax, amax)
    if vmax is None or amax is None:
        missing = "velocity_limits" if vmax is None else "acceleration_limits"
        raise ValueError(f"{missing}: the time-optimal timing needs both velocity and acceleration "
                         "limits (or give knot_times_s, or tool_path and tool_speed_m_s)")
    return _time_optimal_timing(q, vmax, amax)


def _duration_timing(q: np.ndarray, knot_times_s: np.ndarray, velocity_limits: np.ndarray | None,
                     acceleration_limits: np.ndarray | None) -> Trajectory:
    """The given knot times, one clamped cubic spline in time through the knots.

    Clamped (zero velocity at the first and last knot) because the robot starts
    and ends at rest; the other C2 choices (not-a-knot, natural) would start it moving.
    """
    from scipy.interpolate import CubicSpline

    path = CubicSpline(knot_times_s, q, bc_type="clamped")
    return _assemble("duration", path, identity_law(knot_times_s), knot_times_s,
                     velocity_limits, acceleration_limits, knot_time_s=knot_times_s)


def ramp_length_m(path: CubicSpline, speed_m_s: float, acceleration_limits: np.ndarray,
                  from_end: bool) -> float | None:
    """Shortest constant-acceleration ramp between rest and ``speed_m_s`` keeping joint accelerations in limits.

    Ramping over the first ``d`` of arc length with path acceleration ``a = v^2 / (2 d)``
    gives ``sd^2 = 2 a r`` at distance ``r`` into the ramp, so
    ``qdd = p'' sd^2 + p' a = a (2 r p'' + p')``: ``d`` is the smallest candidate with
    ``a max_{r <= d} |2 r p'' + p'| / amax <= 1``, the candidates being dense samples
    of ``r`` and the peaks between them (:func:`parabolic_peaks`).  From the end,
    ``r`` is the distance left and the path acceleration is ``-a``, so ``p'``
    changes sign.  None when no ramp within the path will do.

    >>> from scipy.interpolate import CubicSpline
    >>> p = CubicSpline([0.0, 1.0, 2.0], [[0.0], [1.0], [2.0]])  # q = s: qdd = a
    >>> ramp_length_m(p, 1.0, np.array([2.0]), from_end=False)  # a = 1 / (2 d) <= 2
    0.25
    """
    h = np.diff(path.x)[::-1] if from_end else np.diff(path.x)
    r = (np.cumsum(h) - h)[:, None] + h[:, None] * np.linspace(0.0, 1.0, CHECK_SAMPLES + 1)  # (P, S)
    sign = -1.0 if from_end else 1.0

    def need(r_m: np.ndarray) -> np.ndarray:
        s = path.x[-1] - r_m if from_end else path.x[0] + r_m
        return np.abs(2.0 * r_m[:, None] * path(s, 2) + sign * path(s, 1)) / acceleration_limits

    m = len(acceleration_limits)
    sampled = need(r.ravel()).reshape(*r.shape, m)
    r_peak = parabolic_peaks(r, sampled)  # (P, M)
    at_peak = need(r_peak.ravel())[np.arange(r_peak.size), np.tile(np.arange(m), len(r))]
    cand_r = np.concatenate([r.ravel(), r_peak.ravel()])
    cand_need = np.concatenate([sampled.max(axis=2).ravel(), at_peak])
    order = np.argsort(cand_r, kind="stable")
    cand_r, worst = cand_r[order], np.maximum.accumulate(cand_need[order])
    with np.errstate(divide="ignore", invalid="ignore"):
        ok = (cand_r > 0.0) & (speed_m_s**2 / (2.0 * cand_r) * worst <= 1.0)
    return float(cand_r[np.argmax(ok)]) if ok.any() else None


def _tool_speed_timing(q: np.ndarray, tool_path: ArrayLike, tool_speed_m_s: float,
                       velocity_limits: np.ndarray | None, acceleration_limits: np.ndarray | None) -> Trajectory:
    """Constant speed along the tool's arc length, with a ramp from and to rest at the ends.

    The path parameter is the arc length of the tool polyline through the knots,
    so between the ramps the tool advances ``tool_speed_m_s`` along the seam.  The
    speed profile is trapezoidal (constant acceleration ramps): with acceleration
    limits each ramp is the shortest keeping every joint within them
    (:func:`ramp_length_m`); without, each ramp spans the first (last) knot interval.
    The joint velocity limits are not imposed (the speed is what was asked for) but
    checked and reported.
    """
    pts = np.asarray(tool_path, dtype=float)
    if pts.shape != (q.shape[0], 3) or not np.all(np.isfinite(pts)):
        raise ValueError(f"tool_path: give finite (N_k, 3) = ({q.shape[0]}, 3) points in metres")
    if not (np.isfinite(tool_speed_m_s) and tool_speed_m_s > 0.0):
        raise ValueError(f"tool_speed_m_s: a positive finite speed, not {tool_speed_m_s!r}")
    s_k = arc_length_m(pts)
    if not np.all(np.diff(s_k) > 0.0):
        raise ValueError("tool_path: consecutive points coincide; the arc length must strictly increase")
    from scipy.interpolate import CubicSpline

    path = CubicSpline(s_k, q, bc_type="not-a-knot")
    length = float(s_k[-1])
    if acceleration_limits is None:
        up: float | None = float(s_k[1])
        down: float | None = float(length - s_k[-2])
    else:
        up = ramp_length_m(path, tool_speed_m_s, acceleration_limits, from_end=False)
        down = ramp_length_m(path, tool_speed_m_s, acceleration_limits, from_end=True)
    if up is None or down is None or up + down > length * (1.0 + 1e-12):
        raise ValueError(f"tool_speed_m_s: {tool_speed_m_s} m/s cannot be reached and left again within "
                         f"the acceleration limits on this {length:.6g} m path")
    v = tool_speed_m_s
    if up + down >= length:
        grid_s, grid_sd = np.array([0.0, up, length]), np.array([0.0, v, 0.0])
    else:
        grid_s, grid_sd = np.array([0.0, up, length - down, length]), np.array([0.0, v, v, 0.0])
    law = constant_acceleration_law(grid_s, grid_sd)
    return _assemble("tool-speed", path, law, s_k, velocity_limits, acceleration_limits)


def _time_optimal_timing(q: np.ndarray, velocity_limits: np.ndarray,
                         acceleration_limits: np.ndarray) -> Trajectory:
    """Fastest rest-to-rest timing of the path under joint velocity and acceleration limits (TOPP-RA).

    The path parameter is the knot index, scaled: it always strictly increases (an
    arc length, in joint or Cartesian space, stalls where consecutive knots
    coincide), and for the scenario's evenly timed knots it gives the same spline,
    up to the end conditions, as the duration timing.  The scale makes ``s`` run
    over ``[0, sum_i max_j |dq_ij| / vmax_j]``, the time the knot steps take at
    full joint speed, so that the path speed is about 1 where the velocity limits
    bind: toppra's solver caps ``sd^2`` and ``|sdd|`` at 1e4
    (``toppra.constants.MAXX``, ``MAXU``) and its tolerances are absolute, and
    with a raw index 100 knots in one second already reach ``sd^2 = 1e4``
    (capping the speed, or failing the solve).  The geometric spline is
    not-a-knot: rest at the ends comes from the path speed, not from flattening
    the path.  toppra enforces the limits at its grid points only (interpolation scheme:
    at both ends of each interval); the result is re-checked densely and, where it
    exceeds a limit between grid points, run slower by the smallest uniform
    factor that brings it back (``sqrt`` of the excess for accelerations).
    """
    # toppra imports matplotlib.pyplot; only pay for it when a time-optimal timing is asked for
    import toppra
    import toppra.algorithm
    import toppra.constraint

    n_k = q.shape[0]
    full_speed_s = float((np.abs(np.diff(q, axis=0)) / velocity_limits).max(axis=1).sum())
    if full_speed_s == 0.0:
        raise ValueError("joint_path: every knot is the same configuration; there is no motion to time")
    per_knot = max(GRID_PER_KNOT, -(-GRID_INTERVALS // (n_k - 1)))
    grid = np.linspace(0.0, full_speed_s, per_knot * (n_k - 1) + 1)
    s_k = grid[::per_knot]
    from scipy.interpolate import CubicSpline

    path = CubicSpline(s_k, q, bc_type="not-a-knot")
    algo = toppra.algorithm.TOPPRA(
        [toppra.constraint.JointVelocityConstraint(velocity_limits),
         toppra.constraint.JointAccelerationConstraint(
             acceleration_limits, discretization_scheme=toppra.constraint.DiscretizationType.Interpolation)],
        toppra.SplineInterpolator(s_k, q, bc_type="not-a-knot"), gridpoints=grid, solver_wrapper="seidel")
    _, sd, _ = algo.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        raise RuntimeError(f"toppra found no timing: {algo.problem_data.return_code}")
    sd = np.maximum(sd, 0.0)
    sd[[0, -1]] = 0.0  # rest was asked for; toppra meets it to its solver tolerance (~1e-9 rad/s)
    law = constant_acceleration_law(grid, sd)
    use = {u.quantity: u.ratio for u in peak_limit_uses(path, law, law.time_at(s_k), velocity_limits,
                                                         acceleration_limits)}
    excess = max(1.0, use["velocity"], float(np.sqrt(use["acceleration"])))
    return _assemble("time-optimal", path, law.stretched(excess), s_k, velocity_limits, acceleration_limits)


def timing_method(problem: "Problem") -> str | None:
    """Which timing of :func:`cgaplan.planner.timing.time_parametrise` the problem asks for (None: none).

    Knot times (a duration with an update rate) are used as given; a tool speed
    drives the tool along its path; joint velocity and acceleration limits alone
    ask for the time-optimal timing.  Raises ValueError, naming the key, for a combination that cannot be timed.
    """
    times, speed = problem.times(), problem.tool_speed
    vmax, amax = problem.velocity_limits, problem.acceleration_limits
    if times is not None and speed is not None:
        raise ValueError("tool_speed: give a tool speed or a path duration with an update rate, not both")
    if times is not None:
        return "duration"
    if speed is not None:
        return "tool-speed"
    if vmax is None and amax is None:
        return None
    if vmax is None or amax is None:
        missing, given = ("velocity_limits", "acceleration") if vmax is None else ("acceleration_limits", "velocity")
        raise ValueError(f"{missing}: the time-optimal timing needs joint velocity and acceleration limits, "
                         f"only {given} limits are given")
    return "time-optimal"


def time_problem_path(problem: "Problem", joint_path_rad) -> Trajectory:
    """A joint path ``(N_k, M)`` of ``problem`` timed as the problem asks (:func:`timing_method`):
    its knot times, its tool speed along the path the tool really traces, or time-optimal
    under its joint limits.  ValueError where the problem gives no timing."""
    from cgaplan.model.kinematics import end_effector

    method = timing_method(problem)
    if method is None:
        raise ValueError("trajectory: the problem has no timing: give knot times (path.duration_s with "
                         "path.update_rate_hz), a tool_speed, or joint velocity and acceleration limits")
    q = np.asarray(joint_path_rad, dtype=float)
    kwargs: dict[str, Any] = {"velocity_limits": problem.velocity_limits,
                              "acceleration_limits": problem.acceleration_limits}
    if method == "duration":
        kwargs["knot_times_s"] = problem.times()
    elif method == "tool-speed":
        # the speed that matters is the tool's own, along the path it really traces
        kwargs.update(tool_path=end_effector(problem.robot, q), tool_speed_m_s=problem.tool_speed)
    return time_parametrise(q, **kwargs)


def limit_use_rule(problem: "Problem") -> Callable[[np.ndarray], float] | None:
    """The largest share of its joint velocity and acceleration limits a joint path ``(N_k, M)`` uses on
    the timing the task fixes (knot times, or a tool speed along the path), checked densely as the
    trajectory is (:func:`time_problem_path`, the one check; :func:`keeps_limits` tells a kept one,
    inf: it cannot be timed so).

    None where that is not a question: no limits given; no timing, or the time-optimal one (which
    keeps them by construction); or scipy (the ``trajectory`` extra) missing, which the command
    line refuses before planning for a timed scenario."""
    import importlib.util

    if problem.velocity_limits is None and problem.acceleration_limits is None:
        return None
    if problem.times() is None and problem.tool_speed is None:
        return None
    if importlib.util.find_spec("scipy") is None:
        return None

    def use(joint_path_rad) -> float:
        try:
            worst = time_problem_path(problem, joint_path_rad).worst
        except (ValueError, RuntimeError):  # e.g. a tool speed the acceleration limits cannot reach on it
            return float("inf")
        return 0.0 if worst is None else worst.ratio

    return use
