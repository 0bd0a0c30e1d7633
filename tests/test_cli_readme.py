"""The README's "Command line" section lists every option of every command of the Typer app."""

from __future__ import annotations

import re
from pathlib import Path

import typer.main

from cgaplan.cli.app import app

README = Path(__file__).resolve().parents[1] / "README.md"


def command_line_section() -> str:
    text = README.read_text(encoding="utf-8")
    start = text.index("## Command line")
    return text[start:text.index("\n## ", start + 1)]


def command_sections(section: str) -> dict[str, str]:
    """Each ``### `cgaplan a ...`, `cgaplan b ...``` subsection, under every command it names."""
    out: dict[str, str] = {}
    for part in section.split("\n### ")[1:]:
        heading = part.splitlines()[0]
        for name in re.findall(r"`cgaplan ([a-z]+)", heading):
            out[name] = part
    return out


def app_options() -> dict[str, list[str]]:
    """Every command's option spellings (``--polish/--no-polish`` as one), from the app itself."""
    group = typer.main.get_command(app)
    out = {}
    for name, cmd in group.commands.items():  # type: ignore[attr-defined]
        opts = []
        for p in cmd.params:
            if p.param_type_name != "option" or p.name == "help":
                continue
            long = [o for o in p.opts if o.startswith("--")]
            opts.append("/".join(long + [o for o in p.secondary_opts if o.startswith("--")]))
        out[name] = opts
    return out


def test_every_command_has_a_section_listing_its_options():
    sections = command_sections(command_line_section())
    options = app_options()
    assert set(options) <= set(sections), sorted(set(options) - set(sections))
    missing = [f"{name} {opt}" for name, opts in options.items() for opt in opts
               if f"`{opt}" not in sections[name]]
    assert not missing, missing


def test_the_check_sees_a_missing_option():
    sections = command_sections("## Command line\n\n### `cgaplan solve SCENARIO`\n\n| `--seed N` | x |\n")
    assert set(sections) == {"solve"} and "`--json" not in sections["solve"]
    assert "--polish/--no-polish" in app_options()["solve"] and "--version" not in app_options()["solve"]


def test_the_section_names_the_base_the_default_limits_and_the_examples():
    section = command_line_section()
    assert "`robot.base`" in section and "±180°" in section and "(examples/)" in section
