"""The one definition of what counts as a solution, and the criteria of one joint path.

Everything that decides "valid" (the engine's tolerance stopping rule, the
planner's selection, the report, batch summaries, the benchmarks) calls
:func:`acceptable` or reads :attr:`Criteria.valid`, which calls it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np


START_TOLERANCE_RAD = 1e-9  # the first knot against a given start pose


def acceptable(max_deviation_m, collisions, jumps, tolerance_m: float, within_limits=True,
               require_clearance: bool = True, dmin_swept_m=np.inf,
               max_deviation_between_knots_m=0.0, between_knots_tolerance_m: float | None = None,
               max_orientation_error_rad=0.0, orientation_tolerance_rad: float | None = None,
               dmin_mesh_exact_m=np.inf, start_error_rad=0.0,
               max_orientation_error_between_knots_rad=0.0,
               between_knots_orientation_tolerance_rad: float | None = None):
    """A solution: on the path within tolerance, without a jump, within the limits and
    (unless ``require_clearance`` is off, as in the paper's own stopping rule) collision-free,
    at the knots (``collisions``) and over the whole motion between them (``dmin_swept_m``,
    a certified lower bound of the least clearance, must be positive).  With a
    ``between_knots_tolerance_m``, the interpolated tool point must also stay that close
    to the path.  With an ``orientation_tolerance_rad`` (a task that tracks the tool's
    orientation), the largest angle error at a knot must be within it too: position and
    angle are judged apart, although the fitness adds them; with a
    ``between_knots_orientation_tolerance_rad``, the interpolated tool's angle error
    between knots must stay within that as well.  With mesh obstacles, coal's
    exact distance to the triangles at the knots (``dmin_mesh_exact_m``) must be positive
    too.  The engine's stopping rule sees knots only and leaves the swept and mesh figures
    at their defaults; the planner's assessment gives them.

    Works on scalars and on arrays (one value per individual) alike.

    >>> bool(acceptable(0.0005, 0, 0, 0.001))
    True
    >>> acceptable(np.array([0.0005, 0.002, 0.0005]), np.array([0, 0, 3]), 0, 0.001).tolist()
    [True, False, False]
    >>> bool(acceptable(0.0005, 3, 0, 0.001, require_clearance=False))
    True
    >>> acceptable(0.0005, 0, 0, 0.001, max_orientation_error_rad=np.radians([0.4, 0.6]),
    ...            orientation_tolerance_rad=np.radians(0.5)).tolist()
    [True, False]
    """
    ok = (np.asarray(max_deviation_m) <= tolerance_m) & (np.asarray(jumps) == 0) & np.asarray(within_limits)
    if require_clearance:
        ok = (ok & (np.asarray(collisions) == 0) & (np.asarray(dmin_swept_m) > 0)
              & (np.asarray(dmin_mesh_exact_m) > 0))
    if between_knots_tolerance_m is not None:
        ok = ok & (np.asarray(max_deviation_between_knots_m) <= between_knots_tolerance_m)
    if orientation_tolerance_rad is not None:
        ok = ok & (np.asarray(max_orientation_error_rad) <= orientation_tolerance_rad)
    if between_knots_orientation_tolerance_rad is not None:
        ok = ok & (np.asarray(max_orientation_error_between_knots_rad) <= between_knots_orientation_tolerance_rad)
    # with a start pose, the path starts where the robot stands (to rounding)
    ok = ok & (np.asarray(start_error_rad) <= START_TOLERANCE_RAD)
    return ok


@dataclass(frozen=True)
class Criteria:
    """The criteria of the paper's Tables 1–5 for one joint path, plus continuity.

    Knot numbers are 0-based here; outputs write them 1-based (``dmin_all_point``).
    """

    fitness: float
    total_deviation_m: float
    max_deviation_m: float
    penalty: float
    dmin_all_m: float
    dmin_all_knot: int
    dmin_all_center_m: float
    dmin_all_center_knot: int
    collisions: int
    jumps: int
    max_joint_step_rad: float
    within_limits: bool
    tolerance_m: float
    # the whole motion, joint-interpolated between knots (cgaplan.objective.sweep); NaN: not
    # assessed, which no solution passes
    dmin_swept_m: float = math.nan
    dmin_swept_interval: int = 0  # 0-based knot i of the interval [i, i + 1]
    max_deviation_between_knots_m: float = math.nan
    between_knots_tolerance_m: float | None = None
    # the tool's largest angle error at a knot and its tolerance; None: the orientation is free
    max_orientation_error_deg: float = 0.0
    orientation_tolerance_deg: float | None = None
    # the interpolated tool's largest angle error between knots (certified; 0 where the orientation
    # is free or not assessed) and its tolerance (None: not required)
    max_orientation_error_between_knots_deg: float = 0.0
    between_knots_orientation_tolerance_deg: float | None = None
    # least exact (coal) distance of the links to the mesh obstacles' triangles over the knots;
    # inf: no mesh
    dmin_mesh_exact_m: float = math.inf
    # with a start pose: the largest |q(knot 0) - start| over the joints (0: no start given)
    start_error_rad: float = 0.0

    @property
    def within_tolerance(self) -> bool:
        """On the path at every knot: the position, and the orientation where it is tracked."""
        return self.max_deviation_m <= self.tolerance_m and self.within_orientation_tolerance

    @property
    def within_orientation_tolerance(self) -> bool:
        tol = self.orientation_tolerance_deg
        return tol is None or self.max_orientation_error_deg <= tol

    @property
    def collision_free(self) -> bool:
        return self.collisions == 0

    @property
    def continuous(self) -> bool:
        return self.jumps == 0

    @property
    def valid(self) -> bool:
        return bool(acceptable(self.max_deviation_m, self.collisions, self.jumps, self.tolerance_m,
                               self.within_limits, dmin_swept_m=self.dmin_swept_m,
                               max_deviation_between_knots_m=self.max_deviation_between_knots_m,
                               between_knots_tolerance_m=self.between_knots_tolerance_m,
                               max_orientation_error_rad=math.radians(self.max_orientation_error_deg),
                               orientation_tolerance_rad=(None if self.orientation_tolerance_deg is None
                                                          else math.radians(self.orientation_tolerance_deg)),
                               dmin_mesh_exact_m=self.dmin_mesh_exact_m,
                               start_error_rad=self.start_error_rad,
                               max_orientation_error_between_knots_rad=math.radians(
                                   self.max_orientation_error_between_knots_deg),
                               between_knots_orientation_tolerance_rad=(
                                   None if self.between_knots_orientation_tolerance_deg is None
                                   else math.radians(self.between_knots_orientation_tolerance_deg))))

    def to_json(self) -> dict[str, Any]:
        """The criteria as written out: point numbers 1-based, verdicts spelled out."""
        return {
            "fitness": self.fitness,
            "total_deviation_m": self.total_deviation_m,
            "max_deviation_m": self.max_deviation_m,
            "penalty": self.penalty,
            "dmin_all_m": self.dmin_all_m,
            "dmin_all_point": self.dmin_all_knot + 1,
            "dmin_all_center_m": self.dmin_all_center_m,
            "dmin_all_center_point": self.dmin_all_center_knot + 1,
            "collisions": self.collisions,
            "collision_free": self.collision_free,
            "within_limits": self.within_limits,
            "within_tolerance": self.within_tolerance,
            "jumps": self.jumps,
            "max_joint_step_rad": self.max_joint_step_rad,
            "continuous": self.continuous,
            "tolerance_m": self.tolerance_m,
            "dmin_swept_m": self.dmin_swept_m,
            "dmin_swept_interval": self.dmin_swept_interval + 1,
            "max_deviation_between_knots_m": self.max_deviation_between_knots_m,
            "between_knots_tolerance_m": self.between_knots_tolerance_m,
            "max_orientation_error_deg": self.max_orientation_error_deg,
            "orientation_tolerance_deg": self.orientation_tolerance_deg,
            "max_orientation_error_between_knots_deg": self.max_orientation_error_between_knots_deg,
            "between_knots_orientation_tolerance_deg": self.between_knots_orientation_tolerance_deg,
            "dmin_mesh_exact_m": self.dmin_mesh_exact_m,
            "start_error_rad": self.start_error_rad,
            "valid": self.valid,
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> "Criteria":
        names = {f.name for f in fields(cls)}
        values = {k: v for k, v in data.items() if k in names}
        values["dmin_all_knot"] = int(data["dmin_all_point"]) - 1
        values["dmin_all_center_knot"] = int(data["dmin_all_center_point"]) - 1
        values["dmin_swept_interval"] = int(data["dmin_swept_interval"]) - 1
        return cls(**values)

    def replace(self, **changes) -> "Criteria":
        return Criteria(**{**asdict(self), **changes})
