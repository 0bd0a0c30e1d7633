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
from cgaplan.model.kinematics import chain_points
from cgaplan.objective.sweep import (max_deviation_between_knots, max_orientation_error_between_knots, swept_clearance,
                                    world_link_clearance)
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
        self._jumps: Callable[[np.ndarray, float], np.ndarray]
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
        assert ev.jumps is not None  # __call__ always counts them
        pr = self.problem
        # the meshes enter the swept check as their cover boxes, which contain them: a positive
        # certified swept clearance to the cover certifies the mesh clear between the knots too
        swept = swept_clearance(pr.robot, q, world_link_clearance(pr), resolution_m=SWEPT_RESOLUTION_M,
                                pairs=pr.self_pairs)
        between = max_deviation_between_knots(pr.robot, q, pr.desired_task, pr.task_index,
                                              resolution_m=min(1e-5, pr.tolerance / 10))
        tracked = pr.orientation.tracked
        turn = max_orientation_error_between_knots(
            pr.robot, q, pr.orientation, resolution_rad=min(1e-5, pr.orientation.tolerance_rad / 10))
        bk_turn = pr.between_knots_orientation_tolerance
        lim = self.problem.limits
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
            max_orientation_error_between_knots_deg=math.degrees(turn.max_error_rad),
            between_knots_orientation_tolerance_deg=None if bk_turn is None else math.degrees(bk_turn),
            dmin_mesh_exact_m=exact_mesh_clearance(pr, q),
            start_error_rad=0.0 if pr.start is None else float(np.abs(q[:, 0] - np.asarray(pr.start)).max()),
        )


def exact_mesh_clearance(problem: Problem, joint_path: np.ndarray) -> float:
    """Least exact signed distance (coal, :func:`~cgaplan.model.mesh.capsule_mesh_distance`) of any
    link capsule to any mesh obstacle's triangles over the knots of ``joint_path`` ``(M, N_k)``;
    ``inf`` without meshes.  The search only saw the meshes' cover boxes, which contain them, so this
    is never below the cover's figure: it is the check that the mesh itself agrees."""
    if not problem.meshes:
        return float("inf")
    from cgaplan.model.mesh import capsule_mesh_distance
    pts = chain_points(problem.robot, np.asarray(joint_path, dtype=float).T)  # (N_k, n_points, 3)
    ends = problem.robot.chain.link_ends
    p1, p2 = pts[:, ends[:, 0]], pts[:, ends[:, 1]]
    radii = np.broadcast_to(problem.link_radii, p1.shape[:-1])
    return min(float(capsule_mesh_distance(p1, p2, radii, m.mesh).min(initial=np.inf))
               for m in problem.meshes)
