"""``cgaplan reproduce``: the paper's four cases, Tables 1, 2, 4, 5 beside ours, Figures 8–41, a report."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Annotated

import typer

from cgaplan.cli.options import require_extra, MaxGenerations, Population, Preset, Scheduler, Seeds, config_overrides, fail


def reproduce(
    seeds: Seeds = 12,
    out: Annotated[Path, typer.Option(help="folder for tables.md, results.json, report.html, figures/")] = Path(
        "reproduce-out"),
    scheduler: Scheduler = None,
    preset: Preset = "default",
    max_generations: MaxGenerations = None,
    population: Population = None,
) -> None:
    """Run the paper's four cases and write its Tables 1, 2, 4, 5 beside ours, Figures 8–41 and a report.

    Prints the tables (Markdown) on standard output.  Exit status 0 if every run
    found a valid solution, 1 otherwise (the files are written either way).
    """
    require_extra("reproduce", "dask,figures", "dask", "distributed", "matplotlib")
    from cgaplan.apps.batch import SchedulerError
    from cgaplan.apps.reproduce import reproduce as run_reproduce
    from cgaplan.outputs.io import check_output_dir

    overrides = config_overrides(max_generations, population)
    check_output_dir("--out", out)
    args = ["cgaplan", "reproduce", "--seeds", str(seeds), "--out", str(out)]
    if preset != "default":
        args += ["--preset", preset]
    for k, v in overrides.items():
        args += [f"--{k.replace('_', '-')}", str(v)]
    try:
        cases = run_reproduce(out, seeds=seeds, preset=preset, scheduler=scheduler, overrides=overrides,
                              command=shlex.join(args))
    except SchedulerError as exc:
        fail(str(exc))
    sys.stdout.write((out / "tables.md").read_text(encoding="utf-8"))
    sys.stdout.flush()
    n_fig = sum(len(c.figures) for c in cases)
    sys.stderr.write(f"reproduce: wrote {out / 'tables.md'}, {out / 'results.json'}, {out / 'report.html'} "
                     f"and {n_fig} figures under {out / 'figures'}\n")
    raise typer.Exit(0 if all(c.all_succeeded for c in cases) else 1)
