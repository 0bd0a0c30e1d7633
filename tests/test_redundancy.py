"""The redundancy stage: its pieces against hand-worked numbers and brute force, the whole against the oracle."""

import itertools

import numpy as np
import pytest

from cgaplan.analysis.selfmotion import planar_3r_optimum
from cgaplan.cga import make_config
from cgaplan.cga.config import RedundancyConfig
from cgaplan.model.kinematics import end_effector, jacobian_position
from cgaplan.model.problem import Problem
from cgaplan.model.robot import DHRow, Robot, planar_3r
from cgaplan.planner.plan import solve
from cgaplan.planner.redundancy import (free_joints, is_redundant, joint_travel, least_travel_nodes, maxmin_nodes,
                                        null_space_basis, project_to_task, redundancy_front, steps_within)


def planar(lengths, radius=0.02):
    """A planar arm of any number of links (the four-link one has a joint about the tool point)."""
    return Robot(name="planar", rows=tuple(DHRow(a=a) for a in lengths), link_radius=(radius,))


def line_case(robot=None, n_knots=12):
    t = np.linspace(0, 1, n_knots)[:, None]
    path = np.column_stack([(1 - t) * [0.7, -0.2] + t * [0.3, 0.6], np.zeros(n_knots)])
    return Problem(name="line", robot=robot or planar_3r(link_radius=0.02), desired=path, task=(0, 1),
                   obstacle_centres=[[0.35, 0.05, 0.0], [0.6, 0.35, 0.0]], obstacle_radii=[0.06, 0.05])


def test_null_space_basis_is_orthonormal_and_annihilated(rng):
    robot = planar_3r(link_radius=0.02)
    q = rng.uniform(-2, 2, (5, 3))
    jac = jacobian_position(robot, q)[:, :2, :]
    b = null_space_basis(jac, np.ones(3, dtype=bool))
    assert b.shape == (5, 3, 1)
    np.testing.assert_allclose(jac @ b, 0.0, atol=1e-7)
    np.testing.assert_allclose(np.linalg.norm(b[..., 0], axis=1), 1.0)


def test_a_joint_that_cannot_move_the_tool_is_frozen_and_stays_still(rng):
    prob = line_case(planar((0.4, 0.35, 0.25, 0.0)))  # joint 4 turns about the tool point
    q = rng.uniform(-2, 2, (6, 4))
    assert free_joints(prob, q).tolist() == [True, True, True, False]
    seed = planar_3r_optimum(line_case(), n_phi=24).joint_path_rad
    seeds = np.concatenate([seed, np.full((len(seed), 1), 0.3)], axis=1)[None]
    few = RedundancyConfig(self_motion_samples=32, ascent_iterations=3, smoothing_iterations=3)
    for f in redundancy_front(prob, seeds, np.random.default_rng(0), few):
        np.testing.assert_allclose(f.joint_path_rad[:, 3], 0.3)


def test_projection_lands_on_the_task(rng):
    prob = line_case()
    q0 = rng.uniform(-1, 1, (prob.n_knots, 3))
    q, err = project_to_task(prob, q0, np.arange(prob.n_knots), np.ones(3, dtype=bool), iterations=60)
    assert err.max() < 1e-9
    np.testing.assert_allclose(end_effector(prob.robot, q)[:, :2], prob.desired_task, atol=1e-9)


def test_dynamic_programmes_against_brute_force():
    rng = np.random.default_rng(3)
    for _ in range(15):
        s, n_k, m = 3, 4, 2
        q = rng.uniform(-1, 1, (s, n_k, m))
        c = rng.uniform(0, 1, (s, n_k))
        ok = steps_within(q, 1.0)
        paths = [p for p in itertools.product(range(s), repeat=n_k)
                 if all(ok[k, p[k + 1], p[k]] for k in range(n_k - 1))]
        if not paths:
            continue
        best = max(min(c[p[k], k] for k in range(n_k)) for p in paths)
        value, nodes = maxmin_nodes(c, ok)
        assert value == best
        allowed = c >= 0.3
        fits = [p for p in paths if all(allowed[p[k], k] for k in range(n_k))]
        travel = {p: joint_travel(q[list(p), np.arange(n_k)]) for p in fits}
        got = least_travel_nodes(q, allowed, ok)
        if not fits:
            assert got is None
        else:
            assert joint_travel(q[got, np.arange(n_k)]) == pytest.approx(min(travel.values()), abs=1e-12)


def test_compiled_steps_are_the_numpy_reference(rng):
    from cgaplan.objective.continuity import steps_within as reference_steps
    from cgaplan.objective.continuity import steps_within_fused

    for shape in ((1, 2, 1), (7, 5, 3), (40, 9, 6), (333, 4, 3)):  # the last: vector loops and their tails
        q = rng.uniform(-1.0, 1.0, shape)
        q[rng.random(shape[:2]) < 0.1] = np.nan  # nodes off the task are never within a step
        for step in (0.05, 0.5, 3.0):
            expected = reference_steps(q, step)
            assert np.array_equal(steps_within_fused(q, np.full(shape[-1], step)), expected)
            assert np.array_equal(steps_within(q, step), expected)
    per_joint = np.array([0.2, 0.6])  # one limit each: joint 1 is held to 0.2, joint 2 may move 0.6
    q = rng.uniform(-0.5, 0.5, (30, 6, 2))
    assert np.array_equal(steps_within(q, per_joint), steps_within(q / per_joint, 1.0))
    q = np.zeros((2, 3, 2))
    q[1, 1, 0] = np.nan
    assert not steps_within(q, 1.0)[0, 1].any() and not steps_within(q, 1.0)[1, :, 1].any()


def test_compiled_least_travel_is_the_numpy_reference_bit_for_bit(rng):
    from cgaplan.objective.continuity import least_travel_costs, least_travel_costs_fused
    from cgaplan.objective.continuity import steps_within as reference_steps

    for s, n_k, m, n_f in ((1, 2, 1, 1), (12, 5, 3, 2), (60, 8, 7, 4), (40, 6, 9, 3), (333, 4, 3, 6)):
        for q in (rng.uniform(-1.0, 1.0, (s, n_k, m)), rng.integers(-2, 3, (s, n_k, m)) * 0.25):  # the second: ties
            q = q.astype(float)
            q[rng.random((s, n_k)) < 0.1] = np.nan
            ok = reference_steps(q, 0.8)
            allowed = rng.random((n_f, s, n_k)) < 0.7
            cost, back = least_travel_costs(q, allowed, ok)
            cost_f, back_f = least_travel_costs_fused(q, allowed, ok)
            assert np.array_equal(cost, cost_f) and np.array_equal(back, back_f)


def test_walks_stay_on_the_task_and_move_along_the_self_motion(rng):
    from cgaplan.planner.redundancy import task_error, walk_self_motion

    prob = line_case()
    seed = follow_line(prob)
    free = np.ones(3, dtype=bool)
    walks = walk_self_motion(prob, seed[None], free, rng, step_rad=0.1, n_steps=8, keep_every=2)
    assert walks.shape == (8, prob.n_knots, 3)  # 2 ways x 4 kept steps
    on = ~np.isnan(walks).any(axis=-1)
    assert on[:, 0].all()  # the first knots at least walk the whole way
    knots = np.broadcast_to(np.arange(prob.n_knots), on.shape)[on]
    assert task_error(prob, walks[on], knots).max() <= prob.tolerance * 1e-3
    # each kept step is two steps of 0.1 rad along the self-motion away from the one before: they spread out
    ways = walks.reshape(4, 2, prob.n_knots, 3)
    reach = np.linalg.norm(ways[-1, :, 0] - seed[0], axis=-1)
    assert (reach > 0.4).all()
    assert np.linalg.norm(ways[-1, 0, 0] - ways[-1, 1, 0]) > 0.8  # the two ways go opposite ways


def follow_line(prob):
    """One chained-IK path along ``prob``'s task (elbow as the start gives it)."""
    from cgaplan.cga.continuation import follow

    f = follow(prob, np.array([[0.2, 1.0, 0.5]]), prob.max_joint_step)
    assert f.knots_followed[0] == prob.n_knots
    return f.joint_path_rad[0].T


def test_followed_seeds_lie_on_the_task_within_limits_and_steps(rng):
    from cgaplan.planner.redundancy import followed_seeds, task_error

    prob = line_case()
    free = np.array([True, True, True])
    paths = followed_seeds(prob, free, np.zeros(3), 24, rng)
    assert len(paths) >= 4  # random starts fall into both elbows and many spins
    knots = np.tile(np.arange(prob.n_knots), len(paths))
    assert task_error(prob, paths.reshape(-1, 3), knots).max() <= prob.tolerance * 1e-3
    assert (paths >= prob.limits[:, 0]).all() and (paths <= prob.limits[:, 1]).all()
    assert np.abs(np.diff(paths, axis=1)).max() <= prob.max_joint_step
    # a joint that cannot move the tool is held where it is told
    four = line_case(planar((0.4, 0.35, 0.25, 0.0)))  # joint 4 turns about the tool point
    held = followed_seeds(four, np.array([True, True, True, False]), np.full(4, 0.3), 8, rng)
    assert len(held) and (held[..., 3] == 0.3).all()


def test_front_reaches_the_oracle_from_a_poor_seed():
    prob = line_case()
    oracle = planar_3r_optimum(prob)
    seed = planar_3r_optimum(prob, n_phi=24)  # a coarse grid: a valid but poorer path
    front = redundancy_front(prob, seed.joint_path_rad[None], np.random.default_rng(1),
                             RedundancyConfig(self_motion_samples=96))
    safest, smoothest = front[:2]
    assert (safest.label, smoothest.label) == ("safest", "smoothest")
    assert safest.dmin_all_m >= 0.95 * oracle.dmin_all_m
    assert safest.dmin_all_m <= oracle.dmin_all_m + oracle.resolution_m  # no better than the truth
    assert smoothest.dmin_all_m >= safest.dmin_all_m - 0.005 - 1e-9
    assert smoothest.joint_travel_rad <= safest.joint_travel_rad + 1e-9
    for f in front:
        assert np.abs(np.diff(f.joint_path_rad, axis=0)).max() <= prob.max_joint_step
        err = np.abs(end_effector(prob.robot, f.joint_path_rad)[:, :2] - prob.desired_task).sum(axis=1)
        assert err.max() <= 1e-6


def test_solve_spends_spare_joints_only_on_redundant_tasks(seed_problems):
    assert not any(is_redundant(p) for p in seed_problems.values())
    prob = line_case()
    assert is_redundant(prob)
    res = solve(prob, make_config("default", max_generations=120), seed=0)
    cga_valid = [s.criteria.dmin_all_m for s in res.solutions if s.label is None and s.criteria.valid]
    labelled = {s.label: s for s in res.solutions if s.label}
    assert {"safest", "smoothest"} <= set(labelled) <= {"safest", "smoothest", "front", "lightest"}
    assert res.success and res.selected.label in ("safest", "smoothest")
    best = max(s.criteria.dmin_all_m for s in res.solutions if s.criteria.valid)
    assert best >= max(cga_valid, default=-np.inf)
    assert res.selected.criteria.dmin_all_m >= best - res.config.redundancy.clearance_slack_m
    # the report's table says the same as the plan: each solution's label, travel and place on the front
    from cgaplan.outputs.report import solutions_table

    html = solutions_table(res.solutions, res.front)
    assert "<th>label</th>" in html and "<th>on the front</th>" in html
    rows = html.split("<tbody>")[1].split("</tr>")[:-1]
    assert len(rows) == len(res.solutions)
    for k, (row, sol) in enumerate(zip(rows, res.solutions)):
        cells = [c.rsplit("<td>", 1)[1] for c in row.split("</td>")[:-1]]
        assert cells[1] == (sol.label or "–") and float(cells[2]) == pytest.approx(sol.joint_travel_rad, abs=5e-4)
        assert cells[3] == ("yes" if k in res.front else "no")
    assert "<th>label</th>" not in solutions_table([s for s in res.solutions if s.label is None])


# --- axis tasks: the spin about the tool axis is the spare freedom (issues 9 and 10) ---------------------------

BENT_TORCH = dict(tool=(0.0, 0.08, 0.16), tool_rpy_rad=(0.4, 0.0, 0.0))  # 8 cm off the flange axis
AXIS_LAYOUTS = {  # reference joints, move (m), bow (deg), obstacles beside the wrist's spin circle
    "line-2-spheres": ([-0.5, 0.4, -2.6, -0.6, 1.1, 0.5], [0.2, 0.1, 0.0], 0.0,
                       [("sphere", 0.0, 60, 0.16, 0.05), ("sphere", 1.0, 240, 0.16, 0.05)]),
    "line-2-boxes": ([0.2, 0.6, -2.2, 0.3, 0.8, -0.4], [0.0, 0.25, -0.1], 0.0,
                     [("box", 0.0, 90, 0.2, 0.08), ("box", 1.0, 270, 0.2, 0.08)]),
    "arc-2-spheres": ([0.9, 0.8, -2.0, 0.9, 0.6, 0.2], [-0.1, 0.2, -0.1], 60.0,
                      [("sphere", 0.0, 0, 0.17, 0.05), ("sphere", 1.0, 180, 0.17, 0.05)]),
    # one branch only clears both, by about the safety distance: its CGA paths are all penalised
    "arc-sphere-near-box": ([0.9, 0.8, -2.0, 0.9, 0.6, 0.2], [-0.1, 0.2, -0.1], 60.0,
                            [("sphere", 0.2, 300, 0.18, 0.05), ("box", 0.8, 120, 0.2, 0.08)]),
}


@pytest.fixture(scope="module", params=sorted(AXIS_LAYOUTS))
def axis_case(request):
    pytest.importorskip("roboticstoolbox")  # the oracle's closed-form IK
    from cgaplan.analysis.axis_spin import axis_optimum, axis_task_case
    from cgaplan.model.robot import puma560_full

    q, move, bow, obstacles = AXIS_LAYOUTS[request.param]
    prob = axis_task_case(request.param, puma560_full(link_radius=0.03, **BENT_TORCH), q, move, 14, obstacles, bow)
    return prob, axis_optimum(prob, n_spin=72)


def test_axis_task_spends_the_spin_on_clearance_against_the_oracle(axis_case):
    prob, oracle = axis_case
    assert is_redundant(prob) and prob.n_joints == 6
    # the layouts are built so that the spin matters: the oracle's free spin beats any fixed one
    spin_helps = oracle.dmin_all_m > oracle.fixed_dmin_all_m + oracle.fixed_resolution_m
    for seed in (0, 1):
        res = solve(prob, make_config("default"), seed=seed)
        assert res.success
        safest = max((s for s in res.solutions if s.criteria.valid), key=lambda s: s.criteria.dmin_all_m)
        c = safest.criteria
        assert c.max_orientation_error_deg <= 0.5 and c.max_deviation_m <= prob.tolerance
        assert c.dmin_all_m >= 0.95 * oracle.best_m
        assert c.dmin_all_m <= oracle.bound_m + 1e-9  # no better than the truth
        if spin_helps:  # issue 9: it uses the spin to beat the best fixed-spin branch
            assert c.dmin_all_m > oracle.fixed_dmin_all_m + oracle.fixed_resolution_m


def test_limit_use_rule_is_the_trajectorys_own_check():
    pytest.importorskip("scipy")
    import dataclasses

    from cgaplan.planner.timing import limit_use_rule
    from cgaplan.planner.timing import time_problem_path

    base = line_case()
    timed = dataclasses.replace(base, update_rate_hz=10.0, velocity_limits=(2.0,) * 3, acceleration_limits=(20.0,) * 3)
    assert limit_use_rule(base) is None  # no limits, no timing
    assert limit_use_rule(dataclasses.replace(base, update_rate_hz=10.0)) is None  # knot times, no limits
    # limits alone ask for the time-optimal timing, which keeps them by construction
    assert limit_use_rule(dataclasses.replace(timed, update_rate_hz=None)) is None
    rule = limit_use_rule(timed)
    assert rule is not None
    n = base.n_knots
    still = np.tile([0.3, 0.8, -0.4], (n, 1))
    slow = still + np.linspace(0.0, 0.1, n)[:, None]  # 0.1 rad in 1.1 s, from rest to rest
    fast = still + np.linspace(0.0, 2.0, n)[:, None]  # 2 rad in 1.1 s: beyond 2 rad/s and 20 rad/s^2
    for q, expected in ((slow, True), (fast, False)):
        traj = time_problem_path(timed, q)
        assert traj.limits_hold is expected
        assert rule(q) == traj.worst.ratio and (rule(q) <= 1.0) is expected


# --- the front of clearance against joint travel (the trade-off the selection made) ---------------------------

def test_pareto_front_against_brute_force():
    from cgaplan.records import pareto_front

    rng = np.random.default_rng(5)
    for _ in range(200):
        n = int(rng.integers(0, 8))
        d = rng.choice([0.01, 0.02, 0.03, np.inf], n)  # few values: ties and repeats
        t = rng.integers(0, 4, n).astype(float)
        got = pareto_front(d, t)
        want = [i for i in range(n) if not any(
            (d[j] >= d[i] and t[j] <= t[i] and (d[j] > d[i] or t[j] < t[i])) or (d[j] == d[i] and t[j] == t[i] and j < i)
            for j in range(n))]
        assert sorted(got) == want
        assert all(d[a] > d[b] and t[a] > t[b] for a, b in zip(got, got[1:]))


def planar_clearance(prob: Problem, path: np.ndarray) -> float:
    """D_minAll of a planar arm by hand: each link's axis segment (cumulative angles) to each sphere, less the radii."""
    best = np.inf
    for q in path:
        angle = np.cumsum(q)
        joints = np.vstack([[0.0, 0.0], np.cumsum(np.column_stack([np.cos(angle), np.sin(angle)])
                                                  * [[r.a] for r in prob.robot.rows], axis=0)])
        for c, r in zip(prob.obstacle_centres[:, :2], prob.obstacle_radii):
            for a, b in zip(joints[:-1], joints[1:]):
                u = np.clip(np.dot(c - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
                best = min(best, np.linalg.norm(a + u * (b - a) - c) - r - prob.robot.link_radius[0])
    return float(best)


def test_planar_3r_front_is_non_dominated_valid_and_ends_at_the_safest_and_the_lightest(check_front):
    prob = line_case()
    res = solve(prob, make_config("default", max_generations=120), seed=0)
    check_front(prob, res, lambda q: planar_clearance(prob, q), 1e-9)
    # without the front's extra points the plan selects the same path and reports the two ends only
    off = solve(prob, make_config("default", max_generations=120, front_points=0), seed=0)
    assert np.array_equal(off.joint_path, res.joint_path)
    assert {s.label for s in off.solutions} <= {None, "safest", "smoothest"}


def peak_speeds(prob, q):
    """Each joint's largest speed on the timed spline, sampled densely (rad/s)."""
    from cgaplan.planner.timing import time_problem_path

    traj = time_problem_path(prob, q)
    return np.abs(traj.sample(np.linspace(traj.time_s[0], traj.time_s[-1], 4000))[1]).max(axis=0)


@pytest.mark.parametrize("timing", [{"update_rate_hz": 10.0}, {"tool_speed": 0.8}], ids=["knot-times", "tool-speed"])
def test_with_knot_times_and_velocity_limits_the_stage_offers_a_path_within_them(timing):
    pytest.importorskip("scipy")  # the trajectory's check
    import dataclasses

    from cgaplan.planner.redundancy import knot_step_limits
    from cgaplan.planner.timing import time_problem_path

    base = line_case()
    assert knot_step_limits(base) is None  # no knot times
    assert knot_step_limits(dataclasses.replace(base, **timing)) is None  # no limits
    seed = planar_3r_optimum(base, n_phi=24).joint_path_rad
    few = RedundancyConfig(self_motion_samples=64, ascent_iterations=3, smoothing_iterations=5)
    loose = dataclasses.replace(base, velocity_limits=(50.0,) * 3, **timing)
    free = {f.label: f for f in redundancy_front(loose, seed[None], np.random.default_rng(0), few)}
    assert "within-limits" not in free  # limits nothing comes near: the smoothest keeps them, no other is needed
    # the end link, a spare joint, held to half the speed the smoothest path gives it; the others twice theirs
    peaks = peak_speeds(loose, free["smoothest"].joint_path_rad)
    limits = peaks * np.array([2.0, 2.0, 0.5])
    timed = dataclasses.replace(base, velocity_limits=tuple(limits), **timing)
    # the shortest knot interval: the knot times', or the desired path's at the tool speed (its knots even here)
    interval = 0.1 if "update_rate_hz" in timing else np.linalg.norm(np.diff(base.desired, axis=0), axis=1).min() / 0.8
    np.testing.assert_allclose(knot_step_limits(timed), np.minimum(limits * interval, base.max_joint_step))
    front = {f.label: f for f in redundancy_front(timed, seed[None], np.random.default_rng(0), few)}
    assert not time_problem_path(timed, front["smoothest"].joint_path_rad).limits_hold
    q = front["within-limits"].joint_path_rad
    assert (np.abs(np.diff(q, axis=0)) <= knot_step_limits(timed) + 1e-12).all()
    assert time_problem_path(timed, q).limits_hold  # the timed spline, not only the knot steps
    assert (peak_speeds(timed, q) <= limits * (1 + 1e-6)).all()
    err = np.abs(end_effector(timed.robot, q)[:, :2] - timed.desired_task).sum(axis=1)
    assert err.max() <= 1e-6
    safest = front["safest"].dmin_all_m
    assert front["within-limits"].dmin_all_m >= safest - min(few.clearance_slack_m,
                                                             few.clearance_slack_fraction * safest) - 1e-9
    # the whole solve selects a path that keeps them, within the slack of the safest
    res = solve(timed, make_config("default", max_generations=120), seed=0)
    assert res.success and time_problem_path(timed, res.selected.joint_path_rad).limits_hold
    best = max(s.criteria.dmin_all_m for s in res.solutions if s.criteria.valid)
    assert res.selected.criteria.dmin_all_m >= best - res.config.redundancy.clearance_slack_m
    # limits no sampled path keeps: nothing is offered in their name
    frozen = dataclasses.replace(timed, velocity_limits=(1e-6, 50.0, 50.0))
    assert "within-limits" not in {f.label for f in redundancy_front(frozen, seed[None], np.random.default_rng(0), few)}
