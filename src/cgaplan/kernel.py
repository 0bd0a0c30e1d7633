"""The fused compiled evaluation: FK, clearance, deviation, penalty and fitness in one pass.

Same maths as :func:`cgaplan.objective.evaluate` (the reference it is tested
against), written as a numba kernel that walks each individual's knots once,
keeping the chain in a few scalars, so no ``(N_p, N_k, ...)`` temporaries are
made.  Individuals are spread over threads; each individual is computed by one
thread in a fixed order, so results do not depend on the thread count.
"""

from __future__ import annotations

import math
import os

import numba
import numpy as np
from numba import njit, prange

from .objective import Evaluation
from .problem import Problem


@njit(cache=True, parallel=True)
def _evaluate(pop, dh, modified, is_link_frame, tool, has_tool, base, desired_task, task_idx,
              centres, obs_r, link_r, eps, p_min, w_d, w_nc,
              fit, tot, maxdev, pen, dmin_all, dmin_pt, ncol, dc_all, dc_pt, e_pt, c_pt):
    n_p, _, n_k = pop.shape
    n_rows = dh.shape[0]
    n_task = task_idx.shape[0]
    n_obs = centres.shape[0]
    n_pts = 1 + has_tool
    for j in range(n_rows):
        if is_link_frame[j + 1]:
            n_pts += 1
    ca = np.cos(dh[:, 0])
    sa = np.sin(dh[:, 0])
    for p in prange(n_p):
        pts = np.empty((n_pts, 3))
        e_sum = 0.0
        e_max = 0.0
        dmin_best = np.inf
        dmin_best_i = 0
        dc_best = np.inf
        dc_best_i = 0
        n_col = 0
        for i in range(n_k):
            # R (row-major 3x3) and position of the running frame
            r00 = 1.0; r01 = 0.0; r02 = 0.0
            r10 = 0.0; r11 = 1.0; r12 = 0.0
            r20 = 0.0; r21 = 0.0; r22 = 1.0
            px = base[0]; py = base[1]; pz = base[2]
            pts[0, 0] = px; pts[0, 1] = py; pts[0, 2] = pz
            n = 1
            for j in range(n_rows):
                k = int(dh[j, 4])
                theta = dh[j, 3] + (pop[p, k, i] if k >= 0 else 0.0)
                ct = math.cos(theta)
                st = math.sin(theta)
                a = dh[j, 1]
                d = dh[j, 2]
                if modified:
                    a00 = ct; a01 = -st; a02 = 0.0; a03 = a
                    a10 = st * ca[j]; a11 = ct * ca[j]; a12 = -sa[j]; a13 = -sa[j] * d
                    a20 = st * sa[j]; a21 = ct * sa[j]; a22 = ca[j]; a23 = ca[j] * d
                else:
                    a00 = ct; a01 = -st * ca[j]; a02 = st * sa[j]; a03 = a * ct
                    a10 = st; a11 = ct * ca[j]; a12 = -ct * sa[j]; a13 = a * st
                    a20 = 0.0; a21 = sa[j]; a22 = ca[j]; a23 = d
                nx = r00 * a03 + r01 * a13 + r02 * a23 + px
                ny = r10 * a03 + r11 * a13 + r12 * a23 + py
                nz = r20 * a03 + r21 * a13 + r22 * a23 + pz
                b00 = r00 * a00 + r01 * a10 + r02 * a20
                b01 = r00 * a01 + r01 * a11 + r02 * a21
                b02 = r00 * a02 + r01 * a12 + r02 * a22
                b10 = r10 * a00 + r11 * a10 + r12 * a20
                b11 = r10 * a01 + r11 * a11 + r12 * a21
                b12 = r10 * a02 + r11 * a12 + r12 * a22
                b20 = r20 * a00 + r21 * a10 + r22 * a20
                b21 = r20 * a01 + r21 * a11 + r22 * a21
                b22 = r20 * a02 + r21 * a12 + r22 * a22
                r00 = b00; r01 = b01; r02 = b02
                r10 = b10; r11 = b11; r12 = b12
                r20 = b20; r21 = b21; r22 = b22
                px = nx; py = ny; pz = nz
                if is_link_frame[j + 1]:
                    pts[n, 0] = px; pts[n, 1] = py; pts[n, 2] = pz
                    n += 1
            if has_tool:
                pts[n, 0] = r00 * tool[0] + r01 * tool[1] + r02 * tool[2] + px
                pts[n, 1] = r10 * tool[0] + r11 * tool[1] + r12 * tool[2] + py
                pts[n, 2] = r20 * tool[0] + r21 * tool[1] + r22 * tool[2] + pz
            # eq. 13
            e = 0.0
            for t in range(n_task):
                e += abs(desired_task[i, t] - pts[n_pts - 1, task_idx[t]])
            e_pt[p, i] = e
            e_sum += e
            if e > e_max:
                e_max = e
            # eq. 1-10 for every link and obstacle
            knot_min = np.inf
            knot_dc = np.inf
            for l in range(n_pts - 1):
                x1 = pts[l, 0]; y1 = pts[l, 1]; z1 = pts[l, 2]
                ux = pts[l + 1, 0] - x1; uy = pts[l + 1, 1] - y1; uz = pts[l + 1, 2] - z1
                den = ux * ux + uy * uy + uz * uz
                for o in range(n_obs):
                    num = -(ux * (x1 - centres[o, 0]) + uy * (y1 - centres[o, 1])
                            + uz * (z1 - centres[o, 2]))
                    t1 = num / den if den > 0.0 else 0.0
                    if t1 < 0.0:
                        t1 = 0.0
                    elif t1 > 1.0:
                        t1 = 1.0
                    dx = x1 + ux * t1 - centres[o, 0]
                    dy = y1 + uy * t1 - centres[o, 1]
                    dz = z1 + uz * t1 - centres[o, 2]
                    dm = math.sqrt(dx * dx + dy * dy + dz * dz)
                    dmin = dm - (link_r[l] + obs_r[o])
                    if dmin < knot_min:
                        knot_min = dmin
                    if dm < knot_dc:
                        knot_dc = dm
            c_pt[p, i] = knot_min
            if knot_min < dmin_best:
                dmin_best = knot_min
                dmin_best_i = i
            if knot_dc < dc_best:
                dc_best = knot_dc
                dc_best_i = i
            if knot_min <= 0.0:
                n_col += 1
        # eq. 14-19
        if dmin_best >= eps:
            pp = 0.0
        else:
            pp = p_min + w_d * (eps - dmin_best) / eps + w_nc * n_col / n_k
        tot[p] = e_sum
        maxdev[p] = e_max
        pen[p] = pp
        fit[p] = 1.0 / (1.0 + e_sum + pp)
        dmin_all[p] = dmin_best
        dmin_pt[p] = dmin_best_i
        ncol[p] = n_col
        dc_all[p] = dc_best
        dc_pt[p] = dc_best_i


class FastEvaluator:
    """Holds a problem's arrays in kernel layout; call it on a population ``(N_p, M, N_k)``."""

    def __init__(self, problem: Problem):
        robot = problem.robot
        self.problem = problem
        self.dh = np.ascontiguousarray(robot.dh_table())
        self.modified = robot.convention == "modified"
        mask = np.zeros(robot.n_rows + 1, dtype=np.bool_)
        mask[list(robot.link_frames)] = True
        self.is_link_frame = mask
        self.tool = np.asarray(robot.tool, dtype=float)
        self.has_tool = 1 if robot.has_tool else 0
        self.base = np.asarray(robot.base, dtype=float)
        self.desired_task = np.ascontiguousarray(problem.desired_task)
        self.task_idx = problem.task_index
        self.link_r = problem.link_radii
        self.w = problem.penalty

    def __call__(self, population: np.ndarray) -> Evaluation:
        pop = np.ascontiguousarray(population, dtype=float)
        n_p, _, n_k = pop.shape
        out = {k: np.empty(n_p) for k in ("fitness", "total_deviation", "max_deviation",
                                           "penalty", "dmin_all", "dcentre_all")}
        ints = {k: np.empty(n_p, dtype=np.int64) for k in ("dmin_point", "n_col", "dcentre_point")}
        e_pt = np.empty((n_p, n_k))
        c_pt = np.empty((n_p, n_k))
        pr = self.problem
        _evaluate(pop, self.dh, self.modified, self.is_link_frame, self.tool, self.has_tool,
                  self.base, self.desired_task, self.task_idx, pr.obstacle_centres,
                  pr.obstacle_radii, self.link_r, pr.safety_distance, self.w.p_min,
                  self.w.w_dmin, self.w.w_nc,
                  out["fitness"], out["total_deviation"], out["max_deviation"], out["penalty"],
                  out["dmin_all"], ints["dmin_point"], ints["n_col"], out["dcentre_all"],
                  ints["dcentre_point"], e_pt, c_pt)
        return Evaluation(point_deviation=e_pt, knot_clearance=c_pt, **out, **ints)


def set_threads(n: int | None) -> int:
    """Use ``n`` threads (default: NUMBA_NUM_THREADS if set, else every core); returns the count."""
    if n is None:
        env = os.environ.get("NUMBA_NUM_THREADS")
        n = int(env) if env else numba.config.NUMBA_NUM_THREADS
    n = max(1, min(int(n), numba.config.NUMBA_NUM_THREADS))
    numba.set_num_threads(n)
    return n
