"""What every command shares: the usage error, the option types validated once, and output checks.

A command module builds its signature from these ``Annotated`` types, so that
``--threads 0`` is refused with the same one line by ``solve``, ``bench`` and
any later command, before any work.  The app (:mod:`cgaplan.cli.app`) maps
:class:`UsageError` to one line on stderr and exit status 2.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Annotated, Any, Callable, NoReturn, Optional

import typer
from rich.console import Console

from cgaplan.cga.config import PRESETS
from cgaplan.outputs.io import check_output_dir, check_output_file


class UsageError(Exception):
    """Bad input: reported as one line, exit status 2."""


def fail(message: str) -> NoReturn:
    raise UsageError(message)


def at_least(option: str, least: int) -> Callable[[Optional[int]], Optional[int]]:
    """A typer callback refusing a count below ``least`` with ``<option>: must be >= <least>``.

    >>> at_least("--threads", 1)(3)
    3
    >>> at_least("--threads", 1)(0)
    Traceback (most recent call last):
    ...
    cgaplan.cli.options.UsageError: --threads: must be >= 1
    """
    def check(value: Optional[int]) -> Optional[int]:
        if value is not None and value < least:
            fail(f"{option}: must be >= {least}")
        return value
    return check


def known_preset(value: str) -> str:
    """A typer callback accepting only the names of :data:`cgaplan.cga.config.PRESETS`.

    >>> known_preset("paper")
    'paper'
    """
    if value not in PRESETS:
        fail(f"--preset: unknown preset {value!r} (choose from {', '.join(PRESETS)})")
    return value


def flag(*names: str, help: str) -> Any:
    """A boolean option shown as a flag in ``--help``: this typer prints ``<bool>`` beside a
    flag unless its metavar is empty, as if the flag took a value."""
    return typer.Option(*names, metavar="", help=help)


Threads = Annotated[Optional[int], typer.Option(
    callback=at_least("--threads", 1), help="kernel threads (default: NUMBA_NUM_THREADS or all cores)")]
MaxGenerations = Annotated[Optional[int], typer.Option(
    callback=at_least("--max-generations", 1), help="override the preset's generation limit")]
Seed = Annotated[int, typer.Option(
    callback=at_least("--seed", 0), help="random seed: the same seed gives the same result")]
Seeds = Annotated[int, typer.Option(
    callback=at_least("--seeds", 1), help="runs per scenario, seeds 0..N-1 (the paper averages 12)")]
Population = Annotated[Optional[int], typer.Option(
    callback=at_least("--population", 4), help="override the preset's population size N_p")]
Preset = Annotated[str, typer.Option(callback=known_preset, help=" | ".join(PRESETS))]
Scheduler = Annotated[Optional[str], typer.Option(
    help="address of a running Dask scheduler (default: start a local cluster, one worker per core)")]


def config_overrides(max_generations: int | None, population: int | None = None) -> dict[str, int]:
    """The preset overrides the shared options ask for (none given: none).

    >>> config_overrides(50, None)
    {'max_generations': 50}
    """
    given = {"max_generations": max_generations, "population": population}
    return {k: v for k, v in given.items() if v is not None}


def _silence_stdout() -> None:
    # a reader that went away: later writes go nowhere instead of raising again
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())


class _Console(Console):
    def on_broken_pipe(self) -> None:
        # rich exits with status 1 here; the run's own status (0/1) must stand
        _silence_stdout()


def err_console() -> Console:
    return _Console(stderr=True, soft_wrap=True, width=None if sys.stderr.isatty() else 160)


def out_console() -> Console:
    return _Console(soft_wrap=True, width=None if sys.stdout.isatty() else 160)


def print_closed_ok(show: Callable[[], object]) -> None:
    """Print a summary; a reader that stopped reading (``| head``) does not change the outcome."""
    try:
        show()
        sys.stdout.flush()
    except BrokenPipeError:
        _silence_stdout()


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


def write_output(option: str, path: str, write: Callable[[], object]) -> None:
    """Write an output; a failure that the checks could not foresee (disk full) is one line too."""
    try:
        write()
    except OSError as exc:
        fail(f"{option}: cannot write {path!r}: {exc.strerror or exc}")


def error_line(message: str) -> None:
    """``error: <message>`` on stderr as one line: no control characters from a file name or key
    reach the terminal.  Nothing for an empty message (click has already printed the usage)."""
    text = "".join(c if c.isprintable() else "?" for c in " ".join(str(message).split()))
    if not text:
        return
    sys.stderr.write("error: " + text + "\n")
    sys.stderr.flush()


def require_extra(option: str, extra: str, *modules: str) -> None:
    """Refuse, before any work, an option whose optional packages (the extra ``extra``) are missing."""
    import importlib.util

    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        fail(f"{option}: needs the '{extra}' extra (pip install 'cgaplan[{extra}]'); missing: {', '.join(missing)}")
