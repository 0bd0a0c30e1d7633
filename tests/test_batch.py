"""Batches on Dask: JSON Lines as runs finish; failed and unsuccessful runs never stop the others."""

from __future__ import annotations

import json

import pytest

from cgaplan.apps import batch as B
from cgaplan.cli.app import main

# the default budget: 2r-path2 stops within tolerance in about 200 generations, the
# unreachable path stalls after 300; a tighter cap would make "the rest succeed" depend on luck
BUDGET: list[str] = []

INVALID = """\
name: invalid
robot: planar-2r
task: [x, y]
path: {points: [[0.3, 0.3], [0.4, 0.4]], samples: 20}
obstacles: [{center: [0.0, 0.0, 0.0], radius: -0.1}]
"""

# a planar 2R of reach 1 m asked to follow points 3 m from its base
UNREACHABLE = """\
name: unreachable
robot: planar-2r
task: [x, y]
path: {points: [[3.0, 0.0], [0.0, 3.0]], samples: 20}
"""


def read_jsonl(path):
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()]


def test_local_cluster_batch(tmp_path, capsys):
    bad = tmp_path / "invalid.yaml"
    bad.write_text(INVALID)
    far = tmp_path / "unreachable.yaml"
    far.write_text(UNREACHABLE)
    out = tmp_path / "runs.jsonl"
    rc = main(["batch", "2r-path2", str(bad), str(far), "--seeds", "2", *BUDGET, "--out", str(out)])
    assert rc == 1  # some runs failed or found no solution
    assert not (tmp_path / "runs.jsonl.partial").exists()
    lines = read_jsonl(out)
    assert sorted((r["source"], r["seed"]) for r in lines) == sorted(
        (s, k) for s in ("2r-path2", str(bad), str(far)) for k in (0, 1))
    by = {(r["source"], r["seed"]): r for r in lines}
    for k in (0, 1):
        good = by[("2r-path2", k)]
        assert good["ok"] and good["success"] and "history" not in good
        assert good["scenario"] == "2r-path2"  # the name, as in solve --json
        assert good["fitness"] > 0.99 and good["solutions"]
        invalid = by[(str(bad), k)]
        assert invalid == {"scenario": str(bad), "source": str(bad), "seed": k, "ok": False,
                           "error": invalid["error"]}
        assert "obstacles.0.radius" in invalid["error"] and "\n" not in invalid["error"]
        unreachable = by[(str(far), k)]
        assert unreachable["ok"] and not unreachable["success"]
        assert unreachable["source"] == str(far) and unreachable["scenario"] != str(far)  # named in the file
    err = capsys.readouterr().err
    assert "6 runs, 2 found a valid solution, 2 did not, 2 failed" in err


def test_existing_scheduler_and_stdout(capsys):
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        rc = main(["batch", "2r-path2", "--seeds", "1", *BUDGET, "--scheduler", cluster.scheduler_address])
    out = capsys.readouterr().out
    lines = [json.loads(line) for line in out.splitlines()]
    assert rc == 0 and len(lines) == 1 and lines[0]["ok"] and lines[0]["success"]


def test_worker_exception_is_one_line_record():
    spec = B.RunSpec("broken", 3, problem="not a problem", config=None)
    rec = B.run_one(spec)
    assert rec["ok"] is False and rec["scenario"] == "broken" and rec["seed"] == 3
    assert "\n" not in rec["error"] and rec["error"]


def test_interrupt_keeps_finished_lines(tmp_path, monkeypatch):
    def fake_stream(specs, scheduler=None):
        yield {"scenario": "a", "seed": 0, "ok": True, "success": True}
        yield {"scenario": "a", "seed": 1, "ok": False, "error": "x"}
        raise KeyboardInterrupt

    monkeypatch.setattr(B, "stream", fake_stream)
    out = tmp_path / "runs.jsonl"
    with pytest.raises(KeyboardInterrupt):
        B.run_batch([B.RunSpec("a", 0), B.RunSpec("a", 1), B.RunSpec("a", 2)], out)
    assert not out.exists()
    kept = read_jsonl(tmp_path / "runs.jsonl.partial")
    assert [r["seed"] for r in kept] == [0, 1]


def test_bad_options_exit_2(capsys, monkeypatch):
    assert main(["batch", "2r-path2", "--seeds", "0"]) == 2
    assert capsys.readouterr().err.strip() == "error: --seeds: must be >= 1"
    assert main(["batch", "2r-path2", "--preset", "fast"]) == 2
    assert "--preset" in capsys.readouterr().err
    monkeypatch.setattr(B, "CONNECT_TIMEOUT_S", 1)
    assert main(["batch", "2r-path2", "--seeds", "1", "--scheduler", "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --scheduler: cannot connect") and err.count("\n") == 1
