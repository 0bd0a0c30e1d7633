"""The scenario file (YAML, TOML or JSON): schema, loading, built-ins, compilation to a Problem.

Every invalid input raises :class:`ScenarioError` with one line that names the
field, e.g. ``robot.links.2.limits: lower limit must be below the upper``.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
import tomli_w
import yaml
from pydantic import (BaseModel, ConfigDict, Discriminator, Field, Tag, ValidationError,
                      field_validator, model_validator)

from cgaplan.cga.config import HOME, SECTIONS, PlannerConfig, make_config, merge_params
from cgaplan.model.paths import SEED_PATHS, knots_from_rate, read_csv_points, resample
from cgaplan.model.problem import TASK_AXES, PenaltyWeights, Problem
from cgaplan.model.robot import BUILTIN_ROBOTS, DHRow, Robot


class ScenarioError(ValueError):
    """Invalid scenario input; the message is one line naming the field."""


def _finite(v):
    if isinstance(v, (list, tuple)):
        for x in v:
            _finite(x)
    elif isinstance(v, float) and not math.isfinite(v):
        raise ValueError("must be a finite number")
    return v


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class LinkSpec(_Strict):
    alpha: float = 0.0
    a: float = 0.0
    d: float = 0.0
    offset: float = 0.0
    limits: tuple[float, float] | None = None
    fixed: float | None = None

    _fin = field_validator("alpha", "a", "d", "offset", "limits", "fixed")(_finite)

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
    tool: tuple[float, float, float] = (0.0, 0.0, 0.0)
    base: tuple[float, float, float] = (0.0, 0.0, 0.0)
    links: list[LinkSpec] = Field(min_length=1)

    _fin = field_validator("link_radius", "tool", "base")(_finite)

    @field_validator("link_radius")
    @classmethod
    def _radius(cls, v):
        vals = v if isinstance(v, list) else [v]
        if any(r < 0 for r in vals):
            raise ValueError("radii must be >= 0")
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
    link_radius: float = Field(0.0, ge=0)


class PathSpec(_Strict):
    points: list[list[float]] | None = None
    csv: str | None = None
    builtin: Literal["seed-path-1", "seed-path-2"] | None = None
    z: float = 0.0
    samples: int | None = Field(None, ge=2)
    duration_s: float | None = Field(None, gt=0)
    update_rate_hz: float | None = Field(None, gt=0)

    _fin = field_validator("points", "z", "duration_s", "update_rate_hz")(_finite)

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
        if self.samples is not None:
            return self.samples
        if self.duration_s is not None:
            n = knots_from_rate(self.duration_s, self.update_rate_hz)
            if n < 2:
                raise ScenarioError("path.duration_s: duration_s * update_rate_hz gives fewer than 2 knots")
            return n
        return default if self.builtin is not None else None


class ObstacleSpec(_Strict):
    center: tuple[float, float, float]
    radius: float = Field(ge=0)

    _fin = field_validator("center", "radius")(_finite)


class PenaltySpec(_Strict):
    p_min: float = Field(0.2, ge=0)
    w_dmin: float = Field(0.3, ge=0)
    w_nc: float = Field(0.5, ge=0)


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
    safety_distance: float = Field(0.01, gt=0)
    tolerance: float = Field(0.001, gt=0)
    max_joint_step: float = Field(math.pi / 6, gt=0, description="radians per knot")
    penalty: PenaltySpec = PenaltySpec()
    cga: dict[str, Any] = {}

    _fin = field_validator("safety_distance", "tolerance", "max_joint_step")(_finite)

    @field_validator("task")
    @classmethod
    def _task(cls, v):
        if not v or len(set(v)) != len(v):
            raise ValueError("list each of x, y, z at most once, at least one")
        return v

    @field_validator("cga")
    @classmethod
    def _cga(cls, v):
        unknown = sorted(set(v) - set(HOME) - set(PlannerConfig.model_fields) | ({"preset"} & set(v)))
        if unknown:
            raise ValueError(f"unknown CGA parameter {unknown[0]!r}")
        return v

    def build_robot(self) -> Robot:
        if isinstance(self.robot, str):
            return BUILTIN_ROBOTS[self.robot]()
        if isinstance(self.robot, BuiltinRobotSpec):
            return BUILTIN_ROBOTS[self.robot.builtin](link_radius=self.robot.link_radius)
        return self.robot.build()

    def desired_path(self, base_dir: Path | None = None) -> np.ndarray:
        p = self.path
        n = p.n_knots(default=100)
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
    loc = [str(x) for x in err["loc"]]
    # unions report the member tried (e.g. 'RobotSpec'); drop those names from the path
    loc = [x for x in loc if not (x[:1].isupper() or x.startswith("literal[") or x in ("str", "float", "int"))]
    field = ".".join(([prefix] if prefix else []) + loc) or "scenario"
    msg = err["msg"].removeprefix("Value error, ")
    if err["type"] == "extra_forbidden":
        msg = "unknown key"
    return f"{field}: {msg}".replace("\n", " ")


def parse_scenario(data: Any) -> Scenario:
    if not isinstance(data, dict):
        raise ScenarioError("scenario: the file must hold a mapping of keys (name, robot, path, ...)")
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(_one_line(exc)) from None


def read_data(path: Path) -> Any:
    suffix = path.suffix.lower()
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"scenario: cannot read {str(path)!r}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"scenario: {str(path)!r} is not UTF-8 text") from None
    try:
        if suffix in (".yaml", ".yml"):
            return yaml.safe_load(text)
        if suffix == ".json":
            return json.loads(text)
        if suffix == ".toml":
            return tomllib.loads(text)
    except (yaml.YAMLError, json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ScenarioError(f"scenario: cannot parse {path.name}: {first}") from None
    raise ScenarioError(f"scenario: {str(path)!r} is neither a built-in name nor a .yaml, .yml, .json or .toml file")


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
