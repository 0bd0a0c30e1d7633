"""Our forward kinematics (eq. 12) against an independent oracle, roboticstoolbox's ``fkine``,
and the closed-form IK branches of the built-ins round-tripped through our FK.

A fixed row is, for the oracle, a revolute joint held at its fixed angle; our tool
point is expressed in the last frame, which is roboticstoolbox's ``tool``.
"""

from __future__ import annotations

import numpy as np
import pytest

from cgaplan.analysis.ik import branch_paths, ik_2r, ik_puma_wrist
from cgaplan.model.kinematics import chain_points, end_effector
from cgaplan.model.robot import DHRow, Robot, planar_2r, puma560

rtb = pytest.importorskip("roboticstoolbox")
SE3 = pytest.importorskip("spatialmath").SE3

TOL = 1e-12  # metres


def oracle(robot: Robot):
    make = rtb.RevoluteMDH if robot.convention == "modified" else rtb.RevoluteDH
    links = [make(a=r.a, alpha=r.alpha, d=r.d, offset=r.offset if r.is_joint else 0.0)
             for r in robot.rows]
    return rtb.DHRobot(links, base=SE3(*robot.base), tool=SE3(*robot.tool))


def full_q(robot: Robot, q: np.ndarray) -> np.ndarray:
    """The oracle's joint vector: our joints in order, fixed rows at their angle."""
    out, k = [], 0
    for r in robot.rows:
        if r.is_joint:
            out.append(q[k])
            k += 1
        else:
            out.append(r.fixed)
    return np.array(out)


def random_robot(rng: np.random.Generator, convention: str) -> Robot:
    rows = []
    for _ in range(int(rng.integers(1, 7))):
        a = 0.0 if rng.random() < 0.3 else float(rng.uniform(-0.6, 0.6))
        d = 0.0 if rng.random() < 0.3 else float(rng.uniform(-0.4, 0.4))
        alpha = float(rng.uniform(-np.pi, np.pi))
        if rng.random() < 0.25:
            rows.append(DHRow(alpha=alpha, a=a, d=d, fixed=float(rng.uniform(-np.pi, np.pi))))
        else:
            rows.append(DHRow(alpha=alpha, a=a, d=d, offset=float(rng.uniform(-np.pi, np.pi))))
    if not any(r.is_joint for r in rows):
        rows.append(DHRow(a=0.3, alpha=0.2))
    tool = tuple(rng.uniform(-0.2, 0.2, 3)) if rng.random() < 0.6 else (0.0, 0.0, 0.0)
    base = tuple(rng.uniform(-0.5, 0.5, 3)) if rng.random() < 0.6 else (0.0, 0.0, 0.0)
    return Robot("random", tuple(rows), convention, tool=tool, base=base)


def check_against_oracle(robot: Robot, qs: np.ndarray) -> None:
    ref = oracle(robot)
    ours = chain_points(robot, qs)  # one vectorised call for all configurations
    tips = end_effector(robot, qs)
    n_frames = len(robot.link_frames)
    for q, pts, tip in zip(qs, ours, tips):
        qq = full_q(robot, q)
        frames = ref.fkine_all(qq)  # base frame, then one per row (no tool)
        want = np.array([frames[j].t for j in robot.link_frames])
        np.testing.assert_allclose(pts[:n_frames], want, rtol=0, atol=TOL)
        want_tip = ref.fkine(qq).t  # last frame origin moved by the tool
        np.testing.assert_allclose(tip, want_tip, rtol=0, atol=TOL)
        np.testing.assert_allclose(pts[-1], want_tip, rtol=0, atol=TOL)


@pytest.mark.parametrize("convention", ["standard", "modified"])
@pytest.mark.parametrize("seed", range(8))
def test_random_chains_match_roboticstoolbox(convention, seed):
    rng = np.random.default_rng(100 * seed + len(convention))
    robot = random_robot(rng, convention)
    check_against_oracle(robot, rng.uniform(-2 * np.pi, 2 * np.pi, (12, robot.n_joints)))


@pytest.mark.parametrize("make", [planar_2r, puma560])
def test_builtins_match_roboticstoolbox(make):
    robot = make()
    rng = np.random.default_rng(21)
    lim = robot.limits
    check_against_oracle(robot, rng.uniform(lim[:, 0], lim[:, 1], (40, robot.n_joints)))


def test_2r_branches_round_trip(seed_problems):
    robot = planar_2r()
    rng = np.random.default_rng(23)
    q = rng.uniform(-np.pi, np.pi, (200, 2))
    p = end_effector(robot, q)
    for elbow in (+1, -1):
        t1, t2 = ik_2r(p[:, 0], p[:, 1], 0.5, 0.5, elbow)
        back = end_effector(robot, np.column_stack([t1, t2]))
        np.testing.assert_allclose(back, p, atol=1e-9)
    for name in ("2r-path1", "2r-path2"):
        prob = seed_problems[name]
        for _, raw in branch_paths(prob.robot, prob.desired):
            back = end_effector(prob.robot, raw.T)
            np.testing.assert_allclose(back[:, :2], prob.desired[:, :2], atol=1e-9)


def test_puma_branches_round_trip(seed_problems):
    robot = puma560()
    r = robot.rows
    a2, d3, a3, d4 = r[2].a, r[2].d, r[3].a, r[3].d
    rng = np.random.default_rng(24)
    q = rng.uniform(-np.pi, np.pi, (200, 3))
    p = end_effector(robot, q)
    hits = np.zeros(len(q), dtype=bool)
    for sh in (+1, -1):
        for el in (+1, -1):
            sol = ik_puma_wrist(p, a2, a3, d3, d4, sh, el)
            ok = np.all(np.isfinite(sol), axis=1)
            np.testing.assert_allclose(end_effector(robot, sol[ok]), p[ok], atol=1e-9)
            same = np.all(np.abs(np.angle(np.exp(1j * (sol - q)))) < 1e-7, axis=1)
            hits |= same
    assert hits.all()  # the configuration we started from is one of the four branches
    for name in ("puma-path1", "puma-path2"):
        prob = seed_problems[name]
        for _, raw in branch_paths(prob.robot, prob.desired):
            back = end_effector(prob.robot, raw.T)
            np.testing.assert_allclose(back, prob.desired, atol=1e-9)
