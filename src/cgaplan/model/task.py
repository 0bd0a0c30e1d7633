"""Tool orientations: rotations from roll-pitch-yaw or quaternions, angles between
rotations and between axes, slerp, and orientations carried along a resampled path.

Every function takes stacks: rotations ``(..., 3, 3)``, vectors ``(..., 3)``.
Angles are radians.  A rotation ``R`` of the tool is the rotation part of its
frame in the world (:func:`cgaplan.model.kinematics.tool_frame`); its columns are
the tool's x, y, z axes.
"""

from __future__ import annotations

import numpy as np

# below this angle the series of sin(t)/t and t/sin(t) are exact to double precision
_SMALL_ANGLE_RAD = 1e-4


def rpy_to_matrix(rpy_rad) -> np.ndarray:
    """``R = Rz(yaw) Ry(pitch) Rx(roll)`` of URDF roll-pitch-yaw angles ``(..., 3)``: ``(..., 3, 3)``.

    The angles turn about the fixed world axes x, then y, then z.

    >>> (rpy_to_matrix([0.0, 0.0, np.pi / 2]).round(12) + 0.0).tolist()   # 90 deg about z
    [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    >>> ((rpy_to_matrix([np.pi / 2, 0.0, np.pi / 2]) @ [0.0, 1.0, 0.0]).round(12) + 0.0).tolist()   # y -> z
    [0.0, 0.0, 1.0]
    """
    a = np.asarray(rpy_rad, dtype=float)
    cr, sr = np.cos(a[..., 0]), np.sin(a[..., 0])
    cp, sp = np.cos(a[..., 1]), np.sin(a[..., 1])
    cy, sy = np.cos(a[..., 2]), np.sin(a[..., 2])
    rows = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def quaternion_to_matrix(quaternion_xyzw) -> np.ndarray:
    """The rotation of quaternions ``(x, y, z, w)`` ``(..., 4)``, normalised first: ``(..., 3, 3)``.

    ``q = (sin(t/2) u, cos(t/2))`` turns by ``t`` about the unit axis ``u``; ``q`` and
    ``-q`` are the same rotation.

    >>> h = np.sqrt(0.5)   # 90 deg about z, given at twice the unit length
    >>> (quaternion_to_matrix([0.0, 0.0, 2 * h, 2 * h]).round(12) + 0.0).tolist()
    [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    """
    q = np.asarray(quaternion_xyzw, dtype=float)
    norm = np.linalg.norm(q, axis=-1)
    if q.shape[-1:] != (4,) or not np.all(np.isfinite(norm) & (norm > 0.0)):
        raise ValueError("quaternion_xyzw: each quaternion needs four finite values, not all zero")
    x, y, z, w = np.moveaxis(q / norm[..., None], -1, 0)
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def skew_part(r) -> np.ndarray:
    """``vee(R - R^T) / 2``, ``(..., 3)``: ``sin(t) u`` for a turn by ``t`` about the unit axis ``u``.

    >>> skew_part(rpy_to_matrix([0.0, 0.0, np.pi / 6])).round(12).tolist()   # sin 30 deg about z
    [0.0, 0.0, 0.5]
    """
    r = np.asarray(r, dtype=float)
    return 0.5 * np.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0],
                           r[..., 1, 0] - r[..., 0, 1]], axis=-1)


def rotation_angle(r_a, r_b) -> np.ndarray:
    """The geodesic angle between rotations ``R_a`` and ``R_b``: the turn of ``R_a^T R_b``, in [0, pi].

    ``atan2(|vee(M - M^T)| / 2, (trace M - 1) / 2)`` for ``M = R_a^T R_b``: the sine and
    cosine parts together keep full precision near 0 and near pi, where ``acos`` of
    the trace alone loses half the digits.

    >>> round(float(rotation_angle(np.eye(3), rpy_to_matrix([0.0, 0.0, np.pi / 2]))), 12)
    1.570796326795
    >>> float(rotation_angle(np.eye(3), rpy_to_matrix([1e-9, 0.0, 0.0])))
    1e-09
    """
    r_a = np.asarray(r_a, dtype=float)
    m = np.swapaxes(r_a, -1, -2) @ np.asarray(r_b, dtype=float)
    cos_part = 0.5 * (np.trace(m, axis1=-2, axis2=-1) - 1.0)
    sin_part = np.linalg.norm(skew_part(m), axis=-1)
    return np.arctan2(sin_part, cos_part)


def angle_between_axes(a, b) -> np.ndarray:
    """The angle between directions ``a`` and ``b`` ``(..., 3)``: ``atan2(|a x b|, a . b)``, in [0, pi].

    The directions need not be unit vectors.

    >>> round(float(angle_between_axes([0.0, 0.0, 1.0], [0.0, 1.0, 1.0])), 12)   # pi / 4
    0.785398163397
    >>> round(float(np.pi - angle_between_axes([0.0, 0.0, -2.0], [1e-10, 0.0, 1.0])) * 1e10, 5)   # near pi
    1.0
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


def rotation_vector(r) -> np.ndarray:
    """The rotation vector ``t u`` of rotations ``R`` ``(..., 3, 3)`` (the log map), ``t`` in [0, pi].

    Below a quarter turn ``u`` comes from the skew part (``sin(t) u``); above, where
    that part shrinks towards pi, from the symmetric part ``(R + R^T)/2 - cos(t) I =
    (1 - cos t) u u^T``, its sign taken from the skew part.  At exactly pi either sign
    is the same rotation.

    >>> rotation_vector(rpy_to_matrix([0.0, 0.0, np.pi / 2])).round(12).tolist()
    [0.0, 0.0, 1.570796326795]
    >>> (rotation_vector(np.diag([1.0, -1.0, -1.0])).round(12) + 0.0).tolist()   # half a turn about x
    [3.14159265359, 0.0, 0.0]
    """
    r = np.asarray(r, dtype=float)
    skew = skew_part(r)
    sin_t = np.linalg.norm(skew, axis=-1)
    cos_t = 0.5 * (np.trace(r, axis1=-2, axis2=-1) - 1.0)
    t = np.arctan2(sin_t, cos_t)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(t < _SMALL_ANGLE_RAD, 1.0 + t * t / 6.0, t / sin_t)  # t / sin(t)
        near = skew * ratio[..., None]
        sym = 0.5 * (r + np.swapaxes(r, -1, -2)) - cos_t[..., None, None] * np.eye(3)
        k = np.argmax(np.diagonal(sym, axis1=-2, axis2=-1), axis=-1)
        col = np.take_along_axis(sym, k[..., None, None], axis=-1)[..., 0]
        u = col / np.linalg.norm(col, axis=-1, keepdims=True)
        sign = np.where(np.sum(u * skew, axis=-1) < 0.0, -1.0, 1.0)
        far = u * (sign * t)[..., None]
    return np.where((cos_t >= 0.0)[..., None], near, far)


def rotation_from_vector(v) -> np.ndarray:
    """The rotation of rotation vectors ``v = t u`` ``(..., 3)`` (the exp map, Rodrigues): ``(..., 3, 3)``.

    ``R = I + (sin t / t) [v]x + (2 sin^2(t/2) / t^2) [v]x^2``; the half-angle form of
    ``1 - cos t`` keeps its digits for small ``t``.

    >>> (rotation_from_vector([0.0, 0.0, np.pi / 2]).round(12) + 0.0).tolist()
    [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    """
    v = np.asarray(v, dtype=float)
    t = np.linalg.norm(v, axis=-1)
    small = t < _SMALL_ANGLE_RAD
    safe = np.where(small, 1.0, t)
    a = np.where(small, 1.0 - t * t / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - t * t / 24.0, 2.0 * np.sin(0.5 * safe) ** 2 / safe**2)
    zero = np.zeros_like(t)
    vx = np.stack([np.stack([zero, -v[..., 2], v[..., 1]], axis=-1),
                   np.stack([v[..., 2], zero, -v[..., 0]], axis=-1),
                   np.stack([-v[..., 1], v[..., 0], zero], axis=-1)], axis=-2)
    return np.eye(3) + a[..., None, None] * vx + b[..., None, None] * (vx @ vx)


def slerp(r_0, r_1, fraction) -> np.ndarray:
    """Rotations a ``fraction`` (0..1) of the way from ``R_0`` to ``R_1`` along the shortest turn.

    ``R_0 exp(f log(R_0^T R_1))``: constant angular speed about one axis.  The turn
    from ``R_0`` to ``R_1`` must be below pi, where the shortest one is unique.

    >>> mid = slerp(np.eye(3), rpy_to_matrix([0.0, 0.0, np.pi / 2]), 0.5)
    >>> np.allclose(mid, rpy_to_matrix([0.0, 0.0, np.pi / 4]), atol=1e-15)
    True
    """
    r_0 = np.asarray(r_0, dtype=float)
    turn = rotation_vector(np.swapaxes(r_0, -1, -2) @ np.asarray(r_1, dtype=float))
    return r_0 @ rotation_from_vector(np.asarray(fraction, dtype=float)[..., None] * turn)


def slerp_axes(a_0, a_1, fraction) -> np.ndarray:
    """Unit directions a ``fraction`` (0..1) of the way from ``a_0`` to ``a_1`` along the great circle.

    ``a_0`` and ``a_1`` are unit vectors less than pi apart.  The direction turns at
    constant speed in the plane of the two: ``a_0 cos(f t) + w sin(f t)`` with ``t``
    their angle and ``w`` the unit vector of that plane normal to ``a_0``.

    >>> slerp_axes([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.5).round(12).tolist()
    [0.707106781187, 0.707106781187, 0.0]
    """
    a_0 = np.asarray(a_0, dtype=float)
    a_1 = np.asarray(a_1, dtype=float)
    t = angle_between_axes(a_0, a_1)
    ortho = a_1 - np.sum(a_0 * a_1, axis=-1, keepdims=True) * a_0
    norm = np.linalg.norm(ortho, axis=-1, keepdims=True)
    w = np.divide(ortho, norm, out=np.zeros_like(ortho), where=norm > 0.0)
    ft = (np.asarray(fraction, dtype=float) * t)[..., None]
    return a_0 * np.cos(ft) + w * np.sin(ft)


def arc_length_parameter(points, n_knots: int) -> tuple[np.ndarray, np.ndarray]:
    """``(s, target)``: the cumulative arc length at each point of a polyline, and ``n_knots``
    values spread uniformly from 0 to the whole length, end points kept.

    The parameter of :func:`cgaplan.model.paths.resample`: knot ``k`` of the
    resampled path is the polyline at arc length ``target[k]``.

    >>> s, target = arc_length_parameter(np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 1, 0]]), 5)
    >>> s.tolist(), target.tolist()
    ([0.0, 1.0, 2.0], [0.0, 0.5, 1.0, 1.5, 2.0])
    """
    points = np.asarray(points, dtype=float)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    return s, np.linspace(0.0, s[-1], n_knots)


def _segments(s, target) -> tuple[np.ndarray, np.ndarray]:
    """For each ``target``, the polyline segment ``j`` holding it and the fraction along it.

    A segment of zero length (a point given twice) is never interpolated: at its arc
    length the later point's value holds.
    """
    s = np.asarray(s, dtype=float)
    target = np.asarray(target, dtype=float)
    if len(s) < 2:
        return np.zeros(target.shape, dtype=np.int64), np.zeros(target.shape)
    j = np.clip(np.searchsorted(s, target, side="right") - 1, 0, len(s) - 2)
    length = s[j + 1] - s[j]
    fraction = np.divide(target - s[j], length, out=np.ones_like(target), where=length > 0.0)
    return j, np.clip(fraction, 0.0, 1.0)


def interpolate_rotations(s, rotations, target) -> np.ndarray:
    """Rotations ``(N, 3, 3)`` given at arc lengths ``s`` (N,), slerped to arc lengths ``target``.

    With ``s, target`` from :func:`arc_length_parameter` the orientations follow the
    points of :func:`cgaplan.model.paths.resample` knot by knot.

    >>> rz = rpy_to_matrix([[0.0, 0.0, 0.0], [0.0, 0.0, np.pi / 2]])
    >>> out = interpolate_rotations([0.0, 2.0], rz, [0.0, 1.0, 2.0])
    >>> np.round(np.degrees(rotation_angle(rz[0], out)), 9).tolist()
    [0.0, 45.0, 90.0]
    """
    rotations = np.asarray(rotations, dtype=float)
    j, fraction = _segments(s, target)
    if len(rotations) < 2:
        return np.repeat(rotations[:1], len(j), axis=0)
    return slerp(rotations[j], rotations[j + 1], fraction)


def interpolate_axes(s, axes, target) -> np.ndarray:
    """Unit directions ``(N, 3)`` given at arc lengths ``s`` (N,), slerped to arc lengths ``target``.

    >>> interpolate_axes([0.0, 1.0], [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]], [0.5]).tolist()
    [[0.0, 0.0, 1.0]]
    """
    axes = np.asarray(axes, dtype=float)
    axes = axes / np.linalg.norm(axes, axis=-1, keepdims=True)
    j, fraction = _segments(s, target)
    if len(axes) < 2:
        return np.repeat(axes[:1], len(j), axis=0)
    return slerp_axes(axes[j], axes[j + 1], fraction)


def normal_basis(axes) -> np.ndarray:
    """Two unit vectors ``(..., 2, 3)`` normal to each unit direction ``a`` ``(..., 3)`` and to each other.

    ``b_1`` is ``a`` crossed with the coordinate axis least along ``a`` (so never
    near zero), normalised; ``b_2 = a x b_1``.  ``(b_1, b_2, a)`` is right-handed.

    >>> normal_basis([0.0, 0.0, 1.0]).tolist()
    [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]
    """
    a = np.asarray(axes, dtype=float)
    least = np.eye(3)[np.argmin(np.abs(a), axis=-1)]
    b_1 = np.cross(a, least)
    b_1 = b_1 / np.linalg.norm(b_1, axis=-1, keepdims=True)
    return np.stack([b_1, np.cross(a, b_1)], axis=-2)
