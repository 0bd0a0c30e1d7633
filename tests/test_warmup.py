"""The kernels' warm-up: compiling is detected, said on stderr, and kept out of the planning time."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
from numba import njit

from cgaplan.cga import make_config
from cgaplan.cga import warmup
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


# a fresh process: the warm-up (its notices and how the worker went), then the plan's joint path
SCRIPT = """
import json, sys
from cgaplan.cga import make_config, warmup
from cgaplan.planner.plan import solve
from cgaplan.scenario import load_scenario
sc, base = load_scenario("2r-path1")
problem, config = sc.compile(base), make_config("default", max_generations=2)
notices = []
w = warmup.warm_up(problem, config, notices.append)
path = solve(problem, config, seed=0).selected.joint_path_rad.tolist()
print(json.dumps({"compiled": w.compiled, "worker": w.worker, "notices": notices, "path": path}))
"""
# the command line, with a compile worker that fails (writes to stderr, exits 3), as a crashed one would
FAILING_CLI = """
import sys
from cgaplan.cga import warmup
warmup.worker_command = lambda: [sys.executable, "-c", "import sys; sys.stderr.write('boom'); sys.exit(3)"]
from cgaplan.cli.entry import entry
sys.argv = ["cgaplan"] + sys.argv[1:]
entry()
"""


def _env(tmp_path) -> dict:
    # a worker whatever the machine's load (by default a busy machine gets none)
    return dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), PYTHONPATH=str(SRC), CGAPLAN_COMPILE_WORKER="1")


def _in_process_path(seed_problems) -> list:
    return solve(seed_problems["2r-path1"], make_config("default", max_generations=2), seed=0
                 ).selected.joint_path_rad.tolist()


def test_a_cold_cache_compiles_in_two_processes_and_a_warm_one_in_none(tmp_path, seed_problems):
    """A fresh numba cache, as after an install: compiling starts a worker process that fills
    the cache with the breeding while this one compiles the evaluation, then this one loads
    the breeding from the cache; the next process, on the same cache, compiles nothing and
    starts no worker; the plan is the same to the bit."""
    env = _env(tmp_path)
    p = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    cold = json.loads(p.stdout.strip().splitlines()[-1])
    assert cold["compiled"] is True and cold["worker"] == "used"
    assert cold["notices"][0] is None and cold["notices"][1] > 0.0 and len(cold["notices"]) == 2
    assert "Traceback" not in p.stderr
    out = tmp_path / "warm.json"
    p = subprocess.run([sys.executable, "-m", "cgaplan", "solve", "2r-path1", "--max-generations", "2",
                        "--json", str(out)], env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode in (0, 1), p.stderr
    warm = json.loads(out.read_text())
    assert "compiling kernels" not in p.stderr and warm["kernels_compiled"] is False
    # the same plan either way: compiling changes nothing but the time
    assert cold["path"] == warm["joint_path_rad"] == _in_process_path(seed_problems)


def test_a_cold_cache_is_announced_and_timed_apart_even_if_the_worker_fails(tmp_path, seed_problems):
    """The first solve says it compiles and reports the time apart; the worker's failure costs
    time only (this process compiles its share), with nothing of the worker's on stderr."""
    out = tmp_path / "cold.json"
    p = subprocess.run([sys.executable, "-c", FAILING_CLI, "solve", "2r-path1", "--max-generations", "2",
                        "--json", str(out)], env=_env(tmp_path), capture_output=True, text=True, timeout=600)
    assert p.returncode in (0, 1), p.stderr
    cold = json.loads(out.read_text())
    assert "compiling kernels (first run only)" in p.stderr and "compiled kernels in" in p.stderr
    assert "boom" not in p.stderr and "Traceback" not in p.stderr
    assert cold["kernels_compiled"] is True and cold["compile_time_s"] > 0.0
    assert cold["joint_path_rad"] == _in_process_path(seed_problems)


def test_the_worker_ends_well_or_is_ended():
    ok = warmup.Worker([sys.executable, "-c", "import sys; sys.stdin.read()"], b"x" * 200_000)
    assert ok.wait(60) is True
    crash = warmup.Worker([sys.executable, "-c", "import sys; sys.stderr.write('boom'); sys.exit(3)"], b"")
    assert crash.wait(60) is False and crash.rc == 3
    hung = warmup.Worker([sys.executable, "-c", "import time; time.sleep(60)"], b"")
    assert hung.wait(0.5) is False and hung.proc is not None and hung.proc.wait(10) != 0
    absent = warmup.Worker([str(Path("/nonexistent/python"))], b"")
    assert absent.wait(1) is False and absent.error is not None


def test_a_worker_only_with_the_jit_and_a_core_to_spare(monkeypatch):
    monkeypatch.setattr(warmup, "_cores", lambda: 4)
    monkeypatch.setattr(warmup, "_idle_cores", lambda: 3.7)
    monkeypatch.delenv("CGAPLAN_COMPILE_WORKER", raising=False)
    assert warmup._worker_wanted() is True
    monkeypatch.setattr(warmup, "_idle_cores", lambda: 1.2)  # every other core busy
    assert warmup._worker_wanted() is False
    monkeypatch.setenv("CGAPLAN_COMPILE_WORKER", "1")
    assert warmup._worker_wanted() is True
    monkeypatch.setenv("CGAPLAN_COMPILE_WORKER", "0")
    monkeypatch.setattr(warmup, "_idle_cores", lambda: 4.0)
    assert warmup._worker_wanted() is False
    monkeypatch.setattr(warmup, "_cores", lambda: 1)
    monkeypatch.delenv("CGAPLAN_COMPILE_WORKER")
    assert warmup._worker_wanted() is False
    monkeypatch.setattr(warmup, "_cores", lambda: 4)
    monkeypatch.setenv("CGAPLAN_COMPILE_WORKER", "1")
    monkeypatch.setattr(numba.config, "DISABLE_JIT", True)
    assert warmup._worker_wanted() is False


def test_the_idle_cores_are_measured():
    idle = warmup._idle_cores(0.05)
    assert -0.5 <= idle <= warmup._cores() + 0.5


def test_the_breeding_compiles_where_the_split_evens_out(seed_problems):
    # where the run follows the task the worker compiles chained IK, so the breeding stays here; it
    # goes to the worker where nothing follows the task, and where boxes lengthen this process's
    # evaluation, unless a redundant task's projection already lengthens the worker's share
    import dataclasses

    from cgaplan.apps.bench import planar_3r_problem
    from cgaplan.model.shapes import Box

    box = (Box([2.0, 2.0, 0.0], [0.1, 0.1, 0.1], np.eye(3)),)
    cfg = make_config("default")
    spheres = seed_problems["2r-path1"]
    boxes = dataclasses.replace(spheres, shapes=box)
    redundant_boxes = dataclasses.replace(planar_3r_problem(), shapes=box)
    assert not warmup.breeding_in_worker(spheres, cfg)
    assert warmup.breeding_in_worker(spheres, make_config("default", continuation_share=0.0))
    assert warmup.breeding_in_worker(boxes, cfg) and not warmup.compiles_projection(boxes, cfg)
    assert warmup.compiles_projection(redundant_boxes, cfg) and not warmup.breeding_in_worker(redundant_boxes, cfg)
    # without the spare-joint stage there is no projection to compile
    no_stage = make_config("default", use_spare_joints=False)
    assert not warmup.compiles_projection(redundant_boxes, no_stage) and warmup.breeding_in_worker(redundant_boxes, no_stage)


def test_warm_up_compiles_what_a_redundant_run_calls():
    # the spare-joint stage's kernels and the compiled polish too: planning compiles nothing
    from cgaplan.apps.bench import planar_3r_problem

    prob, cfg = planar_3r_problem(), make_config("default", max_generations=20)
    warm_up(prob, cfg)
    with CompileWatch() as watch:
        res = solve(prob, cfg, seed=0)
    assert not watch.compiled and res.success
