"""``cgaplan solve``'s own pieces: which timing a problem asks for, the optional extra, the
trajectory summary, branch names in the table and the JSON, and a progress that never falls."""

from __future__ import annotations

import dataclasses
import importlib.util
import json

import numpy as np
import pytest

from cgaplan.cli import solve as S
from cgaplan.cli.app import main
from cgaplan.cli.options import UsageError
from cgaplan.model.kinematics import end_effector
from cgaplan.outputs.progress import BestSoFar


def with_timing(problem, **fields):
    return dataclasses.replace(problem, **fields)


@pytest.mark.parametrize("fields, method", [
    ({}, None),
    ({"update_rate_hz": 10.0}, "duration"),
    ({"update_rate_hz": 10.0, "velocity_limits": (1.0, 1.0)}, "duration"),  # limits checked, times kept
    ({"tool_speed": 0.05}, "tool-speed"),
    ({"velocity_limits": (1.0, 2.0), "acceleration_limits": (3.0, 4.0)}, "time-optimal"),
])
def test_timing_method(seed_problems, fields, method):
    assert S.timing_method(with_timing(seed_problems["2r-path2"], **fields)) == method


@pytest.mark.parametrize("fields, message", [
    ({"velocity_limits": (1.0, 1.0)}, "acceleration_limits: the time-optimal timing needs"),
    ({"acceleration_limits": (1.0, 1.0)}, "velocity_limits: the time-optimal timing needs"),
    ({"update_rate_hz": 10.0, "tool_speed": 0.1}, "tool_speed: give a tool speed or a path duration"),
])
def test_untimeable_combinations_are_usage_errors(seed_problems, fields, message):
    with pytest.raises(UsageError, match=message):
        S.timing_method(with_timing(seed_problems["2r-path2"], **fields))


def test_missing_extra_names_it(monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name: None if name == "toppra" else real(name))
    with pytest.raises(UsageError, match=r"^toppra: the time-optimal timing needs the 'trajectory' extra"):
        S.check_timing_extra("time-optimal")
    S.check_timing_extra("duration")  # scipy alone
    S.check_timing_extra(None)


def _closed_form_path(problem):
    from cgaplan.analysis.branches import branch_table
    return next(r for r in branch_table(problem) if r.safest).joint_path_rad


def test_time_optimal_path_meets_a_binding_limit(seed_problems):
    pytest.importorskip("toppra")
    problem = with_timing(seed_problems["2r-path2"], velocity_limits=(0.5, 0.5), acceleration_limits=(2.0, 2.0))
    q = _closed_form_path(problem)
    traj = S.time_path(problem, q)
    assert traj.method == "time-optimal" and traj.limits_hold
    # time-optimal: some limit is used fully, none beyond
    assert traj.worst is not None and traj.worst.ratio == pytest.approx(1.0, abs=1e-6)
    # no motion can be shorter than the largest joint travel at full speed
    travel_s = (np.abs(q[-1] - q[0]) / 0.5).max()
    assert traj.duration_s > travel_s
    np.testing.assert_allclose(traj.positions_rad, q, atol=1e-9)


def test_tool_speed_moves_the_tool_at_that_speed(seed_problems):
    problem = with_timing(seed_problems["2r-path2"], tool_speed=0.05)
    q = _closed_form_path(problem)
    traj = S.time_path(problem, q)
    step_m = np.linalg.norm(np.diff(end_effector(problem.robot, q), axis=0), axis=1)
    # cruise at 0.05 m/s, ramps over the first and the last interval (no acceleration limits):
    # a ramp at mean speed v / 2 takes twice its cruise time, h / v more each
    expected_s = (step_m.sum() + step_m[0] + step_m[-1]) / 0.05
    assert traj.duration_s == pytest.approx(expected_s, rel=1e-9)
    summary = S.trajectory_summary(traj, ["q1", "q2"])
    assert summary["method"] == "tool-speed" and summary["worst"] is None and summary["limits_hold"]


def test_summary_names_the_worst_joint_and_point(seed_problems):
    problem = with_timing(seed_problems["2r-path2"], update_rate_hz=50.0, velocity_limits=(0.01, 10.0))
    traj = S.time_path(problem, _closed_form_path(problem))
    summary = S.trajectory_summary(traj, ["shoulder", "elbow"])
    assert not summary["limits_hold"]  # 100 knots in 2 s with a 0.01 rad/s shoulder
    w = summary["worst"]
    assert w["joint"] == "shoulder" and w["quantity"] == "velocity" and w["ratio"] > 1
    assert 1 <= w["point"] <= problem.n_knots
    json.dumps(summary)  # plain data


def test_best_so_far_never_falls():
    b = BestSoFar()
    seen = [b.update({"fitness": f, "max_deviation": 1 - f})["fitness"] for f in (0.2, 0.7, 0.4, 0.9, 0.1)]
    assert seen == [0.2, 0.7, 0.7, 0.9, 0.9]


def test_branch_names_in_the_table_and_the_json(tmp_path, capsys):
    j = tmp_path / "r.json"
    rc = main(["solve", "2r-path2", "--json", str(j), "--seed", "0"])
    out = capsys.readouterr().out
    data = json.loads(j.read_text())
    assert rc == 0 and data["selected_branch"] == "elbow-up"  # the safer branch (Table 2)
    assert {s["branch"] for s in data["solutions"]} <= {"elbow-up", "elbow-down"}
    assert "elbow-up" in out and "no jump" in out and "swept m" in out
