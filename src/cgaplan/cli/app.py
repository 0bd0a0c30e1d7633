"""The command line: ``cgaplan solve | branches | scenarios | export | bench | reproduce | batch``.

This module makes the Typer app, registers each command from its own module
(the command modules never import this one) and maps errors to exit statuses:
0 success; 1 the run ended without a solution within tolerance, collision-free
and within limits, or a path point is certainly out of reach (said before any
generation); 2 invalid input or usage (one line on stderr naming the field or
option, no traceback); 130 interrupted before a run was under way.
"""

from __future__ import annotations

from typing import Annotated, Any, Optional

import typer
import typer.core

from cgaplan import __version__
from cgaplan.cli import batch, bench, branches, reproduce, scenarios, solve
from cgaplan.cli.options import UsageError, error_line
from cgaplan.outputs.io import OutputPathError
from cgaplan.scenario import ScenarioError

def _as_flag(option: Any) -> Any:
    """``--help`` shown as the flag it is: this typer prints ``<bool>`` beside a flag whose
    metavar is not empty, as if it took a value."""
    if option is not None:
        option.metavar = ""
    return option


class _Command(typer.core.TyperCommand):
    def get_help_option(self, ctx: Any) -> Any:
        return _as_flag(super().get_help_option(ctx))


class _Group(typer.core.TyperGroup):
    def get_help_option(self, ctx: Any) -> Any:
        return _as_flag(super().get_help_option(ctx))


app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False, cls=_Group,
                  help="Collision-free Cartesian path planning with a continuous genetic algorithm.")


def _show_version(value: bool) -> None:
    if value:
        print(f"cgaplan {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(version: Annotated[Optional[bool], typer.Option(
        "--version", callback=_show_version, is_eager=True, metavar="", help="print the version and exit")] = None) -> None:
    """Collision-free Cartesian path planning with a continuous genetic algorithm."""


app.command("solve", cls=_Command)(solve.solve)
app.command("branches", cls=_Command)(branches.branches)
app.command("scenarios", cls=_Command)(scenarios.scenarios)
app.command("export", cls=_Command)(scenarios.export)
app.command("batch", cls=_Command)(batch.batch)
app.command("reproduce", cls=_Command)(reproduce.reproduce)
app.command("bench", cls=_Command)(bench.bench)


def main(argv: list[str] | None = None) -> int:
    """Run the command line on ``argv`` (default: this process's) and return the exit status."""
    try:
        rc = app(args=argv, standalone_mode=False)
        if rc == 130:  # typer's answer to a KeyboardInterrupt inside a command (none exits 130 itself)
            error_line("interrupted")
        return rc if isinstance(rc, int) else 0
    except typer.Exit as exc:
        return exc.exit_code
    except (UsageError, ScenarioError, OutputPathError) as exc:
        error_line(str(exc))
        return 2
    except MemoryError:
        # the size checks of the scenario are estimates: a machine may still have less
        error_line("memory: out of memory (a smaller cga.population or path.samples needs less)")
        return 2
    except KeyboardInterrupt:
        error_line("interrupted")
        return 130
    except Exception as exc:
        # click's usage errors (typer vendors click, so match by shape, not class)
        if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):
            error_line(exc.format_message())
            return 2
        if type(exc).__name__ == "Abort":
            return 130
        raise
