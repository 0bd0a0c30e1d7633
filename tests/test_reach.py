"""Certain infeasibility: path points outside the reach interval of the chain (model/reach.py)."""

import doctest
from pathlib import Path

import numpy as np
import pytest

from cgaplan.model import reach
from cgaplan.model.kinematics import chain_points
from cgaplan.model.problem import Problem
from cgaplan.model.reach import ReachViolation, link_lengths_m, reach_interval_m, unreachable_points
from cgaplan.model.robot import DHRow, Robot, planar_2r, puma560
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


def test_the_base_point_is_the_origin_of_distances():
    arm = Robot(name="moved", rows=(DHRow(a=0.5), DHRow(a=0.5)), base=(2.0, 0.0, 0.0))
    p = problem(arm, [[2.9, 0.0, 0.0], [3.2, 0.0, 0.0]], task=(0, 1))
    assert [v.knot for v in unreachable_points(p)] == [1]


def random_robot(rng, convention):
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


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_lengths_and_interval_against_forward_kinematics(convention):
    """Dense sampling: the chain points are the stated distances apart, and the tool point never
    leaves the reach interval, for random chains of both conventions with tools and fixed rows."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        robot = random_robot(rng, convention)
        q = rng.uniform(-np.pi, np.pi, size=(2000, robot.n_joints))
        pts = chain_points(robot, q)
        gaps = np.linalg.norm(np.diff(pts, axis=-2), axis=-1)
        np.testing.assert_allclose(gaps, np.broadcast_to(link_lengths_m(robot), gaps.shape), atol=1e-12)
        inner, outer = reach_interval_m(link_lengths_m(robot))
        dist = np.linalg.norm(pts[:, -1] - np.asarray(robot.base), axis=-1)
        assert dist.max() <= outer + 1e-12 and dist.min() >= inner - 1e-12


def test_puma_lengths_by_hand():
    # Table 3: a2 = 0.4318, d3 = 0.14909 (row 3), a3 = 0.02032, d4 = 0.43307 (row 4)
    np.testing.assert_allclose(link_lengths_m(puma560()),
                               [np.hypot(0.4318, 0.14909), np.hypot(0.02032, 0.43307)])


EXAMPLES = sorted(str(f) for f in (Path(__file__).parent.parent / "examples").glob("*.yaml"))


@pytest.mark.parametrize("name", list(BUILTIN_SCENARIOS) + EXAMPLES)
def test_no_seed_case_or_example_point_is_flagged(name):
    sc, base = load_scenario(name)
    assert unreachable_points(sc.compile(base)) == []
