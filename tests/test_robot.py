"""Robots as data and forward kinematics against closed forms."""

import numpy as np
import pytest

from cgaplan.model.kinematics import (chain_points, end_effector, jacobian_position, population_points,
                                      rot_z, tool_frame)
from cgaplan.model.robot import (ChainPoint, DHRow, Link, Robot, SerialChain, matrix4, planar_2r,
                                 pose_matrix, puma560, revolute_about, rotation_z_to)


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


# --- the general chain ----------------------------------------------------------------------
def test_dh_rows_become_the_general_chain():
    # planar 2R: C_0 = I, C_1 = C_2 = Tx(0.5); points the three frame origins, two links
    r = planar_2r(link_radius=0.02)
    consts = r.chain.constants_array()
    tx = np.eye(4)
    tx[0, 3] = 0.5
    np.testing.assert_array_equal(consts, [np.eye(4), tx, tx])
    assert [(p.joint, p.vector_m) for p in r.chain.points] == [
        (0, (0.0, 0.0, 0.0)), (1, (0.5, 0.0, 0.0)), (2, (0.5, 0.0, 0.0))]
    assert [(lk.start, lk.end, lk.radius_m) for lk in r.chain.links] == [(0, 1, 0.02), (1, 2, 0.02)]
    assert r.joint_names == ("q1", "q2") and r.is_dh and r.dh_rows() == r.rows


def test_base_and_fixed_rows_fold_into_the_constants():
    # a base 1 m up and a fixed row Rz(90 deg) Tx(0.3) before the first joint: both in C_0,
    # which puts x along world y and the first joint at (0, 0.3, 1); link 2 goes 0.2 m on along y
    r = Robot("t", (DHRow(a=0.3, fixed=np.pi / 2), DHRow(a=0.2)), base=(0.0, 0.0, 1.0))
    c0 = r.chain.constants_array()[0]
    np.testing.assert_allclose(c0[:3, 3], [0.0, 0.3, 1.0], atol=1e-15)
    np.testing.assert_allclose(c0[:3, 0], [0.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(end_effector(r, np.array([0.0])), [0.0, 0.5, 1.0], atol=1e-15)


def test_tool_frame_orientation():
    # 2R at q = (90 deg, 0) with the tool turned 90 deg about z: tool x axis points along -x
    r = Robot("t", planar_2r().rows, tool=(0.1, 0.0, 0.0), tool_rpy_rad=(0.0, 0.0, np.pi / 2))
    t = tool_frame(r, np.array([np.pi / 2, 0.0]))
    np.testing.assert_allclose(t[:3, 3], [0.0, 1.1, 0.0], atol=1e-15)
    np.testing.assert_allclose(t[:3, 0], [-1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(end_effector(r, np.array([np.pi / 2, 0.0])), t[:3, 3], atol=1e-15)


def test_rotation_z_to_takes_z_to_the_axis(rng):
    axes = np.vstack([rng.normal(size=(50, 3)), np.eye(3), -np.eye(3), [[1e-9, 0.0, -1.0]]])
    for u in axes:
        r = rotation_z_to(u)
        np.testing.assert_allclose(r @ [0.0, 0.0, 1.0], u / np.linalg.norm(u), atol=1e-15)
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-15)
        assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-15)
    with pytest.raises(ValueError, match="axis"):
        rotation_z_to([0.0, 0.0, 0.0])


def test_revolute_about_is_rodrigues(rng):
    # before Rot(u, q) after, Rot by Rodrigues' formula, against the folded form
    for _ in range(20):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        q = rng.uniform(-np.pi, np.pi)
        k = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
        rot = np.eye(4)
        rot[:3, :3] = np.eye(3) + np.sin(q) * k + (1 - np.cos(q)) * k @ k
        before = pose_matrix(rng.normal(size=3), rng.uniform(-np.pi, np.pi, 3))
        after = pose_matrix(rng.normal(size=3), rng.uniform(-np.pi, np.pi, 3))
        pre, post = revolute_about(u, before, after)
        np.testing.assert_allclose(pre @ rot_z(q) @ post, before @ rot @ after, atol=1e-14)


def test_pose_matrix_worked_example():
    # rpy = (90, 0, 90) deg is Rz(90) Rx(90): x -> (0, 1, 0), y -> (0, 0, 1), z -> (1, 0, 0)
    t = pose_matrix([1.0, 2.0, 3.0], [np.pi / 2, 0.0, np.pi / 2])
    np.testing.assert_allclose(t[:3, :3], [[0, 0, 1], [1, 0, 0], [0, 1, 0]], atol=1e-15)
    np.testing.assert_array_equal(t[:3, 3], [1.0, 2.0, 3.0])


def hand_chain(link_radius: float = 0.0) -> Robot:
    """Joint 1 about world y at height 1 m; a 0.5 m link along x; joint 2 about its z; tool 0.2 m on."""
    pre, post = revolute_about([0.0, 1.0, 0.0], pose_matrix([0, 0, 1.0], [0, 0, 0]), np.eye(4))
    c1 = post @ pose_matrix([0.5, 0.0, 0.0], [0, 0, 0])
    chain = SerialChain(constants=(matrix4(pre), matrix4(c1), matrix4(np.eye(4))),
                        limits_rad=((-1.0, 1.0), (-2.0, 2.0)),
                        points=(ChainPoint(0, (0.0, 0.0, 1.0)), ChainPoint(1, tuple(post[:3, :3] @ [0.5, 0, 0])),
                                ChainPoint(2, (0.2, 0.0, 0.0))),
                        links=(Link(0, 1, link_radius), Link(1, 2, link_radius)),
                        joint_names=("pitch", "yaw"))
    return Robot("hand", given_chain=chain)


def test_general_chain_fk_by_hand():
    r = hand_chain()
    # q1 = 90 deg about +y turns x into -z: the elbow drops from (0.5, 0, 1) to (0, 0, 0.5) and
    # the tool point, 0.2 m further along the link, to (0, 0, 0.3)
    q = np.array([np.pi / 2, 0.0])
    pts = chain_points(r, q)
    np.testing.assert_allclose(pts, [[0, 0, 1.0], [0, 0, 0.5], [0, 0, 0.3]], atol=1e-15)
    # q1 = 0, q2 = 90 deg: joint 2's z is world z, so the tool point swings from x to y
    pts = chain_points(r, np.array([0.0, np.pi / 2]))
    np.testing.assert_allclose(pts[-1], [0.5, 0.2, 1.0], atol=1e-15)
    assert r.reach_m == pytest.approx(0.5)  # |C_1| + |C_2| + tool: 0.5 + 0 + 0
    assert r.link_radius == (0.0, 0.0) and not r.is_dh


def test_chain_records_are_checked():
    good = hand_chain().chain
    with pytest.raises(ValueError, match="not a rotation"):
        SerialChain(constants=(tuple(tuple(2.0 * x for x in row[:3]) + row[3:] for row in good.constants[0]),
                               *good.constants[1:]), limits_rad=good.limits_rad, points=good.points)
    with pytest.raises(ValueError, match="limits_rad: 1 values for 2 joints"):
        SerialChain(constants=good.constants, limits_rad=((-1.0, 1.0),), points=good.points)
    with pytest.raises(ValueError, match=r"links\[0\]"):
        SerialChain(constants=good.constants, limits_rad=good.limits_rad, points=good.points,
                    links=(Link(0, 3),))
    with pytest.raises(ValueError, match="chain order"):
        SerialChain(constants=good.constants, limits_rad=good.limits_rad, points=good.points[::-1])
    with pytest.raises(ValueError, match="not both"):
        Robot("x", planar_2r().rows, given_chain=good)
    with pytest.raises(ValueError, match="radii from chain.links"):
        Robot("x", link_radius=(0.1, 0.1), given_chain=good)
    with pytest.raises(ValueError, match="not built from D-H rows"):
        hand_chain().dh_rows()


def test_dh_reach_is_the_row_lengths():
    # PUMA rows: hypot(0.4318, 0.14909) + hypot(0.02032, 0.43307), no tool
    assert puma560().reach_m == pytest.approx(np.hypot(0.4318, 0.14909) + np.hypot(0.02032, 0.43307), abs=1e-15)
