"""The four seed cases end to end, with a budget small enough for CI, checked against closed-form IK."""

import numpy as np
import pytest

from cgaplan.analysis.branches import branch_table
from cgaplan.cga import CGA, make_config
from cgaplan.cga.operators import curve_distance
from cgaplan.outputs.io import to_json_text
from cgaplan.planner.plan import solve
from cgaplan.scenario import load_scenario, parse_scenario

CASES = ["2r-path1", "2r-path2", "puma-path1", "puma-path2"]


def nearest_branch(problem, joint_path_rad):
    rows = [r for r in branch_table(problem) if r.joint_path_rad is not None]
    d = [float(curve_distance(joint_path_rad[None], r.joint_path_rad[None])[0, 0]) for r in rows]
    k = int(np.argmin(d))
    return rows[k], d[k], rows


@pytest.mark.parametrize("name", CASES)
def test_seed_case_selects_the_safest_feasible_branch(seed_problems, name):
    prob = seed_problems[name]
    sc, _ = load_scenario(name)
    res = solve(prob, sc.config("default", max_generations=800), seed=3)
    sel = res.selected
    c = sel.criteria
    assert res.success, f"{name}: {res.run.termination} max dev {c.max_deviation_m}"
    assert c.max_deviation_m <= 1e-6  # polished
    assert sel.cga.max_deviation_m <= 1e-3  # the CGA alone reached the tolerance
    assert c.collisions == 0 and c.within_limits and c.continuous
    branch, dist, rows = nearest_branch(prob, sel.joint_path_rad)
    assert dist < 1e-3, "the selected path lies on a closed-form branch"
    safest = max(r.criteria.dmin_all_m for r in rows if r.joint_limit_feasible and r.criteria.collision_free)
    assert branch.joint_limit_feasible and branch.criteria.collision_free
    assert c.dmin_all_m == pytest.approx(safest, abs=1e-4)
    # every reported solution is distinct
    paths = [s.joint_path_rad for s in res.solutions]
    for i in range(len(paths)):
        for j in range(i):
            assert curve_distance(paths[i][None], paths[j][None])[0, 0] >= res.config.islands.niche_radius


def test_same_seed_same_json(seed_problems):
    prob = seed_problems["2r-path2"]
    cfg = make_config("default", max_generations=60, early_stop=False)

    def run():
        d = solve(prob, cfg, seed=11).to_json()
        for k in ("wall_time_s", "cga_wall_time_s", "compile_time_s", "kernels_compiled"):
            d.pop(k)
        d["polish"].pop("wall_time_s", None)
        for s in d["solutions"]:
            if s["polish"]:
                s["polish"].pop("wall_time_s", None)
        return to_json_text(d)

    assert run() == run()


def test_no_early_stop_runs_exactly_max_generations(seed_problems):
    cfg = make_config("default", max_generations=25, early_stop=False)
    res = solve(seed_problems["2r-path1"], cfg, seed=0)
    assert res.run.generations == 25 and res.run.termination == "max-generations"
    assert len(res.history.best_fitness) == 26  # generation 0 included


def test_elitism_keeps_best_fitness_monotone(seed_problems):
    res = solve(seed_problems["puma-path1"], make_config("paper", max_generations=40, population=100),
                seed=2)
    f = res.history.best_fitness
    assert np.all(np.diff(f) >= -1e-15)


def test_paper_preset_runs_as_printed(seed_problems):
    cfg = make_config("paper", max_generations=30, population=60)
    assert cfg.operators.mutation_amplitude == "range" and cfg.islands.niches == 1 and cfg.operators.p_ci == 0.9
    res = solve(seed_problems["2r-path2"], cfg, seed=0)
    assert res.polish_enabled is False and res.selected.polish is None


def test_interrupt_returns_the_best_so_far(seed_problems):
    calls = []

    def progress(gen, best):
        calls.append(gen)
        if gen == 5:
            raise KeyboardInterrupt

    # without continuation seeding, which would put it on the path before generation 5
    cfg = make_config("default", population=50, max_generations=100, continuation_share=0.0)
    run = CGA(seed_problems["2r-path1"], cfg, np.random.default_rng(0), progress=progress).run()
    assert run.termination == "interrupted" and run.generations == 5
    assert run.population_best.joint_path.shape == (2, 100)


def test_unreachable_path_is_a_failure():
    sc = parse_scenario({"robot": "planar-2r", "task": ["x", "y"],
                         "path": {"points": [[2.0, 0.0], [2.0, 0.5]], "samples": 20}})
    res = solve(sc.compile(), sc.config("default", max_generations=40), seed=0)
    assert not res.success and res.selected.criteria.max_deviation_m > 0.5


def test_custom_chain_with_tool_solves():
    # a 3R planar arm in modified D-H with a tool offset, tracking x, y: redundant, one obstacle
    sc = parse_scenario({
        "robot": {"dh": "modified", "links": [
            {"a": 0.0, "limits": [-170, 170]}, {"a": 0.4, "limits": [-150, 150]},
            {"a": 0.3, "limits": [-150, 150]}], "tool": [0.2, 0, 0], "link_radius": 0.02},
        "task": ["x", "y"],
        "path": {"points": [[0.5, 0.3, 0.0], [0.6, -0.1, 0.0]], "samples": 30},
        "obstacles": [{"center": [0.2, 0.6, 0.0], "radius": 0.05}],
    })
    prob = sc.compile()
    res = solve(prob, sc.config("default", max_generations=600), seed=0)
    assert res.success
    assert res.selected.criteria.max_deviation_m <= 1e-6 and res.selected.criteria.collisions == 0
