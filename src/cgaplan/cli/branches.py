"""``cgaplan branches``: the closed-form table of every IK branch along the path (Tables 1–5)."""

from __future__ import annotations

from typing import Annotated, Optional

import typer
from rich.table import Table

from cgaplan.cli.options import check_outputs, err_console, fail, out_console, write_output
from cgaplan.outputs.io import write_json
from cgaplan.scenario import load_scenario

def _cell(value: object, fmt: str = "{:.4f}") -> str:
    return "-" if value is None else fmt.format(value)


def branches(
    scenario: str = typer.Argument(..., help="a scenario whose robot is a built-in (planar-2r, puma560)"),
    json_out: Annotated[Optional[str], typer.Option("--json", help="write the table as JSON to FILE, or - for stdout")] = None,
) -> None:
    """The closed-form table of every IK branch along the path (analysis only, as Tables 1–5)."""
    from cgaplan.analysis.branches import branch_table

    check_outputs({"--json": None if json_out == "-" else json_out})
    sc, base = load_scenario(scenario)
    problem = sc.compile(base)
    if problem.robot.closed_form is None:
        fail(f"robot: {problem.robot.name!r} has no closed-form IK (the built-in robots planar-2r and "
             "puma560 have one; a robot a file describes has none, whatever its name)")
    rows = [r.to_json() for r in branch_table(problem)]
    if json_out is not None:
        table = {"scenario": problem.name, "robot": problem.robot.name, "solutions": rows}
        write_output("--json", json_out, lambda: write_json(json_out, table))
    console = err_console() if json_out == "-" else out_console()
    t = Table("branch", "reachable", "limits", "collision-free", "D_minAll m", "point", "centre m",
              "centre point", "safest", title=f"{problem.name}: closed-form branches")
    for r in rows:
        t.add_row(r["label"], "yes" if r["reachable"] else "no",
                  "feasible" if r["joint_limit_feasible"] else "not feasible",
                  "-" if r["collision_free"] is None else ("yes" if r["collision_free"] else "no"),
                  _cell(r["dmin_all_m"]), _cell(r["dmin_all_point"], "{}"), _cell(r["dmin_all_center_m"]),
                  _cell(r["dmin_all_center_point"], "{}"), "*" if r["safest"] else "")
    console.print(t)
