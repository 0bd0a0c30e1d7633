"""Spare joints spent on clearance: planar-3R cases against the exhaustive oracle, 6-7 joint arms against chained IK.

    python benchmarks/redundancy.py --seeds 3                  # planar 3R (oracle: cgaplan.analysis.selfmotion)
    python benchmarks/redundancy.py --seeds 3 --arms           # also Panda (7) and UR5 (6) position tasks

Planar 3R: links 0.4, 0.35, 0.25 m (radius 0.02), tracking x-y among spheres, layouts
built from a few shapes (arcs, lines; 2-4 spheres), not tuned to any.  Reported per
seed: D_minAll / oracle optimum, joint travel (rad) of the selected path, and of the
least-travel path the oracle's grid finds at that clearance, solve wall time.
Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np

from cgaplan.analysis.selfmotion import planar_3r_optimum
from cgaplan.cga import make_config
from cgaplan.model.problem import Problem
from cgaplan.model.robot import DHRow, Robot
from cgaplan.planner.plan import solve
from cgaplan.planner.redundancy import joint_travel

LINKS_M = (0.4, 0.35, 0.25)


def planar_3r(link_radius_m: float = 0.02) -> Robot:
    return Robot(name="planar-3r", rows=tuple(DHRow(a=a) for a in LINKS_M), link_radius=(link_radius_m,))


def arc(centre, radius_m, start_rad, end_rad, n_knots=30):
    a = np.linspace(start_rad, end_rad, n_knots)
    return np.column_stack([centre[0] + radius_m * np.cos(a), centre[1] + radius_m * np.sin(a), 0 * a])


def line(p0, p1, n_knots=30):
    t = np.linspace(0.0, 1.0, n_knots)[:, None]
    return np.column_stack([(1 - t) * np.asarray(p0) + t * np.asarray(p1), np.zeros(n_knots)])


def cases() -> dict[str, Problem]:
    """The planar-3R layouts: a path and 2-4 spheres placed around it."""
    spec = {
        "arc-3-spheres": (arc((0.0, 0.0), 0.6, -0.3, 1.2), [(0.25, 0.2, 0.04), (0.15, 0.45, 0.04), (0.45, -0.3, 0.04)]),
        "arc-2-spheres": (arc((0.1, 0.1), 0.45, 0.0, 1.5), [(0.3, 0.25, 0.04), (0.0, 0.45, 0.05)]),
        "line-2-spheres": (line((0.7, -0.2), (0.3, 0.6)), [(0.35, 0.05, 0.06), (0.6, 0.35, 0.05)]),
        "line-4-spheres": (line((0.75, 0.0), (0.0, 0.75)), [(0.2, -0.05, 0.04), (-0.05, 0.2, 0.04),
                                                            (0.6, 0.45, 0.04), (0.45, 0.6, 0.04)]),
    }
    out = {}
    for name, (path, spheres) in spec.items():
        s = np.asarray(spheres, dtype=float)
        out[name] = Problem(name=name, robot=planar_3r(), desired=path, task=(0, 1),
                            obstacle_centres=np.column_stack([s[:, :2], np.zeros(len(s))]),
                            obstacle_radii=s[:, 2])
    return out
