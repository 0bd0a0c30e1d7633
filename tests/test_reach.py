"""Certain infeasibility: path points outside the reach interval of the chain (model/reach.py)."""

import doctest
from pathlib import Path

import numpy as np
import pytest

from cgaplan.model import reach
from cgaplan.model.kinematics import chain_points, joint_frames
from cgaplan.model.problem import Problem
from cgaplan.model.reach import ReachViolation, reach_interval_m, tracked_point_steps_m, unreachable_points
from cgaplan.model.robot import (ChainPoint, DHRow, Link, Robot, SerialChain, matrix4, planar_2r, pose_matrix,
                                 puma560)
from cgaplan.scenario import BUILTIN_SCENARIOS, load_scenario


def problem(robot, points, task=(0, 1, 2), tolerance=0.001):
    return Problem(name="t", robot=robot, desired=np.asarray(points, dtype=float), task=task,
                   obstacle_centres=np.zeros((0, 3)), obstacle_radii=np.zeros(0), tolerance=tolerance)


def test_doctests():
    assert doctest.testmod(reach).failed == 0


def test_2r_point_beyond_reach_is_outer():
    # 0.5 + 0.5 reaches 1.0 m; (1.2, 0) is 1.2 m from the base
    p = problem(planar_2r(), [[0.5, 0.0, 0.0], [1.2, 0.0, 0.0]], task=(0, 1))
    assert unreachable_points(p) == [ReachViolation(knot=1, distance_m=pytest.approx(1.2),
                                                    reach_m=pytest.approx(1.0), kind="outer")]


def test_2r_point_inside_hollow_is_inner():
    # 0.5 + 0.2: the tip is never nearer the base than 0.5 - 0.2 = 0.3 m; (0.1, 0, 0) is 0.1 m away
    p = problem(planar_2r(0.5, 0.2), [[0.1, 0.0, 0.0], [0.5, 0.0, 0.0]])
    [v] = unreachable_points(p)
    assert (v.knot, v.kind) == (0, "inner")
    assert v.distance_m == pytest.approx(0.1) and v.reach_m == pytest.approx(0.3)


def test_only_the_outer_bound_holds_for_a_projection():
    # tracking x alone: x = 0.1 can be reached (the tip out of the plane of x alone), x = 0.8 not
    p = problem(planar_2r(0.5, 0.2), [[0.1, 0.0, 0.0], [0.8, 0.0, 0.0]], task=(0,))
    assert [(v.knot, v.kind) for v in unreachable_points(p)] == [(1, "outer")]


def test_the_tolerance_is_allowed_for():
    # 1.0005 m from the base of a 1.0 m arm is within the 1 mm tolerance of the circle it reaches
    assert unreachable_points(problem(planar_2r(), [[1.0005, 0, 0], [0.5, 0, 0]], task=(0, 1))) == []
    assert len(unreachable_points(problem(planar_2r(), [[1.0015, 0, 0], [0.5, 0, 0]], task=(0, 1)))) == 1


def test_the_base_point_is_the_anchor_of_a_dh_arm():
    arm = Robot(name="moved", rows=(DHRow(a=0.5), DHRow(a=0.5)), base=(2.0, 0.0, 0.0))
    p = problem(arm, [[2.9, 0.0, 0.0], [3.2, 0.0, 0.0]], task=(0, 1))
    assert [v.knot for v in unreachable_points(p)] == [1]


def random_dh_robot(rng, convention):
    rows = []
    for _ in range(rng.integers(2, 6)):
        a, d = rng.choice([0.0, 1.0], size=2) * rng.uniform(0.05, 0.6, size=2)
        fixed = float(rng.uniform(-np.pi, np.pi)) if rng.random() < 0.2 else None
        rows.append(DHRow(alpha=float(rng.uniform(-np.pi, np.pi)), a=float(a), d=float(d), fixed=fixed))
    if all(r.fixed is not None for r in rows):
        rows[0] = DHRow(a=0.3)
    tool = tuple(rng.uniform(-0.2, 0.2, size=3)) if rng.random() < 0.5 else (0.0, 0.0, 0.0)
    return Robot(name="random", rows=tuple(rows), convention=convention, tool=tool,
                 base=tuple(rng.uniform(-1, 1, size=3)))


def random_chain_robot(rng):
    """A general chain (as from a URDF): random rigid constants, the tracked point after the last joint."""
    m = int(rng.integers(1, 5))
    consts = tuple(matrix4(pose_matrix(rng.uniform(-0.5, 0.5, size=3), rng.uniform(-np.pi, np.pi, size=3)))
                   for _ in range(m + 1))
    points = (ChainPoint(0, (0.0, 0.0, 0.0)), ChainPoint(m, tuple(rng.uniform(-0.3, 0.3, size=3))))
    chain = SerialChain(constants=consts, limits_rad=((-np.pi, np.pi),) * m, points=points, links=(Link(0, 1),))
    return Robot(name="chain", given_chain=chain)


ROBOTS = {"standard": lambda rng: random_dh_robot(rng, "standard"),
          "modified": lambda rng: random_dh_robot(rng, "modified"), "chain": random_chain_robot}


@pytest.mark.parametrize("kind", list(ROBOTS))
def test_the_interval_holds_the_tracked_point_in_every_configuration(kind):
    """Dense sampling: the anchor does not move, and the tracked point never leaves the reach
    interval around it, for random D-H robots of both conventions (with tools and fixed
    rows) and random general chains."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        robot = ROBOTS[kind](rng)
        anchor, steps = tracked_point_steps_m(robot)
        inner, outer = reach_interval_m(steps)
        q = rng.uniform(-np.pi, np.pi, size=(2000, robot.n_joints))
        np.testing.assert_allclose(list(joint_frames(robot, q))[1][:, :3, 3], np.broadcast_to(anchor, (2000, 3)),
                                   atol=1e-12)
        dist = np.linalg.norm(chain_points(robot, q)[:, -1] - anchor, axis=-1)
        assert dist.max() <= outer + 1e-12 and dist.min() >= inner - 1e-12
        if robot.is_dh:  # never looser than the per-row sum of sqrt(a^2 + d^2) and the tool
            assert outer <= robot.reach_m + 1e-12


def test_the_inner_bound_is_reached_by_a_folded_2r():
    # 0.5 + 0.2 folded back (q2 = pi) puts the tip 0.3 m from the base: the bound is tight
    tip = chain_points(planar_2r(0.5, 0.2), np.array([0.0, np.pi]))[-1]
    assert np.linalg.norm(tip) == pytest.approx(reach_interval_m(tracked_point_steps_m(planar_2r(0.5, 0.2))[1])[0])


def test_puma_steps_by_hand():
    # Table 3 (modified D-H): joints 1 and 2 share an origin; a2 = 0.4318 from joint 2 to joint 3;
    # joint 3 to the wrist centre is (a3, d4 along -y after alpha = -90, d3) = (0.02032, 0.43307, 0.14909)
    anchor, steps = tracked_point_steps_m(puma560())
    np.testing.assert_allclose(anchor, [0.0, 0.0, 0.0])
    np.testing.assert_allclose(steps, [0.0, 0.4318, np.linalg.norm([0.02032, 0.43307, 0.14909])])


EXAMPLES = sorted(str(f) for f in (Path(__file__).parent.parent / "examples").glob("*.yaml"))


@pytest.mark.parametrize("name", list(BUILTIN_SCENARIOS) + EXAMPLES)
def test_no_seed_case_or_example_point_is_flagged(name):
    sc, base = load_scenario(name)
    assert unreachable_points(sc.compile(base)) == []
