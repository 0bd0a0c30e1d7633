"""The capsule-to-shape distances of :func:`~cgaplan.objective.reference.shape_clearance`, compiled.

The certified swept check (:mod:`cgaplan.objective.sweep`) and the redundancy stage ask for the
distances of thousands of link capsules at once, at bisection points and self-motion samples
that the fused evaluation kernel does not take.  The numpy reference does the box and cylinder
distances by vectorised candidate searches that cost milliseconds per call; here each capsule
runs through the compiled twin of the same formula (:mod:`cgaplan.model.shapes`, the ``_nb``
functions, "same candidates, same order"), one small kernel per shape kind, each compiled only
when a world holds that kind.  :func:`shape_clearance_compiled` returns what
:func:`~cgaplan.objective.reference.shape_clearance` returns (tested equal); the reference stays
the test oracle.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
from numba import njit

from cgaplan.model.problem import Problem
from cgaplan.model.shapes import (Box, Capsule, Cylinder, Plane, capsule_box_distance_nb,
                                  capsule_capsule_distance_nb, capsule_cylinder_distance_nb,
                                  capsule_plane_distance_nb)

_JIT: dict[str, Any] = dict(cache=True, error_model="numpy", nogil=True)


@njit(**_JIT)
def _to_box(p1, p2, r, w, out):
    for i in range(p1.shape[0]):
        out[i] = capsule_box_distance_nb(p1[i, 0], p1[i, 1], p1[i, 2], p2[i, 0], p2[i, 1], p2[i, 2], r[i],
                                         w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7], w[8],
                                         w[9], w[10], w[11], w[12], w[13], w[14])


@njit(**_JIT)
def _to_capsule(p1, p2, r, w, out):
    for i in range(p1.shape[0]):
        out[i] = capsule_capsule_distance_nb(p1[i, 0], p1[i, 1], p1[i, 2], p2[i, 0], p2[i, 1], p2[i, 2], r[i],
                                             w[0], w[1], w[2], w[3], w[4], w[5], w[6])


@njit(**_JIT)
def _to_cylinder(p1, p2, r, w, out):
    for i in range(p1.shape[0]):
        out[i] = capsule_cylinder_distance_nb(p1[i, 0], p1[i, 1], p1[i, 2], p2[i, 0], p2[i, 1], p2[i, 2], r[i],
                                              w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7])


@njit(**_JIT)
def _to_plane(p1, p2, r, w, out):
    for i in range(p1.shape[0]):
        out[i] = capsule_plane_distance_nb(p1[i, 0], p1[i, 1], p1[i, 2], p2[i, 0], p2[i, 1], p2[i, 2], r[i],
                                           w[0], w[1], w[2], w[3], w[4], w[5])


TABLES: dict[type, Callable[..., None]] = {Box: _to_box, Capsule: _to_capsule, Cylinder: _to_cylinder,
                                           Plane: _to_plane}


def shape_clearance_compiled(problem: Problem, points: np.ndarray) -> np.ndarray:
    """:func:`~cgaplan.objective.reference.shape_clearance`, compiled: signed distance of every link
    capsule to every search shape, ``(..., L, n_shapes)``, from chain points ``(..., n_points, 3)``.

    >>> from cgaplan.model.robot import planar_2r
    >>> pr = Problem("f", planar_2r(link_radius=0.1), np.zeros((1, 3)), (0,), np.zeros((0, 3)), [],
    ...              shapes=(Plane([0, 0, -0.5], [0, 0, 1]),))
    >>> shape_clearance_compiled(pr, np.array([[0.0, 0, 0], [1, 0, 0], [1, 0, 0]])).round(12).tolist()
    [[0.4], [0.4]]
    """
    ends = problem.robot.chain.link_ends
    points = np.asarray(points, dtype=float)
    p1, p2 = points[..., ends[:, 0], :], points[..., ends[:, 1], :]
    lead = p1.shape[:-1]
    a = np.ascontiguousarray(p1.reshape(-1, 3))
    b = np.ascontiguousarray(p2.reshape(-1, 3))
    r = np.ascontiguousarray(np.broadcast_to(np.asarray(problem.link_radii, dtype=float), lead).reshape(-1))
    out = np.empty(lead + (len(problem.search_shapes),))
    column = np.empty(len(a))
    for j, shape in enumerate(problem.search_shapes):
        TABLES[type(shape)](a, b, r, np.asarray(shape.packed(), dtype=float), column)
        out[..., j] = column.reshape(lead)
    return out
