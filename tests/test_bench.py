"""The benchmark's own pieces (no timings are asserted): baseline model, scaling helpers, output."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cgaplan.apps import bench
from cgaplan.cli.app import main
from cgaplan.objective.kernel import FastEvaluator
from cgaplan.model.kinematics import end_effector
from cgaplan.objective.reference import evaluate


def test_slope_recovers_power_law():
    x = np.array([10, 20, 40, 80])
    assert bench._slope(x, 3.0 * x**1.5) == pytest.approx(1.5)


def test_rtb_baseline_robot_is_our_puma(seed_problems):
    pytest.importorskip("roboticstoolbox")
    robot = seed_problems["puma-path1"].robot
    ref = bench._rtb_robot(robot)
    rng = np.random.default_rng(0)
    for q in rng.uniform(-2, 2, (10, 3)):
        np.testing.assert_allclose(ref.fkine(q).t, end_effector(robot, q), atol=1e-12)


@pytest.mark.parametrize("m", [2, 5, 8])
def test_scaling_problems_are_well_formed(m):
    prob = bench.random_chain_problem(m, n_k=30, n_obs=3)
    assert prob.n_joints == m and prob.n_knots == 30 and len(prob.obstacle_radii) == 3
    pop = bench._population(prob, 7)
    np.testing.assert_allclose(FastEvaluator(prob)(pop).fitness, evaluate(prob, pop).fitness,
                               rtol=1e-12)


def test_extra_obstacles_keep_the_scenario_ones(seed_problems):
    prob = seed_problems["puma-path1"]
    more = bench._with_obstacles(prob, 8)
    assert len(more.obstacle_radii) == 8
    np.testing.assert_array_equal(more.obstacle_centres[:2], prob.obstacle_centres)
    assert len(bench._with_obstacles(prob, 1).obstacle_radii) == 1


def test_time_generations_counts_generations(seed_problems):
    r = bench.time_generations(seed_problems["2r-path2"], 20, 2)
    assert r["generations"] == 2 and r["ms_per_generation"] > 0 and 0 < r["eval_share"] <= 1
    assert r["ratio"] == pytest.approx(r["ms_per_generation"] / r["eval_ms"])


def test_pose_case_is_a_pose_task_the_kernel_evaluates_as_the_reference():
    prob = bench.pose_problem(n_knots=20)
    assert prob.task_kind == "pose" and prob.n_joints == 6 and len(prob.obstacle_radii) == 2
    # its path starts where the tool is at the joint vector it was built from
    from cgaplan.model.kinematics import tool_frame
    ref = tool_frame(prob.robot, np.array([0.2, 0.6, -2.2, 0.3, 0.8, -0.4]))
    np.testing.assert_allclose(prob.desired[0], ref[:3, 3], atol=1e-12)
    pop = bench._population(prob, 9)
    a, b = FastEvaluator(prob)(pop), evaluate(prob, pop)
    np.testing.assert_allclose(a.fitness, b.fitness, rtol=1e-12)
    np.testing.assert_allclose(a.orientation_error, b.orientation_error, rtol=1e-12, atol=1e-12)


def test_markdown_and_files(tmp_path):
    res = _fake_result()
    text = bench.markdown(res)
    assert "| PUMA |" in text and "## (f) Peak memory" in text and "ikine_LM" in text
    assert "## (h) Checking one solution" in text and "| 2r-path1 | 9.00 | 7.00 | 0.50 | yes |" in text
    paths = bench.write_results(res, tmp_path, str(tmp_path / "copy.json"))
    assert paths["md"].name == "quick.md" and paths["png"].stat().st_size > 0
    assert (tmp_path / "copy.json").read_text() == paths["json"].read_text()


def test_cli_rejects_bad_threads(capsys):
    assert main(["bench", "--threads", "0"]) == 2
    assert "--threads" in capsys.readouterr().err


def _fake_result() -> dict:
    sweep = {"points": [{"value": v, "ms_per_generation": 1.0 * v, "eval_ms": 0.5 * v}
                        for v in (1, 2, 4)], "exponent_generation": 1.0, "exponent_evaluation": 1.0}
    side = {"time_s": 0.1, "max_deviation_m": 1e-4, "dmin_all_m": 0.3, "collides": False,
            "collisions": 0, "within_limits": True, "max_joint_step_rad": 0.02, "valid": True}
    return {
        "quick": True, "bench_wall_s": 1.0,
        "machine": {"date": "today", "cpu": "cpu", "cores": 2, "usable_cores": 2, "kernel_threads": 2,
                    "threading_layer": "omp", "python": "3", "numpy": "2", "numba": "0",
                    "load_average_start": [0.0, 0.0, 0.0], "load_average_end": [0.0, 0.0, 0.0]},
        "evaluation": [{"robot": r, "numpy_ms": 90.0, "kernel_1thread_ms": 1.2, "kernel_ms": 0.7,
                        "speedup": 128.0} for r in ("2R", "PUMA")],
        "generation": [{"robot": r, "generations": 10, "ms_per_generation": 3.0, "eval_share": 0.3}
                       for r in ("2R", "PUMA")],
        "success": [{"scenario": "2r-path1", "seeds": 3, "successes": 3, "median_generations": 100,
                     "median_s": 0.5, "worst_s": 0.9, "process_median_s": 1.5, "process_worst_s": 2.0}],
        "rtb": [{"scenario": "puma-path1", "rtb_failed_waypoints": 0, "rtb": side, "cgaplan": side}],
        "scaling": {"base": {"generations": 3}, "sweeps": {k: sweep for k in ("N_p", "N_k", "M", "obstacles")}},
        "memory": {"scenario": "puma-path1", "peak_rss_mb": 180.0},
        "checks": [{"robot": "PUMA", "scenario": "puma-path1", "n_k": 100, "dmin_swept_m": 0.3,
                    "swept_ms": 4.0, "criteria_ms": 9.0, "evaluation_ms": 0.05}],
        "cold_start": [{"scenario": "2r-path1",
                        "cold": {"process_s": 9.0, "rc": 0, "announced": True, "compile_s": 7.0,
                                 "compiled": True, "plan_s": 0.5, "success": True},
                        "warm": {"process_s": 2.0, "rc": 0, "announced": False, "compile_s": 0.2,
                                 "compiled": False, "plan_s": 0.5, "success": True}}],
    }


def test_cli_refuses_an_out_folder_inside_the_package(capsys, monkeypatch):
    import cgaplan

    monkeypatch.setattr(bench, "run", lambda **kw: pytest.fail("the benchmark started"))
    inside = Path(cgaplan.__file__).parent / "outputs"
    assert main(["bench", "--out", str(inside)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --out: ") and "inside the cgaplan package" in err and err.count("\n") == 1


def test_default_out_is_a_new_folder_under_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert bench.default_out_dir() == tmp_path / "cgaplan-bench"
    assert bench.out_dir_problem(bench.default_out_dir()) is None
    (tmp_path / "f").write_text("x")
    assert "not a folder" in bench.out_dir_problem(tmp_path / "f")


def test_timed_processes_run_with_the_bytecode_cache_on(monkeypatch):
    # a sandbox's PYTHONDONTWRITEBYTECODE is dropped for the processes timed whole; the rest is kept
    from cgaplan.apps import bench

    monkeypatch.setenv("PYTHONDONTWRITEBYTECODE", "1")
    monkeypatch.setenv("CGAPLAN_TEST_MARK", "kept")
    env = bench.process_env(NUMBA_CACHE_DIR="/tmp/x")
    assert "PYTHONDONTWRITEBYTECODE" not in env
    assert env["CGAPLAN_TEST_MARK"] == "kept" and env["NUMBA_CACHE_DIR"] == "/tmp/x"
