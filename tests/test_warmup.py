"""The kernels' warm-up: compiling is detected, said on stderr, and kept out of the planning time."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from numba import njit

from cgaplan.cga import make_config
from cgaplan.cga.warmup import CompileWatch, warm_up
from cgaplan.planner.plan import solve
from cgaplan.records import PlanResult

SRC = Path(__file__).resolve().parents[1] / "src"


def test_the_watch_sees_a_compile_and_not_a_second_call():
    @njit(cache=False)
    def twice(x):
        return 2.0 * x

    seen = []
    with CompileWatch(seen.append) as first:
        twice(1.0)
    assert first.compiled and seen == [None]
    with CompileWatch(seen.append) as again:
        twice(3.0)  # the same types: the compiled version, no compile
    assert not again.compiled and seen == [None]
    with CompileWatch() as new_types:
        twice(np.ones(2))
    assert new_types.compiled


def test_warm_up_compiles_what_the_run_calls(seed_problems):
    prob = seed_problems["2r-path1"]
    cfg = make_config("default", max_generations=3)
    warm_up(prob, cfg)
    # everything the run calls is ready: planning it compiles nothing
    notices: list = []
    with CompileWatch(notices.append) as watch:
        res = solve(prob, cfg, seed=0)
    assert not watch.compiled and notices == []
    assert res.run.kernels_compiled is False and res.run.compile_time_s >= 0.0
    # the numpy kernels need no compiling at all
    assert warm_up(prob, make_config("default", kernel="numpy")).compiled is False


def test_the_plan_json_reports_the_compile_time_apart(seed_problems):
    res = solve(seed_problems["2r-path2"], make_config("default", max_generations=2), seed=0)
    data = res.to_json()
    assert isinstance(data["compile_time_s"], float) and isinstance(data["kernels_compiled"], bool)
    back = PlanResult.from_json(json.loads(json.dumps(data)))
    assert back.run.compile_time_s == res.run.compile_time_s
    assert back.run.kernels_compiled == res.run.kernels_compiled


def test_a_cold_cache_is_announced_and_timed_apart(tmp_path):
    """A fresh numba cache, as after an install: the first solve says it compiles and reports
    the time apart; the second, from the same cache, compiles nothing."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), PYTHONPATH=str(SRC))
    runs = []
    for k in range(2):
        out = tmp_path / f"run{k}.json"
        p = subprocess.run([sys.executable, "-m", "cgaplan", "solve", "2r-path1", "--max-generations", "2",
                            "--json", str(out)], env=env, capture_output=True, text=True, timeout=600)
        assert p.returncode in (0, 1), p.stderr
        runs.append((p.stderr, json.loads(out.read_text())))
    (err0, cold), (err1, warm) = runs
    assert "compiling kernels (first run only)" in err0 and "compiled kernels in" in err0
    assert cold["kernels_compiled"] is True and cold["compile_time_s"] > 0.0
    assert "compiling kernels" not in err1 and warm["kernels_compiled"] is False
    # the same plan either way: compiling changes nothing but the time
    assert cold["joint_path_rad"] == warm["joint_path_rad"]
