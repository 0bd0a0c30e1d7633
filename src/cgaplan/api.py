"""The one-call entry point: ``cgaplan.plan(scenario, seed=0, preset="default", **parameters)``.

    import cgaplan
    plan = cgaplan.plan("2r-path2", seed=0)
    plan.success, plan.joint_path.shape      # (True, (100, 2)): knots x joints, radians
    plan.solutions, plan.selected, plan.to_json()["preset"]
    traj = cgaplan.trajectory("my-cell.yaml", plan)   # times, positions, velocities, accelerations
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Mapping

from cgaplan.scenario import Scenario, ScenarioError, load_scenario, parse_scenario


def _compiled(scenario: str | Path | Scenario | Mapping[str, Any], base_dir: str | Path | None):
    """The scenario (a name, a file, a Scenario or a mapping) and its compiled problem; relative
    files (CSV paths, meshes, URDFs) from ``base_dir``, else from the scenario file's folder."""
    if isinstance(scenario, Scenario):
        sc, base = scenario, None
    elif isinstance(scenario, Mapping):
        sc, base = parse_scenario(dict(scenario)), None
    else:
        sc, base = load_scenario(scenario)
    return sc, sc.compile(Path(base_dir) if base_dir is not None else base)


def plan(scenario: str | Path | Scenario | Mapping[str, Any], *, seed: int = 0, preset: str = "default",
         threads: int | None = None, progress: Callable[[int, dict], None] | None = None,
         base_dir: str | Path | None = None, on_compile: Callable[[float | None], None] | None = None,
         **parameters: Any):
    """Plan one scenario and return the plan record (see :mod:`cgaplan.records`).

    ``scenario`` is a built-in name (``cgaplan scenarios`` lists them), a scenario file
    (.yaml, .yml, .json, .toml), a :class:`~cgaplan.scenario.Scenario`, or the same keys as
    a mapping.  ``preset`` names a whole configuration (``paper`` or ``default``);
    ``parameters`` override any of its values, flat (``max_generations=500``) or nested
    (``termination={"max_generations": 500}``), exactly as a scenario's ``cga:`` key does.
    The plan's ``preset`` and ``config`` report what ran.  Bad input raises
    :class:`~cgaplan.scenario.ScenarioError` with a one-line message naming the field.

    The first plan after an install compiles the numba kernels (seconds; cached for later
    processes): ``on_compile(None)`` is called when that starts and ``on_compile(seconds)``
    when it ends.  The plan's ``wall_time_s`` excludes it; its ``compile_time_s`` is that time.
    """
    from cgaplan.objective.kernel import set_threads
    from cgaplan.planner.plan import solve

    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"seed: must be an integer >= 0, not {seed!r}")
    sc, problem = _compiled(scenario, base_dir)
    config = sc.config(preset, **parameters)
    if threads is not None:
        set_threads(threads)
    return solve(problem, config, seed=seed, progress=progress, on_compile=on_compile)


def trajectory(scenario: str | Path | Scenario | Mapping[str, Any], plan, *, base_dir: str | Path | None = None):
    """The plan's selected joint path timed as ``scenario`` asks (:mod:`cgaplan.planner.timing`):
    a :class:`~cgaplan.planner.timing.Trajectory` with ``time_s`` (N_k,) and ``positions_rad``,
    ``velocities_rad_s``, ``accelerations_rad_s2`` (N_k, M), knots x joints like roboticstoolbox.

    The scenario gives the timing: knot times (``path.duration_s`` with ``update_rate_hz``), a
    ``tool_speed``, or joint velocity and acceleration limits (the time-optimal timing, which
    needs the ``trajectory`` extra).  A scenario without any raises ScenarioError.
    """
    import importlib.util

    # planner.timing imports scipy only where it times a path: ask for it here
    if importlib.util.find_spec("scipy") is None:
        raise ScenarioError("trajectory: timing needs the 'trajectory' extra: pip install 'cgaplan[trajectory]'")
    from cgaplan.planner.timing import time_problem_path

    _, problem = _compiled(scenario, base_dir)
    try:
        return time_problem_path(problem, plan.joint_path)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
