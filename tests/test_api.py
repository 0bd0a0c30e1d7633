"""The one-call Python API: ``cgaplan.plan``."""

import json

import numpy as np
import pytest

import cgaplan
from cgaplan.model.kinematics import end_effector
from cgaplan.scenario import export_data, load_scenario


def test_plan_a_builtin_in_one_call():
    plan = cgaplan.plan("2r-path2", seed=0)
    assert plan.success
    assert plan.joint_path.shape == (100, 2)  # knots x joints, like the JSON and the CSV
    sc, base = load_scenario("2r-path2")
    problem = sc.compile(base)
    reached = end_effector(problem.robot, plan.joint_path)[:, :2]
    assert np.abs(reached - problem.desired[:, :2]).sum(axis=1).max() <= problem.tolerance
    data = plan.to_json()
    assert data["preset"] == "default" and data["config"]["preset"] == "default"
    np.testing.assert_allclose(np.array(data["joint_path_rad"]), plan.joint_path)
    assert plan.selected in plan.solutions


def test_the_preset_that_ran_is_the_one_reported(tmp_path):
    data = export_data("2r-path1")
    plan = cgaplan.plan(data, preset="paper", max_generations=5, seed=1)
    out = plan.to_json()
    assert out["preset"] == "paper" and out["config"]["termination"]["max_generations"] == 5
    assert out["config"]["polish"]["enabled"] is False  # the paper has no polish
    assert out["generations"] <= 5
    f = tmp_path / "s.json"
    f.write_text(json.dumps(data))
    again = cgaplan.plan(f, preset="paper", termination={"max_generations": 5}, seed=1)
    assert again.to_json(include_history=False)["joint_path_rad"] == plan.to_json(include_history=False)["joint_path_rad"]


def test_bad_input_names_the_field():
    with pytest.raises(cgaplan.ScenarioError, match="^scenario: no file"):
        cgaplan.plan("no-such-scenario")
    with pytest.raises(cgaplan.ScenarioError, match="population"):
        cgaplan.plan("2r-path1", population=1)
    with pytest.raises(cgaplan.ScenarioError, match="seed"):
        cgaplan.plan("2r-path1", seed=-1)


def test_the_plan_timed_as_the_scenario_asks():
    data = export_data("2r-path2")
    data["path"] = {"builtin": "seed-path-2", "duration_s": 2.0, "update_rate_hz": 20}
    plan = cgaplan.plan(data, seed=0)
    traj = cgaplan.trajectory(data, plan)
    assert traj.positions_rad.shape == traj.velocities_rad_s.shape == (40, 2)  # knots x joints
    np.testing.assert_allclose(traj.time_s, np.arange(40) / 20)
    np.testing.assert_allclose(traj.positions_rad, plan.joint_path, atol=1e-12)
    with pytest.raises(cgaplan.ScenarioError, match="^trajectory: the problem has no timing"):
        cgaplan.trajectory("2r-path2", cgaplan.plan("2r-path2", seed=0))
