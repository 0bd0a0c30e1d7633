"""The compiled problem: a validated scenario turned into plain arrays.

Everything the optimiser's inner loop reads lives here, in the layout the
numpy reference (:mod:`cgaplan.objective`) and the compiled kernel
(:mod:`cgaplan.kernel`) share.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Iterable, Literal, Union

import numpy as np

from cgaplan.model.robot import Robot
from cgaplan.model.shapes import Box, Capsule, Cylinder, Plane, Sphere

if TYPE_CHECKING:  # mesh.py needs the 'cells' extra (trimesh, coal); only meshes load it
    from cgaplan.model.mesh import Mesh, MeshCover

TASK_AXES = {"x": 0, "y": 1, "z": 2}
TaskKind = Literal["position", "pose", "axis"]
DEFAULT_ORIENTATION_TOLERANCE_RAD = math.radians(0.5)


@dataclass(frozen=True, eq=False)
class OrientationTask:
    """What the tool's orientation must follow, besides the tracked position coordinates.

    ``kind``: ``"position"``, the orientation is free (the paper's task); ``"pose"``, the
    whole tool rotation follows ``rotations`` (N_k, 3, 3), one desired rotation per knot;
    ``"axis"``, the tool's z axis follows the unit directions ``axes`` (N_k, 3) and the
    spin about it is free.  ``tolerance_rad`` is the largest angle error at a knot a
    solution may have (the geodesic angle for a pose, the angle between the axes for
    an axis).

    >>> OrientationTask("axis", axes=np.array([[0.0, 0.0, -2.0]])).axes.tolist()
    [[0.0, 0.0, -1.0]]
    """

    kind: TaskKind = "position"
    rotations: np.ndarray | None = None
    axes: np.ndarray | None = None
    tolerance_rad: float = DEFAULT_ORIENTATION_TOLERANCE_RAD

    def __post_init__(self) -> None:
        takes = {"position": "neither rotations nor axes", "pose": "rotations and no axes",
                 "axis": "axes and no rotations"}
        if self.kind not in takes:
            raise ValueError(f"task: unknown kind {self.kind!r}, expected one of {sorted(takes)}")
        given = (self.rotations is not None, self.axes is not None)
        if given != (self.kind == "pose", self.kind == "axis"):
            raise ValueError(f"task: a {self.kind!r} task takes {takes[self.kind]}")
        if not (math.isfinite(self.tolerance_rad) and self.tolerance_rad > 0.0):
            raise ValueError(f"orientation_tolerance: {self.tolerance_rad} rad, expected a positive angle")
        if self.rotations is not None:
            r = np.ascontiguousarray(self.rotations, dtype=float)
            if r.ndim != 3 or r.shape[1:] != (3, 3) or not np.all(np.isfinite(r)):
                raise ValueError(f"orientations: shape {r.shape}, expected finite (N_k, 3, 3)")
            off = np.abs(np.swapaxes(r, 1, 2) @ r - np.eye(3)).max(initial=0.0)
            if off > 1e-9 or np.any(np.linalg.det(r) < 0.0):
                raise ValueError("orientations: each must be a rotation (orthonormal, determinant +1)")
            object.__setattr__(self, "rotations", r)
        if self.axes is not None:
            a = np.asarray(self.axes, dtype=float)
            norm = np.linalg.norm(a, axis=-1, keepdims=True) if a.ndim == 2 else np.zeros(0)
            if a.ndim != 2 or a.shape[1] != 3 or not np.all(np.isfinite(norm) & (norm > 0.0)):
                raise ValueError(f"axes: shape {a.shape}, expected (N_k, 3) finite directions")
            object.__setattr__(self, "axes", np.ascontiguousarray(a / norm))

    @property
    def tracked(self) -> bool:
        """Whether the orientation is part of the task (pose or axis)."""
        return self.kind != "position"

    @property
    def n_knots(self) -> int | None:
        """Knots the desired orientations are given for (None: nothing given)."""
        given = self.rotations if self.rotations is not None else self.axes
        return None if given is None else len(given)


@dataclass(frozen=True)
class PenaltyWeights:
    """Eq. 16–19: ``P = P_min + w_D P_Dmin + w_NC P_NC`` below the safety distance."""

    p_min: float = 0.2
    w_dmin: float = 0.3
    w_nc: float = 0.5


Shape = Union[Box, Capsule, Cylinder, Plane]
SHAPE_KINDS: tuple[type, ...] = (Box, Capsule, Cylinder, Plane)


@dataclass(frozen=True, eq=False)
class MeshObstacle:
    """A mesh fixture: the search sees its conservative ``cover`` boxes, the final check the ``mesh``."""

    mesh: "Mesh"
    cover: "MeshCover"

    @classmethod
    def of(cls, mesh: "Mesh", max_boxes: int = 64) -> "MeshObstacle":
        """The mesh with its :func:`~cgaplan.model.mesh.cover_mesh` of at most ``max_boxes`` boxes."""
        from cgaplan.model.mesh import cover_mesh
        return cls(mesh, cover_mesh(mesh, max_boxes))


def packed_rows(records: Iterable, width: int) -> np.ndarray:
    """The records' :meth:`packed` floats, one row each, ``(n, width)`` (``(0, width)`` for none).

    >>> packed_rows([Plane([0, 0, 1], [0, 0, 2])], 6).tolist()
    [[0.0, 0.0, 1.0, 0.0, 0.0, 1.0]]
    """
    rows = [r.packed() for r in records]
    return np.ascontiguousarray(np.array(rows, dtype=float).reshape(len(rows), width))


def adjacent_links(link_ends: np.ndarray, point_joints: np.ndarray) -> np.ndarray:
    """Which pairs of links touch by construction, ``(L, L)`` bool (a link is adjacent to itself).

    Two links are adjacent when they share a chain point, or when their bodies are the
    same or one joint apart.  A link's body is the larger joint index of its two end
    points (:attr:`SerialChain.point_joints`): the last joint that moves it.  Links on one
    body never move relative to each other (their distance is a constant, not something
    a path can change), and links either side of one joint meet at that joint (a URDF's
    collision capsules of neighbouring bodies overlap there).

    Three links along a chain, on bodies 1, 2 and 3: only the first and the last are apart.

    >>> adjacent_links(np.array([[0, 1], [2, 3], [4, 5]]), np.array([0, 1, 2, 2, 3, 3])).astype(int).tolist()
    [[1, 1, 0], [1, 1, 1], [0, 1, 1]]
    """
    ends = np.asarray(link_ends, dtype=np.int64).reshape(-1, 2)
    body = np.asarray(point_joints, dtype=np.int64)[ends].max(axis=1)
    near = np.abs(body[:, None] - body[None, :]) <= 1
    share = np.any(ends[:, None, :, None] == ends[None, :, None, :], axis=(2, 3))
    return near | share


def self_collision_pairs(link_ends: np.ndarray, point_joints: np.ndarray,
                         allowed_pairs: Iterable[tuple[int, int]] = ()) -> np.ndarray:
    """The link pairs ``(a, b)``, ``a < b``, checked for self-collision, ``(S, 2)``: every pair
    that is not :func:`adjacent_links`, less the ``allowed_pairs`` (either order).

    >>> self_collision_pairs(np.array([[0, 1], [2, 3], [4, 5], [6, 7]]),
    ...                      np.array([0, 1, 2, 2, 3, 3, 4, 4]), [(3, 0)]).tolist()
    [[0, 2], [1, 3]]
    """
    adjacent = adjacent_links(link_ends, point_joints)
    allowed = {(min(a, b), max(a, b)) for a, b in allowed_pairs}
    a, b = np.nonzero(np.triu(~adjacent, k=1))
    pairs = [(int(i), int(j)) for i, j in zip(a, b) if (int(i), int(j)) not in allowed]
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


def world_fields(obstacles: Iterable[Union[Sphere, Shape, MeshObstacle]]) -> dict:
    """The :class:`Problem` keyword arguments of a list of obstacle records: spheres into
    ``obstacle_centres`` / ``obstacle_radii``, the other shapes into ``shapes``, meshes into ``meshes``.

    >>> f = world_fields([Sphere([1, 2, 3], 0.5), Plane([0, 0, 0], [0, 0, 1])])
    >>> f["obstacle_centres"].tolist(), f["obstacle_radii"].tolist(), len(f["shapes"]), f["meshes"]
    ([[1.0, 2.0, 3.0]], [0.5], 1, ())
    """
    items = list(obstacles)
    spheres = [o for o in items if isinstance(o, Sphere)]
    for o in items:
        if not isinstance(o, (Sphere, MeshObstacle, *SHAPE_KINDS)):
            raise ValueError(f"obstacle: unknown kind {type(o).__name__}")
    return {
        "obstacle_centres": np.array([s.center_m for s in spheres], dtype=float).reshape(-1, 3),
        "obstacle_radii": np.array([s.radius_m for s in spheres], dtype=float),
        "shapes": tuple(o for o in items if isinstance(o, SHAPE_KINDS)),
        "meshes": tuple(o for o in items if isinstance(o, MeshObstacle)),
    }


@dataclass(frozen=True)
class Problem:
    name: str
    robot: Robot
    desired: np.ndarray  # (N_k, 3) desired Cartesian path, full x, y, z
    task: tuple[int, ...]  # tracked coordinates, indices into x, y, z
    obstacle_centres: np.ndarray  # (O, 3)
    obstacle_radii: np.ndarray  # (O,)
    safety_distance: float = 0.01  # epsilon, eq. 16-17
    tolerance: float = 0.001  # success threshold on the maximum deviation
    penalty: PenaltyWeights = field(default_factory=PenaltyWeights)
    update_rate_hz: float | None = None
    max_joint_step: float = math.pi / 6  # radians per knot; a larger step is a jump
    # the interpolated tool point's largest deviation between knots must stay below this (off: None)
    between_knots_tolerance: float | None = None
    # the interpolated tool's largest angle error between knots must stay below this, radians (off: None)
    between_knots_orientation_tolerance: float | None = None
    # time parametrisation (cgaplan.planner.timing): per joint, rad/s and rad/s^2; the tool's
    # speed along the path, m/s (welding: the speed along the seam is what matters)
    velocity_limits: tuple[float, ...] | None = None
    acceleration_limits: tuple[float, ...] | None = None
    tool_speed: float | None = None
    # the robot's current joints, radians: the path starts there, which fixes the branch (None: free)
    start: tuple[float, ...] | None = None
    orientation: OrientationTask = field(default_factory=OrientationTask)
    # the world beyond the spheres: boxes, capsules, cylinders, planes, and mesh fixtures
    shapes: tuple[Shape, ...] = ()
    meshes: tuple[MeshObstacle, ...] = ()
    # link pairs checked against each other: see self_collision_pairs
    self_collision: bool = False
    allowed_pairs: tuple[tuple[int, int], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "desired", np.ascontiguousarray(self.desired, dtype=float))
        given = self.orientation.n_knots
        if given is not None and given != self.n_knots:
            raise ValueError(f"orientations: {given} given for {self.n_knots} path points")
        centres = np.asarray(self.obstacle_centres, dtype=float).reshape(-1, 3)
        object.__setattr__(self, "obstacle_centres", np.ascontiguousarray(centres))
        radii = np.asarray(self.obstacle_radii, dtype=float).reshape(-1)
        object.__setattr__(self, "obstacle_radii", np.ascontiguousarray(radii))
        object.__setattr__(self, "shapes", tuple(self.shapes))
        object.__setattr__(self, "meshes", tuple(self.meshes))
        for s in self.shapes:
            if not isinstance(s, SHAPE_KINDS):
                raise ValueError(f"shapes: {type(s).__name__} is not a box, capsule, cylinder or plane"
                                 " (spheres go into obstacle_centres / obstacle_radii)")
        pairs = tuple((int(a), int(b)) for a, b in self.allowed_pairs)
        n_links = len(self.robot.chain.link_ends)
        for a, b in pairs:
            if not (0 <= a < n_links and 0 <= b < n_links):
                raise ValueError(f"allowed_pairs: ({a}, {b}) names a link outside 0..{n_links - 1}")
        object.__setattr__(self, "allowed_pairs", pairs)

    @property
    def n_knots(self) -> int:
        return self.desired.shape[0]

    @property
    def n_joints(self) -> int:
        return self.robot.n_joints

    @property
    def limits(self) -> np.ndarray:
        return self.robot.limits

    @property
    def link_radii(self) -> np.ndarray:
        return np.asarray(self.robot.link_radius, dtype=float)

    def _of_kind(self, kind: type) -> list:
        return [s for s in self.shapes if isinstance(s, kind)]

    @cached_property
    def box_params(self) -> np.ndarray:
        """Every box the search sees, the meshes' cover boxes after the shapes' own: ``(B, 15)``,
        laid out as :meth:`Box.packed`."""
        covers = [b for m in self.meshes for b in m.cover.boxes]
        return packed_rows(self._of_kind(Box) + covers, 15)

    @cached_property
    def capsule_params(self) -> np.ndarray:
        """``(C, 7)``, as :meth:`Capsule.packed`."""
        return packed_rows(self._of_kind(Capsule), 7)

    @cached_property
    def cylinder_params(self) -> np.ndarray:
        """``(Y, 8)``, as :meth:`Cylinder.packed`."""
        return packed_rows(self._of_kind(Cylinder), 8)

    @cached_property
    def plane_params(self) -> np.ndarray:
        """``(P, 6)``, as :meth:`Plane.packed`."""
        return packed_rows(self._of_kind(Plane), 6)

    @cached_property
    def self_pairs(self) -> np.ndarray:
        """The link pairs checked against each other, ``(S, 2)``; none unless ``self_collision``."""
        if not self.self_collision:
            return np.zeros((0, 2), dtype=np.int64)
        chain = self.robot.chain
        return self_collision_pairs(chain.link_ends, chain.point_joints, self.allowed_pairs)

    @property
    def search_shapes(self) -> tuple[Shape, ...]:
        """The shapes and the meshes' cover boxes: the world as the search sees it, besides the spheres."""
        return self.shapes + tuple(b for m in self.meshes for b in m.cover.boxes)

    @property
    def task_index(self) -> np.ndarray:
        return np.asarray(self.task, dtype=np.int64)

    @property
    def desired_task(self) -> np.ndarray:
        """Desired path restricted to the tracked coordinates, (N_k, N)."""
        return self.desired[:, list(self.task)]

    @property
    def task_kind(self) -> TaskKind:
        return self.orientation.kind

    @property
    def orientation_scale_m_per_rad(self) -> float:
        """What an angle error costs in E(i): ``tolerance / orientation_tolerance`` metres per radian.

        One orientation tolerance of angle costs as much as one (position) tolerance of
        deviation, so the orientation term of E(i) is ``tolerance_m * angle_rad /
        orientation_tolerance_rad``; with the defaults 1 mm weighs as much as 0.5 deg.
        The combined E(i) is what the fitness reads.  A solution is judged on the two
        separately (:func:`cgaplan.objective.criteria.acceptable`): the largest position
        deviation within the tolerance and the largest angle error within the
        orientation tolerance.

        >>> from cgaplan.model.robot import planar_2r
        >>> p = Problem("p", planar_2r(), np.zeros((1, 3)), (0, 1), np.zeros((0, 3)), [])
        >>> round(p.orientation_scale_m_per_rad * math.radians(0.5), 15)   # 0.5 deg <-> 1 mm
        0.001
        """
        return self.tolerance / self.orientation.tolerance_rad

    def times(self) -> np.ndarray | None:
        """Time stamp of each knot from the path update rate (eq. 11), if known."""
        if self.update_rate_hz is None:
            return None
        return np.arange(self.n_knots) / self.update_rate_hz


# Whether a task leaves the arm freedom: here, below the CGA, so that its stopping rules and the
# planner's redundancy stage (cgaplan.planner.redundancy) read the one definition.
TASK_ORIENTATION_DOF = {"position": 0, "axis": 2, "pose": 3}  # what an orientation task adds to the positions


def task_dof(problem: Problem) -> int:
    """How many coordinates the task fixes: the tracked positions, plus 2 for an axis (the spin
    about it stays free) or 3 for a whole pose.

    >>> from cgaplan.model.robot import planar_2r
    >>> task_dof(Problem("p", planar_2r(), np.zeros((1, 3)), (0, 1), np.zeros((0, 3)), []))
    2
    """
    return len(problem.task) + TASK_ORIENTATION_DOF[problem.orientation.kind]


REDUNDANT_KINDS = ("position", "axis")  # a pose task's rows work the same way, but no test holds it yet


def is_redundant(problem: Problem) -> bool:
    """Whether the task leaves the arm freedom, a continuum of solutions (more joints than the
    coordinates it fixes: a planar 3R on x-y, a 7-joint arm on a position, a six-joint arm on an
    axis, whose spin is free).

    >>> from cgaplan.model.robot import puma560_full
    >>> axis = OrientationTask("axis", axes=np.array([[0.0, 0.0, 1.0]]))
    >>> is_redundant(Problem("p", puma560_full(), np.zeros((1, 3)), (0, 1, 2), np.zeros((0, 3)), [],
    ...                      orientation=axis))
    True

    The planner's redundancy stage runs only then, and the CGA stops sooner
    (:class:`cgaplan.cga.termination.SeedsSettled`).
    """
    return problem.orientation.kind in REDUNDANT_KINDS and problem.n_joints > task_dof(problem)
