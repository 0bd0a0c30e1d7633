"""Closed-form branches: the paper's Tables 1-2 (centre distances, digest item 3) and IK round trips."""

import numpy as np
import pytest

from cgaplan.analysis.branches import branch_table
from cgaplan.analysis.ik import fit_limits
from cgaplan.model.kinematics import end_effector


def by_label(rows):
    return {r.label: r for r in rows}


def test_table1_2r_path1(seed_problems):
    rows = by_label(branch_table(seed_problems["2r-path1"]))
    safe, other = rows["elbow-up"], rows["elbow-down"]
    # Table 1: 0.3624 m at point 7 (a distance to the obstacle centres); the other branch collides
    assert safe.criteria.dmin_all_center_m == pytest.approx(0.3624, abs=5e-5)
    assert safe.criteria.dmin_all_center_knot + 1 == 7
    assert safe.criteria.collision_free and safe.joint_limit_feasible and safe.safest
    assert not other.criteria.collision_free
    # eq. 10 is smaller by the nearest obstacle's radius (5 cm)
    assert safe.criteria.dmin_all_m == pytest.approx(safe.criteria.dmin_all_center_m - 0.05, abs=1e-12)


def test_table2_2r_path2(seed_problems):
    rows = by_label(branch_table(seed_problems["2r-path2"]))
    first, second = rows["elbow-up"].criteria, rows["elbow-down"].criteria
    assert first.dmin_all_center_m == pytest.approx(0.4123, abs=5e-5)
    assert first.dmin_all_center_knot + 1 == 100
    assert second.dmin_all_center_m == pytest.approx(0.2679, abs=5e-5)
    assert second.dmin_all_center_knot + 1 == 1
    assert rows["elbow-up"].safest and not rows["elbow-down"].safest
    assert first.collision_free and second.collision_free


def test_puma_joint_ranges_match_the_papers_solution_3(seed_problems):
    # §5.2.1: solution 3 spans [12, 47], [-75, -48], [10, 63] degrees
    rows = by_label(branch_table(seed_problems["puma-path1"]))
    rng = rows["right-arm/elbow-up"].joint_range_deg
    np.testing.assert_allclose(rng, [[12, 47], [-75, -48], [10, 63]], atol=1.6)
    # two branches are feasible on path 1 and two are not
    assert sum(r.joint_limit_feasible for r in rows.values()) == 2


def test_every_branch_round_trips_through_fk(seed_problems):
    for name, prob in seed_problems.items():
        for r in branch_table(prob):
            tip = end_effector(prob.robot, r.joint_path_rad)[:, list(prob.task)]  # (N_k, M) in, knot by knot
            np.testing.assert_allclose(tip, prob.desired_task, atol=1e-12, err_msg=f"{name} {r.label}")


def test_fit_limits_uses_the_in_limit_representative():
    # a curve crossing 180 deg is feasible in a [-45, 225] deg window (digest item 7)
    c = np.deg2rad([170.0, 179.0, -179.0, -170.0])
    out = fit_limits(c, np.deg2rad(-45), np.deg2rad(225))
    np.testing.assert_allclose(np.rad2deg(out), [170, 179, 181, 190])
    assert fit_limits(c, -np.pi, np.pi) is None
