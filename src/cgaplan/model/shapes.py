"""Obstacle shapes of a real cell, and the signed distance from a link capsule to each.

A link is a capsule: the segment P1P2 swept by a ball of radius ``R_L`` (paper §2).
Eq. 1–10 give its distance to a sphere, ``D_min = D_m - (R_L + R_O)``; this module
does the same for capsules, oriented boxes, finite solid cylinders and planes.
Every distance is *signed*: the clearance between the two solids where it is
positive, and ``<= 0`` whenever they overlap (what each returns inside is said in
its docstring).

Each distance comes twice:

* a numpy reference, vectorised over the leading axes of the end points
  ``p1, p2`` of shape ``(..., 3)``, against one obstacle record;
* a compiled scalar ``*_nb`` version (plain floats in, one float out, no
  allocation) for a kernel loop over links, obstacles,
  knots and individuals.  Its obstacle arguments are the record's
  :meth:`packed` floats.  It runs the same algorithm (with divisions and square
  roots shared where that is faster), and a test holds the two equal to 1e-12.

Records are frozen, and their arrays are read-only copies, so a compiled problem
can share them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from cgaplan.model.geometry import centre_distance, cylisphere_sphere_distance
from cgaplan.model.task import rpy_to_matrix

# Each compiled once and called; LLVM inlines them into the kernel's loop where it pays.  Not
# numba's inline="always": that pasted the box distance's dozen candidate evaluations into the
# caller's typed code, 1.4-1.8 s more compile for a world with boxes (the weld cell), for the
# same evaluation time (33.5 against 33.8 ms for 500 individuals).
# error_model="numpy": no zero-division checks, as in the kernel (none can trigger here).
_scalar = njit(cache=True, error_model="numpy", nogil=True)

# Below this sin^2 of the angle between two segments the common-normal formula is
# skipped and the end-point candidates alone give the segment-segment distance.  The
# normal's direction carries a relative error ~ 2 eps / sin(angle), so the interior
# candidate is good to ~ 4e-10 |w| at the threshold, while dropping it costs at most
# ~ sin^2 * L^2 / (2 D) (L the length, D > 0 the distance), 5e-10 m for L = 1 m, D = 1 mm.
_PARALLEL_SIN2 = 1e-12
# A segment whose outside distance to a box or cylinder is at most this may be touching
# or inside it; only then are the interior (depth) candidates evaluated.  Any value well above
# rounding (~1e-16 m) gives the same result: the minimum over more candidates.
_TOUCH_M = 1e-9
# Cylinder, outside: the bracket on the segment parameter t is refined until it is
# narrower than _T_TOL or the convexity bound certifies the value to within _F_TOL_M.
_T_TOL = 1e-10
_F_TOL_M = 1e-12


# --- records ---------------------------------------------------------------------------

def _vector3(name: str, value) -> np.ndarray:
    v = np.array(value, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: expected 3 finite numbers, got {value!r}")
    v.setflags(write=False)
    return v


def _unit3(name: str, value) -> np.ndarray:
    v = np.array(_vector3(name, value))
    norm = float(np.linalg.norm(v))
    if norm == 0.0:
        raise ValueError(f"{name}: must not be the zero vector")
    v /= norm
    v.setflags(write=False)
    return v


def _length(name: str, value) -> float:
    x = float(value)
    if not (math.isfinite(x) and x >= 0.0):
        raise ValueError(f"{name}: expected a finite length >= 0, got {value!r}")
    return x


def _rotation(name: str, value) -> np.ndarray:
    r = np.array(value, dtype=float)
    if r.shape != (3, 3) or not np.all(np.isfinite(r)):
        raise ValueError(f"{name}: expected a 3x3 matrix of finite numbers")
    if not (np.allclose(r.T @ r, np.eye(3), atol=1e-9) and np.linalg.det(r) > 0):
        raise ValueError(f"{name}: not a rotation (orthonormal, determinant +1)")
    r.setflags(write=False)
    return r


def rpy_matrix(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """Rotation ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (URDF ``rpy``), body to world.

    Roll a quarter turn about x, then yaw a quarter turn about z: x goes to y, y to z
    and z to x.

    >>> rpy_matrix(np.pi / 2, 0.0, np.pi / 2).round(12) + 0.0
    array([[0., 0., 1.],
           [1., 0., 0.],
           [0., 1., 0.]])
    """
    return rpy_to_matrix(np.array([roll_rad, pitch_rad, yaw_rad], dtype=float))


@dataclass(frozen=True, eq=False)
class Sphere:
    """A ball (the paper's obstacle)."""

    center_m: np.ndarray
    radius_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_m", _vector3("sphere center", self.center_m))
        object.__setattr__(self, "radius_m", _length("sphere radius", self.radius_m))

    def packed(self) -> tuple[float, ...]:
        """The obstacle arguments of :func:`capsule_sphere_distance_nb`: centre, radius."""
        return (*self.center_m.tolist(), self.radius_m)


@dataclass(frozen=True, eq=False)
class Capsule:
    """The segment ``a b`` swept by a ball of ``radius_m``."""

    a_m: np.ndarray
    b_m: np.ndarray
    radius_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "a_m", _vector3("capsule a", self.a_m))
        object.__setattr__(self, "b_m", _vector3("capsule b", self.b_m))
        object.__setattr__(self, "radius_m", _length("capsule radius", self.radius_m))

    def packed(self) -> tuple[float, ...]:
        """The obstacle arguments of :func:`capsule_capsule_distance_nb`: a, b, radius."""
        return (*self.a_m.tolist(), *self.b_m.tolist(), self.radius_m)


@dataclass(frozen=True, eq=False)
class Box:
    """An oriented box: ``rotation`` takes box axes to world axes (its columns are the box axes)."""

    center_m: np.ndarray
    half_size_m: np.ndarray
    rotation: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_m", _vector3("box center", self.center_m))
        half = _vector3("box half size", self.half_size_m)
        if np.any(half < 0):
            raise ValueError(f"box half size: must be >= 0, got {half.tolist()}")
        object.__setattr__(self, "half_size_m", half)
        object.__setattr__(self, "rotation", _rotation("box rotation", self.rotation))

    @classmethod
    def from_size(cls, center_m, size_m, rpy_deg=(0.0, 0.0, 0.0)) -> Box:
        """The scenario's form: full edge lengths and URDF roll, pitch, yaw in degrees."""
        return cls(center_m, np.asarray(size_m, dtype=float) / 2.0,
                   rpy_matrix(*np.radians(np.asarray(rpy_deg, dtype=float)).tolist()))

    def packed(self) -> tuple[float, ...]:
        """The obstacle arguments of :func:`capsule_box_distance_nb`: centre, half sizes,
        rotation row by row."""
        return (*self.center_m.tolist(), *self.half_size_m.tolist(), *self.rotation.ravel().tolist())


@dataclass(frozen=True, eq=False)
class Cylinder:
    """A finite solid cylinder: centre, unit axis, half length along it, radius."""

    center_m: np.ndarray
    axis: np.ndarray
    half_length_m: float
    radius_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_m", _vector3("cylinder center", self.center_m))
        object.__setattr__(self, "axis", _unit3("cylinder axis", self.axis))
        object.__setattr__(self, "half_length_m", _length("cylinder half length", self.half_length_m))
        object.__setattr__(self, "radius_m", _length("cylinder radius", self.radius_m))

    @classmethod
    def from_length(cls, center_m, axis, length_m: float, radius_m: float) -> Cylinder:
        """The scenario's form: full length."""
        return cls(center_m, axis, _length("cylinder length", length_m) / 2.0, radius_m)

    def packed(self) -> tuple[float, ...]:
        """The obstacle arguments of :func:`capsule_cylinder_distance_nb`: centre, axis,
        half length, radius."""
        return (*self.center_m.tolist(), *self.axis.tolist(), self.half_length_m, self.radius_m)


@dataclass(frozen=True, eq=False)
class Plane:
    """A half-space boundary: the side the unit ``normal`` points to is free space."""

    point_m: np.ndarray
    normal: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "point_m", _vector3("plane point", self.point_m))
        object.__setattr__(self, "normal", _unit3("plane normal", self.normal))

    def packed(self) -> tuple[float, ...]:
        """The obstacle arguments of :func:`capsule_plane_distance_nb`: point, normal."""
        return (*self.point_m.tolist(), *self.normal.tolist())


# --- numpy reference ---------------------------------------------------------------------

def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.sum(x * y, axis=-1)


def capsule_sphere_distance(p1, p2, link_radius_m, sphere: Sphere) -> np.ndarray:
    """Eq. 10, ``D_m - (R_L + R_O)``: exact, also inside (a penetration depth).

    >>> float(capsule_sphere_distance([0, 0, 0], [2, 0, 0], 0.1, Sphere([0.5, 1, 0], 0.2)))
    0.7
    """
    return cylisphere_sphere_distance(p1, p2, link_radius_m, sphere.center_m, sphere.radius_m)


def common_normal_parameters(p1, p2, q1, q2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Parameters ``s, t`` of the closest points of the *lines* P1P2 and Q1Q2, and ``|n|^2``.

    With ``d = P2 - P1``, ``e = Q2 - Q1``, ``w = Q1 - P1`` and the common normal
    ``n = d x e``: ``s = ((w x e) . n) / |n|^2`` and ``t = ((w x d) . n) / |n|^2``
    (the components of ``w = s d - t e - lambda n`` along ``d`` and ``e``).  Parallel
    lines (``n = 0``) give ``s = t = 0``.

    The x axis and a line along y at x = 1, z = 1 pass closest at (1, 0, 0) and (1, 0, 1):

    >>> s, t, n2 = common_normal_parameters([0, 0, 0], [4, 0, 0], [1, -2, 1], [1, 2, 1])
    >>> float(s), float(t), float(n2)
    (0.25, 0.5, 256.0)
    """
    p1, p2, q1, q2 = (np.asarray(p, dtype=float) for p in (p1, p2, q1, q2))
    d, e, w = p2 - p1, q2 - q1, q1 - p1
    n = np.cross(d, e)
    n2 = _dot(n, n)
    safe = np.where(n2 > 0, n2, 1.0)
    s = np.where(n2 > 0, _dot(np.cross(w, e), n) / safe, 0.0)
    t = np.where(n2 > 0, _dot(np.cross(w, d), n) / safe, 0.0)
    return s, t, n2


def line_line_distance(p1, p2, q1, q2) -> np.ndarray:
    """Distance between the lines P1P2 and Q1Q2 (not parallel): ``|w . n| / |n|``.

    >>> float(line_line_distance([0, 0, 0], [4, 0, 0], [1, -2, 1], [1, 2, 1]))
    1.0
    """
    p1, p2, q1, q2 = (np.asarray(p, dtype=float) for p in (p1, p2, q1, q2))
    n = np.cross(p2 - p1, q2 - q1)
    return np.abs(_dot(q1 - p1, n)) / np.sqrt(_dot(n, n))


def segment_segment_distance(p1, p2, q1, q2) -> np.ndarray:
    """Exact distance between the segments P1P2 and Q1Q2, closed form.

    The squared distance ``|P(s) - Q(t)|^2`` is a convex quadratic on the unit square,
    so its minimum is either the interior stationary point (used when it lies in the
    square and the segments are not near parallel) or on an edge of the square, where
    one end point is fixed: a point-segment distance (eq. 5–9).  The minimum of these
    five candidates is the distance, for parallel and zero-length segments too.

    Parallel segments along x, 1 apart, overlapping on ``1 <= x <= 2``:

    >>> float(segment_segment_distance([0, 0, 0], [2, 0, 0], [1, 1, 0], [3, 1, 0]))
    1.0
    """
    p1, p2, q1, q2 = (np.asarray(p, dtype=float) for p in (p1, p2, q1, q2))
    d, e = p2 - p1, q2 - q1
    s, t, n2 = common_normal_parameters(p1, p2, q1, q2)
    interior = ((n2 > _PARALLEL_SIN2 * _dot(d, d) * _dot(e, e))
                & (s >= 0) & (s <= 1) & (t >= 0) & (t <= 1))
    with np.errstate(invalid="ignore", divide="ignore"):
        across = np.where(interior, line_line_distance(p1, p2, q1, q2), np.inf)
    ends = np.minimum(np.minimum(centre_distance(q1, q2, p1), centre_distance(q1, q2, p2)),
                      np.minimum(centre_distance(p1, p2, q1), centre_distance(p1, p2, q2)))
    return np.minimum(across, ends)


def capsule_capsule_distance(p1, p2, link_radius_m, capsule: Capsule) -> np.ndarray:
    """``segment distance - (R_L + R_O)``: exact, also inside (a penetration depth, since the
    Minkowski difference of the two segments is flat).

    Two parallel capsules 1 m apart, radii 0.1 and 0.2:

    >>> float(capsule_capsule_distance([0, 0, 0], [2, 0, 0], 0.1, Capsule([1, 1, 0], [3, 1, 0], 0.2)))
    0.7
    """
    return (segment_segment_distance(p1, p2, capsule.a_m, capsule.b_m)
            - (np.asarray(link_radius_m) + capsule.radius_m))


def point_plane_distance(p, plane: Plane) -> np.ndarray:
    """Signed distance ``(p - point) . normal`` of points to a plane, negative behind it.

    >>> float(point_plane_distance([1, 2, -0.5], Plane([0, 0, 0], [0, 0, 2])))
    -0.5
    """
    return _dot(np.asarray(p, dtype=float) - plane.point_m, plane.normal)


def capsule_plane_distance(p1, p2, link_radius_m, plane: Plane) -> np.ndarray:
    """``min(sd(P1), sd(P2)) - R_L``: the signed distance is linear along the segment, so an
    end point is the deepest point.  Exact, also inside (the depth below the plane).

    A segment from 1 m above the floor to 0.5 m below it, radius 0.1:

    >>> float(capsule_plane_distance([0, 0, 1], [1, 0, -0.5], 0.1, Plane([0, 0, 0], [0, 0, 1])))
    -0.6
    """
    return (np.minimum(point_plane_distance(p1, plane), point_plane_distance(p2, plane))
            - np.asarray(link_radius_m))


def to_box_frame(p, box: Box) -> np.ndarray:
    """Coordinates ``R^T (p - c)`` of points in the box's own frame.

    >>> to_box_frame([1, 2, 3], Box([1, 1, 1], [1, 1, 1], rpy_matrix(0, 0, np.pi / 2))).round(12) + 0.0
    array([1., 0., 2.])
    """
    return (np.asarray(p, dtype=float) - box.center_m) @ box.rotation


def point_box_distance(q, half_size_m) -> np.ndarray:
    """Signed distance of points ``q`` (box frame) to the box ``|q_i| <= h_i``.

    Outside: the length of ``max(|q| - h, 0)``; inside: minus the distance to the
    nearest face, ``max_i(|q_i| - h_i)``.  The function is convex and exact.

    >>> float(point_box_distance([3, 4, 0], [1, 1, 1]))  # off an edge: |(2, 3, 0)|
    3.605551275463989
    >>> float(point_box_distance([0.5, 0, 0], [1, 2, 3]))  # inside, 0.5 from the +x face
    -0.5
    """
    excess = np.abs(np.asarray(q, dtype=float)) - half_size_m
    outside = np.sqrt(np.sum(np.maximum(excess, 0.0) ** 2, axis=-1))
    return outside + np.minimum(np.max(excess, axis=-1), 0.0)


def slab_crossings(a, b, half_size_m) -> tuple[np.ndarray, np.ndarray]:
    """Parameters ``t_in <= t_out`` (..., 3) where the line ``q = a + t b`` crosses the two face
    planes ``q_i = +-h_i`` of each slab: ``(+-h_i - a_i) / b_i``.  An axis the line does not
    move along (``b_i = 0``) gives ``(-inf, inf)``.

    >>> t_in, t_out = slab_crossings([-3, 0, 3], [4, 0, -2], [1, 1, 1])
    >>> t_in.tolist(), t_out.tolist()
    ([0.5, -inf, 1.0], [1.0, inf, 2.0])
    """
    a, b = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    half = np.asarray(half_size_m, dtype=float)
    moving = b != 0
    step = np.where(moving, b, 1.0)
    t1, t2 = (half - a) / step, (-half - a) / step
    return (np.where(moving, np.minimum(t1, t2), -np.inf),
            np.where(moving, np.maximum(t1, t2), np.inf))


def box_outside_slope(t_in, t_out, b, t) -> np.ndarray:
    """Half the derivative in ``t`` of the squared outside distance of ``q = a + t b`` to the box.

    ``g(t) = sum_i max(|q_i| - h_i, 0)^2`` is the squared distance to a convex set, so it is
    convex and continuously differentiable.  Past a slab's crossing the excess is
    ``|b_i|`` times the parameter distance to it, so
    ``g'(t)/2 = sum_i b_i^2 (min(t - t_in_i, 0) + max(t - t_out_i, 0))`` (:func:`slab_crossings`):
    non-decreasing, piecewise linear, with breaks at the crossings.  ``t`` is (..., k):
    ``k`` parameters per segment.

    2 m in front of the face x = 1, closing at 1 m per unit of t:

    >>> float(box_outside_slope(*slab_crossings([3, 0, 0], [-1, 0, 0], [1, 1, 1]), [-1, 0, 0], [0.0])[0])
    -2.0
    """
    t = np.asarray(t, dtype=float)[..., :, None]
    t_in, t_out = np.asarray(t_in)[..., None, :], np.asarray(t_out)[..., None, :]
    weight = (np.asarray(b, dtype=float) ** 2)[..., None, :]
    return np.sum(weight * (np.minimum(t - t_in, 0.0) + np.maximum(t - t_out, 0.0)), axis=-1)


def box_outside_minimiser(a, b, half_size_m) -> np.ndarray:
    """The ``t`` in [0, 1] that minimises the outside distance of ``q = a + t b`` to the box.

    ``g'`` (:func:`box_outside_slope`) is continuous, non-decreasing and linear between the
    face-plane crossings, so its zero lies between the last crossing (or 0) where
    ``g' <= 0`` and the first (or 1) where ``g' >= 0``, and linear interpolation between
    the two finds it exactly (no iteration).  ``g' >= 0`` at 0 gives 0; ``g' <= 0`` at 1 gives 1.

    From (-3, 0, 3) down to (3, 0, 1) past a cube of half size 1: beyond the crossing of
    ``x = 1`` (t = 2/3) the squared distance is ``(6t - 4)^2 + (2 - 2t)^2``, least at t = 0.7:

    >>> round(float(box_outside_minimiser([-3, 0, 3], [6, 0, -2], [1, 1, 1])), 15)
    0.7
    """
    a, b = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    t_in, t_out = slab_crossings(a, b, half_size_m)
    tau = np.concatenate([t_in, t_out], axis=-1)
    inside = (tau > 0) & (tau < 1)
    slope = box_outside_slope(t_in, t_out, b, np.where(inside, tau, 0.0))
    ends = box_outside_slope(t_in, t_out, b, np.broadcast_to([0.0, 1.0], (*a.shape[:-1], 2)))
    s0, s1 = ends[..., 0], ends[..., 1]
    lo_t = np.where(inside & (slope <= 0), tau, 0.0)
    hi_t = np.where(inside & (slope >= 0), tau, 1.0)
    i_lo = np.argmax(lo_t, axis=-1)[..., None]
    i_hi = np.argmin(hi_t, axis=-1)[..., None]
    lo = np.take_along_axis(lo_t, i_lo, -1)[..., 0]
    hi = np.take_along_axis(hi_t, i_hi, -1)[..., 0]
    s_lo = np.where(lo > 0, np.take_along_axis(slope, i_lo, -1)[..., 0], s0)
    s_hi = np.where(hi < 1, np.take_along_axis(slope, i_hi, -1)[..., 0], s1)
    rise = s_hi - s_lo
    between = np.where(rise > 0, lo - s_lo * (hi - lo) / np.where(rise > 0, rise, 1.0), lo)
    return np.where(s0 >= 0, 0.0, np.where(s1 <= 0, 1.0, between))


def box_depth_candidates(a, b, half_size_m) -> np.ndarray:
    """Parameters (..., 9) where the depth of ``q = a + t b`` inside the box may be least.

    Inside, the signed distance is the upper envelope of the six lines ``+-q_i(t) - h_i``;
    a convex piecewise-linear function is least at an end of [0, 1] or where a rising line
    ``sigma_i q_i - h_i`` (``sigma_i = sign b_i``) meets a falling one ``-sigma_j q_j - h_j``:
    ``t = (h_i - h_j - sigma_i a_i - sigma_j a_j) / (|b_i| + |b_j|)``, clipped to [0, 1]
    (``i = j`` is the kink ``q_i = 0``).  A fixed axis (``b_i = 0``) takes ``sigma_i = sign a_i``,
    its larger constant line.  Pairs of fixed axes give 0.

    Along x through a 2 x 1 x 1 box (half sizes 1, 0.5, 0.5) from x = -2 to 2, deepest at x = 0:

    >>> float(box_depth_candidates([-2, 0, 0], [4, 0, 0], [1, 0.5, 0.5])[0])
    0.5
    """
    a, b = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    half = np.broadcast_to(half_size_m, a.shape)
    sigma = np.where(b > 0, 1.0, np.where(b < 0, -1.0, np.where(a >= 0, 1.0, -1.0)))
    rise = sigma * a - half  # the rising line at t = 0, per axis
    fall = -sigma * a - half  # the falling line at t = 0
    speed = np.abs(b)
    num = fall[..., None, :] - rise[..., :, None]
    den = speed[..., :, None] + speed[..., None, :]
    t = np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)
    return np.clip(t, 0.0, 1.0).reshape(*a.shape[:-1], 9)


def segment_box_distance(p1, p2, box: Box) -> np.ndarray:
    """Minimum over the segment of the box's signed distance (exact).

    The signed distance is convex along the segment, and its minimiser is one of a few
    candidates: the outside minimiser (:func:`box_outside_minimiser`) when the segment
    misses the box, else an end point or a kink of the depth
    (:func:`box_depth_candidates`).  The exact signed distance is evaluated at each and
    the least is the answer; the depth candidates are only needed when the outside
    distance is (about) zero.  Inside it is minus the depth of the deepest segment point.
    """
    a = to_box_frame(p1, box)
    b = to_box_frame(p2, box) - a
    t_out = box_outside_minimiser(a, b, box.half_size_m)
    outside = point_box_distance(a + t_out[..., None] * b, box.half_size_m)
    t_in = np.concatenate([np.zeros((*a.shape[:-1], 1)), np.ones((*a.shape[:-1], 1)),
                           box_depth_candidates(a, b, box.half_size_m)], axis=-1)
    inside = np.min(point_box_distance(a[..., None, :] + t_in[..., None] * b[..., None, :],
                                       box.half_size_m), axis=-1)
    return np.where(outside > _TOUCH_M, outside, np.minimum(outside, inside))


def capsule_box_distance(p1, p2, link_radius_m, box: Box) -> np.ndarray:
    """Signed distance from a capsule to an oriented box: ``segment_box_distance - R_L``.

    Exact where the segment stays outside the box (also for a negative value: it is then
    the penetration depth).  Once the segment enters the box it is minus the depth of the
    segment's deepest point minus ``R_L``: negative, and no deeper than the true
    penetration depth (which can be larger, e.g. for a segment across a corner).

    A link along x, 0.5 m above the top face of a 2 m cube, radius 0.1:

    >>> float(capsule_box_distance([-3, 0, 1.5], [3, 0, 1.5], 0.1, Box.from_size([0, 0, 0], [2, 2, 2])))
    0.4
    """
    return segment_box_distance(p1, p2, box) - np.asarray(link_radius_m)


def point_cylinder_distance(p, cylinder: Cylinder) -> np.ndarray:
    """Signed distance of points to a finite solid cylinder (exact, convex).

    In the meridian half-plane the cylinder is the rectangle ``rho <= r, |z| <= h``
    (``z`` along the axis, ``rho`` from it), and the distance to a solid of revolution is
    the distance in that plane: the box formula of :func:`point_box_distance` in 2-D.

    >>> cyl = Cylinder([0, 0, 0], [0, 0, 1], 1.0, 0.5)
    >>> float(point_cylinder_distance([3.5, 4, 2], cyl))  # rho = 5.31, off the rim: |(4.81, 1)|
    4.917817309908195
    >>> float(point_cylinder_distance([0.1, 0, 0.2], cyl))  # 0.4 from the side wall
    -0.4
    """
    return _cylinder_value_slope(np.asarray(p, dtype=float) - cylinder.center_m,
                                 np.zeros(3), cylinder, np.zeros(()))[0]


def _cylinder_value_slope(w0, d, cylinder: Cylinder, t) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance ``f`` of ``c + w0 + t d`` to the cylinder, and a subgradient ``df/dt``.

    Outside, ``f`` is differentiable (distance to a convex set) with gradient
    ``(e_r e_rho + e_z sign(z) u) / f``; inside, it is ``max(d_r, d_z)`` and the gradient of the
    larger term is taken.  On the axis (``rho = 0``) the radial term contributes 0, a valid
    subgradient of ``rho`` there.
    """
    u, r, hl = cylinder.axis, cylinder.radius_m, cylinder.half_length_m
    w = w0 + t[..., None] * d
    z = _dot(w, u)
    v = w - z[..., None] * u
    rho = np.sqrt(_dot(v, v))
    dr, dz = rho - r, np.abs(z) - hl
    er, ez = np.maximum(dr, 0.0), np.maximum(dz, 0.0)
    out = np.sqrt(er * er + ez * ez)
    f = out + np.minimum(np.maximum(dr, dz), 0.0)
    drho = np.where(rho > 0, _dot(v, d) / np.where(rho > 0, rho, 1.0), 0.0)
    dzt = np.sign(z) * _dot(u, d)
    h = np.where(out > 0, (er * drho + ez * dzt) / np.where(out > 0, out, 1.0),
                 np.where(dr >= dz, drho, dzt))
    return f, h


def quadratic_roots(a, b_half, c) -> tuple[np.ndarray, np.ndarray]:
    """Real roots of ``a t^2 + 2 b t + c = 0`` by the cancellation-free formula
    ``q = -(b + sign(b) sqrt(b^2 - a c))``, ``t = q / a`` and ``c / q``.

    A negative discriminant is taken as 0 (the vertex, for a near-tangency); a linear
    equation (``a = 0``) gives its one root twice over as ``c / q``, and 0 where a root
    does not exist.  The roots are only candidates, so spurious ones do no harm.

    >>> t1, t2 = quadratic_roots(1.0, -1.5, 2.0)  # t^2 - 3 t + 2 = (t - 1)(t - 2)
    >>> float(t1), float(t2)
    (2.0, 1.0)
    """
    a, b_half, c = (np.asarray(x, dtype=float) for x in (a, b_half, c))
    q = -(b_half + np.copysign(np.sqrt(np.maximum(b_half * b_half - a * c, 0.0)), b_half))
    return (np.where(a != 0, q / np.where(a != 0, a, 1.0), 0.0),
            np.where(q != 0, c / np.where(q != 0, q, 1.0), 0.0))


def cylinder_depth_candidates(w0, d, cylinder: Cylinder) -> np.ndarray:
    """Parameters (..., 6) where the depth of ``c + w0 + t d`` inside the cylinder may be least.

    Inside, the signed distance is ``max(rho(t) - r, |z(t)| - h)``, the larger of two convex
    functions, so its least value on [0, 1] is at an end, at the least of one of them
    where it is the larger — the closest approach to the axis, ``rho^2 = A t^2 + 2 B t + C``
    least at ``t = -B / A``, or the kink ``z = 0`` — or where the two are equal,
    ``rho = +-z + r - h``: squared, a quadratic in ``t`` (:func:`quadratic_roots`) for each
    sign.  Clipped to [0, 1]; with the two ends, the minimiser is among them (exact).

    Across a post of radius 0.5 and half length 1, 0.25 below its mid plane, from x = -2 to 2:
    closest to the axis half way, where the wall is the nearer face:

    >>> post = Cylinder([0, 0, 0], [0, 0, 1], 1.0, 0.5)
    >>> float(cylinder_depth_candidates([-2, 0, -0.25], [4, 0, 0], post)[..., 0])
    0.5
    """
    w0, d = np.broadcast_arrays(np.asarray(w0, dtype=float), np.asarray(d, dtype=float))
    u, r, hl = cylinder.axis, cylinder.radius_m, cylinder.half_length_m
    z0, zd = _dot(w0, u), _dot(d, u)
    v0, vd = w0 - z0[..., None] * u, d - zd[..., None] * u
    a, b, c = _dot(vd, vd), _dot(v0, vd), _dot(v0, v0)
    closest = np.where(a > 0, -b / np.where(a > 0, a, 1.0), 0.0)
    kink = np.where(zd != 0, -z0 / np.where(zd != 0, zd, 1.0), 0.0)
    equal: list[np.ndarray] = []
    for sign in (1.0, -1.0):
        l0, l1 = sign * z0 + (r - hl), sign * zd  # rho = l0 + l1 t
        equal.extend(quadratic_roots(a - l1 * l1, b - l0 * l1, c - l0 * l0))
    return np.clip(np.stack([closest, kink, *equal], axis=-1), 0.0, 1.0)


def segment_cylinder_distance(p1, p2, cylinder: Cylinder) -> np.ndarray:
    """Minimum over the segment of the cylinder's signed distance.

    Outside the cylinder (the usual case) ``f(t)`` is convex and smooth, found to a
    certified tolerance by a bracketing search on its subgradient ``h(t)``, which changes
    sign once: ``h(0) >= 0`` gives ``t = 0``, ``h(1) <= 0`` gives ``t = 1``, and otherwise
    the bracket ``[lo, hi]`` with ``h(lo) < 0 < h(hi)`` is narrowed by regula falsi on
    ``h`` with the Illinois weight halving, and a bisection step whenever the bracket has
    not halved in two steps (so it halves at least every three steps: at most ~100
    evaluations, typically 3 to 8).  It stops when

    * the two tangents at ``lo`` and ``hi`` (lower bounds of a convex ``f``) meet within
      ``_F_TOL_M`` (1e-12 m) of the best value found: the value is certified; or
    * the bracket is narrower than ``_T_TOL`` (1e-10): ``f`` is ``|P2 - P1|``-Lipschitz in
      ``t`` (a signed distance is 1-Lipschitz in space), so the best end point is within
      ``1e-10 |P2 - P1|`` m of the minimum, 1e-10 m per metre of link; or
    * a point inside the cylinder (``f < 0``) is found.

    When the least value found is (about) zero or below, the segment may enter the
    cylinder, where the minimiser is one of :func:`cylinder_depth_candidates`, in closed
    form; the least of all values is then the answer: minus the depth of the deepest
    segment point.  The result is never below the true minimum.
    """
    p1, p2 = np.broadcast_arrays(np.asarray(p1, dtype=float), np.asarray(p2, dtype=float))
    w0, d = p1 - cylinder.center_m, p2 - p1
    shape = p1.shape[:-1]
    f0, h0 = _cylinder_value_slope(w0, d, cylinder, np.zeros(shape))
    f1, h1 = _cylinder_value_slope(w0, d, cylinder, np.ones(shape))
    lo, hi = np.zeros(shape), np.ones(shape)
    flo, fhi, hlo, hhi = f0, f1, h0, h1
    wlo, whi = h0, h1  # regula falsi weights, halved by the Illinois rule
    best = np.minimum(f0, f1)
    side = np.zeros(shape, dtype=np.int8)  # -1: lo moved last, +1: hi moved last
    width_ref, stale = np.ones(shape), np.zeros(shape, dtype=np.int8)
    active = (h0 < 0) & (h1 > 0)
    while True:
        t_x = (fhi - flo + hlo * lo - hhi * hi) / np.where(active, hlo - hhi, -1.0)
        lower = flo + hlo * (t_x - lo)
        active &= (hi - lo > _T_TOL) & (best - lower > _F_TOL_M) & (best >= 0)
        if not active.any():
            break
        t = np.where(stale >= 2, 0.5 * (lo + hi),
                     lo - wlo * (hi - lo) / np.where(active, whi - wlo, 1.0))
        f, h = _cylinder_value_slope(w0, d, cylinder, t)
        best = np.where(active, np.minimum(best, f), best)
        up, down = active & (h < 0), active & (h > 0)
        whi = np.where(up & (side < 0), 0.5 * whi, whi)
        wlo = np.where(down & (side > 0), 0.5 * wlo, wlo)
        lo, flo, hlo, wlo = (np.where(up, t, lo), np.where(up, f, flo),
                             np.where(up, h, hlo), np.where(up, h, wlo))
        hi, fhi, hhi, whi = (np.where(down, t, hi), np.where(down, f, fhi),
                             np.where(down, h, hhi), np.where(down, h, whi))
        side = np.where(up, -1, np.where(down, 1, side)).astype(np.int8)
        halved = hi - lo <= 0.5 * width_ref
        width_ref = np.where(active & halved, hi - lo, width_ref)
        stale = np.where(active, np.where(halved, 0, stale + 1), stale).astype(np.int8)
        active &= h != 0  # 0 is a subgradient: t is a minimiser
    found = np.where(h0 >= 0, f0, np.where(h1 <= 0, f1, best))
    t_in = np.concatenate([np.zeros((*shape, 1)), np.ones((*shape, 1)),
                           cylinder_depth_candidates(w0, d, cylinder)], axis=-1)
    inside = np.min(_cylinder_value_slope(w0[..., None, :], d[..., None, :], cylinder, t_in)[0], axis=-1)
    return np.where(found > _TOUCH_M, found, np.minimum(found, inside))


def capsule_cylinder_distance(p1, p2, link_radius_m, cylinder: Cylinder) -> np.ndarray:
    """Signed distance from a capsule to a finite solid cylinder: ``segment distance - R_L``.

    To 1e-12 m where the segment stays outside the cylinder (also for a negative value:
    the penetration depth).  Once the segment enters, it is minus the depth of the
    segment's deepest point minus ``R_L``, in closed form: negative, and no deeper than
    the true penetration.

    A link parallel to a post's axis, 1 m from it; post radius 0.25, link radius 0.05:

    >>> post = Cylinder.from_length([0, 0, 1], [0, 0, 1], 2.0, 0.25)
    >>> round(float(capsule_cylinder_distance([1, 0, 0.5], [1, 0, 1.5], 0.05, post)), 12)
    0.7
    """
    return segment_cylinder_distance(p1, p2, cylinder) - np.asarray(link_radius_m)


# --- compiled scalar versions ------------------------------------------------------------
# Written without data-dependent branches where the two sides are cheap (conditional
# expressions become selects): on random poses a mispredicted branch costs more than
# computing both sides.

@_scalar
def _sign_nb(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


@_scalar
def _point_segment_distance_nb(ax, ay, az, bx, by, bz, px, py, pz):
    """Eq. 5–9 (``centre_distance``) for one point and segment ``a b``."""
    ux, uy, uz = bx - ax, by - ay, bz - az
    den = ux * ux + uy * uy + uz * uz
    num = -(ux * (ax - px) + uy * (ay - py) + uz * (az - pz))
    t = min(max(num / den if den > 0 else 0.0, 0.0), 1.0)
    dx, dy, dz = ax + ux * t - px, ay + uy * t - py, az + uz * t - pz
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@_scalar
def capsule_sphere_distance_nb(p1x, p1y, p1z, p2x, p2y, p2z, link_radius_m, cx, cy, cz, radius_m):
    """Compiled :func:`capsule_sphere_distance` (eq. 10)."""
    return (_point_segment_distance_nb(p1x, p1y, p1z, p2x, p2y, p2z, cx, cy, cz)
            - (link_radius_m + radius_m))


@_scalar
def _point_segment_sq_nb(ax, ay, az, ux, uy, uz, inv_uu, px, py, pz):
    """Squared eq. 5–9 for the segment ``a + t u``, given ``1 / |u|^2`` (0 for a point)."""
    t = min(max((ux * (px - ax) + uy * (py - ay) + uz * (pz - az)) * inv_uu, 0.0), 1.0)
    dx, dy, dz = ax + ux * t - px, ay + uy * t - py, az + uz * t - pz
    return dx * dx + dy * dy + dz * dz


@_scalar
def _segment_segment_distance_nb(p1x, p1y, p1z, p2x, p2y, p2z, q1x, q1y, q1z, q2x, q2y, q2z):
    """:func:`segment_segment_distance` for one pair: the same five candidates, compared
    squared so that one square root and three divisions serve them all."""
    dx, dy, dz = p2x - p1x, p2y - p1y, p2z - p1z
    ex, ey, ez = q2x - q1x, q2y - q1y, q2z - q1z
    wx, wy, wz = q1x - p1x, q1y - p1y, q1z - p1z
    dd = dx * dx + dy * dy + dz * dz
    ee = ex * ex + ey * ey + ez * ez
    inv_dd = 1.0 / dd if dd > 0 else 0.0
    inv_ee = 1.0 / ee if ee > 0 else 0.0
    ends = min(min(_point_segment_sq_nb(q1x, q1y, q1z, ex, ey, ez, inv_ee, p1x, p1y, p1z),
                   _point_segment_sq_nb(q1x, q1y, q1z, ex, ey, ez, inv_ee, p2x, p2y, p2z)),
               min(_point_segment_sq_nb(p1x, p1y, p1z, dx, dy, dz, inv_dd, q1x, q1y, q1z),
                   _point_segment_sq_nb(p1x, p1y, p1z, dx, dy, dz, inv_dd, q2x, q2y, q2z)))
    nx, ny, nz = dy * ez - dz * ey, dz * ex - dx * ez, dx * ey - dy * ex
    n2 = nx * nx + ny * ny + nz * nz
    skew = n2 > _PARALLEL_SIN2 * dd * ee
    inv_n2 = 1.0 / n2 if skew else 0.0
    # (w x e) . n and (w x d) . n
    s = ((wy * ez - wz * ey) * nx + (wz * ex - wx * ez) * ny + (wx * ey - wy * ex) * nz) * inv_n2
    t = ((wy * dz - wz * dy) * nx + (wz * dx - wx * dz) * ny + (wx * dy - wy * dx) * nz) * inv_n2
    wn = wx * nx + wy * ny + wz * nz
    interior = skew & (s >= 0.0) & (s <= 1.0) & (t >= 0.0) & (t <= 1.0)
    return math.sqrt(min(wn * wn * inv_n2 if interior else math.inf, ends))


@_scalar
def capsule_capsule_distance_nb(p1x, p1y, p1z, p2x, p2y, p2z, link_radius_m,
                                ax, ay, az, bx, by, bz, radius_m):
    """Compiled :func:`capsule_capsule_distance`."""
    return (_segment_segment_distance_nb(p1x, p1y, p1z, p2x, p2y, p2z, ax, ay, az, bx, by, bz)
            - (link_radius_m + radius_m))


@_scalar
def capsule_plane_distance_nb(p1x, p1y, p1z, p2x, p2y, p2z, link_radius_m, ox, oy, oz, nx, ny, nz):
    """Compiled :func:`capsule_plane_distance`."""
    s1 = (p1x - ox) * nx + (p1y - oy) * ny + (p1z - oz) * nz
    s2 = (p2x - ox) * nx + (p2y - oy) * ny + (p2z - oz) * nz
    return min(s1, s2) - link_radius_m


@_scalar
def _crossings_nb(a, b, h):
    """:func:`slab_crossings` for one axis (one division, not two)."""
    inv_b = 1.0 / b
    t1, t2 = (h - a) * inv_b, (-h - a) * inv_b
    return (min(t1, t2) if b != 0 else -math.inf), (max(t1, t2) if b != 0 else math.inf)


@_scalar
def _box_slope_nb(in0, out0, w0, in1, out1, w1, in2, out2, w2, t):
    """:func:`box_outside_slope` for one parameter (``w_i = b_i^2``)."""
    return (w0 * (min(t - in0, 0.0) + max(t - out0, 0.0))
            + w1 * (min(t - in1, 0.0) + max(t - out1, 0.0))
            + w2 * (min(t - in2, 0.0) + max(t - out2, 0.0)))


@_scalar
def _box_point_nb(a0, a1, a2, b0, b1, b2, h0, h1, h2, t):
    """:func:`point_box_distance` of ``a + t b``."""
    e0, e1, e2 = abs(a0 + t * b0) - h0, abs(a1 + t * b1) - h1, abs(a2 + t * b2) - h2
    m0, m1, m2 = max(e0, 0.0), max(e1, 0.0), max(e2, 0.0)
    return math.sqrt(m0 * m0 + m1 * m1 + m2 * m2) + min(max(max(e0, e1), e2), 0.0)


@_scalar
def _narrow_nb(lo, s_lo, hi, s_hi, tau, s):
    """Move ``lo`` (``hi``) to a face crossing ``tau`` in (0, 1) with slope ``s <= 0`` (``>= 0``)
    that lies beyond it."""
    inside = (tau > 0.0) & (tau < 1.0)
    up = inside & (s <= 0.0) & (tau > lo)
    down = inside & (s >= 0.0) & (tau < hi)
    return tau if up else lo, s if up else s_lo, tau if down else hi, s if down else s_hi


@_scalar
def _sigma_nb(a, b):
    return 1.0 if b > 0 else (-1.0 if b < 0 else (1.0 if a >= 0 else -1.0))


@_scalar
def _kink_nb(sig_i, ai, bi, hi, sig_j, aj, bj, hj):
    """One :func:`box_depth_candidates` entry: rising line of axis i meets falling line of j."""
    den = abs(bi) + abs(bj)
    t = ((-sig_j * aj - hj) - (sig_i * ai - hi)) / den if den > 0 else 0.0
    return min(max(t, 0.0), 1.0)


@_scalar
def capsule_box_distance_nb(p1x, p1y, p1z, p2x, p2y, p2z, link_radius_m,
                            cx, cy, cz, hx, hy, hz,
                            r00, r01, r02, r10, r11, r12, r20, r21, r22):
    """Compiled :func:`capsule_box_distance` (same candidates, same order)."""
    d1x, d1y, d1z = p1x - cx, p1y - cy, p1z - cz
    d2x, d2y, d2z = p2x - cx, p2y - cy, p2z - cz
    a0 = d1x * r00 + d1y * r10 + d1z * r20
    a1 = d1x * r01 + d1y * r11 + d1z * r21
    a2 = d1x * r02 + d1y * r12 + d1z * r22
    b0 = d2x * r00 + d2y * r10 + d2z * r20 - a0
    b1 = d2x * r01 + d2y * r11 + d2z * r21 - a1
    b2 = d2x * r02 + d2y * r12 + d2z * r22 - a2
    in0, out0 = _crossings_nb(a0, b0, hx)
    in1, out1 = _crossings_nb(a1, b1, hy)
    in2, out2 = _crossings_nb(a2, b2, hz)
    w0, w1, w2 = b0 * b0, b1 * b1, b2 * b2
    s0 = _box_slope_nb(in0, out0, w0, in1, out1, w1, in2, out2, w2, 0.0)
    s1 = _box_slope_nb(in0, out0, w0, in1, out1, w1, in2, out2, w2, 1.0)
    lo, s_lo, hi, s_hi = 0.0, s0, 1.0, s1
    for tau in (in0, in1, in2, out0, out1, out2):
        at = tau if (tau > 0.0) & (tau < 1.0) else 0.0  # an infinite tau is never taken
        lo, s_lo, hi, s_hi = _narrow_nb(lo, s_lo, hi, s_hi, tau,
                                        _box_slope_nb(in0, out0, w0, in1, out1, w1, in2, out2, w2, at))
    rise = s_hi - s_lo
    between = lo - s_lo * (hi - lo) / rise if rise > 0 else lo
    t_out = 0.0 if s0 >= 0 else (1.0 if s1 <= 0 else between)
    best = _box_point_nb(a0, a1, a2, b0, b1, b2, hx, hy, hz, t_out)
    if best <= _TOUCH_M:
        best = min(best, min(_box_point_nb(a0, a1, a2, b0, b1, b2, hx, hy, hz, 0.0),
                             _box_point_nb(a0, a1, a2, b0, b1, b2, hx, hy, hz, 1.0)))
        g0, g1, g2 = _sigma_nb(a0, b0), _sigma_nb(a1, b1), _sigma_nb(a2, b2)
        for t in (_kink_nb(g0, a0, b0, hx, g0, a0, b0, hx), _kink_nb(g0, a0, b0, hx, g1, a1, b1, hy),
                  _kink_nb(g0, a0, b0, hx, g2, a2, b2, hz), _kink_nb(g1, a1, b1, hy, g0, a0, b0, hx),
                  _kink_nb(g1, a1, b1, hy, g1, a1, b1, hy), _kink_nb(g1, a1, b1, hy, g2, a2, b2, hz),
                  _kink_nb(g2, a2, b2, hz, g0, a0, b0, hx), _kink_nb(g2, a2, b2, hz, g1, a1, b1, hy),
                  _kink_nb(g2, a2, b2, hz, g2, a2, b2, hz)):
            best = min(best, _box_point_nb(a0, a1, a2, b0, b1, b2, hx, hy, hz, t))
    return best - link_radius_m


@_scalar
def _cylinder_value_slope_nb(w0x, w0y, w0z, dx, dy, dz, ux, uy, uz, hl, r, t):
    """:func:`_cylinder_value_slope` for one parameter."""
    wx, wy, wz = w0x + t * dx, w0y + t * dy, w0z + t * dz
    z = wx * ux + wy * uy + wz * uz
    vx, vy, vz = wx - z * ux, wy - z * uy, wz - z * uz
    rho = math.sqrt(vx * vx + vy * vy + vz * vz)
    d_r, d_z = rho - r, abs(z) - hl
    er, ez = max(d_r, 0.0), max(d_z, 0.0)
    out = math.sqrt(er * er + ez * ez)
    f = out + min(max(d_r, d_z), 0.0)
    drho = (vx * dx + vy * dy + vz * dz) / rho if rho > 0 else 0.0
    dzt = _sign_nb(z) * (ux * dx + uy * dy + uz * dz)
    smooth = (er * drho + ez * dzt) / out if out > 0 else 0.0
    return f, smooth if out > 0 else (drho if d_r >= d_z else dzt)


@_scalar
def _quadratic_roots_nb(a, b_half, c):
    """:func:`quadratic_roots` for one equation."""
    q = -(b_half + math.copysign(math.sqrt(max(b_half * b_half - a * c, 0.0)), b_half))
    return (q / a if a != 0 else 0.0), (c / q if q != 0 else 0.0)


@_scalar
def _cylinder_depth_nb(w0x, w0y, w0z, dx, dy, dz, ux, uy, uz, hl, r):
    """The least signed distance over :func:`cylinder_depth_candidates` and the two ends."""
    z0 = w0x * ux + w0y * uy + w0z * uz
    zd = dx * ux + dy * uy + dz * uz
    v0x, v0y, v0z = w0x - z0 * ux, w0y - z0 * uy, w0z - z0 * uz
    vdx, vdy, vdz = dx - zd * ux, dy - zd * uy, dz - zd * uz
    a = vdx * vdx + vdy * vdy + vdz * vdz
    b = v0x * vdx + v0y * vdy + v0z * vdz
    c = v0x * v0x + v0y * v0y + v0z * v0z
    closest = -b / a if a > 0 else 0.0
    kink = -z0 / zd if zd != 0 else 0.0
    l0, l1 = z0 + (r - hl), zd
    e1, e2 = _quadratic_roots_nb(a - l1 * l1, b - l0 * l1, c - l0 * l0)
    l0, l1 = -z0 + (r - hl), -zd
    e3, e4 = _quadratic_roots_nb(a - l1 * l1, b - l0 * l1, c - l0 * l0)
    best = math.inf
    for t in (0.0, 1.0, closest, kink, e1, e2, e3, e4):
        f, _ = _cylinder_value_slope_nb(w0x, w0y, w0z, dx, dy, dz, ux, uy, uz, hl, r,
                                        min(max(t, 0.0), 1.0))
        best = min(best, f)
    return best


@_scalar
def _cylinder_bracket_nb(w0x, w0y, w0z, dx, dy, dz, ux, uy, uz, hl, r, f0, h0, f1, h1):
    """The bracketing search of :func:`segment_cylinder_distance`, from ``h0 < 0 < h1``."""
    lo, hi, flo, fhi, hlo, hhi = 0.0, 1.0, f0, f1, h0, h1
    wlo, whi = h0, h1
    best = min(f0, f1)
    side = 0
    width_ref, stale = 1.0, 0
    while True:
        t_x = (fhi - flo + hlo * lo - hhi * hi) / (hlo - hhi)
        lower = flo + hlo * (t_x - lo)
        if not (hi - lo > _T_TOL and best - lower > _F_TOL_M and best >= 0):
            return best
        t = 0.5 * (lo + hi) if stale >= 2 else lo - wlo * (hi - lo) / (whi - wlo)
        f, h = _cylinder_value_slope_nb(w0x, w0y, w0z, dx, dy, dz, ux, uy, uz, hl, r, t)
        best = min(best, f)
        up, down = h < 0, h > 0
        whi = 0.5 * whi if (up and side < 0) else whi
        wlo = 0.5 * wlo if (down and side > 0) else wlo
        lo, flo, hlo, wlo = (t, f, h, h) if up else (lo, flo, hlo, wlo)
        hi, fhi, hhi, whi = (t, f, h, h) if down else (hi, fhi, hhi, whi)
        side = -1 if up else (1 if down else side)
        halved = hi - lo <= 0.5 * width_ref
        width_ref = hi - lo if halved else width_ref
        stale = 0 if halved else stale + 1
        if h == 0:
            return best


@_scalar
def capsule_cylinder_distance_nb(p1x, p1y, p1z, p2x, p2y, p2z, link_radius_m,
                                 cx, cy, cz, ux, uy, uz, half_length_m, radius_m):
    """Compiled :func:`capsule_cylinder_distance` (same iteration, same stopping rules)."""
    w0x, w0y, w0z = p1x - cx, p1y - cy, p1z - cz
    dx, dy, dz = p2x - p1x, p2y - p1y, p2z - p1z
    f0, h0 = _cylinder_value_slope_nb(w0x, w0y, w0z, dx, dy, dz, ux, uy, uz,
                                      half_length_m, radius_m, 0.0)
    f1, h1 = _cylinder_value_slope_nb(w0x, w0y, w0z, dx, dy, dz, ux, uy, uz,
                                      half_length_m, radius_m, 1.0)
    if h0 >= 0:
        best = f0
    elif h1 <= 0:
        best = f1
    else:
        best = _cylinder_bracket_nb(w0x, w0y, w0z, dx, dy, dz, ux, uy, uz, half_length_m, radius_m,
                                    f0, h0, f1, h1)
    if best <= _TOUCH_M:
        best = min(best, _cylinder_depth_nb(w0x, w0y, w0z, dx, dy, dz, ux, uy, uz,
                                            half_length_m, radius_m))
    return best - link_radius_m
