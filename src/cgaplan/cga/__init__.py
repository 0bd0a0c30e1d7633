"""The continuous genetic algorithm: operators, parameters and the loop."""

from .config import PRESETS, CGAConfig, make_config
from .engine import CGA, Candidate, RunResult

__all__ = ["CGA", "CGAConfig", "Candidate", "PRESETS", "RunResult", "make_config"]
