"""``cgaplan scenarios`` (list the built-ins) and ``cgaplan export`` (write one as an editable file)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from cgaplan.cli.options import fail, flag, write_output
from cgaplan.outputs.io import atomic_write_text, check_output_file
from cgaplan.scenario import BUILTIN_DESCRIPTIONS, BUILTIN_SCENARIOS, dump_scenario, export_data


def scenarios() -> None:
    """List the built-in scenarios (the paper's four cases)."""
    for name in BUILTIN_SCENARIOS:
        print(f"{name:12s} {BUILTIN_DESCRIPTIONS[name]}")


def export(
    name: str = typer.Argument(..., help="built-in scenario name"),
    file: str = typer.Argument(..., help="output .yaml/.yml/.json/.toml file, in a folder that exists"),
    force: Annotated[bool, flag("--force", help="overwrite FILE if it exists")] = False,
) -> None:
    """Write a built-in scenario as a file you can edit."""
    if name not in BUILTIN_SCENARIOS:
        fail(f"NAME: no built-in scenario {name!r} (built-ins: {', '.join(BUILTIN_SCENARIOS)})")
    text = dump_scenario(export_data(name), Path(file))
    target = Path(file)
    check_output_file("FILE", file)
    # an exported file is meant to be edited: never replace one without being asked, and a
    # mistyped folder is a mistake to report, not to create
    if not target.parent.is_dir():
        fail(f"FILE: the folder {str(target.parent)!r} does not exist")
    if target.exists() and not force:
        fail(f"FILE: {file!r} exists (--force overwrites it)")
    write_output("FILE", file, lambda: atomic_write_text(file, text))
    print(f"wrote {file}")
