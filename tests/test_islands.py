"""Islands: layout, anchors far from what is known, and the recycling of merged, done and stale islands."""

import numpy as np
import pytest

from cgaplan.cga import CGA, make_config
from cgaplan.cga.archive import Archive, Candidate
from cgaplan.cga.islands import ANCHOR_CANDIDATES, anchored, layout, progressed, retirement, review
from cgaplan.cga.offspring import make_breeder
from cgaplan.cga.state import Island, SearchState, Trace


def curve(*levels, n_k=5):
    return np.repeat(np.array(levels, dtype=float)[:, None], n_k, axis=1)


@pytest.mark.parametrize("population, niches", [(300, 4), (41, 3), (7, 5), (9, 1)])
def test_layout_splits_the_population_into_near_equal_shares(population, niches):
    isl = layout(population, niches)
    sizes = [i.size for i in isl]
    assert len(isl) == (1 if niches == 1 else min(niches, population // 2))
    assert isl[0].start == 0 and isl[-1].stop == population
    assert all(a.stop == b.start for a, b in zip(isl, isl[1:]))
    assert min(sizes) >= 2 and max(sizes) - min(sizes) <= 1


class ScriptedRng:
    """Hands out given uniform draws in order; normal draws are zero (no scatter)."""

    def __init__(self, *uniforms):
        self.uniforms = list(uniforms)

    def uniform(self, low, high, size):
        return np.broadcast_to(self.uniforms.pop(0), size).astype(float)

    def normal(self, size):
        return np.zeros(size)


@pytest.mark.parametrize("known_levels, anchor", [
    ((), 3.0),  # nothing known: the first candidate
    ((1.0,), -3.0),  # 4 rad from 1.0, against 2 rad for +3.0
    ((2.5, -2.0), 0.2),  # nearest known 2.2 rad away; 0.6 and -0.2 are 1.9 and 1.8 away
])
def test_an_anchor_is_the_candidate_farthest_from_what_is_known(seed_problems, known_levels, anchor):
    prob = seed_problems["2r-path1"]  # joints within +-pi
    breeder = make_breeder(prob, make_config("default"))
    levels = np.linspace(3.0, -3.0, ANCHOR_CANDIDATES)[:, None]  # 3.0, 2.6, ..., -3.0 on both joints
    # the same start and end: each candidate is a constant curve
    rng = ScriptedRng(levels, levels, 50.0, 5.0)
    known = [np.full((2, prob.n_knots), k) for k in known_levels]
    out = anchored(breeder, rng, 6, known, np.arange(0, prob.n_knots, 9))
    assert out.shape == (6, 2, prob.n_knots)
    np.testing.assert_allclose(out, anchor, atol=1e-12)


def test_progress_is_a_one_percent_fall_of_the_leaders_cost():
    isl = Island(0, 4, 0, best_cost=1.0, last_progress=2)
    assert progressed(isl, 1 / 1.995, 9) == isl  # cost 0.995: less than a 1 % fall
    better = progressed(isl, 1 / 1.9, 9)  # cost 0.9
    assert better.last_progress == 9 and better.best_cost == pytest.approx(0.9)
    assert progressed(Island(0, 4, 0), 0.01, 3).last_progress == 3  # any first cost is progress


def test_retirement_reasons():
    assert retirement(Island(0, 2, 0, within_since=1), True, 2, 10) == "merged"
    assert retirement(Island(0, 2, 0, within_since=1, last_progress=0), False, 10, 10) is None  # done at 11
    assert retirement(Island(0, 2, 0, within_since=1), False, 11, 10) == "done"
    assert retirement(Island(0, 2, 0, last_progress=4), False, 13, 10) is None
    assert retirement(Island(0, 2, 0, last_progress=4), False, 14, 10) == "stale"


def test_review_recycles_merged_done_and_stale_islands_fittest_first():
    levels = [(2.1, 2.0), (0.0, 0.0), (0.2, 0.0), (2.0, 2.0), (-2.0, -2.0)]
    fitness = [0.95, 0.9, 0.8, 0.7, 0.6]
    pop = np.zeros((10, 2, 5))
    for i, lv in enumerate(levels):
        pop[2 * i] = curve(*lv)  # each island's leader first
    islands = (
        Island(0, 2, 0),  # near island 3's solution: merged, fittest as it is
        Island(2, 4, 0, last_progress=4),  # kept
        Island(4, 6, 0),  # 0.1 rad from island 1, which is fitter: merged
        Island(6, 8, 0, within_since=0, solution=0),  # its own solution since generation 0: done at 5
        Island(8, 10, 0, best_cost=0.5, last_progress=0),  # cost 1/0.6 - 1 = 0.67: stale
    )
    archive = Archive(0.3, np.arange(5), solutions=(Candidate(curve(2.0, 2.0), {"fitness": 0.7}, 0, "solution"),))
    vals = tuple({"fitness": f} for f in fitness)
    state = SearchState(5, pop, None, islands, (0, 2, 4, 6, 8), vals, archive, Trace.of([0.95]), Trace.of([0.95]))
    rev = review(state, patience=5)
    assert list(rev.retired.items()) == [(0, "merged"), (2, "merged"), (3, "done"), (4, "stale")]
    assert rev.islands[1].last_progress == 5 and rev.islands[1].best_cost == pytest.approx(1 / 0.9 - 1)
    (stale,) = rev.archive.retired
    assert stale.found_generation == 5 and stale.values == {"fitness": 0.6}
    np.testing.assert_array_equal(stale.joint_path, curve(-2.0, -2.0))
    assert rev.archive.solutions == archive.solutions  # the done island's solution stays


@pytest.fixture
def started(seed_problems):
    def make(patience):
        # no continuation seeding: these follow islands that have not found the path yet
        cfg = make_config("default", population=40, niches=4, niche_patience=patience, continuation_share=0.0)
        cga = CGA(seed_problems["2r-path1"], cfg, np.random.default_rng(3))
        return cga.strategy, cga.strategy.start()
    return make


def test_kept_islands_breed_with_their_elites_first(started):
    strategy, s0 = started(100)
    s1 = strategy.step(s0)
    assert s1.generation == 1 and s1.fresh_retired == 0 and not s1.archive.retired
    assert [(i.start, i.stop, i.born) for i in s1.islands] == [(i.start, i.stop, i.born) for i in s0.islands]
    for isl, k in zip(s0.islands, s0.leaders):
        np.testing.assert_array_equal(s1.population[isl.start], s0.population[k])
    # elitism: no island's leader gets worse
    assert all(b["fitness"] >= a["fitness"] for a, b in zip(s0.leader_values, s1.leader_values))


def test_every_stale_island_is_archived_and_reborn_fresh(started):
    strategy, s0 = started(0)  # no patience: every island is stale at once
    assert not s0.archive.solutions
    s1 = strategy.step(s0)
    assert all((i.born, i.last_progress) == (1, 1) for i in s1.islands)
    assert s1.fresh_retired == 4 and len(s1.archive.retired) == 4
    assert {c.found_generation for c in s1.archive.retired} == {0}
    # new individuals everywhere: no leader of generation 0 survives
    for k in s0.leaders:
        assert not np.any(np.all(s1.population == s0.population[k], axis=(1, 2)))
