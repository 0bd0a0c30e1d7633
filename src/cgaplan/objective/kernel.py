"""The fused compiled evaluation: FK (eq. 12), clearance (eq. 1–10), deviation,
penalty and fitness (eq. 13–19) in one pass over the population.

Same maths as :func:`cgaplan.objective.evaluate` (the reference it is tested
against, to 1e-12), laid out for speed:

* The robot's general chain (:class:`cgaplan.model.robot.SerialChain`, which D-H
  rows and URDF files are both turned into) is ``C_0 Rz(q_1) C_1 Rz(q_2) ... Rz(q_M) C_M``
  with constant ``C_k``, the base folded into ``C_0``.  A joint step is then one
  constant 3x4 product and a plane rotation, with no branching on how the robot
  was described; every chain point (frame origin, capsule end, tool point) is
  ``G_k v`` for the frame ``G_k`` just after joint ``k`` and a constant ``v``, and
  points before the first joint are constants.  A link joins any two chain
  points.
* Each thread works on a block of individuals and, per individual, on tiles of
  ``TILE`` knots held in small scratch rows (structure of arrays), so that every
  stage is a straight loop over knots that LLVM turns into SIMD code.
* sin and cos are a Cody–Waite reduction and the fdlibm minimax kernels, written
  so they vectorise (libm's scalar calls cost as much as all the rest together);
  they agree with libm to about one ulp.  Arguments beyond ``_TRIG_SAFE`` fall
  back to libm.
* A task that tracks the tool's orientation reads the frame ``G_M`` after the last
  joint once more: the tool rotation is ``G_M`` times the constant rotation of
  ``C_M T_tool``.  A position task skips that code, so its results are the ones
  the kernel gave before orientations existed, bit for bit.
* No ``fastmath``: contraction or reassociation would move results away from the
  reference.  The error model is numpy's, so a division carries no zero check
  that would stop vectorisation.

* A world without boxes (capsules, cylinders, planes, self pairs, an orientation
  task) passes ``None`` for them, and numba prunes their code before typing it: a
  scenario compiles only what it uses, the paper's spheres none of the rest.

Each individual is computed by one thread in a fixed order, so results do not
depend on the thread count (the threads: :mod:`cgaplan.model.threads`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from cgaplan.objective.reference import Evaluation
from cgaplan.model.threads import CLAIMED, DONE, fetch_add, run_shared, set_threads
from cgaplan.model.problem import Problem
from cgaplan.model.robot import Robot
from cgaplan.model.shapes import (Box, Capsule, Cylinder, Plane, capsule_box_distance_nb,
                                  capsule_capsule_distance_nb, capsule_cylinder_distance_nb,
                                  capsule_plane_distance_nb)

__all__ = ["FastEvaluator", "TILE", "compile_chain", "compile_orientation", "compile_tool_rotation",
           "set_threads", "shape_clearance_compiled"]

TILE = 128  # knots per scratch row: keeps a tile's working set in L1
EVAL_CHUNK = 8  # individuals a kernel thread claims at a time (:func:`.threads.run_shared`): tens of µs of work

# Cody–Waite split of pi/2 (fdlibm's pio2_1, pio2_1t): n * _PIO2_HI is exact for |n| < 2**20
_TWO_OVER_PI = 6.36619772367581382433e-01
_PIO2_HI = 1.57079632673412561417e+00
_PIO2_LO = 6.07710050650619224932e-11
_TRIG_SAFE = 1.0e5  # |x| beyond this: libm, where the two-part reduction loses bits
# fdlibm __kernel_sin / __kernel_cos minimax coefficients on [-pi/4, pi/4]
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11

_JIT: dict[str, Any] = dict(cache=True, error_model="numpy", nogil=True)


@njit(inline="always", **_JIT)
def _trig(curve, off, nt, trig, row):
    """cos and sin of one joint's angles ``curve + off`` on one tile, into ``trig`` rows ``row``, ``row + 1``.

    The offset is added first, as in the reference, so both round the same angle.  ``curve``
    is the tile's own view, indexed from 0: an index that LLVM cannot prove non-negative
    keeps numba's wraparound and turns the load into a gather.
    """
    n_big = 0
    for i in range(nt):
        x = curve[i] + off
        n_big += 0 if abs(x) <= _TRIG_SAFE else 1
        n = np.floor(x * _TWO_OVER_PI + 0.5)
        r = (x - n * _PIO2_HI) - n * _PIO2_LO
        z = r * r
        w = z * z
        v = z * r
        ps = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
        sr = r + v * (_S1 + z * ps)
        pc = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
        hz = 0.5 * z
        w1 = 1.0 - hz
        cr = w1 + (((1.0 - w1) - hz) + z * pc)
        q = n - 4.0 * np.floor(n * 0.25)  # quadrant, 0..3, kept in floating point
        odd = (q == 1.0) | (q == 3.0)
        s = cr if odd else sr
        c = sr if odd else cr
        trig[row, i] = -c if (q == 1.0) | (q == 2.0) else c
        trig[row + 1, i] = -s if q >= 2.0 else s
    if n_big:
        for i in range(nt):
            x = curve[i] + off
            trig[row, i] = math.cos(x)
            trig[row + 1, i] = math.sin(x)


# The running frame G lives in one flat scratch array with compile-time row offsets,
# which is what lets LLVM prove its in-place update free of overlap and vectorise it.
@njit(inline="always", **_JIT)
def _first_joint(nt, trig, g, K):
    """G_1 = K Rz(q_1), K = base C_0 constant."""
    for i in range(nt):
        c = trig[0, i]
        s = trig[1, i]
        g[0 * TILE + i] = K[0] * c + K[1] * s
        g[1 * TILE + i] = K[1] * c - K[0] * s
        g[2 * TILE + i] = K[2]
        g[3 * TILE + i] = K[3] * c + K[4] * s
        g[4 * TILE + i] = K[4] * c - K[3] * s
        g[5 * TILE + i] = K[5]
        g[6 * TILE + i] = K[6] * c + K[7] * s
        g[7 * TILE + i] = K[7] * c - K[6] * s
        g[8 * TILE + i] = K[8]
        g[9 * TILE + i] = K[9]
        g[10 * TILE + i] = K[10]
        g[11 * TILE + i] = K[11]


@njit(inline="always", **_JIT)
def _next_joint(nt, trig, row, g, C):
    """G_k = G_{k-1} C_{k-1} Rz(q_k), in place; ``g`` rows: R row-major, then p."""
    for i in range(nt):
        r00 = g[0 * TILE + i]; r01 = g[1 * TILE + i]; r02 = g[2 * TILE + i]
        r10 = g[3 * TILE + i]; r11 = g[4 * TILE + i]; r12 = g[5 * TILE + i]
        r20 = g[6 * TILE + i]; r21 = g[7 * TILE + i]; r22 = g[8 * TILE + i]
        h00 = r00 * C[0] + r01 * C[3] + r02 * C[6]
        h01 = r00 * C[1] + r01 * C[4] + r02 * C[7]
        h10 = r10 * C[0] + r11 * C[3] + r12 * C[6]
        h11 = r10 * C[1] + r11 * C[4] + r12 * C[7]
        h20 = r20 * C[0] + r21 * C[3] + r22 * C[6]
        h21 = r20 * C[1] + r21 * C[4] + r22 * C[7]
        g[9 * TILE + i] = r00 * C[9] + r01 * C[10] + r02 * C[11] + g[9 * TILE + i]
        g[10 * TILE + i] = r10 * C[9] + r11 * C[10] + r12 * C[11] + g[10 * TILE + i]
        g[11 * TILE + i] = r20 * C[9] + r21 * C[10] + r22 * C[11] + g[11 * TILE + i]
        g[2 * TILE + i] = r00 * C[2] + r01 * C[5] + r02 * C[8]
        g[5 * TILE + i] = r10 * C[2] + r11 * C[5] + r12 * C[8]
        g[8 * TILE + i] = r20 * C[2] + r21 * C[5] + r22 * C[8]
        c = trig[row, i]
        s = trig[row + 1, i]
        g[0 * TILE + i] = h00 * c + h01 * s
        g[1 * TILE + i] = h01 * c - h00 * s
        g[3 * TILE + i] = h10 * c + h11 * s
        g[4 * TILE + i] = h11 * c - h10 * s
        g[6 * TILE + i] = h20 * c + h21 * s
        g[7 * TILE + i] = h21 * c - h20 * s


@njit(inline="always", **_JIT)
def _point(nt, g, v0, v1, v2, pts, n):
    """Chain point ``n`` = G_k v on one tile, into ``pts`` rows ``3n .. 3n + 2``."""
    a = 3 * n
    for i in range(nt):
        pts[a, i] = g[0 * TILE + i] * v0 + g[1 * TILE + i] * v1 + g[2 * TILE + i] * v2 + g[9 * TILE + i]
        pts[a + 1, i] = g[3 * TILE + i] * v0 + g[4 * TILE + i] * v1 + g[5 * TILE + i] * v2 + g[10 * TILE + i]
        pts[a + 2, i] = g[6 * TILE + i] * v0 + g[7 * TILE + i] * v1 + g[8 * TILE + i] * v2 + g[11 * TILE + i]


@njit(inline="always", **_JIT)
def _deviation(nt, d, pts, row, e):
    """Add one tracked coordinate's share of E(i) (eq. 13) on one tile: ``e += |d - pts[row]|``."""
    for i in range(nt):
        e[i] += abs(d[i] - pts[row, i])


@njit(**_JIT)
def _tool_z(g, T, i):
    """The tool's z axis ``G_M T e_z`` at knot ``i`` of the tile."""
    z0 = g[0 * TILE + i] * T[2] + g[1 * TILE + i] * T[5] + g[2 * TILE + i] * T[8]
    z1 = g[3 * TILE + i] * T[2] + g[4 * TILE + i] * T[5] + g[5 * TILE + i] * T[8]
    z2 = g[6 * TILE + i] * T[2] + g[7 * TILE + i] * T[5] + g[8 * TILE + i] * T[8]
    return z0, z1, z2


@njit(**_JIT)
def _axis_error(nt, g, T, d, ang):
    """The tool's axis error on one tile into ``ang``: ``atan2(|z x d|, z . d)`` for the tool's
    z axis ``z = G_M T e_z`` against the desired unit axis ``d`` (3 rows)."""
    for i in range(nt):
        z0, z1, z2 = _tool_z(g, T, i)
        d0 = d[0, i]
        d1 = d[1, i]
        d2 = d[2, i]
        cx = z1 * d2 - z2 * d1
        cy = z2 * d0 - z0 * d2
        cz = z0 * d1 - z1 * d0
        ang[i] = math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), z0 * d0 + z1 * d1 + z2 * d2)


@njit(**_JIT)
def _pose_error(nt, g, T, d, ang):
    """The tool's rotation error on one tile into ``ang``: ``R = G_M T`` against the desired ``R_d``
    (``d``: 9 rows, row-major), the geodesic angle of ``M = R_d^T R``,
    ``atan2(|vee(M - M^T)| / 2, (trace M - 1) / 2)``."""
    for i in range(nt):
        g00 = g[0 * TILE + i]; g01 = g[1 * TILE + i]; g02 = g[2 * TILE + i]
        g10 = g[3 * TILE + i]; g11 = g[4 * TILE + i]; g12 = g[5 * TILE + i]
        g20 = g[6 * TILE + i]; g21 = g[7 * TILE + i]; g22 = g[8 * TILE + i]
        z0, z1, z2 = _tool_z(g, T, i)
        x0 = g00 * T[0] + g01 * T[3] + g02 * T[6]
        x1 = g10 * T[0] + g11 * T[3] + g12 * T[6]
        x2 = g20 * T[0] + g21 * T[3] + g22 * T[6]
        y0 = g00 * T[1] + g01 * T[4] + g02 * T[7]
        y1 = g10 * T[1] + g11 * T[4] + g12 * T[7]
        y2 = g20 * T[1] + g21 * T[4] + g22 * T[7]
        # M_jk = sum_a R_d[a, j] R[a, k]; R's columns are the tool axes x, y, z
        m00 = d[0, i] * x0 + d[3, i] * x1 + d[6, i] * x2
        m11 = d[1, i] * y0 + d[4, i] * y1 + d[7, i] * y2
        m22 = d[2, i] * z0 + d[5, i] * z1 + d[8, i] * z2
        m01 = d[0, i] * y0 + d[3, i] * y1 + d[6, i] * y2
        m10 = d[1, i] * x0 + d[4, i] * x1 + d[7, i] * x2
        m02 = d[0, i] * z0 + d[3, i] * z1 + d[6, i] * z2
        m20 = d[2, i] * x0 + d[5, i] * x1 + d[8, i] * x2
        m12 = d[1, i] * z0 + d[4, i] * z1 + d[7, i] * z2
        m21 = d[2, i] * y0 + d[5, i] * y1 + d[8, i] * y2
        wx = m21 - m12
        wy = m02 - m20
        wz = m10 - m01
        ang[i] = math.atan2(0.5 * math.sqrt(wx * wx + wy * wy + wz * wz), 0.5 * (m00 + m11 + m22 - 1.0))


@njit(inline="always", **_JIT)
def _link(nt, pts, p1, p2, lk):
    """The direction P2 - P1 of the link from chain point ``p1`` to ``p2`` and 1 / |P2 - P1|^2 (eq. 5),
    shared by every obstacle."""
    a = 3 * p1
    b = 3 * p2
    for i in range(nt):
        ux = pts[b, i] - pts[a, i]
        uy = pts[b + 1, i] - pts[a + 1, i]
        uz = pts[b + 2, i] - pts[a + 2, i]
        den = ux * ux + uy * uy + uz * uz
        lk[0, i] = ux
        lk[1, i] = uy
        lk[2, i] = uz
        lk[3, i] = 1.0 / den if den > 0.0 else 0.0  # degenerate link: t = 0, as the reference


@njit(inline="always", **_JIT)
def _clearance(nt, pts, p1, lk, cx, cy, cz, rad, km, kd):
    """Eq. 5–10 for the link from chain point ``p1`` (direction in ``lk``) and one obstacle:
    fold D_min and D_m into ``km``, ``kd``."""
    a = 3 * p1
    for i in range(nt):
        x1 = pts[a, i]
        y1 = pts[a + 1, i]
        z1 = pts[a + 2, i]
        ux = lk[0, i]
        uy = lk[1, i]
        uz = lk[2, i]
        num = -(ux * (x1 - cx) + uy * (y1 - cy) + uz * (z1 - cz))
        t1 = num * lk[3, i]
        t1 = 0.0 if t1 < 0.0 else (1.0 if t1 > 1.0 else t1)
        dx = x1 + ux * t1 - cx
        dy = y1 + uy * t1 - cy
        dz = z1 + uz * t1 - cz
        dm = math.sqrt(dx * dx + dy * dy + dz * dz)
        dmin = dm - rad
        km[i] = dmin if dmin < km[i] else km[i]
        kd[i] = dm if dm < kd[i] else kd[i]


# One function per shape kind, each called only when the world holds that kind (see
# _evaluate): a kind's distance code is compiled only for the scenarios that use it.
@njit(**_JIT)
def _boxes(nt, pts, p1, p2, r, boxes, km):
    """The link from chain point ``p1`` to ``p2`` (radius ``r``) against every box (rows of
    :meth:`packed` floats): fold the signed distances into ``km``."""
    a = 3 * p1
    b = 3 * p2
    for o in range(boxes.shape[0]):
        w = boxes[o]
        for i in range(nt):
            d = capsule_box_distance_nb(pts[a, i], pts[a + 1, i], pts[a + 2, i],
                                        pts[b, i], pts[b + 1, i], pts[b + 2, i], r,
                                        w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7], w[8],
                                        w[9], w[10], w[11], w[12], w[13], w[14])
            km[i] = d if d < km[i] else km[i]


@njit(**_JIT)
def _capsules(nt, pts, p1, p2, r, capsules, km):
    """As :func:`_boxes`, for the capsules."""
    a = 3 * p1
    b = 3 * p2
    for o in range(capsules.shape[0]):
        w = capsules[o]
        for i in range(nt):
            d = capsule_capsule_distance_nb(pts[a, i], pts[a + 1, i], pts[a + 2, i],
                                            pts[b, i], pts[b + 1, i], pts[b + 2, i], r,
                                            w[0], w[1], w[2], w[3], w[4], w[5], w[6])
            km[i] = d if d < km[i] else km[i]


@njit(**_JIT)
def _cylinders(nt, pts, p1, p2, r, cylinders, km):
    """As :func:`_boxes`, for the cylinders."""
    a = 3 * p1
    b = 3 * p2
    for o in range(cylinders.shape[0]):
        w = cylinders[o]
        for i in range(nt):
            d = capsule_cylinder_distance_nb(pts[a, i], pts[a + 1, i], pts[a + 2, i],
                                             pts[b, i], pts[b + 1, i], pts[b + 2, i], r,
                                             w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7])
            km[i] = d if d < km[i] else km[i]


@njit(**_JIT)
def _planes(nt, pts, p1, p2, r, planes, km):
    """As :func:`_boxes`, for the planes."""
    a = 3 * p1
    b = 3 * p2
    for o in range(planes.shape[0]):
        w = planes[o]
        for i in range(nt):
            d = capsule_plane_distance_nb(pts[a, i], pts[a + 1, i], pts[a + 2, i],
                                          pts[b, i], pts[b + 1, i], pts[b + 2, i], r,
                                          w[0], w[1], w[2], w[3], w[4], w[5])
            km[i] = d if d < km[i] else km[i]


FOLDS = {Box: _boxes, Capsule: _capsules, Cylinder: _cylinders, Plane: _planes}


def shape_clearance_compiled(problem: Problem, points: np.ndarray) -> np.ndarray:
    """:func:`~cgaplan.objective.reference.shape_clearance` from the evaluation's own compiled
    folds: signed distance of every link capsule to every search shape, ``(..., L, n_shapes)``,
    from chain points ``(..., n_points, 3)``.

    The certified swept check and the redundancy stage ask for thousands of capsules at once,
    at bisection points and self-motion samples the fused evaluation does not take; the
    reference's vectorised candidate searches for boxes and cylinders cost milliseconds a call
    there.  Each fold is given one shape at a time on a fresh ``inf`` column, so it returns that
    shape's distance (tested equal to the reference, which stays the oracle).

    >>> from cgaplan.model.robot import planar_2r
    >>> pr = Problem("f", planar_2r(link_radius=0.1), np.zeros((1, 3)), (0,), np.zeros((0, 3)), [],
    ...              shapes=(Plane([0, 0, -0.5], [0, 0, 1]),))
    >>> shape_clearance_compiled(pr, np.array([[0.0, 0, 0], [1, 0, 0], [1, 0, 0]])).round(12).tolist()
    [[0.4], [0.4]]
    """
    ends = problem.robot.chain.link_ends
    points = np.asarray(points, dtype=float)
    lead, n_points = points.shape[:-2], points.shape[-2]
    # the kernel's layout: row 3 n + c holds coordinate c of chain point n, one column per configuration
    pts = np.ascontiguousarray(points.reshape(-1, 3 * n_points).T)
    nt = pts.shape[1]
    radii = np.broadcast_to(np.asarray(problem.link_radii, dtype=float), (len(ends),))
    shapes = problem.search_shapes
    out = np.empty((nt, len(ends), len(shapes)))
    column = np.empty(nt)
    for j, shape in enumerate(shapes):
        row = np.asarray([shape.packed()], dtype=float)
        fold = FOLDS[type(shape)]
        for link, (a, b) in enumerate(ends):
            column.fill(np.inf)
            fold(nt, pts, int(a), int(b), float(radii[link]), row, column)
            out[:, link, j] = column
    return out.reshape(lead + (len(ends), len(shapes)))


@njit(**_JIT)
def _self_pair(nt, pts, a1, a2, b1, b2, radii, km):
    """Two link capsules, chain points ``a1 a2`` and ``b1 b2``, radii summed in ``radii``:
    fold their signed distance into ``km``."""
    a = 3 * a1
    b = 3 * a2
    c = 3 * b1
    e = 3 * b2
    for i in range(nt):
        d = capsule_capsule_distance_nb(pts[a, i], pts[a + 1, i], pts[a + 2, i],
                                        pts[b, i], pts[b + 1, i], pts[b + 2, i], radii,
                                        pts[c, i], pts[c + 1, i], pts[c + 2, i],
                                        pts[e, i], pts[e + 1, i], pts[e + 2, i], 0.0)
        km[i] = d if d < km[i] else km[i]


@njit(**_JIT)
def _evaluate(state, n_rows, chunk, pop, offsets, K, C, pt_joint, pt_v, link_ends, des, task_idx, centres,
              obs_r, link_r, boxes, capsules, cylinders, planes, pairs,
              eps, p_min, w_d, w_nc, rot_des, axis_des, T, o_scale,
              fit, tot, maxdev, pen, dmin_all, dmin_pt, ncol, dc_all, dc_pt, e_pt, c_pt, o_pt, o_max):
    """The population's individuals, ``chunk`` at a time as this kernel thread claims them
    (:func:`cgaplan.model.threads.run_shared`); returns the count it saw done on leaving.

    A world without boxes (capsules, cylinders, planes, self pairs) passes ``None`` for
    them, and an untracked orientation ``None`` for ``rot_des`` and ``axis_des``: numba
    prunes the branches on ``is not None`` before typing, so a scenario compiles (and
    caches) only the code its features need, and a position task with spheres, the
    paper's, compiles none of the rest.
    """
    n_j, n_k = pop.shape[1], pop.shape[2]
    n_pts = pt_joint.shape[0]
    n_obs = centres.shape[0]
    n_links = link_ends.shape[0]
    n_task = task_idx.shape[0]
    last = n_pts - 1
    oriented = rot_des is not None or axis_des is not None
    trig = np.empty((2 * n_j, TILE))
    g = np.empty(12 * TILE)
    pts = np.empty((3 * n_pts, TILE))
    lk = np.empty((4, TILE))
    kd = np.empty(TILE)
    ang = np.empty(TILE)
    # points before the first joint do not move: written once per call
    for n in range(n_pts):
        if pt_joint[n] == 0:
            for ax in range(3):
                for i in range(TILE):
                    pts[3 * n + ax, i] = pt_v[n, ax]
    while True:
        lo = fetch_add(state, CLAIMED, chunk)  # the next rows no thread has claimed
        if lo >= n_rows:
            break
        hi = min(lo + chunk, n_rows)
        for p in range(lo, hi):
            e_sum = 0.0
            e_max = 0.0
            dmin_best = np.inf
            dmin_best_i = 0
            dc_best = np.inf
            dc_best_i = 0
            n_col = 0
            pos_max = 0.0
            o_best = 0.0
            for i0 in range(0, n_k, TILE):
                nt = min(TILE, n_k - i0)
                for k in range(n_j):
                    _trig(pop[p, k, i0:i0 + nt], offsets[k], nt, trig, 2 * k)
                # FK (eq. 12) joint by joint, each chain point as soon as its frame is known
                _first_joint(nt, trig, g, K)
                n = 0
                while n < n_pts and pt_joint[n] <= 1:
                    if pt_joint[n] == 1:
                        _point(nt, g, pt_v[n, 0], pt_v[n, 1], pt_v[n, 2], pts, n)
                    n += 1
                for k in range(1, n_j):
                    _next_joint(nt, trig, 2 * k, g, C[k])
                    while n < n_pts and pt_joint[n] == k + 1:
                        _point(nt, g, pt_v[n, 0], pt_v[n, 1], pt_v[n, 2], pts, n)
                        n += 1
                # E(i) and the per-knot clearance go straight into the output rows
                e = e_pt[p, i0:i0 + nt]
                km = c_pt[p, i0:i0 + nt]
                for i in range(nt):
                    e[i] = 0.0
                    km[i] = np.inf
                    kd[i] = np.inf
                for t in range(n_task):
                    _deviation(nt, des[t, i0:i0 + nt], pts, 3 * last + task_idx[t], e)
                if oriented:
                    # E(i) = position deviation + scale * angle; the position part's largest is
                    # max_deviation, as the reference reports it
                    if rot_des is not None:
                        _pose_error(nt, g, T, rot_des[:, i0:i0 + nt], ang)
                    if axis_des is not None:
                        _axis_error(nt, g, T, axis_des[:, i0:i0 + nt], ang)
                    o = o_pt[p, i0:i0 + nt]
                    for i in range(nt):
                        if e[i] > pos_max:
                            pos_max = e[i]
                        if ang[i] > o_best:
                            o_best = ang[i]
                        o[i] = ang[i]
                        e[i] += o_scale * ang[i]
                for l in range(n_links):
                    p1 = link_ends[l, 0]
                    _link(nt, pts, p1, link_ends[l, 1], lk)
                    for o in range(n_obs):
                        _clearance(nt, pts, p1, lk, centres[o, 0], centres[o, 1], centres[o, 2],
                                   link_r[l] + obs_r[o], km, kd)
                    p2 = link_ends[l, 1]
                    if boxes is not None:
                        _boxes(nt, pts, p1, p2, link_r[l], boxes, km)
                    if capsules is not None:
                        _capsules(nt, pts, p1, p2, link_r[l], capsules, km)
                    if cylinders is not None:
                        _cylinders(nt, pts, p1, p2, link_r[l], cylinders, km)
                    if planes is not None:
                        _planes(nt, pts, p1, p2, link_r[l], planes, km)
                if pairs is not None:
                    for s in range(pairs.shape[0]):
                        la = pairs[s, 0]
                        lb = pairs[s, 1]
                        _self_pair(nt, pts, link_ends[la, 0], link_ends[la, 1], link_ends[lb, 0],
                                   link_ends[lb, 1], link_r[la] + link_r[lb], km)
                # eq. 14 and the D_minAll / N_col statistics of eq. 16-18
                for i in range(nt):
                    ei = e[i]
                    e_sum += ei
                    if ei > e_max:
                        e_max = ei
                    m = km[i]
                    if m < dmin_best:
                        dmin_best = m
                        dmin_best_i = i0 + i
                    if kd[i] < dc_best:
                        dc_best = kd[i]
                        dc_best_i = i0 + i
                    if m <= 0.0:
                        n_col += 1
            # eq. 15-19
            if dmin_best >= eps:
                pp = 0.0
            else:
                pp = p_min + w_d * (eps - dmin_best) / eps + w_nc * n_col / n_k
            tot[p] = e_sum
            maxdev[p] = pos_max if oriented else e_max
            o_max[p] = o_best
            pen[p] = pp
            fit[p] = 1.0 / (1.0 + e_sum + pp)
            dmin_all[p] = dmin_best
            dmin_pt[p] = dmin_best_i
            ncol[p] = n_col
            dc_all[p] = dc_best
            dc_pt[p] = dc_best_i
        fetch_add(state, DONE, hi - lo)
    return fetch_add(state, DONE, 0)


def compile_chain(robot: Robot):
    """The robot's chain as joint steps: ``(K, C, pt_joint, pt_v, link_ends)``.

    ``K`` (12,) is ``C_0`` (base included); ``C[k]`` (M, 12) the constant between joints
    ``k`` and ``k + 1`` (``C[0]`` unused); each as R row-major then p.  Chain point ``n``
    is ``G_{pt_joint[n]} pt_v[n]``, a constant world point when ``pt_joint[n] == 0``;
    link ``l`` joins chain points ``link_ends[l]``.
    """
    chain = robot.chain
    consts = chain.constants_array()
    flat = np.concatenate([consts[:-1, :3, :3].reshape(-1, 9), consts[:-1, :3, 3]], axis=1)
    return (np.ascontiguousarray(flat[0]), np.ascontiguousarray(flat), chain.point_joints,
            np.ascontiguousarray(chain.point_vectors_m), np.ascontiguousarray(chain.link_ends))


def compile_tool_rotation(robot: Robot) -> np.ndarray:
    """The constant rotation from the frame after the last joint to the tool, ``(C_M T_tool)`` row-major (9,).

    The tool rotation is then ``G_M`` times it, as in :func:`cgaplan.model.kinematics.tool_frame`.
    """
    chain = robot.chain
    return np.ascontiguousarray((chain.constants_array()[-1] @ chain.tool_array())[:3, :3].reshape(9))


def compile_orientation(problem: Problem) -> tuple[int, np.ndarray]:
    """The orientation task in kernel layout: ``(kind, desired)``.

    ``kind`` 0 (position only), 1 (pose) or 2 (axis); ``desired`` one row per entry of
    the desired rotation (row-major, 9 rows) or axis (3 rows), a column per knot, and
    no rows for a position task.
    """
    task = problem.orientation
    if task.rotations is not None:
        return 1, np.ascontiguousarray(task.rotations.reshape(-1, 9).T)
    if task.axes is not None:
        return 2, np.ascontiguousarray(task.axes.T)
    return 0, np.zeros((0, problem.n_knots))


def _present(rows: np.ndarray) -> np.ndarray | None:
    """``rows`` in kernel layout, or None when there are none (the kernel then compiles without them)."""
    return np.ascontiguousarray(rows) if rows.shape[0] else None


class FastEvaluator:
    """Holds a problem's arrays in kernel layout; call it on a population ``(N_p, M, N_k)``."""

    def __init__(self, problem: Problem):
        robot = problem.robot
        self.problem = problem
        self.K, self.C, self.pt_joint, self.pt_v, self.link_ends = compile_chain(robot)
        self.offsets = np.array(robot.chain.offsets_rad, dtype=float)
        self.des = np.ascontiguousarray(problem.desired_task.T)
        self.task_idx = np.ascontiguousarray(problem.task_index)
        self.centres = np.ascontiguousarray(problem.obstacle_centres, dtype=float)
        self.obs_r = np.ascontiguousarray(problem.obstacle_radii, dtype=float)
        self.link_r = np.ascontiguousarray(problem.link_radii, dtype=float)
        if self.link_r.shape[0] != self.link_ends.shape[0]:
            raise ValueError("link_radius: one radius per link is needed")
        # the world beyond the spheres, one packed row per shape (the meshes' cover boxes with the
        # boxes); a kind the world lacks is None, which compiles the kernel without its code
        self.boxes = _present(problem.box_params)
        self.capsules = _present(problem.capsule_params)
        self.cylinders = _present(problem.cylinder_params)
        self.planes = _present(problem.plane_params)
        self.pairs = _present(np.ascontiguousarray(problem.self_pairs))
        self.w = problem.penalty
        self.n_joints = robot.n_joints
        self.kind, self.odes = compile_orientation(problem)
        self.tool_rot = compile_tool_rotation(robot)
        self.o_scale = float(problem.orientation_scale_m_per_rad)

    def __call__(self, population: np.ndarray) -> Evaluation:
        pop = np.ascontiguousarray(population, dtype=float)
        n_p, m, n_k = pop.shape
        if m != self.n_joints or n_k != self.des.shape[1]:
            raise ValueError(f"population: shape {pop.shape} does not match "
                             f"(N_p, {self.n_joints}, {self.des.shape[1]})")
        f = [np.empty(n_p) for _ in range(6)]
        ints = [np.empty(n_p, dtype=np.int64) for _ in range(3)]
        e_pt = np.empty((n_p, n_k))
        c_pt = np.empty((n_p, n_k))
        # a position task leaves the orientation rows to these zeros
        o_pt = np.zeros((n_p, n_k))
        o_max = np.zeros(n_p)
        pr, w = self.problem, self.w
        run_shared(_evaluate, n_p, EVAL_CHUNK, pop, self.offsets, self.K, self.C, self.pt_joint, self.pt_v,
                   self.link_ends, self.des, self.task_idx, self.centres, self.obs_r, self.link_r,
                   self.boxes, self.capsules, self.cylinders, self.planes, self.pairs,
                   float(pr.safety_distance), float(w.p_min), float(w.w_dmin), float(w.w_nc),
                   self.odes if self.kind == 1 else None, self.odes if self.kind == 2 else None,
                   self.tool_rot, self.o_scale,
                   f[0], f[1], f[2], f[3], f[4], ints[0], ints[1], f[5], ints[2], e_pt, c_pt, o_pt, o_max)
        tracked = pr.orientation.tracked
        return Evaluation(fitness=f[0], total_deviation=f[1], max_deviation=f[2], penalty=f[3],
                          dmin_all=f[4], dmin_point=ints[0], n_col=ints[1], dcentre_all=f[5],
                          dcentre_point=ints[2], point_deviation=e_pt, knot_clearance=c_pt,
                          orientation_error=o_pt, max_orientation_error=o_max,
                          orientation_tolerance_rad=pr.orientation.tolerance_rad if tracked else None)
