"""The six-joint PUMA 560 on pose tasks: does each seed alone find every valid branch (the census)?

    python benchmarks/puma_pose.py --seeds 3
    python benchmarks/puma_pose.py --seeds 3 --drawn 15
    python benchmarks/puma_pose.py --seeds 3 --cga '{"continuation_share": 0}'

The cases are those of ``tests/test_pose_task.py`` (one source for their construction and their
ground truth): the line holding a constant orientation past a sphere, and with ``--drawn N`` the
first N tasks drawn by its ``random_case`` (seeds 1000, 1001, ...: lines and arcs that turn the
tool, 1-3 spheres, at least 2 valid branches).  The truth is the closed-form IK
(``robot.analytic_ik``): each branch continuous inside the limits and valid (no collision).  For
each seed: whether the plan succeeded, the valid branches it found against the truth, whether it
selected the safest (a branch of the largest closed-form D_minAll, and as clear), generations and
wall time.  The last line sums up: census complete k/n, safest k/n, median wall time.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_pose_task import branch_of, pose_line, random_case, valid_branches  # noqa: E402

from cgaplan.cga.config import make_config  # noqa: E402
from cgaplan.planner.plan import solve  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--drawn", type=int, default=0, help="also this many drawn cases (lines and arcs)")
    ap.add_argument("--cga", default="{}", help="CGA overrides as JSON")
    args = ap.parse_args()
    cfg = make_config("default", **json.loads(args.cga))
    print(f"default preset, continuation_share {cfg.islands.continuation_share}")
    line = pose_line([[0.1, 0.45, 0.75]], [0.08])
    cases = [("line", line, valid_branches(line))]
    cases += [(f"drawn {k}", *random_case(1000 + k, 2)) for k in range(args.drawn)]
    complete = safe = runs = 0
    walls = []
    for name, problem, truth in cases:
        best = max(d for _, d in truth.values())
        for seed in range(args.seeds):
            r = solve(problem, cfg, seed=seed)
            found = {branch_of(s.joint_path_rad, truth) for s in r.solutions if s.criteria.valid}
            sel = branch_of(r.selected.joint_path_rad, truth)
            on_safest = r.success and sel is not None and truth[sel][1] >= best - 1e-3 \
                and r.selected.criteria.dmin_all_m >= best - 1e-3
            runs += 1
            complete += set(truth) <= found
            safe += on_safest
            walls.append(r.run.wall_time_s)
            print(f"{name} seed {seed}: success {r.success}, valid branches {sorted(truth)}, "
                  f"found {sorted(str(b) for b in found)}, census {'complete' if set(truth) <= found else 'MISSING'}, "
                  f"safest {on_safest}, generations {r.run.generations}, wall {r.run.wall_time_s:.2f} s", flush=True)
    print(f"census complete {complete}/{runs}, safest selected {safe}/{runs}, "
          f"median wall {statistics.median(walls):.2f} s")


if __name__ == "__main__":
    main()
