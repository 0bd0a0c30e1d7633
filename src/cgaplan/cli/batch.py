"""``cgaplan batch``: many runs on Dask, one JSON line per (scenario, seed) as each run finishes."""

from __future__ import annotations

import sys
from typing import Annotated, List, Optional

import typer

from cgaplan.cli.options import require_extra, MaxGenerations, Population, Preset, Scheduler, Seeds, config_overrides, fail


def batch(
    scenarios: List[str] = typer.Argument(..., help="scenario files or built-in names"),
    seeds: Seeds = 12,
    scheduler: Scheduler = None,
    out: Annotated[Optional[str], typer.Option(help=(
        "JSON Lines file (default: standard output); written as FILE.partial, renamed when every run is in"))] = None,
    preset: Preset = "default",
    max_generations: MaxGenerations = None,
    population: Population = None,
) -> None:
    """Run every SCENARIO with N seeds on Dask; one JSON line per (scenario, seed) as each run finishes.

    Exit status 0 if every run found a valid solution, 1 if any did not or failed.
    """
    require_extra("batch", "dask", "dask", "distributed")
    from cgaplan.apps.batch import SchedulerError, plan_specs, record_ok, run_batch
    from cgaplan.outputs.io import check_output_file

    if out == "-":
        out = None
    if out is not None:
        # before any run: a batch must not fail at its end for want of a writable FILE (the
        # lines go to FILE.partial first)
        check_output_file("--out", out)
        check_output_file("--out", out + ".partial")
    specs = plan_specs(scenarios, range(seeds), preset, config_overrides(max_generations, population))
    try:
        records = run_batch(specs, out, scheduler)
    except SchedulerError as exc:
        fail(str(exc))
    good = sum(record_ok(r) for r in records)
    failed = sum(not r.get("ok") for r in records)
    sys.stderr.write(f"batch: {len(records)} runs, {good} found a valid solution, "
                     f"{len(records) - good - failed} did not, {failed} failed"
                     + (f"; wrote {out}" if out else "") + "\n")
    raise typer.Exit(0 if good == len(records) else 1)
