"""The scenario file (YAML, TOML or JSON): schema, loading, built-ins, compilation to a Problem.

Every invalid input raises :class:`ScenarioError` with one line that names the
field, e.g. ``robot.links.2.limits: lower limit must be below the upper``.

What a file may hold is bounded, so that absurd input is an input error and not
a fault deep in the engine:

* every number is finite, the ``cga:`` mapping included;
* every length and coordinate is within ``MAX_LENGTH_M`` (1 km) of zero, every
  angle within ``MAX_ANGLE`` (3600, in the file's unit), every penalty weight at
  most ``MAX_WEIGHT``; a robot has at most ``MAX_ROWS`` D-H rows;
* the memory a run needs (:func:`run_bytes`) is at most ``MAX_RUN_BYTES``;
* a document is at most ``MAX_DEPTH`` levels deep and ``MAX_NODES`` values in
  all (YAML aliases counted at every use, so a billion-laughs file is refused
  in linear time), and no mapping repeats a key.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import tomllib
from pathlib import Path
from typing import Annotated, Any, Callable, Literal, Union

import numpy as np
import tomli_w
import yaml
from pydantic import (AfterValidator, BaseModel, ConfigDict, Discriminator, Field, Tag, ValidationError,
                      field_validator, model_validator)

from cgaplan.cga.config import HOME, PRESETS, SECTIONS, PlannerConfig, make_config, merge_params
from cgaplan.model.paths import SEED_PATHS, knots_from_rate, read_csv_points, resample, short_echo
from cgaplan.model.kinematics import tool_frame
from cgaplan.model.problem import TASK_AXES, MeshObstacle, OrientationTask, PenaltyWeights, Problem, world_fields
from cgaplan.model.robot import BUILTIN_ROBOTS, DHRow, Pose, Robot, pose_matrix
from cgaplan.model.shapes import Box, Capsule, Cylinder, Plane, Sphere
from cgaplan.model.task import (angle_between_axes, arc_length_parameter, interpolate_axes, interpolate_rotations,
                                quaternion_to_matrix, rotation_angle, rpy_to_matrix)


class ScenarioError(ValueError):
    """Invalid scenario input; the message is one line naming the field."""


MAX_LENGTH_M = 1e3  # metres: no length or coordinate of a manipulator's scene is a kilometre
MAX_ANGLE = 3600.0  # ten turns in degrees (and more in radians): no joint limit or offset is beyond
MAX_WEIGHT = 1e6  # penalty weights: keeps 1 / (1 + E + P) (eq. 15) well above zero
MAX_ROWS = 100  # D-H rows of one robot
URDF_JOINTS_ASSUMED = 12  # a URDF robot's joints, for size checks made before its file is read
MAX_RUN_BYTES = 8 * 2**30  # the largest run accepted: 8 GiB by the estimate of run_bytes
MAX_DEPTH = 64  # nesting levels of a scenario document (a valid one needs 6)
MAX_NODES = 1_000_000  # values in a scenario document, aliases expanded

# run_bytes: float64 arrays the size of the population (N_p, M, N_k) and of one value per
# individual and knot (N_p, N_k) that a run holds at its peak.  Measured with tracemalloc
# on the seed cases (both presets, N_p = 2000, N_k = 400, polish off): at most 11.6 (M = 2)
# and 14.2 (M = 3) times 8 N_p N_k bytes; the estimate 5 M + 6 (16 and 21) keeps a margin
# for the polish and for other paths through the engine.  The numpy reference kernel
# (cga.kernel = "numpy") needs more, per link and obstacle; it is not counted.
POPULATION_ARRAYS = 5
KNOT_ARRAYS = 6


def run_bytes(population: int, n_joints: int, n_knots: int) -> int:
    """Bytes a CGA run needs at its peak, roughly (see ``POPULATION_ARRAYS``): 8 N_p N_k (5 M + 6).

    Exact integer arithmetic, so absurd sizes compare with the cap instead of overflowing.

    >>> run_bytes(300, 3, 100)   # the default preset on a PUMA seed case: 8 * 300 * 100 * 21
    5040000
    """
    return 8 * population * n_knots * (POPULATION_ARRAYS * n_joints + KNOT_ARRAYS)


def _amount(n: int) -> str:
    """A count for a message: exact below a billion, then three digits (a float cannot hold 10^400)."""
    if n < 10**9:
        return str(n)
    return f"{n:.3g}" if n < 10**300 else "more than 1e300"


def _size_error(field: str, population: int, n_joints: int, n_knots: int) -> ScenarioError | None:
    need = run_bytes(population, n_joints, n_knots)
    if need <= MAX_RUN_BYTES:
        return None
    return ScenarioError(
        f"{field}: a run of {_amount(population)} individuals x {n_joints} joints x {_amount(n_knots)} "
        f"knots needs about {_amount(need // 2**30)} GiB, above the cap of {MAX_RUN_BYTES // 2**30} GiB")


def _smallest_preset_population() -> int:
    return min(preset.operators.population for preset in PRESETS.values())


def _bounded(limit: float, unit: str) -> AfterValidator:
    """A validator refusing ``|v| > limit`` (the schema's physical ranges)."""
    def check(v: float) -> float:
        if abs(v) > limit:
            raise ValueError(f"must be within +-{limit:g} {unit}")
        return v
    return AfterValidator(check)


Length = Annotated[float, _bounded(MAX_LENGTH_M, "m")]
Distance = Annotated[float, Field(ge=0), _bounded(MAX_LENGTH_M, "m")]
Angle = Annotated[float, _bounded(MAX_ANGLE, "(the file's angle unit)")]
Weight = Annotated[float, Field(ge=0, le=MAX_WEIGHT)]
Positive = Annotated[float, Field(gt=0)]


class _Strict(BaseModel):
    # defer_build: a model's validator is made on its first use, not at import; validating a
    # Scenario makes the one validator of the whole schema, so the parts a file is checked with
    # need no validators of their own (the same checks and messages, made once)
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, defer_build=True)


Vec3 = tuple[Length, Length, Length]


class PoseSpec(_Strict):
    """A rigid transform: translation (metres) and URDF roll-pitch-yaw (degrees, R = Rz Ry Rx)."""

    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy_deg: tuple[Angle, Angle, Angle] = (0.0, 0.0, 0.0)

    def rpy_rad(self) -> tuple[float, float, float]:
        r, p, y = (math.radians(a) for a in self.rpy_deg)
        return (r, p, y)


Transform = Union[Vec3, PoseSpec]  # [x, y, z] (a translation), or {xyz, rpy_deg}


def _pose(value: Transform | None) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(xyz metres, rpy radians) of a transform key."""
    if value is None:
        return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    if isinstance(value, PoseSpec):
        return tuple(float(v) for v in value.xyz), value.rpy_rad()  # type: ignore[return-value]
    return tuple(float(v) for v in value), (0.0, 0.0, 0.0)  # type: ignore[return-value]


AngularLimits = list[Annotated[float, Field(gt=0), _bounded(1e6, "(the angle unit) per second")]]


class _MotionLimits(_Strict):
    """Joint velocity and acceleration limits, per joint, for the time parametrisation."""

    velocity_limits: AngularLimits | None = None
    acceleration_limits: AngularLimits | None = None

    def motion_limits(self, n_joints: int, unit: float, where: str):
        out = []
        for key in ("velocity_limits", "acceleration_limits"):
            v = getattr(self, key)
            if v is not None and len(v) != n_joints:
                raise ScenarioError(f"{where}.{key}: {len(v)} values for {n_joints} joints")
            out.append(None if v is None else tuple(x * unit for x in v))
        return tuple(out)


class LinkSpec(_Strict):
    alpha: Angle = 0.0
    a: Length = 0.0
    d: Length = 0.0
    offset: Angle = 0.0
    limits: tuple[Angle, Angle] | None = None
    fixed: Angle | None = None

    @field_validator("limits")
    @classmethod
    def _order(cls, v):
        if v is not None and not v[0] < v[1]:
            raise ValueError("lower limit must be below the upper")
        return v

    @model_validator(mode="after")
    def _one(self):
        if self.fixed is not None and self.limits is not None:
            raise ValueError("a fixed row has no limits")
        return self


class RobotSpec(_MotionLimits):
    name: str = "custom"
    dh: Literal["standard", "modified"] = "standard"
    angle_unit: Literal["deg", "rad"] = "deg"
    link_radius: float | list[float] = 0.0
    tool: Transform = (0.0, 0.0, 0.0)
    base: Transform = (0.0, 0.0, 0.0)
    links: list[LinkSpec] = Field(min_length=1, max_length=MAX_ROWS)

    @property
    def unit(self) -> float:
        return math.pi / 180 if self.angle_unit == "deg" else 1.0

    @field_validator("link_radius")
    @classmethod
    def _radius(cls, v):
        vals = v if isinstance(v, list) else [v]
        if any(r < 0 for r in vals):
            raise ValueError("radii must be >= 0")
        if any(r > MAX_LENGTH_M for r in vals):
            raise ValueError(f"radii must be at most {MAX_LENGTH_M:g} m")
        if isinstance(v, list) and not v:
            raise ValueError("give one radius, or one per link")
        return v

    @field_validator("links")
    @classmethod
    def _joints(cls, v):
        if all(link.fixed is not None for link in v):
            raise ValueError("the robot needs at least one joint (a row without 'fixed')")
        return v

    def build(self) -> Robot:
        k = math.pi / 180 if self.angle_unit == "deg" else 1.0
        rows = []
        for link in self.links:
            lim = (-math.pi, math.pi) if link.limits is None else (link.limits[0] * k, link.limits[1] * k)
            rows.append(DHRow(
                alpha=link.alpha * k, a=link.a, d=link.d, offset=link.offset * k, limits=lim,
                fixed=None if link.fixed is None else link.fixed * k,
            ))
        radius = self.link_radius if isinstance(self.link_radius, list) else [self.link_radius]
        (tool, tool_rpy), (base, base_rpy) = _pose(self.tool), _pose(self.base)
        try:
            return Robot(name=self.name, rows=tuple(rows), convention=self.dh,
                         link_radius=tuple(radius), tool=tool, tool_rpy_rad=tool_rpy,
                         base=base, base_rpy_rad=base_rpy)
        except ValueError as exc:
            raise ScenarioError(f"robot.{exc}") from None


BuiltinName = Literal["planar-2r", "planar-3r", "puma560", "puma560-full"]


class BuiltinRobotSpec(_MotionLimits):
    builtin: BuiltinName
    link_radius: Distance = 0.0
    angle_unit: Literal["deg", "rad"] = "deg"  # of the motion limits
    tool: Transform | None = None
    base: Transform | None = None

    @property
    def unit(self) -> float:
        return math.pi / 180 if self.angle_unit == "deg" else 1.0

    def build(self) -> Robot:
        robot = BUILTIN_ROBOTS[self.builtin](link_radius=self.link_radius)
        if self.tool is None and self.base is None:
            return robot
        (tool, tool_rpy), (base, base_rpy) = _pose(self.tool), _pose(self.base)
        # a closed-form IK knows the factory's base and tool only: moved, it no longer applies
        return dataclasses.replace(robot, tool=tool, tool_rpy_rad=tool_rpy, base=base, base_rpy_rad=base_rpy,
                                   link_radius=robot.link_radius[:1] if len(set(robot.link_radius)) == 1
                                   else robot.link_radius, analytic_ik=None, closed_form=None)


class UrdfRobotSpec(_Strict):
    """A robot from a URDF file: the chain from ``base_link`` to ``tip_link`` (radians throughout)."""

    urdf: str
    base_link: str | None = None
    tip_link: str | None = None
    tool: Transform | None = None
    base: Transform | None = None
    link_radius: Distance | None = None
    name: str | None = None
    # rad/s and rad/s^2; velocities default to the file's <limit velocity>
    velocity_limits: AngularLimits | None = None
    acceleration_limits: AngularLimits | None = None
    unit: float = 1.0

    def file(self, base_dir: Path | None) -> Path:
        f = Path(self.urdf)
        return base_dir / f if not f.is_absolute() and base_dir is not None else f

    def build(self, base_dir: Path | None = None) -> Robot:
        try:
            from cgaplan.model.urdf import robot_from_urdf
        except ImportError:
            raise ScenarioError("robot.urdf: URDF robots need the 'urdf' extra: pip install 'cgaplan[urdf]'") from None
        tool = None
        if self.tool is not None:
            xyz, rpy = _pose(self.tool)
            tool = Pose(xyz, rpy)
        try:
            robot = robot_from_urdf(self.file(base_dir), self.base_link, self.tip_link, tool=tool,
                                    link_radius=self.link_radius, name=self.name)
        except ValueError as exc:
            raise ScenarioError(f"robot.urdf: {' '.join(str(exc).split())}") from None
        if self.base is not None:
            xyz, rpy = _pose(self.base)
            robot = Robot(robot.name, given_chain=robot.chain.placed(pose_matrix(xyz, rpy)))
        return robot

    def motion_limits(self, n_joints: int, unit: float, where: str, robot: Robot | None = None,
                      base_dir: Path | None = None):
        vel, acc = _MotionLimits.motion_limits(self, n_joints, unit, where)  # type: ignore[arg-type]
        if vel is None and robot is not None:
            from cgaplan.model.urdf import velocity_limits_of
            vel = velocity_limits_of(self.file(base_dir), robot.joint_names)
        return vel, acc


class OrientationSpec(_Strict):
    """A tool orientation: URDF roll-pitch-yaw in degrees, or a unit quaternion (x, y, z, w)."""

    rpy_deg: tuple[Angle, Angle, Angle] | None = None
    quaternion_xyzw: tuple[float, float, float, float] | None = None

    @model_validator(mode="after")
    def _one(self):
        if (self.rpy_deg is None) == (self.quaternion_xyzw is None):
            raise ValueError("give exactly one of rpy_deg or quaternion_xyzw")
        if self.quaternion_xyzw is not None and not 0.5 < math.hypot(*self.quaternion_xyzw) < 2.0:
            raise ValueError("quaternion_xyzw: must be a unit quaternion")
        return self

    def matrix(self) -> np.ndarray:
        if self.rpy_deg is not None:
            return rpy_to_matrix(np.radians(self.rpy_deg))
        assert self.quaternion_xyzw is not None
        q = np.asarray(self.quaternion_xyzw, dtype=float)
        return quaternion_to_matrix(q / np.linalg.norm(q))


def _direction(v: tuple[float, float, float]) -> tuple[float, float, float]:
    if math.hypot(*v) < 1e-9:
        raise ValueError("a direction must not be zero")
    return v


Direction = Annotated[Vec3, AfterValidator(_direction)]


class PathSpec(_Strict):
    points: list[list[Length]] | None = None
    csv: str | None = None
    builtin: Literal["seed-path-1", "seed-path-2"] | None = None
    z: Length = 0.0
    samples: int | None = Field(None, ge=2)
    duration_s: float | None = Field(None, gt=0)
    update_rate_hz: float | None = Field(None, gt=0)
    # task pose: one orientation for every point, or one per point; task axis: likewise the tool's z axis
    orientation: OrientationSpec | None = None
    orientations: list[OrientationSpec] | None = None
    axis: Direction | None = None
    axes: list[Direction] | None = None

    @model_validator(mode="after")
    def _source(self):
        given = [k for k in ("points", "csv", "builtin") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of points, csv or builtin")
        if self.samples is not None and self.duration_s is not None:
            raise ValueError("give samples or duration_s with update_rate_hz, not both")
        if (self.duration_s is None) != (self.update_rate_hz is None) and self.samples is None:
            raise ValueError("duration_s and update_rate_hz go together (eq. 11)")
        if self.points is not None:
            if len(self.points) < 2:
                raise ValueError("at least 2 path points are needed")
            if len({len(p) for p in self.points}) != 1:
                raise ValueError("every point must have the same number of coordinates")
        if self.orientation is not None and self.orientations is not None:
            raise ValueError("give orientation (one for every point) or orientations (one per point), not both")
        if self.axis is not None and self.axes is not None:
            raise ValueError("give axis (one for every point) or axes (one per point), not both")
        return self

    def n_knots(self, default: int) -> int | None:
        """The knot count asked for (``samples``, eq. 11, or ``default`` for a built-in path);
        None: as many as the points given."""
        if self.samples is not None:
            return self.samples
        if self.duration_s is not None:
            assert self.update_rate_hz is not None  # checked by _source
            # a product too large for a float has no whole number of knots to round to
            if not math.isfinite(self.duration_s * self.update_rate_hz):
                raise ScenarioError("path.duration_s: duration_s * update_rate_hz is too large")
            n = knots_from_rate(self.duration_s, self.update_rate_hz)
            if n < 2:
                raise ScenarioError("path.duration_s: duration_s * update_rate_hz gives fewer than 2 knots")
            return n
        return default if self.builtin is not None else None

    def knots_field(self) -> str:
        """The field that sets the knot count, for error messages."""
        if self.samples is not None:
            return "path.samples"
        if self.duration_s is not None:
            return "path.duration_s"
        return "path." + next(k for k in ("points", "csv", "builtin") if getattr(self, k) is not None)


class ObstacleSpec(_Strict):
    """A sphere (eq. 10): ``{center: [x, y, z], radius: r}``."""

    center: Vec3
    radius: Distance

    def record(self, base_dir: Path | None = None) -> Sphere:
        return Sphere(np.asarray(self.center), self.radius)


class BoxBody(_Strict):
    center: Vec3
    size: tuple[Distance, Distance, Distance]
    rpy_deg: tuple[Angle, Angle, Angle] = (0.0, 0.0, 0.0)


class BoxSpec(_Strict):
    box: BoxBody

    def record(self, base_dir: Path | None = None) -> Box:
        return Box.from_size(self.box.center, self.box.size, self.box.rpy_deg)


class CapsuleBody(_Strict):
    a: Vec3
    b: Vec3
    radius: Distance


class CapsuleSpec(_Strict):
    capsule: CapsuleBody

    def record(self, base_dir: Path | None = None) -> Capsule:
        return Capsule(np.asarray(self.capsule.a), np.asarray(self.capsule.b), self.capsule.radius)


class CylinderBody(_Strict):
    center: Vec3
    axis: Direction
    length: Distance
    radius: Distance


class CylinderSpec(_Strict):
    cylinder: CylinderBody

    def record(self, base_dir: Path | None = None) -> Cylinder:
        c = self.cylinder
        return Cylinder.from_length(c.center, c.axis, c.length, c.radius)


class PlaneBody(_Strict):
    point: Vec3
    normal: Direction  # the normal side is free space


class PlaneSpec(_Strict):
    plane: PlaneBody

    def record(self, base_dir: Path | None = None) -> Plane:
        return Plane(np.asarray(self.plane.point), np.asarray(self.plane.normal))


class MeshBody(_Strict):
    file: str
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy_deg: tuple[Angle, Angle, Angle] = (0.0, 0.0, 0.0)
    scale: Annotated[Positive, _bounded(1e6, "")] = 1.0


class MeshSpec(_Strict):
    mesh: MeshBody

    def record(self, base_dir: Path | None = None) -> MeshObstacle:
        try:
            from cgaplan.model.mesh import load_mesh
        except ImportError:
            raise ScenarioError("mesh obstacles need the 'cells' extra: pip install 'cgaplan[cells]'") from None
        m = self.mesh
        f = Path(m.file)
        if not f.is_absolute() and base_dir is not None:
            f = base_dir / f
        return MeshObstacle.of(load_mesh(f, m.xyz, m.rpy_deg, m.scale))


_SHAPE_KEYS = ("box", "capsule", "cylinder", "plane", "mesh")


def _obstacle_kind(v) -> str:
    """Which obstacle form a value is (the tag is capitalised, so error paths leave it out)."""
    if isinstance(v, dict):
        return next((k for k in _SHAPE_KEYS if k in v), "sphere").capitalize()
    kinds: dict[type, str] = {BoxSpec: "Box", CapsuleSpec: "Capsule", CylinderSpec: "Cylinder",
                              PlaneSpec: "Plane", MeshSpec: "Mesh"}
    return kinds.get(type(v), "Sphere")


ObstacleField = Annotated[
    Union[Annotated[ObstacleSpec, Tag("Sphere")], Annotated[BoxSpec, Tag("Box")],
          Annotated[CapsuleSpec, Tag("Capsule")], Annotated[CylinderSpec, Tag("Cylinder")],
          Annotated[PlaneSpec, Tag("Plane")], Annotated[MeshSpec, Tag("Mesh")]],
    Discriminator(_obstacle_kind),
]



class PenaltySpec(_Strict):
    p_min: Weight = 0.2
    w_dmin: Weight = 0.3
    w_nc: Weight = 0.5



def _robot_kind(v) -> str:
    """Which robot form a value is, so errors come from that form only."""
    if isinstance(v, str):
        return "Name"
    if isinstance(v, dict):
        return "Builtin" if "builtin" in v else ("Urdf" if "urdf" in v else "Custom")
    if isinstance(v, BuiltinRobotSpec):
        return "Builtin"
    return "Urdf" if isinstance(v, UrdfRobotSpec) else "Custom"


RobotField = Annotated[
    Union[Annotated[BuiltinName, Tag("Name")],
          Annotated[BuiltinRobotSpec, Tag("Builtin")],
          Annotated[UrdfRobotSpec, Tag("Urdf")],
          Annotated[RobotSpec, Tag("Custom")]],
    Discriminator(_robot_kind),
]


TaskField = Annotated[
    Union[Annotated[Literal["pose", "axis"], Tag("Kind")],
          Annotated[list[Literal["x", "y", "z"]], Tag("Coordinates")]],
    Discriminator(lambda v: "Kind" if isinstance(v, str) else "Coordinates"),
]


class Scenario(_Strict):
    name: str = "scenario"
    robot: RobotField
    # positions of some of x, y, z; or 'pose' (position and orientation, 6 coordinates); or
    # 'axis' (position and the tool's z axis, 5: the spin about it is free)
    task: TaskField = ["x", "y", "z"]
    path: PathSpec
    obstacles: list[ObstacleField] = []
    self_collision: bool = False  # non-adjacent links against each other
    allowed_pairs: list[tuple[Annotated[int, Field(ge=1)], Annotated[int, Field(ge=1)]]] = []  # 1-based links
    safety_distance: Annotated[Positive, _bounded(MAX_LENGTH_M, "m")] = 0.01
    tolerance: Annotated[Positive, _bounded(MAX_LENGTH_M, "m")] = 0.001
    orientation_tolerance_deg: Annotated[Positive, Field(le=180)] = 0.5
    between_knots_tolerance: Annotated[Positive, _bounded(MAX_LENGTH_M, "m")] | None = None
    between_knots_orientation_tolerance_deg: Annotated[Positive, Field(le=180)] | None = None  # task pose or axis
    max_joint_step: Annotated[Positive, _bounded(MAX_ANGLE, "rad"),
                              Field(description="radians per knot")] = math.pi / 6
    max_joint_speed: Annotated[Positive, _bounded(1e6, "rad/s")] | None = None  # with knot times
    tool_speed: Annotated[Positive, _bounded(1e3, "m/s")] | None = None
    start: list[Angle] | None = None  # the robot's current joints, in its angle unit
    penalty: PenaltySpec = PenaltySpec()
    cga: dict[str, Any] = {}

    @field_validator("task")
    @classmethod
    def _task(cls, v):
        if isinstance(v, list) and (not v or len(set(v)) != len(v)):
            raise ValueError("list each of x, y, z at most once, at least one")
        return v

    @model_validator(mode="after")
    def _orientation_keys(self):
        p = self.path
        given = {k for k in ("orientation", "orientations", "axis", "axes") if getattr(p, k) is not None}
        wanted = {"pose": {"orientation", "orientations"}, "axis": {"axis", "axes"}}.get(
            self.task if isinstance(self.task, str) else "", set())
        extra = sorted(given - wanted)
        if extra:
            raise ValueError(f"path.{extra[0]}: only a task "
                             f"{'pose' if extra[0].startswith('orient') else 'axis'} takes it")
        if wanted and not given & wanted:
            raise ValueError(f"path: task {self.task} needs path.{' or path.'.join(sorted(wanted))}")
        if self.max_joint_speed is not None and "max_joint_step" in self.model_fields_set:
            raise ValueError("max_joint_speed: give max_joint_step (per knot) or max_joint_speed, not both")
        return self

    @property
    def angle_unit(self) -> float:
        """Radians per unit of the robot's angles (``start``, motion limits): degrees unless
        the robot says otherwise; a URDF's are radians."""
        if isinstance(self.robot, (RobotSpec, BuiltinRobotSpec)):
            return self.robot.unit
        return 1.0 if isinstance(self.robot, UrdfRobotSpec) else math.pi / 180

    @property
    def between_knots_orientation_tolerance_rad(self) -> float | None:
        """``between_knots_orientation_tolerance_deg`` in radians; only a task that tracks the
        orientation (``pose``, ``axis``) has an orientation to hold between knots."""
        tol = self.between_knots_orientation_tolerance_deg
        if tol is None:
            return None
        if not isinstance(self.task, str):
            raise ScenarioError("between_knots_orientation_tolerance_deg: needs task pose or axis "
                                "(a positions task leaves the orientation free)")
        return math.radians(tol)

    @property
    def task_axes(self) -> tuple[int, ...]:
        return (0, 1, 2) if isinstance(self.task, str) else tuple(TASK_AXES[a] for a in self.task)

    @field_validator("cga")
    @classmethod
    def _cga(cls, v):
        unknown = sorted(set(v) - set(HOME) - set(PlannerConfig.model_fields) | ({"preset"} & set(v)), key=str)
        if unknown:
            raise ValueError(f"unknown CGA parameter {unknown[0]!r}")
        return v

    def n_joints(self) -> int:
        """M, from the robot as written (a custom one is not built: its checks come later)."""
        if isinstance(self.robot, RobotSpec):
            return sum(link.fixed is None for link in self.robot.links)
        if isinstance(self.robot, UrdfRobotSpec):
            return URDF_JOINTS_ASSUMED  # not loaded for a size check
        return self.build_robot().n_joints

    def population_hint(self) -> int:
        """N_p for size checks made before the preset is known: the file's, or the smallest preset's."""
        operators = merge_params(self.cga).get("operators")  # flat or nested, as the file gave it
        pop = operators.get("population") if isinstance(operators, dict) else None
        smallest = _smallest_preset_population()
        if isinstance(pop, int) and not isinstance(pop, bool) and pop >= 2:
            return min(pop, smallest)
        return smallest

    def check_knots(self, n_knots: int, field: str) -> None:
        """Refuse a knot count whose run would need more than ``MAX_RUN_BYTES`` even at the
        smallest population it can have (see :meth:`population_hint`)."""
        err = _size_error(field, self.population_hint(), self.n_joints(), n_knots)
        if err is not None:
            raise err

    def build_robot(self, base_dir: Path | None = None) -> Robot:
        if isinstance(self.robot, str):
            return BUILTIN_ROBOTS[self.robot]()
        if isinstance(self.robot, UrdfRobotSpec):
            return self.robot.build(base_dir)
        return self.robot.build()

    def desired_path(self, base_dir: Path | None = None) -> np.ndarray:
        raw, n = self._path_points(base_dir)
        return resample(raw, n) if n is not None else raw

    def _path_points(self, base_dir: Path | None = None) -> tuple[np.ndarray, int | None]:
        """The path's points as given (x, y, z each) and the knot count to resample them to."""
        p = self.path
        n = p.n_knots(default=100)  # its size was checked by parse_scenario
        task = list(self.task_axes)
        if p.builtin is not None:
            assert n is not None  # n_knots gives a built-in path its default
            return SEED_PATHS[p.builtin](n, z=p.z), None
        if p.points is not None:
            raw = np.asarray(p.points, dtype=float)
            where = "path.points"
        else:
            assert p.csv is not None  # PathSpec._source: exactly one of points, csv, builtin
            f = Path(p.csv)
            if not f.is_absolute() and base_dir is not None:
                f = base_dir / f
            try:
                raw = read_csv_points(f)
            except OSError as exc:
                raise ScenarioError(f"path.csv: cannot read {str(f)!r}: {exc.strerror}") from None
            except ValueError as exc:
                raise ScenarioError(f"path.csv: {exc}") from None
            if len(raw) < 2:
                raise ScenarioError("path.csv: at least 2 path points are needed")
            if not np.all(np.isfinite(raw)):
                raise ScenarioError("path.csv: every value must be a finite number")
            if np.any(np.abs(raw) > MAX_LENGTH_M):
                raise ScenarioError(f"path.csv: every coordinate must be within +-{MAX_LENGTH_M:g} m")
            if n is None:
                self.check_knots(len(raw), "path.csv")
            where = "path.csv"
        if raw.shape[1] == 3:
            full = raw
        elif raw.shape[1] == len(task):
            full = np.zeros((len(raw), 3))
            full[:, task] = raw
        else:
            raise ScenarioError(
                f"{where}: each point needs 3 coordinates (x, y, z) or exactly the task's "
                f"{len(task)} ({', '.join('xyz'[a] for a in task)}), not {raw.shape[1]}")
        return full, n

    def orientation_task(self, raw: np.ndarray, n: int | None) -> OrientationTask:
        """The desired tool orientation at every knot, interpolated along the path like the points."""
        p, tol = self.path, math.radians(self.orientation_tolerance_deg)
        if not isinstance(self.task, str):
            return OrientationTask(tolerance_rad=tol)
        per_point = p.orientations if self.task == "pose" else p.axes
        n_knots = n if n is not None else len(raw)
        if per_point is None:  # one for every point
            one = (p.orientation.matrix() if self.task == "pose" else  # type: ignore[union-attr]
                   np.asarray(p.axis, dtype=float) / np.linalg.norm(p.axis))  # type: ignore[arg-type]
            values = np.repeat(one[None], n_knots, axis=0)
        else:
            key = "orientations" if self.task == "pose" else "axes"
            if len(per_point) != len(raw):
                raise ScenarioError(f"path.{key}: {len(per_point)} given for {len(raw)} path points")
            given = (np.stack([o.matrix() for o in per_point]) if self.task == "pose"  # type: ignore[union-attr]
                     else np.asarray(per_point, dtype=float))
            if self.task == "axis":
                given = given / np.linalg.norm(given, axis=1, keepdims=True)
            if n is None:
                values = given
            else:
                s, target = arc_length_parameter(raw, n)
                values = (interpolate_rotations(s, given, target) if self.task == "pose"
                          else interpolate_axes(s, given, target))
        if self.task == "pose":
            return OrientationTask("pose", rotations=values, tolerance_rad=tol)
        return OrientationTask("axis", axes=values, tolerance_rad=tol)

    def motion_limits(self, robot: Robot, base_dir: Path | None):
        if isinstance(self.robot, UrdfRobotSpec):
            return self.robot.motion_limits(robot.n_joints, 1.0, "robot", robot, base_dir)
        if isinstance(self.robot, (RobotSpec, BuiltinRobotSpec)):
            return self.robot.motion_limits(robot.n_joints, self.robot.unit, "robot")
        return None, None

    def start_joints(self, problem: Problem) -> tuple[float, ...] | None:
        """``start`` in radians, checked: one angle per joint, within the limits, on the path."""
        if self.start is None:
            return None
        m = problem.n_joints
        if len(self.start) != m:
            raise ScenarioError(f"start: {len(self.start)} angles for {m} joints")
        q = np.asarray(self.start, dtype=float) * self.angle_unit
        lim = problem.limits
        outside = np.flatnonzero((q < lim[:, 0] - 1e-9) | (q > lim[:, 1] + 1e-9))
        if len(outside):
            raise ScenarioError(f"start: joint {outside[0] + 1} is outside its limits")
        frame = tool_frame(problem.robot, q)
        dev = float(np.abs(frame[:3, 3][list(problem.task)] - problem.desired[0, list(problem.task)]).sum())
        if dev > problem.tolerance:
            raise ScenarioError(f"start: the tool is {dev * 1e3:.3f} mm from the path's first point "
                                f"(tolerance {problem.tolerance * 1e3:g} mm): the path cannot start there")
        o = problem.orientation
        if o.kind != "position":
            err = float(rotation_angle(frame[:3, :3], o.rotations[0]) if o.kind == "pose"  # type: ignore[index]
                        else angle_between_axes(frame[:3, 2], o.axes[0]))  # type: ignore[index]
            if err > o.tolerance_rad:
                raise ScenarioError(f"start: the tool's orientation is {math.degrees(err):.3f} deg from the "
                                    f"path's first (tolerance {self.orientation_tolerance_deg:g} deg)")
        return tuple(float(v) for v in q)

    def world(self, base_dir: Path | None = None) -> dict[str, Any]:
        """The obstacles as the Problem's fields (spheres, shapes, meshes)."""
        records = []
        for i, o in enumerate(self.obstacles):
            try:
                records.append(o.record(base_dir))
            except ScenarioError:
                raise
            except ValueError as exc:
                raise ScenarioError(f"obstacles.{i}: {' '.join(str(exc).split())}") from None
        return world_fields(records)

    def compile(self, base_dir: Path | None = None) -> Problem:
        robot = self.build_robot(base_dir)
        raw, n = self._path_points(base_dir)
        desired = resample(raw, n) if n is not None else raw
        velocity, acceleration = self.motion_limits(robot, base_dir)
        rate = self.path.update_rate_hz
        step = self.max_joint_step
        if self.max_joint_speed is not None:
            if rate is None:
                raise ScenarioError("max_joint_speed: needs knot times: give path.duration_s and "
                                    "path.update_rate_hz (or max_joint_step, per knot)")
            step = self.max_joint_speed / rate
        n_links = len(robot.chain.links)
        for i, pair in enumerate(self.allowed_pairs):
            if max(pair) > n_links:
                raise ScenarioError(f"allowed_pairs.{i}: the robot has {n_links} links (numbered from 1)")
        problem = Problem(
            name=self.name,
            robot=robot,
            desired=desired,
            task=self.task_axes,
            safety_distance=self.safety_distance,
            tolerance=self.tolerance,
            penalty=PenaltyWeights(**self.penalty.model_dump()),
            update_rate_hz=rate,
            max_joint_step=step,
            between_knots_tolerance=self.between_knots_tolerance,
            between_knots_orientation_tolerance=self.between_knots_orientation_tolerance_rad,
            velocity_limits=velocity,
            acceleration_limits=acceleration,
            tool_speed=self.tool_speed,
            orientation=self.orientation_task(raw, n),
            self_collision=self.self_collision,
            allowed_pairs=tuple((a - 1, b - 1) for a, b in self.allowed_pairs),
            **self.world(base_dir),
        )
        start = self.start_joints(problem)
        return dataclasses.replace(problem, start=start) if start is not None else problem

    def config(self, preset: str = "default", **overrides) -> PlannerConfig:
        """The run's parameters: the preset, then the file's ``cga:`` mapping, then ``overrides``."""
        try:
            return make_config(preset, **merge_params(self.cga, overrides))
        except ValidationError as exc:
            message = _one_line(exc, prefix="cga")
            # name the key as the file wrote it: flat names have no section in the file
            for section, model in SECTIONS.items():
                for name in set(model.model_fields) & set(self.cga):
                    message = message.replace(f"cga.{section}.{name}:", f"cga.{name}:")
            raise ScenarioError(message) from None
        except ValueError as exc:
            raise ScenarioError(f"cga: {exc}") from None


# --- built-in scenarios (the paper's four cases) ------------------------------------
_OBSTACLES_1 = [{"center": [-0.2, 0.46, 0.0], "radius": 0.05},
                {"center": [0.1, -0.57, 0.0], "radius": 0.07}]  # digest item 1: metres
_OBSTACLES_2 = [{"center": [-0.5, 0.5, 0.0], "radius": 0.05},
                {"center": [0.5, 0.8, 0.0], "radius": 0.07}]

BUILTIN_SCENARIOS: dict[str, dict] = {
    "2r-path1": {"name": "2r-path1", "robot": "planar-2r", "task": ["x", "y"],
                 "path": {"builtin": "seed-path-1", "samples": 100}, "obstacles": _OBSTACLES_1},
    "2r-path2": {"name": "2r-path2", "robot": "planar-2r", "task": ["x", "y"],
                 "path": {"builtin": "seed-path-2", "samples": 100}, "obstacles": _OBSTACLES_2},
    "puma-path1": {"name": "puma-path1", "robot": "puma560", "task": ["x", "y", "z"],
                   "path": {"builtin": "seed-path-1", "samples": 100}, "obstacles": _OBSTACLES_1},
    "puma-path2": {"name": "puma-path2", "robot": "puma560", "task": ["x", "y", "z"],
                   "path": {"builtin": "seed-path-2", "samples": 100, "z": 0.25},
                   "obstacles": _OBSTACLES_2},
}

BUILTIN_DESCRIPTIONS = {
    "2r-path1": "planar 2R, path 1 (eq. 27), obstacles of §5 path 1 (Table 1)",
    "2r-path2": "planar 2R, path 2 (eq. 28, z = 0), obstacles of §5 path 2 (Table 2)",
    "puma-path1": "PUMA 560 wrist centre, path 1 (eq. 27, z = 0) (Table 4)",
    "puma-path2": "PUMA 560 wrist centre, path 2 (eq. 28, z = 0.25) (Table 5)",
}


def _deg(rad: float) -> float:
    return round(float(rad) * 180 / math.pi, 10)


def robot_spec(robot: Robot) -> dict:
    """A robot as the editable ``robot:`` mapping of a scenario file (angles in degrees)."""
    links = []
    for row in robot.rows:
        link: dict[str, float | list[float]] = {"alpha": _deg(row.alpha), "a": float(row.a),
                                                "d": float(row.d)}
        if row.offset:
            link["offset"] = _deg(row.offset)
        if row.is_joint:
            link["limits"] = [_deg(row.limits[0]), _deg(row.limits[1])]
        else:
            assert row.fixed is not None  # what makes the row not a joint
            link["fixed"] = _deg(row.fixed)
        links.append(link)
    radius = [float(r) for r in robot.link_radius]
    spec: dict[str, object] = {"name": robot.name, "dh": robot.convention, "angle_unit": "deg",
                               "link_radius": radius[0] if len(set(radius)) == 1 else radius, "links": links}
    for key, xyz, rpy in (("tool", robot.tool, robot.tool_rpy_rad), ("base", robot.base, robot.base_rpy_rad)):
        if any(rpy):
            spec[key] = {"xyz": list(xyz), "rpy_deg": [_deg(a) for a in rpy]}
        elif any(xyz):
            spec[key] = list(xyz)
    return spec


def export_data(name: str) -> dict:
    """A built-in scenario with its robot written out row by row, for a user to edit."""
    data = json.loads(json.dumps(BUILTIN_SCENARIOS[name]))
    data["robot"] = robot_spec(parse_scenario(data).build_robot())
    return data


def _one_line(exc: ValidationError, prefix: str = "") -> str:
    err = exc.errors()[0]
    # a key the user wrote is quoted back short and printable (it may be any text)
    loc = [short_echo(str(x)) for x in err["loc"]]
    # unions report the member tried (e.g. 'RobotSpec'); drop those names from the path
    loc = [x for x in loc if not (x[:1].isupper() or x.startswith("literal[") or x in ("str", "float", "int"))]
    field = ".".join(([prefix] if prefix else []) + loc) or "scenario"
    msg = err["msg"].removeprefix("Value error, ")
    if not loc and re.match(r"^[a-z_][\w.]*: ", msg):  # a check across keys names its own field
        return " ".join(msg.split())
    if err["type"] == "extra_forbidden":
        msg = "unknown key"
    elif err["type"] == "finite_number":
        msg = "must be a finite number"
    return f"{field}: {msg}".replace("\n", " ")


def nonfinite_path(value: Any) -> list[str] | None:
    """Where in ``value`` (nested lists, tuples, dicts) a float is infinite or NaN, as the keys
    and indices leading to it; None if every float is finite.  Iterative, so any depth is safe.

    >>> nonfinite_path({"mutation_decades": [-1.0, float("inf")], "population": 8})
    ['mutation_decades', '1']
    >>> nonfinite_path({"population": 8}) is None
    True
    """
    stack: list[tuple[list[str], Any]] = [([], value)]
    while stack:
        where, v = stack.pop()
        if isinstance(v, float) and not math.isfinite(v):
            return where
        if isinstance(v, dict):
            stack.extend((where + [str(k)], x) for k, x in v.items())
        elif isinstance(v, (list, tuple)):
            stack.extend((where + [str(i)], x) for i, x in enumerate(v))
    return None


_CONTAINERS = (dict, list, tuple, set, frozenset)  # what the YAML, JSON and TOML loaders build


def check_size(data: Any) -> None:
    """Refuse a document nested deeper than ``MAX_DEPTH`` or holding more than ``MAX_NODES``
    values, both counted with every shared (aliased) value expanded where it is used.

    Linear in the number of distinct containers: each one's expanded size and depth are
    computed once (by identity), so ten levels of ten aliases each (1e10 values), or
    aliases stacked to a depth of thousands, are refused at once instead of being walked.

    >>> lol = ["lol"] * 10
    >>> for _ in range(9):
    ...     lol = [lol] * 10
    >>> check_size({"name": lol})
    Traceback (most recent call last):
    ...
    cgaplan.scenario.ScenarioError: scenario: more than 1000000 values (YAML aliases count at each use)
    """
    expanded: dict[int, tuple[int, int]] = {}  # id -> (values, levels), aliases expanded
    # post-order walk without recursion: (container, depth on this walk, children done?)
    stack: list[tuple[Any, int, bool]] = [(data, 1, False)]
    while stack:
        node, depth, done = stack.pop()
        if depth > MAX_DEPTH:  # also ends the walk of a document that contains itself
            raise ScenarioError(f"scenario: nested deeper than {MAX_DEPTH} levels")
        children = list(node.values()) if isinstance(node, dict) else list(node)
        if not done:
            if id(node) not in expanded:
                stack.append((node, depth, True))
                stack.extend((c, depth + 1, False) for c in children
                             if isinstance(c, _CONTAINERS) and id(c) not in expanded)
            continue
        inner = [expanded[id(c)] for c in children if isinstance(c, _CONTAINERS)]
        values = 1 + len(children) - len(inner) + sum(v for v, _ in inner)
        levels = 1 + max((lv for _, lv in inner), default=0)
        if values > MAX_NODES:
            raise ScenarioError(f"scenario: more than {MAX_NODES} values (YAML aliases count at each use)")
        if levels > MAX_DEPTH:
            raise ScenarioError(f"scenario: nested deeper than {MAX_DEPTH} levels")
        expanded[id(node)] = (values, levels)


def parse_scenario(data: Any) -> Scenario:
    """Validate a parsed document; every number finite, every size within the caps (module doc)."""
    if not isinstance(data, dict):
        raise ScenarioError("scenario: the file must hold a mapping of keys (name, robot, path, ...)")
    check_size(data)
    try:
        sc = Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(_one_line(exc)) from None
    bad = nonfinite_path(sc.cga)
    if bad is not None:
        raise ScenarioError(f"{'.'.join(['cga'] + [short_echo(k) for k in bad])}: must be a finite number")
    n = sc.path.n_knots(default=100)
    if n is None and sc.path.points is not None:
        n = len(sc.path.points)
    if n is not None:
        sc.check_knots(n, sc.path.knots_field())
    return sc


def check_run_size(problem: Problem, config: PlannerConfig, field: str = "cga.population") -> None:
    """Refuse a run of ``config`` on ``problem`` that needs more than ``MAX_RUN_BYTES`` (:func:`run_bytes`).

    The knot count was checked when the scenario was read; what is left to blame is the
    population, named by ``field`` (the ``cga:`` key, or a command-line override).
    """
    err = _size_error(field, config.operators.population, problem.n_joints, problem.n_knots)
    if err is not None:
        raise err


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader (no tags that build objects), refusing a key repeated in one mapping."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: set = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue  # '<<' merges: a key given beside them overrides by design
            key = self.construct_object(key_node, deep=True)
            try:
                repeated = key in seen
                seen.add(key)
            except TypeError:
                continue  # an unhashable key: the base constructor reports it
            if repeated:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {short_echo(str(key))!r} (line {key_node.start_mark.line + 1})",
                    key_node.start_mark)
        return super().construct_mapping(node, deep=deep)


def _unique_pairs(pairs: list[tuple[str, Any]]) -> dict:
    """``json.loads`` hook: a JSON object as a dict, refusing a repeated key."""
    out: dict = {}
    for k, v in pairs:
        if k in out:
            raise ScenarioError(f"duplicate key {short_echo(k)!r}")
        out[k] = v
    return out


def _load_yaml(text: str) -> Any:
    return yaml.load(text, Loader=_UniqueKeyLoader)  # a SafeLoader: tags never build objects


def _load_json(text: str) -> Any:
    return json.loads(text, object_pairs_hook=_unique_pairs)


_PARSERS: dict[str, Callable[[str], Any]] = {
    ".yaml": _load_yaml, ".yml": _load_yaml, ".json": _load_json,
    ".toml": tomllib.loads,  # TOML forbids repeated keys itself
}


def read_data(path: Path) -> Any:
    """The parsed document in a ``.yaml``/``.yml``/``.json``/``.toml`` file; every failure is one line."""
    parse = _PARSERS.get(path.suffix.lower())
    if parse is None:
        raise ScenarioError(
            f"scenario: {str(path)!r} is neither a built-in name nor a .yaml, .yml, .json or .toml file")
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"scenario: cannot read {str(path)!r}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"scenario: {str(path)!r} is not UTF-8 text") from None
    try:
        return parse(text)
    except RecursionError:
        # the parsers recurse once per level; past Python's limit the document is far deeper
        # than MAX_DEPTH anyway
        raise ScenarioError(f"scenario: cannot parse {path.name}: nested deeper than {MAX_DEPTH} levels") from None
    except (yaml.YAMLError, ValueError) as exc:  # JSONDecodeError, TOMLDecodeError, duplicate keys
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ScenarioError(f"scenario: cannot parse {path.name}: {short_echo(first, 200)}") from None


def load_scenario(ref: str | Path) -> tuple[Scenario, Path | None]:
    """A built-in name or a file path; returns the scenario and the folder relative paths start from."""
    ref_s = str(ref)
    if ref_s in BUILTIN_SCENARIOS:
        return parse_scenario(BUILTIN_SCENARIOS[ref_s]), None
    path = Path(ref_s)
    if not path.exists():
        raise ScenarioError(
            f"scenario: no file {ref_s!r} and no built-in of that name (built-ins: {', '.join(BUILTIN_SCENARIOS)})")
    return parse_scenario(read_data(path)), path.parent


def dump_scenario(data: dict, path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        return yaml.safe_dump(data, sort_keys=False)
    if suffix == ".json":
        return json.dumps(data, indent=2) + "\n"
    if suffix == ".toml":
        return tomli_w.dumps(data)
    raise ScenarioError(f"FILE: {path.name!r} must end in .yaml, .yml, .json or .toml")
