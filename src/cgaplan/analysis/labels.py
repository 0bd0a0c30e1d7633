"""Which closed-form IK branch a joint path lies on: labels that mean the same in every seed.

A solution is matched to the nearest branch of
:func:`cgaplan.analysis.branches.branch_table` by the mean wrapped joint-angle
difference.  Labelling returns new records; nothing is changed in place.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from cgaplan.analysis.branches import branch_table
from cgaplan.model.problem import Problem
from cgaplan.records import BranchMatch, BranchRow, PlanResult, Solution


def pose_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle difference in [-pi, pi]: which branch a path is on is a question of poses, and
    theta and theta + 2 pi are the same pose (unlike a joint step, where they are a full turn).

    >>> pose_difference(np.array([3.0]), np.array([-3.0])).round(6).tolist()
    [-0.283185]
    """
    d = np.subtract(a, b)
    return d - (2 * np.pi) * np.rint(d / (2 * np.pi))


def _branch_paths(rows: Sequence[BranchRow]) -> list[tuple[str, np.ndarray]]:
    return [(r.label, r.joint_path_rad) for r in rows if r.joint_path_rad is not None]


def match_branch(joint_path_rad: np.ndarray, rows: Sequence[BranchRow]) -> BranchMatch | None:
    """The branch nearest to a joint path ``(N_k, M)``, by mean wrapped angle difference
    (``None`` where no branch reaches the whole path)."""
    paths = _branch_paths(rows)
    if not paths:
        return None
    if any(ref.shape != np.shape(joint_path_rad) for _, ref in paths):
        raise ValueError("joint path shape differs from the closed-form branch's")
    d = np.array([np.abs(pose_difference(joint_path_rad, ref)).mean() for _, ref in paths])
    k = int(np.argmin(d))  # the first of equals, in table order
    return BranchMatch(paths[k][0], float(d[k]))


def match_knots(joint_path_rad: np.ndarray, rows: Sequence[BranchRow]) -> str | None:
    """For a path that jumps: the nearest branch knot by knot, as ``a → b → ...``."""
    paths = _branch_paths(rows)
    if not paths:
        return None
    d = np.stack([np.abs(pose_difference(joint_path_rad, ref)).mean(axis=1) for _, ref in paths])  # (B, N_k)
    seq = [paths[k][0] for k in np.argmin(d, axis=0)]
    runs = [seq[0]] + [b for a, b in zip(seq, seq[1:]) if a != b]
    return " → ".join(runs)


def label_solution(solution: Solution, rows: Sequence[BranchRow]) -> Solution:
    """The solution with its branch.  One with a jump (not ``continuous``) switches branch part
    way: its label is the sequence of branches it visits, which no table column counts."""
    match = match_branch(solution.joint_path_rad, rows)
    if match is not None and not solution.criteria.continuous:
        match = replace(match, label=match_knots(solution.joint_path_rad, rows) or match.label)
    return replace(solution, branch=match)


def label_plan(plan: PlanResult, rows: Sequence[BranchRow]) -> PlanResult:
    """The plan with every solution labelled (and so :attr:`PlanResult.selected_branch` set)."""
    return replace(plan, solutions=tuple(label_solution(s, rows) for s in plan.solutions))


def labelled(problem: Problem, plan: PlanResult) -> PlanResult:
    """The plan with the closed-form branch label of each solution, for the robots that have
    a closed-form IK (``Robot.closed_form``, a capability of the built-ins); others unchanged."""
    if problem.robot.closed_form is None:
        return plan
    return label_plan(plan, branch_table(problem))
