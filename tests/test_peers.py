"""The peers: the URDF export against an independent URDF reader (yourdfpy, no Drake needed),
then Drake's plant against cgaplan's FK and distances, Drake's IK against the closed-form
branches and on pose and axis tasks (skipped without pydrake), and the benchmark's peers section.
"""

from __future__ import annotations

import dataclasses
import doctest
import io
import json
import math
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from cgaplan.analysis.branches import branch_table
from cgaplan.apps import bench
from cgaplan.apps.peers import drake_ik, urdf_export
from cgaplan.apps.peers.urdf_export import TOOL_LINK, body_link, link_segments, matrix_rpy, robot_urdf
from cgaplan.model.geometry import cylisphere_sphere_distance
from cgaplan.model.kinematics import chain_points, tool_frame
from cgaplan.model.problem import Problem
from cgaplan.model.problem import OrientationTask
from cgaplan.model.robot import (ChainPoint, DHRow, Link, Robot, SerialChain, planar_2r, puma560, puma560_full,
                                 rpy_matrix)
from cgaplan.model.task import angle_between_axes
from cgaplan.planner.plan import assess
from cgaplan.records import BranchRow

TOL = 1e-9  # metres and radians
XACRO_URDFS = {  # rtbdata file, tip link, link radius of frame-origin segments
    "puma560-urdf": ("unimation_puma560_description/urdf/puma560_robot.urdf", None, 0.04),
    "iiwa14-urdf": ("kuka_description/kuka_lbr_iiwa/urdf/lbr_iiwa_14_r820.urdf", "tool0", None),
}


def robot_named(name: str) -> Robot:
    """The built-ins with link radii ("-bare": the paper's radius 0) or an rtbdata URDF."""
    builtins = {"planar-2r": planar_2r(link_radius=0.01), "planar-2r-bare": planar_2r(),
                "puma560": puma560(link_radius=0.02), "puma560-bare": puma560(), "offset-3r": OFFSET_3R,
                "puma560-torch": PUMA_TORCH}
    if name in builtins:
        return builtins[name]
    rtbdata = pytest.importorskip("rtbdata")
    pytest.importorskip("trimesh")
    from cgaplan.model.urdf import robot_from_urdf

    rel, tip, radius = XACRO_URDFS[name]
    return robot_from_urdf(Path(rtbdata.__file__).parent / "xacro" / rel, tip_link=tip, link_radius=radius)


# joint offsets, twists, a fixed row and a turned tool: every factor of the chain is exercised
OFFSET_3R = Robot("offset-3r", rows=(
    DHRow(alpha=math.pi / 2, a=0.1, d=0.3, offset=0.4, limits=(-2.0, 2.0)),
    DHRow(a=0.35, offset=-0.7, limits=(-2.5, 1.0)),
    DHRow(alpha=0.3, a=0.05, fixed=0.6),
    DHRow(alpha=-math.pi / 2, a=0.05, d=0.1, offset=1.1, limits=(-1.0, 3.0))),
    tool=(0.02, 0.0, 0.08), tool_rpy_rad=(0.3, -0.2, 0.5), link_radius=(0.015,))
# the six-joint PUMA with the bent torch of the axis benchmarks: a tool off the flange axis and rolled
PUMA_TORCH = puma560_full(link_radius=0.03, tool=(0.0, 0.08, 0.16), tool_rpy_rad=(0.4, 0.0, 0.0))
ROBOTS = ["planar-2r", "puma560", "offset-3r", "puma560-torch", *XACRO_URDFS]


def random_q(robot: Robot, n: int, seed: int) -> np.ndarray:
    lim = robot.limits
    return np.random.default_rng(seed).uniform(lim[:, 0], lim[:, 1], (n, robot.n_joints))


def yourdfpy_model(text: str):
    """yourdfpy's model of the URDF text; it has no ``<capsule>``, which is read as the cylinder
    of the same radius and length (FK and origins do not depend on the shape)."""
    yourdfpy = pytest.importorskip("yourdfpy")
    root = ET.fromstring(text)
    for shape in root.iter("capsule"):
        shape.tag = "cylinder"
    return yourdfpy.URDF.load(io.StringIO(ET.tostring(root, encoding="unicode")))


def rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    chord = np.linalg.norm(a - b) / (2 * math.sqrt(2))
    return float(2 * np.arcsin(min(chord, 1.0)))


def test_doctests():
    for mod in (urdf_export, drake_ik):
        assert doctest.testmod(mod).failed == 0


# --- the URDF export, read by yourdfpy ---------------------------------------------------
@pytest.mark.parametrize("name", ROBOTS)
def test_exported_tool_frame_matches_cgaplan_fk(name):
    robot = robot_named(name)
    model = yourdfpy_model(robot_urdf(robot))
    assert model.actuated_joint_names == list(robot.joint_names)
    np.testing.assert_array_equal([[j.limit.lower, j.limit.upper] for j in model.robot.joints
                                   if j.type == "revolute"], robot.limits)
    for q in random_q(robot, 10, seed=len(name)):
        model.update_cfg(q)
        got = model.get_transform(TOOL_LINK, "base")
        want = tool_frame(robot, q)
        np.testing.assert_allclose(got[:3, 3], want[:3, 3], rtol=0, atol=TOL)
        assert rotation_angle(got[:3, :3], want[:3, :3]) <= TOL


@pytest.mark.parametrize("name", ROBOTS)
def test_exported_capsules_join_the_link_ends(name):
    # each collision element's axis ends, carried by yourdfpy's link frames, are the link's two
    # chain points as cgaplan's FK places them; the radius is the link's plus the margin
    robot = robot_named(name)
    margin = 0.003
    model = yourdfpy_model(robot_urdf(robot, radius_margin_m=margin))
    elements = {c.name: (link.name, c) for link in model.robot.links for c in link.collisions}
    assert sorted(elements) == sorted(f"link{n}" for n in range(robot.n_links))
    for q in random_q(robot, 5, seed=3):
        model.update_cfg(q)
        pts = chain_points(robot, q)
        for n, lk in enumerate(robot.chain.links):
            link_name, c = elements[f"link{n}"]
            frame = model.get_transform(link_name, "base") @ c.origin
            shape = c.geometry.cylinder or c.geometry.sphere
            half = 0.5 * c.geometry.cylinder.length if c.geometry.cylinder else 0.0
            ends = frame[:3, :3] @ np.array([[0, 0, -half], [0, 0, half]]).T + frame[:3, 3:]
            np.testing.assert_allclose(ends.T, pts[[lk.start, lk.end]], rtol=0, atol=TOL)
            assert shape.radius == lk.radius_m + margin


def test_segments_sit_on_the_body_that_carries_both_ends():
    # PUMA (modified D-H): the base point lies on joints 1 and 2's axes, the wrist-side point
    # (0, 0, d3) of G_3 on joint 3's axis, so link 0 is the upper arm, fixed in G_2:
    # from the origin to (a2, 0, d3) = (0.4318, 0, 0.14909)
    first, second = link_segments(puma560().chain)
    assert first.body == 2
    np.testing.assert_allclose(first.a_m, [0.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(first.b_m, [0.4318, 0.0, 0.14909], atol=1e-15)
    assert second.body == 3 and body_link(second.body) == "body3"


def test_a_link_whose_ends_move_apart_is_refused():
    # a point on the base 1 m out along x, a point of G_1: joint 1 turns about z through the
    # origin, so their distance changes with q1
    chain = SerialChain(constants=(np.eye(4),) * 2, limits_rad=((-1.0, 1.0),),
                        points=(ChainPoint(0, (1.0, 0.0, 0.0)), ChainPoint(1, (0.5, 0.0, 0.0))),
                        links=(Link(0, 1, 0.0, "strut"),))
    with pytest.raises(ValueError, match=r"link 0 \(strut\): its ends, on joints 0 and 1, move apart"):
        link_segments(chain)


def test_matrix_rpy_gives_the_rotation_back_at_and_near_gimbal_lock():
    rng = np.random.default_rng(4)
    angles = [rng.uniform(-math.pi, math.pi, 3) for _ in range(50)]
    for pitch in (math.pi / 2, -math.pi / 2, math.pi / 2 - 1e-9, -math.pi / 2 + 1e-12):
        angles.append(np.array([0.7, pitch, -2.1]))
    for rpy in angles:
        r = rpy_matrix(rpy)
        np.testing.assert_allclose(rpy_matrix(matrix_rpy(r)), r, rtol=0, atol=1e-14)


# --- Drake -------------------------------------------------------------------------------------
def drake_problem(name: str) -> Problem:
    """The robot among three spheres around its reach, with a short path (its tool points)."""
    robot = robot_named(name)
    reach = robot.reach_m
    centres = np.array([[0.6, 0.3, 0.1], [-0.4, 0.5, 0.2], [0.1, -0.6, 0.3]]) * reach
    desired = chain_points(robot, random_q(robot, 3, seed=0))[:, -1]
    return Problem(name, robot, desired, (0, 1, 2), centres, np.array([0.05, 0.08, 0.1]) * reach)


@pytest.mark.parametrize("name", ["puma560-bare", "puma560", "planar-2r-bare", "offset-3r", "puma560-torch",
                                  "iiwa14-urdf"])
def test_drake_plant_has_cgaplan_fk_and_distances(name):
    # "-bare": the paper's segments, which Drake sees as grown links and shrunk obstacles
    pytest.importorskip("pydrake")
    problem = drake_problem(name)
    model = drake_ik.build_model(problem)
    assert (model.radius_margin_m > 0.0) == name.endswith("-bare")
    plant, ctx = model.plant, model.plant_context
    segments = link_segments(problem.robot.chain)
    for q in random_q(problem.robot, 8, seed=7):
        guess = np.empty_like(q)
        guess[model.index] = q
        plant.SetPositions(ctx, guess)
        x = plant.CalcRelativeTransform(ctx, plant.world_frame(), model.tool_frame).GetAsMatrix4()
        want = tool_frame(problem.robot, q)
        np.testing.assert_allclose(x[:3, 3], want[:3, 3], rtol=0, atol=TOL)
        assert rotation_angle(x[:3, :3], want[:3, :3]) <= TOL
        query = plant.get_geometry_query_input_port().Eval(ctx)
        names = lambda g: query.inspector().GetName(g).split("::")[-1]  # noqa: E731
        got = {}
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(np.inf):
            key = tuple(sorted((names(pair.id_A), names(pair.id_B))))
            got[key] = pair.distance
        pts = chain_points(problem.robot, q)
        # every link that moves against every obstacle, no robot-robot pair; a link fixed to
        # the base stays where it is whatever the joints, so Drake never pairs it with the world
        want_d = {}
        for seg in segments:
            if seg.body == 0:
                continue
            lk = problem.robot.chain.links[seg.link]
            for i, (c, r) in enumerate(zip(problem.obstacle_centres, problem.obstacle_radii)):
                want_d[(f"link{seg.link}", f"obstacle{i}")] = float(
                    cylisphere_sphere_distance(pts[lk.start], pts[lk.end], lk.radius_m, c, r))
        assert got.keys() == want_d.keys()
        for key, d in want_d.items():
            assert got[key] == pytest.approx(d, abs=TOL), key


def closed_form_branches(problem: Problem) -> tuple[list[BranchRow], int, int]:
    """The closed-form branches within the limits and collision-free, how many are within the
    limits, and how many of those are also collision-free at the knots."""
    rows = [r for r in branch_table(problem) if r.joint_limit_feasible and r.criteria is not None]
    clear = [r for r in rows if r.criteria.collision_free]
    return clear, len(rows), len(clear)


@pytest.mark.parametrize("case", ["2r-path1", "puma-path2"])
def test_drake_finds_every_branch_and_keeps_the_safest(seed_problems, case):
    # 2r-path1: two branches at the first knot, one of them runs into an obstacle; puma-path2:
    # four branches, all clear, two of them tied for the largest D_minAll (both set by the tool
    # point at the last knot, which every branch shares). The kept one is a safest one, to the
    # box's width: the box lets the tool point sit 1e-4 m off each tracked axis
    pytest.importorskip("pydrake")
    problem = seed_problems[case]
    res = drake_ik.plan_drake(problem)
    clear, feasible, n_clear = closed_form_branches(problem)
    assert res.success and res.branches == feasible and res.completed == n_clear
    assert res.joint_path_rad is not None and res.criteria is not None
    assert assess(problem, res.joint_path_rad).criteria == res.criteria
    box_m = len(problem.task) * drake_ik.POSITION_BOX_M
    assert res.criteria.max_deviation_m <= box_m * (1 + 1e-6)
    best_m = max(r.criteria.dmin_all_m for r in clear)
    assert res.criteria.dmin_all_m == pytest.approx(best_m, abs=box_m)
    safest = [r.joint_path_rad for r in clear if r.criteria.dmin_all_m > best_m - box_m]
    # about box / 0.2 m of joint motion
    assert min(np.abs(res.joint_path_rad - path).max() for path in safest) < 2e-3


def turning_problem(kind: str, n_knots: int = 12) -> Problem:
    """The bent-torch PUMA following the tool frames of a straight joint-space move whose tool
    turns by 73 deg, as a pose or an axis task, a sphere above the middle of the path."""
    q0 = np.array([0.2, 0.6, -2.2, 0.3, 0.8, -0.4])
    qs = q0 + np.linspace(0.0, 1.0, n_knots)[:, None] * np.array([0.3, -0.2, 0.25, 0.5, -0.4, 0.6])
    frames = tool_frame(PUMA_TORCH, qs)
    task = (OrientationTask("pose", rotations=frames[:, :3, :3]) if kind == "pose"
            else OrientationTask("axis", axes=frames[:, :3, 2]))
    centre = frames[n_knots // 2, :3, 3] + [0.0, 0.0, 0.3]
    return Problem(f"turning-{kind}", PUMA_TORCH, frames[:, :3, 3], (0, 1, 2), centre[None], np.array([0.08]),
                   orientation=task)


def test_drake_target_frame_carries_each_knots_orientation():
    # the target frame welded to the world is where the desired orientation lives: its rotation is the
    # knot's rotation (pose) or has the knot's axis as its z column (axis)
    pytest.importorskip("pydrake")
    for kind in ("pose", "axis"):
        problem = turning_problem(kind, n_knots=4)
        targets = drake_ik.target_rotations(problem)
        if kind == "pose":
            np.testing.assert_array_equal(targets, problem.orientation.rotations)
        else:
            np.testing.assert_allclose(targets[:, :, 2], problem.orientation.axes, rtol=0, atol=1e-15)
            np.testing.assert_allclose(targets @ np.swapaxes(targets, 1, 2), np.broadcast_to(np.eye(3), targets.shape),
                                       rtol=0, atol=1e-14)
    assert drake_ik.target_rotations(drake_problem("puma560")) is None


@pytest.mark.parametrize("kind", ["pose", "axis"])
def test_drake_holds_a_turning_orientation_within_cgaplans_tolerance(kind):
    # the desired orientation turns by 73 deg over 12 knots, so a constraint that kept its first
    # knot's orientation could not follow; every knot of Drake's path is within the bound it was
    # given, a share of the tolerance, and cgaplan's own assessment calls the path valid
    pytest.importorskip("pydrake")
    problem = turning_problem(kind)
    assert drake_ik.unsupported(problem) == []
    res = drake_ik.plan_drake(problem)
    assert res.success and res.completed >= 1
    assert res.joint_path_rad is not None and res.criteria is not None
    assert assess(problem, res.joint_path_rad).criteria == res.criteria
    c = res.criteria
    assert c.valid and c.within_orientation_tolerance and c.max_deviation_m <= problem.tolerance
    frames = tool_frame(problem.robot, res.joint_path_rad)
    if kind == "pose":
        angles = [rotation_angle(f[:3, :3], r) for f, r in zip(frames, problem.orientation.rotations)]
    else:
        angles = angle_between_axes(frames[:, :3, 2], problem.orientation.axes).tolist()
    bound = drake_ik.ANGLE_BOUND_SHARE * problem.orientation.tolerance_rad
    assert max(angles) <= bound * (1 + 1e-3)  # beyond it by SNOPT's feasibility tolerance, far below the 10 % left
    assert math.degrees(max(angles)) == pytest.approx(c.max_orientation_error_deg, abs=1e-6)
    # an axis task leaves the spin free: the 2^6 starts reach far more distinct first knots than a pose
    if kind == "axis":
        assert res.branches > drake_ik.plan_drake(turning_problem("pose")).branches


def test_drake_peer_refuses_what_it_does_not_model(seed_problems):
    # checked before anything of Drake is imported
    problem = dataclasses.replace(seed_problems["puma-path1"], self_collision=True, start=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"puma-path1: the Drake peer does not model self-collision, a start pose"):
        drake_ik.plan_drake(problem)


def test_drake_process_writes_its_result(tmp_path):
    pytest.importorskip("pydrake")
    out = tmp_path / "drake.json"
    proc = subprocess.run([sys.executable, "-m", "cgaplan.apps.peers.drake_process", "2r-path2",
                           "--json", str(out)], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert data["success"] and data["branches"] == 2 and data["criteria"]["valid"]
    assert np.array(data["joint_path_rad"]).shape == (100, 2)
    assert "2r-path2: success, 2 branches" in proc.stdout


# --- the benchmark's section ---------------------------------------------------------------------
def test_bench_peers_is_one_line_without_drake(monkeypatch):
    monkeypatch.setattr(bench, "has_pydrake", lambda: False)
    res = bench.bench_peers()
    assert res == {"skipped": bench.PEERS_MISSING} and "cgaplan[peers]" in res["skipped"]
    assert bench.markdown_peers(res)[-1] == bench.PEERS_MISSING


def test_bench_peers_table():
    proc = {"process_s": 2.0, "rc": 0, "success": True, "plan_s": 0.5}
    row = {"scenario": "puma-path2", "seeds": 3, "reps": 3, "cgaplan_s": 1.5, "cgaplan_successes": 3,
           "cgaplan_dmin_all_m": [0.4122, 0.4122, 0.4122], "drake_s": 0.3, "drake_runs_s": [0.3] * 3,
           "drake_success": True, "drake_branches": 4, "drake_completed": 4, "niche_radius_rad": 0.3,
           "drake_dmin_all_m": 0.41223, "drake_max_deviation_m": 3e-4, "branch_gap_rad": [1e-3] * 3,
           "same_branch": 3, "cgaplan_process": {**proc, "process_s": 3.0}, "drake_process": proc,
           "in_process_ratio": 5.0, "process_ratio": 1.5}
    lines = bench.markdown_peers({"rows": [row]})
    assert lines[-1] == ("| puma-path2 | 1.500 (3/3 valid) | 0.300 | 5.0x | 3.00 | 2.00 | 1.5x | "
                         "4 (4 followed to the end) | 3/3 | 412.20 | 412.23 |")


def test_bench_peer_task_table():
    # the orientation and redundancy rows: in-process only, D_minAll and the gap per seed, the optimum
    # where the case is redundant and a dash where not
    row = {"label": "planar 3R, x-y", "scenario": "3r-line-2-spheres", "task": "position", "redundant": True,
           "n_k": 30, "n_joints": 3, "seeds": 3, "reps": 3, "cgaplan_s": 0.82, "cgaplan_successes": 3,
           "cgaplan_dmin_all_m": [0.0577, 0.0581, 0.0581], "drake_s": 0.13, "drake_runs_s": [0.13] * 3,
           "drake_success": True, "drake_branches": 5, "drake_completed": 1, "niche_radius_rad": 0.3,
           "drake_dmin_all_m": 0.0186, "drake_max_deviation_m": 2e-4, "branch_gap_rad": [0.31] * 3,
           "same_branch": 0, "in_process_ratio": 6.3077, "clearance_gap_m": [0.0391, 0.0395, 0.0395],
           "oracle_dmin_all_m": 0.05815, "oracle": "planar 3R self-motion grid of 720"}
    pose = {**row, "label": "PUMA-6 pose", "scenario": "puma6-pose-line", "task": "pose", "redundant": False,
            "drake_success": False, "in_process_ratio": 0.2, "same_branch": 3}
    del pose["oracle_dmin_all_m"], pose["oracle"]
    lines = bench.markdown_peers({"rows": [], "task_rows": [pose, row]})
    assert lines[-1] == ("| planar 3R, x-y (`3r-line-2-spheres`) | position, redundant | 0.820 (3/3 valid) | 0.130 "
                         "| 6.31x | 5 (1 followed to the end) | 0/3 | 57.7 / 58.1 / 58.1 | 18.6 | +39.1 / +39.5 / +39.5 "
                         "| 58.1 |")
    assert lines[-2].startswith("| PUMA-6 pose (`puma6-pose-line`) | pose | 0.820 (3/3 valid) | 0.130 (no valid path) "
                                "| 0.20x |") and lines[-2].endswith("| - |")
    assert "no whole-process columns" in lines[-6] and lines[-4].startswith("| case | task |")
    # without the second table the section is as it was
    assert bench.markdown_peers({"rows": []})[-1].startswith("|---|")
    # a redundant row with the clearance peer adds its table
    clear = {**row, "drake_clearance_s": 1.12, "drake_clearance_probes": [[0.01, 0.0186], [0.0371, None]],
             "drake_clearance_success": True, "drake_clearance_dmin_all_m": 0.05806, "clearance_peer_ratio": 0.82 / 1.12}
    lines = bench.markdown_peers({"rows": [], "task_rows": [pose, clear]})
    assert lines[-1] == "| planar 3R, x-y | 0.820 | 57.7 / 58.1 / 58.1 | 1.12 | 2 | 58.1 | 0.73x | 58.1 |"
    assert lines[-3].startswith("| case | cgaplan in-process s |") and "bisection" in lines[-5]


def test_clearance_peer_bisects_to_the_largest_bound_that_plans(monkeypatch):
    # the bisection alone, Drake replaced by a planner that succeeds up to a bound of 57.3 mm, its
    # safest path 0.2 mm above the bound asked (the plain plan: 18.6 mm)
    from cgaplan.apps.peers import drake_ik

    calls = []

    def fake_plan(model, problem, t0, box_m, same_branch_rad, angle_bound_rad, bound):
        calls.append(bound)
        ok = bound is None or bound <= 0.0573
        got = 0.0186 if bound is None else bound + 2e-4
        crit = SimpleNamespace(dmin_all_m=got)
        return drake_ik.DrakeResult(ok, 0.0, 1, 1, np.zeros((2, 3)) if ok else None, crit if ok else None)

    monkeypatch.setattr(drake_ik, "build_model", lambda problem: None)
    monkeypatch.setattr(drake_ik, "_plan", fake_plan)
    problem = bench._case(bench.PLANAR_3R_CASE)
    out = drake_ik.plan_drake_clearance(problem)
    assert calls[0] is None and calls[1] == pytest.approx(2 * 0.0186)  # the plain plan, then doubling
    assert 0.0573 - drake_ik.CLEARANCE_RESOLUTION_M <= out.best.criteria.dmin_all_m - 2e-4 <= 0.0573
    assert [b for b, _ in out.probes][1:] == calls[1:] and out.probes[0] == (problem.safety_distance, 0.0186)
    assert all((got is None) == (b > 0.0573) for b, got in out.probes[1:])
    assert len(out.probes) < 12


def test_bench_built_cases_are_the_redundancy_benchmarks_layouts():
    planar, axis = bench.planar_3r_problem(), bench.axis_problem()
    from cgaplan.planner.redundancy import is_redundant

    assert is_redundant(planar) and planar.task == (0, 1) and planar.n_knots == 30
    assert is_redundant(axis) and axis.task_kind == "axis" and axis.n_joints == 6 and len(axis.obstacle_radii) == 2
    assert drake_ik.unsupported(planar) == drake_ik.unsupported(axis) == []
    assert bench._case(bench.AXIS_CASE).name == bench.AXIS_CASE
    from cgaplan.analysis.selfmotion import planar_3r_optimum

    assert bench.exhaustive_optimum(planar) == {"oracle_dmin_all_m": planar_3r_optimum(planar).dmin_all_m,
                                                "oracle": "planar 3R self-motion grid of 720"}
    assert "oracle_error" in bench.exhaustive_optimum(bench.pose_problem(n_knots=5))  # neither oracle takes it


def test_bench_peer_tasks_runs_drake_and_cgaplan_on_a_redundant_case():
    # the real row of the planar 3R (a few seconds): both valid, the gap is cgaplan's minus Drake's, the
    # optimum bounds cgaplan's clearance from above (to its grid), and the row renders
    pytest.importorskip("pydrake")
    (row,) = bench.bench_peer_tasks(cases=(("planar 3R, x-y", bench.PLANAR_3R_CASE),))
    assert row["redundant"] and row["task"] == "position" and row["drake_success"]
    assert row["cgaplan_successes"] == row["seeds"] == 3 and len(row["drake_runs_s"]) == row["reps"] == 3
    assert row["clearance_gap_m"] == [d - row["drake_dmin_all_m"] for d in row["cgaplan_dmin_all_m"]]
    assert max(row["cgaplan_dmin_all_m"]) <= row["oracle_dmin_all_m"] + 1e-3
    assert row["in_process_ratio"] == row["cgaplan_s"] / row["drake_s"]
    # Drake raising its bound gets clearer than its plain plan, never above the optimum (to its grid)
    assert row["drake_clearance_success"] and row["drake_clearance_dmin_all_m"] >= row["drake_dmin_all_m"]
    assert row["drake_clearance_dmin_all_m"] <= row["oracle_dmin_all_m"] + 1e-3
    assert row["clearance_peer_ratio"] == row["cgaplan_s"] / row["drake_clearance_s"]
    lines = bench.markdown_peer_tasks([row])
    assert any(line.startswith("| planar 3R, x-y (`3r-line-2-spheres`) | position, redundant |") for line in lines)
    assert lines[-1].startswith("| planar 3R, x-y | ")
