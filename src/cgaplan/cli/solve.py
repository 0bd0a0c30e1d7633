"""``cgaplan solve``: plan one scenario, pick the safest solution, time it, write what was asked for."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Optional

import typer
from rich.console import Console
from rich.table import Column, Table

from cgaplan.cli.options import (require_extra, MaxGenerations, Preset, Seed, Threads, check_outputs, err_console, error_line,
                                 fail, flag, out_console, print_closed_ok, write_output)
from cgaplan.outputs.io import atomic_write_text, positions_csv, write_json
from cgaplan.outputs.progress import BestSoFar, TerminalBar
from cgaplan.scenario import check_run_size, load_scenario

if TYPE_CHECKING:
    from cgaplan.model.problem import Problem
    from cgaplan.model.reach import ReachViolation
    from cgaplan.planner.timing import Trajectory
    from cgaplan.records import PlanResult


def reach_message(problem: Problem, violations: list[ReachViolation]) -> str:
    """One line naming the first path point out of reach (1-based) and the distances."""
    v = violations[0]
    axes = ", ".join("xyz"[a] for a in problem.task)
    where = "" if len(set(problem.task)) == 3 else f" in {axes}"
    bound = (f"beyond the arm's reach of {v.reach_m:.4f} m" if v.kind == "outer"
             else f"inside its inner reach of {v.reach_m:.4f} m")
    more = f"; {len(violations) - 1} more points are out of reach" if len(violations) > 1 else ""
    return (f"path: point {v.knot + 1} of {problem.n_knots} is {v.distance_m:.4f} m from the first joint"
            f"{where}, {bound}: no joint path can follow it{more}")


def timing_method(problem: Problem) -> str | None:
    """:func:`cgaplan.planner.timing.timing_method`, its refusals as usage errors (before planning)."""
    from cgaplan.planner.timing import timing_method as method_of

    try:
        return method_of(problem)
    except ValueError as exc:
        fail(str(exc))


def check_timing_extra(method: str | None) -> None:
    """Refuse, before planning, a timing whose optional packages are missing (the ``trajectory`` extra)."""
    needed = {"time-optimal": ("toppra", "scipy")}.get(method or "", ("scipy",) if method else ())
    missing = [m for m in needed if importlib.util.find_spec(m) is None]
    if missing:
        fail(f"{'/'.join(missing)}: the {method} timing needs the 'trajectory' extra "
             "(pip install 'cgaplan[trajectory]')")


def time_path(problem: Problem, joint_path_rad: Any) -> Trajectory:
    """:func:`cgaplan.planner.timing.time_problem_path`, a failure as one line."""
    from cgaplan.planner.timing import time_problem_path

    try:
        return time_problem_path(problem, joint_path_rad)
    except (ValueError, RuntimeError) as exc:
        # e.g. a tool speed that the acceleration limits cannot reach on this path
        fail(f"trajectory: {exc}")


def trajectory_summary(traj: Trajectory, joint_names: list[str]) -> dict[str, Any]:
    """The trajectory as the JSON reports it: duration, method, whether the limits hold, the worst use.

    ``worst`` names the joint and the 1-based path point nearest in time where the
    largest share of a limit is used (None without limits).
    """
    w = traj.worst
    worst = None if w is None else {"joint": joint_names[w.joint], "point": w.knot + 1, "time_s": w.time_s,
                                    "quantity": w.quantity, "ratio": w.ratio}
    return {"method": traj.method, "duration_s": traj.duration_s, "limits_hold": traj.limits_hold, "worst": worst,
            "max_chord_deviation_rad": traj.max_chord_deviation_rad.tolist()}


class _Progress(TerminalBar):
    """Generations done, with the best fitness and deviation found so far (never going backwards)."""

    def __init__(self, total: int, label: str, console: Console):
        from rich.progress import TextColumn
        super().__init__(label, total, TextColumn("gen {task.completed}/{task.total}"), console=console)
        self.best = BestSoFar()
        self.console = console

    def compiling(self, seconds: float | None) -> None:
        """Say so on stderr when the kernels compile (a cold numba cache), terminal or not."""
        if seconds is None:
            self.console.print("compiling kernels (first run only) ...", highlight=False)
            self.update(status="compiling kernels (first run only)")
        else:
            self.console.print(f"compiled kernels in {seconds:.1f} s (cached for later runs)", highlight=False)
            self.update(status="")

    def __call__(self, gen: int, live_best: dict) -> None:
        best = self.best.update(live_best)
        self.update(completed=gen,
                    status=f"best F {best['fitness']:.4f}  max dev {best['max_deviation'] * 1e3:.3f} mm")


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


def solutions_table(result: PlanResult) -> Table:
    """The distinct solutions with every criterion that decides validity, and the branch where known.

    Where a redundant task's front labelled some (``safest`` ... ``lightest``), the label, the joint
    travel and whether it is on the front of D_minAll against travel (``PlanResult.front``) too: the
    trade-off a user picks from."""
    has_branch = any(s.branch for s in result.solutions)
    # a branch name is the answer a reader looks for: never cut it
    branch_column = [Column("branch", no_wrap=True, min_width=max(len(s.branch.label) for s in result.solutions
                                                                   if s.branch is not None))] if has_branch else []
    has_front = any(s.label for s in result.solutions)
    front = set(result.front) if has_front else set()
    front_columns: list[Column | str] = [Column("label", no_wrap=True), "travel rad", "front"] if has_front else []
    t = Table("", *branch_column, *front_columns, "fitness", "max dev mm", "D_minAll m", "point",
              "centre m", "swept m", "collisions", "in limits", "no jump", "valid", title="distinct solutions")
    for k, s in enumerate(result.solutions, start=1):
        c = s.criteria
        branch = [s.branch.label if s.branch else "-"] if has_branch else []
        labels = [s.label or "-", f"{s.joint_travel_rad:.3f}", _yes(k - 1 in front)] if has_front else []
        t.add_row(("* " if s.selected else "  ") + str(k), *branch, *labels, f"{c.fitness:.5f}",
                  f"{c.max_deviation_m * 1e3:.4f}", f"{c.dmin_all_m:.4f}", str(c.dmin_all_knot + 1),
                  f"{c.dmin_all_center_m:.4f}", f"{c.dmin_swept_m:.4f}", str(c.collisions), _yes(c.within_limits),
                  _yes(c.continuous), _yes(c.valid))
    return t


def summary(result: PlanResult, traj: Trajectory | None, console: Console) -> None:
    j = result.selected.criteria
    verdict = "success" if result.success else "FAILED: no solution within tolerance, collision-free and within limits"
    branch = f" ({result.selected_branch})" if result.selected_branch else ""
    console.print(f"[bold]{result.scenario}[/bold] seed {result.seed} preset {result.preset}: {verdict}{branch}")
    compiled = f" (+ {result.run.compile_time_s:.2f} s compiling kernels)" if result.run.kernels_compiled else ""
    console.print(f"  termination {result.run.termination} after {result.run.generations} generations, "
                  f"{result.run.wall_time_s:.2f} s{compiled}")
    console.print(f"  fitness {j.fitness:.6f}  max deviation {j.max_deviation_m * 1e3:.6f} mm  "
                  f"D_minAll {j.dmin_all_m:.4f} m at point {j.dmin_all_knot + 1} "
                  f"(to centres {j.dmin_all_center_m:.4f} m)  collisions {j.collisions}")
    if result.selected.polish:
        p = result.selected.polish
        state = "accepted" if p.accepted else f"rejected ({p.reason})"
        console.print(f"  polish {state}: max deviation {p.max_deviation_before_m * 1e3:.6f} -> "
                      f"{p.max_deviation_after_m * 1e3:.6f} mm")
    if traj is not None:
        w = traj.worst
        use = "" if w is None else f", worst {w.quantity} use {w.ratio:.0%} (joint {w.joint + 1}, point {w.knot + 1})"
        console.print(f"  trajectory {traj.method}: {traj.duration_s:.3f} s, limits "
                      f"{'hold' if traj.limits_hold else 'BROKEN'}{use}")
    console.print(solutions_table(result))


def solve(
    scenario: str = typer.Argument(..., help="scenario file (.yaml/.yml/.json/.toml) or built-in name"),
    seed: Seed = 0,
    json_out: Annotated[Optional[str], typer.Option("--json", help="write the result as JSON to FILE, or - for stdout")] = None,
    preset: Preset = "default",
    max_generations: MaxGenerations = None,
    early_stop: Annotated[bool, flag("--early-stop/--no-early-stop",
                                     help="stop on success or stall (off: run exactly max-generations)")] = True,
    polish: Annotated[Optional[bool], flag("--polish/--no-polish",
                                           help="DLS refinement after the CGA (default: on, off for paper)")] = None,
    threads: Threads = None,
    csv_out: Annotated[Optional[str], typer.Option("--csv", help=(
        "write the selected joint path to FILE: t_s and each joint's position, velocity, acceleration when "
        "the scenario can be timed, else one row per path point (knot, positions)"))] = None,
    trajectory_out: Annotated[Optional[str], typer.Option("--trajectory", help=(
        "write the timed path as a ROS 2 trajectory_msgs/JointTrajectory JSON to FILE"))] = None,
    report: Annotated[Optional[str], typer.Option(help="write a self-contained HTML report to FILE")] = None,
    plots: Annotated[Optional[str], typer.Option(help="write the figures as PNG into DIR")] = None,
) -> None:
    """Plan a collision-free path for SCENARIO and pick the safest distinct solution."""
    from cgaplan.model.reach import unreachable_points
    from cgaplan.objective.kernel import set_threads
    from cgaplan.planner.plan import solve as plan
    from cgaplan.analysis.labels import labelled

    check_outputs({"--json": None if json_out == "-" else json_out, "--csv": csv_out,
                   "--trajectory": trajectory_out, "--report": report}, {"--plots": plots})
    sc, base = load_scenario(scenario)
    problem = sc.compile(base)
    method = timing_method(problem)
    if trajectory_out is not None and method is None:
        fail("--trajectory: the scenario has no timing: add path.duration_s with path.update_rate_hz, "
             "a tool_speed, or joint velocity and acceleration limits")
    check_timing_extra(method)
    for option, value in (("--plots", plots), ("--report", report)):
        if value is not None:
            require_extra(option, "figures", "matplotlib")
    overrides: dict[str, Any] = {}
    if max_generations is not None:
        overrides["max_generations"] = max_generations
    if not early_stop:
        overrides["early_stop"] = False
    if polish is not None:
        overrides["polish"] = {"enabled": polish}
    config = sc.config(preset, **overrides)
    check_run_size(problem, config)
    far = unreachable_points(problem)
    if far:
        error_line(reach_message(problem, far))
        raise typer.Exit(1)
    set_threads(threads)
    err = err_console()
    with _Progress(config.termination.max_generations, problem.name, err) as progress:
        result = labelled(problem, plan(problem, config, seed=seed, progress=progress,
                                        on_compile=progress.compiling))
    names = list(problem.robot.joint_names)
    traj = time_path(problem, result.selected.joint_path_rad) if method else None
    data = result.to_json()
    if traj is not None:
        data["trajectory"] = trajectory_summary(traj, names)
    if json_out is not None:
        write_output("--json", json_out, lambda: write_json(json_out, data))
    if csv_out is not None:
        from cgaplan.outputs.trajectory import trajectory_csv
        text = trajectory_csv(traj, names) if traj is not None else positions_csv(result.selected.joint_path_rad, names)
        write_output("--csv", csv_out, lambda: atomic_write_text(csv_out, text))
    if trajectory_out is not None and traj is not None:
        from cgaplan.outputs.trajectory import joint_trajectory_msg
        msg = joint_trajectory_msg(traj, names)
        write_output("--trajectory", trajectory_out, lambda: write_json(trajectory_out, msg))
    if plots is not None:
        from cgaplan.outputs.figures import write_run_figures
        write_output("--plots", plots, lambda: write_run_figures(problem, result, Path(plots), traj))
    if report is not None:
        from cgaplan.outputs.report import write_run_report
        write_output("--report", report, lambda: write_run_report(problem, result, Path(report), traj))
    print_closed_ok(lambda: summary(result, traj, err if json_out == "-" else out_console()))
    raise typer.Exit(0 if result.success else 1)
