"""``cgaplan reproduce``: Tables 1, 2, 4, 5 beside ours, the figures, the report, results.json."""

from __future__ import annotations

import importlib.util
import json
import struct
from pathlib import Path

import numpy as np
import pytest

from cgaplan.analysis.branches import branch_table
from cgaplan.cli.app import main
from cgaplan.outputs.figures import FIGURE_SIZE_PX, joint_path_of
from cgaplan.planner.plan import assess
from cgaplan.apps.reproduce import PAPER, case_table, label_record, match_branch
from cgaplan.scenario import load_scenario


def _browser_checks():
    # the browser helpers live beside this file; load them whatever pytest's import mode
    spec = importlib.util.spec_from_file_location("_report_browser", Path(__file__).with_name("test_report_browser.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def compiled(name):
    sc, base = load_scenario(name)
    return sc.compile(base)


@pytest.fixture(scope="module")
def small_reproduce(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro") / "out"
    rc = main(["reproduce", "--seeds", "1", "--max-generations", "60", "--population", "100", "--out", str(out)])
    return rc, out


def test_reproduce_writes_everything(small_reproduce, capsys):
    rc, out = small_reproduce
    assert rc in (0, 1)  # 1: some run found no valid solution in so small a budget
    md = (out / "tables.md").read_text(encoding="utf-8")
    for n in (1, 2, 4, 5):
        assert f"### Table {n}:" in md
    for paper_value in ("0.9578474", "0.9579605", "0.947", "0.948", "0.3624", "0.4123", "0.2679",
                        "0.3066", "0.2991", "0.4229", "0.4134"):
        assert paper_value in md
    assert "Differences from the paper:" in md and "digest item 3" in md and "digest item 7" in md
    assert "cgaplan reproduce --seeds 1" in md

    results = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert results["seeds"] == 1 and set(results["cases"]) == set(PAPER)
    assert len(results["runs"]) == 4
    for r in results["runs"]:
        assert "history" not in r and r["ok"]
        assert all("branch" in s for s in r["solutions"])

    pngs = sorted((out / "figures").rglob("*.png"))
    # 2 + 2 + 4 + 4 branches, and the six run figures of each case
    assert len(pngs) == 12 + 4 * 6
    for p in pngs:
        assert png_size(p.read_bytes()) == FIGURE_SIZE_PX, p
    assert not [p for p in out.rglob("*") if p.name.startswith(".")]  # no temporary file left


def test_reproduce_report_in_browser(small_reproduce, tmp_path):
    _, out = small_reproduce
    mod = _browser_checks()
    if mod.CHROMIUM is None:
        pytest.skip("no chromium binary (Debian package 'chromium')")
    text = (out / "report.html").read_text(encoding="utf-8")
    mod.self_contained(text)
    res = mod.check_in_browser(out / "report.html", tmp_path / "shot.png", n_views=4)
    assert {v["view"] for v in res["views"]} == set(PAPER)
    assert res["images"] == 12 + 4 * 6


def test_branch_matching_is_wrapped():
    problem = compiled("puma-path2")
    rows = branch_table(problem)
    for r in rows:
        q = joint_path_of(r)
        assert match_branch(q, rows) == (r["label"], 0.0)
        label, d = match_branch(q + 2 * np.pi, rows)  # the same pose
        assert label == r["label"] and d < 1e-9


def _record(problem, rows, selected: str, also: tuple = (), seed: int = 0) -> dict:
    sols = []
    for label in (selected, *also):
        row = next(r for r in rows if r["label"] == label)
        s = assess(problem, joint_path_of(row)).to_json()
        s.update(selected=label == selected, fitness=0.9999999, max_deviation_m=1e-9, within_tolerance=True)
        sols.append(s)
    rec = {"ok": True, "success": True, "seed": seed, "generations": 100, "wall_time_s": 1.0, "solutions": sols}
    return label_record(rec, rows)


def test_table_1_reasons():
    problem = compiled("2r-path1")
    rows = branch_table(problem)
    recs = [_record(problem, rows, "elbow-up", seed=k) for k in range(3)]
    assert all(r["selected_branch"] == "elbow-up" for r in recs)
    t = case_table(PAPER["2r-path1"], problem, rows, recs, "default")
    md = t.markdown()
    assert "| Selected by CGA (seeds) | Selected | Selected (3/3) | Not selected | Not selected (0/3) |" in md
    assert "| D_minAll, eq. 10 (m) | 0.3624 | 0.3124 ± 0.0000 |" in md
    assert not any(d.startswith("Selection") for d in t.differences)
    fmax = [d for d in t.differences if "F_max" in d]
    assert len(fmax) == 1 and "F = 1/(1+E)" in fmax[0] and "0.9578474" in fmax[0]
    dmin = [d for d in t.differences if "D_minAll:" in d]
    assert len(dmin) == 1 and "obstacle centres" in dmin[0] and "0.3624 matches" in dmin[0]


def test_table_4_selection_by_our_geometry():
    problem = compiled("puma-path1")
    rows = branch_table(problem)
    recs = [_record(problem, rows, "left-arm/elbow-down", also=("right-arm/elbow-up",))]
    t = case_table(PAPER["puma-path1"], problem, rows, recs, "default")
    sel = [d for d in t.differences if d.startswith("Selection")]
    assert len(sel) == 1 and "left-arm/elbow-down" in sel[0] and "digest item 6" in sel[0]
    assert any("D_minAll sample point" in d and "digest item 6" in d for d in t.differences)


def test_table_5_tie_and_wrap():
    problem = compiled("puma-path2")
    rows = branch_table(problem)
    recs = [_record(problem, rows, "left-arm/elbow-down", also=("right-arm/elbow-up",), seed=0),
            _record(problem, rows, "right-arm/elbow-up", seed=1)]
    t = case_table(PAPER["puma-path2"], problem, rows, recs, "default")
    sel = [d for d in t.differences if d.startswith("Selection")]
    assert len(sel) == 1 and "tie" in sel[0] and "tracked point itself" in sel[0] and "1/2 seeds" in sel[0]
    wrap = [d for d in t.differences if "feasibility" in d]
    assert len(wrap) == 2 and all("2π-wrap" in d and "all 4 branches" in d for d in wrap)


def test_jumping_solution_is_labelled_by_its_branches():
    problem = compiled("2r-path2")
    rows = branch_table(problem)
    up, down = (joint_path_of(r) for r in rows)
    q = np.concatenate([up[:, :50], down[:, 50:]], axis=1)
    s = assess(problem, q).to_json()
    rec = label_record({"ok": True, "success": False, "solutions": [s]}, rows)
    assert rec["solutions"][0]["branch"] == "elbow-up → elbow-down"


def test_bad_options(capsys, tmp_path):
    assert main(["reproduce", "--seeds", "0", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip() == "error: --seeds: must be >= 1"
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["reproduce", "--out", str(f)]) == 2
    assert "--out" in capsys.readouterr().err
