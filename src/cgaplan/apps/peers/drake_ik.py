"""Drake's per-waypoint inverse kinematics with a minimum-distance constraint: the speed peer.

The robot is the URDF of :mod:`.urdf_export` in a ``MultibodyPlant``, its base welded
to the world, the obstacles spheres welded to the world, every robot–robot pair
filtered out.  From each start of the 2^M grid (each joint at 1/4 and 3/4 of its
range) one ``InverseKinematics`` follows the path, reused from waypoint to
waypoint: the tool point in a box of ±``box_m`` on the tracked axes,
``AddMinimumDistanceLowerBoundConstraint(safety distance)``, the joint limits, and
the cost ``||q - q_prev||^2`` warm-started from the previous waypoint (SNOPT).
Starts that reach the same first-knot solution are one branch and are followed
once.  Every branch followed to the end is judged by
:func:`cgaplan.planner.plan.assess`, as cgaplan's own solutions are (tolerance,
limits, jumps, clearance at the knots and over the motion between them), and the
valid one with the largest D_minAll is kept.

Drake's capsules need a radius above zero, and the paper's links are segments
(radius 0).  Growing every link by a margin ``mu`` and shrinking every obstacle by
the same ``mu`` leaves each link–obstacle signed distance
``|c - segment| - (r + mu) - (R - mu)`` exactly as it was (:func:`radius_margin`).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from cgaplan.apps.peers.urdf_export import BASE_LINK, TOOL_LINK, robot_urdf
from cgaplan.model.problem import Problem
from cgaplan.objective.criteria import Criteria
from cgaplan.planner.plan import assess

POSITION_BOX_M = 1e-4  # half side of the tool-point box; ±1e-7 m costs the same time here
# two first-knot solutions this close (mean |dq|, radians) are one branch: the box lets the
# solution move by about box / reach (2e-4 rad for the PUMA), distinct branches differ by > 0.1 rad
SAME_BRANCH_RAD = 1e-2


def radius_margin(link_radii_m, obstacle_radii_m) -> float:
    """The margin ``mu`` added to the links and taken from the obstacles for Drake: 0 when
    every link has a radius, else half the smallest obstacle radius.

    >>> radius_margin([0.0, 0.02], [0.05, 0.07])
    0.025
    >>> radius_margin([0.01, 0.02], [0.05])
    0.0
    """
    links = np.asarray(link_radii_m, dtype=float)
    obstacles = np.asarray(obstacle_radii_m, dtype=float)
    if links.size == 0 or links.min() > 0.0 or obstacles.size == 0:
        return 0.0
    if obstacles.min() <= 0.0:
        raise ValueError("Drake needs a link radius above zero, and a point obstacle leaves no margin "
                         "to take it from: give the links a radius")
    return 0.5 * float(obstacles.min())


def grid_starts(limits_rad) -> np.ndarray:
    """The 2^M starts, each joint at 1/4 or 3/4 of its range: ``(2^M, M)``, first joint slowest.

    >>> grid_starts([[-2.0, 2.0], [0.0, 4.0]]).tolist()
    [[-1.0, 1.0], [-1.0, 3.0], [1.0, 1.0], [1.0, 3.0]]
    """
    lim = np.asarray(limits_rad, dtype=float).reshape(-1, 2)
    levels = lim[:, :1] + (lim[:, 1:] - lim[:, :1]) * np.array([0.25, 0.75])  # (M, 2)
    picks = np.array(list(itertools.product((0, 1), repeat=len(lim))))
    return levels[np.arange(len(lim)), picks]


def position_bounds(point_m, task, box_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corner of the tool-point box: ±``box_m`` on the tracked axes ``task``,
    unbounded on the others.

    >>> lo, hi = position_bounds([0.5, 0.2, 0.0], (0, 1), 1e-3)
    >>> lo.tolist(), hi.tolist()
    ([0.499, 0.199, -inf], [0.501, 0.201, inf])
    """
    p = np.asarray(point_m, dtype=float)
    half = np.full(3, np.inf)
    half[list(task)] = box_m
    return p - half, p + half


def quadratic_error_coefficients(q_prev) -> tuple[np.ndarray, np.ndarray, float]:
    """``(Q, b, c)`` with ``0.5 q^T Q q + b^T q + c = ||q - q_prev||^2`` (Drake's QuadraticCost form).

    >>> Q, b, c = quadratic_error_coefficients([1.0, -2.0])
    >>> Q.tolist(), b.tolist(), c
    ([[2.0, 0.0], [0.0, 2.0]], [-2.0, 4.0], 5.0)
    """
    q = np.asarray(q_prev, dtype=float)
    return 2.0 * np.eye(q.size), -2.0 * q, float(q @ q)


def is_new_branch(q_rad, known_rad, same_branch_rad: float) -> bool:
    """Whether joints ``q_rad`` are at least ``same_branch_rad`` (mean |dq|, as
    :func:`cgaplan.cga.operators.curve_distance` measures) from each of ``known_rad``.

    >>> is_new_branch([0.0, 1.0], [[0.0, 1.004], [2.0, -1.0]], 1e-2)
    False
    >>> is_new_branch([0.0, 1.0], [[2.0, -1.0]], 1e-2)
    True
    """
    q = np.asarray(q_rad, dtype=float)
    return all(float(np.abs(q - np.asarray(k)).mean()) >= same_branch_rad for k in known_rad)


@dataclass(frozen=True)
class DrakeModel:
    """The plant of one problem: ``index[k]`` is joint ``k``'s place in Drake's position vector."""

    plant: Any
    diagram: Any
    context: Any
    plant_context: Any
    tool_frame: Any
    index: np.ndarray
    radius_margin_m: float


def build_model(problem: Problem) -> DrakeModel:
    """The robot of :func:`robot_urdf` and the obstacles in a Drake plant, robot–robot pairs filtered."""
    from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, Sphere
    from pydrake.math import RigidTransform
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
    from pydrake.systems.framework import DiagramBuilder

    mu = radius_margin(problem.link_radii, problem.obstacle_radii)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    (model,) = Parser(plant).AddModelsFromString(robot_urdf(problem.robot, mu), "urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(BASE_LINK, model))
    for i, (centre, radius) in enumerate(zip(problem.obstacle_centres, problem.obstacle_radii)):
        plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(centre), Sphere(radius - mu),
                                        f"obstacle{i}", CoulombFriction(0.0, 0.0))
    plant.Finalize()
    robot_geometry = [g for b in plant.GetBodyIndices(model)
                      for g in plant.GetCollisionGeometriesForBody(plant.get_body(b))]
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(GeometrySet(robot_geometry)))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    index = np.array([plant.GetJointByName(n, model).position_start() for n in problem.robot.joint_names])
    return DrakeModel(plant, diagram, context, plant.GetMyMutableContextFromRoot(context),
                      plant.GetFrameByName(TOOL_LINK, model), index, mu)


class WaypointIK:
    """One ``InverseKinematics`` for one start, reused along the path: only the box and the
    cost's centre change from waypoint to waypoint."""

    def __init__(self, model: DrakeModel, problem: Problem, box_m: float) -> None:
        from pydrake.multibody.inverse_kinematics import InverseKinematics
        from pydrake.solvers import SnoptSolver

        self.model, self.task, self.box_m = model, problem.task, box_m
        m = problem.n_joints
        # Any: pydrake's stubs type array arguments as ndarray[float64, ...], which no array matches
        self.ik = cast(Any, InverseKinematics(model.plant, model.plant_context))
        lo, hi = position_bounds(problem.desired[0], self.task, box_m)
        self.position = self.ik.AddPositionConstraint(model.tool_frame, np.zeros(3),
                                                      model.plant.world_frame(), lo, hi)
        if len(problem.obstacle_radii):
            self.ik.AddMinimumDistanceLowerBoundConstraint(problem.safety_distance)
        self.cost = self.ik.prog().AddQuadraticErrorCost(np.eye(m), np.zeros(m), self.ik.q())
        self.solver = cast(Any, SnoptSolver())
        if not self.solver.available():
            raise RuntimeError("this Drake build has no SNOPT")

    def solve(self, point_m: np.ndarray, q_prev: np.ndarray) -> np.ndarray | None:
        """Joints (cgaplan's order) putting the tool in the box around ``point_m``, nearest
        ``q_prev`` and started there; None when SNOPT finds no feasible point."""
        idx = self.model.index
        guess = np.empty_like(q_prev)
        guess[idx] = q_prev
        self.position.evaluator().set_bounds(*position_bounds(point_m, self.task, self.box_m))
        self.cost.evaluator().UpdateCoefficients(*quadratic_error_coefficients(guess))
        result = self.solver.Solve(self.ik.prog(), guess, None)
        if not result.is_success():
            return None
        return np.asarray(result.GetSolution(self.ik.q()))[idx]

    def follow(self, desired: np.ndarray, q1: np.ndarray) -> np.ndarray | None:
        """The joint path ``(N_k, M)`` from first-knot joints ``q1`` along ``desired``, or None
        when a waypoint fails."""
        path = [q1]
        for point in desired[1:]:
            q = self.solve(point, path[-1])
            if q is None:
                return None
            path.append(q)
        return np.array(path)


@dataclass(frozen=True)
class DrakeResult:
    """The peer's outcome: ``branches`` distinct at the first knot, ``completed`` of them
    followed to the last knot, the selected (safest valid, else safest) path and its criteria."""

    success: bool
    wall_time_s: float
    branches: int
    completed: int
    joint_path_rad: np.ndarray | None  # (N_k, M)
    criteria: Criteria | None

    def to_json(self) -> dict:
        return {"success": self.success, "wall_time_s": self.wall_time_s, "branches": self.branches,
                "completed": self.completed,
                "criteria": None if self.criteria is None else self.criteria.to_json(),
                "joint_path_rad": None if self.joint_path_rad is None else self.joint_path_rad.tolist()}


def unsupported(problem: Problem) -> list[str]:
    """What of ``problem`` the peer does not model: it sees spheres and a position task only."""
    out = []
    if problem.shapes or problem.meshes:
        out.append("obstacles other than spheres")
    if problem.self_collision:
        out.append("self-collision")
    if problem.orientation.tracked:
        out.append(f"a {problem.orientation.kind} task")
    if problem.start is not None:
        out.append("a start pose")
    return out


def plan_drake(problem: Problem, box_m: float = POSITION_BOX_M,
               same_branch_rad: float = SAME_BRANCH_RAD) -> DrakeResult:
    """Plan ``problem`` with Drake's per-waypoint IK; the wall time covers building the
    plant, every solve and the assessment.  A problem with more than the peer models is a
    ValueError (:func:`unsupported`)."""
    missing = unsupported(problem)
    if missing:
        raise ValueError(f"{problem.name}: the Drake peer does not model {', '.join(missing)}")
    t0 = time.perf_counter()
    model = build_model(problem)
    firsts: list[np.ndarray] = []
    paths = []
    for start in grid_starts(problem.limits):
        ik = WaypointIK(model, problem, box_m)
        q1 = ik.solve(problem.desired[0], start)
        if q1 is None or not is_new_branch(q1, firsts, same_branch_rad):
            continue  # no first knot from here, or a branch already followed
        firsts.append(q1)
        path = ik.follow(problem.desired, q1)
        if path is not None:
            paths.append(path)
    sols = [assess(problem, p) for p in paths]
    valid = [s for s in sols if s.criteria.valid]
    best = max(valid or sols, key=lambda s: s.criteria.dmin_all_m, default=None)
    return DrakeResult(success=bool(valid), wall_time_s=time.perf_counter() - t0, branches=len(firsts),
                       completed=len(paths), joint_path_rad=None if best is None else best.joint_path_rad,
                       criteria=None if best is None else best.criteria)
