"""The swept check between knots, against hand-worked numbers, coal and dense sampling of the motion."""

import math

import numpy as np
import pytest

from cgaplan.analysis.ik import ik_2r
from cgaplan.model.kinematics import chain_points
from cgaplan.model.robot import DHRow, Robot, planar_2r, puma560
from cgaplan.objective.sweep import (
    acceleration_bound,
    certified_minimum,
    chord_bulge,
    cone_lower_bound,
    deviation_rates,
    desired_turns,
    displacement_bound,
    link_displacement_bound,
    max_deviation_between_knots,
    max_orientation_error_between_knots,
    point_reach_radii,
    sphere_link_clearance,
    swept_clearance,
)

N_CHAINS = 32
DENSE = 400  # samples per interval, ends included


def random_robot(rng, n_joints=None):
    """A random revolute chain: 2-7 joints, either convention, some zero and some fixed rows, maybe a tool."""
    n_joints = int(rng.integers(2, 8)) if n_joints is None else n_joints
    rows = []
    for _ in range(n_joints):
        if rng.random() < 0.3:
            alpha, a, fixed = rng.uniform(-np.pi, np.pi), rng.uniform(-0.3, 0.3), rng.uniform(-np.pi, np.pi)
            rows.append(DHRow(alpha=alpha, a=a, fixed=fixed))
        a = 0.0 if rng.random() < 0.3 else rng.uniform(-0.4, 0.4)
        d = 0.0 if rng.random() < 0.3 else rng.uniform(-0.4, 0.4)
        rows.append(DHRow(alpha=rng.uniform(-np.pi, np.pi), a=a, d=d, offset=rng.uniform(-1, 1)))
    convention = "standard" if rng.random() < 0.5 else "modified"
    tool = tuple(rng.uniform(-0.2, 0.2, 3)) if rng.random() < 0.5 else (0.0, 0.0, 0.0)
    base = tuple(rng.uniform(-0.1, 0.1, 3))
    shape = Robot(name="random", rows=tuple(rows), convention=convention, tool=tool, base=base)
    radii = tuple(rng.uniform(0.0, 0.05, shape.n_links))
    return Robot(
        name="random", rows=tuple(rows), convention=convention, link_radius=radii, tool=tool, base=base
    )


def one_joint_arm():
    """A 1 m arm turning about z: its tip runs a unit circle."""
    return Robot(name="1r", rows=(DHRow(a=1.0),))


def random_path(rng, robot, step_rad=0.3):
    n_knots = int(rng.integers(3, 7))
    q0 = rng.uniform(-np.pi, np.pi, robot.n_joints)
    steps = rng.normal(0.0, step_rad, (n_knots - 1, robot.n_joints))
    return np.vstack([q0, q0 + np.cumsum(steps, axis=0)]).T  # (M, N_k)


def dense_motion(joint_path, n=DENSE):
    """Joint vectors at n evenly spaced parameters on every interval, (N_k - 1, n, M)."""
    s = np.linspace(0.0, 1.0, n)
    q0 = joint_path[:, :-1].T[:, None, :]
    dq = np.diff(joint_path, axis=1).T[:, None, :]
    return q0 + s[None, :, None] * dq


def spheres_near_the_motion(rng, robot, joint_path, n_spheres=3):
    """Spheres centred near points swept by the links, so that some touch the motion and some nearly do."""
    q = dense_motion(joint_path, 50).reshape(-1, robot.n_joints)
    pts = chain_points(robot, q[rng.integers(0, len(q), n_spheres)])
    link = rng.integers(0, robot.n_links, n_spheres)
    t = rng.random(n_spheres)[:, None]
    rows = np.arange(n_spheres)
    on_link = (1 - t) * pts[rows, link] + t * pts[rows, link + 1]
    return on_link + rng.normal(0.0, 0.15, (n_spheres, 3)), rng.uniform(0.01, 0.08, n_spheres)


# --- reach radii, hand-worked ------------------------------------------------


def test_planar_2r_reach_radii_by_hand():
    # base on both axes; the elbow 0.5 m from joint 1's axis, on joint 2's; the tool 0.5 + 0.5 and 0.5
    np.testing.assert_allclose(point_reach_radii(planar_2r()), [[0.0, 0.0], [0.5, 0.0], [1.0, 0.5]])


def test_puma_reach_radii_by_hand():
    # modified D-H: joints 1 and 2 share the base origin; joint 3's axis passes through O_3 itself.
    # |O_3 - O_1| <= hypot(0.4318, 0.14909) = 0.456815; |O_4 - O_3| <= hypot(0.02032, 0.43307) = 0.433546
    expected = [[0.0, 0.0, 0.0], [0.456815, 0.456815, 0.0], [0.890361, 0.890361, 0.433546]]
    np.testing.assert_allclose(point_reach_radii(puma560()), expected, atol=1e-6)


def test_one_joint_arm_of_length_one_turning_half_a_radian_moves_half_a_metre():
    radii = point_reach_radii(one_joint_arm())
    np.testing.assert_allclose(radii, [[0.0], [1.0]])
    np.testing.assert_allclose(displacement_bound(radii, np.array([0.5])), [0.0, 0.5])
    # tight here: the tip runs an arc of radius 1 through 0.5 rad; its acceleration is the centripetal 0.5^2
    np.testing.assert_allclose(acceleration_bound(radii, np.array([0.5])), [0.0, 0.25])


def test_planar_2r_acceleration_bound_is_reached_with_the_arm_stretched():
    # q2 = 0 and both joints turning the same way: p'' = -(l1 dq1^2 + l2 (dq1 + dq2)^2) along the arm,
    # 0.5 * 0.2^2 + 0.5 * 0.3^2 = 0.065; the bound: 0.2 (2 * 0.2 - 0.2) * 1.0 + 0.1 (2 * 0.3 - 0.1) * 0.5
    robot, dq, h = planar_2r(), np.array([0.2, 0.1]), 1e-4
    bound = acceleration_bound(point_reach_radii(robot), dq)
    np.testing.assert_allclose(bound, [0.0, 0.02, 0.065])
    tip = [chain_points(robot, np.array([0.3, 0.0]) + e * dq)[-1] for e in (-h, 0.0, h)]
    assert np.linalg.norm(tip[0] - 2 * tip[1] + tip[2]) / h**2 == pytest.approx(0.065, rel=1e-6)


def test_deviation_rates_by_hand():
    # 2R stepping by (0.2, -0.1) while the desired point moves by (0.03, 0.04): E changes at most
    # 0.07 + sqrt(2) * 0.25 (the tool's 0.2 * 1.0 + 0.1 * 0.5); its chord error curvature sqrt(2) * 0.065
    joint_path, desired = np.array([[0.0, 0.2], [0.0, -0.1]]), np.array([[0.0, 0.0], [0.03, 0.04]])
    slope, curvature = deviation_rates(point_reach_radii(planar_2r()), joint_path, desired)
    np.testing.assert_allclose(slope, [0.07 + math.sqrt(2) * 0.25])
    np.testing.assert_allclose(curvature, [math.sqrt(2) * 0.065])


def test_module_examples():
    import doctest

    import cgaplan.objective.sweep as sweep

    assert doctest.testmod(sweep).failed == 0


def test_reach_radii_bound_the_distance_to_every_joint_axis(rng):
    # turning joint k alone by pi moves a point at distance r from its axis by exactly 2 r
    for _ in range(N_CHAINS):
        robot = random_robot(rng)
        radii = point_reach_radii(robot)
        q = rng.uniform(-np.pi, np.pi, (20, robot.n_joints))
        p = chain_points(robot, q)
        for k in range(robot.n_joints):
            turned = q.copy()
            turned[:, k] += np.pi
            r = np.linalg.norm(chain_points(robot, turned) - p, axis=-1) / 2.0  # (20, n_points)
            assert np.all(r <= radii[:, k] + 1e-12)
            assert np.all(r[:, radii[:, k] == 0.0] < 1e-12)  # a zero radius is a point the joint cannot move


# --- displacement and acceleration bounds against the actual motion ------------


def test_displacement_bound_holds_against_dense_sampling(rng):
    s = np.linspace(0.0, 1.0, 2001)
    for _ in range(N_CHAINS):
        robot = random_robot(rng)
        q0 = rng.uniform(-np.pi, np.pi, robot.n_joints)
        dq = rng.normal(0.0, 1.0, robot.n_joints)
        p = chain_points(robot, q0 + s[:, None] * dq)  # (S, n_points, 3)
        point_bound = displacement_bound(point_reach_radii(robot), dq)
        # a polyline through samples of a curve is never longer than the curve
        travelled = np.linalg.norm(np.diff(p, axis=0), axis=-1).sum(axis=0)
        assert np.all(travelled <= point_bound + 1e-12)
        t = rng.random(robot.n_links)[None, :, None]
        on_link = (1 - t) * p[:, :-1] + t * p[:, 1:]
        link_travelled = np.linalg.norm(np.diff(on_link, axis=0), axis=-1).sum(axis=0)
        assert np.all(link_travelled <= link_displacement_bound(point_bound, robot.chain.link_ends) + 1e-12)


def test_acceleration_bound_holds_against_second_differences(rng):
    h = 1e-3
    s = np.arange(h, 1.0, h)
    for _ in range(N_CHAINS):
        robot = random_robot(rng)
        q0 = rng.uniform(-np.pi, np.pi, robot.n_joints)
        dq = rng.normal(0.0, 1.0, robot.n_joints)
        p = [chain_points(robot, q0 + (s + e)[:, None] * dq) for e in (-h, 0.0, h)]
        # the central second difference is a weighted mean of p'' over [s - h, s + h]: never above its max
        second = np.linalg.norm(p[0] - 2 * p[1] + p[2], axis=-1).max(axis=0) / h**2
        bound = acceleration_bound(point_reach_radii(robot), dq)
        assert np.all(second <= bound + 1e-6)
        # and the tool strays from its chord by no more than the chord bulge of that bound
        tool = chain_points(robot, q0 + np.linspace(0, 1, 501)[:, None] * dq)[:, -1]
        w = np.linspace(0, 1, 501)[:, None]
        stray = np.linalg.norm(tool - ((1 - w) * tool[0] + w * tool[-1]), axis=-1).max()
        assert stray <= chord_bulge(bound[-1], 1.0) + 1e-12


# --- the bounds' formulas and the engine ---------------------------------------


def test_cone_lower_bound_by_hand():
    # ends 1 and 0.5, drop 1: the cones 1 - s and 0.5 - (1 - s) meet at s = 0.75, value 0.25
    assert cone_lower_bound(np.array(1.0), np.array(0.5), np.array(1.0)) == pytest.approx(0.25)
    # a drop of 0 leaves the smaller end; ends further apart than the drop allows keep the smaller end
    assert cone_lower_bound(np.array(1.0), np.array(0.5), np.array(0.0)) == 0.5
    assert cone_lower_bound(np.array(3.0), np.array(0.5), np.array(1.0)) == 0.5


def test_certified_minimum_of_a_known_function():
    # f(s) = |s - 0.3| on one interval, slope 1: minimum 0 at s = 0.3, between the knots 0.3 and 0.7
    f = lambda i, s: np.abs(s - 0.3)[:, None]
    slope_1 = lambda i, h, f_a, f_b: cone_lower_bound(f_a, f_b, h[:, None])
    m = certified_minimum(f, np.array([[0.3], [0.7]]), slope_1, 1e-6)
    assert m.within_resolution
    assert -1e-6 <= m.lower_bound <= 0.0 <= m.attained <= 1e-6
    assert m.parameter == pytest.approx(0.3, abs=2e-6)


def test_resolution_must_be_positive():
    with pytest.raises(ValueError, match="resolution"):
        certified_minimum(lambda i, s: s[:, None], np.array([[0.0], [1.0]]), lambda i, h, a, b: a, 0.0)


def test_depth_limit_returns_a_valid_but_looser_bound():
    f = lambda i, s: np.abs(s - 0.3)[:, None]
    slope_1 = lambda i, h, f_a, f_b: cone_lower_bound(f_a, f_b, h[:, None])
    m = certified_minimum(f, np.array([[0.3], [0.7]]), slope_1, 1e-9, max_depth=3)
    assert not m.within_resolution
    # by hand: [0, 1] open, f(0.5) = 0.2; [0.5, 1] bounds (0.2 + 0.7 - 0.5)/2 = 0.2, closed; [0, 0.5] open,
    # f(0.25) = 0.05; [0, 0.25] bounds 0.05, closed; [0.25, 0.5] open, f(0.375) = 0.075; then the limit
    assert m.evaluations == 2 + 1 + 1 + 1
    assert (m.attained, m.parameter) == (pytest.approx(0.05), 0.25)
    assert m.lower_bound <= 0.0


# --- sphere clearance callback against coal --------------------------------------


def test_sphere_link_clearance_matches_coal(rng):
    coal = pytest.importorskip("coal")
    for _ in range(50):
        p1, p2, c = rng.normal(0.0, 0.5, (3, 3))
        r_link, r_obs = rng.uniform(0.01, 0.2, 2)
        ours = sphere_link_clearance([[0, 1]], [r_link], [c], [r_obs])(np.stack([p1, p2]))[0]
        axis = (p2 - p1) / np.linalg.norm(p2 - p1)
        # rotation taking z to the link's axis (Rodrigues), capsule centred at the link's middle
        v, cos = np.cross([0.0, 0.0, 1.0], axis), axis[2]
        vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
        rot = np.eye(3) + vx + vx @ vx / (1 + cos)
        t_cap, t_sph = coal.Transform3s(), coal.Transform3s()
        t_cap.setRotation(rot)
        t_cap.setTranslation((p1 + p2) / 2)
        t_sph.setTranslation(c)
        result = coal.DistanceResult()
        theirs = coal.distance(
            coal.Capsule(r_link, float(np.linalg.norm(p2 - p1))), t_cap, coal.Sphere(r_obs), t_sph,
            coal.DistanceRequest(), result,
        )
        assert ours == pytest.approx(theirs, abs=1e-9)


# --- the user's planar 2R example --------------------------------------------------


def two_r_example():
    """Tool from (0.3, 0.3) to (0.5, 0.5) in 10 knots by closed-form IK; a 4 mm sphere at (0.4, 0.4)."""
    robot = planar_2r()
    x = np.linspace(0.3, 0.5, 10)
    joint_path = np.vstack(ik_2r(x, x, 0.5, 0.5, +1))
    clearance = sphere_link_clearance(robot.chain.link_ends, robot.link_radius, [[0.4, 0.4, 0.0]], [0.004])
    return robot, joint_path, clearance, np.column_stack([x, x])


def test_two_r_tool_passes_through_a_sphere_that_every_knot_clears():
    robot, joint_path, clearance, _ = two_r_example()
    knot_clearance = clearance(chain_points(robot, joint_path.T)).min(axis=1)
    assert np.all(knot_clearance > 0.008)  # nearest knots: the tool 11.1 mm * sqrt(2) from the centre
    result = swept_clearance(robot, joint_path, clearance)
    # the joint-space chord bows by well under a millimetre, so halfway the tool is nearly at the centre
    assert result.dmin_swept_m < -0.003
    assert result.interval == 4  # between knots 5 and 6, counting from 1
    assert 0.4 < result.parameter < 0.6
    # independently, 20001 samples on that interval: no chain point moves more than 31 mm over it
    # (elbow 19 mm, tool 31 mm), so the samples miss the least clearance by under 31 mm / 40000 < 1e-6
    s = np.linspace(0.0, 1.0, 20001)
    q = joint_path[:, 4] + s[:, None] * (joint_path[:, 5] - joint_path[:, 4])
    fine = clearance(chain_points(robot, q)).min()
    assert result.dmin_swept_m <= fine <= result.dmin_swept_m + 1e-4 + 1e-6


def test_clearance_is_tight_where_the_tip_runs_through_a_sphere_centre():
    # a 1 m arm turning 0.5 rad; a 10 mm sphere centred on the tip's circle at s0 = 100/399 (no dyadic
    # point, so no bisection lands on it): the least clearance is -0.01 exactly, and there the clearance
    # changes as fast as the tip moves, so the cone bound is as tight as it can be
    arm, resolution_m = one_joint_arm(), 1e-4
    angle = 0.5 * 100 / 399
    clearance = sphere_link_clearance([[0, 1]], [0.0], [[math.cos(angle), math.sin(angle), 0.0]], [0.01])
    result = swept_clearance(arm, np.array([[0.0, 0.5]]), clearance, resolution_m)
    assert -0.01 - resolution_m <= result.dmin_swept_m <= -0.01 + 1e-12
    assert result.attained_m - result.dmin_swept_m <= resolution_m


def test_deviation_is_tight_on_a_circle_against_the_closed_form():
    # the tip of a 1 m arm from -0.2 to 0.3 rad, tracked in x only, desired path the chord between the
    # knots: E(s) = cos(-0.2 + 0.5 s) - chord(s), largest where 0.5 sin(-0.2 + 0.5 s) = cos(-0.2) - cos(0.3);
    # x'' = -0.25 cos(angle) is within 5 % of the curvature bound 0.25, so the chord bound is nearly tight
    arm, resolution_m = one_joint_arm(), 1e-7
    joint_path = np.array([[-0.2, 0.3]])
    desired = np.cos(joint_path.T)
    result = max_deviation_between_knots(arm, joint_path, desired, (0,), resolution_m)
    s_star = (math.asin((math.cos(-0.2) - math.cos(0.3)) / 0.5) + 0.2) / 0.5
    truth = math.cos(-0.2 + 0.5 * s_star) - ((1 - s_star) * math.cos(-0.2) + s_star * math.cos(0.3))
    assert truth - 1e-12 <= result.max_deviation_m <= truth + resolution_m
    assert result.parameter == pytest.approx(s_star, abs=1e-3)


def test_no_obstacle_means_infinite_clearance(rng):
    robot = random_robot(rng)
    result = swept_clearance(robot, random_path(rng, robot), sphere_link_clearance(robot.chain.link_ends, robot.link_radius, [], []))
    assert result.dmin_swept_m == math.inf and result.within_resolution


def test_a_single_knot_is_its_own_clearance():
    robot, joint_path, clearance, _ = two_r_example()
    result = swept_clearance(robot, joint_path[:, 4:5], clearance)
    assert result.dmin_swept_m == result.attained_m == clearance(chain_points(robot, joint_path[:, 4])).min()
    assert (result.interval, result.parameter, result.evaluations) == (0, 0.0, 1)


# --- random chains against dense sampling -----------------------------------------


def test_swept_clearance_on_random_chains_is_never_optimistic_and_within_resolution(rng):
    resolution_m = 1e-3
    for _ in range(N_CHAINS):
        robot = random_robot(rng)
        joint_path = random_path(rng, robot)
        centres, radii = spheres_near_the_motion(rng, robot, joint_path)
        clearance = sphere_link_clearance(robot.chain.link_ends, robot.link_radius, centres, radii)
        result = swept_clearance(robot, joint_path, clearance, resolution_m)
        assert result.within_resolution
        dense = clearance(chain_points(robot, dense_motion(joint_path))).min(axis=-1)  # (N_k - 1, DENSE)
        assert result.dmin_swept_m <= dense.min() + 1e-12
        # the reported place really has the reported clearance, and the truth lies between the two
        i, s = result.interval, result.parameter
        q = joint_path[:, i] + s * (joint_path[:, i + 1] - joint_path[:, i])
        assert clearance(chain_points(robot, q)).min() == pytest.approx(result.attained_m, abs=1e-12)
        assert result.dmin_swept_m <= result.attained_m <= result.dmin_swept_m + resolution_m
        # dense sampling overestimates the true minimum by at most half a sample spacing times the
        # clearance's rate of change in s, which is at most the links' displacement bound over the step
        slope = link_displacement_bound(displacement_bound(point_reach_radii(robot), np.diff(joint_path).T),
                                        robot.chain.link_ends)
        grid = slope.max() / (2 * (DENSE - 1))
        assert dense.min() - result.dmin_swept_m <= resolution_m + grid + 1e-9


def dense_miss(curvature, n):
    """How far below the largest deviation the best of n evenly spaced samples per interval can be.

    E is the largest of the linear functionals u . e(s), u in {-1, 1}^N; at an interior maximum s* the
    one attaining it, g, has its own maximum, g'(s*) = 0, and |g''| <= ||e''||_1 <= curvature.  The
    nearest sample is within half a spacing, so it sees at least g(s*) - curvature (spacing/2)^2 / 2.
    """
    return float(chord_bulge(curvature.max(), 1.0 / (n - 1)))


def test_max_deviation_on_random_chains_is_never_optimistic_and_within_resolution(rng):
    resolution_m = 1e-5
    for n in range(N_CHAINS):
        robot = random_robot(rng)
        joint_path = random_path(rng, robot, step_rad=[0.05, 0.2][n % 2])
        task = [(0, 1), (0, 1, 2), (2,), (1, 2)][n % 4]
        tool = chain_points(robot, joint_path.T)[:, -1, :][:, list(task)]
        # knots on the desired path (as from exact IK) put the largest deviation strictly between them
        desired = tool + rng.normal(0.0, [0.0, 0.0, 1e-4][n % 3], tool.shape)
        result = max_deviation_between_knots(robot, joint_path, desired, task, resolution_m)
        assert result.within_resolution
        s = np.linspace(0.0, 1.0, DENSE)[None, :, None]
        desired_dense = desired[:-1, None, :] + s * np.diff(desired, axis=0)[:, None, :]
        tool_dense = chain_points(robot, dense_motion(joint_path))[..., -1, :][..., list(task)]
        dense = np.abs(desired_dense - tool_dense).sum(axis=-1)  # eq. 13 by hand, (N_k - 1, DENSE)
        assert result.max_deviation_m >= dense.max() - 1e-12
        assert result.max_deviation_m - resolution_m <= result.attained_m <= result.max_deviation_m
        _, curvature = deviation_rates(point_reach_radii(robot), joint_path, desired)
        assert result.max_deviation_m - dense.max() <= resolution_m + dense_miss(curvature, DENSE) + 1e-9


def test_deviation_of_the_two_r_example_by_dense_sampling():
    robot, joint_path, _, desired = two_r_example()
    resolution_m = 1e-7
    result = max_deviation_between_knots(robot, joint_path, desired, (0, 1), resolution_m)
    q = dense_motion(joint_path, DENSE)
    s = np.linspace(0.0, 1.0, DENSE)[None, :, None]
    target = desired[:-1, None, :] + s * np.diff(desired, axis=0)[:, None, :]
    dense = np.abs(target - chain_points(robot, q)[..., -1, :2]).sum(axis=-1).max()
    # the knots lie on the line (closed-form IK); in between the tool bows off it by a fraction of a mm
    assert 1e-5 < dense < 1e-3
    _, curvature = deviation_rates(point_reach_radii(robot), joint_path, desired)
    assert dense - 1e-12 <= result.max_deviation_m <= dense + resolution_m + dense_miss(curvature, DENSE) + 1e-9


def test_bounds_hold_on_general_chains(rng):
    # robots given as a chain (arbitrary joint axes, links between any points, as from a URDF):
    # the chain's own reach bound, against dense sampling of the real motion
    from tests.test_kernel import random_chain_robot
    for _ in range(20):
        robot = random_chain_robot(rng)
        assert not robot.is_dh
        q0 = rng.uniform(-np.pi, np.pi, robot.n_joints)
        dq = rng.normal(0.0, 0.4, robot.n_joints)
        s = np.linspace(0.0, 1.0, 2001)
        p = chain_points(robot, q0 + s[:, None] * dq)
        point_bound = displacement_bound(point_reach_radii(robot), dq)
        travelled = np.linalg.norm(np.diff(p, axis=0), axis=-1).sum(axis=0)
        assert np.all(travelled <= point_bound + 1e-12)
        ends = robot.chain.link_ends
        t = rng.random(len(ends))[None, :, None]
        on_link = (1 - t) * p[:, ends[:, 0]] + t * p[:, ends[:, 1]]
        link_travelled = np.linalg.norm(np.diff(on_link, axis=0), axis=-1).sum(axis=0)
        assert np.all(link_travelled <= link_displacement_bound(point_bound, ends) + 1e-12)


# --- orientation between knots -------------------------------------------------

def small_turns(rng, n, angle_rad):
    """n random rotations of at most ``angle_rad`` about random axes."""
    from cgaplan.model.task import rotation_from_vector
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return rotation_from_vector(axes * rng.uniform(0.0, angle_rad, (n, 1)))


def dense_orientation_error(robot, joint_path, task):
    """The angle error at DENSE evenly spaced parameters of every interval, by hand: the tool frame's
    rotation from FK, the desired one slerped between the knots' (N_k - 1, DENSE)."""
    from cgaplan.model.kinematics import tool_frame
    from cgaplan.model.task import angle_between_axes, rotation_angle, slerp, slerp_axes
    rot = tool_frame(robot, dense_motion(joint_path))[..., :3, :3]
    s = np.broadcast_to(np.linspace(0.0, 1.0, DENSE), rot.shape[:2])
    if task.kind == "pose":
        want = slerp(task.rotations[:-1, None], task.rotations[1:, None], s)
        return rotation_angle(want, rot)
    want = slerp_axes(task.axes[:-1, None], task.axes[1:, None], s)
    return angle_between_axes(want, rot[..., :, 2])


@pytest.mark.parametrize("kind", ["pose", "axis"])
def test_orientation_error_between_knots_is_never_optimistic_and_within_resolution(rng, kind):
    from tests.test_kernel import random_chain_robot
    from cgaplan.model.kinematics import tool_frame
    from cgaplan.model.problem import OrientationTask
    resolution = 1e-5
    for n in range(N_CHAINS):
        robot = random_robot(rng) if n % 2 else random_chain_robot(rng)
        joint_path = random_path(rng, robot, step_rad=[0.05, 0.2][n % 2])
        rot = tool_frame(robot, joint_path.T)[..., :3, :3]
        # desired = the tool's own at the knots (as from exact IK), or a little off it: the largest
        # error is then between the knots, or at one
        rot = rot @ small_turns(rng, len(rot), [0.0, 0.01, 0.1][n % 3])
        task = (OrientationTask("pose", rotations=rot) if kind == "pose"
                else OrientationTask("axis", axes=rot[:, :, 2]))
        result = max_orientation_error_between_knots(robot, joint_path, task, resolution)
        assert result.within_resolution
        dense = dense_orientation_error(robot, joint_path, task)
        assert result.max_error_rad >= dense.max() - 1e-12
        assert result.max_error_rad - resolution <= result.attained_rad <= result.max_error_rad
        # the error is Lipschitz with the bound's own slope: the best sample is within half a spacing of it
        slope = np.abs(np.diff(joint_path, axis=1)).sum(axis=0) + desired_turns(task)
        assert result.max_error_rad - dense.max() <= resolution + slope.max() / (2 * (DENSE - 1)) + 1e-9


def test_tool_frame_turn_rate_bound_is_reached_by_a_single_joint():
    # one joint turning 0.5 rad while the desired rotation stays put: the error grows linearly,
    # at exactly the bound's slope, to 0.5 rad at the far knot
    from cgaplan.model.problem import OrientationTask
    robot = one_joint_arm()
    task = OrientationTask("pose", rotations=np.stack([np.eye(3)] * 2))
    result = max_orientation_error_between_knots(robot, np.array([[0.0, 0.5]]), task, 1e-7)
    assert result.within_resolution
    assert result.max_error_rad == pytest.approx(0.5, abs=1e-7)
    assert (result.interval, result.parameter) == (0, 1.0)
    # the joint turning with the desired orientation: no error anywhere
    from cgaplan.model.task import rpy_to_matrix
    follow = OrientationTask("pose", rotations=rpy_to_matrix([[0.0, 0.0, 0.0], [0.0, 0.0, 0.5]]))
    still = max_orientation_error_between_knots(robot, np.array([[0.0, 0.5]]), follow, 1e-7)
    assert still.within_resolution and still.max_error_rad <= 1e-7


def test_a_free_orientation_has_no_error_between_knots():
    from cgaplan.model.problem import OrientationTask
    result = max_orientation_error_between_knots(planar_2r(), np.zeros((2, 4)), OrientationTask())
    assert result.max_error_rad == 0.0
