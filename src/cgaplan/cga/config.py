"""Every parameter of a run, nested by concern, and the presets as whole named configs.

A :class:`PlannerConfig` is validated once, frozen, and reported as it ran
(``model_dump()``), whatever the entry point: ``preset`` names the preset it was
made from, the other fields are the values that ran.  Scenario files may give
parameters nested (``cga: {termination: {max_generations: 500}}``) or, as files
written for earlier versions do, flat (``cga: {max_generations: 500}``): every
parameter name is unique across the sections, so a flat name has one home.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from cgaplan.model.problem import is_redundant

if TYPE_CHECKING:
    from cgaplan.model.problem import Problem


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class ObjectiveConfig(_Section):
    """What the run optimises beyond eq. 15 (see :class:`cgaplan.objective.objective.Objective`)."""

    jump_penalty: float = Field(0.0, ge=0, description=(
        "added to P for each knot step above the scenario's max_joint_step (0: eq. 15 as printed)"))


class OperatorsConfig(_Section):
    """Population, selection, crossover, mutation and repair (§4–5)."""

    population: int = Field(500, ge=2, description="N_p")
    init: Literal["tanh", "gaussian", "mixed"] = "tanh"
    selection_ratio: float = Field(0.5, gt=0, le=1, description="rank-based ratio R_rb")
    elite_fraction: float = Field(0.1, ge=0, lt=1, description="share of elites kept")
    p_ci: float = Field(0.9, ge=0, le=1, description="individual crossover probability")
    p_cj: float = Field(0.9, ge=0, le=1, description="joint crossover probability")
    p_mi: float = Field(0.9, ge=0, le=1, description="individual mutation probability")
    p_mj: float = Field(0.9, ge=0, le=1, description="joint mutation probability")
    sigma_max_fraction: float = Field(1 / 6, gt=0, le=1,
                                      description="sigma drawn in [1, fraction * N_k]")
    knotwise_rate: float = Field(0.0, ge=0, le=1,
                                 description="share of pairs crossed knot by knot on E(i)")
    knotwise_radius: float = Field(0.05, gt=0, description="radians: knot-wise sources this near")
    extend_rate: float = Field(0.0, ge=0, le=1, description=(
        "share of children whose worst-tracked run of knots is re-grown from the branch"))
    knotwise_elite: bool = Field(False, description="add each niche's knot-by-knot best")
    mutation_sigma_min: float = Field(1.0, gt=0, description="least bump width, knots")
    mutation_sigma_log: bool = Field(False, description="draw bump widths log-uniformly")
    mutation_amplitude: Literal["range", "log-uniform", "deviation"] = "range"
    mutation_decades: tuple[float, float] = Field((-1.0, 0.5), description=(
        "'deviation' steps: log-uniform between 10**lo and 10**hi times E(mu) / reach"))
    mutation_coupled: bool = Field(False, description="one bump for all joints of a child")
    mutation_min_amplitude: float = Field(1e-7, gt=0, description="radians, log-uniform only")
    mutation_centre: Literal["uniform", "deviation"] = "uniform"
    differential_rate: float = Field(0.0, ge=0, le=1,
                                     description="share of children given a differential bump")
    repair: Literal["clip", "rescale"] = "rescale"
    immigration_window: int = Field(400, ge=1, description="generations (single population)")
    immigration_threshold: float = Field(0.01, ge=0)

    @model_validator(mode="after")
    def _check(self) -> "OperatorsConfig":
        if not self.mutation_decades[0] < self.mutation_decades[1]:
            raise ValueError("mutation_decades: the first must be below the second")
        if self.elite_fraction * self.population >= self.population - 1:
            raise ValueError("elite_fraction leaves no room for children")
        return self


class IslandsConfig(_Section):
    """Islands that search for distinct solution branches at once (1: one population, as printed)."""

    niches: int = Field(1, ge=1, description="islands searching at once")
    niche_radius: float = Field(0.3, gt=0, description="radians, mean joint-angle distance")
    niche_patience: int = Field(0, ge=0,
                                description="generations an island may go without improving")
    explore_rounds: int = Field(1, ge=1, description=(
        "full rounds of fresh islands that must find nothing new before the tolerance rule stops"))
    watch_factor: float = Field(50.0, ge=0, description=(
        "an island within this many tolerances of the path that is safer than the best "
        "solution keeps the run going"))
    continuation_share: float = Field(0.0, ge=0, le=1, description=(
        "share of each fresh island (or of the first population) that follows the task from its "
        "knot 0 by damped least squares on FK (cgaplan.cga.continuation); 0: none"))


class TerminationConfig(_Section):
    """The stopping rules of §5."""

    max_generations: int = Field(10000, ge=1)
    stall_window: int = Field(1000, ge=1)
    stall_threshold: float = Field(0.01, ge=0)
    target_fitness: float = Field(0.99, gt=0, le=1)
    early_stop: bool = True
    stop_needs_clearance: bool = Field(True, description=(
        "the tolerance criterion also asks for no collision (the paper's asks deviation only)"))
    seeds_settled_window: int = Field(60, ge=1, description=(
        "generations: on a redundant task whose spare joints the planner spends, the run stops once it "
        "has a solution and the best fitness gained less than stall_threshold in this many (above the "
        "default niche_patience, so that the first islands have been recycled and fresh ones have looked "
        "elsewhere: 30 left a PUMA axis case at 94 % of its oracle)"))


class PolishConfig(_Section):
    """Damped least squares after the CGA, and when its result is accepted."""

    enabled: bool = True
    max_clearance_loss_m: float = Field(0.001, ge=0, description="polish may not cost more D_minAll")
    max_change_rad: float = Field(0.1, gt=0, description="per knot: a bigger change would mean another branch")
    eligible_factor: float = Field(50.0, gt=0, description=(
        "polish, and report, candidates within this many tolerances of the path"))


class RedundancyConfig(_Section):
    """Spare joints spent on clearance, when the arm has more joints than the task has coordinates
    (:mod:`cgaplan.planner.redundancy`).

    On a redundant task the selected solution is, in this order: (1) valid (the one definition,
    :mod:`cgaplan.objective.criteria`); (2) within the slack of the best D_minAll among the valid,
    the slack being the smaller of ``clearance_slack_m`` and ``clearance_slack_fraction`` times that
    best; (3) where the task fixes the timing (knot times, or a tool speed) and joint velocity or
    acceleration limits are given, those whose trajectory keeps the limits (if any does); (4) the
    least joint travel; (5) the smoothest (least sum of squared second differences).
    """

    use_spare_joints: bool = Field(True, description="run the stage on redundant tasks (others never)")
    self_motion_samples: int = Field(128, ge=1, description="self-motion samples per round, each a whole path")
    # 2 mm, not the 5 mm issue 10 first suggested: a path that gives up more than 2 mm can end below
    # the best of many chained-IK paths by more than that issue's own target allows, wherever the
    # search gains little clearance over chained IK (measured on a Panda seam, tests/test_redundant_arms.py)
    clearance_slack_m: float = Field(0.002, ge=0, description=(
        "metres: the most D_minAll the selected path may give up, below the best found, for less joint "
        "travel (the slack is the smaller of this and clearance_slack_fraction of the best)"))
    clearance_slack_fraction: float = Field(0.02, ge=0, le=1, description=(
        "share of the best D_minAll the selected path may give up for less joint travel: with a small "
        "clearance, 2 mm would be much of it (the slack is the smaller of this share and clearance_slack_m)"))
    follow_starts: int = Field(128, ge=0, description=(
        "random starts followed along the task by chained IK to seed the stage beside the CGA's solutions: "
        "a branch whose CGA paths all fall below the safety distance may be dropped by the CGA, yet clear "
        "the obstacles once its self-motion is spent (with 32, a PUMA axis case missed its one clear branch)"))
    walk_seeds: int = Field(8, ge=0, description=(
        "seeds (the most spread, branches first) from which the stage walks along the self-motion"))
    walk_steps: int = Field(40, ge=0, description="steps of each walk, both ways (0: no walks)")
    walk_step_rad: float = Field(0.1, gt=0, description=(
        "radians per walk step: every other step is a sample, so a thin clear stretch of the self-motion "
        "is not stepped over"))
    ascent_iterations: int = Field(20, ge=0, description="null-space clearance ascent steps on the safest path")
    smoothing_iterations: int = Field(20, ge=0, description="null-space smoothing steps on the smoothest path")
    front_points: int = Field(4, ge=0, description=(
        "clearance floors between the smoothest path's and the safety distance (or 0 m, where the best is "
        "below it) whose least-travel paths are reported too, with the least-travel collision-free one, as "
        "the front of D_minAll against joint travel; never selected (they are below the slack); 0: none"))
    # 2: on benchmarks/redundancy.py's cases more steps shorten a front path by under 1 % (20 by 0.5 % more)
    front_smoothing_iterations: int = Field(2, ge=0, description=(
        "null-space smoothing steps on each of those front paths"))

    def applies_to(self, problem: Problem) -> bool:
        """Whether a run of this config spends ``problem``'s spare joints: the stage is on and the
        task is redundant (:func:`cgaplan.model.problem.is_redundant`)."""
        return self.use_spare_joints and is_redundant(problem)


SECTIONS: dict[str, type[_Section]] = {
    "objective": ObjectiveConfig, "operators": OperatorsConfig, "islands": IslandsConfig,
    "termination": TerminationConfig, "polish": PolishConfig, "redundancy": RedundancyConfig,
}
# every parameter name has one section: what lets flat (older) files keep working
HOME = {name: section for section, model in SECTIONS.items() for name in model.model_fields}


class PlannerConfig(BaseModel):
    """A whole run's parameters.  Build one with :func:`make_config`."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    preset: str = "custom"
    objective: ObjectiveConfig = ObjectiveConfig()
    operators: OperatorsConfig = OperatorsConfig()
    islands: IslandsConfig = IslandsConfig()
    termination: TerminationConfig = TerminationConfig()
    polish: PolishConfig = PolishConfig()
    redundancy: RedundancyConfig = RedundancyConfig()
    kernel: Literal["numba", "numpy"] = Field("numba", description=(
        "compiled kernels, or the plain numpy reference of the same maths"))


def nest(params: dict[str, Any]) -> dict[str, Any]:
    """Flat parameter names moved into their sections; nested sections kept as given.

    >>> nest({"population": 8, "termination": {"stall_window": 5}, "kernel": "numpy"})
    {'operators': {'population': 8}, 'termination': {'stall_window': 5}, 'kernel': 'numpy'}
    """
    out: dict[str, Any] = {}
    for key, value in params.items():
        if key in HOME:
            out.setdefault(HOME[key], {})[key] = value
        elif key in SECTIONS and isinstance(value, dict):
            out.setdefault(key, {}).update(value)
        else:
            out[key] = value
    return out


def merge_params(*layers: dict[str, Any]) -> dict[str, Any]:
    """Parameter mappings (flat or nested) merged left to right, nested by section.

    >>> merge_params({"termination": {"stall_window": 5, "max_generations": 9}}, {"max_generations": 3})
    {'termination': {'stall_window': 5, 'max_generations': 3}}
    """
    out: dict[str, Any] = {}
    for layer in layers:
        out = _merge(out, nest(layer))
    return out


def _merge(base: dict[str, Any], changes: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = {**out[key], **value}
        else:
            out[key] = value
    return out


PRESETS: dict[str, PlannerConfig] = {
    # The paper's parameters and operators as printed (§5); no polish, the paper has none.
    "paper": PlannerConfig(preset="paper", termination=TerminationConfig(stop_needs_clearance=False),
                           polish=PolishConfig(enabled=False),
                           redundancy=RedundancyConfig(use_spare_joints=False)),
    # Ours: the same operators plus log-uniform step sizes, deviation-guided bump centres,
    # knot-wise crossover and elite, continuation, a continuity penalty, and islands that
    # keep several branches alive (docs/paper-notes.md says why each is there).
    "default": PlannerConfig(
        preset="default",
        objective=ObjectiveConfig(jump_penalty=0.5),
        operators=OperatorsConfig(
            population=300, mutation_amplitude="deviation", mutation_coupled=True,
            mutation_centre="deviation", mutation_sigma_min=0.4, mutation_sigma_log=True,
            knotwise_rate=0.5, knotwise_elite=True, extend_rate=0.1, immigration_window=100),
        islands=IslandsConfig(niches=4, niche_patience=40, continuation_share=0.25),
        termination=TerminationConfig(stall_window=500, max_generations=2000, target_fitness=1.0),
    ),
}


def make_config(preset: str = "default", **overrides: Any) -> PlannerConfig:
    """The named preset with ``overrides`` (flat names or nested sections) applied, validated once.

    >>> make_config("paper", max_generations=50).termination.max_generations
    50
    >>> make_config("default").preset, make_config("default").polish.enabled
    ('default', True)
    """
    if preset not in PRESETS:
        raise ValueError(f"preset: unknown preset {preset!r} (choose from {', '.join(PRESETS)})")
    if "preset" in overrides:
        raise ValueError("preset: give the preset by name, not as a parameter")
    base = PRESETS[preset].model_dump()
    return PlannerConfig.model_validate(_merge(base, nest(overrides)))
