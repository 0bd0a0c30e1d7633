"""The fused breeding kernel against the numpy chain of the same operators, on the same draws."""

import numpy as np
import pytest

from cgaplan.cga import make_config
from cgaplan.cga.breed import breed_fused, breed_params, breed_reference, draw_breeding

VARIANTS = [
    {},  # the default preset
    {"mutation_amplitude": "range", "mutation_coupled": False, "mutation_centre": "uniform",
     "mutation_sigma_min": 1.0, "mutation_sigma_log": False, "knotwise_rate": 0.0, "repair": "clip"},
    {"mutation_amplitude": "log-uniform", "mutation_coupled": True, "knotwise_rate": 1.0},
    {"mutation_amplitude": "deviation", "mutation_coupled": False, "mutation_centre": "deviation",
     "repair": "rescale", "p_mi": 0.5, "p_mj": 0.5, "p_ci": 0.5, "p_cj": 0.5},
]


@pytest.mark.parametrize("over", VARIANTS)
@pytest.mark.parametrize("m", [1, 3, 6])
def test_fused_equals_reference(over, m):
    rng = np.random.default_rng(m)
    n_p, n_k = 40, 37
    limits = np.column_stack([np.full(m, -2.0), np.full(m, 2.5)])
    pop = rng.uniform(-2.0, 2.5, size=(n_p, m, n_k))
    # close pairs too, so the knot-wise crossover mixes some knots
    pop[n_p // 2:] = pop[: n_p // 2] + rng.normal(scale=0.01, size=(n_p // 2, m, n_k))
    dev = rng.random((n_p, n_k)) * 0.1
    cfg = make_config("default", **over)
    n_pairs, n_c = 25, 47
    pa = rng.integers(0, n_p, n_pairs)
    pb = (pa + n_p // 2) % n_p
    take = np.stack([np.arange(n_pairs), -1 - np.arange(n_pairs)], axis=1).ravel()[:n_c]
    draws = draw_breeding(rng, n_pairs, n_c, m, n_k, cfg.operators, n_k / 6)
    params = breed_params(cfg.operators, n_k / 6, 0.9)
    err = dev + rng.random((n_p, n_k)) * 0.05 * (rng.random((n_p, n_k)) < 0.2)
    ref = breed_reference(pop, dev, err, pa, pb, take, draws, params, limits)
    fast = breed_fused(pop, dev, err, pa, pb, take, draws, params, limits)
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-12)
    assert np.all(fast >= limits[:, :1] - 1e-15) and np.all(fast <= limits[:, 1:] + 1e-15)


def test_numpy_and_numba_runs_agree(seed_problems):
    from cgaplan.cga import CGA
    prob = seed_problems["2r-path2"]
    a = CGA(prob, make_config("default", population=60, max_generations=15, early_stop=False, kernel="numba"),
            np.random.default_rng(0)).run()
    b = CGA(prob, make_config("default", population=60, max_generations=15, early_stop=False, kernel="numpy"),
            np.random.default_rng(0)).run()
    np.testing.assert_allclose(a.history.best_fitness, b.history.best_fitness, rtol=1e-9)


def test_jump_counts_fused_equals_reference(rng):
    from cgaplan.objective.continuity import jump_counts, jump_counts_fused
    pop = np.cumsum(rng.normal(scale=0.3, size=(50, 3, 40)), axis=2)
    for step in (0.1, 0.5, 1.0):
        np.testing.assert_array_equal(jump_counts_fused(pop, step), jump_counts(pop, step))


def test_extend_branch_regrows_a_bad_tail():
    from cgaplan.cga.breed import extend_branch
    n_k = 20
    line = np.linspace(0.0, 1.9, n_k)
    kid = np.stack([line, -line])[None].copy()
    kid[0, :, 15:] = 5.0  # the tail fell into another basin
    err = np.zeros((1, n_k))
    err[0, 15:] = 1.0
    out = extend_branch(kid.copy(), err, np.array([0]), np.array([0.9]))
    np.testing.assert_allclose(out[0, 0], line, atol=1e-12)
    np.testing.assert_allclose(out[0, 1], -line, atol=1e-12)


def test_fused_breeding_does_not_depend_on_thread_count():
    import numba
    rng = np.random.default_rng(7)
    m, n_k, n_p = 3, 50, 60
    limits = np.column_stack([np.full(m, -2.0), np.full(m, 2.0)])
    pop = rng.uniform(-2.0, 2.0, size=(n_p, m, n_k))
    dev = rng.random((n_p, n_k))
    cfg = make_config("default")
    pa, pb = rng.integers(0, n_p, 40), rng.integers(0, n_p, 40)
    take = np.stack([np.arange(40), -1 - np.arange(40)], axis=1).ravel()
    draws = draw_breeding(rng, 40, 80, m, n_k, cfg.operators, n_k / 6)
    params = breed_params(cfg.operators, n_k / 6, 0.9)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = breed_fused(pop, dev, dev, pa, pb, take, draws, params, limits)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = breed_fused(pop, dev, dev, pa, pb, take, draws, params, limits)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(one, many)


@pytest.mark.parametrize("n_k", [100, 1000])
@pytest.mark.parametrize("sigma", [1.0, 7.3, "max"])
def test_fused_crossover_weights_stay_near_eq_24_on_long_curves(n_k, sigma):
    # the kernel's eq. 24 is a recurrence from knot to knot, re-anchored by an exact exp
    rng = np.random.default_rng(n_k)
    m, n_p, n_pairs = 3, 20, 12
    limits = np.column_stack([np.full(m, -2.0), np.full(m, 2.5)])
    pop = rng.uniform(-2.0, 2.5, size=(n_p, m, n_k))
    dev = rng.random((n_p, n_k))
    cfg = make_config("default", knotwise_rate=0.0, p_ci=1.0, p_cj=1.0, p_mi=0.0)
    pa, pb = rng.integers(0, n_p, n_pairs), rng.integers(0, n_p, n_pairs)
    take = np.stack([np.arange(n_pairs), -1 - np.arange(n_pairs)], axis=1).ravel()
    draws = draw_breeding(rng, n_pairs, 2 * n_pairs, m, n_k, cfg.operators, n_k / 6)
    s = np.full((n_pairs, m), n_k / 6 if sigma == "max" else sigma)
    draws = draws._replace(c_sigma=s)
    params = breed_params(cfg.operators, n_k / 6, 0.9)
    ref = breed_reference(pop, dev, dev, pa, pb, take, draws, params, limits)
    fast = breed_fused(pop, dev, dev, pa, pb, take, draws, params, limits)
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-12)
    # and the weights themselves, through a pair of parents 0 and 1 on every joint
    from cgaplan.cga import operators as op
    zero, one = np.zeros((1, m, n_k)), np.ones((1, m, n_k))
    w = breed_fused(np.concatenate([one, zero]), dev[:2], dev[:2], np.zeros(n_pairs, int), np.ones(n_pairs, int),
                    np.arange(n_pairs), draws, params._replace(repair=0), limits)
    np.testing.assert_allclose(w, op.tanh_weights(draws.c_mu, s, n_k), rtol=0, atol=4e-15)


@pytest.mark.parametrize("n_k", [100, 1000])
@pytest.mark.parametrize("amplitude", ["range", "deviation"])
def test_fused_mutation_bumps_stay_near_eq_26_on_long_curves(n_k, amplitude):
    # the kernel's eq. 26 is a recurrence from knot to knot, re-anchored by exact exps
    rng = np.random.default_rng(n_k + 1)
    m, n_p, n_pairs = 3, 20, 30
    limits = np.column_stack([np.full(m, -20.0), np.full(m, 20.0)])
    pop = rng.uniform(-2.0, 2.5, size=(n_p, m, n_k))
    dev = rng.random((n_p, n_k))
    cfg = make_config("default", p_ci=0.0, knotwise_rate=0.0, p_mi=1.0, p_mj=1.0, mutation_sigma_min=0.3,
                      mutation_amplitude=amplitude, mutation_coupled=amplitude == "deviation")
    pa, pb = rng.integers(0, n_p, n_pairs), rng.integers(0, n_p, n_pairs)
    take = np.stack([np.arange(n_pairs), -1 - np.arange(n_pairs)], axis=1).ravel()
    draws = draw_breeding(rng, n_pairs, 2 * n_pairs, m, n_k, cfg.operators, n_k / 6)
    params = breed_params(cfg.operators, n_k / 6, 0.9)
    ref = breed_reference(pop, dev, dev, pa, pb, take, draws, params, limits)
    fast = breed_fused(pop, dev, dev, pa, pb, take, draws, params, limits)
    assert np.abs(ref - np.concatenate([pop[pa], pop[pb][::-1]])[take]).max() > 0.1  # the bumps moved them
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-12)


@pytest.mark.parametrize("m", [1, 2, 6])
def test_knotwise_elites_fused_equals_the_operator(m):
    """The compiled knot-wise elites are :func:`operators.knotwise_elite` of each pool, to the bit:
    pools of uneven sizes, in a shuffled ranking, members near and far from the best, knots
    closer than eps to an obstacle, ties in E(i) (the first of equals wins)."""
    from cgaplan.cga import operators as op
    from cgaplan.cga.breed import knotwise_elites_fused
    rng = np.random.default_rng(m)
    n_p, n_k, eps = 60, 41, 0.02
    pop = rng.normal(scale=0.5, size=(n_p, m, n_k))
    pop[1::2] = pop[::2] + rng.normal(scale=0.01, size=(n_p // 2, m, n_k))  # near pairs: swaps happen
    dev = rng.random((n_p, n_k)) * 0.01
    dev[rng.random((n_p, n_k)) < 0.1] = 0.005  # ties
    clearance = rng.uniform(-0.01, 0.1, size=(n_p, n_k))
    ranked = rng.permutation(n_p)
    firsts, sizes = np.array([0, 7, 20, 21]), np.array([7, 13, 1, 30])
    rows = np.array([3, 0, 5, 2])
    for radius in (0.005, 0.05, 10.0):
        out = np.full((6, m, n_k), np.nan)
        knotwise_elites_fused(pop, dev, clearance, ranked, firsts, sizes, eps, radius, out, rows)
        for b in range(len(firsts)):
            q = ranked[firsts[b]:firsts[b] + sizes[b]]
            ref = op.knotwise_elite(pop[q], dev[q], clearance[q], eps, radius)
            np.testing.assert_array_equal(out[rows[b]], ref)
        assert np.isnan(out[[1, 4]]).all()  # no other row written


def test_extend_branch_flags_the_children_a_repair_must_see():
    """``outside`` marks exactly the picks with an angle outside the limits (or a NaN) after the
    extension, so that repairing only those is repairing them all (the repairs leave the others'
    bits as they are)."""
    from cgaplan.cga import operators as op
    from cgaplan.cga.breed import extend_branch
    rng = np.random.default_rng(3)
    n_p, m, n_k = 40, 3, 30
    limits = np.column_stack([np.full(m, -1.0), np.full(m, 1.2)])
    kids = np.cumsum(rng.normal(scale=0.08, size=(n_p, m, n_k)), axis=2)
    kids[8, 1, 4] = np.nan  # a picked row
    err = rng.random((n_p, n_k)) * (rng.random((n_p, n_k)) < 0.3)
    picks, u = np.arange(0, n_p, 2), rng.random(n_p // 2)
    outside = np.zeros(len(picks), dtype=bool)
    got = extend_branch(kids.copy(), err, picks, u, limits=limits, outside=outside)
    np.testing.assert_array_equal(got, extend_branch(kids.copy(), err, picks, u))  # the extension itself unchanged
    rows = got[picks]
    want = np.isnan(rows).any(axis=(1, 2)) | (rows < limits[:, :1]).any(axis=(1, 2)) | \
        (rows > limits[:, 1:]).any(axis=(1, 2))
    np.testing.assert_array_equal(outside, want)
    assert 0 < want.sum() < len(picks)
    for repair in ("clip", "rescale"):
        whole = op.REPAIRS[repair](rows, limits)
        some = rows.copy()
        some[outside] = op.REPAIRS[repair](rows[outside], limits)
        np.testing.assert_array_equal(some, whole)
