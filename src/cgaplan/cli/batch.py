"""The commands ``cgaplan batch`` (many runs on Dask, JSON Lines) and ``cgaplan reproduce`` (Tables 1–5)."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import List, Optional

import click
import typer

PRESETS = ("paper", "default")


def _usage(message: str) -> click.UsageError:
    # click's own usage error: cgaplan.cli.app.main reports it as one line, exit 2, and this
    # module need not import the app that registers it (no import cycle)
    return click.UsageError(message)


def _check(seeds: int, preset: str, max_generations: int | None, population: int | None) -> dict:
    if seeds < 1:
        raise _usage("--seeds: must be >= 1")
    if preset not in PRESETS:
        raise _usage(f"--preset: unknown preset {preset!r} (choose from {', '.join(PRESETS)})")
    overrides = {}
    if max_generations is not None:
        if max_generations < 1:
            raise _usage("--max-generations: must be >= 1")
        overrides["max_generations"] = max_generations
    if population is not None:
        if population < 4:
            raise _usage("--population: must be >= 4")
        overrides["population"] = population
    return overrides


def batch(
    scenarios: List[str] = typer.Argument(..., help="scenario files or built-in names"),
    seeds: int = typer.Option(12, help="runs per scenario, seeds 0..N-1 (the paper averages 12)"),
    scheduler: Optional[str] = typer.Option(None, help="address of a running Dask scheduler "
                                            "(default: start a local cluster, one worker per core)"),
    out: Optional[str] = typer.Option(None, help="JSON Lines file (default: standard output); written as "
                                      "FILE.partial, renamed when every run is in"),
    preset: str = typer.Option("default", help="paper | default"),
    max_generations: Optional[int] = typer.Option(None, help="override the preset's generation limit"),
    population: Optional[int] = typer.Option(None, help="override the preset's population size N_p"),
) -> None:
    """Run every SCENARIO with N seeds on Dask; one JSON line per (scenario, seed) as each run finishes.

    Exit status 0 if every run found a valid solution, 1 if any did not or failed.
    """
    from cgaplan.apps.batch import SchedulerError, plan_specs, record_ok, run_batch
    from cgaplan.outputs.io import check_output_file

    overrides = _check(seeds, preset, max_generations, population)
    if out == "-":
        out = None
    if out is not None:
        # before any run: a batch must not fail at its end for want of a writable FILE (the
        # lines go to FILE.partial first)
        check_output_file("--out", out)
        check_output_file("--out", out + ".partial")
    specs = plan_specs(scenarios, range(seeds), preset, overrides)
    try:
        records = run_batch(specs, out, scheduler)
    except SchedulerError as exc:
        raise _usage(str(exc)) from None
    good = sum(record_ok(r) for r in records)
    failed = sum(not r.get("ok") for r in records)
    sys.stderr.write(f"batch: {len(records)} runs, {good} found a valid solution, "
                     f"{len(records) - good - failed} did not, {failed} failed"
                     + (f"; wrote {out}" if out else "") + "\n")
    raise typer.Exit(0 if good == len(records) else 1)


def reproduce(
    seeds: int = typer.Option(12, help="runs per case, seeds 0..N-1 (the paper averages 12)"),
    out: Path = typer.Option(Path("reproduce-out"), help="folder for tables.md, results.json, report.html, figures/"),
    scheduler: Optional[str] = typer.Option(None, help="address of a running Dask scheduler "
                                            "(default: start a local cluster, one worker per core)"),
    preset: str = typer.Option("default", help="paper | default"),
    max_generations: Optional[int] = typer.Option(None, help="override the preset's generation limit"),
    population: Optional[int] = typer.Option(None, help="override the preset's population size N_p"),
) -> None:
    """Run the paper's four cases and write its Tables 1, 2, 4, 5 beside ours, Figures 8–41 and a report.

    Prints the tables (Markdown) on standard output.  Exit status 0 if every run
    found a valid solution, 1 otherwise (the files are written either way).
    """
    from cgaplan.apps.batch import SchedulerError
    from cgaplan.apps.reproduce import reproduce as run_reproduce
    from cgaplan.outputs.io import check_output_dir

    overrides = _check(seeds, preset, max_generations, population)
    check_output_dir("--out", out)
    args = ["cgaplan", "reproduce", "--seeds", str(seeds), "--out", str(out)]
    if preset != "default":
        args += ["--preset", preset]
    for k, v in overrides.items():
        args += [f"--{k.replace('_', '-')}", str(v)]
    command = shlex.join(args)
    try:
        cases = run_reproduce(out, seeds=seeds, preset=preset, scheduler=scheduler, overrides=overrides,
                              command=command)
    except SchedulerError as exc:
        raise _usage(str(exc)) from None
    sys.stdout.write((out / "tables.md").read_text(encoding="utf-8"))
    sys.stdout.flush()
    n_fig = sum(len(c.figures) for c in cases)
    sys.stderr.write(f"reproduce: wrote {out / 'tables.md'}, {out / 'results.json'}, {out / 'report.html'} "
                     f"and {n_fig} figures under {out / 'figures'}\n")
    all_ok = all(c.all_succeeded for c in cases)
    raise typer.Exit(0 if all_ok else 1)


def register(app) -> None:
    app.command("batch")(batch)
    app.command("reproduce")(reproduce)
