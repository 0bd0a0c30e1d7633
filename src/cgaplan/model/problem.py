"""The compiled problem: a validated scenario turned into plain arrays.

Everything the optimiser's inner loop reads lives here, in the layout the
numpy reference (:mod:`cgaplan.objective`) and the compiled kernel
(:mod:`cgaplan.kernel`) share.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cgaplan.model.robot import Robot

TASK_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class PenaltyWeights:
    """Eq. 16–19: ``P = P_min + w_D P_Dmin + w_NC P_NC`` below the safety distance."""

    p_min: float = 0.2
    w_dmin: float = 0.3
    w_nc: float = 0.5


@dataclass(frozen=True)
class Problem:
    name: str
    robot: Robot
    desired: np.ndarray  # (N_k, 3) desired Cartesian path, full x, y, z
    task: tuple[int, ...]  # tracked coordinates, indices into x, y, z
    obstacle_centres: np.ndarray  # (O, 3)
    obstacle_radii: np.ndarray  # (O,)
    safety_distance: float = 0.01  # epsilon, eq. 16-17
    tolerance: float = 0.001  # success threshold on the maximum deviation
    penalty: PenaltyWeights = field(default_factory=PenaltyWeights)
    update_rate_hz: float | None = None
    max_joint_step: float = math.pi / 6  # radians per knot; a larger step is a jump
    # the interpolated tool point's largest deviation between knots must stay below this (off: None)
    between_knots_tolerance: float | None = None
    # time parametrisation (cgaplan.planner.timing): per joint, rad/s and rad/s^2; the tool's
    # speed along the path, m/s (welding: the speed along the seam is what matters)
    velocity_limits: tuple[float, ...] | None = None
    acceleration_limits: tuple[float, ...] | None = None
    tool_speed: float | None = None
    # the robot's current joints, radians: the path starts there, which fixes the branch (None: free)
    start: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "desired", np.ascontiguousarray(self.desired, dtype=float))
        centres = np.asarray(self.obstacle_centres, dtype=float).reshape(-1, 3)
        object.__setattr__(self, "obstacle_centres", np.ascontiguousarray(centres))
        radii = np.asarray(self.obstacle_radii, dtype=float).reshape(-1)
        object.__setattr__(self, "obstacle_radii", np.ascontiguousarray(radii))

    @property
    def n_knots(self) -> int:
        return self.desired.shape[0]

    @property
    def n_joints(self) -> int:
        return self.robot.n_joints

    @property
    def limits(self) -> np.ndarray:
        return self.robot.limits

    @property
    def link_radii(self) -> np.ndarray:
        return np.asarray(self.robot.link_radius, dtype=float)

    @property
    def task_index(self) -> np.ndarray:
        return np.asarray(self.task, dtype=np.int64)

    @property
    def desired_task(self) -> np.ndarray:
        """Desired path restricted to the tracked coordinates, (N_k, N)."""
        return self.desired[:, list(self.task)]

    def times(self) -> np.ndarray | None:
        """Time stamp of each knot from the path update rate (eq. 11), if known."""
        if self.update_rate_hz is None:
            return None
        return np.arange(self.n_knots) / self.update_rate_hz
