"""Robots from URDF files (read with yourdfpy): the serial chain from a base link to a tip link.

* Joints: ``revolute`` and ``continuous`` joints move, ``fixed`` joints fold into the
  constants of the chain; a joint about an axis ``u`` becomes ``R_u Rz(q) R_u^T``
  (:func:`cgaplan.model.robot.revolute_about`).  Limits come from ``<limit>``; a
  continuous joint has none in the file and gets [-2π, 2π] (two full turns, so a
  path may wind through ±π without a jump).  ``prismatic``, ``planar`` and
  ``floating`` joints, and mimic joints, on the chain are refused.
* Links: each ``<collision>`` element of a link on the chain becomes a capsule (a
  cylisphere, the paper's link model): a cylinder or a ``<capsule>`` the segment
  along its axis with its radius; a sphere a zero-length segment; a box the
  segment along its longest axis with the half diagonal of the other two as
  radius; a mesh the segment along its principal axis with the radius that covers
  every vertex (:func:`points_capsule`).  All are conservative: the capsule contains
  the geometry.  A link without collision geometry gets the segment from its frame
  origin to the next link's origin (to the tool point, for the tip), with
  ``link_radius``, as D-H robots do.  Links off the chain are ignored.
* Mesh files: a relative name from the URDF's folder; ``file://`` and absolute
  paths as they are; ``package://pkg/rest`` by searching upward from the URDF's
  folder for a folder ``pkg`` holding ``rest`` (the folder itself or a child of an
  ancestor), and failing that for the nearest ancestor holding ``rest`` (the
  URDF's own package under another name, as in roboticstoolbox's data).
"""

from __future__ import annotations

import io
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cgaplan.model.robot import (ChainPoint, Link, Pose, Robot, SerialChain, matrix4,
                                 revolute_about, vector3)

CONTINUOUS_LIMITS_RAD = (-2.0 * math.pi, 2.0 * math.pi)
_MOVING = ("revolute", "continuous")


@dataclass(frozen=True)
class Capsule:
    """The segment from ``a_m`` to ``b_m`` swept by a sphere of ``radius_m``."""

    a_m: tuple[float, float, float]
    b_m: tuple[float, float, float]
    radius_m: float


def cylinder_capsule(radius_m: float, length_m: float) -> Capsule:
    """The capsule of a cylinder (or of a URDF ``<capsule>``) along z, centred: same radius and axis.

    >>> cylinder_capsule(0.05, 0.4)
    Capsule(a_m=(0.0, 0.0, -0.2), b_m=(0.0, 0.0, 0.2), radius_m=0.05)
    """
    h = 0.5 * float(length_m)
    return Capsule((0.0, 0.0, -h), (0.0, 0.0, h), float(radius_m))


def sphere_capsule(radius_m: float) -> Capsule:
    """A sphere at the origin: a zero-length segment.

    >>> sphere_capsule(0.1).radius_m
    0.1
    """
    return Capsule((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), float(radius_m))


def box_capsule(size_m) -> Capsule:
    """The capsule along a centred box's longest axis, radius the half diagonal of its cross-section.

    Every point of the box is within its half length along that axis and within the
    cross-section's half diagonal of it, so the capsule contains the box.

    >>> c = box_capsule([0.1, 0.2, 0.6])   # radius sqrt(0.05**2 + 0.1**2) = 0.1118...
    >>> c.a_m, c.b_m, round(c.radius_m, 12)
    ((0.0, 0.0, -0.3), (0.0, 0.0, 0.3), 0.111803398875)
    """
    size = np.abs(np.asarray(size_m, dtype=float))
    axis = int(np.argmax(size))
    others = np.delete(size, axis)
    a, b = np.zeros(3), np.zeros(3)
    a[axis], b[axis] = -0.5 * size[axis], 0.5 * size[axis]
    return Capsule(vector3(a), vector3(b), float(0.5 * np.hypot(others[0], others[1])))


def points_capsule(points_m) -> Capsule:
    """A capsule containing every point: along the principal axis through their centroid.

    With axial coordinates ``t_i`` and distances ``rho_i`` from the axis, the radius is
    ``r = max rho_i`` and point ``i`` lies within ``r`` of a segment ``[s0, s1]`` once
    ``s0 <= t_i + h_i`` and ``s1 >= t_i - h_i``, ``h_i = sqrt(r^2 - rho_i^2)``: so
    ``s0 = min(t_i + h_i)``, ``s1 = max(t_i - h_i)``, or their midpoint when ``s0 > s1``
    (then one sphere covers all).  A mesh's faces lie in the convex hull of its
    vertices, which the (convex) capsule contains.  The radius is inflated by one part
    in 10^9 so that rounding cannot leave a point outside.

    Four points on the x axis and either side of it: axis x, radius 1, and the end
    points (0, 0, 0) and (4, 0, 0) are covered by the caps of the segment from 1 to 3.

    >>> c = points_capsule([[0, 0, 0], [4, 0, 0], [2, 1, 0], [2, -1, 0]])
    >>> sorted([round(c.a_m[0], 12), round(c.b_m[0], 12)]), round(c.radius_m, 6)
    ([1.0, 3.0], 1.0)
    """
    p = np.asarray(points_m, dtype=float).reshape(-1, 3)
    centre = p.mean(axis=0)
    d = p - centre
    axis = np.linalg.svd(d, full_matrices=False)[2][0]
    t = d @ axis
    rho = np.linalg.norm(d - t[:, None] * axis, axis=1)
    r = float(rho.max())
    h = np.sqrt(np.maximum(r * r - rho * rho, 0.0))
    s0, s1 = float(np.min(t + h)), float(np.max(t - h))
    if s0 > s1:
        s0 = s1 = 0.5 * (s0 + s1)
    return Capsule(vector3(centre + s0 * axis), vector3(centre + s1 * axis), r * (1.0 + 1e-9))


def place_capsule(capsule: Capsule, transform) -> Capsule:
    """The capsule moved by a rigid ``transform`` (4x4): ends transformed, radius kept.

    >>> place_capsule(sphere_capsule(0.1), np.diag([1.0, 1.0, 1.0, 1.0])).a_m
    (0.0, 0.0, 0.0)
    """
    t = np.asarray(transform, dtype=float)
    a = t[:3, :3] @ np.asarray(capsule.a_m) + t[:3, 3]
    b = t[:3, :3] @ np.asarray(capsule.b_m) + t[:3, 3]
    return Capsule(vector3(a), vector3(b), capsule.radius_m)


def resolve_mesh(filename: str, urdf_path: Path) -> Path:
    """The file a URDF ``<mesh filename>`` names (see the module docstring for ``package://``)."""
    folder = urdf_path.resolve().parent
    if filename.startswith("package://"):
        pkg, _, rest = filename[len("package://"):].partition("/")
        ancestors = [folder, *folder.parents]
        for d in ancestors:
            for cand in ((d / rest) if d.name == pkg else None, d / pkg / rest):
                if cand is not None and cand.is_file():
                    return cand
        for d in ancestors:
            if (d / rest).is_file():
                return d / rest
        raise FileNotFoundError(f"no folder {pkg!r} holding {rest!r} above {folder}, "
                                f"nor any folder above holding {rest!r}")
    path = Path(filename[len("file://"):] if filename.startswith("file://") else filename)
    path = path if path.is_absolute() else folder / path
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist")
    return path


def _fail(path: Path, element: str, message: str) -> ValueError:
    """One line: the file, then the element and what is wrong with it."""
    return ValueError(" ".join(f"{path}: {element} {message}".split()))


def _load(path: Path):
    """The yourdfpy model of ``path``, without meshes or scene graph.

    The XML is parsed strictly first: yourdfpy would recover from a broken file.
    yourdfpy does not know ``<capsule>``; it has a cylinder's radius and length and the
    same capsule (:func:`cylinder_capsule`), so it is read as one.
    """
    import yourdfpy

    try:
        text = path.read_bytes()
        root = ET.fromstring(text)
        capsules = [shape for g in root.iter("geometry") for shape in g.findall("capsule")]
        for shape in capsules:
            shape.tag = "cylinder"
        if capsules:
            text = ET.tostring(root)
        return yourdfpy.URDF.load(io.BytesIO(text), build_scene_graph=False, load_meshes=False,
                                  build_collision_scene_graph=False, load_collision_meshes=False)
    except Exception as exc:  # yourdfpy and the XML parser raise many kinds; one message for all
        raise _fail(path, "<robot>", f"cannot be read ({type(exc).__name__}: {exc})") from None


def _joint_path(path: Path, model, base_link: str | None, tip_link: str | None) -> list:
    """The URDF joints from ``base_link`` down to ``tip_link``, in chain order."""
    parent_joint = {j.child: j for j in model.robot.joints}
    children: dict[str, list] = {}
    for j in model.robot.joints:
        children.setdefault(j.parent, []).append(j)
    links = [link.name for link in model.robot.links]
    if base_link is None:
        roots = [name for name in links if name not in parent_joint]
        if len(roots) != 1:
            raise _fail(path, "<robot>", f"has root links {roots}, not one: give base_link")
        base_link = roots[0]
    for role, name in (("base_link", base_link), ("tip_link", tip_link)):
        if name is not None and name not in model.link_map:
            raise _fail(path, f"{role} {name!r}", f"is not a link of the file (links: {links})")
    if tip_link is None:
        leaves, stack, seen = [], [base_link], set()
        while stack:
            name = stack.pop()
            if name in seen:
                raise _fail(path, f"link {name!r}", "is reached twice: the joints form a loop")
            seen.add(name)
            below = children.get(name, [])
            leaves += [] if below else [name]
            stack += [j.child for j in below]
        if len(leaves) != 1:
            raise _fail(path, f"base_link {base_link!r}",
                        f"has leaf links {sorted(leaves)} below it: give tip_link")
        tip_link = leaves[0]
    joints: list = []
    name = tip_link
    while name != base_link:
        if name not in parent_joint or len(joints) > len(links):
            raise _fail(path, f"tip_link {tip_link!r}", f"is not below base_link {base_link!r}")
        joints.append(parent_joint[name])
        name = parent_joint[name].parent
    if not joints:
        raise _fail(path, f"tip_link {tip_link!r}", "is base_link: there is no chain between them")
    return joints[::-1]


def _limits(path: Path, joint) -> tuple[float, float]:
    element = f"{joint.type} joint {joint.name!r}"
    if joint.type == "continuous":
        return CONTINUOUS_LIMITS_RAD
    if joint.limit is None:
        raise _fail(path, element, "has no <limit>")
    lo = 0.0 if joint.limit.lower is None else float(joint.limit.lower)  # URDF: defaults 0
    hi = 0.0 if joint.limit.upper is None else float(joint.limit.upper)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise _fail(path, element, f"has <limit> lower {lo} upper {hi}, not an interval")
    return lo, hi


def _geometry_capsule(path: Path, link_name: str, n: int, collision) -> Capsule:
    """Collision element ``n`` of a link as a capsule in the link's frame."""
    import trimesh

    element = f"link {link_name!r} <collision> {n}"
    g = collision.geometry
    if g is None:
        raise _fail(path, element, "has no <geometry>")
    if g.cylinder is not None:
        shape = cylinder_capsule(g.cylinder.radius, g.cylinder.length)
    elif g.sphere is not None:
        shape = sphere_capsule(g.sphere.radius)
    elif g.box is not None:
        shape = box_capsule(g.box.size)
    elif g.mesh is not None:
        try:
            file = resolve_mesh(g.mesh.filename, path)
            mesh = trimesh.load_mesh(file, process=False)
            vertices = np.asarray(mesh.vertices, dtype=np.float64)
        except Exception as exc:  # missing file, unknown format, broken mesh
            raise _fail(path, f"{element} mesh {g.mesh.filename!r}",
                        f"cannot be loaded ({type(exc).__name__}: {exc})") from None
        if vertices.size == 0:
            raise _fail(path, f"{element} mesh {g.mesh.filename!r}", "has no vertices")
        scale = np.ones(3) if g.mesh.scale is None else np.asarray(g.mesh.scale, dtype=np.float64)
        shape = points_capsule(vertices * scale)
    else:
        raise _fail(path, element, "has no sphere, cylinder, capsule, box or mesh")
    return place_capsule(shape, np.eye(4) if collision.origin is None else collision.origin)


class _Body:
    """Chain points (each kept once) and links, built up link by link."""

    def __init__(self) -> None:
        self.points: list[ChainPoint] = []
        self.index: dict[ChainPoint, int] = {}
        self.links: list[Link] = []

    def point(self, joint: int, frame: np.ndarray, v) -> int:
        p = ChainPoint(joint, vector3(frame[:3, :3] @ np.asarray(v, dtype=float) + frame[:3, 3]))
        if p not in self.index:
            self.index[p] = len(self.points)
            self.points.append(p)
        return self.index[p]

    def link(self, a: int, b: int, radius_m: float, name: str) -> None:
        self.links.append(Link(a, b, radius_m, name))


def robot_from_urdf(path: str | Path, base_link: str | None = None, tip_link: str | None = None,
                    tool: Pose | None = None, link_radius: float | None = None,
                    name: str | None = None) -> Robot:
    """The robot of a URDF file: the chain from ``base_link`` to ``tip_link``, its collision capsules.

    ``base_link`` defaults to the root link and ``tip_link`` to the only leaf below it;
    ``tool`` is the tool frame in the tip link's frame (its origin is the tracked
    point); ``link_radius`` (default 0) the radius of the frame-origin segments of
    links without collision geometry; ``name`` defaults to the URDF's robot name.  The
    base link's frame is the world.  Every problem is a ValueError naming the file
    and the element.
    """
    path = Path(path)
    model = _load(path)
    joints = _joint_path(path, model, base_link, tip_link)
    radius = 0.0 if link_radius is None else float(link_radius)
    if not (math.isfinite(radius) and radius >= 0.0):
        raise _fail(path, f"link_radius {link_radius}", "is not a radius >= 0")

    acc = np.eye(4)  # the current link's frame in G_k
    k = 0
    consts, limits, names = [], [], []
    frames = [(joints[0].parent, 0, acc)]  # (link, joint index k, its frame in G_k)
    steps = []  # whether each joint's origin moves the next link's origin away
    for j in joints:
        element = f"{j.type} joint {j.name!r}"
        origin = np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=float)
        steps.append(bool(np.any(origin[:3, 3] != 0.0)))
        if j.type == "fixed":
            acc = acc @ origin
        elif j.type in _MOVING:
            if j.mimic is not None:
                raise _fail(path, element, f"mimics {j.mimic.joint!r}: mimic joints are not supported")
            try:
                pre, acc = revolute_about(j.axis, acc @ origin, np.eye(4))
            except ValueError as exc:
                raise _fail(path, element, f"has a bad <axis> ({exc})") from None
            consts.append(pre)
            limits.append(_limits(path, j))
            names.append(j.name)
            k += 1
        else:
            raise _fail(path, element, "is not supported (only revolute, continuous and fixed joints)")
        frames.append((j.child, k, acc))
    if not consts:
        raise _fail(path, f"tip_link {frames[-1][0]!r}", f"has no revolute or continuous joint above it "
                    f"from {frames[0][0]!r}")
    consts.append(acc)
    tool_t = np.eye(4) if tool is None else tool.matrix()

    body = _Body()
    m = len(consts) - 1
    for n, (link_name, kl, frame) in enumerate(frames):
        collisions = model.link_map[link_name].collisions
        for c, collision in enumerate(collisions):
            cap = _geometry_capsule(path, link_name, c, collision)
            a = body.point(kl, frame, cap.a_m)
            body.link(a, body.point(kl, frame, cap.b_m), cap.radius_m, f"{link_name}/collision{c}")
        if collisions:
            continue
        # as for D-H rows: a segment to the next origin unless the joint does not move it
        if n + 1 < len(frames) and steps[n]:
            _, kn, nxt = frames[n + 1]
            start = body.point(kl, frame, np.zeros(3))
            body.link(start, body.point(kn, nxt, np.zeros(3)), radius, link_name)
        elif n + 1 == len(frames) and np.any(tool_t[:3, 3] != 0.0):
            start = body.point(kl, frame, np.zeros(3))
            body.link(start, body.point(m, frame, tool_t[:3, 3]), radius, link_name)
    tracked = body.point(m, consts[-1], tool_t[:3, 3])
    if tracked != len(body.points) - 1:
        body.points.append(body.points[tracked])  # the tracked point goes last
    chain = SerialChain(constants=tuple(matrix4(c) for c in consts), limits_rad=tuple(limits),
                        points=tuple(body.points), links=tuple(body.links),
                        joint_names=tuple(names), tool=matrix4(tool_t))
    return Robot(name=name or model.robot.name, given_chain=chain)



def velocity_limits_of(path: str | Path, joint_names: tuple[str, ...]) -> tuple[float, ...] | None:
    """The file's ``<limit velocity>`` of each named joint, rad/s; None unless every joint has one > 0.

    (URDF has no acceleration limit: those come from the scenario.)
    """
    model = _load(Path(path))
    joints = {j.name: j for j in model.robot.joints}
    out = []
    for name in joint_names:
        limit = getattr(joints.get(name), "limit", None)
        v = getattr(limit, "velocity", None)
        if v is None or not math.isfinite(float(v)) or float(v) <= 0.0:
            return None
        out.append(float(v))
    return tuple(out)
