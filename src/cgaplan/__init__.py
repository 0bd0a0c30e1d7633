"""cgaplan: collision-free Cartesian path planning with a continuous genetic algorithm.

``cgaplan.plan(scenario, seed=0)`` is the one-call entry point and ``cgaplan.trajectory(scenario,
plan)`` times its result (:mod:`cgaplan.api`);
``cgaplan.Scenario`` is the scenario schema.  Both are loaded on first use, so that
``import cgaplan`` (and the command line's start-up) stays light.
"""

from typing import Any

__version__ = "0.2.0"
__all__ = ["Scenario", "ScenarioError", "plan", "trajectory", "__version__"]


def __getattr__(name: str) -> Any:
    if name in ("plan", "trajectory"):
        from cgaplan import api
        return getattr(api, name)
    if name in ("Scenario", "ScenarioError"):
        from cgaplan import scenario
        return getattr(scenario, name)
    raise AttributeError(f"module 'cgaplan' has no attribute {name!r}")
