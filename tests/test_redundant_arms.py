"""Redundant arms: the selection rule on hand-made solutions, and six- and seven-joint arms from
roboticstoolbox's D-H models against many chained-IK paths computed here (issue 10's targets),
every path re-checked with rtb's own FK and a densely sampled clearance."""

from __future__ import annotations

import numpy as np
import pytest

from cgaplan.analysis.selfmotion import planar_3r_optimum
from cgaplan.cga import make_config
from cgaplan.cga.config import RedundancyConfig
from cgaplan.cga.continuation import follow
from cgaplan.model.dh_models import robot_from_rtb
from cgaplan.model.problem import Problem
from cgaplan.objective.criteria import Criteria
from cgaplan.planner.plan import assess, choose, solve
from cgaplan.planner.redundancy import clearance_slack, joint_travel, roughness
from cgaplan.records import Solution

rtb = pytest.importorskip("roboticstoolbox")


# --- the selection rule on hand-made solutions ------------------------------------------------
def made(dmin_all_m: float, path) -> Solution:
    """A valid solution with the given D_minAll and joint path (the other criteria those of a valid one)."""
    q = np.asarray(path, dtype=float)
    c = Criteria(fitness=1.0, total_deviation_m=0.0, max_deviation_m=0.0, penalty=1.0, dmin_all_m=dmin_all_m,
                 dmin_all_knot=0, dmin_all_center_m=dmin_all_m + 0.05, dmin_all_center_knot=0, collisions=0,
                 jumps=0, max_joint_step_rad=float(np.abs(np.diff(q, axis=0)).max()), within_limits=True,
                 tolerance_m=0.001, dmin_swept_m=dmin_all_m)
    assert c.valid
    return Solution(q, c)


def ramp(travel_rad: float, n_knots: int = 5) -> np.ndarray:
    """A one-joint path moving evenly by ``travel_rad`` in all."""
    return np.linspace(0.0, travel_rad, n_knots)[:, None]


def test_slack_is_the_smaller_of_the_absolute_and_the_fraction():
    assert clearance_slack(0.5, 0.005, 0.02) == 0.005  # 2 % of 0.5 m is 10 mm: the 5 mm bound holds
    assert clearance_slack(0.1, 0.005, 0.02) == pytest.approx(0.002)
    assert clearance_slack(0.1, 0.005, 0.0) == 0.0  # no fraction: the safest, always
    assert clearance_slack(np.inf, 0.005, 0.02) == 0.005  # no obstacle: the absolute slack


def test_a_large_clearance_gives_up_at_most_the_absolute_slack():
    rc = RedundancyConfig()  # 2 mm, 2 %
    safest, within, beyond = made(0.300, ramp(3.0)), made(0.2985, ramp(2.0)), made(0.2975, ramp(1.0))
    assert choose([safest, within, beyond], rc) is within  # 1.5 mm lost for 1 rad; 2.5 mm is too much
    five = rc.model_copy(update={"clearance_slack_m": 0.005})
    assert choose([safest, within, beyond], five) is beyond  # a user's 5 mm: 2.5 mm may go
    assert choose([safest, within, beyond], None) is safest  # not redundant: the safest


def test_a_small_clearance_gives_up_at_most_its_fraction():
    rc = RedundancyConfig()
    # best 20 mm: the slack is 0.4 mm, not 5 mm (which would be a quarter of the clearance)
    safest, within, beyond = made(0.0200, ramp(3.0)), made(0.0197, ramp(2.0)), made(0.0195, ramp(1.0))
    assert choose([beyond, safest, within], rc) is within
    assert choose([beyond, safest, within], rc.model_copy(update={"clearance_slack_fraction": 0.5})) is beyond


def test_equal_travel_prefers_the_smoothest():
    rc = RedundancyConfig()
    jerky = made(0.1, [[0.0], [0.5], [0.5], [1.0]])  # travel 1, a stop halfway
    even = made(0.1, ramp(1.0, 4))  # travel 1, no acceleration
    assert joint_travel(jerky.joint_path_rad) == joint_travel(even.joint_path_rad)
    assert roughness(even.joint_path_rad) < roughness(jerky.joint_path_rad)
    assert choose([jerky, even], rc) is even
    # less travel wins over smoothness
    short = made(0.1, [[0.0], [0.4], [0.4], [0.9]])
    assert choose([jerky, even, short], rc) is short


def test_choose_against_brute_force_on_random_fronts():
    rng = np.random.default_rng(5)
    rc = RedundancyConfig()
    for _ in range(50):
        sols = [made(float(d), np.cumsum(rng.uniform(0, 0.3, (6, 2)), axis=0))
                for d in rng.uniform(0.01, 0.4, rng.integers(1, 6))]
        got = choose(sols, rc)
        best = max(s.criteria.dmin_all_m for s in sols)
        slack = min(rc.clearance_slack_m, rc.clearance_slack_fraction * best)
        near = [s for s in sols if s.criteria.dmin_all_m >= best - slack]
        assert got in near
        assert all(joint_travel(got.joint_path_rad) <= joint_travel(s.joint_path_rad) for s in near)


def test_within_the_slack_a_path_keeping_the_motion_limits_comes_before_less_travel():
    rc = RedundancyConfig()
    safest, within, beyond = made(0.300, ramp(3.0)), made(0.2985, ramp(2.0)), made(0.2975, ramp(0.5))
    short = made(0.2995, ramp(1.0))
    def keeps(q):  # a stand-in rule: paths travelling 2 rad or more keep the limits
        return joint_travel(q) >= 2.0 - 1e-12
    assert choose([safest, within, beyond, short], rc) is short  # no timing: the least travel
    assert choose([safest, within, beyond, short], rc, keeps) is within  # the lightest that keeps them
    # beyond the slack a path keeping the limits does not count; where none within it does, travel decides
    assert choose([safest, short], rc, lambda q: False) is short
    assert choose([made(0.1, ramp(1.0)), made(0.3, ramp(1.0))], None, keeps).criteria.dmin_all_m == 0.3


def test_the_stage_keeps_front_points_below_the_slack_that_nothing_dominates(monkeypatch):
    """spare_joint_solutions on hand-made stage output (the assessment too): the two ends always, then only
    the front's paths that the selection would never take and that no valid solution dominates."""
    import types

    import cgaplan.planner.plan as plan
    from cgaplan.planner.redundancy import FrontPoint

    clearance = {3.0: 0.300, 2.0: 0.2985,  # the safest and the smoothest (2 mm slack: floor 0.298)
                 1.0: 0.2990,  # within the slack with less travel: the rule would take it, so it must go
                 2.5: 0.20,  # less clear than the smoothest and longer: dominated
                 1.5: 0.20, 0.5: 0.05,  # kept
                 2.8: 0.25}  # the CGA's own
    stage = [("safest", 3.0), ("smoothest", 2.0), ("front", 1.0), ("front", 2.5), ("front", 1.5), ("front", 1.5),
             ("lightest", 0.5)]
    monkeypatch.setattr(plan, "redundancy_front", lambda *a, **k: tuple(
        FrontPoint(label, ramp(t), clearance[t], t) for label, t in stage))
    monkeypatch.setattr(plan, "assess", lambda problem, q, *a: made(clearance[joint_travel(q)], q))
    cga = [made(0.25, ramp(2.8))]
    out = plan.spare_joint_solutions(types.SimpleNamespace(tolerance=0.001), cga, make_config("default"),
                                     np.random.default_rng(0))
    assert [(s.label, joint_travel(s.joint_path_rad)) for s in out] == [
        ("safest", 3.0), ("smoothest", 2.0), ("front", 1.5), ("lightest", 0.5)]  # the repeat once
    assert choose(cga + out, RedundancyConfig()) is out[1]


def test_planar_3r_selected_path_within_95_percent_of_the_oracle():
    """The selected path itself (not only the safest) against the exhaustive self-motion oracle."""
    from cgaplan.model.robot import planar_3r

    robot = planar_3r(link_radius=0.02)
    a = np.linspace(0.0, 1.5, 14)
    path = np.column_stack([0.1 + 0.45 * np.cos(a), 0.1 + 0.45 * np.sin(a), 0 * a])  # an arc, two spheres
    prob = Problem(name="arc", robot=robot, desired=path, task=(0, 1),
                   obstacle_centres=[[0.3, 0.25, 0.0], [0.0, 0.45, 0.0]], obstacle_radii=[0.04, 0.05])
    oracle = planar_3r_optimum(prob)
    res = solve(prob, make_config("default", max_generations=60), seed=0)
    assert res.success
    assert res.selected.criteria.dmin_all_m >= 0.95 * oracle.dmin_all_m
    assert res.selected.criteria.dmin_all_m <= oracle.dmin_all_m + oracle.resolution_m


# --- six- and seven-joint arms against many chained-IK paths ----------------------------------
LINK_RADIUS_M, SPHERE_RADIUS_M, GAP_M = 0.04, 0.06, 0.03
N_KNOTS, MAX_STEP_RAD = 15, 0.2


def rtb_points(model, q: np.ndarray) -> np.ndarray:
    """The chain points from rtb alone: its frame origins, repeats dropped, then the tool point."""
    origins = [np.zeros(3)] + [t.t for t in model.fkine_all(q)[1:]] + [model.fkine(q).t]
    out = [origins[0]]
    for p in origins[1:]:
        if np.linalg.norm(p - out[-1]) > 1e-9:
            out.append(p)
    return np.array(out)


def sampled_clearance(model, path: np.ndarray, centres: np.ndarray, samples: int = 4001) -> float:
    """Least distance, over the knots, of densely sampled link-axis points to the spheres, less both radii."""
    t = np.linspace(0.0, 1.0, samples)[:, None]
    best = np.inf
    for q in path:
        p = rtb_points(model, q)
        pts = np.concatenate([(1 - t) * a + t * b for a, b in zip(p[:-1], p[1:])])
        d = np.linalg.norm(pts[:, None, :] - centres[None], axis=-1).min()
        best = min(best, d - LINK_RADIUS_M - SPHERE_RADIUS_M)
    return float(best)


def arm_case(model, path: np.ndarray, rng: np.random.Generator) -> Problem:
    """``path`` with one sphere beside the elbow of a chained-IK path's middle knot (followed without
    obstacles), ``GAP_M`` clear of its links, across the plane of base, elbow and tool."""
    robot = robot_from_rtb(model, LINK_RADIUS_M)
    bare = Problem(name=model.name, robot=robot, desired=path, task=(0, 1, 2), obstacle_centres=np.zeros((0, 3)),
                   obstacle_radii=np.zeros(0), max_joint_step=MAX_STEP_RAD)
    lo, hi = bare.limits[:, 0], bare.limits[:, 1]
    f = follow(bare, rng.uniform(lo, hi, (32, bare.n_joints)), MAX_STEP_RAD)
    whole = np.flatnonzero(f.knots_followed == N_KNOTS)
    ref = f.joint_path_rad[whole[int(np.argmin([joint_travel(f.joint_path_rad[i].T) for i in whole]))]].T
    pts = rtb_points(model, ref[N_KNOTS // 2])
    elbow = pts[len(pts) // 2]
    across = np.cross(elbow - pts[0], pts[-1] - pts[0])
    centre = elbow + across / np.linalg.norm(across) * (SPHERE_RADIUS_M + LINK_RADIUS_M + GAP_M)
    return Problem(name=model.name, robot=robot, desired=path, task=(0, 1, 2), obstacle_centres=centre[None],
                   obstacle_radii=[SPHERE_RADIUS_M], max_joint_step=MAX_STEP_RAD)


def chained_ik_baseline(problem: Problem, starts: int, rng: np.random.Generator) -> tuple[float, float]:
    """Best D_minAll among the valid chained-IK paths from random knot-0 starts, and the least
    travel among those within 2 mm of it."""
    lo, hi = problem.limits[:, 0], problem.limits[:, 1]
    f = follow(problem, rng.uniform(lo, hi, (starts, problem.n_joints)), problem.max_joint_step)
    valid = [s for s in (assess(problem, f.joint_path_rad[i].T) for i in np.flatnonzero(f.knots_followed == N_KNOTS))
             if s.criteria.valid]
    assert len(valid) >= 3, "the case must leave chained IK several valid paths"
    best = max(s.criteria.dmin_all_m for s in valid)
    return best, min(joint_travel(s.joint_path_rad) for s in valid if s.criteria.dmin_all_m >= best - 0.002)


def seam(centre, half_length_m: float) -> np.ndarray:
    t = np.linspace(-1.0, 1.0, N_KNOTS)
    return np.column_stack([centre[0] + 0 * t, centre[1] + half_length_m * t, centre[2] + 0 * t])


def arc(radius_m: float, height_m: float, half_angle_rad: float) -> np.ndarray:
    a = np.linspace(-half_angle_rad, half_angle_rad, N_KNOTS)
    return np.column_stack([radius_m * np.cos(a), radius_m * np.sin(a), height_m + 0 * a])


@pytest.mark.parametrize("model_name,path", [
    ("Panda", seam((0.5, 0.0, 0.45), 0.3)),  # 7 joints
    ("UR5", arc(0.45, 0.15, 0.7)),  # 6 joints, the last cannot move the tracked point
])
def test_arm_meets_the_chained_ik_targets(model_name, path, check_front):
    model = getattr(rtb.models.DH, model_name)()
    prob = arm_case(model, path, np.random.default_rng(0))
    best_m, least_rad = chained_ik_baseline(prob, 120, np.random.default_rng(1))
    res = solve(prob, make_config("default", max_generations=40), seed=0)
    assert res.success
    q = res.selected.joint_path_rad
    # the tool on the path by rtb's own FK
    tool = np.array([model.fkine(qq).t for qq in q])
    assert np.abs(tool - prob.desired).sum(axis=1).max() <= prob.tolerance
    # the clearance reported is the one densely sampled (to the sampling's resolution)
    assert res.selected.criteria.dmin_all_m == pytest.approx(sampled_clearance(model, q, prob.obstacle_centres),
                                                             abs=2e-4)
    # a joint that cannot move the tool (by rtb's FK: turning it leaves the tool point) stays still
    for h in range(model.n):
        turned = q.copy()
        turned[:, h] += 0.5
        if np.abs(np.array([model.fkine(qq).t for qq in turned]) - tool).max() < 1e-9:
            assert np.ptp(q[:, h]) == 0.0, f"joint {h + 1} moves but cannot move the tool"
    # issue 10's targets
    assert res.selected.criteria.dmin_all_m >= best_m - 0.002
    assert joint_travel(q) <= 2.0 * least_rad + 0.5
    assert np.abs(np.diff(q, axis=0)).max() <= prob.max_joint_step
    # the front of clearance against travel it reports, each point's clearance by rtb's FK, densely sampled
    check_front(prob, res, lambda path: sampled_clearance(model, path, prob.obstacle_centres), 2e-4)
