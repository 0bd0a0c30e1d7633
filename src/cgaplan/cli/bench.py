"""``cgaplan bench``: the benchmark of :mod:`cgaplan.bench` from the command line."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer


def register(app) -> None:
    @app.command()
    def bench(
        json_out: Optional[str] = typer.Option(None, "--json", help="also write the results as JSON to FILE, or - for stdout"),
        quick: bool = typer.Option(False, "--quick", help="fewer repetitions, 3 seeds, shorter sweeps (writes quick.*)"),
        threads: Optional[int] = typer.Option(None, help="kernel threads (default: NUMBA_NUM_THREADS or all cores)"),
        out: Optional[str] = typer.Option(None, help="results folder (default: benchmarks/results of the checkout)"),
    ) -> None:
        """Measure evaluation, generation, time to success, the roboticstoolbox baseline, scaling, memory."""
        import sys

        from cgaplan.apps import bench as b
        from cgaplan.cli.app import UsageError

        if threads is not None and threads < 1:
            raise UsageError("--threads: must be >= 1")
        out_dir = Path(out) if out else b.default_out_dir()
        if out_dir.exists() and not out_dir.is_dir():
            raise UsageError(f"--out: {out} is not a folder")
        res = b.run(quick=quick, threads=threads,
                    log=lambda s: print(s, file=sys.stderr, flush=True))
        paths = b.write_results(res, out_dir, json_out)
        print(b.markdown(res), file=sys.stderr if json_out == "-" else sys.stdout)
        print("wrote " + ", ".join(str(p) for p in paths.values()), file=sys.stderr)
