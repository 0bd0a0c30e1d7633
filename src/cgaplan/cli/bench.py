"""``cgaplan bench``: the benchmark of :mod:`cgaplan.apps.bench` from the command line."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from cgaplan.cli.options import require_extra, Threads, check_outputs, fail, flag


def bench(
    json_out: Annotated[Optional[str], typer.Option(
        "--json", help="also write the results as JSON to FILE, or - for stdout")] = None,
    quick: Annotated[bool, flag(
        "--quick", help="fewer repetitions, 3 seeds, shorter sweeps (writes quick.*)")] = False,
    threads: Threads = None,
    out: Annotated[Optional[str], typer.Option(
        help="results folder (default: cgaplan-bench/ under the current folder)")] = None,
) -> None:
    """Measure evaluation, generation, time to success, the roboticstoolbox baseline, scaling, memory.

    Progress goes to stderr, section by section and run by run; the table to stdout.
    """
    require_extra("bench", "figures", "matplotlib")
    from cgaplan.apps import bench as b

    out_dir = Path(out) if out else b.default_out_dir()
    why = b.out_dir_problem(out_dir)
    if why:
        fail(f"--out: {why}")
    check_outputs({"--json": None if json_out == "-" else json_out}, {"--out": str(out_dir)})
    res = b.run(quick=quick, threads=threads, log=lambda s: print(s, file=sys.stderr, flush=True))
    paths = b.write_results(res, out_dir, json_out)
    print(b.markdown(res), file=sys.stderr if json_out == "-" else sys.stdout)
    print("wrote " + ", ".join(str(p) for p in paths.values()), file=sys.stderr)
