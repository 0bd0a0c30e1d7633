"""The issue's target table: the four seed cases over 12 seeds, for a preset.

    python benchmarks/seed_cases.py --preset default --seeds 12
    python benchmarks/seed_cases.py --preset paper --seeds 12 --max-generations 1500

Success means: max deviation <= tolerance, collision-free, within limits, without
jumps, and on the safest feasible branch (the closed-form table's largest
D_minAll, to 0.1 mm).  "CGA alone" is the selected solution before polish.
Prints a Markdown table; --json writes every run.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time

from cgaplan.analysis.branches import branch_table
from cgaplan.planner.plan import solve
from cgaplan.scenario import BUILTIN_SCENARIOS, load_scenario


HEADER = ("| case | success | safest branch | CGA alone ≤ tol | max dev CGA median / worst (mm) | "
          "max dev final median / worst (mm) | gen. to tolerance median / worst | "
          "generations run median / worst | wall s median / worst |\n|---|---|---|---|---|---|---|---|---|")


def row(name: str, res: list[dict]) -> str:
    med = lambda k, xs=res: statistics.median(x[k] for x in xs)  # noqa: E731
    worst = lambda k, xs=res: max(x[k] for x in xs)  # noqa: E731
    n = len(res)
    reached = [x for x in res if x["cga_within_tolerance"]]
    gen_tol = (f"{med('found_generation', reached):.0f} / {worst('found_generation', reached)}"
               if reached else "– (never)")
    return (f"| {name} | {sum(x['success'] for x in res)}/{n} | {sum(x['on_safest'] for x in res)}/{n} | "
            f"{len(reached)}/{n} | "
            f"{med('cga_max_deviation_m') * 1e3:.4g} / {worst('cga_max_deviation_m') * 1e3:.4g} | "
            f"{med('max_deviation_m') * 1e3:.3g} / {worst('max_deviation_m') * 1e3:.3g} | {gen_tol} | "
            f"{med('generations'):.0f} / {worst('generations')} | "
            f"{med('wall_time_s'):.2f} / {worst('wall_time_s'):.2f} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="default")
    ap.add_argument("--seeds", type=int, default=12)
    ap.add_argument("--max-generations", type=int, default=None)
    ap.add_argument("--cases", default=",".join(BUILTIN_SCENARIOS))
    ap.add_argument("--json", default=None, help="write every run to this file")
    ap.add_argument("--from-json", default=None, help="print the table of runs saved by --json")
    ap.add_argument("--cga", default="{}", help='CGA overrides as JSON, e.g. \'{"extend_rate": 0}\'')
    args = ap.parse_args()
    if args.from_json:
        with open(args.from_json, encoding="utf-8") as fh:
            runs = json.load(fh)
        print(HEADER)
        for name in dict.fromkeys(r["case"] for r in runs):
            print(row(name, [r for r in runs if r["case"] == name]))
        return
    over = json.loads(args.cga)
    if args.max_generations is not None:
        over["max_generations"] = args.max_generations
    runs = []
    print(f"preset {args.preset}, seeds 0-{args.seeds - 1}, overrides {over or 'none'}; "
          f"{platform.processor() or platform.machine()}, {time.strftime('%Y-%m-%d')}\n")
    print(HEADER)
    for name in args.cases.split(","):
        sc, base = load_scenario(name)
        prob = sc.compile(base)
        rows = branch_table(prob)
        safest = next(r.criteria.dmin_all_m for r in rows if r.safest)
        res = []
        for seed in range(args.seeds):
            r = solve(prob, sc.config(args.preset, **over), seed=seed)
            s = r.selected.criteria
            cga = r.selected.cga or s
            on_safest = abs(s.dmin_all_m - safest) <= 1e-4
            res.append({
                "case": name, "seed": seed, "success": bool(r.success and on_safest),
                "valid": r.success, "on_safest": on_safest,
                "cga_within_tolerance": cga.within_tolerance,
                "cga_max_deviation_m": cga.max_deviation_m, "max_deviation_m": s.max_deviation_m,
                "found_generation": r.selected.found_generation, "generations": r.run.generations,
                "termination": r.run.termination, "wall_time_s": r.run.wall_time_s,
                "dmin_all_m": s.dmin_all_m, "fitness": s.fitness,
            })
        runs += res
        print(row(name, res), flush=True)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(runs, fh, indent=1)


if __name__ == "__main__":
    main()
