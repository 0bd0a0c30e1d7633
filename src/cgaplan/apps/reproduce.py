"""``cgaplan reproduce``: the paper's four cases, N seeds each, beside Tables 1, 2, 4, 5 and Figures 8–41.

Each case runs with seeds 0..N-1 on Dask (:mod:`cgaplan.apps.batch`); each
run comes back as plain JSON and is rebuilt as a :class:`~cgaplan.records.PlanResult`
as it arrives.  A run's distinct solutions are matched to the closed-form IK
branches of :func:`cgaplan.analysis.branches.branch_table` by
:mod:`cgaplan.analysis.labels` (nearest joint path, wrapped angle difference),
which gives every solution a branch label that means the same in every seed;
the tables then report, per branch, how many seeds selected it and its criteria
as mean ± sd over the seeds that found it.  Each difference from the paper gets
a one-line reason.

The paper numbers its solutions without saying which IK branch each is.  For the
2R arm, solution 1 is elbow-up (the joint ranges of Figures 13 and 20 and the
D_minAll of Tables 1 and 2 match it).  For the PUMA, the joint ranges of
Figures 30 and 39 are those of right-arm/elbow-up, so that is solution 3 in
both tables; solution 1 is the other feasible branch, left-arm/elbow-down.  The
paper does not tell solutions 2 and 4 apart: we take 2 = left-arm/elbow-up
(the shoulder of 1) and 4 = right-arm/elbow-down (the shoulder of 3).

Everything is written only once every run is in; an interrupted reproduce
writes nothing.
"""

from __future__ import annotations

import json
import re
import statistics
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeAlias

import numpy as np

from cgaplan.analysis.branches import branch_table
from cgaplan.analysis.labels import label_plan
from cgaplan.apps.batch import RunProgress, plan_specs, stream
from cgaplan.model.problem import Problem
from cgaplan.outputs.figures import Figure, branch_figures, run_figures, save_figures, with_caption
from cgaplan.outputs.io import _default, atomic_write_text, finite_or_none
from cgaplan.outputs.report import esc, figures_html, page, table_html, view_data, viewer_html
from cgaplan.records import BranchRow, FailedRun, PlanResult, Solution
from cgaplan.scenario import load_scenario

TIE_M = 0.001  # branches whose D_minAll differ by less than this are a tie for selection
D_TOL = 0.00005  # the paper prints D_minAll to 4 decimals
CENTRE_MATCH_M = 0.00015
RESULT_DIGITS = 12  # significant digits of the floats in results.json


@dataclass(frozen=True)
class PaperSolution:
    """One column of Tables 1, 2, 4, 5 ("-" in the paper is None)."""

    number: int
    branch: str  # our closed-form branch label (see the module docstring)
    selected: bool
    f_max: float | None
    collision_free: bool | None
    feasible: bool | None
    dmin_all: float | None
    dmin_point: int | None
    figure: int  # the paper's figure that draws this solution as the arm


@dataclass(frozen=True)
class PaperCase:
    scenario: str
    table: int
    title: str
    solutions: tuple[PaperSolution, ...]
    figures: dict[str, int | None]  # figure kind -> the paper's figure number (None: the paper shows none)

    @property
    def link_geometry_given(self) -> bool:
        """The paper gives the 2R's links (segments of L1, L2) but not the PUMA's (digest item 6):
        where it does not, our clearances may differ from its tables for that reason alone."""
        return self.table in (1, 2)

    @property
    def selected(self) -> PaperSolution:
        return next(s for s in self.solutions if s.selected)


_S = PaperSolution
PAPER: dict[str, PaperCase] = {
    "2r-path1": PaperCase("2r-path1", 1, "2R manipulator, path 1", (
        _S(1, "elbow-up", True, 0.9578474, True, True, 0.3624, 7, 8),
        _S(2, "elbow-down", False, None, False, None, None, None, 9),
    ), {"fitness": 10, "deviation": 11, "cartesian": 12, "joints": 13, "knots": 14, "dmin": None}),
    "2r-path2": PaperCase("2r-path2", 2, "2R manipulator, path 2", (
        _S(1, "elbow-up", True, 0.9579605, True, True, 0.4123, 100, 15),
        _S(2, "elbow-down", False, None, True, True, 0.2679, 1, 16),
    ), {"fitness": 17, "deviation": 18, "cartesian": 19, "joints": 20, "knots": 21, "dmin": 22}),
    "puma-path1": PaperCase("puma-path1", 4, "PUMA 560, path 1", (
        _S(1, "left-arm/elbow-down", False, None, True, True, 0.2991, 3, 23),
        _S(2, "left-arm/elbow-up", False, None, True, False, None, None, 25),
        _S(3, "right-arm/elbow-up", True, 0.947, True, True, 0.3066, 8, 24),
        _S(4, "right-arm/elbow-down", False, None, True, False, None, None, 26),
    ), {"fitness": 27, "deviation": 28, "cartesian": 29, "joints": 30, "knots": 31, "dmin": None}),
    "puma-path2": PaperCase("puma-path2", 5, "PUMA 560, path 2", (
        _S(1, "left-arm/elbow-down", False, None, True, True, 0.4134, 100, 32),
        _S(2, "left-arm/elbow-up", False, None, True, False, None, None, 34),
        _S(3, "right-arm/elbow-up", True, 0.948, True, True, 0.4229, 100, 33),
        _S(4, "right-arm/elbow-down", False, None, True, False, None, None, 35),
    ), {"fitness": 36, "deviation": 37, "cartesian": 38, "joints": 39, "knots": 40, "dmin": 41}),
}
CASES = tuple(PAPER)

REASON_FMAX = ("our F_max is higher because the default preset plus polish tracks the path far closer "
               "(F = 1/(1+E); our max deviation {dev} mm)")
REASON_FMAX_PAPER = "our F_max differs: with the paper preset the run ends at a different deviation (F = 1/(1+E))"
REASON_CENTRE = ("the paper's 2R D_minAll is the distance from the links to the obstacle centres (digest item 3); "
                 "ours is eq. 10, and our centre distance {centre} matches")
REASON_GEOMETRY = ("the PUMA link geometry is not given in the paper (digest item 6); ours is the segments joining "
                   "consecutive distinct frame origins, so PUMA distances and sample points differ")
REASON_WRAP = ("with the 2π-wrap reading of joint limits (digest item 7: θ and θ ± 2π are the same pose) "
               "this branch has a representative inside the limits")
REASON_WRAP_ALL = ", so all {n} branches of this path are feasible"
REASON_NOT_FOUND = "no run found this branch within tolerance ({found}), so the value is the closed-form branch's"


Run: TypeAlias = PlanResult | FailedRun  # one batch line, rebuilt as a record


def run_from_json(data: dict[str, Any]) -> Run:
    """A batch line as a Dask worker sends it back, rebuilt as a record: the one place reproduce reads JSON."""
    return PlanResult.from_json(data) if data.get("ok") else FailedRun.from_json(data)


def run_json(run: Run) -> dict[str, Any]:
    """A run as ``results.json`` lists it: its batch line, without the history."""
    if isinstance(run, FailedRun):
        return run.to_json()
    return {**run.to_json(include_history=False), "ok": True}


# --- per-branch statistics over the seeds ------------------------------------------
def _mean_sd(values: Sequence[float]) -> tuple[float, float] | None:
    if not values:
        return None
    return statistics.fmean(values), (statistics.stdev(values) if len(values) > 1 else 0.0)


def _pm(stat, fmt: str) -> str:
    if stat is None:
        return "–"
    mean, sd = stat
    return fmt.format(mean) + " ± " + fmt.format(sd)


def best_per_branch(plan: PlanResult) -> dict[str, Solution]:
    """The fittest solution of one run on each branch, among those within tolerance and without a jump."""
    best: dict[str, Solution] = {}
    for s in plan.solutions:
        c = s.criteria
        if s.branch is None or not (c.within_tolerance and c.continuous):
            continue
        if s.branch.label not in best or c.fitness > best[s.branch.label].criteria.fitness:
            best[s.branch.label] = s
    return best


@dataclass(frozen=True)
class BranchStats:
    """One closed-form branch across the seeds of one case."""

    row: BranchRow  # the closed form
    seeds: int
    selected: int  # seeds that selected it
    found: tuple[Solution, ...]  # per seed that found it within tolerance without jumps: the fittest there

    @property
    def fitness(self) -> list[float]:
        return [s.criteria.fitness for s in self.found]

    @property
    def max_deviation_m(self) -> list[float]:
        return [s.criteria.max_deviation_m for s in self.found]

    @property
    def dmin_all_m(self) -> list[float]:
        return [s.criteria.dmin_all_m for s in self.found]

    @property
    def dmin_all_center_m(self) -> list[float]:
        return [s.criteria.dmin_all_center_m for s in self.found]

    @property
    def dmin_all_knots(self) -> list[int]:
        return [s.criteria.dmin_all_knot for s in self.found]

    @property
    def colliding(self) -> int:
        return sum(not s.criteria.collision_free for s in self.found)

    def to_json(self) -> dict[str, Any]:
        return {"label": self.row.label, "seeds": self.seeds, "selected": self.selected, "found": len(self.found),
                "fitness": _mean_sd(self.fitness), "max_deviation_m": _mean_sd(self.max_deviation_m),
                "dmin_all_m": _mean_sd(self.dmin_all_m), "dmin_all_center_m": _mean_sd(self.dmin_all_center_m),
                "dmin_all_points": dict(Counter(k + 1 for k in self.dmin_all_knots)), "colliding": self.colliding,
                "closed_form": {k: v for k, v in self.row.to_json().items() if k != "joint_path_rad"}}


def branch_stats(runs: Sequence[Run], rows: Sequence[BranchRow]) -> dict[str, BranchStats]:
    plans = [r for r in runs if isinstance(r, PlanResult)]
    best = [best_per_branch(p) for p in plans]
    return {r.label: BranchStats(r, len(runs), selected=sum(p.selected_branch == r.label for p in plans),
                                 found=tuple(b[r.label] for b in best if r.label in b)) for r in rows}


def tracked_point_clearance(problem: Problem, knot: int) -> float:
    """Eq. 10 distance from the tracked point alone, at knot ``knot`` (0-based), to the obstacles."""
    p = problem.desired[knot]
    r_link = float(problem.link_radii[-1])
    d = np.linalg.norm(problem.obstacle_centres - p, axis=1) - problem.obstacle_radii - r_link
    return float(d.min()) if d.size else np.inf


# --- one table ----------------------------------------------------------------------
@dataclass(frozen=True)
class CaseTable:
    """Paper vs ours for one case: the rows of Tables 1, 2, 4, 5 and the differences."""

    case: PaperCase
    seeds: int
    succeeded: int
    header: list[str]
    rows: list[list[str]]
    differences: list[str]
    stats: dict[str, BranchStats]
    runs_line: str

    def markdown(self) -> str:
        c = self.case
        out = [f"### Table {c.table}: {c.title} (`{c.scenario}`)", "", self.runs_line, "",
               "| " + " | ".join(self.header) + " |", "|" + "---|" * len(self.header)]
        out += ["| " + " | ".join(r) + " |" for r in self.rows]
        out += ["", "Differences from the paper:", ""]
        out += [f"- {d}" for d in self.differences] or ["- none"]
        return "\n".join(out) + "\n"

    def to_json(self) -> dict[str, Any]:
        return {"table": self.case.table, "scenario": self.case.scenario, "seeds": self.seeds,
                "succeeded": self.succeeded, "header": self.header, "rows": self.rows,
                "differences": self.differences, "branches": {k: v.to_json() for k, v in self.stats.items()}}


def _yes(v) -> str:
    return "–" if v is None else ("Yes" if v else "No")


def _feasible(v) -> str:
    return "–" if v is None else ("Feasible" if v else "Not feasible")


def case_table(case: PaperCase, problem: Problem, rows: Sequence[BranchRow], runs: Sequence[Run],
               preset: str) -> CaseTable:
    """Tables 1, 2, 4, 5 beside ours, with a one-line reason for every difference."""
    n = len(runs)
    stats = branch_stats(runs, rows)
    ran = [r for r in runs if isinstance(r, PlanResult)]
    n_ok = sum(r.success for r in ran)
    own_geometry = not case.link_geometry_given
    header = ["Criterion"]
    for s in case.solutions:
        header += [f"Sol. {s.number} paper", f"Sol. {s.number} ours"]
    lines: dict[str, list[str]] = {k: [] for k in (
        "branch", "selected", "found", "fmax", "free", "feasible", "dmin", "centre", "point")}
    diffs: list[str] = []
    for s in case.solutions:
        b = stats[s.branch]
        cf = b.row.criteria  # None: the branch leaves the reach somewhere on the path
        cf_free = None if cf is None else cf.collision_free
        cf_dmin = None if cf is None else cf.dmin_all_m
        cf_centre = None if cf is None else cf.dmin_all_center_m
        cf_point = None if cf is None else cf.dmin_all_knot + 1
        feasible = b.row.joint_limit_feasible
        found = f"{len(b.found)}/{n}"
        point_mode = Counter(k + 1 for k in b.dmin_all_knots).most_common(1)
        lines["branch"] += ["–", s.branch]
        lines["selected"] += ["Selected" if s.selected else "Not selected",
                              f"{'Selected' if b.selected else 'Not selected'} ({b.selected}/{n})"]
        lines["found"] += ["–", found]
        f_stat = _mean_sd(b.fitness)
        lines["fmax"] += ["–" if s.f_max is None else repr(s.f_max), _pm(f_stat, "{:.7f}")]
        free_txt = _yes(cf_free) + (f" ({b.colliding}/{len(b.found)} found colliding)" if b.colliding else "")
        lines["free"] += [_yes(s.collision_free), free_txt]
        lines["feasible"] += [_feasible(s.feasible), _feasible(feasible)]
        d_stat, c_stat = _mean_sd(b.dmin_all_m), _mean_sd(b.dmin_all_center_m)
        cf_note = " (closed form)"
        lines["dmin"] += ["–" if s.dmin_all is None else f"{s.dmin_all:.4f}",
                          _pm(d_stat, "{:.4f}") if d_stat else _fmt_cf(cf_dmin, cf_note)]
        lines["centre"] += ["–", _pm(c_stat, "{:.4f}") if c_stat else _fmt_cf(cf_centre, cf_note)]
        if point_mode:
            p, k = point_mode[0]
            lines["point"] += ["–" if s.dmin_point is None else str(s.dmin_point), f"{p} ({k}/{len(b.found)})"]
        else:
            lines["point"] += ["–" if s.dmin_point is None else str(s.dmin_point), _fmt_cf(cf_point, cf_note, "{}")]

        # every difference from the paper, with its reason
        name = f"Sol. {s.number} ({s.branch})"
        if s.f_max is not None:
            if f_stat is None:
                diffs.append(f"{name}, F_max: paper {s.f_max!r}, ours not found within tolerance in any seed: "
                             + _missed_reason(b, n))
            elif abs(f_stat[0] - s.f_max) > 0.5 * 10 ** -_decimals(s.f_max):
                dev = max(b.max_deviation_m) * 1e3
                reason = REASON_FMAX.format(dev=f"≤ {dev:.2g}") if preset != "paper" else REASON_FMAX_PAPER
                diffs.append(f"{name}, F_max: paper {s.f_max!r}, ours {f_stat[0]:.7f}: {reason}")
        if s.collision_free is not None and cf_free is not None and s.collision_free != cf_free:
            diffs.append(f"{name}, collision-free: paper {_yes(s.collision_free)}, ours {_yes(cf_free)}: "
                         + (REASON_GEOMETRY if own_geometry else "our closed-form branch differs from the paper's"))
        if s.feasible is not None and s.feasible != feasible:
            if not s.feasible and feasible:
                reason = REASON_WRAP
                if all(r.joint_limit_feasible for r in rows):
                    reason += REASON_WRAP_ALL.format(n=len(rows))
            else:
                reason = "our joint limits (Table 3, digest item 5) reject this branch"
            diffs.append(f"{name}, joint-limit feasibility: paper {_feasible(s.feasible)}, "
                         f"ours {_feasible(feasible)}: {reason}")
        if s.dmin_all is not None:
            ours_d = d_stat[0] if d_stat else cf_dmin
            ours_c = c_stat[0] if c_stat else cf_centre
            src = "" if d_stat else " (closed form; " + REASON_NOT_FOUND.format(found=found) + ")"
            if ours_d is not None and abs(ours_d - s.dmin_all) > D_TOL:
                if not own_geometry and ours_c is not None and abs(ours_c - s.dmin_all) <= CENTRE_MATCH_M:
                    reason = REASON_CENTRE.format(centre=f"{ours_c:.4f}")
                elif own_geometry:
                    reason = REASON_GEOMETRY
                else:
                    reason = "our clearance differs from the paper's for this branch"
                diffs.append(f"{name}, D_minAll: paper {s.dmin_all:.4f}, ours {ours_d:.4f}{src}: {reason}")
        if s.dmin_point is not None:
            ours_p = point_mode[0][0] if point_mode else cf_point
            if ours_p != s.dmin_point:
                reason = REASON_GEOMETRY if own_geometry else "our nearest path point differs from the paper's"
                diffs.append(f"{name}, D_minAll sample point: paper {s.dmin_point}, ours {ours_p}: {reason}")
    diffs[:0] = _selection_differences(case, problem, stats, n, n_ok, len(ran))
    names = {"branch": "Branch (closed-form IK)", "selected": "Selected by CGA (seeds)",
             "found": "Found within tolerance, no jump (seeds)", "fmax": "F_max", "free": "Collision free",
             "feasible": "Joint limit feasibility", "dmin": "D_minAll, eq. 10 (m)",
             "centre": "D_minAll to obstacle centres (m)", "point": "D_minAll sample point (seeds)"}
    table_rows = [[names[k]] + v for k, v in lines.items()]
    gens = [r.run.generations for r in ran]
    walls = [r.run.wall_time_s for r in ran]
    runs_line = (f"{n} runs (seeds 0–{n - 1}), preset `{preset}`: {n_ok} found a valid solution"
                 + (f", {n - len(ran)} failed to run" if len(ran) < n else "")
                 + (f"; generations {_pm(_mean_sd(gens), '{:.0f}')}, wall time per run "
                    f"{_pm(_mean_sd(walls), '{:.2f}')} s" if ran else "")
                 + ". Ours: mean ± sd over the seeds that found the branch.")
    return CaseTable(case, n, n_ok, header, table_rows, diffs, stats, runs_line)


def _fmt_cf(v, note: str, fmt: str = "{:.4f}") -> str:
    return "–" if v is None else fmt.format(v) + note


def _decimals(x: float) -> int:
    text = repr(float(x))
    return len(text.split(".")[1]) if "." in text else 0


def _missed_reason(b: BranchStats, n: int) -> str:
    return f"the runs found it in {len(b.found)}/{n} seeds within the budget"


def _selection_differences(case: PaperCase, problem: Problem, stats: dict[str, BranchStats], n: int, n_ok: int,
                           n_ran: int) -> list[str]:
    """Where our selection differs from the paper's, and why."""
    paper = case.selected
    want = stats[paper.branch]
    if want.selected == n:
        return []
    out = []
    want_cf = want.row.criteria  # closed form; None: out of reach
    for label, b in stats.items():
        if label == paper.branch or not b.selected:
            continue
        cf = b.row.criteria
        head = (f"Selection: paper selects Sol. {paper.number} ({paper.branch}); ours selected {label} "
                f"in {b.selected}/{n} seeds: ")
        if cf is not None and want_cf is not None and cf.dmin_all_m - want_cf.dmin_all_m > TIE_M:
            out.append(head + f"under our link geometry {label} is the safer branch (closed-form D_minAll "
                       f"{cf.dmin_all_m:.4f} vs {want_cf.dmin_all_m:.4f} m), while the paper's distances make "
                       f"Sol. {paper.number} safer; " + REASON_GEOMETRY)
        elif cf is not None and want_cf is not None and abs(cf.dmin_all_m - want_cf.dmin_all_m) <= TIE_M:
            d, d_want = cf.dmin_all_m, want_cf.dmin_all_m
            at_tip = abs(tracked_point_clearance(problem, cf.dmin_all_knot) - d) < 1e-4 and \
                abs(tracked_point_clearance(problem, want_cf.dmin_all_knot) - d_want) < 1e-4
            where = (f" (for both the nearest point is the tracked point itself, at path point "
                     f"{cf.dmin_all_knot + 1})" if at_tip else "")
            out.append(head + f"the two branches tie in D_minAll ({d:.4f} vs {d_want:.4f} m){where}, so the "
                       "choice between them turns on sub-millimetre differences between runs")
        else:
            out.append(head + f"in those seeds the run did not find {paper.branch} within tolerance "
                       f"({_missed_reason(want, n)}), so it selected the safest branch it found")
    if n_ok < n:
        out.append(f"Selection: {n - n_ok}/{n} seeds found no valid solution"
                   + (f" ({n - n_ran} failed to run)" if n_ran < n else "") + " within the budget")
    return out


# --- the whole reproduction -------------------------------------------------------
def representative(runs: Sequence[Run]) -> PlanResult | None:
    """The run whose figures stand for the case: the lowest seed that selected the most-selected branch."""
    plans = sorted((r for r in runs if isinstance(r, PlanResult)), key=lambda r: r.seed)
    ok = [r for r in plans if r.success]
    if ok:
        mode = Counter(r.selected_branch for r in ok).most_common(1)[0][0]
        return next(r for r in ok if r.selected_branch == mode)
    return plans[0] if plans else None


def case_figures(name: str, problem: Problem, rows: Sequence[BranchRow], rep: PlanResult | None) -> list[Figure]:
    """Each closed-form branch drawn as the arm, then the representative run's figures, captioned with the
    paper's figure numbers."""
    paper = PAPER[name]
    numbers = {s.branch: f"Sol. {s.number} ({s.branch})" for s in paper.solutions}
    by_label = {s.branch: s for s in paper.solutions}
    figs = [with_caption(f, f"Paper Figure {by_label[r.label].figure}: {f.caption}")
            for r in rows for f in branch_figures(problem, [r], numbers)]
    if rep is not None:
        for f in run_figures(problem, rep, solutions=False):
            num = paper.figures.get(f.kind)
            lead = f"Paper Figure {num}: " if num else "(no paper figure for this case) "
            figs.append(with_caption(f, f"{lead}{f.caption.split(' (as ')[0]}; seed {rep.seed}, "
                                     f"selected {rep.selected_branch or 'solution'}."))
    return figs


@dataclass(frozen=True)
class Case:
    """One of the paper's cases, reproduced: its closed-form branches, every run, the table and the figures."""

    name: str
    problem: Problem
    rows: tuple[BranchRow, ...]
    runs: tuple[Run, ...]  # by seed
    table: CaseTable
    representative: PlanResult | None
    figures: tuple[Figure, ...]

    @property
    def all_succeeded(self) -> bool:
        return all(isinstance(r, PlanResult) and r.success for r in self.runs)


def make_case(name: str, problem: Problem, rows: Sequence[BranchRow], runs: Sequence[Run], preset: str) -> Case:
    runs = sorted(runs, key=lambda r: r.seed)
    rep = representative(runs)
    return Case(name, problem, tuple(rows), tuple(runs), case_table(PAPER[name], problem, rows, runs, preset),
                rep, tuple(case_figures(name, problem, rows, rep)))


def intro(command: str, seeds: int, preset: str, overrides: dict) -> list[str]:
    """The paragraphs that say how the tables were made."""
    setting = (f"{seeds} seed(s) per case (seeds 0–{seeds - 1}), preset `{preset}`"
               + (f", overrides {', '.join(f'{k}={v}' for k, v in overrides.items())}" if overrides else ""))
    return [f"Regenerate with `{command}`: {setting}.",
            "Paper: one column per solution as printed (\"–\" where the paper prints none). Ours: branches are "
            "identified by matching each run's solutions to the closed-form IK branches (nearest joint path, "
            "wrapped angle difference); F_max and D_minAll are mean ± sd over the seeds that found the branch "
            "within tolerance; values marked \"closed form\" come from the closed-form branch where no run "
            "found it. D_minAll is eq. 10 (link to obstacle surface); the distance to the obstacle centres is "
            "given too, as the paper's 2R tables use it. The paper's solution numbers are matched to branches "
            "by the joint ranges of its Figures 13, 20, 30 and 39."]


def tables_markdown(cases: Sequence[Case], paragraphs: list[str]) -> str:
    out = ["# Paper vs ours: Tables 1, 2, 4, 5", ""]
    for p in paragraphs:
        out += [p, ""]
    for c in cases:
        out.append(c.table.markdown())
    return "\n".join(out)


def report_html(cases: Sequence[Case], paragraphs: list[str]) -> str:
    """The reproduction as one self-contained page (tables, 3D views, figures)."""

    def md(text: str) -> str:  # the Markdown of tables.md has only `code` spans inline
        return re.sub(r"`([^`]*)`", r"<code>\1</code>", esc(text))

    body = ["".join(f"<p>{md(p)}</p>" for p in paragraphs)]
    views = {}
    toc = "".join(f'<li><a href="#{esc(c.name)}">Table {c.table.case.table}: {esc(c.table.case.title)}</a></li>'
                  for c in cases)
    body.append(f"<ul>{toc}</ul>")
    for c in cases:
        t = c.table
        body.append(f'<h2 id="{esc(c.name)}">Table {t.case.table}: {esc(t.case.title)} '
                    f"(<code>{esc(c.name)}</code>)</h2><p>{md(t.runs_line)}</p>")
        body.append(table_html(t.header, t.rows))
        body.append("<h3>Differences from the paper</h3><ul class=\"diff\">"
                    + "".join(f"<li>{md(d)}</li>" for d in t.differences or ["none"]) + "</ul>")
        rep = c.representative
        if rep is not None:
            title = f"{c.name}: seed {rep.seed}, {rep.selected_branch or 'best solution'}"
            views[c.name] = view_data(c.problem, rep.selected.joint_path_rad, title)
            body.append(f"<h3>Selected motion</h3>{viewer_html(c.name)}")
        body.append(f"<h3>Figures</h3>{figures_html(list(c.figures), prefix=c.name + '-')}")
    return page("cgaplan: reproduction of the paper's Tables 1, 2, 4, 5 and Figures 8–41", "".join(body), views)


def round_floats(data, digits: int = RESULT_DIGITS):
    """Floats to ``digits`` significant digits (1e-12 rad is far below any tolerance; the file shrinks by a fifth)."""
    if isinstance(data, float):
        return float(f"{data:.{digits}g}") if np.isfinite(data) else data
    if isinstance(data, dict):
        return {k: round_floats(v, digits) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [round_floats(v, digits) for v in data]
    return data


def reproduce(out_dir: Path, seeds: int = 12, preset: str = "default", scheduler: str | None = None,
              overrides: dict | None = None, command: str = "cgaplan reproduce") -> list[Case]:
    """Run the four cases and write tables.md, results.json, report.html and figures/ into ``out_dir``."""
    t0 = time.perf_counter()
    overrides = dict(overrides or {})
    problems = {}
    for name in CASES:
        sc, base = load_scenario(name)
        problems[name] = sc.compile(base)
    rows = {name: branch_table(p) for name, p in problems.items()}
    runs: dict[str, list[Run]] = {name: [] for name in CASES}
    specs = plan_specs(CASES, range(seeds), preset, overrides, with_history=True)
    with RunProgress(len(specs), "reproduce") as progress:
        for line in stream(specs, scheduler):
            run = run_from_json(line)
            if isinstance(run, PlanResult):
                run = label_plan(run, rows[run.scenario])
            runs[run.scenario].append(run)
            progress.advance(line)
    cases = [make_case(name, problems[name], rows[name], runs[name], preset) for name in CASES]

    out_dir = Path(out_dir)
    paragraphs = intro(command, seeds, preset, overrides)
    md = tables_markdown(cases, paragraphs)
    page_html = report_html(cases, paragraphs)
    results = {
        "command": command, "seeds": seeds, "preset": preset, "overrides": overrides,
        "wall_time_s": time.perf_counter() - t0,
        "cases": {c.name: c.table.to_json() for c in cases},
        "runs": [run_json(r) for c in cases for r in c.runs],
    }
    for c in cases:
        save_figures(list(c.figures), out_dir / "figures" / c.name)
    atomic_write_text(out_dir / "tables.md", md)
    atomic_write_text(out_dir / "results.json", json.dumps(round_floats(finite_or_none(results)), default=_default,
                                                           allow_nan=False, separators=(",", ":")) + "\n")
    atomic_write_text(out_dir / "report.html", page_html)
    return cases
