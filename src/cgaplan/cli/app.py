"""The command line: ``cgaplan solve | branches | scenarios | export | bench | reproduce | batch``.

Exit status: 0 success; 1 the run ended without a solution within tolerance,
collision-free and within limits, or a path point is certainly out of reach
(said before any generation); 2 invalid input or usage (one line on stderr
naming the field, no traceback); 130 interrupted before a run was under way.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Optional

import typer
from rich.console import Console
from rich.table import Table

from cgaplan.outputs.io import (OutputPathError, atomic_write_text, check_output_dir, check_output_file,
                                trajectory_csv, write_json)
from cgaplan.outputs.progress import TerminalBar
from cgaplan.scenario import (BUILTIN_DESCRIPTIONS, BUILTIN_SCENARIOS, ScenarioError, check_run_size,
                              dump_scenario, export_data, load_scenario)

if TYPE_CHECKING:
    from cgaplan.model.problem import Problem
    from cgaplan.model.reach import ReachViolation

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Collision-free Cartesian path planning with a continuous genetic algorithm.")
class _Console(Console):
    def on_broken_pipe(self) -> None:
        # rich exits with status 1 here; the run's own status (0/1) must stand
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


err = _Console(stderr=True, soft_wrap=True, width=None if sys.stderr.isatty() else 130)


def out_console() -> Console:
    return _Console(soft_wrap=True, width=None if sys.stdout.isatty() else 130)


class UsageError(Exception):
    """Bad input: reported as one line, exit status 2."""


def fail(message: str) -> None:
    raise UsageError(message)


def _load(ref: str):
    scenario, base = load_scenario(ref)
    return scenario, scenario.compile(base)


def check_outputs(files: dict[str, str | None], folders: dict[str, str | None] | None = None) -> None:
    """Every output option given (option name -> path) can be written, and no two name one path;
    checked before any planning so that no run is lost to its output.  None: not asked for."""
    seen: dict[Path, str] = {}
    for option, path in [*files.items(), *(folders or {}).items()]:
        if path is None:
            continue
        (check_output_file if option in files else check_output_dir)(option, path)
        key = Path(path).resolve()
        if key in seen:
            fail(f"{option}: {path!r} is also the {seen[key]} output")
        seen[key] = option


def _write(option: str, path: str, write: Callable[[], object]) -> None:
    """Write an output; a failure that the checks could not foresee (disk full) is one line too."""
    try:
        write()
    except OSError as exc:
        fail(f"{option}: cannot write {path!r}: {exc.strerror or exc}")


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


class _Progress(TerminalBar):
    """Generations done, with the best fitness and deviation so far."""

    def __init__(self, total: int, label: str):
        from rich.progress import TextColumn
        super().__init__(label, total, TextColumn("gen {task.completed}/{task.total}"), console=err)

    def __call__(self, gen: int, best: dict) -> None:
        self.update(completed=gen,
                    status=f"F {best['fitness']:.4f}  max dev {best['max_deviation'] * 1e3:.3f} mm")


def _print_closed_ok(show) -> None:
    """Print a summary; a reader that stopped reading (``| head``) does not change the outcome."""
    try:
        show()
        sys.stdout.flush()
    except BrokenPipeError:
        _Console.on_broken_pipe(None)


def _summary(result, console: Console) -> None:
    j = result.selected.criteria
    verdict = "success" if result.success else "FAILED: no solution within tolerance, collision-free and within limits"
    console.print(f"[bold]{result.scenario}[/bold] seed {result.seed} preset {result.preset}: {verdict}")
    console.print(f"  termination {result.run.termination} after {result.run.generations} generations, "
                  f"{result.run.wall_time_s:.2f} s")
    console.print(f"  fitness {j.fitness:.6f}  max deviation {j.max_deviation_m * 1e3:.6f} mm  "
                  f"D_minAll {j.dmin_all_m:.4f} m at point {j.dmin_all_knot + 1} "
                  f"(to centres {j.dmin_all_center_m:.4f} m)  collisions {j.collisions}")
    if result.selected.polish:
        p = result.selected.polish
        state = "accepted" if p.accepted else f"rejected ({p.reason})"
        console.print(f"  polish {state}: max deviation {p.max_deviation_before_m * 1e3:.6f} -> "
                      f"{p.max_deviation_after_m * 1e3:.6f} mm")
    t = Table("", "fitness", "max dev mm", "D_minAll m", "point", "centre m", "collisions",
              "in limits", "no jump", "valid", title="distinct solutions")
    for k, s in enumerate(result.solutions, start=1):
        c = s.criteria
        t.add_row(("* " if s.selected else "  ") + str(k), f"{c.fitness:.5f}",
                  f"{c.max_deviation_m * 1e3:.4f}", f"{c.dmin_all_m:.4f}", str(c.dmin_all_knot + 1),
                  f"{c.dmin_all_center_m:.4f}", str(c.collisions), "yes" if c.within_limits else "no",
                  "yes" if c.continuous else "no", "yes" if c.valid else "no")
    console.print(t)


@app.command()
def solve(
    scenario: str = typer.Argument(..., help="scenario file (.yaml/.yml/.json/.toml) or built-in name"),
    seed: int = typer.Option(0, help="random seed: the same seed gives the same result"),
    json_out: Optional[str] = typer.Option(None, "--json", help="write the result as JSON to FILE, or - for stdout"),
    preset: str = typer.Option("default", help="paper | default"),
    max_generations: Optional[int] = typer.Option(None, help="override the preset's generation limit"),
    no_early_stop: bool = typer.Option(False, "--no-early-stop", help="run exactly max-generations"),
    polish: Optional[bool] = typer.Option(None, "--polish/--no-polish", help="DLS refinement after the CGA (default: on, off for paper)"),
    threads: Optional[int] = typer.Option(None, help="kernel threads (default: NUMBA_NUM_THREADS or all cores)"),
    csv_out: Optional[str] = typer.Option(None, "--csv", help="write the joint trajectory (time stamp per knot) to FILE"),
    report: Optional[str] = typer.Option(None, help="write a self-contained HTML report to FILE"),
    plots: Optional[str] = typer.Option(None, help="write the figures as PNG into DIR"),
) -> None:
    """Plan a collision-free path for SCENARIO and pick the safest distinct solution."""
    from cgaplan.model.reach import unreachable_points
    from cgaplan.objective.kernel import set_threads
    from cgaplan.planner.plan import solve as plan

    if seed < 0:
        fail("--seed: must be >= 0")
    if max_generations is not None and max_generations < 1:
        fail("--max-generations: must be >= 1")
    if threads is not None and threads < 1:
        fail("--threads: must be >= 1")
    if preset not in ("paper", "default"):
        fail(f"--preset: unknown preset {preset!r} (choose from paper, default)")
    check_outputs({"--json": None if json_out == "-" else json_out, "--csv": csv_out, "--report": report},
                  {"--plots": plots})
    sc, problem = _load(scenario)
    overrides = {}
    if max_generations is not None:
        overrides["max_generations"] = max_generations
    if no_early_stop:
        overrides["early_stop"] = False
    if polish is not None:
        overrides["polish"] = {"enabled": polish}
    config = sc.config(preset, **overrides)
    check_run_size(problem, config)
    far = unreachable_points(problem)
    if far:
        _error_line(reach_message(problem, far))
        raise typer.Exit(1)
    set_threads(threads)
    with _Progress(config.termination.max_generations, problem.name) as progress:
        result = plan(problem, config, seed=seed, progress=progress)
    data = result.to_json()
    if json_out is not None:
        _write("--json", json_out, lambda: write_json(json_out, data))
    if csv_out is not None:
        names = [f"joint{h + 1}" for h in range(problem.n_joints)]
        text = trajectory_csv(result.selected.joint_path_rad, problem.times(), names)
        _write("--csv", csv_out, lambda: atomic_write_text(csv_out, text))
    if plots is not None:
        from cgaplan.outputs.figures import write_run_figures
        _write("--plots", plots, lambda: write_run_figures(problem, result, Path(plots)))
    if report is not None:
        from cgaplan.outputs.report import write_run_report
        _write("--report", report, lambda: write_run_report(problem, result, Path(report)))
    _print_closed_ok(lambda: _summary(result, err if json_out == "-" else out_console()))
    raise typer.Exit(0 if result.success else 1)


@app.command()
def branches(
    scenario: str = typer.Argument(..., help="a scenario whose robot is a built-in (planar-2r, puma560)"),
    json_out: Optional[str] = typer.Option(None, "--json", help="write the table as JSON to FILE, or - for stdout"),
) -> None:
    """The closed-form table of every IK branch along the path (analysis only, as Tables 1–5)."""
    from cgaplan.analysis.branches import branch_table

    check_outputs({"--json": None if json_out == "-" else json_out})
    _, problem = _load(scenario)
    if problem.robot.name not in ("planar-2r", "puma560"):
        fail(f"robot: closed-form branches are built in only for planar-2r and puma560, not {problem.robot.name!r}")
    rows = [r.to_json() for r in branch_table(problem)]
    if json_out is not None:
        table = {"scenario": problem.name, "robot": problem.robot.name, "solutions": rows}
        _write("--json", json_out, lambda: write_json(json_out, table))
    console = err if json_out == "-" else out_console()
    t = Table("branch", "reachable", "limits", "collision-free", "D_minAll m", "point", "centre m",
              "centre point", "safest", title=f"{problem.name}: closed-form branches")
    fmt = lambda v, f="{:.4f}": "-" if v is None else f.format(v)  # noqa: E731
    for r in rows:
        t.add_row(r["label"], "yes" if r["reachable"] else "no",
                  "feasible" if r["joint_limit_feasible"] else "not feasible",
                  "-" if r["collision_free"] is None else ("yes" if r["collision_free"] else "no"),
                  fmt(r["dmin_all_m"]), fmt(r["dmin_all_point"], "{}"), fmt(r["dmin_all_center_m"]),
                  fmt(r["dmin_all_center_point"], "{}"), "*" if r["safest"] else "")
    console.print(t)


@app.command()
def scenarios() -> None:
    """List the built-in scenarios (the paper's four cases)."""
    for name in BUILTIN_SCENARIOS:
        print(f"{name:12s} {BUILTIN_DESCRIPTIONS[name]}")


@app.command()
def export(
    name: str = typer.Argument(..., help="built-in scenario name"),
    file: str = typer.Argument(..., help="output .yaml/.yml/.json/.toml file"),
) -> None:
    """Write a built-in scenario as a file you can edit."""
    if name not in BUILTIN_SCENARIOS:
        fail(f"NAME: no built-in scenario {name!r} (built-ins: {', '.join(BUILTIN_SCENARIOS)})")
    text = dump_scenario(export_data(name), Path(file))
    check_outputs({"FILE": file})
    _write("FILE", file, lambda: atomic_write_text(file, text))
    print(f"wrote {file}")


def _register_optional() -> None:
    """Commands that live in their own modules (benchmarks, reproduction, batches)."""
    from cgaplan.cli import commands
    commands.register(app)


_register_optional()


def main(argv: list[str] | None = None) -> int:
    try:
        rc = app(args=argv, standalone_mode=False)
        if rc == 130:  # typer's answer to a KeyboardInterrupt inside a command (none exits 130 itself)
            _error_line("interrupted")
        return rc if isinstance(rc, int) else 0
    except typer.Exit as exc:
        return exc.exit_code
    except (UsageError, ScenarioError, OutputPathError) as exc:
        _error_line(str(exc))
        return 2
    except MemoryError:
        # the size checks of the scenario are estimates: a machine may still have less
        _error_line("memory: out of memory (a smaller cga.population or path.samples needs less)")
        return 2
    except KeyboardInterrupt:
        _error_line("interrupted")
        return 130
    except Exception as exc:
        # click's usage errors (typer vendors click, so match by shape, not class)
        if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):
            _error_line(exc.format_message())
            return 2
        if type(exc).__name__ == "Abort":
            return 130
        raise


def _error_line(message: str) -> None:
    # one line, and no control characters from a file name or key reach the terminal
    text = "".join(c if c.isprintable() else "?" for c in " ".join(str(message).split()))
    if not text:  # e.g. no command given: click has already printed the usage
        return
    sys.stderr.write("error: " + text + "\n")
    sys.stderr.flush()
