"""The continuous genetic algorithm: operators, parameters and the loop."""

from cgaplan.cga.config import PRESETS, PlannerConfig, make_config
from cgaplan.cga.engine import CGA, Candidate, History, RunResult

__all__ = ["CGA", "Candidate", "History", "PRESETS", "PlannerConfig", "RunResult", "make_config"]
