"""The stopping rules of §5, each on hand-made states."""

import numpy as np
import pytest

from cgaplan.cga.archive import Archive, Candidate
from cgaplan.cga.config import TerminationConfig
from cgaplan.cga.state import SearchState, Trace
from cgaplan.cga.termination import (AnyOf, MaxGenerations, SeedsSettled, Stall, TargetFitness,
                                     ToleranceExplored, safer_pending, stopping_rules)


def leader(max_deviation, dmin_all, n_col=0, jumps=0, fitness=0.5):
    return {"fitness": fitness, "max_deviation": max_deviation, "dmin_all": dmin_all, "n_col": n_col,
            "jumps": jumps}


def state(generation=0, best_fitness=(0.5,), best_so_far=(0.5,), solutions=(), leaders=(),
          fresh_retired=0):
    """A state with only what the stopping rules read; ``solutions`` are value dicts."""
    archive = Archive(0.3, np.arange(2), solutions=tuple(
        Candidate(np.zeros((1, 2)), v, 0, "solution") for v in solutions))
    return SearchState(generation=generation, population=np.zeros((1, 1, 2)), evaluation=None, islands=(),
                       leaders=tuple(range(len(leaders))), leader_values=tuple(leaders), archive=archive,
                       best_fitness=Trace.of(best_fitness), best_so_far=Trace.of(best_so_far),
                       fresh_retired=fresh_retired)


def test_max_generations_counts_generations_bred():
    rule = MaxGenerations(10)
    assert not rule.done(state(generation=9)) and rule.done(state(generation=10))
    assert rule.name == "max-generations"


def test_target_fitness_reads_this_generations_best():
    rule = TargetFitness(0.99)
    assert not rule.done(state(best_fitness=(0.995, 0.989)))  # the last generation's, not the best ever
    assert rule.done(state(best_fitness=(0.5, 0.99)))


def test_stall_compares_the_best_so_far_a_window_apart():
    rule = Stall(window=3, threshold=0.01, needs_solution=False)
    # 0.608 - 0.5 = 0.108 gained in the last 3 generations: still improving
    assert not rule.done(state(generation=3, best_so_far=(0.5, 0.6, 0.605, 0.608)))
    # 0.609 - 0.6 = 0.009 < 0.01
    assert rule.done(state(generation=4, best_so_far=(0.5, 0.6, 0.605, 0.609, 0.609)))
    # before a full window nothing is judged
    assert not rule.done(state(generation=2, best_so_far=(0.5, 0.5, 0.5)))


def test_stall_of_islands_waits_for_a_solution():
    rule = Stall(window=1, threshold=0.01, needs_solution=True)
    flat = dict(generation=1, best_so_far=(0.5, 0.5))
    assert not rule.done(state(**flat))
    assert rule.done(state(**flat, solutions=[leader(0.0005, 0.1)]))


def test_tolerance_needs_a_solution_and_a_full_round_of_fresh_islands():
    rule = ToleranceExplored(tolerance_m=0.001, watch_m=0.05, needs_clearance=True, explore_rounds=2)
    sol = leader(0.0005, 0.1)
    assert not rule.done(state(fresh_retired=5))
    assert not rule.done(state(solutions=[sol], fresh_retired=1))
    assert rule.done(state(solutions=[sol], fresh_retired=2))
    assert ToleranceExplored(0.001, 0.05, True, explore_rounds=0).done(state(solutions=[sol]))


@pytest.mark.parametrize("other, pending", [
    (leader(0.01, 0.2), True),  # 1 cm off the path (< 5 cm), 0.2 m clear against 0.1 m: may be safer
    (leader(0.01, 0.05), False),  # not clearer than the solution
    (leader(0.06, 0.2), False),  # beyond the watch
    (leader(0.0005, 0.2), False),  # a solution itself (its copy is in the archive)
    (leader(0.0005, 0.2, n_col=1), True),  # on the path but colliding: not a solution yet
    (leader(0.0005, 0.2, jumps=1), True),  # on the path with a jump: not a solution yet
])
def test_a_safer_leader_near_the_path_keeps_the_run_going(other, pending):
    s = state(solutions=[leader(0.0005, 0.1)], leaders=[leader(0.0005, 0.1), other], fresh_retired=1)
    assert safer_pending(s, 0.001, 0.05, True) is pending
    assert ToleranceExplored(0.001, 0.05, True, explore_rounds=1).done(s) is not pending


def test_the_papers_criterion_ignores_collisions_in_the_watch_too():
    s = state(solutions=[leader(0.0005, 0.1)], leaders=[leader(0.0005, 0.2, n_col=1)])
    assert safer_pending(s, 0.001, 0.05, True) and not safer_pending(s, 0.001, 0.05, False)


def test_any_of_names_the_first_rule_done_in_order():
    s = state(generation=10, best_fitness=(1.0,))
    assert AnyOf((TargetFitness(0.99), MaxGenerations(10))).reason(s) == "target-fitness"
    assert AnyOf((MaxGenerations(10), TargetFitness(0.99))).reason(s) == "max-generations"
    none = AnyOf((MaxGenerations(11), TargetFitness(1.5)))
    assert none.reason(s) is None and not none.done(s)


def test_configured_rules_and_their_order():
    rules = stopping_rules(TerminationConfig(), 0.001, 0.05, explore_rounds=4, stall_needs_solution=True)
    assert [r.name for r in rules.rules] == ["tolerance", "target-fitness", "max-generations", "stall"]
    tol, _, limit, stall = rules.rules
    assert tol == ToleranceExplored(0.001, 0.05, True, 4)
    assert limit == MaxGenerations(10000) and stall == Stall(1000, 0.01, True)


def test_without_early_stop_only_the_generation_limit_stops():
    rules = stopping_rules(TerminationConfig(early_stop=False, max_generations=20), 0.001, 0.05, 0, False)
    s = state(generation=19, best_fitness=(1.0,), solutions=[leader(0.0, 0.1)])
    assert rules.reason(s) is None
    assert rules.reason(state(generation=20)) == "max-generations"


def test_seeds_settled_needs_a_solution_and_a_settled_best():
    rule = SeedsSettled(window=2, threshold=0.01)
    far, sol = leader(0.06, 0.1), leader(0.0005, 0.1)
    settled = dict(generation=3, best_so_far=(0.5, 0.9, 0.905, 0.909))
    # a leader far from the path does not hold the run: the stage needs seeds, not every island home
    assert rule.done(state(**settled, solutions=[sol], leaders=[sol, far]))
    assert rule.name == "seeds-settled"
    assert not rule.done(state(**settled, leaders=[sol, far]))  # no solution yet
    # 0.92 - 0.9 = 0.02 gained in the last 2 generations: still improving
    assert not rule.done(state(generation=3, best_so_far=(0.5, 0.9, 0.91, 0.92), solutions=[sol], leaders=[sol]))
    assert not rule.done(state(generation=1, best_so_far=(0.9, 0.9), solutions=[sol], leaders=[sol]))


def test_only_a_redundant_task_has_the_settled_seeds_rule_last():
    cfg = TerminationConfig()
    rules = stopping_rules(cfg, 0.001, 0.05, explore_rounds=4, stall_needs_solution=True, redundant=True)
    assert [r.name for r in rules.rules] == ["tolerance", "target-fitness", "max-generations", "stall",
                                             "seeds-settled"]
    assert rules.rules[-1] == SeedsSettled(cfg.seeds_settled_window, cfg.stall_threshold)
    off = stopping_rules(TerminationConfig(early_stop=False), 0.001, 0.05, 4, True, redundant=True)
    assert [r.name for r in off.rules] == ["max-generations"]
