"""``cgaplan reproduce``: Tables 1, 2, 4, 5 beside ours, the figures, the report, results.json."""

from __future__ import annotations

import importlib.util
import json
import struct
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cgaplan.analysis.branches import branch_table
from cgaplan.analysis.labels import label_plan, label_solution, match_branch
from cgaplan.apps.reproduce import PAPER, case_table, run_from_json, run_json
from cgaplan.cga import make_config
from cgaplan.cli.app import main
from cgaplan.outputs.figures import FIGURE_SIZE_PX
from cgaplan.planner.plan import assess
from cgaplan.records import BranchMatch, FailedRun, PlanResult, RunSummary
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
        assert "history" not in r and r["ok"] and r["schema_version"] == 1
        assert all(s["branch"] for s in r["solutions"])  # every solution matched to a branch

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
        q = r.joint_path_rad
        assert match_branch(q, rows) == BranchMatch(r.label, 0.0)
        m = match_branch(q + 2 * np.pi, rows)  # the same pose
        assert m.label == r.label and m.distance_rad < 1e-9
        m = match_branch(q + np.array([0.0, 0.0, 0.3]), rows)  # joint 3 off by 0.3 rad: a third of it on average
        assert m.label == r.label and m.distance_rad == pytest.approx(0.1)
    with pytest.raises(ValueError, match="shape"):
        match_branch(rows[0].joint_path_rad.T, rows)


def _plan(problem, rows, selected: str, also: tuple = (), seed: int = 0) -> PlanResult:
    """A run that found the closed-form branches ``selected`` (selected) and ``also``, within tolerance."""
    sols = []
    for label in (selected, *also):
        row = next(r for r in rows if r.label == label)
        s = assess(problem, row.joint_path_rad)
        sols.append(replace(s, selected=label == selected,
                            criteria=s.criteria.replace(fitness=0.9999999, max_deviation_m=1e-9)))
    plan = PlanResult(scenario=problem.name, seed=seed, config=make_config("default"), solutions=tuple(sols),
                      run=RunSummary("tolerance", generations=100, wall_time_s=1.0, cga_wall_time_s=0.9,
                                     candidates_discarded=0),
                      history=None, n_knots=problem.n_knots, n_joints=problem.n_joints,
                      tolerance_m=problem.tolerance, safety_distance_m=problem.safety_distance, knot_times_s=None)
    return label_plan(plan, rows)


def test_table_1_reasons():
    problem = compiled("2r-path1")
    rows = branch_table(problem)
    recs = [_plan(problem, rows, "elbow-up", seed=k) for k in range(3)]
    assert all(r.selected_branch == "elbow-up" for r in recs)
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
    recs = [_plan(problem, rows, "left-arm/elbow-down", also=("right-arm/elbow-up",))]
    t = case_table(PAPER["puma-path1"], problem, rows, recs, "default")
    sel = [d for d in t.differences if d.startswith("Selection")]
    assert len(sel) == 1 and "left-arm/elbow-down" in sel[0] and "digest item 6" in sel[0]
    assert any("D_minAll sample point" in d and "digest item 6" in d for d in t.differences)


def test_table_5_tie_and_wrap():
    problem = compiled("puma-path2")
    rows = branch_table(problem)
    recs = [_plan(problem, rows, "left-arm/elbow-down", also=("right-arm/elbow-up",), seed=0),
            _plan(problem, rows, "right-arm/elbow-up", seed=1)]
    t = case_table(PAPER["puma-path2"], problem, rows, recs, "default")
    sel = [d for d in t.differences if d.startswith("Selection")]
    assert len(sel) == 1 and "tie" in sel[0] and "tracked point itself" in sel[0] and "1/2 seeds" in sel[0]
    wrap = [d for d in t.differences if "feasibility" in d]
    assert len(wrap) == 2 and all("2π-wrap" in d and "all 4 branches" in d for d in wrap)


def test_jumping_solution_is_labelled_by_its_branches():
    problem = compiled("2r-path2")
    rows = branch_table(problem)
    up, down = (r.joint_path_rad for r in rows)
    s = assess(problem, np.concatenate([up[:50], down[50:]]))
    assert not s.criteria.continuous
    labelled = label_solution(s, rows)
    assert labelled.branch.label == "elbow-up → elbow-down" and s.branch is None  # a new record
    assert label_solution(assess(problem, up), rows).branch == BranchMatch("elbow-up", 0.0)


def test_failed_and_unsuccessful_runs_in_a_table():
    # a failed run counts as a seed but never as found or selected; an unsuccessful one selects nothing
    problem = compiled("2r-path1")
    rows = branch_table(problem)
    good = _plan(problem, rows, "elbow-up", seed=0)
    colliding = _plan(problem, rows, "elbow-down", seed=1)  # elbow-down hits the obstacle: not a success
    failed = FailedRun("2r-path1", 2, "RuntimeError: worker lost")
    assert not colliding.success and colliding.selected_branch is None
    runs = [run_from_json(run_json(r)) for r in (good, colliding, failed)]  # as results.json lists them
    assert runs == [good, colliding, failed]
    t = case_table(PAPER["2r-path1"], problem, rows, runs, "default")
    assert t.succeeded == 1 and t.seeds == 3
    assert t.stats["elbow-up"].selected == 1 and len(t.stats["elbow-up"].found) == 1
    assert t.stats["elbow-down"].selected == 0 and t.stats["elbow-down"].colliding == 1
    assert "3 runs (seeds 0–2), preset `default`: 1 found a valid solution, 1 failed to run" in t.runs_line
    assert "Selection: 2/3 seeds found no valid solution (1 failed to run) within the budget" in t.differences


def test_bad_options(capsys, tmp_path):
    assert main(["reproduce", "--seeds", "0", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip() == "error: --seeds: must be >= 1"
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["reproduce", "--out", str(f)]) == 2
    assert "--out" in capsys.readouterr().err
