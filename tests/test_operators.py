"""CGA operators: each a pure function of arrays and a Generator."""

import numpy as np
import pytest

from cgaplan.cga import operators as op


def test_init_curves_start_and_end_at_free_end_points(rng):
    lim = np.array([[-1.0, 1.0], [0.0, 2.0]])
    pop = op.random_curves(rng, 40, lim, 50, "tanh")
    assert pop.shape == (40, 2, 50)
    assert np.all(pop >= lim[:, :1] - 1e-12) and np.all(pop <= lim[:, 1:] + 1e-12)
    # tanh curves are monotone between their ends (eq. 21: no overshoot)
    d = np.diff(pop, axis=2)
    assert np.all((d >= -1e-15).all(axis=2) | (d <= 1e-15).all(axis=2))


def test_gaussian_init_overshoots_sometimes(rng):
    lim = np.array([[-1.0, 1.0]])
    pop = op.random_curves(rng, 200, lim, 50, "gaussian")
    ends_lo = np.minimum(pop[:, 0, 0], pop[:, 0, -1])
    assert np.any(pop[:, 0].min(axis=1) < ends_lo - 1e-3)  # eq. 20 can undershoot


def test_crossover_children_are_blends_and_conserve_the_pair(rng):
    a = rng.normal(size=(30, 3, 40))
    b = rng.normal(size=(30, 3, 40))
    c1, c2 = op.crossover(rng, a, b, 1.0, 1.0, 40 / 6)
    np.testing.assert_allclose(c1 + c2, a + b, atol=1e-12)  # eq. 22 + eq. 23
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    assert np.all(c1 >= lo - 1e-12) and np.all(c1 <= hi + 1e-12)
    same1, same2 = op.crossover(rng, a, b, 0.0, 1.0, 40 / 6)
    np.testing.assert_array_equal(same1, a)
    np.testing.assert_array_equal(same2, b)


def test_mutation_probability_zero_is_identity(rng):
    c = rng.normal(size=(10, 2, 30))
    np.testing.assert_array_equal(op.mutate(rng, c, 0.0, 1.0, (1.0, 5.0, False)), c)


def test_mutation_range_rule_bounds_the_bump(rng):
    c = rng.normal(size=(200, 2, 30))
    m = op.mutate(rng, c, 1.0, 1.0, (1.0, 5.0, False), "range")
    rng_h = c.max(axis=2) - c.min(axis=2)
    assert np.all(np.abs(m - c).max(axis=2) <= rng_h + 1e-12)  # |d| M <= range(h)


def test_deviation_scaled_steps_shrink_with_the_deviation(rng):
    c = np.zeros((500, 2, 30))
    small = op.mutate(rng, c, 1.0, 1.0, (1.0, 5.0, False), "deviation", coupled=True,
                      deviation=np.full((500, 30), 1e-4), reach=1.0)
    assert np.abs(small).max() <= 10**0.5 * 1e-4 + 1e-15


def test_knotwise_crossover_takes_the_better_knot(rng):
    a = np.zeros((1, 2, 8))
    b = np.full((1, 2, 8), 0.01)
    dev_a = np.array([[1.0] * 4 + [0.0] * 4])
    dev_b = 1.0 - dev_a
    c1, _ = op.knotwise_crossover(a, b, dev_a, dev_b, radius=0.05)
    # away from the switch the child copies the better parent
    np.testing.assert_allclose(c1[0, :, :3], 0.01)
    np.testing.assert_allclose(c1[0, :, 5:], 0.0)
    far = np.full((1, 2, 8), 1.0)  # another branch: never mixed in
    c1, _ = op.knotwise_crossover(a, far, dev_a, dev_b, radius=0.05)
    np.testing.assert_array_equal(c1, a)


def test_knotwise_elite_prefers_clear_knots():
    pool = np.array([[[0.0, 0.0]], [[0.01, 0.01]]])
    dev = np.array([[0.0, 0.0], [1.0, 1.0]])
    clear = np.array([[0.0, 1.0], [1.0, 1.0]])  # member 0 is too close to an obstacle at knot 0
    out = op.knotwise_elite(pool, dev, clear, eps=0.01, radius=0.05)
    np.testing.assert_allclose(out, [[0.01, 0.0]])


def test_repairs_keep_limits_and_rescale_keeps_shape(rng):
    lim = np.array([[-1.0, 1.0]])
    x = np.linspace(0, 1, 50)
    pop = (2.0 * np.sin(3 * x))[None, None, :]
    for repair in op.REPAIRS.values():
        out = repair(pop, lim)
        assert out.min() >= -1 and out.max() <= 1
    out = op.rescale_to_limits(pop, lim)
    # an affine map of the curve: second differences keep their signs (smoothness kept)
    assert np.all(np.sign(np.diff(out[0, 0], 2)) == np.sign(np.diff(pop[0, 0], 2)))


def test_knot_gap_compares_commanded_angles():
    # pi - 0.1 and -pi + 0.1 are nearly the same pose, but a joint moving between them turns 2pi - 0.2
    gap = op.knot_gap(np.array([[np.pi - 0.1]]), np.array([[-np.pi + 0.1]]))
    assert gap[0] == pytest.approx(2 * np.pi - 0.2)


def test_operators_are_reproducible_from_the_generator():
    a = op.random_curves(np.random.default_rng(5), 10, np.array([[-1.0, 1.0]]), 20)
    b = op.random_curves(np.random.default_rng(5), 10, np.array([[-1.0, 1.0]]), 20)
    np.testing.assert_array_equal(a, b)
