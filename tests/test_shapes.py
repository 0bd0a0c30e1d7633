"""Obstacle shapes: capsule distances against coal, hand-worked cases, golden-section minima,
the compiled versions against the numpy ones, and the mesh cover against coal's exact check."""

import doctest

import numpy as np
import pytest

coal = pytest.importorskip("coal")
trimesh = pytest.importorskip("trimesh")

from cgaplan.model import mesh as mesh_module  # noqa: E402
from cgaplan.model import shapes  # noqa: E402
from cgaplan.model.mesh import (  # noqa: E402
    Mesh, capsule_mesh_distance, clipped_bounds, cover_mesh, load_mesh, triangle_box_overlap,
    winding_number)
from cgaplan.model.shapes import (  # noqa: E402
    Box, Capsule, Cylinder, Plane, Sphere, capsule_box_distance, capsule_box_distance_nb,
    capsule_capsule_distance, capsule_capsule_distance_nb, capsule_cylinder_distance,
    capsule_cylinder_distance_nb, capsule_plane_distance, capsule_plane_distance_nb,
    capsule_sphere_distance, capsule_sphere_distance_nb, point_box_distance, point_cylinder_distance,
    rpy_matrix, segment_box_distance, segment_cylinder_distance, to_box_frame)

NUMPY = {"sphere": capsule_sphere_distance, "capsule": capsule_capsule_distance,
         "box": capsule_box_distance, "cylinder": capsule_cylinder_distance,
         "plane": capsule_plane_distance}
COMPILED = {"sphere": capsule_sphere_distance_nb, "capsule": capsule_capsule_distance_nb,
            "box": capsule_box_distance_nb, "cylinder": capsule_cylinder_distance_nb,
            "plane": capsule_plane_distance_nb}


# --- coal as the independent source -----------------------------------------------------

def z_to(direction):
    """A rotation taking z to ``direction`` (coal's capsules and cylinders lie along z)."""
    z = np.asarray(direction, dtype=float)
    if not np.any(z):
        return np.eye(3)
    z = z / np.linalg.norm(z)
    x = np.cross([1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0], z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def coal_capsule(p1, p2, radius):
    return (coal.Capsule(float(radius), float(np.linalg.norm(p2 - p1))),
            coal.Transform3s(z_to(p2 - p1), (p1 + p2) / 2))


def coal_shape(shape):
    if isinstance(shape, Sphere):
        return coal.Sphere(shape.radius_m), coal.Transform3s(np.eye(3), shape.center_m)
    if isinstance(shape, Capsule):
        return coal_capsule(shape.a_m, shape.b_m, shape.radius_m)
    if isinstance(shape, Box):
        return coal.Box(*(2 * shape.half_size_m)), coal.Transform3s(shape.rotation, shape.center_m)
    if isinstance(shape, Cylinder):
        return (coal.Cylinder(shape.radius_m, 2 * shape.half_length_m),
                coal.Transform3s(z_to(shape.axis), shape.center_m))
    # coal's half-space is the solid side n . x <= d
    return coal.Halfspace(shape.normal, float(shape.normal @ shape.point_m)), coal.Transform3s()


def coal_distance(p1, p2, radius, shape):
    request = coal.DistanceRequest()
    request.gjk_tolerance = request.epa_tolerance = 1e-12
    request.gjk_max_iterations = request.epa_max_iterations = 1000
    g1, t1 = coal_capsule(p1, p2, radius)
    g2, t2 = coal_shape(shape)
    return coal.distance(g1, t1, g2, t2, request, coal.DistanceResult())


def random_shape(kind, rng):
    c = rng.uniform(-0.3, 0.3, 3)
    if kind == "sphere":
        return Sphere(c, rng.uniform(0.05, 0.5))
    if kind == "capsule":
        return Capsule(c, c + rng.normal(size=3) * 0.4, rng.uniform(0.02, 0.3))
    if kind == "box":
        return Box.from_size(c, rng.uniform(0.1, 1.0, 3), rng.uniform(-180, 180, 3))
    if kind == "cylinder":
        return Cylinder.from_length(c, rng.normal(size=3), rng.uniform(0.1, 1.2), rng.uniform(0.05, 0.5))
    return Plane(c, rng.normal(size=3))


def random_links(rng, n):
    """Capsules around the origin, a good share of them overlapping a shape placed there."""
    p1 = rng.uniform(-0.7, 0.7, (n, 3))
    p2 = p1 + rng.normal(size=(n, 3)) * rng.uniform(0.0, 1.2, (n, 1))
    return p1, p2, rng.uniform(0.01, 0.2, n)


def poses(kind, seed, n_shapes=15, per_shape=20):
    rng = np.random.default_rng(seed)
    for _ in range(n_shapes):
        yield random_shape(kind, rng), *random_links(rng, per_shape)


def segment_clear(kind, p1, p2, shape):
    """Whether the segment itself stays outside the shape (then the penetration is exact)."""
    if kind == "box":
        return segment_box_distance(p1, p2, shape) > 0
    if kind == "cylinder":
        return segment_cylinder_distance(p1, p2, shape) > 0
    return np.ones(len(p1), dtype=bool)


@pytest.mark.parametrize("kind", list(NUMPY))
def test_against_coal_on_random_poses(kind):
    n_clear = n_overlap = 0
    for shape, p1, p2, rl in poses(kind, seed=7):
        ours = NUMPY[kind](p1, p2, rl, shape)
        ref = np.array([coal_distance(a, b, r, shape) for a, b, r in zip(p1, p2, rl)])
        clear = (ref > 0) | (ours > 0)
        np.testing.assert_allclose(ours[clear], ref[clear], rtol=0, atol=1e-7)
        # overlapping: both say so, with the same depth where ours is exact
        hit = ~clear
        assert np.all(ours[hit] <= 0) and np.all(ref[hit] <= 0)
        exact = hit & segment_clear(kind, p1, p2, shape)
        np.testing.assert_allclose(ours[exact], ref[exact], rtol=0, atol=1e-6)
        # once the segment enters the solid ours is the deepest point's depth: never deeper
        assert np.all(ours[hit & ~exact] >= ref[hit & ~exact] - 1e-6)
        n_clear += clear.sum()
        n_overlap += hit.sum()
    assert n_clear >= 60 and n_overlap >= 20  # both regimes really exercised


def golden_minimum(f, rows, n_starts=400, steps=120):
    """Least ``f(t)`` on [0, 1] of a convex ``f`` (``t`` of shape (rows, k)), by dense sampling
    then golden-section search: an independent reference for the minimum over the segment."""
    grid = np.linspace(0, 1, n_starts)
    values = f(np.broadcast_to(grid, (rows, n_starts)))
    k = np.argmin(values, axis=1)
    lo, hi = grid[np.maximum(k - 1, 0)], grid[np.minimum(k + 1, n_starts - 1)]
    ratio = (np.sqrt(5) - 1) / 2
    for _ in range(steps):
        c, d = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
        left = f(c[:, None])[:, 0] < f(d[:, None])[:, 0]
        hi, lo = np.where(left, d, hi), np.where(left, lo, c)
    return np.minimum(f(((lo + hi) / 2)[:, None])[:, 0], values.min(axis=1))


@pytest.mark.parametrize("kind", ["box", "cylinder"])
def test_segment_minimum_matches_golden_section_inside_and_out(kind):
    point_sdf = ((lambda q, s: point_box_distance(to_box_frame(q, s), s.half_size_m))
                 if kind == "box" else point_cylinder_distance)
    segment = segment_box_distance if kind == "box" else segment_cylinder_distance
    inside = 0
    for shape, p1, p2, _ in poses(kind, seed=11, n_shapes=10, per_shape=30):
        def along(t, p1=p1, p2=p2, shape=shape):
            return point_sdf(p1[:, None, :] + t[..., None] * (p2 - p1)[:, None, :], shape)
        ref = golden_minimum(along, len(p1))
        ours = segment(p1, p2, shape)
        # the box is exact; the cylinder stops on a certified 1e-12 m gap or a 1e-10 bracket
        tol = 1e-12 + 1e-10 * np.linalg.norm(p2 - p1, axis=1) if kind == "cylinder" else 1e-12
        assert np.all(ours >= ref - 1e-12)  # never below the minimum
        assert np.all(ours <= ref + tol)
        inside += np.sum(ref < 0)
    assert inside >= 30


# --- hand-worked cases -------------------------------------------------------------------

def test_capsule_above_a_box_parallel_to_its_top_face():
    # a 2 m cube, a link along x 0.5 m above its top face (z = 1), radius 0.1
    cube = Box.from_size([0, 0, 0], [2, 2, 2])
    assert capsule_box_distance([-3, 0, 1.5], [3, 0, 1.5], 0.1, cube) == pytest.approx(0.4, abs=1e-15)
    # the same after turning cube and link together by 30 degrees about z, then moving them
    r = rpy_matrix(0, 0, np.radians(30))
    turned = Box.from_size([1, 2, 3], [2, 2, 2], [0, 0, 30])
    p1, p2 = r @ [-3, 0, 1.5] + [1, 2, 3], r @ [3, 0, 1.5] + [1, 2, 3]
    assert capsule_box_distance(p1, p2, 0.1, turned) == pytest.approx(0.4, abs=1e-14)
    # past the edge x = 1: nearest box point (1, 0, 1), |(1, 0, 0.5)| - 0.1
    assert capsule_box_distance([2, 0, 1.5], [4, 0, 1.5], 0.1, cube) == pytest.approx(np.sqrt(1.25) - 0.1)
    # straight through a 2 x 1 x 1 box: the centre is 0.5 deep
    slab = Box.from_size([0, 0, 0], [2, 1, 1])
    assert capsule_box_distance([-2, 0, 0], [2, 0, 0], 0.1, slab) == pytest.approx(-0.6)


def test_segment_crossing_a_plane():
    floor = Plane([0, 0, 0], [0, 0, 1])
    # from 1 m above to 0.5 m below: the deepest end is 0.5 deep, plus the 0.1 radius
    assert capsule_plane_distance([0, 0, 1], [1, 0, -0.5], 0.1, floor) == pytest.approx(-0.6)
    # a wall x = 2 facing -x: the end at x = 1.5 is 0.5 in front of it
    wall = Plane([2, 0, 0], [-1, 0, 0])
    assert capsule_plane_distance([0, 0, 0], [1.5, 3, 0], 0.1, wall) == pytest.approx(0.4)
    assert coal_distance(np.array([0, 0, 1.0]), np.array([1, 0, -0.5]), 0.1, floor) == pytest.approx(-0.6)


def test_parallel_capsules():
    # overlapping in x, 1 m apart: 1 - 0.1 - 0.2
    side = Capsule([1, 1, 0], [3, 1, 0], 0.2)
    assert capsule_capsule_distance([0, 0, 0], [2, 0, 0], 0.1, side) == pytest.approx(0.7)
    # staggered: from (2, 0, 0) to (3, 1, 0), sqrt(2) - 0.3
    ahead = Capsule([3, 1, 0], [5, 1, 0], 0.2)
    assert capsule_capsule_distance([0, 0, 0], [2, 0, 0], 0.1, ahead) == pytest.approx(np.sqrt(2) - 0.3)
    # on one line, a 2 m gap; anti-parallel directions give the same
    inline = Capsule([4, 0, 0], [3, 0, 0], 0.2)
    assert capsule_capsule_distance([0, 0, 0], [1, 0, 0], 0.1, inline) == pytest.approx(1.7)
    # a zero-length link is a ball: 1 m above the middle of the obstacle's segment
    assert capsule_capsule_distance([2, 2, 0], [2, 2, 0], 0.1, side) == pytest.approx(0.7)
    # crossing at right angles, 0.5 apart in z
    across = Capsule([1, -1, 0.5], [1, 1, 0.5], 0.2)
    assert capsule_capsule_distance([0, 0, 0], [2, 0, 0], 0.1, across) == pytest.approx(0.2)


def test_cylinder_by_hand():
    post = Cylinder.from_length([0, 0, 1], [0, 0, 1], 2.0, 0.25)  # z from 0 to 2, radius 0.25
    # over the top cap, 0.5 m above it
    assert capsule_cylinder_distance([-1, 0, 2.5], [1, 0, 2.5], 0.05, post) == pytest.approx(0.45)
    # beside the side wall, parallel to the axis
    assert capsule_cylinder_distance([1, 0, 1.0], [1, 0, 3], 0.05, post) == pytest.approx(0.7)
    # off the rim: from (1, 0, 3) the nearest point is (0.25, 0, 2)
    assert capsule_cylinder_distance([1, 0, 3], [3, 0, 3], 0.05, post) == pytest.approx(1.25 - 0.05)
    # through the axis at mid height: 0.25 deep
    assert capsule_cylinder_distance([-1, 0, 1], [1, 0, 1], 0.05, post) == pytest.approx(-0.3)
    # the tilted axis is normalised
    assert np.allclose(Cylinder([0, 0, 0], [0, 3, 4], 1, 1).axis, [0, 0.6, 0.8])


def test_sphere_is_eq_10():
    ball = Sphere([1, 3, 0], 1.0)
    assert capsule_sphere_distance([0, 0, 0], [4, 0, 0], 0.5, ball) == pytest.approx(1.5)
    assert capsule_sphere_distance([0, 0, 0], [4, 0, 0], 0.5, Sphere([1, 1, 0], 1.0)) == pytest.approx(-0.5)


def test_rpy_is_urdf_zyx():
    spatialmath = pytest.importorskip("spatialmath.base")
    rng = np.random.default_rng(3)
    for roll, pitch, yaw in rng.uniform(-np.pi, np.pi, (20, 3)):
        np.testing.assert_allclose(rpy_matrix(roll, pitch, yaw),
                                   spatialmath.rpy2r(roll, pitch, yaw, order="zyx"), atol=1e-15)
    # pitch alone turns z towards x
    np.testing.assert_allclose(rpy_matrix(0, np.pi / 2, 0) @ [0, 0, 1], [1, 0, 0], atol=1e-15)


def test_records_validate_and_are_read_only():
    with pytest.raises(ValueError, match="cylinder axis"):
        Cylinder([0, 0, 0], [0, 0, 0], 1, 1)
    with pytest.raises(ValueError, match="plane normal"):
        Plane([0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="sphere radius"):
        Sphere([0, 0, 0], -1)
    with pytest.raises(ValueError, match="box half size"):
        Box.from_size([0, 0, 0], [1, -1, 1])
    with pytest.raises(ValueError, match="rotation"):
        Box([0, 0, 0], [1, 1, 1], np.diag([1, 1, -1]))
    with pytest.raises(ValueError, match="capsule a"):
        Capsule([0, 0], [1, 1, 1], 0.1)
    with pytest.raises(ValueError, match="finite"):
        Sphere([0, np.nan, 0], 1)
    box = Box.from_size([0, 0, 0], [2, 4, 6], [0, 0, 90])
    assert box.half_size_m.tolist() == [1, 2, 3]
    with pytest.raises(ValueError):
        box.center_m[0] = 1.0


def test_docstring_examples():
    for module in (shapes, mesh_module):
        assert doctest.testmod(module).failed == 0


# --- compiled versions equal the numpy reference ----------------------------------------

def special_links():
    """Degenerate and aligned cases: zero length, along an axis, in a face plane, through the centre."""
    p1 = np.array([[0.2, 0.1, 0.0], [-2, 0, 0], [-2, 0.5, 0.5], [0, 0, 2], [0.3, 0.3, 0.3], [0, 0, 0]])
    p2 = np.array([[0.2, 0.1, 0.0], [2, 0, 0], [2, 0.5, 0.5], [0, 0, -2], [0.3, 0.3, 0.3], [0, 0, 1e-12]])
    return p1, p2, np.full(len(p1), 0.05)


@pytest.mark.parametrize("kind", list(NUMPY))
def test_compiled_equals_numpy(kind):
    rng = np.random.default_rng(5)
    fixed = {"sphere": Sphere([0, 0, 0], 0.5), "capsule": Capsule([0, 0, -1], [0, 0, 1], 0.5),
             "box": Box([0, 0, 0], [1, 0.5, 0.5], np.eye(3)),
             "cylinder": Cylinder([0, 0, 0], [0, 0, 1], 1.0, 0.5), "plane": Plane([0, 0, 0], [0, 0, 1])}
    cases = [(fixed[kind], *special_links())] + list(poses(kind, seed=9, n_shapes=10, per_shape=30))
    for shape, p1, p2, rl in cases:
        ref = NUMPY[kind](p1, p2, rl, shape)
        got = np.array([COMPILED[kind](*a, *b, r, *shape.packed()) for a, b, r in zip(p1, p2, rl)])
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)


# --- meshes -------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def l_bracket(tmp_path_factory):
    """An L, the union of two overlapping boxes (a 0.6 x 0.2 x 0.2 foot and a 0.2 x 0.2 x 0.6
    upright standing in it), as an STL file of their two closed shells."""
    foot = trimesh.creation.box((0.6, 0.2, 0.2))
    leg = trimesh.creation.box((0.2, 0.2, 0.6))
    leg.apply_translation((-0.2, 0, 0.3))
    path = tmp_path_factory.mktemp("meshes") / "bracket.stl"
    trimesh.util.concatenate([foot, leg]).export(path)
    return path


@pytest.fixture(scope="module")
def ball_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("meshes") / "ball.obj"
    trimesh.creation.icosphere(2, 0.25).export(path)
    return path


def real_mesh_file():
    rtbdata = pytest.importorskip("rtbdata")
    from pathlib import Path
    path = Path(rtbdata.__file__).parent / "meshes" / "puma_560" / "link3.stl"
    if not path.exists():
        pytest.skip("rtbdata has no PUMA 560 link meshes")
    return path


def test_load_mesh_places_it_urdf_style(l_bracket):
    raw = trimesh.load(l_bracket, force="mesh")
    placed = load_mesh(l_bracket, xyz_m=(1, 2, 3), rpy_deg=(10, 20, 30), scale=2.0)
    expected = 2.0 * raw.vertices @ rpy_matrix(*np.radians([10, 20, 30])).T + [1, 2, 3]
    np.testing.assert_allclose(placed.vertices_m, expected, atol=1e-12)
    assert placed.closed and len(placed.faces) == len(raw.faces)


def test_a_mesh_that_does_not_load_names_the_file(tmp_path):
    missing = tmp_path / "nowhere.stl"
    with pytest.raises(ValueError, match="nowhere.stl") as err:
        load_mesh(missing)
    assert "\n" not in str(err.value)
    junk = tmp_path / "junk.stl"
    junk.write_bytes(b"solid nonsense\nthis is not an stl\n")
    with pytest.raises(ValueError, match="junk.stl") as err:
        load_mesh(junk)
    assert "\n" not in str(err.value)


def cover_distance(p1, p2, rl, cover):
    return np.min([capsule_box_distance(p1, p2, rl, box) for box in cover.boxes], axis=0)


def check_cover_is_conservative(m, cover, seed):
    rng = np.random.default_rng(seed)
    assert 1 <= len(cover.boxes) <= 64
    lo, hi = m.vertices_m.min(axis=0), m.vertices_m.max(axis=0)
    span = float(np.max(hi - lo))
    # every vertex and sampled surface point is in the cover
    points = np.concatenate([m.vertices_m, trimesh.Trimesh(m.vertices_m, m.faces).sample(3000, seed=seed)])
    inside = np.min([point_box_distance(to_box_frame(points, b), b.half_size_m) for b in cover.boxes], axis=0)
    assert inside.max() <= 1e-9
    # so no capsule is farther from the cover than from the mesh
    p1 = (lo + hi) / 2 + rng.uniform(-1, 1, (250, 3)) * span
    p2 = p1 + rng.normal(size=(250, 3)) * span * 0.4
    rl = rng.uniform(0.005, 0.05, 250)
    exact = capsule_mesh_distance(p1, p2, rl, m)
    approx = cover_distance(p1, p2, rl, cover)
    assert np.all(approx[exact > 0] <= exact[exact > 0] + 1e-9)
    assert np.all(approx[exact <= 0] <= 1e-9)
    assert (exact > 0).sum() > 100 and (exact <= 0).sum() > 5
    # and no point of the cover is farther than the stated bound from the mesh (or its inside)
    samples = np.concatenate([b.center_m + rng.uniform(-1, 1, (40, 3)) * b.half_size_m @ b.rotation.T
                              for b in cover.boxes])
    _, gap, _ = trimesh.proximity.closest_point(trimesh.Trimesh(m.vertices_m, m.faces), samples)
    if m.closed:
        gap = np.where(np.abs(winding_number(samples, m)) > 0.5, 0.0, gap)
    assert gap.max() <= cover.over_coverage_m


def test_cover_of_a_rotated_l_bracket(l_bracket):
    m = load_mesh(l_bracket, xyz_m=(0.3, 0.1, 0.2), rpy_deg=(20, 30, 40))
    cover = cover_mesh(m)
    check_cover_is_conservative(m, cover, seed=1)
    # the bracket's own axes are found: two boxes, each within a cell of one bar
    assert len(cover.boxes) == 2
    assert cover.over_coverage_m < 0.04


def test_cover_of_a_ball_keeps_to_the_box_budget(ball_file):
    m = load_mesh(ball_file)
    check_cover_is_conservative(m, cover_mesh(m), seed=2)
    small = cover_mesh(m, max_boxes=4)
    assert len(small.boxes) <= 4
    check_cover_is_conservative(m, small, seed=3)
    # a capsule inside the ball but clear of its surface overlaps the solid
    assert capsule_mesh_distance([0, 0, -0.05], [0, 0, 0.05], 0.02, m) < 0


def test_cover_of_a_real_mesh():
    m = load_mesh(real_mesh_file(), rpy_deg=(0, 90, 0))
    check_cover_is_conservative(m, cover_mesh(m), seed=4)


def test_exact_mesh_check_equals_the_box_distance_for_a_box_mesh():
    rng = np.random.default_rng(6)
    cube = trimesh.creation.box((0.4, 0.6, 0.8))
    m = Mesh("box", cube.vertices, cube.faces, True)
    box = Box([0, 0, 0], [0.2, 0.3, 0.4], np.eye(3))
    p1, p2, rl = random_links(rng, 150)
    exact = capsule_mesh_distance(p1, p2, rl, m)
    ours = capsule_box_distance(p1, p2, rl, box)
    clear = ours > 0
    np.testing.assert_allclose(exact[clear], ours[clear], atol=1e-7)
    assert np.all(exact[~clear] <= 0)
    assert clear.sum() > 50 and (~clear).sum() > 20


def test_triangle_box_overlap_agrees_with_coal():
    rng = np.random.default_rng(8)
    tris = rng.uniform(-1.5, 1.5, (400, 1, 3)) + rng.normal(size=(400, 3, 3)) * 0.5
    half = np.array([0.5, 0.3, 0.7])
    ours = triangle_box_overlap(tris, half)
    box, identity = coal.Box(*(2 * half)), coal.Transform3s()
    request = coal.DistanceRequest()
    request.gjk_tolerance = 1e-12
    for tri, hit in zip(tris, ours):
        one = coal.BVHModelOBBRSS()  # coal measures a triangle to a box only inside a BVH
        one.beginModel(1, 3)
        one.addTriangle(*tri)
        one.endModel()
        gap = coal.distance(one, identity, box, identity, request, coal.DistanceResult())
        if abs(gap) > 1e-9:
            assert hit == (gap < 0)
    assert 50 < ours.sum() < 350


def test_clipped_bounds_are_the_bounds_of_the_clipped_triangle():
    rng = np.random.default_rng(10)
    lo, hi = np.array([-0.5, -0.3, -0.7]), np.array([0.5, 0.3, 0.7])
    w = rng.dirichlet(np.ones(3), 100_000)  # dense barycentric samples
    for _ in range(40):
        tri = rng.uniform(-1, 1, 3) + rng.normal(size=(3, 3)) * 0.6
        pts = w @ tri
        pts = pts[np.all((pts >= lo) & (pts <= hi), axis=1)]
        bounds = clipped_bounds(tri[None], lo, hi)
        if len(pts) == 0:
            continue
        assert bounds is not None
        # the samples lie within, and reach to within a sample spacing of, the exact bounds
        assert np.all(pts.min(axis=0) >= bounds[0] - 1e-9) and np.all(pts.max(axis=0) <= bounds[1] + 1e-9)
        np.testing.assert_allclose(pts.min(axis=0), bounds[0], atol=0.01)
        np.testing.assert_allclose(pts.max(axis=0), bounds[1], atol=0.01)


def test_compiled_shape_table_equals_the_reference(rng):
    # the swept check and the redundancy stage use the compiled table; the reference is the oracle
    from cgaplan.model.problem import Problem
    from cgaplan.model.robot import puma560
    from cgaplan.objective.reference import shape_clearance
    from cgaplan.objective.kernel import shape_clearance_compiled
    from cgaplan.model.kinematics import chain_points
    shapes = (Box.from_size([0.3, 0.1, 0.2], [0.2, 0.3, 0.1], [10, 20, 30]),
              Capsule([0.1, 0.2, 0.3], [0.4, -0.1, 0.2], 0.05),
              Cylinder.from_length([0.2, 0.2, 0.1], [0.3, 0.5, 1.0], 0.4, 0.06),
              Plane([0.0, 0.0, -0.2], [0.1, 0.2, 1.0]))
    robot = puma560(link_radius=0.03)
    problem = Problem("t", robot, np.zeros((1, 3)), (0, 1, 2), np.zeros((0, 3)), [], shapes=shapes)
    points = chain_points(robot, rng.uniform(-np.pi, np.pi, (7, 5, robot.n_joints)))
    want = shape_clearance(problem, points)
    got = shape_clearance_compiled(problem, points)
    assert got.shape == want.shape == (7, 5, robot.n_links, 4)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
