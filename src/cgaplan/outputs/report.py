"""Self-contained HTML reports: tables, the figures and an interactive 3D view on one page.

The page needs no network: figures are inline PNG data URIs, the data is JSON in
a ``<script type="application/json">`` element, and the 3D view is a small
hand-written canvas renderer (below, ``VIEWER_JS``): drag to rotate, wheel to
zoom, double-click to reset.  It animates the selected motion with the obstacles
(spheres), the desired path and the traced end-effector path.

:func:`write_run_report` is ``cgaplan solve --report FILE``; :mod:`cgaplan.reproduce`
builds its page for the paper's Tables 1, 2, 4, 5 from the same pieces.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import numpy as np

from cgaplan import __version__
from cgaplan.outputs.figures import FIGURE_SIZE_PX, Figure, run_figures
from cgaplan.outputs.io import _default, atomic_write_text, finite_or_none
from cgaplan.model.kinematics import chain_points
from cgaplan.model.problem import Problem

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

VIEWER_JS = r"""
(function () {
  "use strict";
  var DATA = JSON.parse(document.getElementById("cgaplan-data").textContent);
  var BG = "#fafafa";
  function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }

  function Viewer(root, v) {
    var canvas = root.querySelector("canvas");
    var ctx = canvas.getContext("2d");
    var slider = root.querySelector("input[type=range]");
    var button = root.querySelector("button");
    var label = root.querySelector(".knot");
    var nK = v.chain.length;
    var dpr = window.devicePixelRatio || 1;
    var W = canvas.width, H = canvas.height;
    canvas.style.width = W + "px"; canvas.style.height = H + "px";
    canvas.width = Math.round(W * dpr); canvas.height = Math.round(H * dpr);

    // the scene's bounding box: every chain point, the path and the spheres
    var lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    function grow(p, r) {
      for (var k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], p[k] - r); hi[k] = Math.max(hi[k], p[k] + r); }
    }
    v.chain.forEach(function (pts) { pts.forEach(function (p) { grow(p, 0); }); });
    v.desired.forEach(function (p) { grow(p, 0); });
    v.obstacles.forEach(function (o) { grow(o.c, o.r); });
    var centre = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2];
    var radius = Math.max(1e-3, 0.5 * Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]));
    var floorZ = v.planar ? 0 : lo[2];

    var HOME = v.planar ? { yaw: 0, pitch: Math.PI / 2 - 1e-4 } : { yaw: -0.9, pitch: 0.45 };
    var yaw = HOME.yaw, pitch = HOME.pitch, zoom = 1;
    var knot = 0, playing = true, last = 0, hold = 0, dirty = true;
    root.dataset.frames = "0";

    // world -> screen: yaw about z, then a camera raised by pitch, mild perspective
    function project(p) {
      var x = p[0] - centre[0], y = p[1] - centre[1], z = p[2] - centre[2];
      var cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
      var x1 = cy * x - sy * y, y1 = sy * x + cy * y;
      var u = x1, w = y1 * sp + z * cp, depth = y1 * cp - z * sp;
      var dist = 4 * radius, s = dist / (dist + depth);
      var scale = zoom * 0.6 * Math.min(W, H) / radius;
      return { x: W / 2 + u * scale * s, y: H / 2 - w * scale * s, depth: depth, s: scale * s };
    }

    function polyline(points, n, style, width, dash) {
      if (n < 2) { return; }
      ctx.beginPath();
      for (var i = 0; i < n; i++) {
        var q = project(points[i]);
        if (i === 0) { ctx.moveTo(q.x, q.y); } else { ctx.lineTo(q.x, q.y); }
      }
      ctx.strokeStyle = style; ctx.lineWidth = width; ctx.setLineDash(dash || []); ctx.stroke();
      ctx.setLineDash([]);
    }

    function grid() {
      var step = Math.pow(10, Math.floor(Math.log10(radius)));
      if (radius / step < 3) { step /= 2; }
      var n = Math.ceil(1.2 * radius / step);
      var gx = Math.round(centre[0] / step) * step, gy = Math.round(centre[1] / step) * step;
      ctx.lineWidth = 1; ctx.strokeStyle = "#e2e2e2";
      for (var i = -n; i <= n; i++) {
        var a = project([gx + i * step, gy - n * step, floorZ]), b = project([gx + i * step, gy + n * step, floorZ]);
        var c = project([gx - n * step, gy + i * step, floorZ]), d = project([gx + n * step, gy + i * step, floorZ]);
        ctx.beginPath(); ctx.moveTo(a.x, a.y); ctx.lineTo(b.x, b.y); ctx.moveTo(c.x, c.y); ctx.lineTo(d.x, d.y);
        ctx.stroke();
      }
      var o = [0, 0, 0], L = 0.25 * radius;
      [["x", [L, 0, 0], "#d62728"], ["y", [0, L, 0], "#2ca02c"], ["z", [0, 0, L], "#1f77b4"]].forEach(function (t) {
        if (v.planar && t[0] === "z") { return; }
        var p = project(o), q = project(t[1]);
        ctx.beginPath(); ctx.moveTo(p.x, p.y); ctx.lineTo(q.x, q.y);
        ctx.strokeStyle = t[2]; ctx.lineWidth = 2; ctx.stroke();
        ctx.fillStyle = t[2]; ctx.font = "12px sans-serif"; ctx.fillText(t[0], q.x + 3, q.y - 3);
      });
    }

    function draw() {
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
      ctx.fillStyle = BG; ctx.fillRect(0, 0, W, H);
      grid();
      polyline(v.desired, v.desired.length, "#333", 1.5, [6, 4]);
      var traced = v.chain.map(function (pts) { return pts[pts.length - 1]; });
      polyline(traced, knot + 1, "#ff7f0e", 2.5);
      // painter's algorithm: spheres and links, far to near
      var items = [];
      v.obstacles.forEach(function (o) {
        var q = project(o.c);
        items.push({ depth: q.depth, paint: function () {
          var r = Math.max(1, o.r * q.s);
          var g = ctx.createRadialGradient(q.x - 0.35 * r, q.y - 0.35 * r, 0.1 * r, q.x, q.y, r);
          g.addColorStop(0, "#ffb3b3"); g.addColorStop(1, "#c0392b");
          ctx.beginPath(); ctx.arc(q.x, q.y, r, 0, 2 * Math.PI); ctx.fillStyle = g; ctx.globalAlpha = 0.85;
          ctx.fill(); ctx.globalAlpha = 1;
        } });
      });
      var pts = v.chain[knot];
      for (var j = 0; j + 1 < pts.length; j++) {
        (function (a, b, rl) {
          var pa = project(a), pb = project(b);
          items.push({ depth: (pa.depth + pb.depth) / 2, paint: function () {
            ctx.beginPath(); ctx.moveTo(pa.x, pa.y); ctx.lineTo(pb.x, pb.y);
            ctx.strokeStyle = "#2c5d8f"; ctx.lineCap = "round";
            ctx.lineWidth = Math.max(5, 2 * rl * (pa.s + pb.s) / 2); ctx.stroke();
            [pa, pb].forEach(function (q) {
              ctx.beginPath(); ctx.arc(q.x, q.y, 4, 0, 2 * Math.PI); ctx.fillStyle = "#17324d"; ctx.fill();
            });
          } });
        })(pts[j], pts[j + 1], v.link_radius[Math.min(j, v.link_radius.length - 1)] || 0);
      }
      items.sort(function (a, b) { return b.depth - a.depth; });
      items.forEach(function (it) { it.paint(); });
      var e = project(pts[pts.length - 1]);
      ctx.beginPath(); ctx.arc(e.x, e.y, 5, 0, 2 * Math.PI); ctx.fillStyle = "#ff7f0e"; ctx.fill();
      ctx.fillStyle = "#333"; ctx.font = "13px sans-serif";
      ctx.fillText(v.title, 10, 18);
      ctx.fillStyle = "#777"; ctx.font = "11px sans-serif";
      ctx.fillText("drag: rotate   wheel: zoom   double-click: reset", 10, H - 10);
      label.textContent = "path point " + (knot + 1) + " / " + nK;
      slider.value = String(knot);
      root.dataset.frames = String(Number(root.dataset.frames) + 1);
    }

    function tick(t) {
      if (playing && t - last > 40) {
        last = t;
        if (knot === nK - 1) {
          if (++hold > 25) { hold = 0; knot = 0; dirty = true; }
        } else { knot += 1; dirty = true; }
      }
      if (dirty) { dirty = false; draw(); }
      window.requestAnimationFrame(tick);
    }

    var drag = null;
    canvas.addEventListener("pointerdown", function (ev) {
      drag = { x: ev.clientX, y: ev.clientY }; canvas.setPointerCapture(ev.pointerId); canvas.style.cursor = "grabbing";
    });
    canvas.addEventListener("pointermove", function (ev) {
      if (!drag) { return; }
      yaw += (ev.clientX - drag.x) * 0.01;
      pitch = Math.max(-Math.PI / 2 + 1e-4, Math.min(Math.PI / 2 - 1e-4, pitch + (ev.clientY - drag.y) * 0.01));
      drag = { x: ev.clientX, y: ev.clientY }; dirty = true;
    });
    function release() { drag = null; canvas.style.cursor = "grab"; }
    canvas.addEventListener("pointerup", release);
    canvas.addEventListener("pointercancel", release);
    canvas.addEventListener("wheel", function (ev) {
      ev.preventDefault(); zoom = Math.max(0.2, Math.min(8, zoom * Math.exp(-ev.deltaY * 0.001))); dirty = true;
    }, { passive: false });
    canvas.addEventListener("dblclick", function () { yaw = HOME.yaw; pitch = HOME.pitch; zoom = 1; dirty = true; });
    slider.max = String(nK - 1);
    slider.addEventListener("input", function () { playing = false; button.textContent = "play"; knot = Number(slider.value); dirty = true; });
    button.addEventListener("click", function () { playing = !playing; button.textContent = playing ? "pause" : "play"; });
    draw();
    window.requestAnimationFrame(tick);
  }

  document.querySelectorAll(".view[data-view]").forEach(function (root) {
    var v = DATA.views[root.dataset.view];
    if (v) { Viewer(root, v); }
  });
})();
"""


def esc(text) -> str:
    return html.escape(str(text), quote=True)


def json_for_script(data) -> str:
    """JSON that is safe inside ``<script>``: ``<``, ``>`` and ``&`` only occur in strings, escaped there."""
    text = json.dumps(finite_or_none(data), default=_default, allow_nan=False, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def view_data(problem: Problem, joint_path: np.ndarray, title: str) -> dict:
    """What the 3D view animates: the chain points at every knot, the path, the spheres."""
    pts = chain_points(problem.robot, np.asarray(joint_path, dtype=float).T)  # (N_k, n_points, 3)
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
        f"<script>{VIEWER_JS}</script></body></html>\n"
    )


def _fmt(v, f="{:.4f}") -> str:
    return "–" if v is None else f.format(v)


def solutions_table(problem: Problem, solutions: list[dict]) -> str:
    """The distinct solutions of one run with the criteria of Tables 1–5."""
    has_branch = any(s.get("branch") for s in solutions)
    header = ["solution"] + (["branch"] if has_branch else []) + [
        "selected", "F", "max deviation (mm)", "collision-free", "joint-limit feasible", "D_minAll (m, eq. 10)",
        "sample point", "to centres (m)", "valid"]
    rows, cls = [], []
    for k, s in enumerate(solutions, start=1):
        rows.append([k] + ([s.get("branch") or "–"] if has_branch else []) + [
            "selected" if s["selected"] else "not selected", f"{s['fitness']:.7f}",
            f"{s['max_deviation_m'] * 1e3:.4g}", "yes" if s["collisions"] == 0 else f"no ({s['collisions']} points)",
            "feasible" if s["within_limits"] else "not feasible", _fmt(s["dmin_all_m"]), s["dmin_all_point"],
            _fmt(s["dmin_all_center_m"]),
            "yes" if (s["within_tolerance"] and s["collisions"] == 0 and s["within_limits"] and s["continuous"])
            else "no"])
        cls.append("selected" if s["selected"] else "")
    return table_html(header, rows, cls)


def label_solutions(problem: Problem, record: dict) -> None:
    """Add the closed-form branch label to each solution, for the robots that have one."""
    if problem.robot.name not in ("planar-2r", "puma560"):
        return
    from cgaplan.analysis.branches import branch_table
    from cgaplan.apps.reproduce import label_record

    try:
        label_record(record, branch_table(problem))
    except ValueError:  # a custom robot that only borrows a built-in's name
        return


def run_report_html(result) -> str:
    """The page for one run: summary, distinct solutions, 3D view of the selected motion, figures."""
    problem = result.problem
    record = result.to_json(include_history=True)
    label_solutions(problem, record)
    figs = run_figures(problem, record)
    sel = result.selected
    verdict = "success" if result.success else "no solution within tolerance, collision-free and within limits"
    polish = record["polish"]
    summary = [
        ["scenario", record["scenario"]], ["seed", record["seed"]], ["preset", record["preset"]],
        ["result", verdict], ["termination", f"{record['termination']} after {record['generations']} generations"],
        ["wall time", f"{record['wall_time_s']:.2f} s"], ["fitness F (eq. 15)", f"{sel.fitness:.7f}"],
        ["max deviation", f"{sel.max_deviation_m * 1e3:.6g} mm (tolerance {problem.tolerance * 1e3:g} mm)"],
        ["D_minAll (eq. 10)", f"{_fmt(sel.dmin_all_m)} m at path point {sel.dmin_all_point}"],
        ["D_minAll to obstacle centres", f"{_fmt(sel.dmin_all_center_m)} m at path point "
                                         f"{sel.dmin_all_center_point}"],
        ["collisions", sel.collisions],
        ["polish", "off" if not polish.get("enabled") else
         ("accepted" if polish.get("accepted") else f"not accepted ({polish.get('reason') or 'not run'})")],
    ]
    title = f"{problem.name}: selected solution (seed {record['seed']})"
    body = (f"<h2>Run</h2>{table_html(['', ''], summary)}"
            f"<h2>Distinct solutions (as Tables 1–5)</h2>{solutions_table(problem, record['solutions'])}"
            f"<h2>Selected motion</h2>{viewer_html('run')}"
            f"<h2>Figures</h2>{figures_html(figs)}")
    views = {"run": view_data(problem, sel.joint_path, title)}
    return page(f"cgaplan report: {problem.name}, seed {record['seed']}", body, views)


def write_run_report(result, path: Path) -> None:
    """``cgaplan solve --report FILE``: one self-contained HTML page for one run."""
    atomic_write_text(Path(path), run_report_html(result))
