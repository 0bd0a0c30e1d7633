"""Eq. 1-10, checked against hand-worked cases."""

import numpy as np
import pytest

from cgaplan.model.geometry import centre_distance, closest_parameter, cylisphere_sphere_distance


def test_perpendicular_foot_inside_segment():
    # P1 = origin, P2 = (4, 0, 0), P3 = (1, 3, 0): foot at (1, 0, 0), t = 1/4, D_m = 3
    assert closest_parameter([0, 0, 0], [4, 0, 0], [1, 3, 0]) == pytest.approx(0.25)
    assert centre_distance([0, 0, 0], [4, 0, 0], [1, 3, 0]) == pytest.approx(3.0)


def test_clamped_to_end_points():
    # eq. 6: t1 < 0 gives t = 0 (P4 = P1); t1 > 1 gives t = 1 (P4 = P2)
    assert closest_parameter([0, 0, 0], [1, 0, 0], [-2, 1, 0]) == 0.0
    assert centre_distance([0, 0, 0], [1, 0, 0], [-3, 4, 0]) == pytest.approx(5.0)
    assert closest_parameter([0, 0, 0], [1, 0, 0], [3, 1, 0]) == 1.0
    assert centre_distance([0, 0, 0], [1, 0, 0], [4, 0, 4]) == pytest.approx(5.0)


def test_skew_3d_case_by_hand():
    # P1 = (1, 1, 1), P2 = (1, 1, 5), P3 = (4, 5, 3): t1 = 2/4, P4 = (1, 1, 3), D_m = 5
    assert closest_parameter([1, 1, 1], [1, 1, 5], [4, 5, 3]) == pytest.approx(0.5)
    assert centre_distance([1, 1, 1], [1, 1, 5], [4, 5, 3]) == pytest.approx(5.0)


def test_eq10_subtracts_both_radii_and_goes_negative_on_overlap():
    assert cylisphere_sphere_distance([0, 0, 0], [4, 0, 0], 0.5, [1, 3, 0], 1.0) == pytest.approx(1.5)
    assert cylisphere_sphere_distance([0, 0, 0], [4, 0, 0], 0.5, [1, 1, 0], 1.0) == pytest.approx(-0.5)


def test_degenerate_segment_is_a_sphere():
    assert centre_distance([1, 2, 3], [1, 2, 3], [1, 2, 6]) == pytest.approx(3.0)


def test_broadcasts_over_batches():
    p1 = np.zeros((5, 3))
    p2 = np.tile([2.0, 0, 0], (5, 1))
    c = np.column_stack([np.linspace(0, 2, 5), np.ones(5), np.zeros(5)])
    np.testing.assert_allclose(centre_distance(p1, p2, c), np.ones(5))
