"""The fused kernel against the numpy reference (eq. 1–19) on random chains, paths and obstacles.

Floats must agree to 1e-12 (relative where values are large), integers exactly,
and the kernel must give bit-identical results whatever the thread count.
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np
import pytest

from cgaplan.objective import kernel
from cgaplan.objective.kernel import FastEvaluator, set_threads
from cgaplan.model.kinematics import population_points, tool_frame
from cgaplan.model.task import rotation_from_vector
from cgaplan.objective.reference import evaluate
from cgaplan.model.problem import OrientationTask, PenaltyWeights, Problem
from cgaplan.model.robot import (ChainPoint, DHRow, Link, Robot, SerialChain, matrix4, planar_2r,
                                 pose_matrix, puma560)

FLOAT_FIELDS = ("fitness", "total_deviation", "max_deviation", "penalty", "dmin_all",
                "dcentre_all", "point_deviation", "knot_clearance", "orientation_error", "max_orientation_error")
INT_FIELDS = ("dmin_point", "n_col", "dcentre_point")


def random_robot(rng: np.random.Generator) -> Robot:
    """Any chain the scenario format allows: either convention, fixed rows, offsets, tool, base."""
    n_rows = int(rng.integers(1, 8))
    rows = []
    for _ in range(n_rows):
        a = 0.0 if rng.random() < 0.3 else float(rng.uniform(-0.5, 0.5))
        d = 0.0 if rng.random() < 0.4 else float(rng.uniform(-0.4, 0.4))
        alpha = float(rng.choice([0.0, np.pi / 2, -np.pi / 2, rng.uniform(-np.pi, np.pi)]))
        if rng.random() < 0.25:
            rows.append(DHRow(alpha=alpha, a=a, d=d, fixed=float(rng.uniform(-np.pi, np.pi))))
        else:
            lo = float(rng.uniform(-3.5, 0.0))
            rows.append(DHRow(alpha=alpha, a=a, d=d, offset=float(rng.uniform(-np.pi, np.pi)),
                              limits=(lo, lo + float(rng.uniform(0.5, 6.0)))))
    if all(not r.is_joint for r in rows):
        rows[int(rng.integers(n_rows))] = DHRow(alpha=0.3, a=0.2, d=0.1)
    tool = tuple(rng.uniform(-0.2, 0.2, 3)) if rng.random() < 0.5 else (0.0, 0.0, 0.0)
    base = tuple(rng.uniform(-0.3, 0.3, 3)) if rng.random() < 0.5 else (0.0, 0.0, 0.0)
    probe = Robot("probe", tuple(rows), str(rng.choice(["standard", "modified"])), tool=tool, base=base)
    radius = (tuple(rng.uniform(0.0, 0.05, probe.n_links)) if rng.random() < 0.5
              else (float(rng.uniform(0.0, 0.05)),))
    return Robot("random", probe.rows, probe.convention, link_radius=radius, tool=tool, base=base)


def random_chain_robot(rng: np.random.Generator) -> Robot:
    """A general chain: random rigid constants and tool, points on any frames (in chain order),
    links between any two points (spheres included)."""
    m = int(rng.integers(1, 7))

    def rigid():
        return matrix4(pose_matrix(rng.uniform(-0.3, 0.3, 3), rng.uniform(-np.pi, np.pi, 3)))

    n_pts = int(rng.integers(1, 10))
    points = tuple(ChainPoint(int(j), tuple(rng.uniform(-0.3, 0.3, 3)))
                   for j in np.sort(rng.integers(0, m + 1, n_pts)))
    # each link from its point on the earlier frame, as builders make them: a segment clamped at
    # its P2 end recomputes it as P1 + (P2 - P1), which rounds differently from knot to knot,
    # so a fixed P2 would make near-ties over knots that the two sides may break differently
    ends = np.sort(rng.integers(0, n_pts, (int(rng.integers(0, 8)), 2)), axis=1)
    links = tuple(Link(int(a), int(b), float(rng.uniform(0, 0.05))) for a, b in ends)
    lo = rng.uniform(-3.5, 0.0, m)
    chain = SerialChain(constants=tuple(rigid() for _ in range(m + 1)),
                        limits_rad=tuple(zip(lo, lo + rng.uniform(0.5, 6.0, m))),
                        points=points, links=links, offsets_rad=tuple(rng.uniform(-np.pi, np.pi, m)),
                        tool=rigid())
    return Robot("chain", given_chain=chain)


def random_case(rng: np.random.Generator, robot: Robot | None = None, n_obs: int | None = None,
                n_k: int | None = None, n_p: int | None = None):
    """A random problem and population; obstacles sit on the chain so some knots collide."""
    robot = random_robot(rng) if robot is None else robot
    m = robot.n_joints
    n_k = int(rng.choice([1, 2, 7, 100, 129, 300])) if n_k is None else n_k
    n_p = int(rng.integers(1, 23)) if n_p is None else n_p
    pop = rng.uniform(-4.0, 4.0, (n_p, m, 1)) + np.cumsum(rng.normal(0, 0.05, (n_p, m, n_k)), axis=2)
    n_obs = int(rng.integers(0, 5)) if n_obs is None else n_obs
    pts = population_points(robot, pop).reshape(-1, 3)
    centres = pts[rng.integers(0, len(pts), n_obs)] + rng.normal(0, 0.05, (n_obs, 3))
    radii = rng.uniform(0.0, 0.15, n_obs)
    task = tuple(sorted(rng.choice(3, size=int(rng.integers(1, 4)), replace=False).tolist()))
    desired = pts[rng.integers(0, len(pts), n_k)] + rng.normal(0, 0.1, (n_k, 3))
    problem = Problem("random", robot, desired, task, centres, radii,
                      safety_distance=float(rng.uniform(0.001, 0.05)),
                      penalty=PenaltyWeights(*rng.uniform(0.1, 1.0, 3)))
    return problem, pop


def assert_matches(a, b):
    for f in FLOAT_FIELDS:
        np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=1e-12, atol=1e-12, err_msg=f)
    for f in INT_FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


@pytest.mark.parametrize("seed", range(60))
def test_random_chains_match_reference(seed):
    rng = np.random.default_rng(seed)
    problem, pop = random_case(rng)
    assert_matches(FastEvaluator(problem)(pop), evaluate(problem, pop))


def test_collisions_occur_and_match():
    rng = np.random.default_rng(99)
    total = 0
    for _ in range(10):
        problem, pop = random_case(rng, n_obs=3, n_k=100, n_p=16)
        ev = FastEvaluator(problem)(pop)
        assert_matches(ev, evaluate(problem, pop))
        total += int(ev.n_col.sum())
        assert np.all(ev.fitness > 0) and np.all(ev.fitness <= 1)
    assert total > 0  # the obstacles really overlap links somewhere


@pytest.mark.parametrize("make", [planar_2r, puma560])
def test_builtins_with_radii_match(make, seed_problems):
    rng = np.random.default_rng(7)
    robot = make(link_radius=0.03)
    problem, pop = random_case(rng, robot=robot, n_obs=2, n_k=100, n_p=40)
    assert_matches(FastEvaluator(problem)(pop), evaluate(problem, pop))
    for name, prob in seed_problems.items():
        q = rng.uniform(prob.limits[:, :1], prob.limits[:, 1:], (30, prob.n_joints, prob.n_knots))
        assert_matches(FastEvaluator(prob)(q), evaluate(prob, q))


def test_no_obstacles():
    rng = np.random.default_rng(3)
    problem, pop = random_case(rng, n_obs=0)
    ev = FastEvaluator(problem)(pop)
    assert_matches(ev, evaluate(problem, pop))
    assert np.all(np.isinf(ev.dmin_all)) and np.all(ev.penalty == 0.0) and np.all(ev.n_col == 0)


def test_chain_without_links():
    # every row has a = d = 0 and there is no tool: one chain point, no links, nothing to hit
    robot = Robot("point", (DHRow(alpha=0.4), DHRow(alpha=-1.0, fixed=0.3)), "modified",
                  base=(0.1, 0.2, 0.3))
    rng = np.random.default_rng(4)
    problem, pop = random_case(rng, robot=robot, n_obs=2, n_k=5, n_p=3)
    assert_matches(FastEvaluator(problem)(pop), evaluate(problem, pop))


def test_large_angles_use_the_exact_fallback():
    # beyond the kernel's own reduction range the angles go to libm; offsets zero so both
    # sides round the same angle
    rng = np.random.default_rng(5)
    rows = (DHRow(a=0.4, alpha=0.3, limits=(-1e7, 1e7)), DHRow(a=0.3, d=0.1, limits=(-1e7, 1e7)))
    robot = Robot("wide", rows, "standard")
    problem, pop = random_case(rng, robot=robot, n_obs=1, n_k=50, n_p=5)
    pop = pop + rng.choice([0.0, 3e5, -2e6], size=pop.shape)
    assert_matches(FastEvaluator(problem)(pop), evaluate(problem, pop))


def test_trig_agrees_with_libm():
    rng = np.random.default_rng(6)
    x = np.concatenate([rng.uniform(-10, 10, 4000), rng.uniform(-1e5, 1e5, 4000),
                        np.arange(-64, 65) * (np.pi / 4), [0.0, -0.0, 1e-300, np.pi / 2]])
    out = np.empty((2, kernel.TILE))
    for i0 in range(0, len(x), kernel.TILE):
        nt = min(kernel.TILE, len(x) - i0)
        kernel._trig(x[i0:i0 + nt], 0.0, nt, out, 0)
        np.testing.assert_allclose(out[0, :nt], np.cos(x[i0:i0 + nt]), rtol=0, atol=4e-16)
        np.testing.assert_allclose(out[1, :nt], np.sin(x[i0:i0 + nt]), rtol=0, atol=4e-16)


def assert_same_on_1_and_2_threads(fe, pop):
    """Every output of the kernel is the same, bit for bit, on one thread and on two."""
    before = numba.get_num_threads()
    try:
        set_threads(1)
        one = fe(pop)
        set_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        two = fe(pop)
    finally:
        numba.set_num_threads(before)
    for f in FLOAT_FIELDS + INT_FIELDS:
        assert np.array_equal(getattr(one, f), getattr(two, f)), f


def test_thread_count_does_not_change_results():
    rng = np.random.default_rng(11)
    problem, pop = random_case(rng, robot=puma560(0.02), n_obs=3, n_k=150, n_p=101)
    assert_same_on_1_and_2_threads(FastEvaluator(problem), pop)


def test_input_layout_and_shape_checks():
    rng = np.random.default_rng(12)
    problem, pop = random_case(rng, robot=planar_2r(), n_obs=2, n_k=40, n_p=9)
    fe = FastEvaluator(problem)
    swapped = np.asfortranarray(pop)  # any memory layout is accepted
    assert_matches(fe(swapped), evaluate(problem, pop))
    with pytest.raises(ValueError, match="population"):
        fe(pop[:, :, :-1])


@pytest.mark.parametrize("seed", range(30))
def test_general_chains_match_reference(seed):
    rng = np.random.default_rng(500 + seed)
    problem, pop = random_case(rng, robot=random_chain_robot(rng))
    assert_matches(FastEvaluator(problem)(pop), evaluate(problem, pop))


def test_urdf_robots_match_reference():
    # capsules fitted to collision meshes (irb140) and frame-origin segments (PUMA file)
    pytest.importorskip("yourdfpy")
    rtbdata = pytest.importorskip("rtbdata")
    from pathlib import Path

    from cgaplan.model.urdf import robot_from_urdf

    xacro = Path(rtbdata.__file__).parent / "xacro"
    robots = [robot_from_urdf(xacro / "abb_irb140_description/urdf/irb140.urdf", tip_link="tool0"),
              robot_from_urdf(xacro / "unimation_puma560_description/urdf/puma560_robot.urdf",
                              link_radius=0.05)]
    rng = np.random.default_rng(14)
    for robot in robots:
        problem, pop = random_case(rng, robot=robot, n_obs=4, n_k=129, n_p=9)
        ev = FastEvaluator(problem)(pop)
        assert_matches(ev, evaluate(problem, pop))
        assert ev.n_col.sum() > 0  # obstacles placed on the chain do touch the capsules


def test_compiled_chain_reproduces_fk():
    # the joint-step form C_0 Rz C_1 ... read back by hand is the robot's FK
    rng = np.random.default_rng(13)
    for n in range(30):
        robot = random_robot(rng) if n % 2 else random_chain_robot(rng)
        *_, pt_joint, pt_v, link_ends = kernel.compile_chain(robot)
        ends = [(lk.start, lk.end) for lk in robot.chain.links]
        np.testing.assert_array_equal(link_ends, np.array(ends, dtype=np.int64).reshape(-1, 2))
        q = rng.uniform(-3, 3, robot.n_joints)
        frames = kernel_frames(robot, q)
        pts = [frames[pt_joint[n]][:3, :3] @ pt_v[n] + frames[pt_joint[n]][:3, 3]
               for n in range(len(pt_joint))]
        from cgaplan.model.kinematics import chain_points
        np.testing.assert_allclose(np.array(pts), chain_points(robot, q), atol=1e-13)


# --- tasks that track the tool's orientation ------------------------------------------------
def with_orientation(rng: np.random.Generator, problem: Problem, pop: np.ndarray, kind: str) -> Problem:
    """The problem asked also for a pose or an axis per knot: near the first individual's own
    tool rotations (angles from 0 to beyond a half turn), some knots exactly on them."""
    own = tool_frame(problem.robot, np.swapaxes(pop[0], 0, 1))[:, :3, :3]
    size = rng.choice([0.0, 1e-6, 0.3, 3.0], (problem.n_knots, 1))
    size[0] = 3.0  # at least one large error on every path
    turn = rng.normal(size=(problem.n_knots, 3)) * size
    desired = own @ rotation_from_vector(turn)
    tol = float(rng.uniform(1e-3, 0.1))
    task = (OrientationTask("pose", rotations=desired, tolerance_rad=tol) if kind == "pose"
            else OrientationTask("axis", axes=desired[:, :, 2] * rng.uniform(0.5, 2.0), tolerance_rad=tol))
    return dataclasses.replace(problem, orientation=task, tolerance=float(rng.uniform(1e-4, 1e-2)))


@pytest.mark.parametrize("kind", ["pose", "axis"])
@pytest.mark.parametrize("seed", range(16))
def test_orientation_tasks_match_reference(seed, kind):
    rng = np.random.default_rng(900 + seed)
    robot = random_robot(rng) if seed % 2 else random_chain_robot(rng)
    problem, pop = random_case(rng, robot=robot)
    problem = with_orientation(rng, problem, pop, kind)
    fast, ref = FastEvaluator(problem)(pop), evaluate(problem, pop)
    assert_matches(fast, ref)
    assert fast.orientation_tolerance_rad == ref.orientation_tolerance_rad == problem.orientation.tolerance_rad
    assert ref.max_orientation_error.min() > 1e-3  # the angles are really there


def test_orientation_kernel_on_builtins_and_threads():
    rng = np.random.default_rng(15)
    problem, pop = random_case(rng, robot=puma560(0.02), n_obs=3, n_k=150, n_p=41)
    for kind in ("pose", "axis"):
        prob = with_orientation(rng, problem, pop, kind)
        fe = FastEvaluator(prob)
        assert_matches(fe(pop), evaluate(prob, pop))
        assert_same_on_1_and_2_threads(fe, pop)


def test_compiled_tool_rotation_is_the_tool_frame():
    rng = np.random.default_rng(16)
    for n in range(20):
        robot = random_robot(rng) if n % 2 else random_chain_robot(rng)
        q = rng.uniform(-3, 3, robot.n_joints)
        *_, g_m = kernel_frames(robot, q)
        np.testing.assert_allclose(g_m[:3, :3] @ kernel.compile_tool_rotation(robot).reshape(3, 3),
                                   tool_frame(robot, q)[:3, :3], atol=1e-14)


def kernel_frames(robot: Robot, q: np.ndarray) -> list[np.ndarray]:
    """G_0 .. G_M read back by hand from the compiled joint steps ``C_0 Rz C_1 ...``."""
    k_, c_, *_ = kernel.compile_chain(robot)
    offs = robot.chain.offsets_rad
    frames = [np.eye(4)]
    g = frames[0]
    for k in range(robot.n_joints):
        cst = np.eye(4)
        src = k_ if k == 0 else c_[k]
        cst[:3, :3] = src[:9].reshape(3, 3)
        cst[:3, 3] = src[9:]
        rz = np.eye(4)
        t = q[k] + offs[k]
        rz[:2, :2] = [[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]]
        g = (cst if k == 0 else g @ cst) @ rz
        frames.append(g)
    return frames


def test_frames_times_a_constant_equal_numpys_stacked_product():
    """kinematics._times_constant (one matrix product of all rows) against numpy's stacked
    matmul (one BLAS call per frame), to the bit: continuation's results rest on it."""
    from cgaplan.model.kinematics import _times_constant

    rng = np.random.default_rng(3)
    c = rng.normal(size=(4, 4))
    for shape in [(4, 4), (1, 4, 4), (7, 4, 4), (3, 13, 4, 4), (256, 13, 4, 4)]:
        g = rng.normal(size=shape)
        assert np.array_equal(_times_constant(g, c), g @ c), shape
    # and a whole tool frame the old way, on the PUMA's chain
    robot = puma560()
    chain = robot.chain
    q = rng.uniform(-3, 3, (50, 13, robot.n_joints))
    consts = chain.constants_array()
    g = np.broadcast_to(consts[0], q.shape[:-1] + (4, 4))
    from cgaplan.model.kinematics import rot_z
    for k in range(robot.n_joints):
        if k:
            g = g @ consts[k]
        g = g @ rot_z(q[..., k] + chain.offsets_rad[k])
    assert np.array_equal(tool_frame(robot, q), g @ (consts[-1] @ chain.tool_array()))
