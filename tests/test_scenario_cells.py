"""Scenario keys of a real cell: tool and base transforms, URDF robots, obstacle kinds, orientation
tasks, a start pose, self-collision, motion limits (each compiled to the Problem the planner reads)."""

import math

import numpy as np
import pytest

from cgaplan.model.kinematics import tool_frame
from cgaplan.model.robot import rpy_matrix
from cgaplan.model.shapes import Box, Capsule, Cylinder, Plane
from cgaplan.scenario import ScenarioError, parse_scenario

ARM = {"dh": "standard", "angle_unit": "deg",
       "links": [{"a": 0.5, "limits": [-170, 170]}, {"a": 0.4, "limits": [-170, 170]},
                 {"a": 0.2, "limits": [-170, 170]}]}


def scenario(**keys):
    data = {"robot": dict(ARM), "task": ["x", "y"], "path": {"points": [[0.6, 0.3], [0.7, 0.4]], "samples": 5}}
    data.update(keys)
    return parse_scenario(data)


def test_tool_and_base_transforms():
    robot = {**ARM, "tool": {"xyz": [0.1, 0.0, 0.05], "rpy_deg": [0, 90, 0]},
             "base": {"xyz": [1.0, 2.0, 0.5], "rpy_deg": [0, 0, 90]}}
    p = scenario(robot=robot).compile()
    q = np.radians([10.0, -20.0, 30.0])
    # by hand: base, three planar links, then the tool
    base = np.eye(4)
    base[:3, :3] = rpy_matrix((0.0, 0.0, math.pi / 2))
    base[:3, 3] = [1.0, 2.0, 0.5]
    angle, t = 0.0, np.zeros(3)
    for qi, a in zip(q, (0.5, 0.4, 0.2)):
        angle += qi
        t += a * np.array([math.cos(angle), math.sin(angle), 0.0])
    end = np.eye(4)
    end[:3, :3] = rpy_matrix((0.0, 0.0, angle))
    end[:3, 3] = t
    tool = np.eye(4)
    tool[:3, :3] = rpy_matrix((0.0, math.pi / 2, 0.0))
    tool[:3, 3] = [0.1, 0.0, 0.05]
    np.testing.assert_allclose(tool_frame(p.robot, q), base @ end @ tool, atol=1e-12)


def test_every_obstacle_kind_compiles(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    trimesh.creation.box(extents=(0.1, 0.1, 0.1)).export(tmp_path / "block.stl")
    obstacles = [
        {"center": [0.0, 0.8, 0.0], "radius": 0.05},
        {"box": {"center": [0.5, -0.5, 0.0], "size": [0.2, 0.2, 0.1], "rpy_deg": [0, 0, 30]}},
        {"capsule": {"a": [-0.5, 0.5, 0.0], "b": [-0.5, 0.5, 0.3], "radius": 0.02}},
        {"cylinder": {"center": [-0.6, -0.6, 0.0], "axis": [0, 0, 1], "length": 0.4, "radius": 0.05}},
        {"plane": {"point": [0, 0, -0.2], "normal": [0, 0, 1]}},
        {"mesh": {"file": "block.stl", "xyz": [0.9, -0.9, 0.0], "scale": 1.0}},
    ]
    p = scenario(obstacles=obstacles).compile(tmp_path)
    assert p.obstacle_radii.tolist() == [0.05]
    assert [type(s) for s in p.shapes] == [Box, Capsule, Cylinder, Plane] and len(p.meshes) == 1


@pytest.mark.parametrize("obstacle, field", [
    ({"box": {"center": [0, 0, 0], "size": [0.1, -1, 0.1]}}, "obstacles.0.box.size.1"),
    ({"cylinder": {"center": [0, 0, 0], "axis": [0, 0, 0], "length": 1, "radius": 0.1}}, "obstacles.0.cylinder.axis"),
    ({"plane": {"point": [0, 0, 0], "normal": [0, 0, 1], "extra": 1}}, "obstacles.0.plane.extra"),
    ({"mesh": {"file": "missing.stl"}}, "obstacles.0"),
])
def test_bad_obstacles_name_the_field(obstacle, field, tmp_path):
    with pytest.raises(ScenarioError, match=f"^{field}"):
        scenario(obstacles=[obstacle]).compile(tmp_path)


def test_pose_and_axis_tasks_interpolate_orientations_with_the_points():
    robot = {"builtin": "puma560-full"}
    pose = parse_scenario({"robot": robot, "task": "pose",
                           "path": {"points": [[0.5, 0.0, 0.3], [0.5, 0.2, 0.3]], "samples": 3,
                                    "orientations": [{"rpy_deg": [180, 0, 0]}, {"rpy_deg": [180, 0, 90]}]}})
    p = pose.compile()
    assert p.task == (0, 1, 2) and p.orientation.kind == "pose"
    np.testing.assert_allclose(p.orientation.rotations[1], rpy_matrix((math.pi, 0.0, math.pi / 4)), atol=1e-12)
    axis = parse_scenario({"robot": robot, "task": "axis", "orientation_tolerance_deg": 1.0,
                           "path": {"points": [[0.5, 0.0, 0.3], [0.5, 0.2, 0.3]], "samples": 4,
                                    "axis": [0, 0, -2]}}).compile()
    assert axis.orientation.kind == "axis" and axis.orientation.tolerance_rad == pytest.approx(math.radians(1.0))
    np.testing.assert_allclose(axis.orientation.axes, [[0, 0, -1]] * 4)


@pytest.mark.parametrize("keys, message", [
    ({"task": "pose"}, "^path: task pose needs"),
    ({"task": "axis", "path": {"points": [[0, 0, 0], [1, 0, 0]], "orientation": {"rpy_deg": [0, 0, 0]}}},
     "^path.orientation: only a task pose"),
    ({"task": "pose", "path": {"points": [[0, 0, 0], [1, 0, 0]],
                               "orientation": {"rpy_deg": [0, 0, 0], "quaternion_xyzw": [0, 0, 0, 1]}}},
     "^path.orientation: give exactly one"),
])
def test_orientation_keys_are_checked(keys, message):
    data = {"robot": "puma560-full", "path": {"points": [[0.5, 0, 0.3], [0.6, 0, 0.3]]}, **keys}
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(data)


def test_start_pose_is_checked_against_the_path():
    # the arm stretched along x reaches (1.1, 0): a path starting there can start from q = 0
    ok = scenario(path={"points": [[1.1, 0.0], [1.0, 0.2]], "samples": 5}, start=[0, 0, 0]).compile()
    assert ok.start == (0.0, 0.0, 0.0)
    with pytest.raises(ScenarioError, match=r"^start: the tool is .* mm from the path's first point"):
        scenario(start=[0, 0, 0]).compile()
    with pytest.raises(ScenarioError, match="^start: 2 angles for 3 joints"):
        scenario(start=[0, 0]).compile()
    with pytest.raises(ScenarioError, match="^start: joint 2 is outside its limits"):
        scenario(start=[0, 175, 0]).compile()


def test_joint_speed_rule_needs_knot_times():
    timed = {"points": [[0.6, 0.3], [0.7, 0.4]], "duration_s": 2.0, "update_rate_hz": 10.0}
    p = scenario(path=timed, max_joint_speed=1.5).compile()
    assert p.max_joint_step == pytest.approx(0.15)
    with pytest.raises(ScenarioError, match="^max_joint_speed: needs knot times"):
        scenario(max_joint_speed=1.5).compile()
    with pytest.raises(ScenarioError, match="^max_joint_speed: give max_joint_step"):
        scenario(path=timed, max_joint_speed=1.5, max_joint_step=0.1)


def test_motion_limits_in_the_robots_unit():
    robot = {**ARM, "velocity_limits": [90, 90, 180], "acceleration_limits": [360, 360, 720]}
    p = scenario(robot=robot, tool_speed=0.05).compile()
    np.testing.assert_allclose(p.velocity_limits, np.radians([90, 90, 180]))
    np.testing.assert_allclose(p.acceleration_limits, np.radians([360, 360, 720]))
    assert p.tool_speed == 0.05
    with pytest.raises(ScenarioError, match="^robot.velocity_limits: 2 values for 3 joints"):
        scenario(robot={**ARM, "velocity_limits": [1, 2]}).compile()


def test_self_collision_pairs_are_checked():
    p = scenario(self_collision=True, allowed_pairs=[[1, 3]]).compile()
    assert p.self_collision and p.allowed_pairs == ((0, 2),)
    with pytest.raises(ScenarioError, match=r"^allowed_pairs.0: the robot has 3 links"):
        scenario(self_collision=True, allowed_pairs=[[1, 4]]).compile()


def test_between_knots_tolerance_reaches_the_problem():
    assert scenario(between_knots_tolerance=0.002).compile().between_knots_tolerance == 0.002


def test_between_knots_orientation_tolerance_needs_an_orientation_task():
    pose = {"points": [[0.6, 0.3, 0.0], [0.7, 0.4, 0.0]], "samples": 5, "orientation": {"rpy_deg": [0, 0, 30]}}
    p = scenario(task="pose", path=pose, between_knots_orientation_tolerance_deg=2.0).compile()
    assert p.between_knots_orientation_tolerance == pytest.approx(math.radians(2.0))
    assert scenario(task="pose", path=pose).compile().between_knots_orientation_tolerance is None
    with pytest.raises(ScenarioError, match=r"^between_knots_orientation_tolerance_deg: needs task pose or axis"):
        scenario(between_knots_orientation_tolerance_deg=2.0).compile()


def test_a_urdf_robot_placed_in_the_cell():
    rtbdata = pytest.importorskip("rtbdata")
    from pathlib import Path
    files = sorted(Path(rtbdata.__file__).parent.glob("xacro/*/urdf/*.urdf"))
    urdf = next((f for f in files if "irb140" in f.name), None)
    if urdf is None:
        pytest.skip("no IRB140 URDF in rtbdata")
    plain = parse_scenario({"robot": {"urdf": str(urdf), "tip_link": "tool0"}, "path": {"points": [[0.5, 0, 0.5], [0.5, 0.1, 0.5]]}})
    placed = parse_scenario({"robot": {"urdf": str(urdf), "tip_link": "tool0", "base": {"xyz": [1, 0, 0], "rpy_deg": [0, 0, 90]}},
                             "path": {"points": [[0.5, 0, 0.5], [0.5, 0.1, 0.5]]}})
    a, b = plain.compile().robot, placed.compile().robot
    q = np.linspace(-0.5, 0.5, a.n_joints)
    base = np.eye(4)
    base[:3, :3] = rpy_matrix((0.0, 0.0, math.pi / 2))
    base[:3, 3] = [1.0, 0.0, 0.0]
    np.testing.assert_allclose(tool_frame(b, q), base @ tool_frame(a, q), atol=1e-12)
    assert a.joint_names == b.joint_names


def test_capabilities_come_from_the_factory_not_the_name(tmp_path, capsys):
    # a custom 2-link robot that borrows the PUMA's name has no closed-form IK: one line, exit 2
    import yaml
    from cgaplan.cli.app import main
    data = {"robot": {"name": "puma560", "links": [{"a": 0.5}, {"a": 0.5}]}, "task": ["x", "y"],
            "path": {"points": [[0.5, 0.2], [0.6, 0.3]]}}
    f = tmp_path / "impostor.yaml"
    f.write_text(yaml.safe_dump(data))
    assert parse_scenario(data).compile().robot.closed_form is None
    assert main(["branches", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: robot: 'puma560' has no closed-form IK")
    moved = parse_scenario({"robot": {"builtin": "puma560", "base": [0.1, 0, 0]},
                            "path": {"points": [[0.5, 0.2, 0.1], [0.6, 0.3, 0.1]]}}).compile()
    assert moved.robot.closed_form is None  # the formula knows the factory's base only


def test_the_builtin_planar_3r_is_a_redundant_arm_by_name():
    from cgaplan.model.problem import is_redundant
    from cgaplan.model.robot import planar_3r

    problem = parse_scenario({"robot": "planar-3r", "task": ["x", "y"],
                              "path": {"points": [[0.7, -0.2], [0.3, 0.6]], "samples": 5}}).compile()
    assert problem.robot.n_joints == 3 and is_redundant(problem)
    q = np.array([0.3, -0.4, 0.5])  # the tool of a planar 3R, by hand: the sum of its links' vectors
    by_hand = sum(a * np.array([np.cos(t), np.sin(t), 0.0]) for a, t in zip((0.4, 0.35, 0.25), np.cumsum(q)))
    np.testing.assert_allclose(tool_frame(planar_3r(), q)[:3, 3], by_hand, atol=1e-12)
    thick = parse_scenario({"robot": {"builtin": "planar-3r", "link_radius": 0.02}, "task": ["x", "y"],
                            "path": {"points": [[0.7, -0.2], [0.3, 0.6]], "samples": 5}}).compile()
    assert thick.robot.link_radius == (0.02, 0.02, 0.02)  # one radius, every link
