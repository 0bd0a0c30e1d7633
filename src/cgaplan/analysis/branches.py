"""The paper's Tables 1–5 from closed-form IK: every branch along the path, with its criteria."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from cgaplan.analysis.ik import branch_paths, fit_limits
from cgaplan.model.problem import Problem
from cgaplan.planner.plan import assess
from cgaplan.records import BranchRow


def branch_row(problem: Problem, label: str, raw: np.ndarray) -> BranchRow:
    """One closed-form branch ``raw`` ``(M, N_k)`` (NaN where out of reach), fitted into the limits and assessed.

    A branch is joint-limit feasible when each joint's curve, unwrapped along the
    path, has a representative inside its limits (digest item 7); an infeasible
    one is assessed as unwrapped.
    """
    if not np.all(np.isfinite(raw)):
        return BranchRow(label, joint_limit_feasible=False, joint_path_rad=None, criteria=None)
    fitted = [fit_limits(raw[h], *problem.limits[h]) for h in range(raw.shape[0])]
    path = np.vstack([f if f is not None else np.unwrap(raw[h]) for h, f in enumerate(fitted)]).T  # (N_k, M)
    return BranchRow(label, joint_limit_feasible=all(f is not None for f in fitted), joint_path_rad=path,
                     criteria=assess(problem, path).criteria)


def branch_table(problem: Problem) -> list[BranchRow]:
    """One row per closed-form branch; the safest is the feasible, collision-free one with the largest
    D_minAll (eq. 10): the one the planner should select."""
    rows = [branch_row(problem, label, raw) for label, raw in branch_paths(problem.robot, problem.desired)]
    clear = {k: r.criteria.dmin_all_m for k, r in enumerate(rows)
             if r.joint_limit_feasible and r.criteria is not None and r.criteria.collision_free}
    best = max(clear, key=clear.__getitem__) if clear else None  # the first of equals
    return [replace(r, safest=k == best) for k, r in enumerate(rows)]
