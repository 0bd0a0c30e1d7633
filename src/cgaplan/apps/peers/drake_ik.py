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

An orientation task adds one constraint between the tool frame and a target frame
welded to the world (:data:`TARGET_FRAME`): for a pose task
``AddOrientationConstraint`` (the angle between the tool's rotation and the knot's
desired one at most ``angle_bound_rad``), for an axis task
``AddAngleBetweenVectorsConstraint`` (the tool's z axis within ``angle_bound_rad`` of
the knot's axis, the target's z; the spin about it is free, so from the start grid
the IK reaches many distinct first knots on the continuum and follows each).  The
bound is :data:`ANGLE_BOUND_SHARE` of the problem's orientation tolerance unless
given.  Neither constraint takes a new desired orientation once built (pydrake
exposes only its bounds: those of the trace, or of the cosine), so the desired
orientation lives in the target frame's pose instead: a ``FixedOffsetFrame``'s pose
is a parameter of the plant context the IK evaluates in, and ``SetPoseInParentFrame``
moves it from waypoint to waypoint, the IK, its constraints and SNOPT's program kept.

Drake's capsules need a radius above zero, and the paper's links are segments
(radius 0).  Growing every link by a margin ``mu`` and shrinking every obstacle by
the same ``mu`` leaves each link–obstacle signed distance
``|c - segment| - (r + mu) - (R - mu)`` exactly as it was (:func:`radius_margin`).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, replace
from typing import Any, cast

import numpy as np

from cgaplan.apps.peers.urdf_export import BASE_LINK, TOOL_LINK, robot_urdf
from cgaplan.model.problem import Problem
from cgaplan.model.robot import rotation_z_to
from cgaplan.objective.criteria import Criteria
from cgaplan.planner.plan import assess

POSITION_BOX_M = 1e-4  # half side of the tool-point box; ±1e-7 m costs the same time here
# two first-knot solutions this close (mean |dq|, radians) are one branch: the box lets the
# solution move by about box / reach (2e-4 rad for the PUMA), distinct branches differ by > 0.1 rad
SAME_BRANCH_RAD = 1e-2
TARGET_FRAME = "target"  # welded to the world; its rotation is the knot's desired orientation
# the orientation bound, a share of the problem's orientation tolerance: SNOPT meets a bound of
# the whole tolerance only to its feasibility tolerance, which lands the angle 1e-7 to 1e-6 rad
# beyond it (the pose case of the benchmark: 0.5000076 deg), and cgaplan's assessment then calls
# the path invalid; 0.9 leaves 0.05 deg of the 0.5 deg default, as the position box leaves most
# of the position tolerance (and costs no more time than 0.999 there)
ANGLE_BOUND_SHARE = 0.9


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


def target_rotations(problem: Problem) -> np.ndarray | None:
    """The target frame's rotation at each knot, ``(N_k, 3, 3)``: the desired rotations of a
    pose task, for an axis task a rotation whose z column is the knot's axis
    (:func:`~cgaplan.model.robot.rotation_z_to`; its spin does not matter); None for a
    position task.

    >>> from cgaplan.model.problem import OrientationTask
    >>> from cgaplan.model.robot import planar_2r
    >>> p = Problem("p", planar_2r(), np.zeros((1, 3)), (0, 1), np.zeros((0, 3)), [],
    ...             orientation=OrientationTask("axis", axes=np.array([[0.0, 1.0, 0.0]])))
    >>> target_rotations(p)[0, :, 2].tolist()
    [0.0, 1.0, 0.0]
    """
    task = problem.orientation
    if task.rotations is not None:
        return task.rotations
    if task.axes is not None:
        return np.array([rotation_z_to(a) for a in task.axes])
    return None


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
    target_frame: Any  # the FixedOffsetFrame of TARGET_FRAME on the world
    index: np.ndarray
    radius_margin_m: float


def build_model(problem: Problem) -> DrakeModel:
    """The robot of :func:`robot_urdf` and the obstacles in a Drake plant, robot–robot pairs filtered."""
    from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, Sphere
    from pydrake.math import RigidTransform
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
    from pydrake.multibody.tree import FixedOffsetFrame
    from pydrake.systems.framework import DiagramBuilder

    mu = radius_margin(problem.link_radii, problem.obstacle_radii)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    (model,) = Parser(plant).AddModelsFromString(robot_urdf(problem.robot, mu), "urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(BASE_LINK, model))
    for i, (centre, radius) in enumerate(zip(problem.obstacle_centres, problem.obstacle_radii)):
        plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(centre), Sphere(radius - mu),
                                        f"obstacle{i}", CoulombFriction(0.0, 0.0))
    target = plant.AddFrame(FixedOffsetFrame(TARGET_FRAME, plant.world_frame(), RigidTransform()))
    plant.Finalize()
    robot_geometry = [g for b in plant.GetBodyIndices(model)
                      for g in plant.GetCollisionGeometriesForBody(plant.get_body(b))]
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(GeometrySet(robot_geometry)))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    index = np.array([plant.GetJointByName(n, model).position_start() for n in problem.robot.joint_names])
    return DrakeModel(plant, diagram, context, plant.GetMyMutableContextFromRoot(context),
                      plant.GetFrameByName(TOOL_LINK, model), target, index, mu)


class WaypointIK:
    """One ``InverseKinematics`` for one start, reused along the path: only the box, the
    target frame's pose (an orientation task) and the cost's centre change from waypoint
    to waypoint."""

    def __init__(self, model: DrakeModel, problem: Problem, box_m: float,
                 angle_bound_rad: float | None = None, min_distance_m: float | None = None) -> None:
        from pydrake.math import RotationMatrix
        from pydrake.multibody.inverse_kinematics import InverseKinematics
        from pydrake.solvers import SnoptSolver

        self.model, self.task, self.box_m = model, problem.task, box_m
        self.desired, self.targets = problem.desired, target_rotations(problem)
        m = problem.n_joints
        # Any: pydrake's stubs type array arguments as ndarray[float64, ...], which no array matches
        self.ik = cast(Any, InverseKinematics(model.plant, model.plant_context))
        lo, hi = position_bounds(problem.desired[0], self.task, box_m)
        self.position = self.ik.AddPositionConstraint(model.tool_frame, np.zeros(3),
                                                      model.plant.world_frame(), lo, hi)
        bound = (ANGLE_BOUND_SHARE * problem.orientation.tolerance_rad if angle_bound_rad is None
                 else angle_bound_rad)
        z = np.array([0.0, 0.0, 1.0])
        if problem.orientation.kind == "pose":
            self.ik.AddOrientationConstraint(model.target_frame, RotationMatrix(), model.tool_frame,
                                             RotationMatrix(), bound)
        elif problem.orientation.kind == "axis":
            self.ik.AddAngleBetweenVectorsConstraint(model.target_frame, z, model.tool_frame, z, 0.0, bound)
        if len(problem.obstacle_radii):
            self.ik.AddMinimumDistanceLowerBoundConstraint(
                problem.safety_distance if min_distance_m is None else min_distance_m)
        self.cost = self.ik.prog().AddQuadraticErrorCost(np.eye(m), np.zeros(m), self.ik.q())
        self.solver = cast(Any, SnoptSolver())
        if not self.solver.available():
            raise RuntimeError("this Drake build has no SNOPT")

    def solve(self, knot: int, q_prev: np.ndarray) -> np.ndarray | None:
        """Joints (cgaplan's order) putting the tool in the box around knot ``knot``'s point
        (and within the angle bound of its orientation), nearest ``q_prev`` and started
        there; None when SNOPT finds no feasible point."""
        from pydrake.math import RigidTransform, RotationMatrix

        idx = self.model.index
        guess = np.empty_like(q_prev)
        guess[idx] = q_prev
        self.position.evaluator().set_bounds(*position_bounds(self.desired[knot], self.task, self.box_m))
        if self.targets is not None:
            pose = cast(Any, RigidTransform)(RotationMatrix(self.targets[knot]), np.zeros(3))
            self.model.target_frame.SetPoseInParentFrame(self.model.plant_context, pose)
        self.cost.evaluator().UpdateCoefficients(*quadratic_error_coefficients(guess))
        result = self.solver.Solve(self.ik.prog(), guess, None)
        if not result.is_success():
            return None
        return np.asarray(result.GetSolution(self.ik.q()))[idx]

    def follow(self, q1: np.ndarray) -> np.ndarray | None:
        """The joint path ``(N_k, M)`` from first-knot joints ``q1`` along the path, or None
        when a waypoint fails."""
        path = [q1]
        for knot in range(1, len(self.desired)):
            q = self.solve(knot, path[-1])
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
    """What of ``problem`` the peer does not model: it sees spheres, and a position, pose or
    axis task from a free start."""
    out = []
    if problem.shapes or problem.meshes:
        out.append("obstacles other than spheres")
    if problem.self_collision:
        out.append("self-collision")
    if problem.start is not None:
        out.append("a start pose")
    return out


def plan_drake(problem: Problem, box_m: float = POSITION_BOX_M,
               same_branch_rad: float = SAME_BRANCH_RAD, angle_bound_rad: float | None = None) -> DrakeResult:
    """Plan ``problem`` with Drake's per-waypoint IK; the wall time covers building the
    plant, every solve and the assessment.  ``angle_bound_rad`` bounds the orientation
    error of a pose or axis task (None: :data:`ANGLE_BOUND_SHARE` of the problem's
    orientation tolerance).  A problem with more than the peer models is a ValueError
    (:func:`unsupported`)."""
    _check(problem)
    t0 = time.perf_counter()
    return _plan(build_model(problem), problem, t0, box_m, same_branch_rad, angle_bound_rad, None)


def _check(problem: Problem) -> None:
    missing = unsupported(problem)
    if missing:
        raise ValueError(f"{problem.name}: the Drake peer does not model {', '.join(missing)}")


def _plan(model: DrakeModel, problem: Problem, t0: float, box_m: float, same_branch_rad: float,
          angle_bound_rad: float | None, min_distance_m: float | None) -> DrakeResult:
    """:func:`plan_drake` on a built model, the minimum-distance bound ``min_distance_m`` (None: the
    safety distance); every path judged by cgaplan's assessment of ``problem`` itself."""
    firsts: list[np.ndarray] = []
    paths = []
    for start in grid_starts(problem.limits):
        ik = WaypointIK(model, problem, box_m, angle_bound_rad, min_distance_m)
        q1 = ik.solve(0, start)
        if q1 is None or not is_new_branch(q1, firsts, same_branch_rad):
            continue  # no first knot from here, or a branch already followed
        firsts.append(q1)
        path = ik.follow(q1)
        if path is not None:
            paths.append(path)
    sols = [assess(problem, p) for p in paths]
    valid = [s for s in sols if s.criteria.valid]
    best = max(valid or sols, key=lambda s: s.criteria.dmin_all_m, default=None)
    return DrakeResult(success=bool(valid), wall_time_s=time.perf_counter() - t0, branches=len(firsts),
                       completed=len(paths), joint_path_rad=None if best is None else best.joint_path_rad,
                       criteria=None if best is None else best.criteria)


CLEARANCE_RESOLUTION_M = 1e-3  # the clearance peer's bisection stops when its bracket is this narrow
MAX_PROBES = 40  # and in any case after this many plans


@dataclass(frozen=True)
class ClearanceResult:
    """The clearance peer's outcome (:func:`plan_drake_clearance`): the safest valid plan found,
    its time counting every probe, and each probe's ``(bound, D_minAll of its safest valid path,
    or None)``, in the order run."""

    best: DrakeResult
    wall_time_s: float
    probes: tuple[tuple[float, float | None], ...]

    def to_json(self) -> dict:
        return {"wall_time_s": self.wall_time_s, "best": self.best.to_json(),
                "probes": [list(p) for p in self.probes]}


def plan_drake_clearance(problem: Problem, resolution_m: float = CLEARANCE_RESOLUTION_M,
                         box_m: float = POSITION_BOX_M, same_branch_rad: float = SAME_BRANCH_RAD,
                         angle_bound_rad: float | None = None) -> ClearanceResult:
    """Drake's best clearance with its IK: the minimum-distance bound of :func:`plan_drake` raised
    until no start is followed to a valid path, the largest bound that is by bisection.

    Each probe plans from every start with the bound ``d`` in place of the safety distance.  From
    the plain plan's D_minAll ``lo`` (feasible) the bound doubles while a probe succeeds (each
    success raises ``lo`` to its safest path's D_minAll, at least ``d``), then the bracket
    ``[lo, hi)`` is halved until it is ``resolution_m`` wide.  This is what a Drake user with a
    redundant arm does for clearance (the bound is a constraint, not an objective); the time
    counts the model's build once and every probe.  With no valid plain plan, that is the result."""
    _check(problem)
    t0 = time.perf_counter()
    model = build_model(problem)
    best = _plan(model, problem, t0, box_m, same_branch_rad, angle_bound_rad, None)

    def clearance(r: DrakeResult) -> float | None:
        return r.criteria.dmin_all_m if r.success and r.criteria is not None else None

    found = clearance(best)
    probes: list[tuple[float, float | None]] = [(problem.safety_distance, found)]
    if found is None or not len(problem.obstacle_radii):
        return ClearanceResult(best, time.perf_counter() - t0, tuple(probes))
    lo, hi = found, None
    while (hi is None or hi - lo > resolution_m) and len(probes) < MAX_PROBES:
        bound = 2.0 * max(lo, resolution_m) if hi is None else 0.5 * (lo + hi)
        r = _plan(model, problem, t0, box_m, same_branch_rad, angle_bound_rad, bound)
        got = clearance(r)
        probes.append((bound, got))
        if got is None:
            hi = bound
            continue
        if got > lo:
            lo, best = got, r
        if hi is not None and lo >= hi:
            hi = None  # a path clearer than the bracket's top: double again from it
    return ClearanceResult(replace(best, wall_time_s=time.perf_counter() - t0), time.perf_counter() - t0,
                           tuple(probes))
