"""The objective, eq. 13–19, plain numpy: the reference for the compiled kernel.

All functions take whole populations of joint paths, shape ``(N_p, M, N_k)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from cgaplan.model.geometry import centre_distance
from cgaplan.model.kinematics import population_points, tool_frame
from cgaplan.model.problem import OrientationTask, PenaltyWeights, Problem
from cgaplan.model.shapes import (Box, Capsule, Cylinder, Plane, capsule_box_distance,
                                  capsule_capsule_distance, capsule_cylinder_distance,
                                  capsule_plane_distance, segment_segment_distance)
from cgaplan.model.task import angle_between_axes, rotation_angle

# the signed link-capsule distance to each kind of shape (cgaplan.model.shapes)
CAPSULE_DISTANCE: dict[type, Callable[..., np.ndarray]] = {Box: capsule_box_distance, Capsule: capsule_capsule_distance,
                    Cylinder: capsule_cylinder_distance, Plane: capsule_plane_distance}


def point_deviation(desired_task: np.ndarray, generated_task: np.ndarray) -> np.ndarray:
    """E(i) = sum_k |P_dc(k, i) - P_gc(k, i)|, eq. 13 (L1 over the tracked coordinates).

    >>> point_deviation(np.array([[0.0, 0.0]]), np.array([[0.003, -0.004]])).round(12).tolist()
    [0.007]
    """
    return np.sum(np.abs(desired_task - generated_task), axis=-1)


def orientation_error(task: OrientationTask, rotations: np.ndarray, knots=slice(None)) -> np.ndarray:
    """The tool's angle error, radians, for tool rotations ``(..., n, 3, 3)`` at ``knots`` (default: all).

    A pose: the geodesic angle between the desired and the tool rotation; an axis:
    the angle between the desired direction and the tool's z axis (the rotation's
    last column).  Zero when only positions are tracked.

    >>> import math
    >>> from cgaplan.model.task import rpy_to_matrix
    >>> turned = rpy_to_matrix([[0.0, 0.0, 0.25], [0.25, 0.0, 0.0]])   # about z, about x
    >>> pose = OrientationTask("pose", rotations=np.stack([np.eye(3)] * 2))
    >>> axis = OrientationTask("axis", axes=np.array([[0.0, 0.0, 1.0]] * 2))
    >>> orientation_error(pose, turned).round(12).tolist(), orientation_error(axis, turned).round(12).tolist()
    ([0.25, 0.25], [0.0, 0.25])
    """
    if task.rotations is not None:
        return rotation_angle(task.rotations[knots], rotations)
    if task.axes is not None:
        return angle_between_axes(rotations[..., :, 2], task.axes[knots])
    return np.zeros(rotations.shape[:-2])


def knot_deviation(position_dev: np.ndarray, angle_rad: np.ndarray, scale_m_per_rad: float) -> np.ndarray:
    """E(i) of a task that tracks the orientation: eq. 13's position deviation plus
    ``scale * angle`` (:attr:`cgaplan.model.problem.Problem.orientation_scale_m_per_rad`).

    >>> float(knot_deviation(np.array(0.0004), np.array(np.radians(0.25)), 0.001 / np.radians(0.5)))
    0.0009
    """
    return position_dev + scale_m_per_rad * angle_rad


def total_deviation(point_dev: np.ndarray) -> np.ndarray:
    """E = sum_i E(i), eq. 14."""
    return np.sum(point_dev, axis=-1)


def penalty(dmin_all, n_col, n_knots: int, eps: float, w: PenaltyWeights = PenaltyWeights()):
    """Penalty P of eq. 16–18 (digest item 4: eq. 18 divides by N_k).

    Zero once ``D_minAll >= eps``; otherwise ``P_min + w_D (eps - D_minAll)/eps + w_NC N_col/N_k``.

    >>> float(penalty(0.02, 0, 100, 0.01))
    0.0
    >>> float(penalty(0.005, 0, 100, 0.01))   # 0.2 + 0.3 * 0.5
    0.35
    >>> float(penalty(-0.01, 100, 100, 0.01))  # 0.2 + 0.3 * 2 + 0.5 * 1
    1.3
    """
    dmin_all = np.asarray(dmin_all, dtype=float)
    p = w.p_min + w.w_dmin * (eps - dmin_all) / eps + w.w_nc * np.asarray(n_col) / n_knots
    return np.where(dmin_all >= eps, 0.0, p)


def fitness(total_dev, pen):
    """F = 1 / (1 + E + P), eq. 15.

    >>> float(fitness(0.25, 0.75))
    0.5
    """
    return 1.0 / (1.0 + np.asarray(total_dev) + np.asarray(pen))


@dataclass
class Evaluation:
    """Per-individual objective values of a population (all arrays of length N_p)."""

    fitness: np.ndarray
    total_deviation: np.ndarray
    max_deviation: np.ndarray
    penalty: np.ndarray
    dmin_all: np.ndarray
    dmin_point: np.ndarray  # 0-based knot index of D_minAll
    n_col: np.ndarray
    dcentre_all: np.ndarray  # least zero-radius distance to a sphere's centre (inf: no sphere)
    dcentre_point: np.ndarray
    point_deviation: np.ndarray  # (N_p, N_k): E(i), the orientation term included
    # (N_p, N_k): least D_min at each knot over links and obstacles of every kind, and self pairs
    knot_clearance: np.ndarray
    jumps: np.ndarray | None = None  # knot steps above max_joint_step, when counted
    # the tool's angle error at each knot (N_p, N_k) and its largest, radians; left out (as
    # hand-made evaluations do), zeros: the orientation is free
    orientation_error: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    max_orientation_error: np.ndarray = field(default_factory=lambda: np.zeros(0))
    orientation_tolerance_rad: float | None = None  # what they are judged against (None: free)

    def __post_init__(self) -> None:
        if self.orientation_error.size == 0:
            self.orientation_error = np.zeros(np.shape(self.point_deviation))
        if self.max_orientation_error.size == 0:
            self.max_orientation_error = np.zeros(np.shape(self.fitness))

    def take(self, idx) -> "Evaluation":
        return Evaluation(**{k: v[idx] if isinstance(v, np.ndarray) else v for k, v in self.__dict__.items()})


def clearance(problem: Problem, population: np.ndarray):
    """D_min per individual, knot, link and sphere (eq. 10), with the centre distances.

    Returns ``(dmin, dm, points)``: each of the first two ``(N_p, N_k, L, O)``, the chain
    points ``(N_p, N_k, n_points, 3)``.  The other shapes: :func:`world_knot_clearance`.
    """
    pts = population_points(problem.robot, population)
    ends = problem.robot.chain.link_ends  # each link joins two chain points
    p1 = pts[:, :, ends[:, 0], None, :]
    p2 = pts[:, :, ends[:, 1], None, :]
    c = problem.obstacle_centres[None, None, None, :, :]
    dm = centre_distance(p1, p2, c)
    dmin = dm - (problem.link_radii[:, None] + problem.obstacle_radii[None, :])
    return dmin, dm, pts


def shape_clearance(problem: Problem, points: np.ndarray) -> np.ndarray:
    """Signed distance of every link capsule to every search shape (``problem.search_shapes``: boxes,
    capsules, cylinders, planes, mesh cover boxes), ``(..., L, n_shapes)``, from chain points ``(..., n_points, 3)``.

    A link along x from the origin to (1, 0, 0), radius 0.1, 0.5 m above a floor:

    >>> from cgaplan.model.robot import planar_2r
    >>> pr = Problem("f", planar_2r(link_radius=0.1), np.zeros((1, 3)), (0,), np.zeros((0, 3)), [],
    ...              shapes=(Plane([0, 0, -0.5], [0, 0, 1]),))
    >>> shape_clearance(pr, np.array([[0.0, 0, 0], [1, 0, 0], [1, 0, 0]])).round(12).tolist()
    [[0.4], [0.4]]
    """
    ends = problem.robot.chain.link_ends
    p1, p2 = points[..., ends[:, 0], :], points[..., ends[:, 1], :]
    out = np.empty(p1.shape[:-1] + (len(problem.search_shapes),))
    for j, shape in enumerate(problem.search_shapes):
        out[..., j] = CAPSULE_DISTANCE[type(shape)](p1, p2, problem.link_radii, shape)
    return out


def self_clearance(problem: Problem, points: np.ndarray) -> np.ndarray:
    """Signed distance between the two link capsules of every checked pair (``problem.self_pairs``),
    ``(..., S)``: segment-segment distance minus both radii, the formula of
    :func:`~cgaplan.model.shapes.capsule_capsule_distance` with both segments moving.

    Two parallel links 1 m apart, radii 0.1 and 0.2:

    >>> float(self_clearance_of(np.array([[0.0, 0, 0], [2, 0, 0], [1, 1, 0], [3, 1, 0]]),
    ...                         np.array([[0, 1], [2, 3]]), np.array([0.1, 0.2]), np.array([[0, 1]]))[0])
    0.7
    """
    return self_clearance_of(points, problem.robot.chain.link_ends, problem.link_radii, problem.self_pairs)


def self_clearance_of(points: np.ndarray, link_ends: np.ndarray, link_radii: np.ndarray,
                      pairs: np.ndarray) -> np.ndarray:
    """:func:`self_clearance` from plain arrays: chain points ``(..., n_points, 3)``, ``link_ends``
    ``(L, 2)``, ``link_radii`` ``(L,)``, ``pairs`` ``(S, 2)`` link indices; ``(..., S)``."""
    if not len(pairs):  # no pair to check (a 2R, the paper's robots): skip the distance's dozens of ops
        return np.zeros(points.shape[:-2] + (0,))
    a, b = link_ends[pairs[:, 0]], link_ends[pairs[:, 1]]
    d = segment_segment_distance(points[..., a[:, 0], :], points[..., a[:, 1], :],
                                 points[..., b[:, 0], :], points[..., b[:, 1], :])
    return d - (link_radii[pairs[:, 0]] + link_radii[pairs[:, 1]])


def world_knot_clearance(problem: Problem, points: np.ndarray, shapes=None) -> np.ndarray:
    """Least signed distance at each knot over the links against the search shapes and the
    checked self pairs, ``(...)`` from chain points ``(..., n_points, 3)``; ``inf`` with neither.
    ``shapes``: the function giving the shape distances (default :func:`shape_clearance`; the
    redundancy stage passes its compiled twin)."""
    lead = points.shape[:-2]
    per_link = (shape_clearance if shapes is None else shapes)(problem, points)
    shapes = per_link.reshape(lead + (per_link.shape[-1] * per_link.shape[-2],))
    own = self_clearance(problem, points)
    return np.concatenate([shapes, own], axis=-1).min(axis=-1, initial=np.inf)


def knot_clearance_of(problem: Problem, dmin: np.ndarray, points: np.ndarray, shapes=None) -> np.ndarray:
    """D_min at each knot, ``(N_p, N_k)``, from :func:`clearance`'s sphere distances ``dmin`` and chain
    ``points``: the least over links of the spheres, the other shapes and the self pairs (the
    clearance D_minAll is the least of); ``inf`` with no obstacle."""
    n_p, n_k = dmin.shape[:2]
    spheres = np.full((n_p, n_k), np.inf) if dmin.shape[-1] == 0 or dmin.shape[-2] == 0 \
        else dmin.reshape(n_p, n_k, -1).min(axis=-1)
    # the other shapes and the self pairs count in D_minAll; the centre distance stays the spheres'
    return np.minimum(spheres, world_knot_clearance(problem, points, shapes))


def knot_clearance(problem: Problem, population: np.ndarray, shapes=None) -> np.ndarray:
    """D_min at each knot of a population ``(N_p, M, N_k)``: ``(N_p, N_k)``, as :func:`evaluate` reports it
    (``shapes`` as for :func:`world_knot_clearance`)."""
    dmin, _, pts = clearance(problem, np.asarray(population, dtype=float))
    return knot_clearance_of(problem, dmin, pts, shapes)


def evaluate(problem: Problem, population: np.ndarray) -> Evaluation:
    """Evaluate a population ``(N_p, M, N_k)``: deviation, clearance, penalty and fitness.

    ``max_deviation`` is the largest position deviation (eq. 13); when the task tracks
    the orientation, ``point_deviation`` and the fitness add its term (:func:`knot_deviation`).
    """
    population = np.asarray(population, dtype=float)
    n_p, _, n_k = population.shape
    dmin, dm, pts = clearance(problem, population)
    generated = pts[:, :, -1, :][:, :, list(problem.task)]
    e_pos = point_deviation(problem.desired_task[None], generated)
    task = problem.orientation
    if task.tracked:
        rotations = tool_frame(problem.robot, np.swapaxes(population, -1, -2))[..., :3, :3]
        angle = orientation_error(task, rotations)
        e_i = knot_deviation(e_pos, angle, problem.orientation_scale_m_per_rad)
    else:
        angle = np.zeros((n_p, n_k))
        e_i = e_pos
    e = total_deviation(e_i)
    if dmin.shape[-1] == 0 or dmin.shape[-2] == 0:
        dm_knot = np.full((n_p, n_k), np.inf)
    else:
        dm_knot = dm.reshape(n_p, n_k, -1).min(axis=-1)
    dmin_knot = knot_clearance_of(problem, dmin, pts)
    dmin_point = np.argmin(dmin_knot, axis=1)
    dmin_all = dmin_knot[np.arange(n_p), dmin_point]
    dc_point = np.argmin(dm_knot, axis=1)
    n_col = np.sum(dmin_knot <= 0.0, axis=1)
    pen = penalty(dmin_all, n_col, n_k, problem.safety_distance, problem.penalty)
    return Evaluation(
        fitness=fitness(e, pen),
        total_deviation=e,
        max_deviation=e_pos.max(axis=1),
        penalty=pen,
        dmin_all=dmin_all,
        dmin_point=dmin_point,
        n_col=n_col,
        dcentre_all=dm_knot[np.arange(n_p), dc_point],
        dcentre_point=dc_point,
        point_deviation=e_i,
        knot_clearance=dmin_knot,
        orientation_error=angle,
        max_orientation_error=angle.max(axis=1),
        orientation_tolerance_rad=task.tolerance_rad if task.tracked else None,
    )
