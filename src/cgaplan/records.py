"""The typed, frozen records that modules hand each other: a plan, its solutions, run and history,
and the closed-form branch rows.

JSON exists only at the edges (the file ``cgaplan solve --json`` writes, the
dictionaries a Dask worker sends back, ``results.json``), through each record's
``to_json()`` and ``from_json()``; ``from_json(to_json(x)) == x`` for every record.
The top-level JSON of a plan carries ``schema_version`` (:data:`SCHEMA_VERSION`),
and :meth:`PlanResult.from_json` reads no other version.

One vocabulary throughout: units in names; knot indices 0-based inside, 1-based
``..._point`` numbers only in the JSON; joint paths ``(N_k, M)`` radians, knot by
knot, as in the JSON, the CSV and roboticstoolbox (the CGA works on ``(M, N_k)``
curves; the planner converts, once).  The criteria of a joint path are
:class:`cgaplan.objective.criteria.Criteria`, the one definition of "valid".
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, is_dataclass
from typing import Any, ClassVar, Sequence

import numpy as np

from cgaplan.cga.config import PlannerConfig
from cgaplan.objective.continuity import joint_travel
from cgaplan.objective.criteria import Criteria

SCHEMA_VERSION = 1

JsonDict = dict[str, Any]


def frozen_array(values: Any, dtype: type = float) -> np.ndarray:
    """A C-ordered, read-only copy: a frozen record's arrays do not change either.

    >>> a = frozen_array([[1, 2], [3, 4]])
    >>> a.dtype, a.flags.writeable
    (dtype('float64'), False)
    """
    a: np.ndarray = np.array(values, dtype=dtype, order="C")
    a.flags.writeable = False
    return a


def distance_from_json(value: float | None) -> float:
    """A clearance read back from JSON, which has no infinity: with no obstacle at all, D_minAll is
    infinite and written as null (:func:`cgaplan.outputs.io.finite_or_none`).

    >>> distance_from_json(None), distance_from_json(0.25)
    (inf, 0.25)
    """
    return math.inf if value is None else float(value)


def pareto_front(dmin_all_m: Sequence[float], joint_travel_rad: Sequence[float]) -> list[int]:
    """Indices of the points on the front of clearance against joint travel: those that no other point
    dominates (as much D_minAll or more and as little travel or less, strictly better in one), the
    first of exact repeats only; by D_minAll, highest first (then by travel), so the safest opens it
    and the least travel ends it.

    >>> pareto_front([0.05, 0.04, 0.03, 0.04, 0.05], [3.0, 2.0, 2.5, 2.0, 3.0])   # 2 dominated, 3 and 4 repeats
    [0, 1]
    >>> pareto_front([float("inf"), float("inf")], [2.0, 1.0]), pareto_front([], [])
    ([1], [])
    """
    d, t = list(map(float, dmin_all_m)), list(map(float, joint_travel_rad))
    order = sorted(range(len(d)), key=lambda i: (-d[i], t[i], i))
    out: list[int] = []
    for i in order:  # each kept point travels strictly less than every one before it, safer or as safe
        if not out or t[i] < t[out[-1]]:
            out.append(i)
    return out


def same_value(a: Any, b: Any) -> bool:
    """Equal values: arrays by shape and element (``==`` on arrays is elementwise), dataclasses
    field by field, and NaN (not assessed) equal to NaN.

    >>> same_value(np.zeros((2, 3)), np.zeros((3, 2))), same_value(np.ones(2), np.ones(2)), same_value(None, None)
    (False, True, True)
    >>> same_value(float("nan"), float("nan")), same_value(np.array([np.nan]), np.array([np.nan]))
    (True, True)
    """
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if not (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)):
            return False
        nan_ok = a.dtype.kind == "f" and b.dtype.kind == "f"
        return bool(np.array_equal(a, b, equal_nan=nan_ok))
    if is_dataclass(a) and not isinstance(a, type):
        return type(a) is type(b) and all(same_value(getattr(a, f.name), getattr(b, f.name)) for f in fields(a))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return bool(a == b)


class _ArrayFields:
    """Field-by-field equality for records that hold arrays (see :func:`same_value`)."""

    __dataclass_fields__: ClassVar[dict[str, Any]]

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return all(same_value(getattr(self, f.name), getattr(other, f.name)) for f in fields(self))


def criteria_from_json(data: JsonDict) -> Criteria:
    """:meth:`Criteria.from_json`, with JSON's nulls read back: a clearance is infinite with no
    obstacle at all; a swept clearance with obstacles, or a deviation between knots, is null only
    where it was not assessed (NaN, which no solution passes)."""
    no_obstacle = data["dmin_all_m"] is None
    swept, between = data["dmin_swept_m"], data["max_deviation_between_knots_m"]
    turn = data.get("max_orientation_error_between_knots_deg")
    return Criteria.from_json(data).replace(
        dmin_all_m=distance_from_json(data["dmin_all_m"]),
        dmin_all_center_m=distance_from_json(data["dmin_all_center_m"]),
        dmin_swept_m=(math.inf if no_obstacle else math.nan) if swept is None else float(swept),
        max_deviation_between_knots_m=math.nan if between is None else float(between),
        max_orientation_error_between_knots_deg=math.nan if turn is None else float(turn),
        dmin_mesh_exact_m=distance_from_json(data.get("dmin_mesh_exact_m")))


@dataclass(frozen=True)
class BranchMatch:
    """The closed-form IK branch a joint path lies on (:mod:`cgaplan.analysis.labels`)."""

    label: str  # "elbow-up"; for a path that jumps, the branches it visits: "elbow-up → elbow-down"
    distance_rad: float  # mean wrapped joint-angle difference to the nearest whole branch

    def to_json(self) -> JsonDict:
        return {"branch": self.label, "branch_distance_rad": self.distance_rad}

    @classmethod
    def from_json(cls, data: JsonDict) -> BranchMatch | None:
        """``None`` where the solution was never matched (``"branch": null``)."""
        if data.get("branch") is None:
            return None
        return cls(str(data["branch"]), float(data["branch_distance_rad"]))


@dataclass(frozen=True)
class PolishVerdict:
    """What polishing one solution did; ``reason`` says why the polished path was refused."""

    accepted: bool
    reason: str | None
    iterations: int
    max_change_rad: float
    max_deviation_before_m: float
    max_deviation_after_m: float
    dmin_all_before_m: float
    dmin_all_after_m: float
    wall_time_s: float

    def to_json(self) -> JsonDict:
        return {"ran": True, **asdict(self)}

    @classmethod
    def from_json(cls, data: JsonDict) -> PolishVerdict:
        return cls(accepted=bool(data["accepted"]), reason=data["reason"], iterations=int(data["iterations"]),
                   max_change_rad=float(data["max_change_rad"]),
                   max_deviation_before_m=float(data["max_deviation_before_m"]),
                   max_deviation_after_m=float(data["max_deviation_after_m"]),
                   dmin_all_before_m=distance_from_json(data["dmin_all_before_m"]),
                   dmin_all_after_m=distance_from_json(data["dmin_all_after_m"]),
                   wall_time_s=float(data["wall_time_s"]))


@dataclass(frozen=True, eq=False)
class Solution(_ArrayFields):
    """One distinct solution: a joint path and its criteria (a column of the paper's Tables 1–5)."""

    joint_path_rad: np.ndarray  # (N_k, M)
    criteria: Criteria
    found_generation: int = 0
    selected: bool = False
    branch: BranchMatch | None = None  # set by cgaplan.analysis.labels for the built-in robots
    polish: PolishVerdict | None = None  # None: not polished
    cga: Criteria | None = None  # the CGA's own criteria, before polish (None: not polished)
    # where a redundant task's front put it ("safest", "smoothest", "within-limits", "front", "lightest"); None: the CGA's
    label: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "joint_path_rad", frozen_array(self.joint_path_rad))

    def to_json(self) -> JsonDict:
        match = self.branch.to_json() if self.branch else {"branch": None, "branch_distance_rad": None}
        return {"selected": self.selected, **self.criteria.to_json(), "found_generation": self.found_generation,
                "joint_limit_feasible": self.criteria.within_limits,
                "polish": None if self.polish is None else self.polish.to_json(),
                "cga": None if self.cga is None else self.cga.to_json(), "label": self.label,
                "joint_travel_rad": self.joint_travel_rad, **match, "joint_path_rad": self.joint_path_rad.tolist()}

    @property
    def joint_travel_rad(self) -> float:
        """The path's total joint travel (:func:`cgaplan.objective.continuity.joint_travel`): written out, not read
        back (the path gives it)."""
        return joint_travel(self.joint_path_rad)

    @classmethod
    def from_json(cls, data: JsonDict) -> Solution:
        return cls(joint_path_rad=np.asarray(data["joint_path_rad"], dtype=float), criteria=criteria_from_json(data),
                   found_generation=int(data["found_generation"]), selected=bool(data["selected"]),
                   branch=BranchMatch.from_json(data),
                   polish=None if data.get("polish") is None else PolishVerdict.from_json(data["polish"]),
                   cga=None if data.get("cga") is None else criteria_from_json(data["cga"]),
                   label=data.get("label"))


@dataclass(frozen=True)
class RunSummary:
    """How the run went: why it ended, after how long, and what it threw away."""

    termination: str  # tolerance | target-fitness | stall | max-generations | interrupted
    generations: int
    wall_time_s: float  # the whole plan: the CGA, polish and selection; no compiling
    cga_wall_time_s: float
    candidates_discarded: int  # islands abandoned far from the path: search history, not branches
    # preparing the numba kernels before the plan (cga/warmup.py): compiling them on a cold
    # cache (the first run after an install), else loading them from numba's cache
    compile_time_s: float = 0.0
    kernels_compiled: bool = False

    def to_json(self) -> JsonDict:
        return asdict(self)

    @classmethod
    def from_json(cls, data: JsonDict) -> RunSummary:
        return cls(termination=str(data["termination"]), generations=int(data["generations"]),
                   wall_time_s=float(data["wall_time_s"]), cga_wall_time_s=float(data["cga_wall_time_s"]),
                   candidates_discarded=int(data["candidates_discarded"]),
                   compile_time_s=float(data.get("compile_time_s", 0.0)),
                   kernels_compiled=bool(data.get("kernels_compiled", False)))


@dataclass(frozen=True, eq=False)
class History(_ArrayFields):
    """The best individual of each generation (generation 0 included), as Figures 10, 14, 22 draw it."""

    best_fitness: np.ndarray  # (G + 1,)
    best_max_deviation_m: np.ndarray  # (G + 1,)
    best_dmin_all_m: np.ndarray  # (G + 1,); inf with no obstacle
    niches: np.ndarray  # (G + 1,) islands searching
    knots: tuple[int, ...]  # the 0-based knots followed (the first, the middle, the last)
    knot_angles_rad: np.ndarray  # (G + 1, len(knots), M): the best individual's angles at those knots

    def __post_init__(self) -> None:
        for name in ("best_fitness", "best_max_deviation_m", "best_dmin_all_m"):
            object.__setattr__(self, name, frozen_array(getattr(self, name)))
        object.__setattr__(self, "niches", frozen_array(self.niches, int))
        object.__setattr__(self, "knots", tuple(int(k) for k in self.knots))
        object.__setattr__(self, "knot_angles_rad", frozen_array(self.knot_angles_rad))
        n = len(self.best_fitness)
        if not (len(self.best_max_deviation_m) == len(self.best_dmin_all_m) == len(self.niches) == n
                and self.knot_angles_rad.ndim == 3 and self.knot_angles_rad.shape[:2] == (n, len(self.knots))):
            raise ValueError("history: every series needs one entry per generation, each knot its angles")

    def to_json(self) -> JsonDict:
        return {"best_fitness": self.best_fitness.tolist(), "best_max_deviation_m": self.best_max_deviation_m.tolist(),
                "best_dmin_all_m": self.best_dmin_all_m.tolist(), "niches": self.niches.tolist(),
                "knots": [k + 1 for k in self.knots], "knot_angles_rad": self.knot_angles_rad.tolist()}

    @classmethod
    def from_json(cls, data: JsonDict) -> History:
        return cls(best_fitness=np.asarray(data["best_fitness"], dtype=float),
                   best_max_deviation_m=np.asarray(data["best_max_deviation_m"], dtype=float),
                   best_dmin_all_m=np.array([distance_from_json(v) for v in data["best_dmin_all_m"]]),
                   niches=np.asarray(data["niches"], dtype=int),
                   knots=tuple(int(k) - 1 for k in data["knots"]),
                   knot_angles_rad=np.asarray(data["knot_angles_rad"], dtype=float))


def joint_range_deg(joint_path_rad: np.ndarray) -> np.ndarray:
    """``(M, 2)``: each joint's least and greatest angle along a joint path ``(N_k, M)``, degrees.

    >>> joint_range_deg(np.deg2rad([[10.0, -5.0], [30.0, -50.0], [20.0, 0.0]])).round(9).tolist()
    [[10.0, 30.0], [-50.0, 0.0]]
    """
    q = np.rad2deg(joint_path_rad)
    return np.stack([q.min(axis=0), q.max(axis=0)], axis=1)


@dataclass(frozen=True, eq=False)
class BranchRow(_ArrayFields):
    """One closed-form IK branch along the whole path (:func:`cgaplan.analysis.branches.branch_table`).

    ``joint_limit_feasible``: each joint's curve has a representative inside its
    limits (digest item 7), which is then ``joint_path_rad``.  ``safest``: the
    feasible, collision-free branch with the largest D_minAll, the one the planner
    should select.
    """

    label: str
    joint_limit_feasible: bool
    joint_path_rad: np.ndarray | None  # (N_k, M); None where some path point is out of reach
    criteria: Criteria | None  # of joint_path_rad
    safest: bool = False

    def __post_init__(self) -> None:
        if (self.joint_path_rad is None) != (self.criteria is None):
            raise ValueError("branch row: a path and its criteria go together")
        if self.joint_path_rad is not None:
            object.__setattr__(self, "joint_path_rad", frozen_array(self.joint_path_rad))

    @property
    def reachable(self) -> bool:
        return self.joint_path_rad is not None

    @property
    def joint_range_deg(self) -> np.ndarray | None:
        return None if self.joint_path_rad is None else joint_range_deg(self.joint_path_rad)

    def to_json(self) -> JsonDict:
        head = {"label": self.label, "reachable": self.reachable, "joint_limit_feasible": self.joint_limit_feasible,
                "safest": self.safest}
        if self.criteria is None or self.joint_path_rad is None:
            return {**head, "collision_free": None, "collisions": None, "dmin_all_m": None, "dmin_all_point": None,
                    "dmin_all_center_m": None, "dmin_all_center_point": None, "joint_path_rad": None}
        return {**head, **self.criteria.to_json(), "joint_range_deg": joint_range_deg(self.joint_path_rad).tolist(),
                "joint_path_rad": self.joint_path_rad.tolist()}

    @classmethod
    def from_json(cls, data: JsonDict) -> BranchRow:
        path = data.get("joint_path_rad")
        return cls(label=str(data["label"]), joint_limit_feasible=bool(data["joint_limit_feasible"]),
                   joint_path_rad=None if path is None else np.asarray(path, dtype=float),
                   criteria=None if path is None else criteria_from_json(data), safest=bool(data["safest"]))


@dataclass(frozen=True, eq=False)
class PlanResult(_ArrayFields):
    """One planned scenario: the distinct solutions (exactly one selected), the run and its history.

    The compiled :class:`~cgaplan.model.problem.Problem` is not part of it: it is
    an input, which the figures and the report take beside the plan.
    """

    scenario: str
    seed: int
    config: PlannerConfig  # as it ran, its preset named
    solutions: tuple[Solution, ...]  # most useful first: valid ones by clearance, then the rest by fitness
    run: RunSummary
    history: History | None  # None where it was not kept (batch lines)
    n_knots: int
    n_joints: int
    tolerance_m: float
    safety_distance_m: float
    knot_times_s: np.ndarray | None  # (N_k,) from the path update rate (eq. 11), if known

    def __post_init__(self) -> None:
        object.__setattr__(self, "solutions", tuple(self.solutions))
        if sum(s.selected for s in self.solutions) != 1:
            raise ValueError("plan: exactly one solution must be selected")
        if self.knot_times_s is not None:
            object.__setattr__(self, "knot_times_s", frozen_array(self.knot_times_s))

    @property
    def preset(self) -> str:
        return self.config.preset

    @property
    def polish_enabled(self) -> bool:
        return self.config.polish.enabled

    @property
    def selected(self) -> Solution:
        return next(s for s in self.solutions if s.selected)

    @property
    def success(self) -> bool:
        """The selected solution is valid (:func:`cgaplan.objective.criteria.acceptable`)."""
        return self.selected.criteria.valid

    @property
    def front(self) -> tuple[int, ...]:
        """Indices into ``solutions`` of the valid ones on the front of D_minAll against joint travel
        (:func:`pareto_front`), safest first: on a redundant task, the trade-off the selection made (it
        takes the least travel within the slack of the best, :class:`~cgaplan.cga.config.RedundancyConfig`)."""
        valid = [i for i, s in enumerate(self.solutions) if s.criteria.valid]
        on = pareto_front([self.solutions[i].criteria.dmin_all_m for i in valid],
                          [self.solutions[i].joint_travel_rad for i in valid])
        return tuple(valid[k] for k in on)

    @property
    def joint_path(self) -> np.ndarray:
        """The selected solution's joint path, ``(N_k, M)`` radians (like the JSON, the CSV and
        roboticstoolbox)."""
        return self.selected.joint_path_rad

    @property
    def selected_branch(self) -> str | None:
        """The selected solution's branch label, where the run succeeded and the solutions are labelled."""
        branch = self.selected.branch
        return branch.label if self.success and branch is not None else None

    def to_json(self, include_history: bool = True) -> JsonDict:
        """The JSON of ``cgaplan solve``: the selected solution's criteria at the top level, then every solution."""
        s = self.selected
        out = {
            "schema_version": SCHEMA_VERSION,
            "scenario": self.scenario,
            "seed": self.seed,
            "preset": self.preset,
            "success": self.success,
            **self.run.to_json(),
            **s.criteria.to_json(),
            "polish": {"enabled": self.polish_enabled, **(s.polish.to_json() if s.polish else {"ran": False})},
            "cga": (s.cga or s.criteria).to_json(),
            "n_knots": self.n_knots,
            "n_joints": self.n_joints,
            "tolerance_m": self.tolerance_m,
            "safety_distance_m": self.safety_distance_m,
            "knot_times_s": None if self.knot_times_s is None else self.knot_times_s.tolist(),
            "joint_path_rad": s.joint_path_rad.tolist(),
            "selected_branch": self.selected_branch,
            "solutions": [x.to_json() for x in self.solutions],
            # derived from the solutions (not read back): 1-based numbers into "solutions", safest first
            "front": [{"solution": i + 1, "label": self.solutions[i].label,
                       "dmin_all_m": self.solutions[i].criteria.dmin_all_m,
                       "joint_travel_rad": self.solutions[i].joint_travel_rad, "selected": self.solutions[i].selected}
                      for i in self.front],
            "config": self.config.model_dump(mode="json"),
        }
        if include_history and self.history is not None:
            out["history"] = self.history.to_json()
        return out

    @classmethod
    def from_json(cls, data: JsonDict) -> PlanResult:
        version = data.get("schema_version")
        if version != SCHEMA_VERSION:
            raise ValueError(f"schema_version: this cgaplan reads plans of version {SCHEMA_VERSION}, not {version!r}")
        times = data.get("knot_times_s")
        return cls(scenario=str(data["scenario"]), seed=int(data["seed"]),
                   config=PlannerConfig.model_validate(data["config"]),
                   solutions=tuple(Solution.from_json(s) for s in data["solutions"]),
                   run=RunSummary.from_json(data),
                   history=History.from_json(data["history"]) if data.get("history") is not None else None,
                   n_knots=int(data["n_knots"]), n_joints=int(data["n_joints"]),
                   tolerance_m=float(data["tolerance_m"]), safety_distance_m=float(data["safety_distance_m"]),
                   knot_times_s=None if times is None else np.asarray(times, dtype=float))


@dataclass(frozen=True)
class FailedRun:
    """A batch run that did not run: an exception on the worker, a lost worker, a scenario that would not load."""

    scenario: str  # as the user named it
    seed: int
    error: str  # one line

    def to_json(self) -> JsonDict:
        return {"scenario": self.scenario, "seed": self.seed, "ok": False, "error": self.error}

    @classmethod
    def from_json(cls, data: JsonDict) -> FailedRun:
        return cls(str(data["scenario"]), int(data["seed"]), str(data["error"]))
