"""The paper's figures (Figures 8–41) as PNG files, for one run or one closed-form branch.

Every figure is ``FIGURE_SIZE_PX`` = 800 × 600 pixels (8 × 6 in at 100 dpi),
whatever it shows, so reports and documents can lay them out without reading
them first.  Matplotlib is used through its object API with the Agg canvas
only: no pyplot, so importing this module changes no global backend.

A run is read from its :class:`~cgaplan.records.PlanResult` with its history,
beside the compiled problem it solved; a run that came back from a Dask worker
(:mod:`cgaplan.apps.reproduce`) is rebuilt as that record first.

=================  ==============================================  ==================
file               what                                            paper
=================  ==============================================  ==================
solution-K.png     solution K drawn as the arm at a few path       Figures 8, 9, 15,
                   points, with the obstacles and the desired path  16, 23–26, 32–35
fitness.png        best fitness vs generation                       10, 17, 27, 36
deviation.png      deviation E(i) (eq. 13) at each path point       11, 18, 28, 37
cartesian.png      desired vs generated x, y (and z)                12, 19, 29, 38
joints.png         each joint's path with its limits (vs time       13, 20, 30, 39
                   where the knots have times)
knots.png          path points 1, 50, 100 of each joint vs gen.     14, 21, 31, 40
dmin.png           D_minAll of the best so far vs generation        22, 41
velocity.png       each joint's velocity vs time, with its limit    (timed runs only)
=================  ==============================================  ==================
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure as MplFigure
from matplotlib.patches import Circle

from cgaplan.model.kinematics import chain_points
from cgaplan.model.problem import Problem
from cgaplan.model.shapes import Box, Capsule, Cylinder, Plane
from cgaplan.objective.criteria import Criteria
from cgaplan.objective.reference import evaluate
from cgaplan.outputs.io import atomic_write_bytes
from cgaplan.records import BranchRow, History, PlanResult

if TYPE_CHECKING:  # scipy, which timing needs, is the optional 'trajectory' extra
    from cgaplan.planner.timing import Trajectory

FIGURE_DPI = 100
FIGURE_SIZE_IN = (8.0, 6.0)
FIGURE_SIZE_PX = (int(FIGURE_SIZE_IN[0] * FIGURE_DPI), int(FIGURE_SIZE_IN[1] * FIGURE_DPI))  # (800, 600)
N_POSES = 7  # arm poses drawn along the path: enough to see the motion, few enough to read
AXIS_NAMES = "xyz"
MIN_SPAN_M = 0.01  # least y-range of a coordinate plot


@dataclass(frozen=True)
class Figure:
    """One rendered figure: its file name, what it shows, and the PNG bytes."""

    name: str
    kind: str  # solution | fitness | deviation | cartesian | joints | knots | dmin
    caption: str
    png: bytes


def _canvas(nrows: int = 1, ncols: int = 1, projection: str | None = None, sharex: bool = False):
    fig = MplFigure(figsize=FIGURE_SIZE_IN, dpi=FIGURE_DPI)
    FigureCanvasAgg(fig)
    if projection is not None:
        return fig, fig.add_subplot(projection=projection)
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    return fig, axes.ravel()


def _png(fig) -> bytes:
    # no bbox_inches="tight": it would change the pixel size from figure to figure
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=FIGURE_DPI)
    return buf.getvalue()


# --- the arm (Figures 8, 9, 15, 16, 23–26, 32–35) ---------------------------------
def _is_planar(problem: Problem, points: np.ndarray) -> bool:
    """Drawn in 2D when the arm, the path and the obstacles all lie in z = 0 and z is not tracked."""
    zs = np.concatenate([points[..., 2].ravel(), problem.desired[:, 2], problem.obstacle_centres[:, 2]])
    return 2 not in problem.task and bool(np.all(np.abs(zs) < 1e-9))


def _pose_knots(n_k: int, n_poses: int = N_POSES) -> np.ndarray:
    return np.unique(np.linspace(0, n_k - 1, min(n_poses, n_k)).round().astype(int))


# --- outlines of the other shapes: polylines (k, 3), drawn the same way in 2D, 3D and the viewer ----
def perpendicular_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit ``u``, ``v`` with ``(u, v, axis)`` a right-handed orthonormal frame (``axis`` a unit vector).

    >>> [v.tolist() for v in perpendicular_basis(np.array([0.0, 0.0, 1.0]))]
    [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]
    """
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(axis, u)


def box_outline(box: Box) -> list[np.ndarray]:
    """The 12 edges of a box, each a 2-point polyline in world coordinates.

    >>> edges = box_outline(Box([0, 0, 0], [1, 2, 3], np.eye(3)))
    >>> len(edges), sorted({float(np.linalg.norm(e[1] - e[0])) for e in edges})
    (12, [2.0, 4.0, 6.0])
    """
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
    corners = box.center_m + (signs * box.half_size_m) @ box.rotation.T
    # corners whose sign patterns differ in exactly one axis share an edge
    return [corners[[a, b]] for a in range(8) for b in range(a + 1, 8)
            if np.count_nonzero(signs[a] != signs[b]) == 1]


def _tube_outline(a: np.ndarray, b: np.ndarray, radius_m: float, n: int = 24) -> list[np.ndarray]:
    """Circles of ``radius_m`` about the segment ``a b`` at both ends, and four lines joining them."""
    length = float(np.linalg.norm(b - a))
    axis = (b - a) / length if length > 0 else np.array([0.0, 0.0, 1.0])
    u, v = perpendicular_basis(axis)
    t = np.linspace(0.0, 2 * np.pi, n + 1)[:, None]
    ring = radius_m * (np.cos(t) * u + np.sin(t) * v)
    sides = [np.array([a + radius_m * w, b + radius_m * w]) for w in (u, v, -u, -v)]
    return [a + ring, b + ring, *sides]


def cylinder_outline(cylinder: Cylinder) -> list[np.ndarray]:
    """A cylinder's two rims and four lines along its wall.

    >>> rims = cylinder_outline(Cylinder([0, 0, 1], [0, 0, 1], 0.5, 0.2))
    >>> len(rims), rims[0][:, 2].round(12).tolist()[:2], float(np.linalg.norm(rims[0][0] - [0, 0, 0.5]))
    (6, [0.5, 0.5], 0.2)
    """
    half = cylinder.half_length_m * cylinder.axis
    return _tube_outline(cylinder.center_m - half, cylinder.center_m + half, cylinder.radius_m)


def capsule_outline(capsule: Capsule) -> list[np.ndarray]:
    """A capsule as its axis with the rims and wall of the cylinder between its caps."""
    return [np.array([capsule.a_m, capsule.b_m]), *_tube_outline(capsule.a_m, capsule.b_m, capsule.radius_m)]


def plane_outline(plane: Plane, centre_m: np.ndarray, half_m: float) -> list[np.ndarray]:
    """A square of half side ``half_m`` in the plane, centred on the foot of ``centre_m``: a closed polyline.

    >>> sq = plane_outline(Plane([0, 0, -1], [0, 0, 1]), np.array([2.0, 0, 5]), 1.0)[0]
    >>> sq.shape, sq[:, 2].tolist(), float(sq[:, 0].min()), float(sq[:, 0].max())
    ((5, 3), [-1.0, -1.0, -1.0, -1.0, -1.0], 1.0, 3.0)
    """
    foot = centre_m - float(np.dot(centre_m - plane.point_m, plane.normal)) * plane.normal
    u, v = perpendicular_basis(plane.normal)
    corners = [foot + half_m * (su * u + sv * v) for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1), (-1, -1))]
    return [np.array(corners)]


def shape_outlines(problem: Problem, centre_m: np.ndarray, half_m: float) -> list[tuple[str, np.ndarray]]:
    """``(kind, polyline)`` for every shape and mesh cover box of the problem (spheres are drawn as such);
    planes as squares of half side ``half_m`` about ``centre_m``."""
    out: list[tuple[str, np.ndarray]] = []
    for shape in problem.shapes:
        if isinstance(shape, Box):
            out += [("box", e) for e in box_outline(shape)]
        elif isinstance(shape, Cylinder):
            out += [("cylinder", e) for e in cylinder_outline(shape)]
        elif isinstance(shape, Capsule):
            out += [("capsule", e) for e in capsule_outline(shape)]
        else:
            out += [("plane", e) for e in plane_outline(shape, centre_m, half_m)]
    for mesh in problem.meshes:
        out += [("mesh", e) for box in mesh.cover.boxes for e in box_outline(box)]
    return out


SHAPE_COLORS = {"box": "tab:brown", "cylinder": "tab:purple", "capsule": "tab:pink", "plane": "tab:gray",
                "mesh": "tab:olive"}


def scene_bounds(problem: Problem, points: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre and half side of a cube holding the arm's points, the path, the spheres and every
    shape but the planes (unbounded: drawn to the scene's size)."""
    bounded = [line for kind, line in shape_outlines(problem, np.zeros(3), 0.0) if kind != "plane"]
    every = np.concatenate([points.reshape(-1, 3), problem.desired,
                            (problem.obstacle_centres + problem.obstacle_radii[:, None]).reshape(-1, 3),
                            (problem.obstacle_centres - problem.obstacle_radii[:, None]).reshape(-1, 3),
                            *bounded])
    lo, hi = every.min(axis=0), every.max(axis=0)
    return (lo + hi) / 2, max(float((hi - lo).max()) / 2, 1e-3)


def _sphere(ax, centre, radius, color="tab:red"):
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 12))
    ax.plot_surface(centre[0] + radius * np.cos(u) * np.sin(v), centre[1] + radius * np.sin(u) * np.sin(v),
                    centre[2] + radius * np.cos(v), color=color, alpha=0.45, linewidth=0, shade=True)


def arm_figure(problem: Problem, joint_path_rad: np.ndarray, title: str, name: str = "solution.png",
               caption: str = "") -> Figure:
    """The arm at a few path points of a joint path ``(N_k, M)``, the obstacles, the desired and the traced path.

    Planar arms are drawn in the plane, others as a 3D projection.
    """
    pts = chain_points(problem.robot, np.asarray(joint_path_rad, dtype=float))  # (N_k, n_points, 3)
    traced = pts[:, -1]
    knots = _pose_knots(problem.n_knots)
    colors = [(0.1, 0.3 + 0.5 * t, 0.9 - 0.6 * t) for t in np.linspace(0, 1, len(knots))]
    planar = _is_planar(problem, pts)
    if planar:
        fig, (ax,) = _canvas()
        for c, r in zip(problem.obstacle_centres, problem.obstacle_radii):
            ax.add_patch(Circle(c[:2], r, color="tab:red", alpha=0.45, lw=0))
            ax.add_patch(Circle(c[:2], r + problem.safety_distance, fill=False, ls=":", color="tab:red"))
        centre, half = scene_bounds(problem, pts)
        for kind, line in shape_outlines(problem, centre, 1.2 * half):  # seen from above: x, y
            ax.plot(line[:, 0], line[:, 1], "-", color=SHAPE_COLORS[kind], lw=1.0, alpha=0.8)
        for k, col in zip(knots, colors):
            ax.plot(pts[k, :, 0], pts[k, :, 1], "-o", color=col, lw=2.5, ms=4, label=f"point {k + 1}")
        ax.plot(problem.desired[:, 0], problem.desired[:, 1], "k--", lw=1.2, label="desired path")
        ax.plot(traced[:, 0], traced[:, 1], "-", color="tab:orange", lw=1.0, label="traced path")
        ax.plot([problem.robot.base[0]], [problem.robot.base[1]], "ks", ms=8)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.grid(True, alpha=0.3)
    else:
        fig, ax = _canvas(projection="3d")
        for c, r in zip(problem.obstacle_centres, problem.obstacle_radii):
            _sphere(ax, c, r)
        mid, half = scene_bounds(problem, pts)
        for kind, line in shape_outlines(problem, mid, half):
            ax.plot(*line.T, "-", color=SHAPE_COLORS[kind], lw=1.0, alpha=0.8)
        for k, col in zip(knots, colors):
            ax.plot(pts[k, :, 0], pts[k, :, 1], pts[k, :, 2], "-o", color=col, lw=2.5, ms=3,
                    label=f"point {k + 1}")
        ax.plot(*problem.desired.T, "k--", lw=1.2, label="desired path")
        ax.plot(*traced.T, "-", color="tab:orange", lw=1.0, label="traced path")
        # one scale on every axis, so the spheres look round and lengths compare
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
        ax.set_zlim(mid[2] - half, mid[2] + half)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=25, azim=-60)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="best" if planar else "upper left", ncol=2)
    return Figure(name, "solution", caption or title, _png(fig))


def describe(criteria: Criteria, feasible: bool) -> str:
    """One line of a path's criteria (the rows of Tables 1–5); ``feasible``: within the joint limits.

    >>> c = Criteria(0.9, 0.1, 0.001, 0.0, 0.31237, 6, 0.36237, 6, 0, 0, 0.1, True, 0.001)
    >>> describe(c, True)
    'collision-free, feasible, D_minAll 0.3124 m at point 7'
    """
    free = "collision-free" if criteria.collision_free else "collides"
    feas = "feasible" if feasible else "not feasible"
    d = criteria.dmin_all_m
    dtxt = f", D_minAll {d:.4f} m at point {criteria.dmin_all_knot + 1}" if np.isfinite(d) else ""
    return f"{free}, {feas}{dtxt}"


# --- the run (Figures 10–14, 17–22, 27–31, 36–41) ---------------------------------
def first_generation(history: History, tolerance_m: float) -> tuple[int | None, int | None]:
    """Generations at which the best individual reached F = 0.8 and tolerance (collision-free)."""
    g08 = np.flatnonzero(history.best_fitness >= 0.8)
    ok = np.flatnonzero((history.best_max_deviation_m <= tolerance_m) & (history.best_dmin_all_m > 0))
    return (int(g08[0]) if g08.size else None), (int(ok[0]) if ok.size else None)


def best_so_far(best_fitness: np.ndarray) -> np.ndarray:
    """For each generation, the generation whose best individual is the fittest so far
    (the first to reach that fitness).

    The engine records the best of the live population; when a niche that holds
    the best is archived and refilled, that best leaves the population.  The
    paper's CGA keeps its elites, so its best-of-generation curve is the best so
    far: that is what Figures 10, 14, 22 and their kin show.

    >>> best_so_far(np.array([0.1, 0.5, 0.3, 0.6, 0.6, 0.2])).tolist()
    [0, 1, 1, 3, 3, 3]
    """
    f = np.asarray(best_fitness, dtype=float)
    if not f.size:
        return np.zeros(0, dtype=int)
    record = np.concatenate([[True], f[1:] > np.maximum.accumulate(f)[:-1]])
    return np.maximum.accumulate(np.where(record, np.arange(len(f)), 0))


def _history(plan: PlanResult) -> History:
    if plan.history is None:
        raise ValueError("plan: the run figures need its history (batch lines leave it out)")
    return plan.history


def fitness_figure(problem: Problem, plan: PlanResult) -> Figure:
    h = _history(plan)
    f = h.best_fitness
    g = np.arange(len(f))
    g08, gok = first_generation(h, problem.tolerance)
    fig, (ax,) = _canvas()
    ax.plot(g, f, color="0.6", lw=0.8, label="best of the live population")
    ax.plot(g, f[best_so_far(f)], color="tab:blue", lw=1.8, label="best so far (with elitism)")
    if g08 is not None:
        ax.axvline(g08, color="tab:green", ls="--", lw=1, label=f"F = 0.8 at generation {g08}")
    if gok is not None:
        ax.axvline(gok, color="tab:red", ls="--", lw=1, label=f"within tolerance at generation {gok}")
    final = plan.selected.criteria.fitness
    ax.axhline(final, color="0.5", ls=":", lw=1, label=f"selected solution F = {final:.6f}")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness F (eq. 15)")
    ax.set_ylim(0, 1.03)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(f"{problem.name}: evolutionary progress of the best-of-generation individual", fontsize=10)
    return Figure("fitness.png", "fitness", "Best fitness so far (and of the live population) vs generation, "
                  "with the generations "
                  "to F = 0.8 and to a solution within tolerance (as Figures 10, 17, 27, 36).", _png(fig))


def deviation_figure(problem: Problem, joint_path_rad: np.ndarray) -> Figure:
    e_i = evaluate(problem, np.asarray(joint_path_rad, dtype=float).T[None]).point_deviation[0]  # (1, M, N_k)
    i = np.arange(1, problem.n_knots + 1)
    fig, (ax,) = _canvas()
    # deviations span many decades (polished runs reach micrometres): a log axis shows them all
    ax.semilogy(i, np.maximum(e_i * 1e3, 1e-9), "-o", ms=2.5, color="tab:blue", label="E(i), eq. 13")
    ax.axhline(problem.tolerance * 1e3, color="tab:red", ls="--", lw=1,
               label=f"tolerance {problem.tolerance * 1e3:g} mm")
    ax.set_xlabel("path point i")
    ax.set_ylabel("deviation (mm, L1 over the tracked coordinates)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{problem.name}: path point deviation, max {e_i.max() * 1e3:.3g} mm", fontsize=10)
    return Figure("deviation.png", "deviation", "Deviation E(i) at each path point, log scale "
                  "(as Figures 11, 18, 28, 37).", _png(fig))


def cartesian_figure(problem: Problem, joint_path_rad: np.ndarray) -> Figure:
    gen = chain_points(problem.robot, np.asarray(joint_path_rad, dtype=float))[:, -1]
    i = np.arange(1, problem.n_knots + 1)
    axes_idx = sorted(problem.task)
    fig, axes = _canvas(len(axes_idx), 1, sharex=True)
    for ax, k in zip(axes, axes_idx):
        ax.plot(i, problem.desired[:, k], "k--", lw=1.5, label="desired")
        ax.plot(i, gen[:, k], "-", color="tab:blue", lw=1, label="generated")
        ax.set_ylabel(f"{AXIS_NAMES[k]} (m)")
        # a coordinate held constant would otherwise be drawn as noise at 1e-10 m
        both = np.concatenate([problem.desired[:, k], gen[:, k]])
        mid, span = (both.max() + both.min()) / 2, both.max() - both.min()
        if span < MIN_SPAN_M:
            ax.set_ylim(mid - MIN_SPAN_M / 2, mid + MIN_SPAN_M / 2)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("path point i")
    axes[0].set_title(f"{problem.name}: desired and generated Cartesian path", fontsize=10)
    return Figure("cartesian.png", "cartesian", "Desired vs generated Cartesian coordinates of the tracked point "
                  "(as Figures 12, 19, 29, 38).", _png(fig))


def joints_figure(problem: Problem, joint_path_rad: np.ndarray, knot_times_s: np.ndarray | None = None) -> Figure:
    """Each joint's path with its limits, against time when the knots have times, else the path point."""
    q = np.rad2deg(np.asarray(joint_path_rad, dtype=float)).T  # one row per joint
    lim = np.rad2deg(problem.limits)
    x = np.arange(1, problem.n_knots + 1) if knot_times_s is None else np.asarray(knot_times_s, dtype=float)
    fig, axes = _canvas(q.shape[0], 1, sharex=True)
    for h, ax in enumerate(axes):
        ax.plot(x, q[h], color="tab:blue", lw=1.5)
        for v in lim[h]:
            ax.axhline(v, color="tab:red", ls="--", lw=1)
        ax.set_ylabel(f"θ{h + 1} (deg)")
        ax.set_title(f"joint {h + 1}: range [{q[h].min():.0f}°, {q[h].max():.0f}°], "
                     f"limits [{lim[h, 0]:.0f}°, {lim[h, 1]:.0f}°]", fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("path point i" if knot_times_s is None else "time t (s)")
    fig.tight_layout()
    return Figure("joints.png", "joints", "Each joint's path with its limits (dashed) "
                  "(as Figures 13, 20, 30, 39).", _png(fig))


VELOCITY_SAMPLES = 400  # dense enough that a peak between knots shows


def velocity_figure(problem: Problem, traj: Trajectory) -> Figure:
    """Each joint's velocity along the timed trajectory (sampled densely, not only at the knots),
    with its limit where one is given."""
    t = np.linspace(traj.time_s[0], traj.time_s[-1], VELOCITY_SAMPLES)
    _, qd, _ = traj.sample(t)
    fig, axes = _canvas(qd.shape[1], 1, sharex=True)
    names = problem.robot.joint_names
    for h, ax in enumerate(axes):
        ax.plot(t, qd[:, h], color="tab:blue", lw=1.5)
        ax.plot(traj.time_s, traj.velocities_rad_s[:, h], ".", color="tab:blue", ms=3)
        if traj.velocity_limits_rad_s is not None:
            for v in (-traj.velocity_limits_rad_s[h], traj.velocity_limits_rad_s[h]):
                ax.axhline(v, color="tab:red", ls="--", lw=1)
        ax.set_ylabel(f"{names[h]} (rad/s)")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time t (s)")
    state = "within" if traj.limits_hold else "BEYOND"
    axes[0].set_title(f"{problem.name}: joint velocities, {traj.method} timing, {traj.duration_s:.3f} s, "
                      f"{state} the limits", fontsize=10)
    fig.tight_layout()
    return Figure("velocity.png", "velocity", "Each joint's velocity along the timed trajectory (dots: the "
                  "path points), with its limit (dashed).", _png(fig))


def knots_figure(problem: Problem, plan: PlanResult) -> Figure:
    h = _history(plan)
    a = np.rad2deg(h.knot_angles_rad)[best_so_far(h.best_fitness)]  # (G, 3 knots, M)
    points = [k + 1 for k in h.knots]
    g = np.arange(a.shape[0])
    fig, axes = _canvas(a.shape[2], 1, sharex=True)
    for j, ax in enumerate(axes):
        for k, point in enumerate(points):
            ax.plot(g, a[:, k, j], lw=1.2, label=f"path point {point}")
        ax.set_ylabel(f"θ{j + 1} (deg)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, ncol=len(points))
    axes[-1].set_xlabel("generation")
    axes[0].set_title(f"{problem.name}: evolution of path points {', '.join(map(str, points))} "
                      "of the best individual so far", fontsize=10)
    return Figure("knots.png", "knots", "Evolution of path points 1, 50 and 100 of each joint "
                  "(as Figures 14, 21, 31, 40).", _png(fig))


def dmin_figure(problem: Problem, plan: PlanResult) -> Figure:
    h = _history(plan)
    d = h.best_dmin_all_m[best_so_far(h.best_fitness)]
    d = np.where(np.isfinite(d), d, np.nan)  # no obstacle: nothing to draw
    fig, (ax,) = _canvas()
    ax.plot(np.arange(len(d)), d, color="tab:blue", lw=1.5, label="D_minAll of the best so far (eq. 10)")
    ax.axhline(problem.safety_distance, color="tab:red", ls="--", lw=1,
               label=f"safety distance ε = {problem.safety_distance:g} m")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("generation")
    ax.set_ylabel("minimum distance (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{problem.name}: evolution of the minimum distance", fontsize=10)
    return Figure("dmin.png", "dmin", "Minimum distance D_minAll of the best individual so far vs generation "
                  "(as Figures 22, 41).", _png(fig))


def run_figures(problem: Problem, plan: PlanResult, solutions: bool = True,
                trajectory: Trajectory | None = None) -> list[Figure]:
    """Every figure of one run (the plan with its history); the velocities too where it was timed."""
    figs = []
    if solutions:
        for k, s in enumerate(plan.solutions, start=1):
            mark = "selected" if s.selected else "not selected"
            label = f" ({s.branch.label})" if s.branch else ""
            figs.append(arm_figure(problem, s.joint_path_rad, f"{problem.name}: solution {k}{label}, {mark}: "
                                   f"{describe(s.criteria, s.criteria.within_limits)}", name=f"solution-{k}.png",
                                   caption=f"Solution {k}{label} ({mark}) drawn at {len(_pose_knots(problem.n_knots))} "
                                   "path points (as Figures 8, 9, 15, 16, 23–26, 32–35)."))
    q = plan.selected.joint_path_rad
    figs += [fitness_figure(problem, plan), deviation_figure(problem, q), cartesian_figure(problem, q),
             joints_figure(problem, q, plan.knot_times_s if trajectory is None else trajectory.time_s),
             knots_figure(problem, plan), dmin_figure(problem, plan)]
    if trajectory is not None:
        figs.append(velocity_figure(problem, trajectory))
    return figs


def branch_file_name(label: str) -> str:
    """The file of a branch's figure: a label such as ``right-arm/elbow-up`` names no folder.

    >>> branch_file_name("right-arm/elbow-up")
    'branch-right-arm-elbow-up.png'
    """
    return f"branch-{label.replace('/', '-')}.png"


def branch_figures(problem: Problem, rows: Sequence[BranchRow],
                   numbers: dict[str, str] | None = None) -> list[Figure]:
    """Closed-form IK branches (``branch_table`` rows) drawn as the arm, as Figures 8, 9, 15, 16, 23–26, 32–35."""
    figs = []
    for r in rows:
        if r.joint_path_rad is None or r.criteria is None:
            continue
        head = (numbers or {}).get(r.label, r.label)
        desc = describe(r.criteria, r.joint_limit_feasible)
        figs.append(arm_figure(problem, r.joint_path_rad, f"{problem.name}: {head}: {desc}",
                               name=branch_file_name(r.label), caption=f"{head}, from closed-form IK: {desc}."))
    return figs


def save_figures(figs: list[Figure], directory: Path) -> list[Path]:
    """Write each figure whole or not at all."""
    directory = Path(directory)
    paths = []
    for f in figs:
        p = directory / f.name
        atomic_write_bytes(p, f.png)
        paths.append(p)
    return paths


def write_run_figures(problem: Problem, plan: PlanResult, directory: Path,
                      trajectory: Trajectory | None = None) -> list[Path]:
    """``cgaplan solve --plots DIR``: every figure of one run as an 800 × 600 PNG in ``directory``."""
    return save_figures(run_figures(problem, plan, trajectory=trajectory), Path(directory))


def with_caption(fig: Figure, caption: str) -> Figure:
    return replace(fig, caption=caption)
