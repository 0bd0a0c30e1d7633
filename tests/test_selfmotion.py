"""The planar-3R oracle: a hand-worked optimum, and the dynamic programme against brute force."""

import itertools
import math

import numpy as np
import pytest

from cgaplan.analysis.selfmotion import (configuration_clearance, into_limits, maxmin_path,
                                         planar_3r_configurations, planar_3r_optimum)
from cgaplan.model.kinematics import end_effector
from cgaplan.model.problem import Problem
from cgaplan.model.robot import DHRow, Robot, planar_3r


def hexagon_problem(n_knots=3):
    """Unit links, tool held at (2, 0), a sphere of radius 0.1 at (1, 0) on the axis of symmetry.

    Each link, all of it at least rho from the centre, subtends at most 2 atan(1 / (2 rho))
    there, and the three must turn the half turn from the base (0, 0) to the tool (2, 0)
    around the centre: 6 atan(1 / (2 rho)) >= pi, so rho <= sqrt(3) / 2, attained by the
    half hexagon q = (60, -60, -60) degrees.  D_minAll = sqrt(3)/2 - 0.1 - 0.05.
    """
    desired = np.tile([2.0, 0.0, 0.0], (n_knots, 1))
    return Problem(name="hexagon", robot=planar_3r(1.0, 1.0, 1.0, link_radius=0.05), desired=desired, task=(0, 1),
                   obstacle_centres=[[1.0, 0.0, 0.0]], obstacle_radii=[0.1])


def test_hexagon_optimum_by_hand():
    opt = planar_3r_optimum(hexagon_problem())
    assert opt.dmin_all_m == pytest.approx(math.sqrt(3) / 2 - 0.15, abs=1e-9)
    q = np.abs(np.rad2deg(opt.joint_path_rad))
    np.testing.assert_allclose(q, 60.0, atol=1e-6)  # the half hexagon, up or down


def test_grid_configurations_track_the_path_and_keep_the_limits():
    lim = (-2.0, 2.0)
    robot = Robot(name="planar-3r", rows=tuple(DHRow(a=a, limits=lim) for a in (0.4, 0.35, 0.25)))
    t = np.linspace(0, 1, 5)
    desired = np.column_stack([0.5 + 0.1 * t, 0.2 * t, 0 * t])
    prob = Problem(name="arc", robot=robot, desired=desired, task=(0, 1), obstacle_centres=np.zeros((0, 3)),
                   obstacle_radii=[])
    q = planar_3r_configurations(prob, n_phi=90)
    ok = ~np.isnan(q).any(axis=-1)
    assert ok.sum() > 100 and (~ok).sum() > 0  # the limits cut some
    tool = end_effector(robot, np.nan_to_num(q))[..., :2]
    err = np.abs(tool - desired[:, None, :2]).max(axis=-1)
    assert err[ok].max() < 1e-12
    assert np.all(np.abs(q[ok]) <= 2.0 + 1e-12)
    assert np.all(configuration_clearance(prob, q)[ok] == np.inf)  # no obstacle


def test_into_limits():
    out = into_limits(np.array([7.0, -7.0, 3.0]), np.full(3, -np.pi), np.full(3, np.pi))
    np.testing.assert_allclose(out, [7.0 - 2 * np.pi, -7.0 + 2 * np.pi, 3.0])


def test_finer_grid_is_never_worse():
    """Every path on the 180-value grid is a path on the 360-value grid (it holds those values)."""
    robot = planar_3r(link_radius=0.02)
    a = np.linspace(0.2, 1.2, 12)
    desired = np.column_stack([0.6 * np.cos(a), 0.6 * np.sin(a), 0 * a])
    prob = Problem(name="arc", robot=robot, desired=desired, task=(0, 1),
                   obstacle_centres=[[0.35, 0.1, 0.0], [0.1, 0.45, 0.0]], obstacle_radii=[0.05, 0.05])
    coarse, fine = planar_3r_optimum(prob, 180), planar_3r_optimum(prob, 360)
    assert fine.dmin_all_m >= coarse.dmin_all_m
    assert fine.dmin_all_m - coarse.dmin_all_m <= coarse.resolution_m
    # the returned path keeps the step limit and attains the value
    q = fine.joint_path_rad
    assert np.abs(np.diff(q, axis=0)).max() <= prob.max_joint_step
    c = configuration_clearance(prob, q[:, None, :])[:, 0]
    assert c.min() == pytest.approx(fine.dmin_all_m, abs=1e-12)


def test_dp_against_brute_force():
    rng = np.random.default_rng(7)
    for _ in range(20):
        n_k, g, m = 4, 4, 2
        q = rng.uniform(-1, 1, (n_k, g, m))
        c = rng.uniform(0, 1, (n_k, g))
        c[rng.uniform(size=c.shape) < 0.15] = -np.inf
        step = 0.9
        best = -np.inf
        for nodes in itertools.product(range(g), repeat=n_k):
            path = q[np.arange(n_k), nodes]
            if np.abs(np.diff(path, axis=0)).max() <= step:
                best = max(best, c[np.arange(n_k), nodes].min())
        value, nodes = maxmin_path(q, c, step)
        assert value == best
        if np.isfinite(best):
            assert c[np.arange(n_k), nodes].min() == best
            assert np.abs(np.diff(q[np.arange(n_k), nodes], axis=0)).max() <= step
