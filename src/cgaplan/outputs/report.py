"""Self-contained HTML reports: tables, the figures and an interactive 3D view on one page.

The page needs no network: figures are inline PNG data URIs, the data is JSON in
a ``<script type="application/json">`` element, and the 3D view is a small
hand-written canvas renderer, ``viewer.js`` beside this module (package data),
inlined into each page: drag to rotate, wheel to zoom, double-click to reset.
It animates the selected motion with the obstacles (spheres), the desired path
and the traced end-effector path.

:func:`write_run_report` is ``cgaplan solve --report FILE``; :mod:`cgaplan.apps.reproduce`
builds its page for the paper's Tables 1, 2, 4, 5 from the same pieces.
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Sequence
from importlib.resources import files
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cgaplan import __version__
from cgaplan.analysis.labels import labelled
from cgaplan.model.kinematics import chain_points
from cgaplan.model.problem import Problem
from cgaplan.objective.reference import evaluate
from cgaplan.outputs.figures import FIGURE_SIZE_PX, Figure, run_figures, scene_bounds, shape_outlines
from cgaplan.outputs.io import _default, atomic_write_text, finite_or_none
from cgaplan.records import PlanResult, Solution

if TYPE_CHECKING:  # scipy, which timing needs, is the optional 'trajectory' extra
    from cgaplan.planner.timing import Trajectory

CANVAS_PX = (760, 540)

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0 auto;max-width:1700px;
padding:1em 2em;color:#222;background:#fff}
h1{font-size:1.5em}h2{font-size:1.25em;border-bottom:1px solid #ddd;padding-bottom:.2em;margin-top:2em}
h3{font-size:1.05em}
table{border-collapse:collapse;margin:.6em 0;font-size:.88em}
th,td{border:1px solid #ccc;padding:.25em .55em;text-align:left;vertical-align:top}
th{background:#f2f2f2}td.num{text-align:right;font-variant-numeric:tabular-nums}
tr.selected td{background:#eef6ee}
.figs{display:flex;flex-wrap:wrap;gap:1em}
figure{margin:0;width:min(100%,%(fw)dpx)}figure img{width:100%%;height:auto;border:1px solid #eee}
figcaption{font-size:.82em;color:#555}
.view{display:inline-block;border:1px solid #ccc;padding:.4em;background:#fafafa}
.view canvas{display:block;cursor:grab;touch-action:none}
.controls{font-size:.85em;margin-top:.3em;display:flex;gap:.6em;align-items:center}
.controls input{flex:1}
ul.diff li{margin:.15em 0}
.muted{color:#666;font-size:.85em}
""".replace("%(fw)d", str(FIGURE_SIZE_PX[0])).replace("%%", "%")

def viewer_js() -> str:
    """The 3D view's script, read from the package (``cgaplan/outputs/viewer.js``)."""
    js = files("cgaplan.outputs").joinpath("viewer.js").read_text(encoding="utf-8")
    if "</script" in js.lower():  # would end the inline <script> element early
        raise ValueError("viewer.js: must not contain '</script'")
    return js


def esc(text) -> str:
    return html.escape(str(text), quote=True)


def json_for_script(data) -> str:
    """JSON that is safe inside ``<script>``: ``<``, ``>`` and ``&`` only occur in strings, escaped there."""
    text = json.dumps(finite_or_none(data), default=_default, allow_nan=False, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def view_data(problem: Problem, joint_path_rad: np.ndarray, title: str) -> dict:
    """What the 3D view animates along a joint path ``(N_k, M)``: the chain points at every knot,
    the path, the spheres, and the other shapes as polylines (planes as squares the scene's size,
    meshes as their cover boxes)."""
    pts = chain_points(problem.robot, np.asarray(joint_path_rad, dtype=float))  # (N_k, n_points, 3)
    planar = 2 not in problem.task and bool(np.all(np.abs(pts[..., 2]) < 1e-9)) and \
        bool(np.all(np.abs(problem.obstacle_centres[:, 2]) < 1e-9))
    return {
        "title": title,
        "planar": planar,
        "chain": np.round(pts, 6).tolist(),
        "desired": np.round(problem.desired, 6).tolist(),
        "obstacles": [{"c": c.tolist(), "r": float(r)} for c, r in
                      zip(problem.obstacle_centres, problem.obstacle_radii)],
        "link_radius": [float(r) for r in problem.link_radii],
        "links": problem.robot.chain.link_ends.tolist(),
        # the least clearance at each knot, so the view can show the colliding (or too close) poses
        "clearance": [None if not np.isfinite(c) else round(float(c), 6) for c in
                      evaluate(problem, np.asarray(joint_path_rad, dtype=float).T[None]).knot_clearance[0]],
        "safety_m": float(problem.safety_distance),
        "shapes": [{"kind": kind, "line": np.round(line, 6).tolist()}
                   for kind, line in shape_outlines(problem, *scene_bounds(problem, pts))],
    }


def viewer_html(view_id: str) -> str:
    w, h = CANVAS_PX
    return (f'<div class="view" data-view="{esc(view_id)}"><canvas width="{w}" height="{h}"></canvas>'
            '<div class="controls"><button type="button">pause</button>'
            '<input type="range" min="0" max="0" value="0" aria-label="path point">'
            '<span class="knot"></span></div></div>')


def table_html(header: list[str], rows: list[list], row_class: list[str] | None = None,
               raw: bool = False) -> str:
    """A table; cells are escaped unless ``raw``."""
    cell = (lambda c: str(c)) if raw else esc
    out = ["<table><thead><tr>" + "".join(f"<th>{esc(h)}</th>" for h in header) + "</tr></thead><tbody>"]
    for k, r in enumerate(rows):
        cls = f' class="{row_class[k]}"' if row_class and row_class[k] else ""
        out.append(f"<tr{cls}>" + "".join(f"<td>{cell(c)}</td>" for c in r) + "</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def figures_html(figs: list[Figure], prefix: str = "") -> str:
    out = ['<div class="figs">']
    for f in figs:
        data = base64.b64encode(f.png).decode("ascii")
        out.append(f'<figure id="{esc(prefix + f.name)}"><img alt="{esc(f.caption)}" width="{FIGURE_SIZE_PX[0]}" '
                   f'height="{FIGURE_SIZE_PX[1]}" src="data:image/png;base64,{data}">'
                   f"<figcaption>{esc(f.caption)}</figcaption></figure>")
    out.append("</div>")
    return "".join(out)


def page(title: str, body: str, views: dict[str, dict]) -> str:
    """One self-contained page: no external resource of any kind."""
    return (
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
        f"<title>{esc(title)}</title><style>{CSS}</style></head><body>"
        f"<h1>{esc(title)}</h1>{body}"
        f'<p class="muted">cgaplan {esc(__version__)}</p>'
        f'<script type="application/json" id="cgaplan-data">{json_for_script({"views": views})}</script>'
        f"<script>{viewer_js()}</script></body></html>\n"
    )


def _fmt(v, f="{:.4f}") -> str:
    return "–" if v is None else f.format(v)


def solutions_table(solutions: Sequence[Solution], front: Sequence[int] = ()) -> str:
    """The distinct solutions of one run with the criteria of Tables 1–5, and every other one that
    decides validity (jumps, the clearance swept between knots), so a reader sees why one is not valid.

    Where a redundant task's front labelled some (``safest`` ... ``lightest``), also the label, the
    joint travel and whether it is on the front of D_minAll against travel (``front``: indices into
    ``solutions``, :attr:`~cgaplan.records.PlanResult.front`), as ``cgaplan solve`` prints them."""
    has_branch = any(s.branch for s in solutions)
    has_front = any(s.label for s in solutions)
    on = set(front)
    header = ["solution"] + (["branch"] if has_branch else []) + (
        ["label", "joint travel (rad)", "on the front"] if has_front else []) + [
        "selected", "F", "max deviation (mm)", "collision-free", "joint-limit feasible", "no jump",
        "D_minAll (m, eq. 10)", "sample point", "to centres (m)", "swept (m)", "valid"]
    rows, cls = [], []
    for k, s in enumerate(solutions, start=1):
        c = s.criteria
        rows.append([k] + ([s.branch.label if s.branch else "–"] if has_branch else []) + (
            [s.label or "–", f"{s.joint_travel_rad:.3f}", "yes" if k - 1 in on else "no"] if has_front else []) + [
            "selected" if s.selected else "not selected", f"{c.fitness:.7f}",
            f"{c.max_deviation_m * 1e3:.4g}", "yes" if c.collision_free else f"no ({c.collisions} points)",
            "feasible" if c.within_limits else "not feasible",
            "yes" if c.continuous else f"no ({c.jumps} jumps)", _fmt(c.dmin_all_m), c.dmin_all_knot + 1,
            _fmt(c.dmin_all_center_m), _fmt(c.dmin_swept_m), "yes" if c.valid else "no"])
        cls.append("selected" if s.selected else "")
    return table_html(header, rows, cls)


def run_report_html(problem: Problem, plan: PlanResult, trajectory: Trajectory | None = None) -> str:
    """The page for one run: summary, distinct solutions, 3D view of the selected motion, figures."""
    plan = labelled(problem, plan)
    figs = run_figures(problem, plan, trajectory=trajectory)
    sel = plan.selected
    c = sel.criteria
    verdict = "success" if plan.success else "no solution within tolerance, collision-free and within limits"
    if not plan.polish_enabled:
        polish = "off"
    elif sel.polish is None:
        polish = "not accepted (not run)"
    else:
        polish = "accepted" if sel.polish.accepted else f"not accepted ({sel.polish.reason})"
    summary: list[list] = [
        ["scenario", plan.scenario], ["seed", plan.seed], ["preset", plan.preset],
        ["result", verdict], ["termination", f"{plan.run.termination} after {plan.run.generations} generations"],
        ["wall time", f"{plan.run.wall_time_s:.2f} s"], ["fitness F (eq. 15)", f"{c.fitness:.7f}"],
        ["max deviation", f"{c.max_deviation_m * 1e3:.6g} mm (tolerance {problem.tolerance * 1e3:g} mm)"],
        ["D_minAll (eq. 10)", f"{_fmt(c.dmin_all_m)} m at path point {c.dmin_all_knot + 1}"],
        ["D_minAll to obstacle centres", f"{_fmt(c.dmin_all_center_m)} m at path point "
                                         f"{c.dmin_all_center_knot + 1}"],
        ["collisions", c.collisions],
        ["polish", polish],
    ]
    title = f"{problem.name}: selected solution (seed {plan.seed})"
    body = (f"<h2>Run</h2>{table_html(['', ''], summary)}"
            f"<h2>Distinct solutions (as Tables 1–5)</h2>{solutions_table(plan.solutions, plan.front)}"
            f"<h2>Selected motion</h2>{viewer_html('run')}"
            f"<h2>Figures</h2>{figures_html(figs)}")
    views = {"run": view_data(problem, sel.joint_path_rad, title)}
    return page(f"cgaplan report: {problem.name}, seed {plan.seed}", body, views)


def write_run_report(problem: Problem, plan: PlanResult, path: Path, trajectory: Trajectory | None = None) -> None:
    """``cgaplan solve --report FILE``: one self-contained HTML page for one run."""
    atomic_write_text(Path(path), run_report_html(problem, plan, trajectory))
