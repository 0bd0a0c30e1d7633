"""The Drake peer as one whole process, the counterpart of ``python -m cgaplan solve CASE``.

``python -m cgaplan.apps.peers.drake_process CASE [--json FILE]`` imports the pydrake
modules it needs, builds the model of scenario CASE (a built-in name or a file) and plans it once with
:func:`cgaplan.apps.peers.drake_ik.plan_drake`.  Exit status 0 when the selected path
is valid, 1 when not, as ``cgaplan solve``.
"""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--json", dest="json_file", help="write the result as JSON to FILE")
    a = ap.parse_args(argv)
    # the pydrake modules the peer needs are imported on its first call (not pydrake.all)
    from cgaplan.apps.peers.drake_ik import plan_drake
    from cgaplan.outputs.io import write_json
    from cgaplan.scenario import load_scenario

    sc, base = load_scenario(a.scenario)
    problem = sc.compile(base)
    res = plan_drake(problem)
    if a.json_file is not None:
        write_json(a.json_file, {"scenario": problem.name, **res.to_json()})
    dmin = "-" if res.criteria is None else f"{res.criteria.dmin_all_m:.4f} m"
    print(f"{problem.name}: {'success' if res.success else 'FAILED'}, {res.branches} branches, "
          f"D_minAll {dmin}, {res.wall_time_s:.3f} s")
    return 0 if res.success else 1


if __name__ == "__main__":
    sys.exit(main())
