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

import json
import math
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
from cgaplan.model.problem import TASK_AXES, PenaltyWeights, Problem
from cgaplan.model.robot import BUILTIN_ROBOTS, DHRow, Robot


class ScenarioError(ValueError):
    """Invalid scenario input; the message is one line naming the field."""


MAX_LENGTH_M = 1e3  # metres: no length or coordinate of a manipulator's scene is a kilometre
MAX_ANGLE = 3600.0  # ten turns in degrees (and more in radians): no joint limit or offset is beyond
MAX_WEIGHT = 1e6  # penalty weights: keeps 1 / (1 + E + P) (eq. 15) well above zero
MAX_ROWS = 100  # D-H rows of one robot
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
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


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


class RobotSpec(_Strict):
    name: str = "custom"
    dh: Literal["standard", "modified"] = "standard"
    angle_unit: Literal["deg", "rad"] = "deg"
    link_radius: float | list[float] = 0.0
    tool: tuple[Length, Length, Length] = (0.0, 0.0, 0.0)
    base: tuple[Length, Length, Length] = (0.0, 0.0, 0.0)
    links: list[LinkSpec] = Field(min_length=1, max_length=MAX_ROWS)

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
        try:
            return Robot(name=self.name, rows=tuple(rows), convention=self.dh,
                         link_radius=tuple(radius), tool=self.tool, base=self.base)
        except ValueError as exc:
            raise ScenarioError(f"robot.{exc}") from None


class BuiltinRobotSpec(_Strict):
    builtin: Literal["planar-2r", "puma560"]
    link_radius: Distance = 0.0


class PathSpec(_Strict):
    points: list[list[Length]] | None = None
    csv: str | None = None
    builtin: Literal["seed-path-1", "seed-path-2"] | None = None
    z: Length = 0.0
    samples: int | None = Field(None, ge=2)
    duration_s: float | None = Field(None, gt=0)
    update_rate_hz: float | None = Field(None, gt=0)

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
    center: tuple[Length, Length, Length]
    radius: Distance



class PenaltySpec(_Strict):
    p_min: Weight = 0.2
    w_dmin: Weight = 0.3
    w_nc: Weight = 0.5



def _robot_kind(v) -> str:
    """Which robot form a value is, so errors come from that form only."""
    if isinstance(v, str):
        return "Name"
    if isinstance(v, dict) and "builtin" in v:
        return "Builtin"
    if isinstance(v, (BuiltinRobotSpec, RobotSpec)):
        return "Builtin" if isinstance(v, BuiltinRobotSpec) else "Custom"
    return "Custom"


RobotField = Annotated[
    Union[Annotated[Literal["planar-2r", "puma560"], Tag("Name")],
          Annotated[BuiltinRobotSpec, Tag("Builtin")],
          Annotated[RobotSpec, Tag("Custom")]],
    Discriminator(_robot_kind),
]


class Scenario(_Strict):
    name: str = "scenario"
    robot: RobotField
    task: list[Literal["x", "y", "z"]] = ["x", "y", "z"]
    path: PathSpec
    obstacles: list[ObstacleSpec] = []
    safety_distance: Annotated[Positive, _bounded(MAX_LENGTH_M, "m")] = 0.01
    tolerance: Annotated[Positive, _bounded(MAX_LENGTH_M, "m")] = 0.001
    max_joint_step: Annotated[Positive, _bounded(MAX_ANGLE, "rad"),
                              Field(description="radians per knot")] = math.pi / 6
    penalty: PenaltySpec = PenaltySpec()
    cga: dict[str, Any] = {}

    @field_validator("task")
    @classmethod
    def _task(cls, v):
        if not v or len(set(v)) != len(v):
            raise ValueError("list each of x, y, z at most once, at least one")
        return v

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

    def build_robot(self) -> Robot:
        if isinstance(self.robot, str):
            return BUILTIN_ROBOTS[self.robot]()
        if isinstance(self.robot, BuiltinRobotSpec):
            return BUILTIN_ROBOTS[self.robot.builtin](link_radius=self.robot.link_radius)
        return self.robot.build()

    def desired_path(self, base_dir: Path | None = None) -> np.ndarray:
        p = self.path
        n = p.n_knots(default=100)  # its size was checked by parse_scenario
        task = [TASK_AXES[a] for a in self.task]
        if p.builtin is not None:
            return SEED_PATHS[p.builtin](n, z=p.z)
        if p.points is not None:
            raw = np.asarray(p.points, dtype=float)
            where = "path.points"
        else:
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
                f"{len(task)} ({', '.join(self.task)}), not {raw.shape[1]}")
        return resample(full, n) if n is not None else full

    def compile(self, base_dir: Path | None = None) -> Problem:
        robot = self.build_robot()
        desired = self.desired_path(base_dir)
        return Problem(
            name=self.name,
            robot=robot,
            desired=desired,
            task=tuple(TASK_AXES[a] for a in self.task),
            obstacle_centres=np.array([o.center for o in self.obstacles], dtype=float).reshape(-1, 3),
            obstacle_radii=np.array([o.radius for o in self.obstacles], dtype=float),
            safety_distance=self.safety_distance,
            tolerance=self.tolerance,
            penalty=PenaltyWeights(**self.penalty.model_dump()),
            update_rate_hz=self.path.update_rate_hz,
            max_joint_step=self.max_joint_step,
        )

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
        link = {"alpha": _deg(row.alpha), "a": float(row.a), "d": float(row.d)}
        if row.offset:
            link["offset"] = _deg(row.offset)
        if row.is_joint:
            link["limits"] = [_deg(row.limits[0]), _deg(row.limits[1])]
        else:
            link["fixed"] = _deg(row.fixed)
        links.append(link)
    radius = [float(r) for r in robot.link_radius]
    spec = {"name": robot.name, "dh": robot.convention, "angle_unit": "deg",
            "link_radius": radius[0] if len(set(radius)) == 1 else radius, "links": links}
    if robot.has_tool:
        spec["tool"] = list(robot.tool)
    if any(robot.base):
        spec["base"] = list(robot.base)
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
