"""Figures 8–41 for one run: every file a non-empty PNG of FIGURE_SIZE_PX."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from cgaplan.analysis.branches import branch_table
from cgaplan.cli.app import main
from cgaplan.outputs.figures import (FIGURE_SIZE_PX, best_so_far, branch_figures, first_generation, run_figures,
                             write_run_figures)
from cgaplan.planner.plan import solve
from cgaplan.records import History, PlanResult
from cgaplan.scenario import load_scenario

RUN_FIGURES = {"fitness.png", "deviation.png", "cartesian.png", "joints.png", "knots.png", "dmin.png"}


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def small_run():
    sc, base = load_scenario("puma-path1")
    problem = sc.compile(base)
    return problem, solve(problem, sc.config("default", max_generations=60, population=100), seed=0)


def test_write_run_figures_sizes(small_run, tmp_path):
    problem, plan = small_run
    paths = write_run_figures(problem, plan, tmp_path / "plots")
    names = {p.name for p in paths}
    assert RUN_FIGURES <= names
    assert {f"solution-{k}.png" for k in range(1, len(plan.solutions) + 1)} <= names
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == sorted(names)  # nothing else left
    for p in paths:
        data = p.read_bytes()
        assert len(data) > 5_000, p.name
        assert png_size(data) == FIGURE_SIZE_PX, p.name
    assert FIGURE_SIZE_PX == (800, 600)


def test_planar_and_3d_branches(small_run):
    sc, base = load_scenario("2r-path1")
    planar = sc.compile(base)
    for problem in (planar, small_run[0]):
        figs = branch_figures(problem, branch_table(problem))
        assert len(figs) == (2 if problem.robot.name == "planar-2r" else 4)
        for f in figs:
            assert f.kind == "solution" and f.name.startswith("branch-") and "/" not in f.name
            assert png_size(f.png) == FIGURE_SIZE_PX


def test_generation_marks():
    h = History(best_fitness=[0.1, 0.5, 0.81, 0.9, 0.95], best_max_deviation_m=[1.0, 0.1, 0.01, 0.0009, 0.0001],
                best_dmin_all_m=[0.2, 0.2, 0.2, -0.01, 0.2], niches=[1] * 5, knots=(0,),
                knot_angles_rad=np.zeros((5, 1, 2)))
    # F = 0.8 first at generation 2; within tolerance (1 mm) and clear of the obstacles first at 4
    assert first_generation(h, 0.001) == (2, 4)
    assert first_generation(h, 1e-5) == (2, None)


def test_best_so_far_keeps_the_elite():
    # the live population's best can drop when its niche is archived; the curve drawn cannot
    assert best_so_far(np.array([0.1, 0.5, 0.3, 0.6, 0.6, 0.2])).tolist() == [0, 1, 1, 3, 3, 3]
    # against the running maximum, on random traces with ties
    f = np.random.default_rng(0).integers(0, 5, 200) / 4
    idx = best_so_far(f)
    assert np.array_equal(f[idx], np.maximum.accumulate(f))
    assert all(idx[g] == int(np.argmax(f[:g + 1])) for g in range(len(f)))  # the first to reach it


def test_run_figures_from_plain_data(small_run):
    # the same figures from the JSON a Dask worker sends back, rebuilt as the record
    import json
    problem, plan = small_run
    back = PlanResult.from_json(json.loads(json.dumps(plan.to_json(include_history=True))))
    figs = run_figures(problem, back, solutions=False)
    assert {f.name for f in figs} == RUN_FIGURES
    assert all("Figure" in f.caption for f in figs)
    assert back.history.knot_angles_rad.shape[1:] == (3, problem.n_joints)
    with pytest.raises(ValueError, match="history"):
        run_figures(problem, PlanResult.from_json(plan.to_json(include_history=False)))


def test_cli_plots(tmp_path, capsys):
    rc = main(["solve", "2r-path2", "--max-generations", "30", "--plots", str(tmp_path / "p")])
    assert rc in (0, 1)
    files = sorted(p.name for p in (tmp_path / "p").iterdir())
    assert RUN_FIGURES <= set(files)
    for name in files:
        assert png_size((tmp_path / "p" / name).read_bytes()) == FIGURE_SIZE_PX


def test_timed_run_adds_the_velocity_figure_and_time_axes(small_run):
    import dataclasses

    from cgaplan.cli.solve import time_path

    problem, plan = small_run
    timed = dataclasses.replace(problem, update_rate_hz=50.0)
    traj = time_path(timed, plan.selected.joint_path_rad)
    figs = {f.name: f for f in run_figures(timed, plan, solutions=False, trajectory=traj)}
    assert RUN_FIGURES | {"velocity.png"} == set(figs)
    assert png_size(figs["velocity.png"].png) == FIGURE_SIZE_PX
    assert "velocity.png" not in {f.name for f in run_figures(problem, plan, solutions=False)}


def test_joints_figure_axis_follows_the_times(small_run, monkeypatch):
    from cgaplan.outputs import figures as F

    problem, plan = small_run
    made = []
    real = F._canvas

    def keep(*args, **kwargs):
        made.append(real(*args, **kwargs))
        return made[-1]

    monkeypatch.setattr(F, "_canvas", keep)
    F.joints_figure(problem, plan.selected.joint_path_rad)
    F.joints_figure(problem, plan.selected.joint_path_rad, np.arange(problem.n_knots) / 50.0)
    (_, by_point), (_, by_time) = made
    assert by_point[-1].get_xlabel() == "path point i" and by_time[-1].get_xlabel() == "time t (s)"
    assert by_time[0].lines[0].get_xdata()[-1] == pytest.approx((problem.n_knots - 1) / 50.0)
