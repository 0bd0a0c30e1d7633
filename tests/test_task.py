"""Rotation maths of model/task.py: worked examples, scipy's Rotation as an independent oracle,
and the precision near 0 and near pi that the objective's angle errors rely on."""

import doctest

import numpy as np
import pytest

from cgaplan.model import task
from cgaplan.model.paths import resample
from cgaplan.model.robot import rpy_matrix
from cgaplan.model.task import (angle_between_axes, arc_length_parameter, interpolate_axes,
                                interpolate_rotations, normal_basis, quaternion_to_matrix, rotation_angle,
                                rotation_from_vector, rotation_vector, rpy_to_matrix, slerp, slerp_axes)

Rotation = pytest.importorskip("scipy.spatial.transform").Rotation


def rot_z(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def random_unit(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_worked_examples():
    assert doctest.testmod(task).failed == 0


def test_rpy_is_urdf_fixed_axes(rng):
    # 90 deg about z takes x to y; roll then yaw of 90 deg each takes y to z
    np.testing.assert_allclose(rpy_to_matrix([0.0, 0.0, np.pi / 2]) @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0],
                               atol=1e-16)
    rpy = rng.uniform(-np.pi, np.pi, (50, 3))
    np.testing.assert_allclose(rpy_to_matrix(rpy), Rotation.from_euler("xyz", rpy).as_matrix(), atol=1e-15)
    np.testing.assert_allclose(rpy_to_matrix(rpy[7]), rpy_matrix(rpy[7]), atol=1e-16)


def test_quaternion_xyzw(rng):
    h = np.sqrt(0.5)
    np.testing.assert_allclose(quaternion_to_matrix([0.0, 0.0, h, h]), rot_z(np.pi / 2), atol=4e-16)
    q = rng.normal(size=(50, 4))  # any length: normalised first
    np.testing.assert_allclose(quaternion_to_matrix(q), Rotation.from_quat(q).as_matrix(), atol=1e-15)
    np.testing.assert_allclose(quaternion_to_matrix(-q), quaternion_to_matrix(q), atol=1e-15)
    with pytest.raises(ValueError, match="quaternion"):
        quaternion_to_matrix([0.0, 0.0, 0.0, 0.0])


def test_rotation_angle_worked_and_against_scipy(rng):
    assert rotation_angle(np.eye(3), rot_z(np.pi / 2)) == pytest.approx(np.pi / 2, abs=1e-15)
    assert rotation_angle(rot_z(0.3), rot_z(-0.2)) == pytest.approx(0.5, abs=1e-15)
    a = Rotation.random(40, random_state=1)
    b = Rotation.random(40, random_state=2)
    expected = (a.inv() * b).magnitude()
    np.testing.assert_allclose(rotation_angle(a.as_matrix(), b.as_matrix()), expected, atol=1e-13)
    np.testing.assert_allclose(rotation_angle(b.as_matrix(), a.as_matrix()), expected, atol=1e-13)


@pytest.mark.parametrize("angle", [1e-12, 1e-9, 1e-6, np.pi - 1e-6, np.pi - 1e-9, np.pi - 1e-12, np.pi])
def test_rotation_angle_keeps_its_digits_near_0_and_pi(rng, angle):
    # acos of the trace is off by up to 1.5e-8 at both ends (sqrt of the rounding of the trace);
    # with the sine part the error is that of the matrix entries themselves
    u = random_unit(rng, 5)
    r_a = Rotation.random(5, random_state=3).as_matrix()
    r_b = r_a @ rotation_from_vector(angle * u)
    np.testing.assert_allclose(rotation_angle(r_a, r_b), angle, rtol=0, atol=1e-15)


def test_angle_between_axes(rng):
    assert angle_between_axes([1.0, 0.0, 0.0], [0.0, 3.0, 0.0]) == pytest.approx(np.pi / 2, abs=1e-16)
    assert angle_between_axes([0.0, 0.0, 1.0], [0.0, 1.0, 1.0]) == pytest.approx(np.pi / 4, abs=1e-16)
    assert angle_between_axes([0.0, 0.0, 1.0], [1e-12, 0.0, 1.0]) == pytest.approx(1e-12, rel=1e-9)
    assert np.pi - angle_between_axes([0.0, 0.0, -1.0], [1e-9, 0.0, 1.0]) == pytest.approx(1e-9, rel=1e-6)
    a, b = random_unit(rng, 30), random_unit(rng, 30)
    np.testing.assert_allclose(angle_between_axes(a, b), np.arccos(np.sum(a * b, axis=1)), atol=1e-7)


def test_rotation_vector_against_scipy_and_back(rng):
    # scipy's as_rotvec is the independent log map; exp(log R) == R across the range, pi included
    u = random_unit(rng, 60)
    t = np.concatenate([[0.0, 1e-12, 1e-7, 1e-4, 0.5, np.pi / 2, 2.0, 3.0, np.pi - 1e-7, np.pi - 1e-12],
                        rng.uniform(0.0, np.pi, 50)])
    r = Rotation.from_rotvec(t[:, None] * u).as_matrix()
    v = rotation_vector(r)
    below_pi = t < np.pi - 1e-6  # at pi the vector's sign is free
    np.testing.assert_allclose(v[below_pi], (t[:, None] * u)[below_pi], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), t, atol=1e-12)
    np.testing.assert_allclose(rotation_from_vector(v), r, atol=1e-13)
    np.testing.assert_allclose(rotation_from_vector(t[:, None] * u), r, atol=1e-15)


def test_half_turns_come_back_as_half_turns():
    for axis in np.eye(3):
        r = 2.0 * np.outer(axis, axis) - np.eye(3)  # pi about a coordinate axis
        v = rotation_vector(r)
        np.testing.assert_allclose(np.abs(v), np.pi * axis, atol=1e-15)
        np.testing.assert_allclose(rotation_from_vector(v), r, atol=1e-15)


def test_slerp_midpoints_and_constant_speed(rng):
    np.testing.assert_allclose(slerp(np.eye(3), rot_z(np.pi / 2), 0.5), rot_z(np.pi / 4), atol=1e-15)
    np.testing.assert_allclose(slerp(rot_z(0.2), rot_z(3.0), 0.25), rot_z(0.9), atol=1e-15)
    # 179 deg apart: still the short way, at a quarter of the angle after a quarter
    r_0 = Rotation.random(random_state=4).as_matrix()
    r_1 = r_0 @ rotation_from_vector(np.radians(179.0) * random_unit(rng, 1)[0])
    f = np.array([0.0, 0.25, 0.5, 1.0])
    out = slerp(r_0, r_1, f)
    np.testing.assert_allclose(rotation_angle(r_0, out), f * np.radians(179.0), atol=1e-13)
    np.testing.assert_allclose(rotation_angle(out, r_1), (1 - f) * np.radians(179.0), atol=1e-13)
    np.testing.assert_allclose(out[0], r_0, atol=1e-15)
    np.testing.assert_allclose(out[-1], r_1, atol=1e-14)
    # against scipy's Slerp between two random rotations
    from scipy.spatial.transform import Slerp
    key = Rotation.random(2, random_state=5)
    np.testing.assert_allclose(slerp(key[0].as_matrix(), key[1].as_matrix(), f),
                               Slerp([0.0, 1.0], key)(f).as_matrix(), atol=1e-13)


def test_slerp_axes(rng):
    np.testing.assert_allclose(slerp_axes([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.5), [np.sqrt(0.5)] * 2 + [0.0],
                               atol=1e-16)
    a, b = random_unit(rng, 20), random_unit(rng, 20)
    f = rng.uniform(0, 1, 20)
    out = slerp_axes(a, b, f)
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-15)
    total = angle_between_axes(a, b)
    np.testing.assert_allclose(angle_between_axes(a, out), f * total, atol=1e-12)
    np.testing.assert_allclose(angle_between_axes(out, b), (1 - f) * total, atol=1e-12)
    np.testing.assert_allclose(slerp_axes(a, a, f), a, atol=1e-16)  # no turn: stays put


def test_arc_length_parameter_is_the_one_resample_uses(rng):
    pts = np.cumsum(rng.normal(size=(9, 3)), axis=0)
    s, target = arc_length_parameter(pts, 40)
    np.testing.assert_array_equal(np.column_stack([np.interp(target, s, pts[:, k]) for k in range(3)]),
                                  resample(pts, 40))


def test_orientations_follow_the_resampled_points():
    # an L of lengths 1 and 3, turning 90 deg about z along the first leg and 90 deg about x along the second
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 3.0, 0.0]])
    rot = np.stack([np.eye(3), rot_z(np.pi / 2), rot_z(np.pi / 2) @ Rotation.from_euler("x", 90, degrees=True).as_matrix()])
    s, target = arc_length_parameter(pts, 9)  # every half metre
    out = interpolate_rotations(s, rot, target)
    np.testing.assert_allclose(out[0], rot[0], atol=1e-16)
    np.testing.assert_allclose(out[2], rot[1], atol=1e-15)  # the corner is knot 2
    np.testing.assert_allclose(out[-1], rot[2], atol=1e-15)
    np.testing.assert_allclose(out[1], rot_z(np.pi / 4), atol=1e-15)
    np.testing.assert_allclose(rotation_angle(rot[1], out[2:]), np.arange(7) * np.pi / 12, atol=1e-14)


def test_a_point_given_twice_turns_in_place():
    # arc length cannot tell the two rotations at one point apart: from there on the later holds
    s = np.array([0.0, 1.0, 1.0, 2.0])
    rot = np.stack([np.eye(3), rot_z(0.4), rot_z(1.0), rot_z(1.6)])
    out = interpolate_rotations(s, rot, np.array([0.5, 1.0, 1.5, 2.0]))
    np.testing.assert_allclose(rotation_angle(np.eye(3), out), [0.2, 1.0, 1.3, 1.6], atol=1e-15)
    one = interpolate_rotations(np.zeros(1), rot[:1], np.zeros(3))
    np.testing.assert_array_equal(one, np.stack([np.eye(3)] * 3))


def test_axes_follow_the_resampled_points():
    s = np.array([0.0, 2.0])
    out = interpolate_axes(s, [[0.0, 0.0, -2.0], [1.0, 0.0, 0.0]], np.array([0.0, 1.0, 2.0]))
    np.testing.assert_allclose(out, [[0.0, 0.0, -1.0], [np.sqrt(0.5), 0.0, -np.sqrt(0.5)], [1.0, 0.0, 0.0]],
                               atol=1e-16)


def test_normal_basis(rng):
    a = np.concatenate([np.eye(3), -np.eye(3), random_unit(rng, 20)])
    b = normal_basis(a)
    frame = np.stack([b[:, 0], b[:, 1], a], axis=-1)  # columns b1, b2, a
    np.testing.assert_allclose(np.swapaxes(frame, 1, 2) @ frame, np.broadcast_to(np.eye(3), frame.shape),
                               atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(frame), 1.0, atol=1e-15)
