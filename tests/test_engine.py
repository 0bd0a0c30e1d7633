"""The CGA engine: the same seed gives the run the engine gave before its split, bit for bit;
its parts (offspring of blocks, single population, recorder, result, Ctrl-C) on small cases."""

import doctest
import hashlib
import importlib
import json

import numpy as np
import pytest

from cgaplan.cga import CGA, make_config
from cgaplan.cga.archive import Archive, Candidate
from cgaplan.cga.engine import result
from cgaplan.cga.offspring import child_order, first_parents, make_breeder
from cgaplan.cga.recorder import Recorder
from cgaplan.cga.single import SinglePopulation
from cgaplan.cga.state import Island, SearchState, Trace, settle
from cgaplan.objective.reference import Evaluation

# Fingerprints of runs of the engine as it was before it was split into strategies,
# stopping rules, archive and recorder (commit d9ea363), on this checkout's objective.
# (The numpy case was taken again with the old engine after the numpy FK began walking the
# general chain, which moved its results by about 1e-16; the compiled kernel did not move.
# The compiled cases were taken again when the breeding kernel's eq. 24 and 26 became
# recurrences, a few ulp off the tanh and the exp, which a run's selection soon turns into
# another run; single-target moved to the first seed whose run still ends on the target fitness.)
# Together they go through extinction and immigration, both initialisations and
# repairs, islands merged, done and stale, every stopping rule, both kernels.
FINGERPRINTS = {
    "paper-extinction": ("2r-path1", "paper", dict(population=40, max_generations=40, immigration_window=4,
                                                   immigration_threshold=1.0, stall_window=15), 0,
                         "stall", 37, "4e7de55cb8fb3a44"),
    "paper-mixed-clip": ("puma-path1", "paper", dict(population=30, max_generations=12, init="mixed",
                                                     repair="clip", immigration_window=5,
                                                     immigration_threshold=1.0), 3,
                         "max-generations", 12, "9e0751244ec7306c"),
    "single-tolerance": ("puma-path1", "default", dict(population=80, max_generations=200, niches=1,
                                                       immigration_window=10, immigration_threshold=0.5), 0,
                         "tolerance", 127, "82b5ea2f07f9e3f1"),
    "single-target": ("2r-path2", "default", dict(population=80, max_generations=300, niches=1,
                                                  target_fitness=0.99), 8,
                      "target-fitness", 57, "ea87276200cb0e48"),
    "islands-tolerance": ("2r-path2", "default", dict(population=100, max_generations=300, niche_patience=8), 0,
                          "tolerance", 134, "47d885db3cb0afa2"),
    "islands-stall": ("2r-path1", "default", dict(population=100, max_generations=300, niche_patience=6,
                                                  stall_window=40), 1,
                      "stall", 155, "eb781d3e1291223c"),
    "islands-numpy-differential": ("puma-path2", "default", dict(population=40, max_generations=25, niches=3,
                                                                 niche_patience=3, differential_rate=0.3,
                                                                 kernel="numpy"), 1,
                                   "max-generations", 25, "78ea3467cc6432f2"),
    "islands-three-solutions": ("puma-path2", "default", dict(population=100, max_generations=300,
                                                              niche_patience=10), 0,
                                "max-generations", 300, "892df0c49a75d396"),
    "no-early-stop": ("2r-path1", "default", dict(population=30, max_generations=20, early_stop=False,
                                                  knotwise_elite=False), 5,
                      "max-generations", 20, "2e8406532b803462"),
}


def fingerprint(run) -> str:
    """A hash of everything a run returns but its wall time."""
    h = hashlib.sha256()
    hist = run.history
    for series in (hist.best_fitness, hist.best_max_deviation, hist.best_dmin_all, hist.n_niches):
        h.update(np.asarray(series, dtype=float).tobytes())
    h.update(np.asarray(hist.knot_angles).tobytes())
    for c in run.candidates + [run.population_best]:
        h.update(np.ascontiguousarray(c.joint_path).tobytes())
        h.update(json.dumps([c.values, c.found_generation, c.origin], sort_keys=True).encode())
    h.update(json.dumps([run.termination, run.generations]).encode())
    return h.hexdigest()[:16]


@pytest.mark.parametrize("name", FINGERPRINTS)
def test_same_seed_same_run_as_before_the_split(seed_problems, name):
    case, preset, over, seed, termination, generations, expected = FINGERPRINTS[name]
    # the engine before the split had no continuation seeding: with its share at 0 the runs
    # must hold bit for bit (the seeding draws nothing from the generator, so it adds no draws)
    config = make_config(preset, **over, continuation_share=0.0)
    run = CGA(seed_problems[case], config, np.random.default_rng(seed)).run()
    assert (run.termination, run.generations) == (termination, generations)
    assert fingerprint(run) == expected


@pytest.mark.parametrize("module", ["archive", "engine", "islands", "offspring", "recorder", "single", "state",
                                    "termination"])
def test_worked_examples(module):
    mod = importlib.import_module(f"cgaplan.cga.{module}")
    assert doctest.testmod(mod).failed == 0


def test_child_order_and_first_parents_follow_the_breeding_code():
    rng = np.random.default_rng(0)
    pairs, children = [3, 1, 4], [5, 2, 8]  # odd, even and full blocks
    take = child_order(pairs, children)
    assert take.tolist() == [0, -1, 1, -2, 2, 3, -4, 4, -5, 5, -6, 6, -7, 7, -8]
    pa, pb = rng.integers(0, 50, 8), rng.integers(50, 100, 8)
    err = rng.random((100, 3))
    # how breed_reference pairs each child with its first parent's error
    np.testing.assert_array_equal(err[first_parents(pa, pb, take)],
                                  np.concatenate([err[pa], err[pb][::-1]])[take])


@pytest.fixture
def small(seed_problems):
    prob = seed_problems["2r-path1"]
    cfg = make_config("paper", population=21, max_generations=5)
    return prob, cfg


def test_each_block_keeps_its_elites_best_first(small):
    prob, cfg = small
    breeder = make_breeder(prob, cfg)
    cga = CGA(prob, cfg, np.random.default_rng(0))
    s = cga.strategy.start()
    new = np.full_like(s.population, np.nan)
    breeder.next_blocks(np.random.default_rng(1), s.population, s.evaluation, [(0, 10), (10, 21)], new)
    f = s.evaluation.fitness
    for start, stop in [(0, 10), (10, 21)]:  # 10 % elites: 1 of each block
        np.testing.assert_array_equal(new[start], s.population[start + np.argmax(f[start:stop])])
    assert not np.isnan(new).any()
    lim = prob.limits
    assert np.all((new >= lim[:, :1] - 1e-12) & (new <= lim[:, 1:] + 1e-12))


def test_extinction_keeps_the_best_then_immigrants_then_mutants(small):
    prob, cfg = small
    strategy = CGA(prob, cfg, np.random.default_rng(0)).strategy
    assert isinstance(strategy, SinglePopulation)
    best = np.tile(np.linspace(-0.5, 0.5, prob.n_knots), (2, 1))  # each joint spans 1 rad
    out = strategy.extinction(best, np.zeros(prob.n_knots))
    assert out.shape == (21, 2, prob.n_knots)
    np.testing.assert_array_equal(out[0], best)
    # 20 new: 10 immigrants with free end points, then 10 copies of the best, each
    # mutated by bumps no taller than its joints' range (eq. 25, as printed)
    gap = np.abs(out[1:] - best).max(axis=(1, 2))
    assert np.all(gap[10:] <= 1.0) and np.all(gap[10:] > 0)
    assert np.sum(gap[:10] > 1.0) >= 5


def state_of(pop, fitness, islands, archive=None, generation=0):
    """A settled state of a hand-made population: the leaders from ``fitness`` alone."""
    leaders = tuple(i.start + int(np.argmax(fitness[i.start:i.stop])) for i in islands)
    vals = tuple({"fitness": float(fitness[k]), "max_deviation": 1.0 - fitness[k], "dmin_all": 0.1}
                 for k in leaders)
    return SearchState(generation, pop, None, tuple(islands), leaders, vals,
                       archive or Archive(0.3, np.arange(3)), Trace.of([max(fitness)]), Trace.of([max(fitness)]))


def test_recorder_follows_the_populations_best():
    pop = np.arange(4 * 2 * 3, dtype=float).reshape(4, 2, 3)
    s = state_of(pop, np.array([0.1, 0.4, 0.7, 0.2]), [Island(0, 2, 0), Island(2, 4, 0)], generation=7)
    calls = []
    rec = Recorder(3, lambda gen, best: calls.append((gen, best["fitness"])))
    rec.record(s)
    h = rec.history
    assert h.knots == (0, 1, 2) and h.best_fitness == [0.7] and h.n_niches == [2]
    assert h.best_max_deviation == [pytest.approx(0.3)] and h.best_dmin_all == [0.1]
    np.testing.assert_array_equal(h.knot_angles[0], pop[2].T)  # (knots, M)
    assert calls == [(7, 0.7)]


def test_result_lists_solutions_then_islands_without_one_then_the_archive():
    pop = np.arange(6 * 1 * 3, dtype=float).reshape(6, 1, 3)
    sol = Candidate(pop[0].copy(), {"fitness": 0.5}, 2, "solution")
    gave_up = Candidate(pop[5].copy(), {"fitness": 0.1}, 3, "archive")
    arch = Archive(0.3, np.arange(3), solutions=(sol,), retired=(gave_up,))
    islands = [Island(0, 2, 0, solution=0), Island(2, 4, 0), Island(4, 6, 0)]
    s = state_of(pop, np.array([0.9, 0.1, 0.3, 0.4, 0.2, 0.6]), islands, arch, generation=9)
    run = result(s, "stall", Recorder(3).history, 1.5)
    assert [c.origin for c in run.candidates] == ["solution", "island", "island", "archive"]
    assert [c.found_generation for c in run.candidates] == [2, 9, 9, 3]
    np.testing.assert_array_equal(run.candidates[1].joint_path, pop[3])
    # the best alive is reported even when it is an island's solution
    assert run.population_best.values["fitness"] == 0.9
    assert (run.termination, run.generations, run.wall_time_s) == ("stall", 9, 1.5)


def test_ctrl_c_during_a_generation_returns_the_last_evaluated_one(small):
    prob, cfg = small
    calls = []
    inner = CGA(prob, cfg, np.random.default_rng(0)).strategy.evaluate

    def evaluate(pop):
        calls.append(pop.copy())
        if len(calls) == 4:  # generation 3 being evaluated
            raise KeyboardInterrupt
        return inner(pop)

    run = CGA(prob, make_config("paper", population=21, max_generations=50), np.random.default_rng(0),
              evaluate=evaluate).run()
    assert run.termination == "interrupted" and run.generations == 2
    assert len(run.history.best_fitness) == 3
    ev = inner(calls[2])
    np.testing.assert_array_equal(run.population_best.joint_path, calls[2][np.argmax(ev.fitness)])
    assert run.population_best.values["fitness"] == run.history.best_fitness[-1]


def evaluation(fitness, max_deviation, n_col=None):
    """An Evaluation of a hand-made population: the given values, the rest zero."""
    n = len(fitness)
    zeros = np.zeros(n)
    return Evaluation(fitness=np.asarray(fitness, float), total_deviation=zeros,
                      max_deviation=np.asarray(max_deviation),
                      penalty=zeros, dmin_all=zeros + 0.1, dmin_point=zeros.astype(int),
                      n_col=np.zeros(n, int) if n_col is None else np.asarray(n_col), dcentre_all=zeros,
                      dcentre_point=zeros.astype(int), point_deviation=np.zeros((n, 3)),
                      knot_clearance=np.zeros((n, 3)), jumps=np.zeros(n, int))


def test_discovery_offers_each_islands_leader_that_is_a_solution():
    pop = np.zeros((8, 1, 3))
    pop[2:4] = 0.1  # island 1: 0.1 rad from island 0's solution
    pop[4:6] = 2.0
    pop[6:8] = -2.0
    arch = Archive(0.3, np.arange(3), solutions=(Candidate(np.zeros((1, 3)), {"fitness": 0.1}, 1, "solution"),
                                                 Candidate(np.full((1, 3), 2.0), {"fitness": 0.5}, 2, "solution")),
                   last_new=2)
    islands = [Island(0, 2, 0), Island(2, 4, 0), Island(4, 6, 0, within_since=2, solution=1),
               Island(6, 8, 0, within_since=3, solution=None)]
    # leaders 0, 2, 4, 6: the first three on the path, the last 1 cm off it
    ev = evaluation([0.9, 0.1, 0.8, 0.1, 0.7, 0.1, 0.6, 0.1], [0.0005, 1, 0.0005, 1, 0.0005, 1, 0.01, 1])
    s = settle(4, pop, ev, islands, arch, None, 3, 0.001, True)
    a, b, c, d = s.islands
    assert (a.within_since, a.solution) == (4, None)  # a copy of solution 0 found by another island
    assert (b.within_since, b.solution) == (4, None)  # within the radius of solution 0
    assert (c.within_since, c.solution) == (2, 1)  # its own solution, updated
    assert (d.within_since, d.solution) == (None, None)
    assert s.archive.solutions[1].values["fitness"] == 0.7 and s.archive.solutions[1].found_generation == 2
    assert len(s.archive.solutions) == 2 and s.fresh_retired == 3  # nothing new: the count goes on


def test_a_new_solution_restarts_the_count_and_raises_the_best_so_far():
    pop = np.zeros((4, 1, 3))
    pop[2:] = 2.0
    arch = Archive(0.3, np.arange(3), solutions=(Candidate(np.full((1, 3), -2.0), {"fitness": 0.95}, 1,
                                                           "solution"),))
    before = settle(0, pop, evaluation([0.4, 0.1, 0.3, 0.1], [1.0] * 4), [Island(0, 2, 0), Island(2, 4, 0)],
                    arch, None, 2, 0.001, True)
    # the population's best is 0.4, the best so far the solution of an island since retired
    assert (before.best_fitness[-1], before.best_so_far[-1], before.fresh_retired) == (0.4, 0.95, 2)
    s = settle(1, pop, evaluation([0.6, 0.1, 0.3, 0.1], [0.0005, 1, 1, 1]), before.islands, before.archive,
               before, 2, 0.001, True)
    assert s.archive.last_new == 1 and s.fresh_retired == 0 and len(s.archive.solutions) == 2
    assert [s.best_fitness[i] for i in (0, 1)] == [0.4, 0.6] and s.best_so_far[-1] == 0.95


def test_population_buffers_hand_out_only_arrays_no_one_holds():
    from cgaplan.cga.state import PopulationBuffers
    buffers, pop = PopulationBuffers(), np.zeros((4, 2, 3))
    a, b = buffers.like(pop), buffers.like(pop)
    first, second = id(a), id(b)
    view = a[0]
    del a
    held = id(buffers.like(pop)) == first  # a's memory is still held by its view
    del view
    again = id(buffers.like(pop)) == first  # and now by no one: handed out again
    assert (first != second, held, again) == (True, False, True)
    assert buffers.like(np.zeros((2, 2, 3))).shape == (2, 2, 3)
