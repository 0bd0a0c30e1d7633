"""A start pose (the robot's current joints) is every solution's knot 0, and it fixes the branch."""

import dataclasses

import numpy as np
import pytest

from cgaplan.analysis.ik import branch_paths, fit_limits
from cgaplan.cga import CGA
from cgaplan.cga.config import make_config
from cgaplan.cga.islands import anchored
from cgaplan.cga.offspring import START_WIDTH_KNOTS, make_breeder
from cgaplan.cga.operators import restore_start, start_decay
from cgaplan.model.kinematics import end_effector
from cgaplan.planner.plan import solve
from cgaplan.planner.polish import polish_path

LIMITS = np.array([[-2.0, 2.0]])


def test_restore_start_by_hand():
    # a shift of +0.5 fading as exp(-i^2 / 2): 0.5, 0.303265, 0.067668, 0.005554
    out = restore_start(np.full((1, 1, 4), 1.5), np.array([2.0]), LIMITS, 1.0)
    np.testing.assert_allclose(out[0, 0], [2.0, 1.803265, 1.567668, 1.505554], atol=1e-6)
    # 1.95 + 0.303265 and 1.95 + 0.067668 pass the upper limit: clipped there
    out = restore_start(np.array([[[1.0, 1.95, 1.95]]]), np.array([1.5]), LIMITS, 1.0)
    assert out[0, 0].tolist() == [1.5, 2.0, 2.0]
    # a start outside the limits stays where it is: only the knots after it are clipped
    out = restore_start(np.full((1, 1, 3), 1.0), np.array([2.5]), LIMITS, 1.0)
    np.testing.assert_allclose(out[0, 0], [2.5, 1.909796, 1.203003], atol=1e-6)


def test_restore_start_is_exact_at_knot_0_smooth_and_local():
    rng = np.random.default_rng(3)
    n_k = 60
    t = np.linspace(0.0, 1.0, n_k)
    # smooth curves well inside the limits, so nothing is clipped
    pop = 0.5 * np.sin(2 * np.pi * t * rng.uniform(0.5, 1.5, (20, 3, 1)) + rng.uniform(0, 6, (20, 3, 1)))
    start = np.array([0.7, -0.4, 0.1])
    out = restore_start(pop, start, np.repeat(LIMITS, 3, axis=0), START_WIDTH_KNOTS)
    assert np.array_equal(out[:, :, 0], np.broadcast_to(start, (20, 3)))
    shift = (start[None, :] - pop[:, :, 0])[..., None]
    np.testing.assert_allclose(out - pop, shift * start_decay(START_WIDTH_KNOTS, n_k), rtol=0, atol=1e-15)
    # the largest knot-to-knot step grows by at most |shift| times the decay's steepest step
    steep = np.abs(np.diff(start_decay(START_WIDTH_KNOTS, n_k))).max()
    step_in = np.abs(np.diff(pop, axis=2)).max(axis=2)
    step_out = np.abs(np.diff(out, axis=2)).max(axis=2)
    assert np.all(step_out <= step_in + np.abs(shift[..., 0]) * steep + 1e-15)
    # beyond ~9 widths the shift is below an ulp: the curves are untouched
    far = int(np.ceil(9 * START_WIDTH_KNOTS))
    assert np.array_equal(out[:, :, far:], pop[:, :, far:])


@pytest.fixture(scope="module")
def puma(seed_problems):
    problem = seed_problems["puma-path1"]
    branches = []
    for label, raw in branch_paths(problem.robot, problem.desired):
        fitted = [fit_limits(raw[h], *problem.limits[h]) for h in range(problem.n_joints)]
        if all(f is not None for f in fitted):
            branches.append((label, np.vstack(fitted).T))  # (N_k, M)
    return problem, dict(branches)


def test_every_curve_bred_starts_at_the_start_and_both_kernels_agree(puma):
    problem, branches = puma
    start = next(iter(branches.values()))[0]
    prob = dataclasses.replace(problem, start=tuple(start))
    kids = {}
    for kernel in ("numba", "numpy"):
        cfg = make_config("default", population=40, kernel=kernel)
        breeder = make_breeder(prob, cfg)
        state = CGA(prob, cfg, np.random.default_rng(0)).strategy.start()
        assert np.array_equal(state.population[:, :, 0], np.broadcast_to(start, (40, 3)))
        new = np.full_like(state.population, np.nan)
        breeder.next_blocks(np.random.default_rng(1), state.population, state.evaluation, [(0, 20), (20, 40)], new)
        kids[kernel] = new
        mutants = breeder.mutants(np.random.default_rng(2), new[5], state.evaluation.point_deviation[5], 6)
        for pop in (new, mutants, breeder.immigrants(np.random.default_rng(3), 6)):
            assert np.array_equal(pop[:, :, 0], np.broadcast_to(start, (len(pop), 3)))
            assert np.all((pop >= prob.limits[:, :1]) & (pop <= prob.limits[:, 1:]))
    np.testing.assert_allclose(kids["numba"], kids["numpy"], rtol=0, atol=1e-12)


def test_islands_with_a_start_spread_over_the_final_pose_only(puma):
    problem, branches = puma
    start = next(iter(branches.values()))[0]
    breeder = make_breeder(dataclasses.replace(problem, start=tuple(start)), make_config("default"))
    out = anchored(breeder, np.random.default_rng(4), 8, [], np.arange(0, problem.n_knots, 9))
    assert np.array_equal(out[:, :, 0], np.broadcast_to(start, (8, 3)))
    assert np.all(out[:, :, -1].std(axis=0) > 0.05)  # ANCHOR_SPREAD of each joint's range


@pytest.mark.parametrize("kernel", ["numpy", "numba"])
def test_polish_leaves_knot_0_at_the_start(puma, kernel):
    problem, branches = puma
    branch = next(iter(branches.values()))
    off = branch + 1e-3  # about a millimetre off the path at every knot, knot 0 included
    free = polish_path(problem, off, kernel=kernel).joint_path_rad
    held = polish_path(dataclasses.replace(problem, start=tuple(off[0])), off, kernel=kernel).joint_path_rad
    np.testing.assert_allclose(free, branch, rtol=0, atol=1e-6)  # every knot back on the path
    assert np.array_equal(held[0], off[0])
    np.testing.assert_allclose(held[1:], branch[1:], rtol=0, atol=1e-6)


@pytest.mark.parametrize("label", ["right-arm/elbow-up", "right-arm/elbow-down", "left-arm/elbow-up",
                                   "left-arm/elbow-down"])
def test_a_start_on_a_branch_gives_a_solution_on_that_branch(puma, label):
    problem, branches = puma
    if label not in branches:
        pytest.skip(f"{label} does not fit the joint limits")
    branch = branches[label]
    res = solve(dataclasses.replace(problem, start=tuple(branch[0])), make_config("default"), seed=0)
    assert res.success
    q = res.joint_path
    np.testing.assert_allclose(q[0], branch[0], rtol=0, atol=1e-12)
    # the other branches are radians away; a solution within 1 mm of the path is this close
    assert np.abs(q - branch).max() < 0.01
    others = [b for k, b in branches.items() if k != label]
    assert all(np.abs(q - b).max() > 0.5 for b in others)


@pytest.mark.parametrize("niches", [1, 4])
@pytest.mark.parametrize("where", ["outside the limits", "off the path"])
def test_an_impossible_start_is_a_failure_not_a_crash(puma, niches, where):
    problem, branches = puma
    start = branches["right-arm/elbow-up"][0].copy()
    start[0] = 3.0 if where == "outside the limits" else start[0] + 0.3  # joint 1's limit: 2.79 rad
    prob = dataclasses.replace(problem, start=tuple(start))
    if where == "off the path":
        assert np.abs(end_effector(prob.robot, start) - prob.desired[0]).sum() > 10 * prob.tolerance
    res = solve(prob, make_config("default", population=40, niches=niches, max_generations=15), seed=0)
    assert not res.success
    assert np.array_equal(res.joint_path[0], start)
