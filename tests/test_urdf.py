"""URDF robots: FK of published files against roboticstoolbox's own model of the same file,
collision capsules against sampled points of their geometry, and the errors.

The files are roboticstoolbox's data package (rtbdata): plain .urdf files with revolute
joints about various axes, fixed joints, collision meshes behind ``package://`` URIs whose
package folder is named differently from the package (which roboticstoolbox needs told).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

rtb = pytest.importorskip("roboticstoolbox")
trimesh = pytest.importorskip("trimesh")
yourdfpy = pytest.importorskip("yourdfpy")
rtbdata = pytest.importorskip("rtbdata")
SE3 = pytest.importorskip("spatialmath").SE3
from roboticstoolbox.models.URDF.URDFRobot import URDF_file  # noqa: E402

from cgaplan.model.geometry import centre_distance  # noqa: E402
from cgaplan.model.kinematics import chain_points, end_effector, tool_frame  # noqa: E402
from cgaplan.model.robot import Pose  # noqa: E402
from cgaplan.model.urdf import (CONTINUOUS_LIMITS_RAD, box_capsule, points_capsule,  # noqa: E402
                                resolve_mesh, robot_from_urdf)

XACRO = Path(rtbdata.__file__).parent / "xacro"
# (file, tip_link, roboticstoolbox's package aliases: package name -> folder under XACRO)
PUBLISHED = [
    ("unimation_puma560_description/urdf/puma560_robot.urdf", None, None),
    ("abb_irb140_description/urdf/irb140.urdf", "tool0", {"abb_irb140_support": "abb_irb140_description"}),
    ("kuka_description/kuka_lbr_iiwa/urdf/lbr_iiwa_14_r820.urdf", "tool0",
     {"kuka_lbr_iiwa_support": "kuka_description/kuka_lbr_iiwa"}),
    ("kuka_description/kuka_kr16/urdf/kr16_2.urdf", "tool0", {"kuka_kr16_support": "kuka_description/kuka_kr16"}),
    ("lynxmotion_al5d_description/urdf/al5d_robot.urdf", None, None),
]
TOL = 1e-9  # metres and radians


def oracle(rel: str, packages):
    elinks, name, _ = URDF_file(str(XACRO / rel), extra_packages=packages)
    return rtb.Robot(elinks, name=name)


def oracle_links(ref, path: Path, robot) -> list:
    """roboticstoolbox's link moved by each of our joints (matched through the child link names)."""
    joints = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False).joint_map
    return [ref.link_dict[joints[name].child] for name in robot.joint_names]


def oracle_q(ref, path: Path, robot, q: np.ndarray) -> np.ndarray:
    """Our joint vectors in roboticstoolbox's joint order."""
    out = np.zeros(q.shape[:-1] + (ref.n,))
    for k, link in enumerate(oracle_links(ref, path, robot)):
        out[..., link.jindex] = q[..., k]
    return out


def rotation_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle of the rotation between rotation matrices ``a`` and ``b``, well conditioned near 0."""
    chord = np.linalg.norm(a - b, axis=(-2, -1)) / (2 * math.sqrt(2))
    return 2 * np.arcsin(np.clip(chord, 0.0, 1.0))


def random_q(robot, rng, n: int) -> np.ndarray:
    lim = robot.limits
    return rng.uniform(lim[:, 0], lim[:, 1], (n, robot.n_joints))


@pytest.mark.parametrize("rel,tip,packages", PUBLISHED, ids=[p[0].split("/")[-1] for p in PUBLISHED])
def test_tool_frame_matches_roboticstoolbox(rel, tip, packages):
    path = XACRO / rel
    tool = Pose((0.01, -0.02, 0.1), (0.3, -0.2, 0.9))
    plain = robot_from_urdf(path, tip_link=tip)
    with_tool = robot_from_urdf(path, tip_link=tip, tool=tool)
    ref = oracle(rel, packages)
    if tip is None:
        (leaf,) = ref.ee_links  # the file has one leaf, which our default tip must be
        tip = leaf.name
    rng = np.random.default_rng(len(rel))
    q = random_q(plain, rng, 25)
    want = np.array(ref.fkine(oracle_q(ref, path, plain, q), end=tip, start=ref.base_link.name).A)
    tool_t = (SE3.Trans(*tool.xyz_m) * SE3.RPY(tool.rpy_rad, order="zyx")).A
    for robot, expect in ((plain, want), (with_tool, want @ tool_t)):
        got = tool_frame(robot, q)
        np.testing.assert_allclose(got[:, :3, 3], expect[:, :3, 3], rtol=0, atol=TOL)
        assert rotation_angle(got[:, :3, :3], expect[:, :3, :3]).max() <= TOL
        # the tracked point is the tool frame's origin
        np.testing.assert_allclose(end_effector(robot, q), got[:, :3, 3], rtol=0, atol=1e-12)
    limits = [link.qlim for link in oracle_links(ref, path, plain)]
    np.testing.assert_array_equal(plain.limits, np.array(limits))


def test_frame_origin_links_follow_the_link_frames():
    # the PUMA file has no collision geometry: segments join the link frame origins, those
    # the joint origins move (j2 and j4 have xyz = 0: no segment), with link_radius
    rel = PUBLISHED[0][0]
    robot = robot_from_urdf(XACRO / rel, link_radius=0.04)
    assert [lk.name for lk in robot.chain.links] == ["link1", "link3", "link5", "link6"]
    assert all(lk.radius_m == 0.04 for lk in robot.chain.links)
    ref = oracle(rel, None)
    q = random_q(robot, np.random.default_rng(5), 6)
    pts = chain_points(robot, q)
    qq = oracle_q(ref, XACRO / rel, robot, q)
    for lk in robot.chain.links:
        child = {"link1": "link2", "link3": "link4", "link5": "link6", "link6": "link7"}[lk.name]
        for i in range(len(q)):
            a = ref.fkine(qq[i], end=lk.name, start="link1").t
            b = ref.fkine(qq[i], end=child, start="link1").t
            np.testing.assert_allclose(pts[i, lk.start], a, atol=1e-12)
            np.testing.assert_allclose(pts[i, lk.end], b, atol=1e-12)


def test_meshes_behind_package_uris_become_covering_capsules():
    # irb140: every link's collision mesh, package://abb_irb140_support/... resolved to the
    # folder that holds it; every vertex and sampled surface point lies inside its capsule
    rel, tip, packages = PUBLISHED[1]
    path = XACRO / rel
    robot = robot_from_urdf(path, tip_link=tip)
    ref = oracle(rel, packages)
    model = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
    rng = np.random.default_rng(8)
    q = random_q(robot, rng, 3)
    pts = chain_points(robot, q)
    qq = oracle_q(ref, path, robot, q)
    assert len(robot.chain.links) == 7
    for lk in robot.chain.links:
        link_name = lk.name.split("/")[0]
        (collision,) = model.link_map[link_name].collisions
        mesh = trimesh.load(resolve_mesh(collision.geometry.mesh.filename, path), force="mesh")
        local = np.vstack([mesh.vertices, trimesh.sample.sample_surface(mesh, 2000, seed=1)[0]])
        origin = np.eye(4) if collision.origin is None else collision.origin
        for i in range(len(q)):
            frame = ref.fkine(qq[i], end=link_name, start="base_link").A @ origin
            world = local @ frame[:3, :3].T + frame[:3, 3]
            d = centre_distance(pts[i, lk.start], pts[i, lk.end], world)
            assert d.max() <= lk.radius_m + 1e-12, lk.name


# link -> collision elements (shape, its parameters, origin xyz, origin rpy); the file is
# written from this table and the samples are drawn from it, not from any loader
SHAPES = {
    "arm": [("cylinder", {"radius": 0.05, "length": 0.3}, (0.1, 0.0, 0.2), (0.4, -0.3, 1.1)),
            ("sphere", {"radius": 0.07}, (0.0, 0.1, 0.0), (0.0, 0.0, 0.0))],
    "hand": [("box", {"size": (0.04, 0.3, 0.1)}, (0.02, 0.0, 0.05), (1.2, 0.1, -0.5)),
             ("capsule", {"radius": 0.03, "length": 0.2}, (0.0, 0.0, 0.1), (0.0, math.pi / 2, 0.0)),
             ("mesh", {"scale": (0.5, 1.0, 2.0)}, (0.0, 0.05, 0.0), (0.2, 0.3, 0.4))],
}


def shapes_text(mesh_uri: str) -> str:
    def element(kind, par, xyz, rpy):
        if kind == "mesh":
            attrs = f'filename="{mesh_uri}" scale="{" ".join(map(str, par["scale"]))}"'
        else:
            attrs = " ".join(f'{k}="{" ".join(map(str, v)) if isinstance(v, tuple) else v}"'
                             for k, v in par.items())
        return (f'<collision><origin xyz="{" ".join(map(str, xyz))}" rpy="{" ".join(map(str, rpy))}"/>'
                f"<geometry><{kind} {attrs}/></geometry></collision>")

    links = "".join(f'<link name="{name}">{"".join(element(*e) for e in elems)}</link>'
                    for name, elems in SHAPES.items())
    return f"""<robot name="shapes"><link name="base"/>{links}
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0.3" rpy="0.1 0.2 0.3"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="elbow" type="continuous"><parent link="arm"/><child link="hand"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/><axis xyz="1 1 0"/></joint>
</robot>"""


def link_frame(link: str, q: np.ndarray) -> np.ndarray:
    """The shapes robot's link frames, written out from the joints above (axis-angle rotations)."""
    shoulder = (SE3.Trans(0, 0, 0.3) * SE3.RPY([0.1, 0.2, 0.3], order="zyx")
                * SE3.AngleAxis(q[0], [0, 1, 0]))
    if link == "arm":
        return shoulder.A
    return (shoulder * SE3.Trans(0.4, 0, 0) * SE3.AngleAxis(q[1], np.array([1, 1, 0]) / math.sqrt(2))).A


def unit_ball(rng, n: int) -> np.ndarray:
    """Points filling the unit ball, a third of them on its surface."""
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    scale = rng.uniform(0.0, 1.0, (n, 1)) ** (1 / 3)
    scale[: n // 3] = 1.0
    return d * scale


def solid_samples(kind: str, par: dict, rng, n: int = 3000) -> np.ndarray:
    """Points filling a primitive in its own frame, boundary included."""
    if kind == "sphere":
        return unit_ball(rng, n) * par["radius"]
    if kind == "box":
        u = rng.uniform(-1.0, 1.0, (n, 3))
        u[: n // 3] = np.sign(u[: n // 3])  # the corners
        return u * np.asarray(par["size"]) / 2
    r, half = par["radius"], par["length"] / 2
    disc = unit_ball(rng, n)[:, :2]
    disc[: n // 3] /= np.linalg.norm(disc[: n // 3], axis=1, keepdims=True)  # the rims
    body = np.column_stack([disc * r, rng.uniform(-half, half, n)])
    body[: n // 6, 2] = np.sign(body[: n // 6, 2]) * half
    if kind == "cylinder":
        return body
    caps = unit_ball(rng, n) * r  # a capsule: the cylinder and its two hemispheres
    return np.vstack([body, caps + [0, 0, half], caps - [0, 0, half]])


@pytest.fixture
def shapes_urdf(tmp_path):
    """The shapes robot in a ROS-like package tree ws/shapes_pkg/{urdf,meshes}."""
    pkg = tmp_path / "ws" / "shapes_pkg"
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "meshes").mkdir()
    blob = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    blob.vertices = blob.vertices * [1.0, 0.4, 0.2] + [0.01, 0.0, -0.02]
    blob.export(pkg / "meshes" / "blob.stl")
    path = pkg / "urdf" / "shapes.urdf"
    path.write_text(shapes_text("package://shapes_pkg/meshes/blob.stl"))
    return path


def test_primitive_and_mesh_capsules_contain_their_geometry(shapes_urdf):
    robot = robot_from_urdf(shapes_urdf, link_radius=0.01)
    assert robot.joint_names == ("shoulder", "elbow")
    np.testing.assert_array_equal(robot.limits, [[-2.0, 1.5], list(CONTINUOUS_LIMITS_RAD)])
    assert [lk.name for lk in robot.chain.links] == [
        "base", "arm/collision0", "arm/collision1", "hand/collision0", "hand/collision1", "hand/collision2"]
    # the base link has no geometry: its segment to the shoulder's origin, 0.3 m up
    base = robot.chain.links[0]
    assert base.radius_m == 0.01
    np.testing.assert_allclose(chain_points(robot, np.zeros(2))[[base.start, base.end]],
                               [[0, 0, 0], [0, 0, 0.3]], atol=1e-15)
    rng = np.random.default_rng(9)
    q = random_q(robot, rng, 4)
    pts = chain_points(robot, q)
    blob = trimesh.load(shapes_urdf.parent.parent / "meshes" / "blob.stl", force="mesh")
    blob_pts = np.vstack([blob.vertices, trimesh.sample.sample_surface(blob, 2000, seed=2)[0]])
    for lk in robot.chain.links[1:]:
        link_name, element = lk.name.split("/")
        kind, par, xyz, rpy = SHAPES[link_name][int(element[len("collision"):])]
        local = blob_pts * par["scale"] if kind == "mesh" else solid_samples(kind, par, rng)
        origin = (SE3.Trans(*xyz) * SE3.RPY(rpy, order="zyx")).A
        for i in range(len(q)):
            frame = link_frame(link_name, q[i]) @ origin
            world = local @ frame[:3, :3].T + frame[:3, 3]
            d = centre_distance(pts[i, lk.start], pts[i, lk.end], world)
            assert d.max() <= lk.radius_m + 1e-12, lk.name


def test_box_capsule_worked_example():
    # box 0.4 x 0.1 x 0.2: along x, half length 0.2, radius sqrt(0.05^2 + 0.1^2)
    c = box_capsule([0.4, 0.1, 0.2])
    assert c.a_m == (-0.2, 0.0, 0.0) and c.b_m == (0.2, 0.0, 0.0)
    assert c.radius_m == pytest.approx(math.sqrt(0.0125), abs=1e-15)


def test_points_capsule_of_a_round_cluster_is_one_sphere():
    # the vertices of a regular octahedron: no axis is better, the caps meet, one sphere
    c = points_capsule(np.vstack([np.eye(3), -np.eye(3)]) * 0.5 + [1.0, 2.0, 3.0])
    np.testing.assert_allclose(c.a_m, c.b_m, atol=1e-12)
    np.testing.assert_allclose(c.a_m, [1.0, 2.0, 3.0], atol=1e-12)
    assert c.radius_m == pytest.approx(0.5, rel=1e-8)


def test_tip_defaults_and_tree_errors():
    irb = XACRO / PUBLISHED[1][0]
    with pytest.raises(ValueError, match=r"irb140\.urdf: base_link 'base_link' has leaf links \['base', 'tool0'\] below it: give tip_link"):
        robot_from_urdf(irb)
    with pytest.raises(ValueError, match=r"irb140\.urdf: tip_link 'nowhere' is not a link of the file"):
        robot_from_urdf(irb, tip_link="nowhere")
    with pytest.raises(ValueError, match=r"irb140\.urdf: tip_link 'link_2' is not below base_link 'link_4'"):
        robot_from_urdf(irb, base_link="link_4", tip_link="link_2")
    # a sub-chain: from link_2 to link_4 there are joints 3 and 4
    sub = robot_from_urdf(irb, base_link="link_2", tip_link="link_4")
    assert sub.joint_names == ("joint_3", "joint_4")


def write_urdf(tmp_path: Path, joint_type: str, extra: str = "") -> Path:
    path = tmp_path / "two.urdf"
    path.write_text(f"""<robot name="two">
  <link name="a"/><link name="b"/><link name="c"/>
  <joint name="first" type="revolute"><parent link="a"/><child link="b"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="second" type="{joint_type}"><parent link="b"/><child link="c"/>
    <origin xyz="0.2 0 0"/><axis xyz="1 0 0"/>{extra}</joint>
</robot>""")
    return path


@pytest.mark.parametrize("kind", ["prismatic", "planar", "floating"])
def test_unsupported_joints_are_named(tmp_path, kind):
    path = write_urdf(tmp_path, kind, '<limit lower="0" upper="0.1" effort="1" velocity="1"/>')
    with pytest.raises(ValueError, match=rf"two\.urdf: {kind} joint 'second' is not supported") as err:
        robot_from_urdf(path)
    assert "\n" not in str(err.value)


def test_joint_errors(tmp_path):
    with pytest.raises(ValueError, match=r"two\.urdf: revolute joint 'second' has no <limit>"):
        robot_from_urdf(write_urdf(tmp_path, "revolute"))
    mimic = '<limit lower="-1" upper="1" effort="1" velocity="1"/><mimic joint="first"/>'
    with pytest.raises(ValueError, match=r"two\.urdf: revolute joint 'second' mimics 'first'"):
        robot_from_urdf(write_urdf(tmp_path, "revolute", mimic))
    bad = '<limit lower="1" upper="-1" effort="1" velocity="1"/>'
    with pytest.raises(ValueError, match=r"two\.urdf: revolute joint 'second' has <limit> lower 1.0 upper -1.0"):
        robot_from_urdf(write_urdf(tmp_path, "revolute", bad))
    ok = robot_from_urdf(write_urdf(tmp_path, "continuous"))
    np.testing.assert_array_equal(ok.limits, [[-1.0, 1.0], [-2 * np.pi, 2 * np.pi]])


def test_file_errors(tmp_path):
    with pytest.raises(ValueError, match=r"missing\.urdf: <robot> cannot be read"):
        robot_from_urdf(tmp_path / "missing.urdf")
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(ValueError, match=r"broken\.urdf: <robot> cannot be read"):
        robot_from_urdf(broken)
    path = tmp_path / "mesh.urdf"
    path.write_text(shapes_text("meshes/none.stl"))
    with pytest.raises(ValueError, match=r"mesh\.urdf: link 'hand' <collision> 2 mesh 'meshes/none.stl' cannot be loaded"):
        robot_from_urdf(path)
