"""Eq. 13-19 by hand, and the numpy reference on a hand-worked 2R configuration."""

import numpy as np
import pytest

from cgaplan.objective.reference import evaluate, fitness, penalty, point_deviation, total_deviation
from cgaplan.model.problem import PenaltyWeights, Problem
from cgaplan.model.robot import planar_2r


def test_eq13_is_l1_over_tracked_coordinates():
    e = point_deviation(np.array([[0.1, 0.2], [0.0, 0.0]]), np.array([[0.13, 0.16], [0.0, 0.0]]))
    np.testing.assert_allclose(e, [0.07, 0.0])
    assert total_deviation(e) == pytest.approx(0.07)  # eq. 14


def test_penalty_cases_eq16_to_19():
    w = PenaltyWeights()
    assert w.p_min + w.w_dmin + w.w_nc == pytest.approx(1.0)  # eq. 19
    assert penalty(0.010, 0, 100, 0.01) == 0.0  # D_minAll >= eps: no penalty
    assert penalty(0.0099999, 0, 100, 0.01) == pytest.approx(0.2, abs=1e-4)  # just under eps: P_min
    assert penalty(0.0, 100, 100, 0.01) == pytest.approx(1.0)  # every point collides, touching: P = 1
    assert penalty(0.004, 10, 100, 0.01) == pytest.approx(0.2 + 0.3 * 0.6 + 0.5 * 0.1)


def test_fitness_eq15():
    assert fitness(0.0, 0.0) == 1.0
    assert fitness(1.0, 1.0) == pytest.approx(1 / 3)


def test_hand_worked_2r_population():
    # theta = (0, 90 deg): elbow at (0.5, 0), tip at (0.5, 0.5)
    robot = planar_2r()
    desired = np.array([[0.5, 0.5, 0.0], [0.5, 0.5, 0.0]])
    obstacle = [[0.5, 0.2, 0.0]]  # 0.2 m from the second link's line x = 0.5
    prob = Problem("hand", robot, desired, (0, 1), obstacle, [0.05])
    q = np.array([[[0.0, 0.0], [np.pi / 2, np.pi / 2 + 0.1]]])  # knot 2 has elbow off by 0.1 rad
    ev = evaluate(prob, q)
    # knot 2: tip = (0.5 + 0.5 cos(1.6708), 0.5 sin(1.6708))
    tip2 = np.array([0.5 + 0.5 * np.cos(np.pi / 2 + 0.1), 0.5 * np.sin(np.pi / 2 + 0.1)])
    e2 = np.abs(tip2 - [0.5, 0.5]).sum()
    np.testing.assert_allclose(ev.point_deviation[0], [0.0, e2], atol=1e-15)
    # knot 1: the obstacle centre lies on link 2 (x = 0.5, 0 <= y <= 0.5): D_min = 0 - 0.05
    assert ev.knot_clearance[0, 0] == pytest.approx(-0.05)
    # knot 2: link 2 leans by 0.1 rad; the centre is 0.2 sin(0.1) from its line
    assert ev.knot_clearance[0, 1] == pytest.approx(0.2 * np.sin(0.1) - 0.05)
    assert ev.n_col[0] == 2
    assert ev.dmin_all[0] == pytest.approx(-0.05) and ev.dmin_point[0] == 0
    p = 0.2 + 0.3 * (0.01 + 0.05) / 0.01 + 0.5 * 2 / 2
    assert ev.penalty[0] == pytest.approx(p)
    assert ev.fitness[0] == pytest.approx(1 / (1 + e2 + p))


def test_no_obstacles_means_no_penalty():
    prob = Problem("free", planar_2r(), np.zeros((3, 3)), (0, 1), np.zeros((0, 3)), [])
    ev = evaluate(prob, np.zeros((2, 2, 3)))
    assert np.all(ev.penalty == 0.0) and np.all(np.isinf(ev.dmin_all))
