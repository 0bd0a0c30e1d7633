"""Mesh obstacles (fixtures): loading, a conservative box cover for the search, an exact check.

The search only sees primitives (:mod:`cgaplan.model.shapes`).  A mesh enters it as a
:class:`MeshCover`: at most ``max_boxes`` oriented boxes whose union contains every
point of the mesh, so the distance from a link to the cover is never more than the
distance to the mesh.  A final solution is then checked against the triangles
themselves with coal (:func:`capsule_mesh_distance`).

Needs the ``cells`` extra (trimesh to read STL/OBJ files, coal for the exact check).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

try:
    import coal
    import trimesh
except ImportError as exc:  # pragma: no cover - depends on the installation
    raise ImportError(f"mesh obstacles need the 'cells' extra (pip install 'cgaplan[cells]'): {exc}"
                      ) from None

from cgaplan.model.shapes import Box, rpy_matrix

# Grid resolutions tried, in cells along the mesh's longest side, coarse to fine.
_RESOLUTIONS = (1, 2, 3, 4, 6, 8, 12, 16, 24, 32)
# Cells and triangles that touch within this margin count as overlapping, so rounding
# can only add cells to the cover, never drop one.
_MARGIN_M = 1e-9


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh in the world frame; ``closed``: watertight and consistently wound,
    so it bounds a solid."""

    file: str
    vertices_m: np.ndarray  # (V, 3)
    faces: np.ndarray  # (F, 3) vertex indices
    closed: bool

    def __post_init__(self) -> None:
        v = np.array(self.vertices_m, dtype=float)
        f = np.array(self.faces, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3 or not np.all(np.isfinite(v)):
            raise ValueError(f"mesh {self.file}: vertices must be finite (V, 3) coordinates")
        if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0 or f.min() < 0 or f.max() >= len(v):
            raise ValueError(f"mesh {self.file}: faces must be (F >= 1, 3) indices into the vertices")
        v.setflags(write=False)
        f.setflags(write=False)
        object.__setattr__(self, "vertices_m", v)
        object.__setattr__(self, "faces", f)

    @property
    def triangles_m(self) -> np.ndarray:
        """(F, 3, 3): the corners of each triangle."""
        return self.vertices_m[self.faces]


@dataclass(frozen=True, eq=False)
class MeshCover:
    """Boxes whose union contains the mesh (and, for a closed mesh, its inside).

    ``cell_m`` is the grid cell size in the cover's frame; ``over_coverage_m``, the cell
    diagonal, bounds how far a point of the cover can be from the mesh (the solid, for a
    closed mesh), up to the 1e-9 m margin cells are widened by.
    """

    boxes: tuple[Box, ...]
    cell_m: np.ndarray
    over_coverage_m: float


def load_mesh(file: str | Path, xyz_m=(0.0, 0.0, 0.0), rpy_deg=(0.0, 0.0, 0.0),
              scale: float = 1.0) -> Mesh:
    """Read an STL/OBJ file and place it: ``p_world = R(rpy) (scale p_file) + xyz`` (URDF order).

    A file that cannot be read, or holds no triangles, gives a one-line ``ValueError``
    naming it.
    """
    name = str(file)
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"mesh {name}: scale must be > 0, got {scale!r}")
    try:
        loaded = trimesh.load(name, force="mesh")
    except Exception as exc:  # trimesh raises many types for a bad file
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"mesh {name}: cannot be loaded ({reason})") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ValueError(f"mesh {name}: no triangles found")
    rotation = rpy_matrix(*np.radians(np.asarray(rpy_deg, dtype=float)).tolist())
    vertices = scale * np.asarray(loaded.vertices, dtype=float) @ rotation.T + np.asarray(xyz_m, dtype=float)
    return Mesh(name, vertices, np.asarray(loaded.faces),
                bool(loaded.is_watertight and loaded.is_winding_consistent))


def triangle_box_overlap(triangles, half_size_m) -> np.ndarray:
    """Whether triangles (..., 3, 3), given relative to a box centre, meet the box ``|x_i| <= h_i``.

    The separating-axis test (Akenine-Möller): a triangle and a box are disjoint exactly
    when their projections on one of 13 axes are — the box's 3 axes, the triangle's
    normal, and the 9 cross products of a box axis with a triangle edge.  Touching counts
    as overlapping.

    >>> tri = np.array([[2.0, 0, 0], [0, 2, 0], [0, 0, 2]])  # the plane x + y + z = 2
    >>> triangle_box_overlap(tri, np.ones(3)).item(), triangle_box_overlap(tri, np.full(3, 0.6)).item()
    (True, False)
    """
    v = np.asarray(triangles, dtype=float)
    h = np.asarray(half_size_m, dtype=float)
    separated = np.any((v.min(axis=-2) > h) | (v.max(axis=-2) < -h), axis=-1)
    edges = np.roll(v, -1, axis=-2) - v  # (..., 3 edges, 3)
    normal = np.cross(edges[..., 0, :], edges[..., 1, :])
    separated |= np.abs(np.sum(normal * v[..., 0, :], axis=-1)) > np.sum(h * np.abs(normal), axis=-1)
    for i in range(3):
        axis = np.cross(np.eye(3)[i], edges)  # (..., 3, 3): box axis i x each edge
        proj = np.einsum("...ek,...vk->...ev", axis, v)  # every corner on every axis
        radius = np.sum(h * np.abs(axis), axis=-1)
        separated |= np.any((proj.min(axis=-1) > radius) | (proj.max(axis=-1) < -radius), axis=-1)
    return ~separated


def _surface_cells(local_tris: np.ndarray, lo: np.ndarray, cell: np.ndarray,
                   counts: np.ndarray) -> np.ndarray:
    """Cells of the grid (origin ``lo``, size ``cell``, ``counts`` per axis) that meet a triangle."""
    # every cell whose closed extent, widened by the margin, meets the triangle's bounds
    first = np.clip(np.floor((local_tris.min(axis=1) - _MARGIN_M - lo) / cell).astype(int), 0, counts - 1)
    last = np.clip(np.floor((local_tris.max(axis=1) + _MARGIN_M - lo) / cell).astype(int), 0, counts - 1)
    span = last - first + 1
    per_tri = np.prod(span, axis=1)
    tri = np.repeat(np.arange(len(local_tris)), per_tri)
    k = np.arange(len(tri)) - np.repeat(np.cumsum(per_tri) - per_tri, per_tri)
    sx, sy = span[tri, 0], span[tri, 1]
    ijk = first[tri] + np.column_stack([k % sx, (k // sx) % sy, k // (sx * sy)])
    centre = lo + (ijk + 0.5) * cell
    hit = triangle_box_overlap(local_tris[tri] - centre[:, None, :], cell / 2 + _MARGIN_M)
    occupied = np.zeros(tuple(counts), dtype=bool)
    occupied[tuple(ijk[hit].T)] = True
    return occupied


def _enclosed_cells(surface: np.ndarray) -> np.ndarray:
    """Cells not reachable from outside the grid through face-adjacent cells off the surface.

    Any path from inside a closed surface to outside crosses it in some cell (or on the
    face shared by two cells, both of which then meet the surface), so the flood from
    the grid's border cannot leak in.
    """
    free = np.pad(~surface, 1, constant_values=True)
    reached = np.zeros_like(free)
    reached[0, :, :] = reached[-1, :, :] = True
    reached[:, 0, :] = reached[:, -1, :] = True
    reached[:, :, 0] = reached[:, :, -1] = True
    while True:
        grown = reached.copy()
        grown[1:] |= reached[:-1]
        grown[:-1] |= reached[1:]
        grown[:, 1:] |= reached[:, :-1]
        grown[:, :-1] |= reached[:, 1:]
        grown[:, :, 1:] |= reached[:, :, :-1]
        grown[:, :, :-1] |= reached[:, :, 1:]
        grown &= free
        if np.array_equal(grown, reached):
            return ~reached[1:-1, 1:-1, 1:-1] & ~surface
        reached = grown


def merge_cells(occupied: np.ndarray) -> list[tuple[int, int, int, int, int, int]]:
    """Greedy cover of the occupied cells by disjoint blocks ``(i0, i1, j0, j1, k0, k1)`` (ends
    exclusive) that contain exactly those cells: from each occupied cell not yet in a
    block, in order, grow along x, then y, then z while the block stays full.

    >>> grid = np.zeros((3, 2, 1), dtype=bool); grid[:, 0] = True; grid[0, 1] = True  # an L
    >>> merge_cells(grid)
    [(0, 3, 0, 1, 0, 1), (0, 1, 1, 2, 0, 1)]
    """
    todo = occupied.copy()
    nx, ny, nz = todo.shape
    blocks = []
    for i, j, k in zip(*np.nonzero(todo)):
        if not todo[i, j, k]:
            continue
        i1 = i + 1
        while i1 < nx and todo[i1, j, k]:
            i1 += 1
        j1 = j + 1
        while j1 < ny and todo[i:i1, j1, k].all():
            j1 += 1
        k1 = k + 1
        while k1 < nz and todo[i:i1, j:j1, k1].all():
            k1 += 1
        todo[i:i1, j:j1, k:k1] = False
        blocks.append((int(i), int(i1), int(j), int(j1), int(k), int(k1)))
    return blocks


def clipped_bounds(triangles, lo, hi) -> tuple[np.ndarray, np.ndarray] | None:
    """Axis-aligned bounds of the parts of triangles (T, 3, 3) inside the box ``[lo, hi]``
    (None when no part is): exact, in closed form.

    The part of a triangle in a box is a convex polygon whose corners are the triangle's
    corners inside the box, the points where its edges cross a face of the box, and the
    points where the box's edges pierce it; the bounds of those points are its bounds.
    Points within ``_MARGIN_M`` of the box or triangle count, so a touching part is kept.

    The triangle x + y + z = 2 in the unit cube reaches each face at 1 and comes down to 0:

    >>> lo, hi = clipped_bounds([[[2.0, 0, 0], [0, 2, 0], [0, 0, 2]]], np.zeros(3), np.ones(3))
    >>> lo.round(9) + 0.0, hi.round(9) + 0.0
    (array([0., 0., 0.]), array([1., 1., 1.]))
    """
    v = np.asarray(triangles, dtype=float)
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)

    def in_box(x: np.ndarray) -> np.ndarray:
        return np.all((x >= lo - _MARGIN_M) & (x <= hi + _MARGIN_M), axis=-1)

    points, valid = [v], [in_box(v)]
    edges = np.roll(v, -1, axis=-2) - v
    for i in range(3):
        moving = edges[..., i] != 0
        for bound in (lo[i], hi[i]):
            s = (bound - v[..., i]) / np.where(moving, edges[..., i], 1.0)
            x = v + s[..., None] * edges
            x[..., i] = bound
            points.append(x)
            valid.append(moving & (s >= 0) & (s <= 1) & in_box(x))
    normal = np.cross(edges[..., 0, :], edges[..., 1, :])
    offset = np.sum(normal * v[..., 0, :], axis=-1)
    scale = np.linalg.norm(normal, axis=-1)[..., None] * np.linalg.norm(edges, axis=-1)
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        tilted = normal[..., i] != 0
        for cj in (lo[j], hi[j]):
            for ck in (lo[k], hi[k]):
                x = np.empty(v.shape[:-2] + (3,))
                x[..., j], x[..., k] = cj, ck
                rest = offset - normal[..., j] * cj - normal[..., k] * ck
                x[..., i] = rest / np.where(tilted, normal[..., i], 1.0)
                side = np.sum(np.cross(edges, x[..., None, :] - v) * normal[..., None, :], axis=-1)
                points.append(x[..., None, :])
                valid.append((tilted & in_box(x) & np.all(side >= -_MARGIN_M * scale, axis=-1))[..., None])
    pts = np.concatenate(points, axis=-2).reshape(-1, 3)
    ok = np.concatenate(valid, axis=-1).ravel()
    if not ok.any():
        return None
    return np.maximum(pts[ok].min(axis=0), lo), np.minimum(pts[ok].max(axis=0), hi)


def _tighten(blocks: list[tuple[np.ndarray, np.ndarray]], tris: np.ndarray, mesh: Mesh,
             to_world) -> list[tuple[np.ndarray, np.ndarray]]:
    """Shrink each block ``(lo, hi)`` (cover frame) to the bounds of the mesh's part in it.

    A block the surface misses lies inside a closed mesh and stays whole.  Otherwise the
    bounds ``A`` of the surface in the block are exact (:func:`clipped_bounds`); for a
    closed mesh, each slab of the block beyond a side of ``A`` holds no surface, so it is
    wholly inside or outside the solid (the winding number at its centre says which),
    and ``A`` is widened to the block's side over each inside slab.
    """
    tri_lo, tri_hi = tris.min(axis=1), tris.max(axis=1)
    tight: list[tuple[np.ndarray, np.ndarray]] = []
    slabs = []  # (block, side 0 = low / 1 = high, axis, the block's bound there, probe point)
    for b, (lo, hi) in enumerate(blocks):
        near = np.all((tri_lo <= hi + _MARGIN_M) & (tri_hi >= lo - _MARGIN_M), axis=1)
        bounds = clipped_bounds(tris[near], lo, hi) if near.any() else None
        if bounds is None:
            tight.append((lo.copy(), hi.copy()))
            continue
        tight.append((bounds[0].copy(), bounds[1].copy()))
        if not mesh.closed:
            continue
        for side, block_bound in ((0, lo), (1, hi)):
            for i in range(3):
                inner, outer = tight[b][side][i], block_bound[i]
                if abs(outer - inner) <= _MARGIN_M:  # thinner than the margin: keep it whole
                    tight[b][side][i] = outer
                    continue
                probe = (lo + hi) / 2
                probe[i] = (inner + outer) / 2
                slabs.append((b, side, i, outer, probe))
    if slabs:
        filled = np.abs(winding_number(to_world(np.array([slab[4] for slab in slabs])), mesh)) > 0.5
        for (b, side, i, outer, _), inside in zip(slabs, filled):
            if inside:
                tight[b][side][i] = outer
    return tight


def cover_mesh(mesh: Mesh, max_boxes: int = 64) -> MeshCover:
    """At most ``max_boxes`` boxes that contain the mesh: a merged grid cover.

    The grid is laid on the mesh's oriented bounding box (so a rotated fixture is
    covered in its own axes) with as many cells along each side as its share of the
    longest side.  The cells meeting a triangle (an exact separating-axis test), and for
    a closed mesh the cells enclosed by them, are merged into blocks
    (:func:`merge_cells`), and each block is shrunk to the bounds of the mesh's part in
    it (:func:`_tighten`).  The resolution (cells along the longest side, at most 32) is
    the finest whose block count still fits: the steps of ``_RESOLUTIONS`` are tried
    coarse to fine up to the first that does not fit, then bisected between the two.
    One cell is the oriented box itself, so a cover always exists.

    Every cell of a block meets the mesh (or lies inside a closed one) at a point its
    shrunk box keeps, so a point of the cover is at most one cell diagonal,
    ``over_coverage_m``, from the mesh.
    """
    if max_boxes < 1:
        raise ValueError(f"max_boxes must be >= 1, got {max_boxes}")
    to_local, _ = trimesh.bounds.oriented_bounds(np.asarray(mesh.vertices_m))
    rotation = to_local[:3, :3].T  # local axes in world coordinates
    origin = -rotation @ to_local[:3, 3]
    if np.linalg.det(rotation) < 0:  # a reflection: flip one axis to make it a rotation
        rotation = rotation * np.array([1.0, 1.0, -1.0])
    local = (mesh.vertices_m - origin) @ rotation
    lo = local.min(axis=0) - _MARGIN_M
    extent = local.max(axis=0) + _MARGIN_M - lo
    tris = local[mesh.faces]

    def grid_blocks(n: int) -> tuple[list[tuple[int, int, int, int, int, int]], np.ndarray]:
        counts = np.maximum(1, np.round(n * extent / extent.max())).astype(int)
        cell = extent / counts
        occupied = _surface_cells(tris, lo, cell, counts)
        if mesh.closed:
            occupied |= _enclosed_cells(occupied)
        return merge_cells(occupied), cell

    fit_n, (blocks, cell) = 1, grid_blocks(1)  # one block, the oriented box: it always fits
    miss_n = None
    for n in _RESOLUTIONS[1:]:
        trial = grid_blocks(n)
        if len(trial[0]) > max_boxes:
            miss_n = n
            break
        fit_n, (blocks, cell) = n, trial
    while miss_n is not None and miss_n - fit_n > 1:  # bisect between the last fit and the miss
        n = (fit_n + miss_n) // 2
        trial = grid_blocks(n)
        if len(trial[0]) > max_boxes:
            miss_n = n
        else:
            fit_n, (blocks, cell) = n, trial
    cells = [(lo + np.array([i0, j0, k0]) * cell, lo + np.array([i1, j1, k1]) * cell)
             for i0, i1, j0, j1, k0, k1 in blocks]
    tight = _tighten(cells, tris, mesh, lambda x: origin + x @ rotation.T)
    boxes = tuple(Box(origin + rotation @ ((b_lo + b_hi) / 2), (b_hi - b_lo) / 2, rotation)
                  for b_lo, b_hi in tight)
    return MeshCover(boxes, cell, float(np.linalg.norm(cell + 2 * _MARGIN_M)))


def winding_number(points, mesh: Mesh) -> np.ndarray:
    """Generalised winding number of points (..., 3) w.r.t. a mesh: the sum of the solid angles
    of its triangles seen from each point, over 4 pi (Van Oosterom–Strackee formula).
    +-1 inside a closed mesh (the sign is the winding's), 0 outside.

    >>> cube = trimesh.creation.box((2, 2, 2))
    >>> m = Mesh("cube", cube.vertices, cube.faces, True)
    >>> np.round(winding_number([[0.5, 0, 0], [3, 0, 0]], m), 12) + 0.0
    array([1., 0.])
    """
    p = np.asarray(points, dtype=float)
    flat = p.reshape(-1, 3)
    corners = mesh.triangles_m.transpose(1, 2, 0)  # (corner, coordinate, triangle)
    out = np.empty(len(flat))
    chunk = max(1, 1_000_000 // len(mesh.faces))  # bounds the (points, triangles) temporaries
    for s in range(0, len(flat), chunk):
        q = flat[s:s + chunk, :, None]  # (points, coordinate, 1)
        (ax, ay, az), (bx, by, bz), (cx, cy, cz) = (np.moveaxis(corner - q, 1, 0) for corner in corners)
        la, lb, lc = (np.sqrt(x * x + y * y + z * z)
                      for x, y, z in ((ax, ay, az), (bx, by, bz), (cx, cy, cz)))
        num = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
        den = (la * lb * lc + (ax * bx + ay * by + az * bz) * lc + (bx * cx + by * cy + bz * cz) * la
               + (cx * ax + cy * ay + cz * az) * lb)
        out[s:s + chunk] = np.sum(np.arctan2(num, den), axis=-1) / (2.0 * np.pi)
    return out.reshape(p.shape[:-1])


def _z_to(direction: np.ndarray) -> np.ndarray:
    """A rotation whose third column is the unit ``direction`` (coal's capsules lie along z)."""
    z = direction / np.linalg.norm(direction)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def capsule_mesh_distance(p1, p2, link_radius_m, mesh: Mesh) -> np.ndarray:
    """Exact signed distance from capsules (end points (..., 3)) to the mesh's triangles, by coal.

    coal measures the capsule against a BVH of the triangles (negative where it cuts
    through them).  A capsule clear of every triangle but inside a closed mesh
    (:func:`winding_number` of its midpoint) overlaps the solid: it gets minus (its
    clearance to the surface plus ``2 R_L``), i.e. minus the surface distance of the
    segment's shallowest point minus ``R_L``: negative, not a penetration depth.
    """
    p1, p2 = np.broadcast_arrays(np.asarray(p1, dtype=float), np.asarray(p2, dtype=float))
    radius = np.broadcast_to(np.asarray(link_radius_m, dtype=float), p1.shape[:-1])
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(mesh.faces), len(mesh.vertices_m))
    bvh.addVertices(np.asarray(mesh.vertices_m))
    bvh.addTriangles(np.asarray(mesh.faces))
    bvh.endModel()
    request = coal.DistanceRequest()
    request.gjk_tolerance = request.epa_tolerance = 1e-12
    identity = coal.Transform3s()
    a, b, r = p1.reshape(-1, 3), p2.reshape(-1, 3), radius.ravel()
    out = np.empty(len(a))
    for i in range(len(a)):
        axis = b[i] - a[i]
        length = float(np.linalg.norm(axis))
        frame = _z_to(axis) if length > 0 else np.eye(3)
        capsule = coal.Capsule(float(r[i]), length)
        pose = coal.Transform3s(frame, (a[i] + b[i]) / 2)
        out[i] = coal.distance(capsule, pose, bvh, identity, request, coal.DistanceResult())
    if mesh.closed:
        clear = out > 0
        inside = np.zeros_like(clear)
        inside[clear] = np.abs(winding_number((a[clear] + b[clear]) / 2, mesh)) > 0.5
        out = np.where(inside, -(out + 2 * r), out)
    return out.reshape(p1.shape[:-1])
