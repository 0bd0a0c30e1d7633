"""A rich progress bar on stderr, shown only when stderr is a terminal."""

from __future__ import annotations

import sys


class TerminalBar:
    """Context manager around one rich progress task; does nothing off a terminal."""

    def __init__(self, label: str, total: int, *count_columns, console=None, **progress_args):
        self.bar = None
        if sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
            self.bar = Progress(TextColumn("{task.description}"), BarColumn(), *count_columns,
                                TextColumn("{task.fields[status]}"), TimeElapsedColumn(),
                                console=console or Console(stderr=True), transient=True,
                                **progress_args)
            self.task = self.bar.add_task(label, total=total, status="")

    def __enter__(self):
        if self.bar:
            self.bar.start()
        return self

    def __exit__(self, *exc):
        if self.bar:
            self.bar.stop()

    def update(self, **fields) -> None:
        if self.bar:
            self.bar.update(self.task, **fields)


class BestSoFar:
    """The best values a run has reached up to now, from the live population's best of each generation.

    The engine reports the best of the population alive at that generation
    (:class:`cgaplan.cga.recorder.Recorder`); islands retire, so that best can
    fall.  A progress bar labelled "best" must not go backwards: this keeps the
    values of the fittest individual seen.

    >>> b = BestSoFar()
    >>> b.update({"fitness": 0.5, "max_deviation": 0.02})["fitness"]
    0.5
    >>> b.update({"fitness": 0.4, "max_deviation": 0.01})  # worse: the earlier best stands
    {'fitness': 0.5, 'max_deviation': 0.02}
    """

    def __init__(self) -> None:
        self.best: dict | None = None

    def update(self, values: dict) -> dict:
        if self.best is None or values["fitness"] > self.best["fitness"]:
            self.best = dict(values)
        return self.best
