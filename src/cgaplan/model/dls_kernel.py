"""Chained IK compiled: each start followed along the task by damped least squares on FK, one at a time.

The same maths as :func:`cgaplan.cga.continuation.follow` and its Levenberg–Marquardt
loop :func:`cgaplan.cga.continuation.converge` (their numpy references, which tests hold
this equal to), laid out for a few hundred small problems: numpy spends microseconds of
call overhead on each 4x4 product of a stack of a few dozen joint vectors, which made
chained IK most of a seeded run's time.  Here each start runs its whole path in
registers and small scratch arrays:

* FK is the general chain ``C_0 Rz(q_1 + o_1) C_1 ... Rz(q_M + o_M) C_M T_tool``
  (:func:`cgaplan.model.kinematics.tool_frame`), a 3x4 product per joint, the same bits;
* the residual is :func:`cgaplan.model.dls.knot_residual`: the tracked
  coordinates, then ``-scale`` times the orientation residual (a pose's rotation
  vector of ``R R_d^T``, an axis's ``B (z x a)`` in the normal basis ``B`` given per knot);
* its Jacobian is the analytic one (:func:`cgaplan.model.dls.analytic_jacobian`), from
  the joint frames' axes and origins of the same FK call; a refused step's Jacobian is
  never computed (the reference computes and drops it);
* the step is ``J^T (J J^T + lambda^2 I)^-1 r`` by Gaussian elimination with
  partial pivoting, with the joints that sit on a limit and would step past it
  left out (:func:`cgaplan.cga.continuation.limited_step`).

Results agree with the reference to rounding (a few ulps per step), not to the bit:
numpy's stacked products and LAPACK's solve order their sums differently.  Each
joint vector is independent of the others, so a caller may split the rows over
threads (``nogil``) without changing any result.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from cgaplan.model.problem import Problem
from cgaplan.model.task import normal_basis
from cgaplan.model.threads import CLAIMED, DONE, fetch_add

__all__ = ["FOLLOW_CHUNK", "PROJECT_CHUNK", "FollowArrays", "follow_rows", "project_rows"]

_JIT: dict[str, Any] = dict(cache=True, error_model="numpy", nogil=True)
# rows a kernel thread claims at a time (:func:`cgaplan.model.threads.run_rows`): a start followed
# along the whole task is many knots' work, a projection a few steps at one knot
FOLLOW_CHUNK = 2
PROJECT_CHUNK = 16
_SMALL_ANGLE_RAD = 1e-4  # as cgaplan.model.task.rotation_vector: t / sin(t) by its series below it


@njit(**_JIT)
def _tool_frame(q, consts, offsets, tool_end, g, z, o):
    """The tool frame of joint vector ``q`` into ``g`` (3, 4: R, then p), and each joint frame
    ``G_k``'s z axis and origin into ``z``, ``o`` (M, 3) (the analytic Jacobian's axes).

    The running frame lives in twelve scalars, which stay in registers (a third faster than
    a scratch array, the same products in the same order)."""
    m = q.shape[0]
    c0 = consts[0]
    r00, r01, r02, p0 = c0[0, 0], c0[0, 1], c0[0, 2], c0[0, 3]
    r10, r11, r12, p1 = c0[1, 0], c0[1, 1], c0[1, 2], c0[1, 3]
    r20, r21, r22, p2 = c0[2, 0], c0[2, 1], c0[2, 2], c0[2, 3]
    for k in range(m):
        if k:  # G <- G C_k (C_k's last row is 0 0 0 1)
            c = consts[k]
            a00 = r00 * c[0, 0] + r01 * c[1, 0] + r02 * c[2, 0]
            a01 = r00 * c[0, 1] + r01 * c[1, 1] + r02 * c[2, 1]
            a02 = r00 * c[0, 2] + r01 * c[1, 2] + r02 * c[2, 2]
            p0 = r00 * c[0, 3] + r01 * c[1, 3] + r02 * c[2, 3] + p0
            a10 = r10 * c[0, 0] + r11 * c[1, 0] + r12 * c[2, 0]
            a11 = r10 * c[0, 1] + r11 * c[1, 1] + r12 * c[2, 1]
            a12 = r10 * c[0, 2] + r11 * c[1, 2] + r12 * c[2, 2]
            p1 = r10 * c[0, 3] + r11 * c[1, 3] + r12 * c[2, 3] + p1
            a20 = r20 * c[0, 0] + r21 * c[1, 0] + r22 * c[2, 0]
            a21 = r20 * c[0, 1] + r21 * c[1, 1] + r22 * c[2, 1]
            a22 = r20 * c[0, 2] + r21 * c[1, 2] + r22 * c[2, 2]
            p2 = r20 * c[0, 3] + r21 * c[1, 3] + r22 * c[2, 3] + p2
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = a00, a01, a02, a10, a11, a12, a20, a21, a22
        angle = q[k] + offsets[k]
        cs = math.cos(angle)
        sn = math.sin(angle)
        r00, r01 = r00 * cs + r01 * sn, r01 * cs - r00 * sn  # G <- G Rz(angle)
        r10, r11 = r10 * cs + r11 * sn, r11 * cs - r10 * sn
        r20, r21 = r20 * cs + r21 * sn, r21 * cs - r20 * sn
        z[k, 0] = r02
        z[k, 1] = r12
        z[k, 2] = r22
        o[k, 0] = p0
        o[k, 1] = p1
        o[k, 2] = p2
    t = tool_end
    for j in range(4):
        g[0, j] = r00 * t[0, j] + r01 * t[1, j] + r02 * t[2, j]
        g[1, j] = r10 * t[0, j] + r11 * t[1, j] + r12 * t[2, j]
        g[2, j] = r20 * t[0, j] + r21 * t[1, j] + r22 * t[2, j]
    g[0, 3] += p0
    g[1, 3] += p1
    g[2, 3] += p2


@njit(**_JIT)
def _rotation_vector(r00, r01, r02, r10, r11, r12, r20, r21, r22, out, at):
    """``cgaplan.model.task.rotation_vector`` of one rotation, into ``out[at:at + 3]``."""
    sx = 0.5 * (r21 - r12)
    sy = 0.5 * (r02 - r20)
    sz = 0.5 * (r10 - r01)
    sin_t = math.sqrt(sx * sx + sy * sy + sz * sz)
    cos_t = 0.5 * (r00 + r11 + r22 - 1.0)
    t = math.atan2(sin_t, cos_t)
    if cos_t >= 0.0:
        ratio = 1.0 + t * t / 6.0 if t < _SMALL_ANGLE_RAD else t / sin_t
        out[at] = sx * ratio
        out[at + 1] = sy * ratio
        out[at + 2] = sz * ratio
        return
    # the symmetric part (R + R^T) / 2 - cos(t) I, its column of the largest diagonal entry
    d0 = r00 - cos_t
    d1 = r11 - cos_t
    d2 = r22 - cos_t
    if d0 >= d1 and d0 >= d2:
        c0, c1, c2 = d0, 0.5 * (r10 + r01), 0.5 * (r20 + r02)
    elif d1 >= d2:
        c0, c1, c2 = 0.5 * (r01 + r10), d1, 0.5 * (r21 + r12)
    else:
        c0, c1, c2 = 0.5 * (r02 + r20), 0.5 * (r12 + r21), d2
    n = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    u0, u1, u2 = c0 / n, c1 / n, c2 / n
    sign = -1.0 if u0 * sx + u1 * sy + u2 * sz < 0.0 else 1.0
    out[at] = u0 * (sign * t)
    out[at + 1] = u1 * (sign * t)
    out[at + 2] = u2 * (sign * t)


@njit(**_JIT)
def _residual(g, knot, task_idx, desired, rotations, axes, basis, scale, r, phi):
    """``desired - generated`` at ``knot`` for the tool frame ``g`` into ``r`` (D,), as
    :func:`cgaplan.model.dls.knot_residual`; returns its L1 norm.  A pose's rotation vector
    of ``R R_d^T`` also into ``phi`` (3,).  ``rotations`` (a pose) or ``axes`` and ``basis``
    (an axis) are None where the task has none: numba then compiles without their code."""
    n = task_idx.shape[0]
    for i in range(n):
        r[i] = desired[knot, i] - g[task_idx[i], 3]
    if rotations is not None:  # pose: the rotation vector of R R_d^T
        d = rotations[knot]
        _rotation_vector(g[0, 0] * d[0, 0] + g[0, 1] * d[0, 1] + g[0, 2] * d[0, 2],
                         g[0, 0] * d[1, 0] + g[0, 1] * d[1, 1] + g[0, 2] * d[1, 2],
                         g[0, 0] * d[2, 0] + g[0, 1] * d[2, 1] + g[0, 2] * d[2, 2],
                         g[1, 0] * d[0, 0] + g[1, 1] * d[0, 1] + g[1, 2] * d[0, 2],
                         g[1, 0] * d[1, 0] + g[1, 1] * d[1, 1] + g[1, 2] * d[1, 2],
                         g[1, 0] * d[2, 0] + g[1, 1] * d[2, 1] + g[1, 2] * d[2, 2],
                         g[2, 0] * d[0, 0] + g[2, 1] * d[0, 1] + g[2, 2] * d[0, 2],
                         g[2, 0] * d[1, 0] + g[2, 1] * d[1, 1] + g[2, 2] * d[1, 2],
                         g[2, 0] * d[2, 0] + g[2, 1] * d[2, 1] + g[2, 2] * d[2, 2], phi, 0)
        for i in range(3):
            r[n + i] = -scale * phi[i]
    elif axes is not None:  # axis: B (z x a), z the tool's axis
        a0, a1, a2 = axes[knot, 0], axes[knot, 1], axes[knot, 2]
        z0, z1, z2 = g[0, 2], g[1, 2], g[2, 2]
        c0 = z1 * a2 - z2 * a1
        c1 = z2 * a0 - z0 * a2
        c2 = z0 * a1 - z1 * a0
        for i in range(2):
            b = basis[knot, i]
            r[n + i] = -scale * (b[0] * c0 + b[1] * c1 + b[2] * c2)
    err = 0.0
    for i in range(r.shape[0]):
        err += abs(r[i])
    return err


@njit(**_JIT)
def _jacobian(g, z, o, knot, task_idx, pose, axes, basis, scale, phi, jac):
    """``-dr/dq`` (D, M) from the frames of one FK call into ``jac``, as
    :func:`cgaplan.model.dls.analytic_jacobian`: joint ``k`` moves the tool point by
    ``z_k x (p - o_k)`` and turns the tool at ``z_k``; ``pose``: the task is a pose."""
    m = z.shape[0]
    n = task_idx.shape[0]
    for k in range(m):
        zx, zy, zz = z[k, 0], z[k, 1], z[k, 2]
        dx = g[0, 3] - o[k, 0]
        dy = g[1, 3] - o[k, 1]
        dz = g[2, 3] - o[k, 2]
        v0 = zy * dz - zz * dy
        v1 = zz * dx - zx * dz
        v2 = zx * dy - zy * dx
        for i in range(n):
            t = task_idx[i]
            jac[i, k] = v0 if t == 0 else (v1 if t == 1 else v2)
        if pose:  # the inverse left Jacobian of the rotation vector phi times z_k
            p0, p1, p2 = phi[0], phi[1], phi[2]
            t = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
            if t < _SMALL_ANGLE_RAD:
                coef = 1.0 / 12.0 + t * t / 720.0
            else:
                coef = 1.0 / (t * t) - (1.0 + math.cos(t)) / (2.0 * t * math.sin(t))
            c0 = p1 * zz - p2 * zy  # phi x z_k
            c1 = p2 * zx - p0 * zz
            c2 = p0 * zy - p1 * zx
            e0 = p1 * c2 - p2 * c1  # phi x (phi x z_k)
            e1 = p2 * c0 - p0 * c2
            e2 = p0 * c1 - p1 * c0
            jac[n, k] = scale * (zx - 0.5 * c0 + coef * e0)
            jac[n + 1, k] = scale * (zy - 0.5 * c1 + coef * e1)
            jac[n + 2, k] = scale * (zz - 0.5 * c2 + coef * e2)
        elif axes is not None:  # B ((z_k x z) x a), z the tool's axis
            tx, ty, tz = g[0, 2], g[1, 2], g[2, 2]
            w0 = zy * tz - zz * ty
            w1 = zz * tx - zx * tz
            w2 = zx * ty - zy * tx
            a0, a1, a2 = axes[knot, 0], axes[knot, 1], axes[knot, 2]
            c0 = w1 * a2 - w2 * a1
            c1 = w2 * a0 - w0 * a2
            c2 = w0 * a1 - w1 * a0
            for i in range(2):
                b = basis[knot, i]
                jac[n + i, k] = scale * (b[0] * c0 + b[1] * c1 + b[2] * c2)


@njit(**_JIT)
def _damped_step(jac, r, lam, blocked, a, y, out):
    """``J^T (J J^T + lam^2 I)^-1 r`` into ``out`` (M,), the columns of ``blocked`` joints left out."""
    d_n, m = jac.shape
    for i in range(d_n):
        for j in range(d_n):
            s = 0.0
            for k in range(m):
                if not blocked[k]:
                    s += jac[i, k] * jac[j, k]
            a[i, j] = s
        a[i, i] += lam * lam
        y[i] = r[i]
    # Gaussian elimination with partial pivoting, then back substitution
    for c in range(d_n):
        p = c
        for i in range(c + 1, d_n):
            if abs(a[i, c]) > abs(a[p, c]):
                p = i
        if p != c:
            for j in range(d_n):
                t = a[c, j]
                a[c, j] = a[p, j]
                a[p, j] = t
            t = y[c]
            y[c] = y[p]
            y[p] = t
        if a[c, c] == 0.0:  # singular to the last bit (lambda at its floor, joints left out): no step
            for k in range(m):
                out[k] = np.nan
            return
        for i in range(c + 1, d_n):
            f = a[i, c] / a[c, c]
            for j in range(c, d_n):
                a[i, j] -= f * a[c, j]
            y[i] -= f * y[c]
    for i in range(d_n - 1, -1, -1):
        s = y[i]
        for j in range(i + 1, d_n):
            s -= a[i, j] * y[j]
        y[i] = s / a[i, i]
    for k in range(m):
        s = 0.0
        if not blocked[k]:
            for i in range(d_n):
                s += jac[i, k] * y[i]
        out[k] = s


@njit(**_JIT)
def _into_limits(x, lo, hi):
    """:func:`cgaplan.model.robot.into_limits` of one joint vector, in place."""
    for k in range(x.shape[0]):
        if not (x[k] >= lo[k] and x[k] <= hi[k]):
            turned = lo[k] + (x[k] - lo[k]) % (2.0 * np.pi)
            if turned <= hi[k]:
                x[k] = turned


_FIRST, _COARSE, _BETWEEN = 0, 1, 2  # what a start's next convergence is for


@njit(**_JIT)
def follow_rows(state, n_rows, chunk, q_start, coarse, max_step, first_iterations, next_iterations, precision,
                lim_lo, lim_hi, damping, task, path, count):
    """Chained IK from the rows of ``q_start`` (n, M), ``chunk`` at a time as this kernel thread
    claims them (:func:`cgaplan.model.threads.run_rows`; returns the count it saw done), as
    :func:`cgaplan.cga.continuation.follow` does it for each start (its numpy reference), into
    ``path`` (n, M, N_k) and ``count`` (n,): knot 0 converged free of the limits and turned into
    them, the ``coarse`` knots in turn from the secant prediction, those between from the
    interpolation of their neighbours; the path holds its last knot followed from the first
    that fails (does not converge, or steps more than ``max_step``).

    Every convergence, whatever it is for, runs through the one Levenberg–Marquardt loop
    below (:func:`cgaplan.cga.continuation.converge`'s, with the analytic Jacobian): a
    function holding it would take two dozen arrays, and passing them (each
    reference-counted) cost more than a knot's work.  ``damping`` is (start, floor, ceiling),
    ``task`` the problem's arrays (:attr:`FollowArrays.task`)."""
    consts, offsets, tool_end, task_idx, desired, rotations, axes, basis, scale = task
    damping_start, damping_lo, damping_hi = damping
    pose = rotations is not None
    m = q_start.shape[1]
    n_k = path.shape[2]
    n_c = coarse.shape[0]
    n_d = task_idx.shape[0] + (3 if pose else (2 if axes is not None else 0))
    g = np.empty((3, 4))
    z = np.empty((m, 3))
    o = np.empty((m, 3))
    r = np.empty(n_d)
    r_t = np.empty(n_d)
    phi = np.empty(3)
    jac = np.empty((n_d, m))
    a = np.empty((n_d, n_d))
    y = np.empty(n_d)
    dq = np.empty(m)
    trial = np.empty(m)
    blocked = np.zeros(m, dtype=np.bool_)
    unblocked = np.zeros(m, dtype=np.bool_)
    free_lo = np.full(m, -np.inf)
    free_hi = np.full(m, np.inf)
    x = np.empty(m)
    prev = np.empty(m)
    before = np.empty(m)
    at = np.empty((m, n_c))
    on = np.zeros(n_k, dtype=np.bool_)
    is_coarse = np.zeros(n_k, dtype=np.bool_)
    for j in range(n_c):
        is_coarse[coarse[j]] = True
    while True:
        r0 = fetch_add(state, CLAIMED, chunk)  # the next rows no thread has claimed
        if r0 >= n_rows:
            break
        r1 = min(r0 + chunk, n_rows)
        for row in range(r0, r1):
            stage = _FIRST
            knot = coarse[0]  # knot 0, typed as every other knot is (a literal 0 would compile the helpers twice)
            j = 0
            ok = False
            reached = 0
            interpolated = False  # the knots between filled in from the coarse ones
            for k in range(m):
                x[k] = q_start[row, k]
            while True:
                # -- converge x onto the task at knot: the reference's loop for one row --
                if stage == _FIRST:
                    lo, hi, iterations = free_lo, free_hi, first_iterations
                else:
                    lo, hi, iterations = lim_lo, lim_hi, next_iterations
                for k in range(m):
                    x[k] = min(max(x[k], lo[k]), hi[k])
                _tool_frame(x, consts, offsets, tool_end, g, z, o)
                err = _residual(g, knot, task_idx, desired, rotations, axes, basis, scale, r, phi)
                _jacobian(g, z, o, knot, task_idx, pose, axes, basis, scale, phi, jac)
                lam = damping_start
                for _ in range(iterations):
                    if not err > precision:
                        break
                    _damped_step(jac, r, lam, unblocked, a, y, dq)
                    any_blocked = False
                    for k in range(m):  # a NaN step blocks nothing, as in the reference
                        blocked[k] = (x[k] <= lo[k] and dq[k] < 0.0) or (x[k] >= hi[k] and dq[k] > 0.0)
                        any_blocked |= blocked[k]
                    if any_blocked:
                        _damped_step(jac, r, lam, blocked, a, y, dq)
                    if dq[0] != dq[0]:  # NaN (all of it: a singular system): the reference's NaN residual, never kept
                        lam = min(max(lam * 10.0, damping_lo), damping_hi)
                        continue
                    for k in range(m):
                        trial[k] = min(max(x[k] + dq[k], lo[k]), hi[k])
                    _tool_frame(trial, consts, offsets, tool_end, g, z, o)
                    err_t = _residual(g, knot, task_idx, desired, rotations, axes, basis, scale, r_t, phi)
                    if err_t < err:
                        for k in range(m):
                            x[k] = trial[k]
                        for d in range(n_d):
                            r[d] = r_t[d]
                        err = err_t
                        _jacobian(g, z, o, knot, task_idx, pose, axes, basis, scale, phi, jac)
                        lam = min(max(lam * 0.3, damping_lo), damping_hi)
                    else:
                        lam = min(max(lam * 10.0, damping_lo), damping_hi)
                converged = err <= precision
                # -- what the result is for, and which convergence comes next --
                if stage == _FIRST:
                    ok = converged
                    _into_limits(x, lim_lo, lim_hi)
                    for k in range(m):
                        ok &= x[k] >= lim_lo[k] and x[k] <= lim_hi[k]
                        prev[k] = x[k]
                        before[k] = x[k]
                        for jj in range(n_c):
                            at[k, jj] = x[k]
                    reached = 1 if ok else 0
                    stage = _COARSE if ok and n_c > 1 else _BETWEEN
                    j = 1
                elif stage == _COARSE:
                    gap = coarse[j] - coarse[j - 1]
                    good = converged
                    for k in range(m):
                        good &= abs(x[k] - prev[k]) <= gap * max_step
                    if good:
                        for k in range(m):
                            before[k] = prev[k]
                            prev[k] = x[k]
                            for jj in range(j, n_c):
                                at[k, jj] = x[k]
                        reached += 1
                        j += 1
                    if not good or j == n_c:
                        stage = _BETWEEN
                else:
                    for k in range(m):
                        path[row, k, knot] = x[k]
                    on[knot] = converged
                if stage == _COARSE:  # the secant prediction from the two coarse knots before
                    gap = coarse[j] - coarse[j - 1]
                    ratio = gap / (coarse[j - 1] - coarse[j - 2]) if j > 1 else 0.0
                    for k in range(m):
                        x[k] = prev[k] + ratio * (prev[k] - before[k])
                    knot = coarse[j]
                    continue
                if not interpolated:  # entering the knots between: every knot interpolated from the coarse ones
                    last = coarse[max(reached - 1, 0)]
                    seg = 0
                    for i in range(n_k):
                        while seg < n_c - 2 and coarse[seg + 1] <= i:
                            seg += 1
                        nxt = min(seg + 1, n_c - 1)
                        w = (i - coarse[seg]) / max(coarse[nxt] - coarse[seg], 1)
                        for k in range(m):
                            path[row, k, i] = at[k, seg] * (1.0 - w) + at[k, nxt] * w
                        on[i] = ok and i <= last
                    interpolated = True
                    knot = -1
                knot += 1  # the next knot between to refine
                while knot < n_k and not (on[knot] and not is_coarse[knot]):
                    knot += 1
                if knot == n_k:
                    break
                for k in range(m):
                    x[k] = path[row, k, knot]
            # the first knot off the task or a step too far, and the last knot followed held from there
            n_on = 0
            while n_on < n_k and on[n_on]:
                if n_on:
                    for k in range(m):
                        if abs(path[row, k, n_on] - path[row, k, n_on - 1]) > max_step:
                            on[n_on] = False
                    if not on[n_on]:
                        break
                n_on += 1
            count[row] = n_on
            keep = max(n_on - 1, 0)
            for i in range(max(n_on, 1), n_k):
                for k in range(m):
                    path[row, k, i] = path[row, k, keep]
        fetch_add(state, DONE, r1 - r0)
    return fetch_add(state, DONE, 0)


@njit(**_JIT)
def _row_dot(g, d, i, j):
    """Entry (i, j) of R R_d^T: row i of the tool rotation ``g`` with row j of ``d``."""
    return g[i, 0] * d[j, 0] + g[i, 1] * d[j, 1] + g[i, 2] * d[j, 2]


@njit(**_JIT)
def _task_error(g, knot, n_pos, r, rotations, axes, scale):
    """E(i) of the tool frame ``g`` at ``knot``, its position residual in ``r[:n_pos]``: eq. 13's L1
    deviation plus ``scale`` times the orientation's angle error where the task tracks one, as
    :func:`cgaplan.planner.redundancy.task_error` (:func:`cgaplan.model.task.rotation_angle`,
    :func:`cgaplan.model.task.angle_between_axes`: atan2 of the sine and cosine parts)."""
    e = 0.0
    for i in range(n_pos):
        e += abs(r[i])
    if rotations is not None:  # M = R R_d^T: the same angle as R_d^T R
        d = rotations[knot]
        tr = 0.0
        for i in range(3):
            tr += g[i, 0] * d[i, 0] + g[i, 1] * d[i, 1] + g[i, 2] * d[i, 2]
        sx = 0.5 * (_row_dot(g, d, 2, 1) - _row_dot(g, d, 1, 2))
        sy = 0.5 * (_row_dot(g, d, 0, 2) - _row_dot(g, d, 2, 0))
        sz = 0.5 * (_row_dot(g, d, 1, 0) - _row_dot(g, d, 0, 1))
        e += scale * math.atan2(math.sqrt(sx * sx + sy * sy + sz * sz), 0.5 * (tr - 1.0))
    elif axes is not None:
        a0, a1, a2 = axes[knot, 0], axes[knot, 1], axes[knot, 2]
        z0, z1, z2 = g[0, 2], g[1, 2], g[2, 2]
        c0 = z1 * a2 - z2 * a1
        c1 = z2 * a0 - z0 * a2
        c2 = z0 * a1 - z1 * a0
        e += scale * math.atan2(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), z0 * a0 + z1 * a1 + z2 * a2)
    return e


@njit(**_JIT)
def project_rows(state, n_rows, chunk, q, knots, frozen, iterations, precision, damping, lim_lo, lim_hi, task,
                 out_q, out_err, out_tries):
    """The rows of ``q`` (K, M), ``chunk`` at a time as this kernel thread claims them (returning
    the count it saw done), taken onto the task, each at its knot ``knots``,
    into ``out_q``, their E(i) into ``out_err`` and the steps each tried into ``out_tries``:
    :func:`cgaplan.planner.redundancy.project_to_task`'s loop (its numpy reference), and the
    polish's (:func:`cgaplan.planner.polish.polish_path`), for one row at a time.

    Damped least-squares steps on the task's rows with the ``frozen`` joints left out, clipped to
    the limits, each kept only where it lowers E(i), lambda down after a kept step and up after a
    refused one, until E(i) is at most ``precision`` or the ``iterations`` are spent.  ``damping``
    is (start, floor, ceiling), ``task`` :attr:`FollowArrays.task`.

    A loop of its own beside :func:`follow_rows`'s, as their references differ: chained IK leaves
    out the joints on a limit that would step past it and stops on the residual's L1 norm
    (:func:`cgaplan.cga.continuation.converge`), the projection clips each step and stops on E(i),
    the orientation's angle included; the FK, residual, Jacobian and step are the same functions."""
    consts, offsets, tool_end, task_idx, desired, rotations, axes, basis, scale = task
    damping_start, damping_lo, damping_hi = damping
    pose = rotations is not None
    m = q.shape[1]
    n_pos = task_idx.shape[0]
    n_d = n_pos + (3 if pose else (2 if axes is not None else 0))
    g = np.empty((3, 4))
    z = np.empty((m, 3))
    o = np.empty((m, 3))
    r = np.empty(n_d)
    r_t = np.empty(n_d)
    phi = np.empty(3)
    jac = np.empty((n_d, m))
    a = np.empty((n_d, n_d))
    y = np.empty(n_d)
    dq = np.empty(m)
    x = np.empty(m)
    trial = np.empty(m)
    while True:
        r0 = fetch_add(state, CLAIMED, chunk)  # the next rows no thread has claimed
        if r0 >= n_rows:
            break
        r1 = min(r0 + chunk, n_rows)
        for row in range(r0, r1):
            knot = knots[row]
            for k in range(m):
                x[k] = min(max(q[row, k], lim_lo[k]), lim_hi[k])
            _tool_frame(x, consts, offsets, tool_end, g, z, o)
            _residual(g, knot, task_idx, desired, rotations, axes, basis, scale, r, phi)
            err = _task_error(g, knot, n_pos, r, rotations, axes, scale)
            _jacobian(g, z, o, knot, task_idx, pose, axes, basis, scale, phi, jac)
            lam = damping_start
            tries = 0
            for _ in range(iterations):
                if not err > precision:
                    break
                tries += 1
                _damped_step(jac, r, lam, frozen, a, y, dq)
                if dq[0] != dq[0]:  # a singular system: the reference's NaN trial, never kept
                    lam = min(max(lam * 10.0, damping_lo), damping_hi)
                    continue
                for k in range(m):
                    trial[k] = min(max(x[k] + dq[k], lim_lo[k]), lim_hi[k])
                _tool_frame(trial, consts, offsets, tool_end, g, z, o)
                _residual(g, knot, task_idx, desired, rotations, axes, basis, scale, r_t, phi)
                err_t = _task_error(g, knot, n_pos, r_t, rotations, axes, scale)
                if err_t < err:
                    for k in range(m):
                        x[k] = trial[k]
                    for d in range(n_d):
                        r[d] = r_t[d]
                    err = err_t
                    _jacobian(g, z, o, knot, task_idx, pose, axes, basis, scale, phi, jac)
                    lam = min(max(lam * 0.3, damping_lo), damping_hi)
                else:
                    lam = min(max(lam * 10.0, damping_lo), damping_hi)
            for k in range(m):
                out_q[row, k] = x[k]
            out_err[row] = err
            out_tries[row] = tries
        fetch_add(state, DONE, r1 - r0)
    return fetch_add(state, DONE, 0)


class FollowArrays:
    """A problem's arrays in :func:`follow_rows`'s layout (built once per problem)."""

    def __init__(self, problem: Problem):
        chain = problem.robot.chain
        consts = chain.constants_array()
        self.consts = np.ascontiguousarray(consts[:-1])  # C_0 .. C_{M-1}
        self.tool_end = np.ascontiguousarray(consts[-1] @ chain.tool_array())  # C_M T_tool, as tool_frame
        self.offsets = np.ascontiguousarray(chain.offsets_rad, dtype=float)
        self.task_idx = np.ascontiguousarray(problem.task_index, dtype=np.int64)
        self.desired = np.ascontiguousarray(problem.desired_task, dtype=float)
        task = problem.orientation
        n_k = problem.n_knots
        # None where the task has none: the kernel then compiles without that code
        self.rotations: np.ndarray | None = None
        self.axes: np.ndarray | None = None
        self.basis: np.ndarray | None = None
        if task.tracked and task.rotations is not None:
            self.rotations = np.ascontiguousarray(np.broadcast_to(task.rotations, (n_k, 3, 3)), dtype=float)
        elif task.tracked and task.axes is not None:
            self.axes = np.ascontiguousarray(np.broadcast_to(task.axes, (n_k, 3)), dtype=float)
            self.basis = np.ascontiguousarray(normal_basis(self.axes))
        self.scale = float(problem.orientation_scale_m_per_rad)

    @property
    def task(self) -> tuple:
        """The kernels' ``task`` argument."""
        return (self.consts, self.offsets, self.tool_end, self.task_idx, self.desired, self.rotations, self.axes,
                self.basis, self.scale)
