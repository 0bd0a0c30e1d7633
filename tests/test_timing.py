"""Time parametrisation, checked on its output: limits at dense samples, hand-worked optima, knots kept.

Tolerance of the dense re-check at 200 000 random times.  The planner's own
check samples each interval between grid/knot times CHECK_SAMPLES + 1 times and
re-evaluates every peak at the vertex of the parabola through its neighbours,
which leaves a fourth-order error in the spacing (1/16 of an interval: ~1e-5 of
the interval's variation); a time-optimal result is stretched until that check
holds.  Measured over 60 random paths: at most 2.5e-10 above a limit, velocity
or acceleration.  The bound below, 1e-6, leaves a wide margin and still fails
a check that looked at knots or plain samples only (~1e-5 missed on the same
paths with 64 plain samples per interval).
"""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from cgaplan.analysis.ik import branch_paths
from cgaplan.model.kinematics import end_effector
from cgaplan.planner.timing import (
    CHECK_SAMPLES,
    chord_deviation_rad,
    constant_acceleration_law,
    ramp_length_m,
    time_parametrise,
)

V_TOL = A_TOL = 1e-6


def smooth_path(rng, n_k: int, m: int) -> np.ndarray:
    """A random smooth joint path (n_k, m): three sine harmonics per joint, decaying amplitudes."""
    u = np.linspace(0.0, 1.0, n_k)[:, None, None]
    k = np.arange(1, 4)[None, None, :]
    amp = rng.normal(0.0, 1.0, (1, m, 3)) / k**2
    phase = rng.uniform(0.0, 2 * np.pi, (1, m, 3))
    return (amp * np.sin(k * np.pi * u + phase)).sum(axis=-1)


def dense_check(traj, n: int = 200_000, seed: int = 0):
    """Ratios |qd|/vmax, |qdd|/amax at random times, ends included (independent of the planner's grid)."""
    t = np.concatenate([[traj.time_s[0], traj.time_s[-1]],
                        np.random.default_rng(seed).uniform(traj.time_s[0], traj.time_s[-1], n)])
    _, qd, qdd = traj.sample(np.sort(t))
    return np.abs(qd) / traj.velocity_limits_rad_s, np.abs(qdd) / traj.acceleration_limits_rad_s2


def bang_bang_time_s(distance: float, v: float, a: float) -> float:
    """Fastest rest-to-rest time over ``distance`` with |qd| <= v, |qdd| <= a (trapezoid or triangle)."""
    if distance >= v**2 / a:
        return distance / v + v / a
    return 2.0 * np.sqrt(distance / a)


@pytest.fixture(scope="module")
def puma_path(seed_problems):
    problem = seed_problems["puma-path1"]
    label, q = branch_paths(problem.robot, problem.desired)[0]
    assert label == "right-arm/elbow-up"
    return problem, q.T  # (N_k, 3)


def random_cases():
    rng = np.random.default_rng(7)
    for _ in range(4):
        n_k, m = int(rng.integers(10, 60)), int(rng.integers(1, 7))
        yield smooth_path(rng, n_k, m), rng.uniform(0.5, 2.0, m), rng.uniform(0.5, 4.0, m)


def assert_time_optimal_output(q, vmax, amax, traj):
    rv, ra = dense_check(traj)
    assert rv.max() <= 1 + V_TOL and ra.max() <= 1 + A_TOL
    assert traj.limits_hold and traj.method == "time-optimal"
    assert np.all(np.diff(traj.time_s) > 0) and traj.time_s[0] == 0.0
    assert traj.duration_s == pytest.approx(traj.time_s[-1])
    assert np.abs(traj.positions_rad - q).max() <= 1e-9
    assert np.abs(traj.velocities_rad_s[[0, -1]]).max() <= 1e-9 * vmax.max()
    # time-optimal, not merely feasible: some limit is met, and bang-bang, some limit is
    # nearly met nearly all the time
    assert max(rv.max(), ra.max()) >= 1 - 1e-6
    assert np.mean(np.maximum(rv, ra).max(axis=1) >= 0.9) >= 0.9
    # no timing can beat one joint's own rest-to-rest optimum, or its total travel at full speed
    travel = np.abs(np.diff(q, axis=0)).sum(axis=0)
    net = np.abs(q[-1] - q[0])
    lower = max(max(bang_bang_time_s(d, v, a) for d, v, a in zip(net, vmax, amax)), (travel / vmax).max())
    assert traj.duration_s >= lower * (1 - 1e-9)


def test_time_optimal_random_smooth_paths():
    for q, vmax, amax in random_cases():
        traj = time_parametrise(q, velocity_limits=vmax, acceleration_limits=amax)
        assert_time_optimal_output(q, vmax, amax, traj)


def test_time_optimal_puma_path(puma_path):
    _, q = puma_path
    vmax, amax = np.array([1.0, 0.8, 1.2]), np.array([2.0, 1.5, 3.0])
    traj = time_parametrise(q, velocity_limits=vmax, acceleration_limits=amax)
    assert_time_optimal_output(q, vmax, amax, traj)
    assert traj.positions_rad.shape == traj.velocities_rad_s.shape == traj.accelerations_rad_s2.shape == q.shape
    q_k, qd_k, qdd_k = traj.sample(traj.time_s)
    np.testing.assert_allclose(q_k, traj.positions_rad, atol=1e-12)
    np.testing.assert_allclose(qd_k, traj.velocities_rad_s, atol=1e-12)


@pytest.mark.parametrize("distance, v, a", [(1.0, 1.0, 2.0), (0.2, 1.0, 2.0), (0.6, 0.5, 0.25)])
def test_time_optimal_straight_line_is_bang_bang(distance, v, a):
    # one joint along a straight line: trapezoid D/v + v/a when D >= v^2/a, else triangle 2 sqrt(D/a).
    # toppra's forward pass backs each squared path speed off by up to 1e-8 (toppra.constants.TINY)
    # per grid step, on purpose, which over ~400 steps costs ~1e-6 of the duration; 1e-5 allows it
    q = np.linspace(0.0, distance, 25)[:, None]
    traj = time_parametrise(q, velocity_limits=[v], acceleration_limits=[a])
    assert traj.duration_s == pytest.approx(bang_bang_time_s(distance, v, a), rel=1e-5)
    assert traj.duration_s >= bang_bang_time_s(distance, v, a) * (1 - 1e-12)


def test_time_optimal_beats_a_feasible_trapezoid_on_the_same_path():
    rng = np.random.default_rng(3)
    q = smooth_path(rng, 40, 4)
    vmax, amax = rng.uniform(0.5, 2.0, 4), rng.uniform(0.5, 4.0, 4)
    best = time_parametrise(q, velocity_limits=vmax, acceleration_limits=amax)
    # an ordinary trapezoid in the knot index, slowed uniformly until the limits hold densely
    law = constant_acceleration_law(np.array([0.0, 5.0, 34.0, 39.0]), np.array([0.0, 1.0, 1.0, 0.0]))
    path = CubicSpline(np.arange(40.0), q)
    t = np.linspace(0.0, law.grid_t_s[-1], 100_001)
    s, sd, sdd = law.at(t)
    qd = path(s, 1) * sd[:, None]
    qdd = path(s, 2) * (sd**2)[:, None] + path(s, 1) * sdd[:, None]
    factor = max((np.abs(qd) / vmax).max(), np.sqrt((np.abs(qdd) / amax).max()))
    assert best.duration_s < law.grid_t_s[-1] * factor


def test_tool_speed_is_constant_along_the_seam(puma_path):
    problem, q = puma_path
    amax = np.array([2.0, 1.5, 3.0])
    traj = time_parametrise(q, tool_path=problem.desired, tool_speed_m_s=0.05, acceleration_limits=amax,
                            velocity_limits=np.array([1.0, 1.0, 1.0]))
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(problem.desired, axis=0), axis=1))])
    speed = np.diff(s) / np.diff(traj.time_s)
    np.testing.assert_allclose(speed[1:-1], 0.05, rtol=1e-9)
    assert speed[0] < 0.05 and speed[-1] < 0.05  # the ramps, within the first and last knot interval
    assert traj.method == "tool-speed" and traj.limits_hold
    assert np.abs(traj.velocities_rad_s[[0, -1]]).max() <= 1e-12
    assert np.abs(traj.positions_rad - q).max() <= 1e-9
    _, ra = dense_check(traj)
    assert ra.max() <= 1 + A_TOL
    # and by forward kinematics along the continuous trajectory: the spline between the IK knots
    # is not the seam's polyline, so the tool's own speed is held to 1e-3 (measured 2e-4)
    t = np.linspace(traj.time_s[1], traj.time_s[-2], 20_001)
    tool = end_effector(problem.robot, traj.sample(t)[0])
    fk_speed = np.linalg.norm(np.diff(tool, axis=0), axis=1) / np.diff(t)
    np.testing.assert_allclose(fk_speed, 0.05, rtol=1e-3)


def test_tool_speed_ramp_by_hand():
    # one joint, q = 2 s along a 1 m straight seam: qdd = 2 sdd, so with amax = 0.5 the ramp
    # acceleration is at most 0.25 m/s^2 and reaching 0.1 m/s takes v^2 / (2 a) = 0.02 m
    n = 26
    s = np.linspace(0.0, 1.0, n)
    tool = np.column_stack([s, np.zeros(n), np.zeros(n)])
    traj = time_parametrise(2.0 * s[:, None], tool_path=tool, tool_speed_m_s=0.1, acceleration_limits=[0.5])
    step = (s[1] - s[0]) / CHECK_SAMPLES
    ramp = ramp_length_m(traj.path, 0.1, np.array([0.5]), from_end=False)
    assert 0.02 <= ramp < 0.02 + step + 1e-12
    # 1 m at 0.1 m/s plus the time lost to the two ramps, v / a each
    a = 0.1**2 / (2 * ramp)
    assert traj.duration_s == pytest.approx(1.0 / 0.1 + 0.1 / a, rel=1e-12)
    assert traj.limits_hold and traj.worst.quantity == "acceleration"
    assert 0.02 / (0.02 + step) <= traj.worst.ratio <= 1 + 1e-12


def test_tool_speed_without_acceleration_limits_ramps_over_the_end_intervals():
    s = np.linspace(0.0, 0.5, 11)
    tool = np.column_stack([s, s, np.zeros(11)]) / np.sqrt(2)  # arc length 0.5 m
    traj = time_parametrise(np.column_stack([s, -s]), tool_path=tool, tool_speed_m_s=0.25)
    # a ramp of 0.05 m from rest to 0.25 m/s takes 2 * 0.05 / 0.25 = 0.4 s; 0.4 m cruise takes 1.6 s
    assert traj.time_s[1] == pytest.approx(0.4) and traj.duration_s == pytest.approx(2.4)
    assert traj.worst is None and traj.limits_hold


def test_duration_keeps_the_knot_times_and_checks_limits_by_hand():
    # two knots 1 rad apart, 2 s: the clamped cubic is q = 3 u^2 - 2 u^3 (u = t / 2),
    # peak speed 1.5 D / T = 0.75 rad/s mid-way, peak acceleration 6 D / T^2 = 1.5 rad/s^2 at the ends
    times = np.array([0.0, 2.0])
    traj = time_parametrise(np.array([[0.0], [1.0]]), knot_times_s=times,
                            velocity_limits=[1.0], acceleration_limits=[1.0])
    assert np.array_equal(traj.time_s, times)
    assert traj.method == "duration" and not traj.limits_hold
    assert traj.worst.quantity == "acceleration" and traj.worst.ratio == pytest.approx(1.5)
    _, qd, _ = traj.sample(np.linspace(0.0, 2.0, 2001))
    assert np.abs(qd).max() == pytest.approx(0.75, rel=1e-9)
    # the cubic strays sqrt(3)/18 D from the chord (the extreme of u (1 - u) (1 - 2 u))
    assert traj.max_chord_deviation_rad[0] == pytest.approx(np.sqrt(3) / 18)


def test_duration_too_fast_names_the_joint(puma_path):
    _, q = puma_path
    vmax, amax = np.array([1.0, 0.8, 1.2]), np.array([2.0, 1.5, 3.0])
    times = np.arange(len(q)) / 100.0
    slow = time_parametrise(q, knot_times_s=times * 20, velocity_limits=vmax, acceleration_limits=amax)
    assert np.array_equal(slow.time_s, times * 20) and slow.limits_hold
    fast = time_parametrise(q, knot_times_s=times, velocity_limits=vmax, acceleration_limits=amax)
    assert np.array_equal(fast.time_s, times) and not fast.limits_hold
    # the worst joint is the one with the largest dense ratio, found here independently
    rv, ra = dense_check(fast)
    j = int(np.argmax(np.maximum(rv.max(axis=0), ra.max(axis=0))))
    assert fast.worst.joint == j and fast.worst.ratio > 1
    assert fast.worst.ratio == pytest.approx(max(rv.max(), ra.max()), rel=1e-3)
    assert np.abs(fast.velocities_rad_s[[0, -1]]).max() <= 1e-12  # clamped: starts and ends at rest
    np.testing.assert_allclose(fast.positions_rad, q, atol=1e-12)


def test_chord_deviation_matches_dense_sampling(puma_path):
    _, q = puma_path
    rng = np.random.default_rng(11)
    for path in (CubicSpline(np.arange(len(q), dtype=float), q),
                 CubicSpline(np.cumsum(rng.uniform(0.1, 1.0, len(q))), q, bc_type="clamped")):
        x = path.x
        frac = np.linspace(0.0, 1.0, 2001)
        xs = (x[:-1, None] + np.diff(x)[:, None] * frac).ravel()
        i = np.repeat(np.arange(len(x) - 1), len(frac))
        chord = q[i] + (q[i + 1] - q[i]) * np.tile(frac, len(x) - 1)[:, None]
        dense = np.abs(path(xs) - chord).max(axis=0)
        exact = chord_deviation_rad(path)
        assert np.all(exact >= dense * (1 - 1e-12)) and np.allclose(exact, dense, rtol=1e-5)


def test_sample_refuses_times_outside():
    traj = time_parametrise(np.array([[0.0], [1.0]]), knot_times_s=[0.0, 1.0])
    with pytest.raises(ValueError, match="times_s"):
        traj.sample([1.5])


@pytest.mark.parametrize("kwargs, name", [
    ({"velocity_limits": [1.0, -1.0], "acceleration_limits": [1.0, 1.0]}, "velocity_limits"),
    ({"velocity_limits": [1.0, 1.0], "acceleration_limits": [1.0, np.inf]}, "acceleration_limits"),
    ({"velocity_limits": [1.0], "acceleration_limits": [1.0, 1.0]}, "velocity_limits"),
    ({"velocity_limits": [1.0, 1.0]}, "acceleration_limits"),
    ({}, "velocity_limits"),
    ({"knot_times_s": [0.0, 1.0, 1.0]}, "knot_times_s"),
    ({"knot_times_s": [0.0, 1.0]}, "knot_times_s"),
    ({"tool_speed_m_s": 0.1}, "tool_path"),
    ({"tool_path": np.zeros((3, 3))}, "tool_speed_m_s"),
    ({"tool_path": np.zeros((3, 3)), "tool_speed_m_s": 0.1}, "tool_path"),
    ({"tool_path": np.eye(3), "tool_speed_m_s": -0.1}, "tool_speed_m_s"),
    ({"tool_path": np.eye(3), "tool_speed_m_s": 0.1, "knot_times_s": [0.0, 1.0, 2.0]}, "knot_times_s"),
])
def test_bad_arguments_name_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=name):
        time_parametrise(np.zeros((3, 2)), **kwargs)


def test_bad_joint_path_and_unreachable_speed():
    with pytest.raises(ValueError, match="joint_path"):
        time_parametrise(np.zeros(5), knot_times_s=np.arange(5.0))
    with pytest.raises(ValueError, match="joint_path"):
        time_parametrise(np.array([[0.0, np.nan], [1.0, 1.0]]), knot_times_s=[0.0, 1.0])
    s = np.linspace(0.0, 0.01, 5)
    with pytest.raises(ValueError, match="tool_speed_m_s"):
        time_parametrise(s[:, None], tool_path=np.column_stack([s, 0 * s, 0 * s]), tool_speed_m_s=1.0,
                         acceleration_limits=[0.1])
