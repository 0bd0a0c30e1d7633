"""The axis-task spin oracle: its configurations against FK, its programmes against brute force, and a
case where, by construction, the spin moves nothing and so cannot help."""

import itertools

import numpy as np
import pytest

from cgaplan.analysis.axis_spin import (axis_configurations, axis_optimum, axis_task_case, fixed_spin_paths,
                                        spin_frames, spin_grid)
from cgaplan.analysis.selfmotion import configuration_clearance
from cgaplan.model.kinematics import chain_points, tool_frame
from cgaplan.model.robot import puma560_full
from cgaplan.model.task import angle_between_axes
from cgaplan.objective.objective import Objective

pytest.importorskip("roboticstoolbox")  # the closed-form IK (ikine_a)

BENT_TORCH = dict(tool=(0.0, 0.08, 0.16), tool_rpy_rad=(0.4, 0.0, 0.0))
Q_REF = [0.2, 0.6, -2.2, 0.3, 0.8, -0.4]


def bent_case(n_knots, obstacles=(("sphere", 0.5, 0, 0.17, 0.05),), **tool):
    robot = puma560_full(link_radius=0.03, **(tool or BENT_TORCH))
    return axis_task_case("bent", robot, Q_REF, [0.0, 0.25, -0.1], n_knots, list(obstacles))


def test_spin_frames_follow_a_turning_axis_without_spinning():
    # the axis turns in the x-z plane: transport keeps the frame's y column (normal to that plane) fixed
    t = np.linspace(0.0, 1.2, 7)
    axes = np.column_stack([np.sin(t), np.zeros_like(t), np.cos(t)])
    b = spin_frames(axes)
    np.testing.assert_allclose(b[:, :, 2], axes, atol=1e-12)
    np.testing.assert_allclose(np.swapaxes(b, 1, 2) @ b, np.broadcast_to(np.eye(3), b.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(b), 1.0)
    # B_0's x column is normal_basis(z)[0] = y, the turning axis: every transported frame keeps it
    np.testing.assert_allclose(b[:, :, 0], np.broadcast_to([0.0, 1.0, 0.0], (7, 3)), atol=1e-12)


def test_every_node_reaches_the_point_the_axis_and_its_own_spin():
    prob = bent_case(4)
    conf = axis_configurations(prob, 12)
    ok = ~np.isnan(conf.q_rad).any(axis=-1)
    assert ok.sum(axis=1).min() >= 6  # several nodes inside the limits at every knot
    lim = prob.limits
    frames = spin_frames(prob.orientation.axes)
    for k in range(prob.n_knots):
        q = conf.q_rad[k, ok[k]]
        assert np.all((q >= lim[:, 0] - 1e-12) & (q <= lim[:, 1] + 1e-12))
        f = tool_frame(prob.robot, q)  # independent of the closed form: FK
        np.testing.assert_allclose(f[:, :3, 3], np.broadcast_to(prob.desired[k], (len(q), 3)), atol=1e-9)
        assert angle_between_axes(f[:, :3, 2], prob.orientation.axes[k]).max() < 1e-9
        # the tool's x axis, read in the reference frame, turns by the node's grid spin
        x = f[:, :3, 0] @ frames[k]
        spin = np.arctan2(x[:, 1], x[:, 0])
        _, _, j = np.unravel_index(np.flatnonzero(ok[k]), conf.shape)
        gap = np.angle(np.exp(1j * (spin - conf.spins_rad[j])))
        assert np.abs(gap).max() < 1e-9
    # joint 6 spans 532 degrees: where both fit, a node and its turn-higher twin are the same pose
    r, _, _ = np.unravel_index(np.arange(conf.q_rad.shape[1]), conf.shape)
    assert conf.shape[0] == 2 and (ok[:, r == 1]).sum() > 0


def test_programmes_against_brute_force_on_a_tiny_case():
    prob = bent_case(3, obstacles=(("sphere", 0.5, 0, 0.15, 0.05), ("box", 0.0, 180, 0.2, 0.08)))
    n_spin = 6
    opt = axis_optimum(prob, n_spin, refine=2)
    conf = axis_configurations(prob, n_spin)
    c = configuration_clearance(prob, conf.q_rad)
    q, step = conf.q_rad, prob.max_joint_step
    near = [np.abs(q[k + 1][:, None] - q[k][None]).max(axis=-1) <= step for k in range(2)]  # NaN: not near
    # value[j, i, l] = min(c0[i], c1[j], c2[l]) for the path i -> j -> l
    value = np.minimum(np.minimum(c[0][None, :, None], c[1][:, None, None]), c[2][None, None, :])
    feasible = near[0][:, :, None] & near[1].T[:, None, :]
    brute = np.where(feasible, value, -np.inf).max()
    assert opt.dmin_all_m == brute
    # the optimum's path: the value, checked by the objective itself, within the step limit
    crit = Objective(prob, backend="numpy").criteria(opt.joint_path_rad.T)
    assert crit.dmin_all_m == pytest.approx(opt.dmin_all_m, abs=1e-12)
    assert crit.max_deviation_m < 1e-9 and crit.max_orientation_error_deg < 1e-6
    assert np.abs(np.diff(opt.joint_path_rad, axis=0)).max() <= step
    # fixed spin by brute force: every branch and grid spin, every choice of representative at every knot
    _, fixed = fixed_spin_paths(prob, conf.raw_rad)
    n_r, n_b, n_s = conf.shape
    best = -np.inf
    for b, j in itertools.product(range(n_b), range(n_s)):
        for reps in itertools.product(range(n_r), repeat=prob.n_knots):
            nodes = [np.ravel_multi_index((r, b, j), conf.shape) for r in reps]
            path = q[np.arange(prob.n_knots), nodes]
            if np.isnan(path).any() or np.abs(np.diff(path, axis=0)).max() > step:
                continue
            best = max(best, c[np.arange(prob.n_knots), nodes].min())
    assert fixed.max() == pytest.approx(best, abs=1e-12)
    assert opt.fixed_dmin_all_m >= fixed.max()  # the refinement holds the grid spins
    assert opt.dmin_all_m >= fixed.max()  # a fixed-spin path is a path of the programme


def test_a_spin_that_moves_no_link_cannot_help():
    """Tool point on joint 6's axis: the wrist centre and the axis fix joints 1-5 of each branch, the spin
    only turns joint 6, which moves no link.  Every node's clearance is the same at every spin, and the
    free-spin optimum is the fixed-spin one."""
    prob = bent_case(6, tool=(0.0, 0.0, 0.15))
    conf = axis_configurations(prob, 12)
    c = configuration_clearance(prob, conf.q_rad).reshape((prob.n_knots,) + conf.shape)
    pts = chain_points(prob.robot, np.nan_to_num(conf.q_rad)).reshape((prob.n_knots,) + conf.shape + (-1, 3))
    for k, r, b in itertools.product(range(prob.n_knots), range(conf.shape[0]), range(conf.shape[1])):
        here = np.isfinite(c[k, r, b])
        if here.sum() > 1:
            assert np.ptp(c[k, r, b][here]) < 1e-9
            assert np.ptp(pts[k, r, b][here], axis=0).max() < 1e-9
    opt = axis_optimum(prob, 12, refine=2)
    assert opt.fixed_dmin_all_m == pytest.approx(opt.dmin_all_m, abs=1e-9)


def test_a_finer_grid_is_never_worse():
    prob = bent_case(5)
    coarse, fine = axis_optimum(prob, 12, refine=2), axis_optimum(prob, 24, refine=2)
    assert fine.dmin_all_m >= coarse.dmin_all_m - 1e-12  # the 24-value grid holds the 12 values
    assert spin_grid(24)[::2] == pytest.approx(spin_grid(12), abs=1e-15)
