"""What a run optimises: eq. 13–19 plus the continuity term, in one place.

The engine evaluates populations with it, and the planner assesses every
solution with it (on the numpy reference), so the fitness a result reports is
the fitness the run optimised.
"""

from __future__ import annotations

import math
from typing import Callable, Literal

import numpy as np

from cgaplan.model.problem import Problem
from cgaplan.objective.sweep import max_deviation_between_knots, sphere_link_clearance, swept_clearance
from cgaplan.objective.continuity import joint_steps, jump_counts, jump_counts_fused
from cgaplan.objective.criteria import Criteria
from cgaplan.objective.reference import Evaluation, evaluate, fitness

Backend = Literal["numba", "numpy"]
# the swept clearance is certified to within this of the truth (never above it): a tenth
# of a millimetre, far below any safety distance a cell uses, in a few milliseconds
SWEPT_RESOLUTION_M = 1e-4


class Objective:
    """Eq. 13–19 for a population ``(N_p, M, N_k)``, plus ``jump_penalty`` per jump.

    The L1 deviation alone rewards sharpening a smooth passage between two
    branches into a jump (every knot then lies on some branch), which no joint
    can follow; the continuity term makes such a path lose to one that stays on
    a branch.  ``jump_penalty = 0`` is eq. 15 as printed.  Jumps are counted
    either way: a path with a jump is never a solution.
    """

    def __init__(self, problem: Problem, jump_penalty: float = 0.0, backend: Backend = "numba"):
        self.problem = problem
        self.jump_penalty = float(jump_penalty)
        self.backend = backend
        self._equations: Callable[[np.ndarray], Evaluation]
        if backend == "numba":
            from cgaplan.objective.kernel import FastEvaluator
            self._equations = FastEvaluator(problem)
            self._jumps = jump_counts_fused
        elif backend == "numpy":
            self._equations = lambda pop: evaluate(problem, pop)
            self._jumps = jump_counts
        else:
            raise ValueError(f"kernel: unknown backend {backend!r}")

    def __call__(self, population: np.ndarray) -> Evaluation:
        ev = self._equations(population)
        ev.jumps = self._jumps(np.ascontiguousarray(population, dtype=float), self.problem.max_joint_step)
        if self.jump_penalty > 0 and ev.jumps.any():
            ev.penalty = ev.penalty + self.jump_penalty * ev.jumps
            ev.fitness = fitness(ev.total_deviation, ev.penalty)
        return ev

    def criteria(self, joint_path: np.ndarray) -> Criteria:
        """All criteria of one joint path ``(M, N_k)``, the motion between knots included."""
        q = np.asarray(joint_path, dtype=float)
        ev = self(q[None])
        pr = self.problem
        swept = swept_clearance(pr.robot, q, sphere_link_clearance(pr.robot.chain.link_ends, pr.link_radii,
                                                                   pr.obstacle_centres,
                                                                   pr.obstacle_radii),
                                resolution_m=SWEPT_RESOLUTION_M)
        between = max_deviation_between_knots(pr.robot, q, pr.desired_task, pr.task_index,
                                              resolution_m=min(1e-5, pr.tolerance / 10))
        lim = self.problem.limits
        tracked = pr.orientation.tracked
        inside = bool(np.all((q >= lim[:, :1] - 1e-12) & (q <= lim[:, 1:] + 1e-12)))
        steps = joint_steps(q)
        return Criteria(
            fitness=float(ev.fitness[0]),
            total_deviation_m=float(ev.total_deviation[0]),
            max_deviation_m=float(ev.max_deviation[0]),
            penalty=float(ev.penalty[0]),
            dmin_all_m=float(ev.dmin_all[0]),
            dmin_all_knot=int(ev.dmin_point[0]),
            dmin_all_center_m=float(ev.dcentre_all[0]),
            dmin_all_center_knot=int(ev.dcentre_point[0]),
            collisions=int(ev.n_col[0]),
            jumps=int(ev.jumps[0]),
            max_joint_step_rad=float(steps.max()) if steps.size else 0.0,
            within_limits=inside,
            tolerance_m=self.problem.tolerance,
            dmin_swept_m=swept.dmin_swept_m,
            dmin_swept_interval=swept.interval,
            max_deviation_between_knots_m=between.max_deviation_m,
            between_knots_tolerance_m=pr.between_knots_tolerance,
            max_orientation_error_deg=math.degrees(float(ev.max_orientation_error[0])),
            orientation_tolerance_deg=math.degrees(pr.orientation.tolerance_rad) if tracked else None,
        )
