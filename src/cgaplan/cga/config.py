"""CGA parameters and the two presets, ``paper`` and ``default``."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class CGAConfig(BaseModel):
    """Every parameter of the CGA (§4–5).  Unspecified ones come from a preset."""

    model_config = ConfigDict(extra="forbid", frozen=True)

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
    niches: int = Field(1, ge=1, description="islands searching at once (1: one population, as printed)")
    niche_radius: float = Field(0.3, gt=0, description="radians, mean joint-angle distance")
    niche_patience: int = Field(0, ge=0,
                                description="generations a niche may go without improving")
    watch_factor: float = Field(50.0, ge=0, description=(
        "a niche within this many tolerances of the path that is safer than the best "
        "solution keeps the run going"))
    jump_penalty: float = Field(0.0, ge=0, description=(
        "added to P for each knot step above the scenario's max_joint_step (0: eq. 15 as printed)"))
    immigration_window: int = Field(400, ge=1)
    immigration_threshold: float = Field(0.01, ge=0)
    max_generations: int = Field(10000, ge=1)
    stall_window: int = Field(1000, ge=1)
    stall_threshold: float = Field(0.01, ge=0)
    target_fitness: float = Field(0.99, gt=0, le=1)
    early_stop: bool = True
    kernel: Literal["numba", "numpy"] = Field("numba", description=(
        "compiled kernels, or the plain numpy reference of the same maths"))
    stop_needs_clearance: bool = Field(True, description=(
        "the tolerance criterion also asks for no collision (the paper's asks deviation only)"))

    @model_validator(mode="after")
    def _check(self) -> "CGAConfig":
        if not self.mutation_decades[0] < self.mutation_decades[1]:
            raise ValueError("mutation_decades: the first must be below the second")
        if self.elite_fraction * self.population >= self.population - 1:
            raise ValueError("elite_fraction leaves no room for children")
        return self


PRESETS: dict[str, dict] = {
    # The paper's parameters and operators as printed (§5).
    "paper": {"stop_needs_clearance": False},
    # Ours: the same operators plus log-uniform step sizes, deviation-guided bump
    # centres, a differential bump, and niches that keep several branches alive.
    "default": {
        "population": 300,
        "mutation_amplitude": "deviation",
        "mutation_coupled": True,
        "mutation_centre": "deviation",
        "mutation_sigma_min": 0.4,
        "mutation_sigma_log": True,
        "knotwise_rate": 0.5,
        "knotwise_elite": True,
        "extend_rate": 0.1,
        "niches": 4,
        "jump_penalty": 0.5,
        "niche_patience": 40,
        "immigration_window": 100,
        "stall_window": 500,
        "max_generations": 2000,
        "target_fitness": 1.0,
    },
}


def make_config(preset: str = "default", **overrides) -> CGAConfig:
    if preset not in PRESETS:
        raise ValueError(f"preset: unknown preset {preset!r} (choose from {', '.join(PRESETS)})")
    return CGAConfig(**{**PRESETS[preset], **overrides})
