"""The continuous genetic algorithm: operators, parameters and the loop."""

from cgaplan.cga.config import PRESETS, CGAConfig, make_config
from cgaplan.cga.engine import CGA, Candidate, RunResult

__all__ = ["CGA", "CGAConfig", "Candidate", "PRESETS", "RunResult", "make_config"]
