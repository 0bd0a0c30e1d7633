"""The command line: ``cgaplan solve | branches | scenarios | export | bench | reproduce | batch``.

This module makes the Typer app, registers each command from its own module
(the command modules never import this one) and maps errors to exit statuses:
0 success; 1 the run ended without a solution within tolerance, collision-free
and within limits, or a path point is certainly out of reach (said before any
generation); 2 invalid input or usage (one line on stderr naming the field or
option, no traceback); 130 interrupted before a run was under way.

A command's module is imported when that command runs (or when a help text lists
it), not before: ``cgaplan solve`` never imports the modules of ``batch``,
``bench`` or ``reproduce``, nor Typer the signatures of their options.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from typing import Annotated, Any, Optional

import typer
import typer.core
import typer.main

from cgaplan import __version__


def _as_flag(option: Any) -> Any:
    """``--help`` shown as the flag it is: this typer prints ``<bool>`` beside a flag whose
    metavar is not empty, as if it took a value."""
    if option is not None:
        option.metavar = ""
    return option


class _Command(typer.core.TyperCommand):
    def get_help_option(self, ctx: Any) -> Any:
        return _as_flag(super().get_help_option(ctx))


def _solve() -> Callable[..., Any]:
    from cgaplan.cli.solve import solve
    return solve


def _branches() -> Callable[..., Any]:
    from cgaplan.cli.branches import branches
    return branches


def _scenarios() -> Callable[..., Any]:
    from cgaplan.cli.scenarios import scenarios
    return scenarios


def _export() -> Callable[..., Any]:
    from cgaplan.cli.scenarios import export
    return export


def _batch() -> Callable[..., Any]:
    from cgaplan.cli.batch import batch
    return batch


def _reproduce() -> Callable[..., Any]:
    from cgaplan.cli.reproduce import reproduce
    return reproduce


def _bench() -> Callable[..., Any]:
    from cgaplan.cli.bench import bench
    return bench


# each command's function, from its own module, in the order --help lists them
COMMANDS: dict[str, Callable[[], Callable[..., Any]]] = {
    "solve": _solve, "branches": _branches, "scenarios": _scenarios, "export": _export,
    "batch": _batch, "reproduce": _reproduce, "bench": _bench,
}


def _click_command(name: str) -> Any:
    """The click command of ``COMMANDS[name]``, made as Typer makes a registered one."""
    one = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
    one.command(name, cls=_Command)(COMMANDS[name]())
    return typer.main.get_command(one)


class _Commands(Mapping[str, Any]):
    """The app's commands by name: every name known at once (usage errors suggest from them),
    each command made on first use."""

    def __init__(self) -> None:
        self._made: dict[str, Any] = {}

    def __getitem__(self, name: str) -> Any:
        if name not in self._made:
            if name not in COMMANDS:
                raise KeyError(name)
            self._made[name] = _click_command(name)
        return self._made[name]

    def __iter__(self) -> Iterator[str]:
        return iter(COMMANDS)

    def __len__(self) -> int:
        return len(COMMANDS)


_commands = _Commands()


def load_command(name: str) -> None:
    """Import command ``name``'s module and make its click command now (as running it would);
    nothing for a name that is not a command."""
    _commands.get(name)


class _Group(typer.core.TyperGroup):
    def __init__(self, **attrs: Any) -> None:
        super().__init__(**attrs)
        self.commands = _commands  # type: ignore[assignment]  # read only: no command is added later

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


def _input_errors() -> tuple[type[Exception], ...]:
    """The exceptions that mean bad input or usage (one line, exit status 2).  Imported from the
    modules that raise them only once an exception is being handled, so that a command that needs
    none of those modules (``--version``) does not wait for them."""
    from cgaplan.cli.options import UsageError
    from cgaplan.outputs.io import OutputPathError
    from cgaplan.scenario import ScenarioError

    return UsageError, ScenarioError, OutputPathError


def error_line(message: str) -> None:
    """:func:`cgaplan.cli.options.error_line`, its module imported only when there is a line to write."""
    from cgaplan.cli.options import error_line as write

    write(message)


def main(argv: list[str] | None = None) -> int:
    """Run the command line on ``argv`` (default: this process's) and return the exit status."""
    try:
        rc = app(args=argv, standalone_mode=False)
        if rc == 130:  # typer's answer to a KeyboardInterrupt inside a command (none exits 130 itself)
            error_line("interrupted")
        return rc if isinstance(rc, int) else 0
    except typer.Exit as exc:
        return exc.exit_code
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
        if isinstance(exc, _input_errors()):
            error_line(str(exc))
            return 2
        raise
