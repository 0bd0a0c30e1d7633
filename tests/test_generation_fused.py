"""The fused generation (one ranking, one draw of the parents, one kernel call) against the chain of
selection, breeding kernel and numpy operators it replaces: the same next population to the bit,
the generator left in the same state, whatever the blocks, the operators or the thread count."""

import dataclasses

import numba
import numpy as np
import pytest

from cgaplan.cga import make_config
from cgaplan.cga import operators as op
from cgaplan.cga.breed import draw_breeding
from cgaplan.cga.offspring import block_layout, make_breeder
from cgaplan.objective.kernel import FastEvaluator

BLOCKS = [
    [(0, 48)],
    [(0, 12), (12, 24), (24, 36), (36, 48)],
    [(12, 24), (36, 48)],  # islands retired this generation are not bred
    [(0, 1), (1, 3), (3, 30), (30, 48)],  # a block of one (its elite only) and one of two
]
VARIANTS = [
    {},  # the default preset: deviation-guided coupled mutation, knot-wise crossover and elite, extension
    {"extend_rate": 0.6, "repair": "clip"},
    {"knotwise_elite": False, "extend_rate": 0.0, "knotwise_rate": 1.0},
    {"mutation_amplitude": "range", "mutation_coupled": False, "mutation_centre": "uniform",
     "mutation_sigma_log": False, "knotwise_rate": 0.0, "elite_fraction": 0.3, "selection_ratio": 1.0},
    {"mutation_amplitude": "log-uniform", "p_mi": 0.5, "p_ci": 0.5, "selection_ratio": 0.05},
]


def _case(problem, over, n_p=48, seed=0):
    cfg = make_config("default", population=n_p, **over)
    rng = np.random.default_rng(seed)
    breeder = make_breeder(problem, cfg)
    pop = breeder.immigrants(rng, n_p)
    # some curves beyond the limits, so that every repair has work, and equal fitnesses (ties)
    pop[::7] *= 1.3
    # near copies, so that knot-wise crossover and elite find members within their radius
    pop[1::2] = pop[::2] + rng.normal(scale=0.01, size=pop[1::2].shape)
    ev = FastEvaluator(problem)(breeder.hold_start(pop) if problem.start is not None else pop)
    ev.fitness[5:9] = ev.fitness[4]
    # knots closer to an obstacle than the safety distance, for the error mutation aims at and the elite
    near = rng.random(ev.knot_clearance.shape) < 0.3
    ev.knot_clearance[near] = problem.safety_distance * rng.uniform(-1.0, 1.0, near.sum())
    return breeder, pop, ev


def _both(breeder, pop, ev, blocks, seed=1):
    fused, chain = np.full_like(pop, np.nan), np.full_like(pop, np.nan)
    r1, r2 = np.random.default_rng(seed), np.random.default_rng(seed)
    breeder.next_blocks_fused(r1, pop, ev, blocks, fused)
    breeder.next_blocks_chain(r2, pop, ev, blocks, chain)
    return fused, chain, r1, r2


@pytest.mark.parametrize("over", VARIANTS)
@pytest.mark.parametrize("case", ["2r-path1", "puma-path2"])
def test_fused_generation_is_the_chains_to_the_bit(seed_problems, case, over):
    breeder, pop, ev = _case(seed_problems[case], over)
    assert breeder.fuses
    for blocks in BLOCKS:
        fused, chain, r1, r2 = _both(breeder, pop, ev, blocks)
        bred = np.concatenate([np.arange(a, b) for a, b in blocks])
        assert not np.isnan(fused[bred]).any()
        assert np.array_equal(fused[bred], chain[bred])
        assert np.isnan(fused[np.setdiff1d(np.arange(len(pop)), bred)]).all()  # nothing else written
        assert np.array_equal(r1.random(4), r2.random(4))  # the same draws, in the same order


def test_fused_generation_with_a_start_pose(seed_problems):
    problem = dataclasses.replace(seed_problems["puma-path1"], start=(0.3, -0.2, 0.4))
    for over in ({}, {"extend_rate": 0.8}):
        breeder, pop, ev = _case(problem, over)
        pop = breeder.hold_start(pop)
        for blocks in BLOCKS[:2]:
            fused, chain, r1, r2 = _both(breeder, pop, ev, blocks)
            assert np.array_equal(fused, chain)
            assert np.array_equal(fused[:, :, 0], np.broadcast_to(problem.start, (len(pop), 3)))
            assert np.array_equal(r1.random(4), r2.random(4))


def test_fused_generation_does_not_depend_on_the_thread_count(seed_problems):
    breeder, pop, ev = _case(seed_problems["puma-path2"], {"extend_rate": 0.5}, n_p=120)
    before = numba.get_num_threads()
    outs = []
    try:
        for n in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(n)
            out = np.empty_like(pop)
            breeder.next_blocks_fused(np.random.default_rng(3), pop, ev, [(0, 30), (30, 60), (60, 120)], out)
            outs.append(out)
    finally:
        numba.set_num_threads(before)
    for o in outs[1:]:
        assert np.array_equal(o, outs[0])


def test_the_differential_bump_and_the_numpy_kernel_take_the_chain(seed_problems):
    prob = seed_problems["2r-path1"]
    assert not make_breeder(prob, make_config("default", differential_rate=0.3)).fuses
    assert not make_breeder(prob, make_config("default", kernel="numpy")).fuses
    assert make_breeder(prob, make_config("default")).fuses


def test_one_draw_of_all_breeding_uniforms_is_the_operators_draws():
    m, n_k, n_pairs, n_c = 3, 30, 7, 13
    for over in ({}, {"mutation_coupled": False}):
        ops = make_config("default", **over).operators
        a, b = np.random.default_rng(4), np.random.default_rng(4)
        draws = draw_breeding(a, n_pairs, n_c, m, n_k, ops, 5.0)
        mu, sigma, crossed = op.draw_crossover(b, n_pairs, m, n_k, ops.p_ci, ops.p_cj, 5.0)
        knotwise = b.random(n_pairs) < ops.knotwise_rate
        mutation = op.draw_mutation(b, n_c, m, ops.mutation_coupled)
        for got, want in [(draws.c_mu, mu), (draws.c_sigma, sigma), (draws.crossed, crossed),
                          (draws.knotwise, knotwise)] + [(getattr(draws, k), v) for k, v in mutation.items()]:
            assert got.shape == want.shape and np.array_equal(got, want)
        assert a.random() == b.random()


def test_the_layout_follows_select_and_children():
    ops = make_config("default").operators
    lay = block_layout([(0, 20), (20, 21), (21, 40)], ops)
    # 2 elites of 20 and 19, the lone member of the middle block; pools of 10
    assert lay.elite_dst.tolist() == [0, 1, 20, 21, 22]
    assert lay.n_pairs == 9 + 9 and lay.n_children == 18 + 17
    assert lay.draw_runs == ((2 * 9 + 2 * 18 + 2 * 9 + 2 * 17, 10),)
    assert block_layout([(0, 20), (20, 30)], ops).draw_runs == ((2 * 9 + 2 * 18, 10), (2 * 5 + 2 * 9, 5))
    # each block's last child slot is its knot-wise elite's row
    assert lay.elite_row.tolist() == [19, 39] and (lay.rows == -1).sum() == 2
    assert sorted(lay.rows[lay.rows >= 0].tolist() + lay.elite_row.tolist()) == list(range(2, 20)) + list(range(23, 40))


@pytest.mark.parametrize("repair", ["clip", "rescale"])
def test_compiled_repair_is_the_numpy_repair_to_the_bit(repair):
    from cgaplan.cga.breed import repair_fused
    rng = np.random.default_rng(11)
    m, n_k = 4, 33
    limits = np.column_stack([np.full(m, -1.0), np.full(m, 2.0)])
    pop = rng.uniform(-1.0, 2.0, (60, m, 1)) + np.cumsum(rng.normal(0, 0.3, (60, m, n_k)), axis=2)
    pop[3, 1] = 5.0  # flat beyond the limit: no span to rescale
    pop[4, 2] = np.linspace(-3.0, 4.0, n_k)  # beyond both limits
    pop[5] = np.clip(pop[5], -1.0, 2.0)  # inside: untouched
    keep = pop.copy()
    got = repair_fused(pop, limits, repair)
    want = op.REPAIRS[repair](pop, limits)
    assert got.tobytes() == np.ascontiguousarray(want).tobytes()
    assert np.array_equal(pop, keep)  # a new array


def test_population_buffers_hand_out_only_arrays_nothing_holds():
    from cgaplan.cga.state import PopulationBuffers
    buf = PopulationBuffers(keep=2)
    like = np.zeros((4, 2, 3))
    a = buf.like(like)
    b = buf.like(like)
    assert a is not b  # a is still held (here)
    view = a[1:]
    del a
    assert buf.like(like) is not view.base  # a view holds its base
    del view
    c = buf.like(like)
    assert c.shape == like.shape and buf.like(like) is not c
    del b, c
    assert buf.like(like).shape == like.shape and buf.like(np.zeros(3)).shape == (3,)


def test_states_a_caller_keeps_are_never_bred_over(seed_problems):
    from cgaplan.cga import CGA
    cfg = make_config("default", population=40, niches=2, max_generations=10, continuation_share=0.0)
    strategy = CGA(seed_problems["2r-path1"], cfg, np.random.default_rng(0)).strategy
    states = [strategy.start()]
    copies = [states[0].population.copy()]
    for _ in range(6):
        states.append(strategy.step(states[-1]))
        copies.append(states[-1].population.copy())
    assert len({id(s.population) for s in states}) == len(states)
    for s, c in zip(states, copies):
        assert np.array_equal(s.population, c)
