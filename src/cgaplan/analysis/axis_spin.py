"""Exhaustive ground truth for a `task: axis` on a six-joint arm with closed-form IK: the best
D_minAll of any path, and the best with the spin held fixed.

An axis task fixes the tool point and the direction of the tool's z axis; the
spin ``s`` about that axis is free, one degree of freedom the planner may spend on
clearance.  At every knot ``k`` the oracle lays ``s`` on a fine grid, builds the
tool pose ``(B_k Rz(s), p_k)`` (``B_k`` a reference frame whose z is the task
axis, :func:`spin_frames`), solves every closed-form branch of the robot
(``Robot.analytic_ik``: the PUMA 560's eight from roboticstoolbox's ``ikine_a``),
keeps the solutions inside the joint limits, in every representative
``q + 2 pi k`` a joint's range allows (a range wider than a turn holds two), and
takes each configuration's clearance as the objective counts it
(:func:`cgaplan.objective.reference.knot_clearance`).  The planar oracle's max-min
dynamic programme (:func:`cgaplan.analysis.selfmotion.maxmin_path`) over the knots,
under the step limit on commanded angles, then gives the best D_minAll of any
path on the grid.

The *fixed-spin* optimum is the best path that keeps one spin (relative to
``B_k``) at every knot on one branch, its joint curves fitted to the limits as the
branch tables fit them (:func:`cgaplan.analysis.ik.fit_limits`): what a planner that
treats the axis task as a pose task with a chosen spin can reach at best.

Resolution: as for the planar oracle, the grid optimum is attained by a real
path (a lower bound of the true optimum); ``resolution_m`` is the largest change
of a knot's clearance to the neighbouring spin at the optimum's nodes.  The
planner never calls this; the tests and benchmarks do.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cgaplan.analysis.ik import fit_limits
from cgaplan.analysis.selfmotion import configuration_clearance, maxmin_path
from cgaplan.model.kinematics import chain_points, tool_frame
from cgaplan.model.problem import OrientationTask, Problem
from cgaplan.model.robot import Robot
from cgaplan.model.shapes import Box
from cgaplan.model.task import angle_between_axes, normal_basis, rotation_from_vector


def spin_frames(axes: np.ndarray) -> np.ndarray:
    """Reference frames ``B_k`` ``(N_k, 3, 3)`` whose z column is the unit axis ``a_k`` ``(N_k, 3)``.

    ``B_0`` is ``(b_1, b_2, a_0)`` of :func:`~cgaplan.model.task.normal_basis`; each next frame is
    the previous one turned by the least rotation that takes ``a_{k-1}`` onto ``a_k`` (parallel
    transport), so "the same spin" means the same thing all along a path whose axis turns.

    >>> b = spin_frames(np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]))
    >>> (b[0].round(12) + 0.0).tolist(), (b[1] @ [1.0, 0.0, 0.0]).round(12).tolist()  # x kept: normal to both
    ([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], [0.0, 0.0, -1.0])
    """
    a = np.asarray(axes, dtype=float)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    out = np.empty((len(a), 3, 3))
    basis = normal_basis(a[0])
    out[0] = np.column_stack([basis[0], basis[1], a[0]])
    for k in range(1, len(a)):
        v = np.cross(a[k - 1], a[k])
        norm = np.linalg.norm(v)
        turn = np.zeros(3) if norm == 0.0 else v / norm * angle_between_axes(a[k - 1], a[k])
        out[k] = rotation_from_vector(turn) @ out[k - 1]
    return out


def spin_grid(n_spin: int) -> np.ndarray:
    """The spins ``-pi + 2 pi j / n_spin``, ``j = 0 .. n_spin - 1``, radians."""
    return -np.pi + 2 * np.pi * np.arange(n_spin) / n_spin


def spin_poses(problem: Problem, spins_rad: np.ndarray) -> np.ndarray:
    """Tool poses ``(N_k, S, 4, 4)``: at knot ``k`` the desired point with the rotation ``B_k Rz(s)``."""
    c, s = np.cos(spins_rad), np.sin(spins_rad)
    rz = np.zeros((len(spins_rad), 3, 3))
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = c, -s, s, c, 1.0
    axes = problem.orientation.axes
    if axes is None:
        raise ValueError("task: spin poses need a 'task: axis'")
    poses = np.zeros((problem.n_knots, len(spins_rad), 4, 4))
    poses[..., :3, :3] = spin_frames(axes)[:, None] @ rz[None]
    poses[..., :3, 3] = problem.desired[:, None, :]
    poses[..., 3, 3] = 1.0
    return poses


def _check(problem: Problem) -> None:
    if problem.orientation.kind != "axis" or tuple(problem.task) != (0, 1, 2):
        raise ValueError("task: the spin oracle needs a 'task: axis' tracking x, y and z")
    if problem.robot.analytic_ik is None:
        raise ValueError(f"robot: {problem.robot.name!r} has no closed-form IK (puma560-full has one)")


@dataclass(frozen=True)
class SpinConfigurations:
    """Every grid configuration at every knot, ``q_rad`` (N_k, G, M), NaN where a branch does not reach
    or leaves the limits; node ``g`` is ``(representative, branch, spin) = np.unravel_index(g, shape)``.

    ``raw_rad`` (N_k, B, S, M) is the closed form's answer before the representatives.
    """

    q_rad: np.ndarray
    raw_rad: np.ndarray
    spins_rad: np.ndarray
    shape: tuple[int, int, int]


def branch_solutions(problem: Problem, spins_rad: np.ndarray) -> np.ndarray:
    """Every closed-form branch at every spin of every knot, as the closed form gives them: ``(N_k, B, S, M)``."""
    _check(problem)
    ik = problem.robot.analytic_ik
    assert ik is not None  # _check said so
    raw = ik(spin_poses(problem, spins_rad))  # (N_k, S, B, M)
    return np.swapaxes(raw, 1, 2)


def axis_configurations(problem: Problem, n_spin: int) -> SpinConfigurations:
    """The closed-form branches at every grid spin of every knot, in every representative the limits allow."""
    spins = spin_grid(n_spin)
    raw = branch_solutions(problem, spins)
    lo, hi = problem.limits[:, 0], problem.limits[:, 1]
    base = lo + np.mod(raw - lo, 2 * np.pi)  # the lowest representative inside [lo, lo + 2 pi)
    # a range wider than a turn (below two) holds a second representative, a turn above the lowest;
    # each such joint doubles the nodes, the other joints keeping their one
    reps = [base]
    for h in np.flatnonzero(hi - lo > 2 * np.pi):
        more = []
        for q in reps:
            up = q.copy()
            up[..., h] += 2 * np.pi
            more.append(up)
        reps += more
    q = np.stack(reps)  # (R, N_k, B, S, M)
    q = np.where(np.all(q <= hi + 1e-12, axis=-1, keepdims=True), q, np.nan)
    shape = q.shape[0], q.shape[2], q.shape[3]
    q = np.moveaxis(q, 1, 0).reshape(problem.n_knots, -1, problem.n_joints)
    return SpinConfigurations(q_rad=q, raw_rad=raw, spins_rad=spins, shape=shape)


@dataclass(frozen=True)
class SpinOptimum:
    """The oracle's answer for an axis task: the best D_minAll over step-limited paths on the spin grid
    (``dmin_all_m``, its ``joint_path_rad`` (N_k, M)), and the best with one spin and one branch for the
    whole path (``fixed_dmin_all_m``, its path, spin and branch index; ``-inf``/None when no fixed-spin
    path keeps the limits and the step limit)."""

    dmin_all_m: float
    joint_path_rad: np.ndarray
    resolution_m: float
    fixed_dmin_all_m: float
    fixed_joint_path_rad: np.ndarray | None
    fixed_spin_rad: float | None
    fixed_branch: int | None
    fixed_resolution_m: float  # the true fixed-spin optimum lies about this far above fixed_dmin_all_m at most
    n_spin: int

    @property
    def best_m(self) -> float:
        """The best D_minAll of any path the oracle holds: the programme's, or the refined fixed-spin path's
        where its finer spins beat the grid (every fixed-spin path is a free-spin path too)."""
        return max(self.dmin_all_m, self.fixed_dmin_all_m)

    @property
    def bound_m(self) -> float:
        """About how high the true optimum may lie: the better of the two, plus its grid's resolution."""
        return max(self.dmin_all_m + self.resolution_m, self.fixed_dmin_all_m + self.fixed_resolution_m)


def fixed_spin_paths(problem: Problem, raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each branch at each spin of :func:`branch_solutions` ``raw`` (N_k, B, S, M) held along the path, fitted
    to the limits: paths ``(B, S, N_k, M)`` (NaN: no fit, or a step above the limit) and their D_minAll
    ``(B, S)`` (``-inf`` for those)."""
    n_k, n_b, n_s, m = raw.shape
    paths = np.full((n_b, n_s, n_k, m), np.nan)
    for b in range(n_b):
        for j in range(n_s):
            fitted = [fit_limits(raw[:, b, j, h], *problem.limits[h]) for h in range(m)]
            curves = [f for f in fitted if f is not None]
            if len(curves) < m:
                continue
            path = np.stack(curves, axis=-1)
            if np.abs(np.diff(path, axis=0)).max(initial=0.0) <= problem.max_joint_step:
                paths[b, j] = path
    flat = paths.reshape(n_b * n_s, n_k, m).swapaxes(0, 1)  # (N_k, B S, M): one grid column per path
    c = configuration_clearance(problem, flat).min(axis=0).reshape(n_b, n_s)
    return paths, c


def axis_optimum(problem: Problem, n_spin: int = 180, refine: int = 6) -> SpinOptimum:
    """The exhaustive optimum of D_minAll over step-limited paths of an axis task, and the fixed-spin optimum."""
    conf = axis_configurations(problem, n_spin)
    c = configuration_clearance(problem, conf.q_rad)
    value, nodes = maxmin_path(conf.q_rad, c, problem.max_joint_step)
    if nodes[0] < 0:
        raise ValueError("problem: no step-limited path exists on the spin grid")
    knots = np.arange(problem.n_knots)
    # the clearance change to the neighbouring spin (same representative and branch) at the optimum's nodes
    r, b, j = np.unravel_index(nodes, conf.shape)
    around = np.stack([c[knots, np.ravel_multi_index((r, b, (j + d) % n_spin), conf.shape)] for d in (-1, 1)])
    with np.errstate(invalid="ignore"):  # a missing neighbour (-inf) bounds nothing
        gap = np.abs(around - c[knots, nodes])
    resolution = float(gap[np.isfinite(gap)].max(initial=0.0))
    fixed = refined_fixed_spin(problem, conf, refine)
    return SpinOptimum(dmin_all_m=value, joint_path_rad=conf.q_rad[knots, nodes], resolution_m=resolution,
                       n_spin=n_spin, **fixed)


def refined_fixed_spin(problem: Problem, conf: SpinConfigurations, refine: int, top: int = 2) -> dict:
    """The best fixed-spin path: on the grid, then on a ``refine`` times finer grid across the two grid
    intervals beside each of the ``top`` best grid spins (the fixed-spin family is one curve per branch, so
    a local refinement is cheap); its resolution is the D_minAll change to the neighbouring fine spins."""
    paths, fixed = fixed_spin_paths(problem, conf.raw_rad)
    if not np.isfinite(fixed.max()):
        return dict(fixed_dmin_all_m=-np.inf, fixed_joint_path_rad=None, fixed_spin_rad=None, fixed_branch=None,
                    fixed_resolution_m=np.inf)
    step = 2 * np.pi / len(conf.spins_rad)
    best_spins = np.unique(np.argsort(fixed.max(axis=0))[::-1][:top])
    offsets = step * np.arange(-refine, refine + 1) / refine  # each run holds its grid spin in the middle
    spins = (conf.spins_rad[best_spins][:, None] + offsets[None]).ravel()
    fine_paths, fine = fixed_spin_paths(problem, branch_solutions(problem, spins))
    b, j = np.unravel_index(int(np.argmax(fine)), fine.shape)
    run, i = divmod(int(j), len(offsets))
    around = fine[b, [run * len(offsets) + ii for ii in (i - 1, i + 1) if 0 <= ii < len(offsets)]]
    with np.errstate(invalid="ignore"):
        gap = np.abs(around - fine[b, j])
    return dict(fixed_dmin_all_m=float(fine[b, j]), fixed_joint_path_rad=fine_paths[b, j], fixed_spin_rad=float(spins[j]),
                fixed_branch=int(b), fixed_resolution_m=float(gap[np.isfinite(gap)].max(initial=0.0)))


def axis_task_case(name: str, robot: Robot, q_ref_rad, move_m, n_knots: int, obstacles, bow_deg: float = 0.0) -> Problem:
    """A `task: axis` case built around a reference configuration, for tests and benchmarks.

    The path starts at the tool point of ``q_ref_rad`` and runs ``move_m`` (3,) along a line (or,
    with ``bow_deg``, an arc of that chord whose tangent turns by ``bow_deg``, bowing sideways), the
    axis held at the reference tool z.  Each obstacle ``(kind, fraction, side_deg, distance_m, size_m)``
    is a sphere of radius ``size_m`` or a cube of edge ``size_m`` beside the knot at ``fraction`` of the
    path, level with the reference's wrist (the second-last chain point) along the axis, ``distance_m``
    from the axis at angle ``side_deg`` about it (from :func:`~cgaplan.model.task.normal_basis`'s first
    vector): beside the circle the wrist sweeps as the spin turns.
    """
    q_ref = np.asarray(q_ref_rad, dtype=float)
    ref = tool_frame(robot, q_ref)
    p0, a = ref[:3, 3], ref[:3, 2]
    move = np.asarray(move_m, dtype=float)
    t = np.linspace(0.0, 1.0, n_knots)[:, None]
    points = p0 + t * move
    if bow_deg:
        side = np.cross(a, move)
        side /= np.linalg.norm(side)
        points = points + side * (np.sin(np.pi * t) * np.linalg.norm(move) * np.tan(np.radians(bow_deg) / 4))
    b = normal_basis(a)
    height = float(np.dot(chain_points(robot, q_ref)[-2] - p0, a))
    centres, radii, shapes = [], [], []
    for kind, fraction, side_deg, distance_m, size_m in obstacles:
        k = int(round(fraction * (n_knots - 1)))
        turn = np.radians(side_deg)
        c = points[k] + height * a + distance_m * (np.cos(turn) * b[0] + np.sin(turn) * b[1])
        if kind == "sphere":
            centres.append(c)
            radii.append(size_m)
        elif kind == "box":
            shapes.append(Box.from_size(c, (size_m,) * 3))
        else:
            raise ValueError(f"obstacle: unknown kind {kind!r} (sphere or box)")
    return Problem(name, robot, points, (0, 1, 2), np.array(centres, dtype=float).reshape(-1, 3), np.array(radii),
                   shapes=tuple(shapes), orientation=OrientationTask("axis", axes=np.repeat(a[None], n_knots, 0)))
