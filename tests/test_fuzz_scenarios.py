"""Property: whatever a scenario file holds, ``cgaplan solve`` ends cleanly.

Valid files (the built-ins as exported, and examples/*.yaml) are mutated — keys
dropped or added, values replaced by other types, huge, negative, NaN, inf,
nested junk or text, keys repeated in the text — and written as YAML, JSON or
TOML.  The run must exit 0, 1 or 2, with no exception escaping and no traceback,
and an exit 2 with exactly one ``error:`` line.
"""

from __future__ import annotations

import contextlib
import io
import json
import tempfile
from pathlib import Path

import tomli_w
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from cgaplan.cga.config import HOME
from cgaplan.cli.app import main
from cgaplan.scenario import BUILTIN_SCENARIOS, export_data

EXAMPLES = Path(__file__).parent.parent / "examples"


def _valid_bases() -> list[dict]:
    bases = [export_data(name) for name in BUILTIN_SCENARIOS]
    for f in sorted(EXAMPLES.glob("*.yaml")):
        data = yaml.safe_load(f.read_text(encoding="utf-8"))
        if "csv" in data["path"]:  # the file is written elsewhere: point at the example's CSV
            data["path"]["csv"] = str(EXAMPLES / data["path"]["csv"])
        bases.append(data)
    for data in bases:
        data["cga"] = {"population": 8}  # quick runs: a valid population for both presets' niches
    return bases


BASES = _valid_bases()

NUMBERS = st.one_of(
    st.integers(-10, 1000), st.sampled_from([-1, 0, 1, 2, 10**9, 10**20, 10**400, -(10**30)]),
    st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e3, 1e3),
    st.sampled_from([1e300, -1e300, 1e-320, float("nan"), float("inf"), -float("inf"), 0.5, -0.5]),
)
SCALARS = st.one_of(
    st.none(), st.booleans(), NUMBERS, st.text(max_size=12),
    st.sampled_from(["", "planar-2r", "puma560", "seed-path-1", "x", "deg", "modified", "../../etc/passwd"]),
)
JUNK = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=4)
                    | st.dictionaries(st.text(max_size=6), inner, max_size=3), max_leaves=10)


FACTORS = st.sampled_from([-1, 0, 0.5, 2, 10, 1e3, 1e6, 1e12, 1e300])


def _children(node) -> list:
    if isinstance(node, dict):
        return list(node)
    if isinstance(node, list):
        return list(range(len(node)))
    return []


@st.composite
def mutated(draw) -> tuple[dict, list[str]]:
    """A valid base with one to three mutations at random places; returns it and what was done.

    Besides junk, numbers are scaled (int stays int) and CGA parameters are set, so that
    many files stay valid and reach the engine with odd but accepted values.
    """
    doc = json.loads(json.dumps(draw(st.sampled_from(BASES))))
    done = []
    for _ in range(draw(st.integers(1, 3))):
        if isinstance(doc.get("cga"), dict) and draw(st.integers(0, 4)) == 0:
            name = draw(st.sampled_from(sorted(HOME)))
            doc["cga"][name] = draw(st.one_of(NUMBERS, JUNK))
            done.append(f"cga.{name} = {doc['cga'][name]!r}")
            continue
        parent, key = None, None
        node = doc
        # walk down a random path; stop at any level
        while _children(node) and (parent is None or draw(st.booleans())):
            parent, key = node, draw(st.sampled_from(_children(node)))
            node = parent[key]
        op = draw(st.sampled_from(["drop", "add", "replace", "scale", "scale"]))
        if op == "scale" and isinstance(node, (int, float)) and not isinstance(node, bool) and parent is not None:
            factor = draw(FACTORS)
            parent[key] = type(node)(node * factor) if isinstance(node, float) or abs(factor) < 1e20 else node
            done.append(f"scale {key!r} by {factor}")
        elif op == "add" and isinstance(node, dict):
            new_key = draw(st.text(min_size=1, max_size=8))
            node[new_key] = draw(JUNK)
            done.append(f"add {new_key!r}")
        elif op == "drop" and parent is not None:
            del parent[key]
            done.append(f"drop {key!r}")
        elif parent is not None:
            parent[key] = draw(JUNK)
            done.append(f"replace {key!r} with {parent[key]!r}")
    return doc, done


def _text(doc: dict, fmt: str, repeat: str | None) -> str:
    """``doc`` in format ``fmt``; with ``repeat``, that top-level key is given twice in the text."""
    if fmt == "toml":
        text = tomli_w.dumps(doc)
        return f"{repeat} = 1\n{text}" if repeat else text
    if fmt == "json":
        text = json.dumps(doc)
        return text.replace("{", "{" + json.dumps(repeat) + ": 1, ", 1) if repeat and text.startswith("{") else text
    text = yaml.safe_dump(doc)
    return text + f"{json.dumps(repeat)}: 1\n" if repeat else text


@settings(max_examples=300, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(case=mutated(), fmt=st.sampled_from(["yaml", "json", "toml"]), repeat_key=st.booleans())
def test_any_scenario_file_ends_cleanly(case, fmt, repeat_key):
    doc, _ = case
    repeat = next(iter(doc), None) if repeat_key and isinstance(doc, dict) else None
    try:
        text = _text(doc, fmt, repeat)
    except (TypeError, ValueError):  # what TOML cannot hold (null, non-string keys)
        fmt, text = "yaml", _text(doc, "yaml", repeat)
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / f"s.{fmt}"
        f.write_text(text, encoding="utf-8")
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main(["solve", str(f), "--max-generations", "1", "--no-polish", "--json", str(Path(tmp) / "r.json")])
    stderr = err.getvalue()
    event(f"exit {rc}")  # the spread of outcomes: pytest --hypothesis-show-statistics
    assert rc in (0, 1, 2), (rc, stderr)
    assert "Traceback" not in stderr
    if rc == 2:
        lines = stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), stderr


def test_the_bases_are_valid_and_quick():
    """The property starts from files that solve: an exit 2 there would be the base's fault."""
    for doc in BASES:
        with tempfile.TemporaryDirectory() as tmp:
            f = Path(tmp) / "s.yaml"
            f.write_text(yaml.safe_dump(doc), encoding="utf-8")
            with contextlib.redirect_stdout(io.StringIO()):
                assert main(["solve", str(f), "--max-generations", "1", "--no-polish"]) in (0, 1)
