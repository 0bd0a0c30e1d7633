"""The records between modules: JSON round trips, the keys of ``cgaplan solve --json``, frozen values,
one vocabulary (0-based inside, 1-based written out; joint paths knot by knot).

Imports between the modules (no cycle, nothing upward) are tests/test_architecture.py's."""

from __future__ import annotations

import json
import math
from dataclasses import FrozenInstanceError, replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cgaplan.analysis.branches import branch_table
from cgaplan.analysis.labels import label_plan
from cgaplan.cga import make_config
from cgaplan.model.kinematics import end_effector
from cgaplan.objective.criteria import Criteria
from cgaplan.outputs.io import to_json_text
from cgaplan.planner.plan import assess, solve
from cgaplan.records import (SCHEMA_VERSION, BranchMatch, BranchRow, FailedRun, History, PlanResult, PolishVerdict,
                             RunSummary, Solution)
from cgaplan.scenario import load_scenario, parse_scenario

# every key `cgaplan solve --json` wrote before the records (commit 1ee09d6): none may go
PLAN_KEYS = {
    "candidates_discarded", "cga", "cga_wall_time_s", "collision_free", "collisions", "config", "continuous",
    "dmin_all_center_m", "dmin_all_center_point", "dmin_all_m", "dmin_all_point", "fitness", "generations",
    "history", "joint_path_rad", "jumps", "knot_times_s", "max_deviation_m", "max_joint_step_rad", "n_joints",
    "n_knots", "penalty", "polish", "preset", "safety_distance_m", "scenario", "seed", "solutions", "success",
    "termination", "tolerance_m", "total_deviation_m", "valid", "wall_time_s", "within_limits", "within_tolerance"}
SOLUTION_KEYS = {
    "cga", "collision_free", "collisions", "continuous", "dmin_all_center_m", "dmin_all_center_point", "dmin_all_m",
    "dmin_all_point", "fitness", "found_generation", "joint_limit_feasible", "joint_path_rad", "jumps",
    "max_deviation_m", "max_joint_step_rad", "penalty", "polish", "selected", "tolerance_m", "total_deviation_m",
    "valid", "within_limits", "within_tolerance"}
POLISH_KEYS = {"enabled", "ran", "accepted", "reason", "iterations", "max_change_rad", "max_deviation_before_m",
               "max_deviation_after_m", "dmin_all_before_m", "dmin_all_after_m", "wall_time_s"}
HISTORY_KEYS = {"best_fitness", "best_max_deviation_m", "best_dmin_all_m", "niches", "knots", "knot_angles_rad"}


def through_text(data: dict) -> dict:
    """What a file holds: JSON text, where infinity is null."""
    return json.loads(to_json_text(data))


@pytest.fixture(scope="module")
def plan_and_problem():
    sc, base = load_scenario("2r-path2")
    problem = sc.compile(base)
    plan = solve(problem, make_config("default", max_generations=60, early_stop=False), seed=11)
    return label_plan(plan, branch_table(problem)), problem


def criteria(**changes) -> Criteria:
    c = Criteria(fitness=0.9, total_deviation_m=0.01, max_deviation_m=0.002, penalty=0.0, dmin_all_m=0.3124,
                 dmin_all_knot=6, dmin_all_center_m=0.3624, dmin_all_center_knot=6, collisions=0, jumps=0,
                 max_joint_step_rad=0.2, within_limits=True, tolerance_m=0.001, dmin_swept_m=0.31,
                 dmin_swept_interval=5, max_deviation_between_knots_m=0.0021)
    return c.replace(**changes)


def test_plan_round_trips(plan_and_problem):
    plan, _ = plan_and_problem
    assert any(s.polish is not None for s in plan.solutions), "the fixture must cover a polish verdict"
    assert all(s.branch is not None for s in plan.solutions), "and branch labels"
    assert PlanResult.from_json(plan.to_json()) == plan
    assert PlanResult.from_json(through_text(plan.to_json())) == plan
    short = PlanResult.from_json(plan.to_json(include_history=False))
    assert short.history is None and short == replace(plan, history=None)


def test_every_part_round_trips(plan_and_problem):
    plan, problem = plan_and_problem
    for s in plan.solutions:
        assert Solution.from_json(through_text(s.to_json())) == s
        if s.polish is not None:
            assert PolishVerdict.from_json(s.polish.to_json()) == s.polish
    assert RunSummary.from_json(plan.run.to_json()) == plan.run
    assert History.from_json(through_text(plan.history.to_json())) == plan.history
    for row in branch_table(problem):
        assert BranchRow.from_json(through_text(row.to_json())) == row
    m = BranchMatch("elbow-up", 0.02)
    assert BranchMatch.from_json(m.to_json()) == m and BranchMatch.from_json({"branch": None}) is None
    f = FailedRun("x.yaml", 3, "ValueError: bad")
    assert FailedRun.from_json(f.to_json()) == f


def test_unreachable_branch_round_trips():
    sc = parse_scenario({"robot": "planar-2r", "task": ["x", "y"],
                         "path": {"points": [[2.0, 0.0], [2.0, 0.5]], "samples": 20}})
    rows = branch_table(sc.compile())
    assert [r.reachable for r in rows] == [False, False] and not any(r.safest for r in rows)
    for r in rows:
        data = through_text(r.to_json())
        assert data["joint_path_rad"] is None and data["collision_free"] is None
        assert BranchRow.from_json(data) == r


def test_no_obstacle_infinity_survives_json():
    # D_minAll with no obstacle is infinite; JSON writes null; reading it back gives infinity again
    sc = parse_scenario({"robot": "planar-2r", "task": ["x", "y"],
                         "path": {"points": [[0.5, 0.3], [0.6, 0.1]], "samples": 15}})
    problem = sc.compile()
    plan = solve(problem, make_config("default", population=20, max_generations=5, early_stop=False), seed=0)
    data = through_text(plan.to_json())
    assert data["dmin_all_m"] is None and data["dmin_swept_m"] is None
    assert data["history"]["best_dmin_all_m"][0] is None
    back = PlanResult.from_json(data)
    c = back.selected.criteria
    assert back == plan and math.isinf(c.dmin_all_m) and math.isinf(c.dmin_swept_m) and c.valid == plan.success
    assert np.isinf(back.history.best_dmin_all_m).all()


def test_equality_sees_every_array_element(plan_and_problem):
    plan, _ = plan_and_problem
    s = plan.solutions[0]
    q = s.joint_path_rad.copy()
    q[-1, -1] += 1e-15
    assert replace(s, joint_path_rad=q) != s
    assert replace(s, joint_path_rad=s.joint_path_rad.T) != s  # same elements, another shape
    h = plan.history
    a = h.knot_angles_rad.copy()
    a[0, 0, 0] = np.nextafter(a[0, 0, 0], np.inf)
    assert replace(h, knot_angles_rad=a) != h
    assert replace(plan, seed=plan.seed + 1) != plan


def test_solve_json_keeps_its_keys(plan_and_problem):
    plan, _ = plan_and_problem
    data = plan.to_json()
    assert data["schema_version"] == SCHEMA_VERSION == 1
    assert PLAN_KEYS <= set(data)
    assert all(SOLUTION_KEYS <= set(s) for s in data["solutions"])
    assert POLISH_KEYS <= set(data["polish"]) and HISTORY_KEYS == set(data["history"])
    sel = [s for s in data["solutions"] if s["selected"]]
    assert len(sel) == 1 and sel[0]["joint_path_rad"] == data["joint_path_rad"]
    assert data["fitness"] == sel[0]["fitness"] and data["config"] == make_config("default", max_generations=60,
                                                                                     early_stop=False).model_dump(
        mode="json")


def test_hand_made_solution_json():
    s = Solution(np.array([[0.1, 0.2], [0.3, 0.4]]), criteria(), found_generation=12,
                 branch=BranchMatch("elbow-up", 0.05))
    data = s.to_json()
    # knot 6 (0-based) is path point 7, interval 5 is [6, 7] written out; the path is written knot by knot
    assert data["dmin_all_point"] == 7 and data["dmin_all_center_point"] == 7 and data["dmin_swept_interval"] == 6
    assert data["joint_path_rad"] == [[0.1, 0.2], [0.3, 0.4]]
    assert data["branch"] == "elbow-up" and data["branch_distance_rad"] == 0.05
    assert data["joint_limit_feasible"] is True and data["found_generation"] == 12
    # 2 mm off a 1 mm tolerance: not within tolerance, so not valid
    assert data["within_tolerance"] is False and data["valid"] is False
    assert data["polish"] is None and data["cga"] is None and data["selected"] is False


def test_history_knots_are_written_one_based():
    h = History(best_fitness=[0.5, 0.6], best_max_deviation_m=[0.1, 0.01], best_dmin_all_m=[0.2, 0.3],
                niches=[4, 4], knots=(0, 49, 99), knot_angles_rad=np.zeros((2, 3, 2)))
    data = h.to_json()
    assert data["knots"] == [1, 50, 100]
    assert History.from_json(data).knots == (0, 49, 99)
    with pytest.raises(ValueError, match="one entry per generation"):
        replace(h, niches=[4])


def test_joint_paths_are_knot_by_knot(plan_and_problem):
    plan, problem = plan_and_problem
    q = plan.selected.joint_path_rad
    assert q.shape == (problem.n_knots, problem.n_joints) == (100, 2)
    # forward kinematics of each row lands on that knot's path point (independent of the planner)
    tip = end_effector(problem.robot, q)[:, list(problem.task)]
    assert np.abs(tip - problem.desired_task).sum(axis=1).max() == pytest.approx(
        plan.selected.criteria.max_deviation_m, rel=1e-9, abs=1e-15)
    # assess reads the same convention: the record's own path gives back its criteria
    assert assess(problem, q, jump_penalty=plan.config.objective.jump_penalty).criteria == plan.selected.criteria


def test_records_are_frozen(plan_and_problem):
    plan, _ = plan_and_problem
    with pytest.raises(FrozenInstanceError):
        plan.seed = 3  # type: ignore[misc]
    with pytest.raises(FrozenInstanceError):
        plan.selected.selected = False  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        plan.selected.joint_path_rad[0, 0] = 0.0
    with pytest.raises(ValueError, match="read-only"):
        plan.history.best_fitness[0] = 0.0


def test_a_plan_selects_exactly_one(plan_and_problem):
    plan, _ = plan_and_problem
    with pytest.raises(ValueError, match="exactly one"):
        replace(plan, solutions=tuple(replace(s, selected=False) for s in plan.solutions))
    with pytest.raises(ValueError, match="exactly one"):
        replace(plan, solutions=tuple(replace(s, selected=True) for s in plan.solutions))


def test_other_schema_versions_are_refused(plan_and_problem):
    plan, _ = plan_and_problem
    for version in (None, 0, 2):
        data = plan.to_json()
        data["schema_version"] = version
        with pytest.raises(ValueError, match="schema_version"):
            PlanResult.from_json(data)


distances = st.one_of(st.floats(-1.0, 10.0), st.just(math.inf))


@settings(max_examples=40, deadline=None)
@given(q=st.lists(st.lists(st.floats(-10, 10), min_size=3, max_size=3), min_size=2, max_size=6),
       dmin=distances, swept=st.one_of(st.floats(-1.0, 10.0), st.just(math.nan)), knot=st.integers(0, 5),
       collisions=st.integers(0, 5), polished=st.booleans())
def test_any_solution_round_trips_through_text(q, dmin, swept, knot, collisions, polished):
    # with no obstacle every clearance is infinite; otherwise the swept one may be unassessed (NaN)
    c = criteria(dmin_all_m=dmin, dmin_all_center_m=dmin + 0.05, dmin_all_knot=knot, collisions=collisions,
                 dmin_swept_m=math.inf if math.isinf(dmin) else swept,
                 max_deviation_between_knots_m=math.nan if polished else 0.001)
    verdict = PolishVerdict(False, "no improvement", 3, 0.01, 0.002, 0.003, dmin, dmin, 0.1) if polished else None
    s = Solution(np.array(q), c, selected=True, polish=verdict, cga=c if polished else None)
    back = Solution.from_json(through_text(s.to_json()))
    assert back == s and back.criteria.valid == s.criteria.valid
