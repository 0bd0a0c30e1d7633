"""Success means the whole motion: collisions between knots fail a run (issue: trustworthy results)."""

import json

import numpy as np
import yaml

from cgaplan.cli.app import main
from cgaplan.objective.criteria import acceptable


def write(tmp_path, obstacle_radius):
    data = {"name": "between-knots", "robot": "planar-2r", "task": ["x", "y"],
            "path": {"points": [[0.3, 0.3], [0.5, 0.5]], "samples": 10},
            "obstacles": [{"center": [0.4, 0.4, 0.0], "radius": obstacle_radius}],
            "safety_distance": 0.005}
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(data))
    return f


def test_a_collision_between_knots_is_a_failure(tmp_path, capsys):
    # the tool passes through the obstacle between knots 5 and 6; every knot is clear of it
    for radius in (0.004, 0.0):
        out = tmp_path / "out.json"
        rc = main(["solve", str(write(tmp_path, radius)), "--json", str(out)])
        data = json.loads(out.read_text())
        assert rc == 1 and data["success"] is False
        assert data["collisions"] == 0 and data["dmin_all_m"] > 0
        assert data["dmin_swept_m"] < 0 and data["dmin_swept_interval"] == 5
        assert all(not s["valid"] for s in data["solutions"])


def test_the_seed_cases_are_clear_between_knots(seed_problems):
    # the paper's selected branches clear their obstacles by 0.3 m at the knots, and between them too
    from cgaplan.analysis.ik import branch_paths
    from cgaplan.objective.objective import Objective
    for name, label in (("2r-path1", "elbow-up"), ("puma-path1", "left-arm/elbow-down")):
        problem = seed_problems[name]
        raw = dict(branch_paths(problem.robot, problem.desired))[label]
        c = Objective(problem, backend="numpy").criteria(np.unwrap(raw, axis=1))
        assert c.dmin_all_m > 0.3 and c.dmin_all_m - 1e-3 < c.dmin_swept_m <= c.dmin_all_m


def test_acceptable_needs_the_sweep():
    assert bool(acceptable(0.0, 0, 0, 0.001, dmin_swept_m=0.01))
    assert not bool(acceptable(0.0, 0, 0, 0.001, dmin_swept_m=-0.001))
    assert not bool(acceptable(0.0, 0, 0, 0.001, dmin_swept_m=np.nan))  # not assessed: not a solution
    assert not bool(acceptable(0.0, 0, 0, 0.001, dmin_swept_m=0.01, max_deviation_between_knots_m=0.002,
                               between_knots_tolerance_m=0.001))
