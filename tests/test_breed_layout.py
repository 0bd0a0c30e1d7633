"""The fused breeding works pair by pair: any order of child slots, a pair's child taken twice,
pairs without children, and every thread count give the children the numpy chain gives."""

import numba
import numpy as np
import pytest

from cgaplan.cga import make_config
from cgaplan.cga.breed import breed_fused, breed_params, breed_reference, draw_breeding


@pytest.mark.parametrize("coupled", [True, False])
def test_any_slot_layout_matches_the_reference(coupled):
    rng = np.random.default_rng(5)
    m, n_p, n_k, n_pairs = 4, 30, 41, 12
    limits = np.column_stack([np.full(m, -1.5), np.full(m, 2.0)])
    pop = rng.uniform(-1.5, 2.0, (n_p, m, 1)) + np.cumsum(rng.normal(0, 0.02, (n_p, m, n_k)), axis=2)
    dev = rng.random((n_p, n_k)) * 0.05
    pa = rng.integers(0, n_p, n_pairs)
    pb = rng.integers(0, n_p, n_pairs)
    # shuffled slots, pair 3's first child twice, pairs 7 and 9 without children
    take = np.array([5, -1, 0, -6, 3, 3, -4, 11, -12, 2, -3, 10, -11, 1, 4, -9, 8, -2])
    cfg = make_config("default", mutation_coupled=coupled, knotwise_rate=0.5)
    draws = draw_breeding(rng, n_pairs, len(take), m, n_k, cfg.operators, n_k / 6)
    params = breed_params(cfg.operators, n_k / 6, 0.9)
    ref = breed_reference(pop, dev, dev, pa, pb, take, draws, params, limits)
    before = numba.get_num_threads()
    try:
        outs = []
        for n in sorted({1, min(3, numba.config.NUMBA_NUM_THREADS)}):
            numba.set_num_threads(n)
            outs.append(breed_fused(pop, dev, dev, pa, pb, take, draws, params, limits))
    finally:
        numba.set_num_threads(before)
    np.testing.assert_allclose(outs[0], ref, rtol=0, atol=1e-12)
    for o in outs[1:]:
        assert np.array_equal(o, outs[0])  # the thread count changes nothing, to the bit
