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
