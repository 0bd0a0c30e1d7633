"""The paper's Tables 1–5 from closed-form IK: every branch along the path, with its criteria."""

from __future__ import annotations

import numpy as np

from cgaplan.analysis.ik import branch_paths, fit_limits
from cgaplan.planner.plan import assess
from cgaplan.model.problem import Problem


def branch_table(problem: Problem) -> list[dict]:
    """One row per closed-form branch: feasibility, clearance (eq. 10) and centre distance.

    A branch is joint-limit feasible when each joint's curve, unwrapped along the
    path, has a representative inside its limits (digest item 7).  The safest
    branch is the feasible, collision-free one with the largest D_minAll: the
    one the planner should select.
    """
    rows = []
    for label, raw in branch_paths(problem.robot, problem.desired):
        reachable = bool(np.all(np.isfinite(raw)))
        fitted = [fit_limits(raw[h], *problem.limits[h]) if reachable else None
                  for h in range(raw.shape[0])]
        feasible = reachable and all(f is not None for f in fitted)
        path = np.vstack([f if f is not None else np.unwrap(raw[h]) for h, f in enumerate(fitted)]) \
            if reachable else None
        row = {"label": label, "reachable": reachable, "joint_limit_feasible": feasible}
        if path is not None:
            s = assess(problem, path)
            row.update({
                "collision_free": s.collision_free,
                "collisions": s.collisions,
                "dmin_all_m": s.dmin_all_m,
                "dmin_all_point": s.dmin_all_point,
                "dmin_all_center_m": s.dmin_all_center_m,
                "dmin_all_center_point": s.dmin_all_center_point,
                "max_deviation_m": s.max_deviation_m,
                "joint_range_deg": [[float(np.rad2deg(c.min())), float(np.rad2deg(c.max()))] for c in path],
                "joint_path_rad": path.T.tolist(),
            })
        else:
            row.update({"collision_free": None, "collisions": None, "dmin_all_m": None,
                        "dmin_all_point": None, "dmin_all_center_m": None,
                        "dmin_all_center_point": None})
        rows.append(row)
    ok = [r for r in rows if r["joint_limit_feasible"] and r["collision_free"]]
    best = max(ok, key=lambda r: r["dmin_all_m"]) if ok else None
    for r in rows:
        r["safest"] = r is best
    return rows
