"""Obstacle shapes, meshes and self-collision in the planner: the compiled world, the reference
against hand-worked numbers, the kernel against the reference, the swept check against dense
sampling, the exact mesh check, and the figures and report of a world with every kind."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import trimesh

from cgaplan.model.kinematics import chain_points
from cgaplan.model.mesh import capsule_mesh_distance, load_mesh
from cgaplan.model.problem import MeshObstacle, Problem, self_collision_pairs, world_fields
from cgaplan.model.robot import DHRow, Robot, puma560
from cgaplan.model.shapes import Box, Capsule, Cylinder, Plane, Sphere, rpy_matrix
from cgaplan.objective.kernel import FastEvaluator
from cgaplan.objective.objective import Objective, exact_mesh_clearance
from cgaplan.objective.reference import evaluate, self_clearance, shape_clearance
from cgaplan.objective.sweep import (displacement_bound, link_displacement_bound, pair_displacement_bound,
                                     point_reach_radii, swept_clearance, world_link_clearance)
from test_kernel import FLOAT_FIELDS, random_case, random_chain_robot


def planar_3r(radius_m: float = 0.1) -> Robot:
    """Three unit links in the plane, standard D-H: chain points O0..O3, links on bodies 1, 2, 3."""
    lim = (-math.pi, math.pi)
    return Robot("planar-3r", tuple(DHRow(a=1.0, limits=lim) for _ in range(3)), "standard",
                 link_radius=(radius_m,))


def problem_of(robot: Robot, n_k: int = 3, **world) -> Problem:
    fields = {"obstacle_centres": np.zeros((0, 3)), "obstacle_radii": np.zeros(0), **world}
    return Problem("world", robot, np.zeros((n_k, 3)), (0, 1), **fields)


# --- the compiled world ---------------------------------------------------------------------

def test_pairs_rule_and_allowed_pairs():
    r3 = planar_3r()
    np.testing.assert_array_equal(r3.chain.link_ends, [[0, 1], [1, 2], [2, 3]])
    assert problem_of(r3, self_collision=True).self_pairs.tolist() == [[0, 2]]
    assert problem_of(r3, self_collision=True, allowed_pairs=((2, 0),)).self_pairs.shape == (0, 2)
    assert problem_of(r3).self_pairs.shape == (0, 2)  # off unless asked for
    # the PUMA's two links share the elbow point: nothing to check
    assert problem_of(puma560(), self_collision=True).self_pairs.shape == (0, 2)
    # capsules of one body, and of bodies one joint apart, are exempt; two joints apart they are not
    ends = np.array([[0, 1], [2, 3], [4, 5], [6, 7]])
    joints = np.array([1, 1, 1, 1, 2, 2, 3, 3])
    assert self_collision_pairs(ends, joints).tolist() == [[0, 3], [1, 3]]
    with pytest.raises(ValueError, match="allowed_pairs"):
        problem_of(r3, allowed_pairs=((0, 3),))


def test_world_fields_and_packed_arrays():
    box = Box.from_size([1, 2, 3], [0.2, 0.4, 0.6], (0, 0, 90))
    f = world_fields([Sphere([0, 0, 1], 0.1), box, Plane([0, 0, 0], [0, 0, 1]), Sphere([1, 0, 0], 0.2),
                      Cylinder([0, 0, 0], [1, 0, 0], 0.5, 0.1), Capsule([0, 0, 0], [1, 1, 1], 0.05)])
    pr = problem_of(planar_3r(), **f)
    assert pr.obstacle_radii.tolist() == [0.1, 0.2] and len(pr.shapes) == 4
    assert pr.box_params.shape == (1, 15) and pr.capsule_params.shape == (1, 7)
    assert pr.cylinder_params.shape == (1, 8) and pr.plane_params.shape == (1, 6)
    # half sizes, then the rotation row by row: yaw 90 degrees takes x to y
    np.testing.assert_allclose(pr.box_params[0, :6], [1, 2, 3, 0.1, 0.2, 0.3])
    np.testing.assert_allclose(pr.box_params[0, 6:].reshape(3, 3), [[0, -1, 0], [1, 0, 0], [0, 0, 1]],
                               atol=1e-15)
    with pytest.raises(ValueError, match="spheres go into"):
        problem_of(planar_3r(), shapes=(Sphere([0, 0, 0], 1.0),))


# --- the reference, by hand ---------------------------------------------------------------------

def test_self_clearance_by_hand():
    pr = problem_of(planar_3r(0.1), n_k=2, self_collision=True)
    # folded into a square: links 0 and 2 parallel, 1 m apart, minus both radii
    square = chain_points(pr.robot, np.array([0.0, math.pi / 2, math.pi / 2]))
    assert self_clearance(pr, square).tolist() == pytest.approx([0.8], abs=1e-12)
    # an equilateral triangle: link 2 ends where link 0 starts
    closed = chain_points(pr.robot, np.array([0.0, 2 * math.pi / 3, 2 * math.pi / 3]))
    assert self_clearance(pr, closed).tolist() == pytest.approx([-0.2], abs=1e-12)
    ev = evaluate(pr, np.array([[[0.0, 0.0], [math.pi / 2, 2 * math.pi / 3], [math.pi / 2, 2 * math.pi / 3]]]))
    assert ev.knot_clearance[0].tolist() == pytest.approx([0.8, -0.2], abs=1e-12)
    assert ev.n_col.tolist() == [1] and ev.dmin_point.tolist() == [1]
    assert np.isinf(ev.dcentre_all[0])  # no sphere: the centre distance is not defined


def test_shapes_by_hand():
    # straight 3R arm along x from the origin to (3, 0, 0), radius 0.1
    floor = Plane([0, 0, -0.5], [0, 0, 1])
    wall = Box([4.0, 0, 0], [0.5, 1, 1], np.eye(3))  # its face at x = 3.5
    post = Cylinder([1.5, 1.0, 0], [0, 0, 1], 1.0, 0.25)  # 1 m from the arm's axis
    bar = Capsule([0.5, 0, 0.6], [2.5, 0, 0.6], 0.05)
    pr = problem_of(planar_3r(0.1), shapes=(floor, wall, post, bar))
    d = shape_clearance(pr, chain_points(pr.robot, np.zeros(3)))
    corner = math.hypot(0.5, 1.0) - 0.35  # links 0 and 2 end half a metre short of the post's axis
    np.testing.assert_allclose(d, [[0.4, 2.4, corner, 0.45], [0.4, 1.4, 0.65, 0.45], [0.4, 0.4, corner, 0.45]],
                               atol=1e-12)


# --- the kernel against the reference -----------------------------------------------------------

def assert_matches(a, b):
    """test_kernel's comparison, with D_minAll's knot compared by value: a shape can hold a link
    at a distance that is constant in exact arithmetic (a point on every moving axis), which each
    side rounds differently from knot to knot, so the first least knot is a tie either may break."""
    for f in FLOAT_FIELDS:
        np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=1e-12, atol=1e-12, err_msg=f)
    for f in ("n_col", "dcentre_point"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    rows = np.arange(len(a.dmin_point))
    np.testing.assert_allclose(b.knot_clearance[rows, a.dmin_point], b.dmin_all, rtol=1e-12, atol=1e-12)


def random_world(rng: np.random.Generator, points: np.ndarray) -> tuple:
    """One or two shapes of every kind, placed on the chain's reach so that some knots collide."""
    def near():
        return points[rng.integers(0, len(points))] + rng.normal(0, 0.05, 3)

    shapes: list = []
    for _ in range(int(rng.integers(1, 3))):
        shapes.append(Box(near(), rng.uniform(0.0, 0.15, 3), rpy_matrix(*rng.uniform(-np.pi, np.pi, 3))))
        shapes.append(Capsule(near(), near(), float(rng.uniform(0.0, 0.1))))
        shapes.append(Cylinder(near(), rng.normal(size=3), float(rng.uniform(0, 0.2)), float(rng.uniform(0, 0.15))))
        shapes.append(Plane(near(), rng.normal(size=3)))
    return tuple(shapes)


@pytest.mark.parametrize("seed", range(24))
def test_random_worlds_match_reference(seed):
    rng = np.random.default_rng(1000 + seed)
    general = seed % 2 == 1
    problem, pop = random_case(rng, robot=random_chain_robot(rng) if general else None)
    pts = chain_points(problem.robot, np.moveaxis(pop, 1, 2)).reshape(-1, 3)
    world = dataclasses.replace(problem, shapes=random_world(rng, pts), self_collision=bool(seed % 3),
                                allowed_pairs=())
    assert_matches(FastEvaluator(world)(pop), evaluate(world, pop))


def test_every_kind_and_self_pairs_decide_collisions_in_the_kernel():
    rng = np.random.default_rng(5)
    base, pop = random_case(rng, robot=planar_3r(0.05), n_obs=0, n_k=100, n_p=12)
    pts = chain_points(base.robot, np.moveaxis(pop, 1, 2)).reshape(-1, 3)
    kinds = [(Box(pts[7], [0.2, 0.2, 0.2], np.eye(3)),), (Capsule(pts[9], pts[200], 0.1),),
             (Cylinder(pts[11], [0, 0, 1], 0.2, 0.2),), (Plane(pts[13], [1, 0, 0]),)]
    for world in [dataclasses.replace(base, shapes=k) for k in kinds] + \
            [dataclasses.replace(base, self_collision=True)]:
        ev = FastEvaluator(world)(pop)
        assert_matches(ev, evaluate(world, pop))
        assert ev.n_col.sum() > 0 and np.all(np.isinf(ev.dcentre_all))


def test_sphere_only_results_unchanged_by_an_empty_world():
    rng = np.random.default_rng(11)
    problem, pop = random_case(rng, n_obs=3, n_k=129, n_p=9)
    empty = dataclasses.replace(problem, shapes=(), self_collision=False)
    a, b = FastEvaluator(problem)(pop), FastEvaluator(empty)(pop)
    for f in ("fitness", "dmin_all", "knot_clearance", "dcentre_all", "n_col", "dmin_point"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f


# --- the swept check -------------------------------------------------------------------------

def dense(joint_path: np.ndarray, n: int = 400) -> np.ndarray:
    """``n`` evenly spaced joint vectors on every interval, (N_k - 1, n, M)."""
    s = np.linspace(0.0, 1.0, n)[None, :, None]
    q0, q1 = joint_path[:, :-1].T[:, None], joint_path[:, 1:].T[:, None]
    return q0 + s * (q1 - q0)


def test_pair_distance_is_lipschitz_with_the_summed_slope():
    rng = np.random.default_rng(2)
    pr = problem_of(planar_3r(0.05), self_collision=True)
    path = np.cumsum(rng.normal(0, 0.6, (3, 12)), axis=1)
    n = 400
    d = self_clearance(pr, chain_points(pr.robot, dense(path, n)))[..., 0]  # (N_k - 1, n)
    per_link = link_displacement_bound(displacement_bound(point_reach_radii(pr.robot), np.diff(path, axis=1).T),
                                       pr.robot.chain.link_ends)
    slope = pair_displacement_bound(per_link, pr.self_pairs)[:, 0]
    change = np.abs(np.diff(d, axis=1)).max(axis=1) * (n - 1)  # per unit of the parameter
    assert np.all(change <= slope + 1e-9)


def test_swept_world_clearance_against_dense_sampling():
    rng = np.random.default_rng(4)
    robot = planar_3r(0.05)
    shapes = (Box([1.5, 1.2, 0], [0.3, 0.2, 0.2], rpy_matrix(0, 0, 0.4)), Capsule([-1, 1.5, -0.2], [-1, 1.5, 0.2], 0.1),
              Cylinder([0.5, -1.8, 0], [0, 0, 1], 0.3, 0.2), Plane([0, -2.6, 0], [0.1, 1, 0]))
    pr = problem_of(robot, shapes=shapes, self_collision=True,
                    obstacle_centres=[[-1.5, -1.0, 0]], obstacle_radii=[0.2])
    clear = world_link_clearance(pr)
    for _ in range(3):
        path = np.cumsum(rng.normal(0, 0.4, (3, 10)), axis=1)
        res = swept_clearance(robot, path, clear, resolution_m=1e-4, pairs=pr.self_pairs)
        sampled = clear(chain_points(robot, dense(path))).min()
        assert res.within_resolution
        assert res.dmin_swept_m <= sampled + 1e-12
        assert res.attained_m - res.dmin_swept_m <= 1e-4 + 1e-12
        assert sampled <= res.attained_m + 1e-12 or sampled - res.dmin_swept_m <= 1e-4 + 1e-12
    knots = chain_points(robot, path.T)
    assert clear(knots).shape == (10, 4)  # three links, then the one self pair


# --- meshes ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def bracket(tmp_path_factory):
    """An L of two boxes (a foot along x, a leg up z), exported to STL and loaded back."""
    foot = trimesh.creation.box((0.6, 0.2, 0.2))
    leg = trimesh.creation.box((0.2, 0.2, 0.6))
    leg.apply_translation((0.2, 0.0, 0.4))
    path = tmp_path_factory.mktemp("meshes") / "bracket.stl"
    trimesh.util.concatenate([foot, leg]).export(path)
    return MeshObstacle.of(load_mesh(path, xyz_m=(0.5, 0.3, 0.0)), max_boxes=8)


def test_mesh_cover_in_search_and_exact_check_in_criteria(bracket):
    pr = problem_of(puma560(link_radius=0.02), n_k=5, meshes=(bracket,))
    assert pr.box_params.shape[0] == len(bracket.cover.boxes) >= 2
    rng = np.random.default_rng(8)
    q = rng.uniform(pr.limits[:, :1], pr.limits[:, 1:], (pr.n_joints, 5))
    exact = exact_mesh_clearance(pr, q)
    pts = chain_points(pr.robot, q.T)
    ends = pr.robot.chain.link_ends
    by_hand = capsule_mesh_distance(pts[:, ends[:, 0]], pts[:, ends[:, 1]], 0.02, bracket.mesh).min()
    assert exact == pytest.approx(float(by_hand), abs=1e-12)
    # the cover contains the mesh: its clearance is never above the exact one, and at most a cell off
    cover = evaluate(pr, q[None]).dmin_all[0]
    if exact > 0:
        assert cover <= exact + 1e-9 and exact - cover <= bracket.cover.over_coverage_m + 1e-9
    c = Objective(pr).criteria(q)
    assert c.dmin_mesh_exact_m == exact and c.to_json()["dmin_mesh_exact_m"] == exact
    assert c.dmin_swept_m <= c.dmin_all_m  # the swept check sees the cover boxes too
    assert not c.replace(dmin_mesh_exact_m=-1e-3, collisions=0, dmin_swept_m=1.0, max_deviation_m=0.0,
                         jumps=0, within_limits=True).valid
    assert c.replace(dmin_mesh_exact_m=1e-3, collisions=0, dmin_swept_m=1.0, max_deviation_m=0.0,
                     jumps=0, within_limits=True).valid


def test_a_link_through_the_mesh_collides_in_search_and_exact_check(bracket):
    # a straight 3R arm along x, its base 0.5 m behind the bracket's foot and level with its middle
    robot = Robot("p3", planar_3r(0.02).rows, "standard", link_radius=(0.02,), base=(0.0, 0.3, 0.0))
    pr = problem_of(robot, n_k=2, meshes=(bracket,))
    q = np.zeros((3, 2))
    assert evaluate(pr, q[None]).n_col[0] == 2
    assert exact_mesh_clearance(pr, q) < 0
    assert not Objective(pr, backend="numpy").criteria(q).valid


# --- figures and the report ------------------------------------------------------------------

def test_figure_and_report_for_a_world_with_every_kind(bracket, tmp_path):
    from cgaplan.outputs.figures import arm_figure
    from cgaplan.outputs.report import run_report_html, view_data
    from cgaplan.planner.plan import solve
    from cgaplan.scenario import load_scenario
    from test_figures import png_size

    sc, base = load_scenario("puma-path1")
    problem = sc.compile(base)
    shapes = (Box([0.6, 0.6, 0.3], [0.1, 0.1, 0.1], np.eye(3)), Capsule([0.8, 0, 0], [0.8, 0, 0.5], 0.05),
              Cylinder([-0.6, 0, 0.2], [0, 1, 0], 0.2, 0.1), Plane([0, 0, -1.0], [0, 0, 1]))
    world = dataclasses.replace(problem, shapes=shapes, meshes=(bracket,), self_collision=True)
    plan = solve(world, sc.config("default", max_generations=3, population=20), seed=0)
    fig = arm_figure(world, plan.selected.joint_path_rad, "world")
    assert png_size(fig.png) == (800, 600)
    kinds = {s["kind"] for s in view_data(world, plan.selected.joint_path_rad, "w")["shapes"]}
    assert kinds == {"box", "capsule", "cylinder", "plane", "mesh"}
    page = run_report_html(world, plan)
    assert page.count('"kind":"mesh"') == 12 * len(bracket.cover.boxes)
