"""Robots as data and forward kinematics against closed forms."""

import numpy as np
import pytest

from cgaplan.model.kinematics import chain_points, end_effector, jacobian_position, population_points
from cgaplan.model.robot import DHRow, Robot, planar_2r, puma560


def test_2r_matches_eq29(rng):
    r = planar_2r()
    q = rng.uniform(-np.pi, np.pi, size=(50, 2))
    tip = end_effector(r, q)
    x = 0.5 * np.cos(q[:, 0]) + 0.5 * np.cos(q[:, 0] + q[:, 1])
    y = 0.5 * np.sin(q[:, 0]) + 0.5 * np.sin(q[:, 0] + q[:, 1])
    np.testing.assert_allclose(tip, np.column_stack([x, y, np.zeros(50)]), atol=1e-15)


def test_puma_links_and_wrist_centre():
    r = puma560()
    # frames 1 and 2 sit at the base origin (a = d = 0): links base->elbow->wrist
    assert r.link_frames == (0, 3, 4) and r.n_links == 2 and r.n_joints == 3
    pts = chain_points(r, np.zeros(3))
    np.testing.assert_allclose(pts[1], [0.4318, 0.14909, 0.0], atol=1e-15)
    # row 4: alpha3 = -90 deg, a3 = 0.02032, d4 = 0.43307 -> wrist at elbow + (a3, d4 along -y... )
    np.testing.assert_allclose(pts[2], [0.4318 + 0.02032, 0.14909, -0.43307], atol=1e-15)


def test_population_shape_and_no_loop_semantics(rng):
    r = puma560()
    pop = rng.uniform(-1, 1, size=(7, 3, 11))
    pts = population_points(r, pop)
    assert pts.shape == (7, 11, 3, 3)
    np.testing.assert_allclose(pts[3, 5], chain_points(r, pop[3, :, 5]))


def test_tool_offset_and_fixed_rows():
    r = Robot("t", (DHRow(a=1.0), DHRow(a=0.0, d=0.0, fixed=np.pi / 2)), tool=(0.2, 0.0, 0.0))
    assert r.n_joints == 1 and r.n_points == 3  # base, frame 1, tool point
    np.testing.assert_allclose(end_effector(r, np.array([0.0])), [1.0, 0.2, 0.0], atol=1e-15)


def test_link_radius_count_is_checked():
    with pytest.raises(ValueError, match="link_radius"):
        Robot("t", (DHRow(a=1.0), DHRow(a=1.0)), link_radius=(0.1, 0.2, 0.3))


def test_jacobian_matches_2r_closed_form():
    q = np.array([0.3, 0.9])
    j = jacobian_position(planar_2r(), q)
    s1, c1 = np.sin(q[0]), np.cos(q[0])
    s12, c12 = np.sin(q.sum()), np.cos(q.sum())
    expected = np.array([[-0.5 * s1 - 0.5 * s12, -0.5 * s12], [0.5 * c1 + 0.5 * c12, 0.5 * c12]])
    np.testing.assert_allclose(j[:2], expected, atol=1e-8)
