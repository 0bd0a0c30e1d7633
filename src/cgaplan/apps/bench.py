"""The benchmark behind ``cgaplan bench`` and ``benchmarks/run.py``.

Everything is measured in one run on the current machine, and every ratio is
against a baseline measured in the same run:

(a) one evaluation of a population (eq. 12–19): numpy reference vs fused kernel;
(b) one whole CGA generation (§4 steps 2–7 plus the evaluation);
(c) time to success per seed case (the paper's 12 seeds, §5), in-process and as a
    whole ``python -m cgaplan solve`` process;
(d) the baseline a user would reach for: roboticstoolbox ``ikine_LM``, waypoint by
    waypoint, on the two PUMA paths;
(e) scaling of the generation time with N_p, N_k, M and the number of obstacles;
(f) peak resident memory of a PUMA solve;
(g) the strongest peer, Drake's per-waypoint IK with a minimum-distance constraint
    (:mod:`cgaplan.apps.peers.drake_ik`), against cgaplan on the four seed cases, in-process
    and as whole processes, then in-process on :data:`PEER_TASK_CASES`: the pose case, and
    two redundant cases where the clearance is the planner's to choose (a planar 3R on
    x-y, a six-joint PUMA on an axis task), each with its exhaustive optimum (skipped
    without the ``peers`` extra);
(h) the checks of one solution (the certified swept clearance between knots and the
    rest of :meth:`~cgaplan.objective.objective.Objective.criteria`) against one evaluation;
(i) a cold start: a whole ``solve`` process on a fresh numba cache (as after an install),
    its compile time apart from its planning time and its CPU time (the compile worker's
    included, :mod:`cgaplan.cga.warmup`), then the same process warm.

(a) and (b) time the paper's 2R and PUMA and a six-joint PUMA on a pose task (the tool's
orientation tracked, :data:`POSE_CASE`).

No number here is asserted anywhere; the results are written as Markdown, JSON and
a log-log plot.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import importlib.util
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, NotRequired, TypedDict

import numpy as np

SCENARIOS = ("2r-path1", "2r-path2", "puma-path1", "puma-path2")
POSE_CASE = "puma6-pose-line"  # built here (:func:`pose_problem`), not a built-in scenario
EVAL_CASES = (("2R", "2r-path1"), ("PUMA", "puma-path1"), ("PUMA-6 pose", POSE_CASE))
COLD_CASES = ("2r-path1", "puma-path1")
N_P, N_K = 500, 100
RTB_Q0 = (0.0, -np.pi / 4, np.pi / 2)  # fixed start of the ikine_LM baseline, radians
PEER_SEEDS = 3  # cgaplan seeds 0..2 per case in (g)
PEER_REPS = 3  # Drake runs per case in (g), after one warm-up
PEERS_MISSING = "skipped: pydrake is not installed (pip install 'cgaplan[peers]')"
PLANAR_3R_CASE = "3r-line-2-spheres"  # built here (:func:`planar_3r_problem`)
# its line (from, to) in the x-y plane and its spheres (x, y, radius), metres: benchmarks/redundancy.py's
# line-2-spheres layout too
PLANAR_3R_LINE = (((0.7, -0.2), (0.3, 0.6)), ((0.35, 0.05, 0.06), (0.6, 0.35, 0.05)))
AXIS_CASE = "puma6-axis-line-2-spheres"  # built here (:func:`axis_problem`)
# (g)'s second table: (label, case), in-process only; redundant ones also get their exhaustive optimum
PEER_TASK_CASES = (("PUMA-6 pose", POSE_CASE), ("planar 3R, x-y", PLANAR_3R_CASE),
                   ("PUMA-6 axis, bent torch", AXIS_CASE))
AXIS_ORACLE_SPINS = 72  # the axis oracle's spin grid (as tests/test_redundancy.py)


@dataclasses.dataclass(frozen=True)
class Plan:
    """How much to measure: the full run, or ``--quick``."""

    seeds: int
    eval_reps: int
    ref_reps: int
    generations: int
    scale_generations: int
    sweep_np: tuple
    sweep_nk: tuple
    sweep_m: tuple
    sweep_obs: tuple


FULL = Plan(seeds=12, eval_reps=300, ref_reps=7, generations=200, scale_generations=30,
            sweep_np=(125, 250, 500, 1000, 2000), sweep_nk=(25, 50, 100, 200, 400),
            sweep_m=(2, 3, 4, 5, 6, 7, 8), sweep_obs=(1, 2, 4, 8, 16))
QUICK = Plan(seeds=3, eval_reps=50, ref_reps=2, generations=30, scale_generations=8,
             sweep_np=(250, 500, 1000), sweep_nk=(50, 100, 200), sweep_m=(2, 4, 8),
             sweep_obs=(1, 4, 16))


# --- helpers -------------------------------------------------------------------
def _load(name: str):
    from cgaplan.scenario import load_scenario

    sc, base = load_scenario(name)
    return sc, sc.compile(base)


def pose_problem(n_knots: int = N_K):
    """The six-joint PUMA 560 holding its tool's orientation along a straight line beside two
    spheres (as ``benchmarks/puma_pose.py``, with obstacles): a pose task."""
    from cgaplan.model.kinematics import tool_frame
    from cgaplan.model.problem import OrientationTask, Problem
    from cgaplan.model.robot import puma560_full

    robot = puma560_full(link_radius=0.03)
    ref = tool_frame(robot, np.array([0.2, 0.6, -2.2, 0.3, 0.8, -0.4]))
    points = ref[:3, 3] + np.linspace(0.0, 1.0, n_knots)[:, None] * np.array([0.0, 0.25, -0.1])
    rotations = np.repeat(ref[None, :3, :3], n_knots, axis=0)
    centres = points[[n_knots // 3, 2 * n_knots // 3]] + np.array([[0.0, 0.0, 0.35], [0.0, 0.0, -0.35]])
    return Problem(POSE_CASE, robot, points, (0, 1, 2), centres, np.array([0.1, 0.1]),
                   orientation=OrientationTask("pose", rotations=rotations))


def planar_3r_problem():
    """A planar 3R (links 0.4, 0.35, 0.25 m, radius 0.02 m) tracking x-y along a line between
    two spheres, 30 knots: one of the layouts of ``benchmarks/redundancy.py`` (and
    ``tests/test_redundancy.py``), whose exhaustive optimum is
    :func:`cgaplan.analysis.selfmotion.planar_3r_optimum`.  Redundant: one spare joint."""
    from cgaplan.model.problem import Problem
    from cgaplan.model.robot import planar_3r

    (p0, p1), spheres = PLANAR_3R_LINE
    t = np.linspace(0.0, 1.0, 30)[:, None]
    path = np.column_stack([(1 - t) * np.array(p0) + t * np.array(p1), np.zeros(30)])
    s = np.asarray(spheres, dtype=float)
    return Problem(PLANAR_3R_CASE, planar_3r(link_radius=0.02), path, (0, 1),
                   np.column_stack([s[:, :2], np.zeros(len(s))]), s[:, 2])


def axis_problem():
    """The six-joint PUMA 560 with a bent torch (8 cm off the flange axis, rolled 0.4 rad) on an
    axis task along a line, two spheres beside the circle its wrist sweeps as the free spin
    turns, 20 knots: ``line-2-spheres`` of ``benchmarks/redundancy.py``, whose exhaustive
    optimum is :func:`cgaplan.analysis.axis_spin.axis_optimum`.  Redundant: the spin is free."""
    from cgaplan.analysis.axis_spin import axis_task_case
    from cgaplan.model.robot import puma560_full

    robot = puma560_full(link_radius=0.03, tool=(0.0, 0.08, 0.16), tool_rpy_rad=(0.4, 0.0, 0.0))
    return axis_task_case(AXIS_CASE, robot, [-0.5, 0.4, -2.6, -0.6, 1.1, 0.5], [0.2, 0.1, 0.0], 20,
                          [("sphere", 0.0, 60, 0.16, 0.05), ("sphere", 1.0, 240, 0.16, 0.05)])


BUILT_CASES = {POSE_CASE: pose_problem, PLANAR_3R_CASE: planar_3r_problem, AXIS_CASE: axis_problem}


def _case(name: str):
    """A timed case's problem: a built-in scenario, or one of :data:`BUILT_CASES`."""
    return BUILT_CASES[name]() if name in BUILT_CASES else _load(name)[1]


def exhaustive_optimum(problem) -> dict:
    """The best D_minAll of any step-limited path of a redundant case, from its oracle (a planar
    3R's self-motion grid, an axis task's spin grid): ``{"oracle_dmin_all_m", "oracle"}``, or
    ``{"oracle_error"}`` when there is none (roboticstoolbox missing for the axis oracle's
    closed-form IK, or a case neither oracle takes)."""
    try:
        if problem.task_kind == "axis":
            from cgaplan.analysis.axis_spin import axis_optimum

            axis = axis_optimum(problem, AXIS_ORACLE_SPINS)
            return {"oracle_dmin_all_m": axis.best_m, "oracle": f"axis spin grid of {AXIS_ORACLE_SPINS}"}
        from cgaplan.analysis.selfmotion import planar_3r_optimum

        planar = planar_3r_optimum(problem)
        return {"oracle_dmin_all_m": planar.dmin_all_m, "oracle": f"planar 3R self-motion grid of {planar.n_phi}"}
    except (ImportError, ValueError) as exc:
        return {"oracle_error": f"{type(exc).__name__}: {exc}"}


def _timeit(fn: Callable[[], object], reps: int) -> dict:
    """Median and minimum wall time of ``reps`` calls, in ms (after one untimed call)."""
    fn()
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return {"median_ms": 1e3 * statistics.median(ts), "min_ms": 1e3 * min(ts), "reps": reps}


def _population(problem, n_p: int, seed: int = 0) -> np.ndarray:
    from cgaplan.cga import operators as op

    rng = np.random.default_rng(seed)
    return op.random_curves(rng, n_p, problem.limits, problem.n_knots, "tanh",
                            max(1.0, problem.n_knots / 6))


def _slope(x, y) -> float:
    """Observed exponent: least-squares slope of log y on log x."""
    return float(np.polyfit(np.log(np.asarray(x, float)), np.log(np.asarray(y, float)), 1)[0])


def machine_info(threads: int) -> dict:
    import numba

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    usable: int | None
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return {
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "kernel_threads": threads,
        "threading_layer": _threading_layer(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "platform": platform.platform(),
        "load_average_start": list(os.getloadavg()),
    }


def _threading_layer() -> str:
    """How the kernels run in parallel: a thread pool over nogil numba functions (model/threads.py)."""
    return "thread pool, nogil"


# --- (a) one evaluation ------------------------------------------------------------
def bench_evaluation(plan: Plan, threads: int) -> list[dict]:
    """ms per evaluation of N_p = 500 individuals x N_k = 100 knots, two obstacles."""
    from cgaplan.objective.kernel import FastEvaluator, set_threads
    from cgaplan.objective.reference import evaluate

    rows = []
    for label, name in EVAL_CASES:
        problem = _case(name)
        pop = _population(problem, N_P)
        fast = FastEvaluator(problem)
        ref = _timeit(lambda: evaluate(problem, pop), plan.ref_reps)
        set_threads(1)
        one = _timeit(lambda: fast(pop), plan.eval_reps)
        set_threads(threads)
        many = _timeit(lambda: fast(pop), plan.eval_reps)
        rows.append({"robot": label, "scenario": name, "n_p": N_P, "n_k": problem.n_knots,
                     "obstacles": len(problem.obstacle_radii), "numpy_ms": ref["median_ms"],
                     "kernel_1thread_ms": one["median_ms"], "kernel_ms": many["median_ms"],
                     "kernel_min_ms": many["min_ms"], "threads": threads,
                     "speedup": ref["median_ms"] / many["median_ms"]})
    return rows


# --- (b) one generation --------------------------------------------------------------
def time_generations(problem, n_p: int, generations: int, **overrides) -> dict:
    """Wall time of a CGA run of exactly ``generations`` generations, divided by them.

    Nothing is subtracted: the initial population, its evaluation, the continuation
    seeding of every fresh island and the final leader search are inside the figure.
    The evaluation share is the kernel's own time for one population, times the
    generations, over the whole; ``ratio`` is a generation over one evaluation.
    ``overrides`` go to the default preset (``continuation_share=0``: no seeding).
    """
    from cgaplan.cga import CGA, make_config
    from cgaplan.objective.kernel import FastEvaluator

    config = make_config("default", population=n_p, max_generations=generations, early_stop=False, **overrides)
    fast = FastEvaluator(problem)
    t0 = time.perf_counter()
    run = CGA(problem, config, np.random.default_rng(0), evaluate=fast).run()
    wall = time.perf_counter() - t0
    pop = _population(problem, n_p, seed=1)
    ev = _timeit(lambda: fast(pop), 20)["median_ms"]
    per_gen = 1e3 * wall / run.generations
    return {"generations": run.generations, "ms_per_generation": per_gen, "eval_ms": ev,
            "eval_share": min(1.0, ev * (run.generations + 1) / (1e3 * wall)), "ratio": per_gen / ev}


def bench_generation(plan: Plan) -> list[dict]:
    """(b), with the default preset and again without continuation seeding (the CGA's own
    generation: selection, breeding, repair, evaluation, bookkeeping)."""
    rows = []
    for label, name in EVAL_CASES:
        problem = _case(name)
        time_generations(problem, N_P, 3)  # warm: first-call costs are not a generation's
        r = time_generations(problem, N_P, plan.generations)
        bare = time_generations(problem, N_P, plan.generations, continuation_share=0.0)
        rows.append({"robot": label, "scenario": name, "n_p": N_P, "n_k": problem.n_knots, **r,
                     "unseeded_ms_per_generation": bare["ms_per_generation"], "unseeded_ratio": bare["ratio"]})
    return rows


# --- (c) time to success -----------------------------------------------------------------
class SeedRun(TypedDict):
    """One seed of (c): its in-process solve, then (the ``process_`` keys) the same as a whole process."""

    seed: int
    success: bool
    wall_s: float
    generations: int
    termination: str
    max_deviation_m: float
    dmin_all_m: float
    process_s: NotRequired[float]
    process_rc: NotRequired[int]
    process_error: NotRequired[str]  # the end of its stderr, when the process did not run to an answer


class SuccessRow(TypedDict):
    """One scenario of (c): its seeds, then (once every process has run) their summary."""

    scenario: str
    runs: list[SeedRun]
    seeds: NotRequired[int]
    successes: NotRequired[int]
    process_successes: NotRequired[int]
    median_s: NotRequired[float]
    worst_s: NotRequired[float]
    process_median_s: NotRequired[float]
    process_worst_s: NotRequired[float]
    median_generations: NotRequired[float]


def _solve_cmd(name: str, seed: int, threads: int | None = None) -> list[str]:
    cmd = [sys.executable, "-m", "cgaplan", "solve", name, "--seed", str(seed)]
    return cmd + (["--threads", str(threads)] if threads else [])


def bench_success(plan: Plan, threads: int | None = None,
                  log: Callable[[str], None] = lambda s: None) -> list[SuccessRow]:
    """Per scenario and seed: in-process ``solve`` wall time, then a whole fresh process.

    ``log`` hears one line per run: this section takes minutes.
    """
    from cgaplan.planner.plan import solve

    rows: list[SuccessRow] = []
    for name in SCENARIOS:
        sc, problem = _load(name)
        config = sc.config("default")
        runs: list[SeedRun] = []
        for seed in range(plan.seeds):
            t0 = time.perf_counter()
            res = solve(problem, config, seed=seed)
            wall = time.perf_counter() - t0
            log(f"    {name} seed {seed}: {wall:.1f} s in process")
            runs.append({"seed": seed, "success": bool(res.success), "wall_s": wall,
                         "generations": res.run.generations, "termination": res.run.termination,
                         "max_deviation_m": res.selected.criteria.max_deviation_m,
                         "dmin_all_m": res.selected.criteria.dmin_all_m})
        rows.append({"scenario": name, "runs": runs})
    # whole processes: interpreter start, imports, numba cache load, solve, output
    subprocess.run(_solve_cmd(SCENARIOS[0], 0, threads), stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, check=False, env=process_env())  # the caches are warm after this
    for row in rows:
        for r in row["runs"]:
            t0 = time.perf_counter()
            proc = subprocess.run(_solve_cmd(row["scenario"], r["seed"], threads), stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE, check=False, env=process_env())
            r["process_s"] = time.perf_counter() - t0
            log(f"    {row['scenario']} seed {r['seed']}: {r['process_s']:.1f} s as a whole process")
            r["process_rc"] = proc.returncode
            if proc.returncode not in (0, 1):
                r["process_error"] = proc.stderr.decode(errors="replace").strip()[-500:]
    for row in rows:
        ok = [r for r in row["runs"] if r["success"]]
        wall_s = [r["wall_s"] for r in row["runs"]]
        process_s = [r["process_s"] for r in row["runs"]]
        row.update({"seeds": len(row["runs"]), "successes": len(ok),
                    "process_successes": sum(r["process_rc"] == 0 for r in row["runs"]),
                    "median_s": statistics.median(wall_s), "worst_s": max(wall_s),
                    "process_median_s": statistics.median(process_s), "process_worst_s": max(process_s),
                    "median_generations": statistics.median(r["generations"] for r in row["runs"])})
    return rows


# --- (d) the roboticstoolbox baseline ---------------------------------------------------
def _rtb_robot(robot):
    """The robot's chain ``C_0 Rz C_1 ... Rz C_M T_tool`` as a roboticstoolbox ETS robot.

    Joint offsets are folded into the constant before each joint, so both take the same
    joint vector; the tool point is the ETS end.
    """
    import roboticstoolbox as rtb

    from cgaplan.model.kinematics import rot_z

    chain = robot.chain
    consts = chain.constants_array()
    ets = rtb.ETS()
    for k in range(chain.n_joints):
        ets *= rtb.ET.SE3(consts[k] @ rot_z(chain.offsets_rad[k]))
        ets *= rtb.ET.Rz(qlim=list(chain.limits_rad[k]))
    ets *= rtb.ET.SE3(consts[-1] @ chain.tool_array())
    return rtb.Robot(ets, name=f"{robot.name}-chain")


def bench_rtb(names=("puma-path1", "puma-path2"), seed: int = 0) -> list[dict]:
    """ikine_LM per waypoint (position only, warm start) vs ``cgaplan`` on the same path."""
    from cgaplan.planner.plan import assess, solve

    try:
        import roboticstoolbox  # noqa: F401
        from spatialmath import SE3
    except ImportError as exc:
        return [{"scenario": n, "error": f"roboticstoolbox not installed ({exc})"} for n in names]
    rows = []
    for name in names:
        sc, problem = _load(name)
        robot = _rtb_robot(problem.robot)
        q = np.array(RTB_Q0, dtype=float)
        path, failed = [], 0
        t0 = time.perf_counter()
        for p in problem.desired:
            sol = robot.ikine_LM(SE3(*p), q0=q, mask=[1, 1, 1, 0, 0, 0], seed=seed)
            failed += 0 if sol.success else 1
            q = np.asarray(sol.q, dtype=float)
            path.append(q)
        rtb_s = time.perf_counter() - t0
        base = assess(problem, np.array(path))
        t0 = time.perf_counter()
        ours = solve(problem, sc.config("default"), seed=seed)
        ours_s = time.perf_counter() - t0
        s = ours.selected.criteria

        def summary(sol, wall):
            return {"time_s": wall, "max_deviation_m": sol.max_deviation_m,
                    "dmin_all_m": sol.dmin_all_m, "collides": sol.collisions > 0,
                    "collisions": sol.collisions, "within_limits": sol.within_limits,
                    "max_joint_step_rad": sol.max_joint_step_rad, "valid": sol.valid}

        rows.append({"scenario": name, "q0_rad": list(RTB_Q0), "rtb_failed_waypoints": failed,
                     "rtb": summary(base.criteria, rtb_s), "cgaplan": summary(s, ours_s), "seed": seed})
    return rows


# --- (e) scaling ---------------------------------------------------------------------------
def random_chain_problem(m: int, n_k: int = N_K, n_obs: int = 2, seed: int = 0):
    """A random M-joint standard D-H chain tracking a reachable smooth path, with obstacles."""
    from cgaplan.model.kinematics import population_points
    from cgaplan.model.problem import Problem
    from cgaplan.model.robot import DHRow, Robot

    rng = np.random.default_rng(seed + 1000 * m)
    rows = tuple(DHRow(alpha=float(rng.choice([0.0, np.pi / 2, -np.pi / 2])),
                       a=float(rng.uniform(0.1, 0.3)), d=float(rng.uniform(0.0, 0.2)),
                       limits=(-np.pi, np.pi)) for _ in range(m))
    robot = Robot(f"random-{m}", rows, "standard")
    q0, q1 = rng.uniform(-1.5, 1.5, (2, m))
    path_q = q0[:, None] + (q1 - q0)[:, None] * np.linspace(0, 1, n_k)[None]
    pts = population_points(robot, path_q[None])[0]  # (N_k, points, 3)
    others = population_points(robot, rng.uniform(-np.pi, np.pi, (n_obs, m, 1)))[:, 0, -1]
    return Problem(f"random-{m}", robot, pts[:, -1], (0, 1, 2), others, np.full(n_obs, 0.05))


def _with_obstacles(problem, n_obs: int, seed: int = 0):
    """The problem with ``n_obs`` obstacles: its own first, then random spheres well away."""
    rng = np.random.default_rng(seed)
    c, r = problem.obstacle_centres, problem.obstacle_radii
    extra = max(0, n_obs - len(r))
    centres = np.vstack([c[:n_obs], rng.uniform(-1.5, 1.5, (extra, 3)) + [0, 0, 2.0]])
    radii = np.concatenate([r[:n_obs], np.full(extra, 0.05)])
    return dataclasses.replace(problem, obstacle_centres=centres, obstacle_radii=radii)


def bench_scaling(plan: Plan, log: Callable[[str], None] = lambda s: None) -> dict:
    """Generation and evaluation times against N_p, N_k, M and the obstacle count; ``log`` hears each point."""
    from cgaplan.model.paths import seed_path_1

    _, puma = _load("puma-path1")
    g = plan.scale_generations
    sweeps = {}

    def sweep(key, values, make, n_p_of=lambda v: N_P):
        pts = []
        for v in values:
            prob = make(v)
            r = time_generations(prob, n_p_of(v), g)
            log(f"    {key} = {v}: {r['ms_per_generation']:.2f} ms per generation")
            pts.append({"value": v, **r})
        sweeps[key] = {"points": pts,
                       "exponent_generation": _slope(values, [p["ms_per_generation"] for p in pts]),
                       "exponent_evaluation": _slope(values, [p["eval_ms"] for p in pts])}

    time_generations(puma, N_P, 3)
    sweep("N_p", plan.sweep_np, lambda v: puma, n_p_of=lambda v: v)
    sweep("N_k", plan.sweep_nk, lambda v: dataclasses.replace(puma, desired=seed_path_1(v)))
    sweep("M", plan.sweep_m, lambda v: random_chain_problem(v))
    sweep("obstacles", plan.sweep_obs, lambda v: _with_obstacles(puma, v))
    return {"base": {"scenario": "puma-path1", "n_p": N_P, "n_k": N_K, "obstacles": 2,
                     "M": "random chains, 2 obstacles", "generations": g}, "sweeps": sweeps}


def plot_scaling(scaling: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FormatStrFormatter, LogLocator

    labels = {"N_p": "population N_p", "N_k": "knots N_k", "M": "joints M (random chains)",
              "obstacles": "obstacles"}
    fig, axes = plt.subplots(1, 4, figsize=(16, 4), constrained_layout=True)
    for ax, (key, s) in zip(axes, scaling["sweeps"].items()):
        x = [p["value"] for p in s["points"]]
        ax.loglog(x, [p["ms_per_generation"] for p in s["points"]], "o-",
                  label=f"generation, slope {s['exponent_generation']:.2f}")
        ax.loglog(x, [p["eval_ms"] for p in s["points"]], "s--",
                  label=f"evaluation, slope {s['exponent_evaluation']:.2f}")
        ax.set_xlabel(labels.get(key, key))
        ax.set_ylabel("ms")
        ax.set_xticks(x)
        ax.set_xticklabels([str(v) for v in x])
        ax.minorticks_off()
        ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("cgaplan: time per CGA generation and per evaluation (log-log)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def process_env(**extra: str) -> dict[str, str]:
    """The environment of the processes this benchmark times whole (cgaplan's and the peer's): this
    one's with ``extra``, Python's bytecode cache allowed.  A sandbox's ``PYTHONDONTWRITEBYTECODE``
    has every process compile every module it imports from source (a tenth of a second or more for
    cgaplan's, from an editable install), which no default installation does after its first run;
    every timed process comes after an untimed one that wrote the cache."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env.update(extra)
    return env


# --- (f) memory ---------------------------------------------------------------------------
def bench_memory(name: str = "puma-path1", threads: int | None = None) -> dict:
    """Peak RSS of a whole ``cgaplan solve`` process at the default size.

    A fresh wrapper process runs the solve as its only child, so RUSAGE_CHILDREN
    sees that one process and nothing this benchmark ran before.
    """
    code = ("import resource, subprocess, sys\n"
            f"rc = subprocess.run({_solve_cmd(name, 0, threads)!r}, stdout=subprocess.DEVNULL).returncode\n"
            "print(rc, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=process_env())
    rc, kb = out.stdout.split()
    return {"scenario": name, "peak_rss_mb": int(kb) / 1024, "rc": int(rc)}


# --- (g) the Drake peer ---------------------------------------------------------------------
def has_pydrake() -> bool:
    return importlib.util.find_spec("pydrake") is not None


def _drake_cmd(name: str) -> list[str]:
    return [sys.executable, "-m", "cgaplan.apps.peers.drake_process", name]


def _timed_process(cmd: list[str], json_file: Path) -> dict:
    """Wall time of a whole process that writes its result to ``json_file``, with that result."""
    t0 = time.perf_counter()
    proc = subprocess.run(cmd + ["--json", str(json_file)], stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE, check=False, env=process_env())
    wall = time.perf_counter() - t0
    out: dict[str, object] = {"process_s": wall, "rc": proc.returncode}
    if json_file.exists():
        data = json.loads(json_file.read_text(encoding="utf-8"))
        out.update(success=bool(data["success"]), plan_s=float(data["wall_time_s"]))
    else:
        out["error"] = proc.stderr.decode(errors="replace").strip()[-500:]
    return out


def bench_peers(threads: int | None = None) -> dict:
    """Drake's per-waypoint IK vs cgaplan on the four seed cases, everything in this one run.

    In-process: cgaplan's plan wall time, median of seeds 0..2; Drake's
    :func:`~cgaplan.apps.peers.drake_ik.plan_drake` (building the plant, every IK solve and
    the assessment), median of 3 after a warm-up.  Whole process: ``python -m cgaplan
    solve CASE --json FILE`` (seed 0) and ``python -m cgaplan.apps.peers.drake_process CASE
    --json FILE``, each after one untimed process of its own (numba cache, file cache), the two
    interleaved case by case, which goes first alternating.
    Same branch: cgaplan's selected path within the niche radius (mean |dq|, the measure
    the planner itself separates solutions by) of Drake's.
    """
    if not has_pydrake():
        return {"skipped": PEERS_MISSING}
    rows = []
    for name in SCENARIOS:
        sc, problem = _load(name)
        rows.append(_peer_row(name, problem, sc.config("default"))[0])
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        ours_cmd = lambda n: _solve_cmd(n, 0, threads)  # noqa: E731
        peers_cmds = (("cgaplan", ours_cmd), ("drake", _drake_cmd))
        for label, cmd in peers_cmds:
            _timed_process(cmd(SCENARIOS[0]), out / f"warm-{label}.json")
        # interleaved, and which goes first alternating from case to case: this machine's speed
        # drifts within a minute, which would otherwise fall on whichever ran second
        for k, row in enumerate(rows):
            for label, cmd in (peers_cmds if k % 2 == 0 else peers_cmds[::-1]):
                row[f"{label}_process"] = _timed_process(cmd(row["scenario"]),
                                                         out / f"{label}-{row['scenario']}.json")
    for row in rows:
        row["in_process_ratio"] = row["cgaplan_s"] / row["drake_s"]
        row["process_ratio"] = row["cgaplan_process"]["process_s"] / row["drake_process"]["process_s"]
    return {"rows": rows, "task_rows": bench_peer_tasks()}


def _peer_row(name: str, problem, config) -> tuple[dict, list, Any]:
    """One case of (g), in-process: cgaplan's seeds 0..2 and Drake's median of 3 after a warm-up,
    the fields either table reads; with cgaplan's results and Drake's last."""
    from cgaplan.apps.peers.drake_ik import plan_drake
    from cgaplan.cga.operators import curve_distance
    from cgaplan.planner.plan import solve

    ours = [solve(problem, config, seed=seed) for seed in range(PEER_SEEDS)]
    plan_drake(problem)
    peer = [plan_drake(problem) for _ in range(PEER_REPS)]
    drake = peer[-1]
    row = {"scenario": name, "seeds": PEER_SEEDS, "reps": PEER_REPS,
           "cgaplan_s": statistics.median(r.run.wall_time_s for r in ours),
           "cgaplan_successes": sum(r.success for r in ours),
           "cgaplan_dmin_all_m": [r.selected.criteria.dmin_all_m for r in ours],
           "drake_s": statistics.median(r.wall_time_s for r in peer),
           "drake_runs_s": [r.wall_time_s for r in peer], "drake_success": drake.success,
           "drake_branches": drake.branches, "drake_completed": drake.completed,
           "niche_radius_rad": config.islands.niche_radius}
    if drake.joint_path_rad is not None and drake.criteria is not None:
        gaps = [float(curve_distance(r.joint_path[None], drake.joint_path_rad[None])[0, 0]) for r in ours]
        row.update(drake_dmin_all_m=drake.criteria.dmin_all_m,
                   drake_max_deviation_m=drake.criteria.max_deviation_m,
                   branch_gap_rad=gaps,
                   same_branch=sum(g < config.islands.niche_radius for g in gaps))
    return row, ours, drake


def _clearance_peer(problem, cgaplan_s: float) -> dict:
    """A redundant case's clearance peer, once (SNOPT is deterministic): Drake's IK with its
    minimum-distance bound raised by bisection (:func:`cgaplan.apps.peers.drake_ik.plan_drake_clearance`),
    the ``drake_clearance_`` fields, and cgaplan's in-process median over its time."""
    from cgaplan.apps.peers.drake_ik import plan_drake_clearance

    peer = plan_drake_clearance(problem)
    c = peer.best.criteria
    return {"drake_clearance_s": peer.wall_time_s, "drake_clearance_probes": [list(p) for p in peer.probes],
            "drake_clearance_success": peer.best.success,
            "drake_clearance_dmin_all_m": None if c is None else c.dmin_all_m,
            "clearance_peer_ratio": cgaplan_s / peer.wall_time_s}


def bench_peer_tasks(cases=PEER_TASK_CASES) -> list[dict]:
    """(g)'s second table: the orientation and redundancy cases, in-process only (they are built
    here, not scenarios a ``cgaplan solve`` or ``drake_process`` process can load by name).

    As the seed cases, with the ``default`` preset; before the seeds, one short untimed
    solve (30 generations) of the case, as Drake gets its warm-up run (cgaplan's kernels
    are compiled outside its timer anyway).  Per row also the task kind, whether it is
    redundant, the orientation errors, the clearance gap (each seed's selected D_minAll
    minus Drake's) and, for a redundant case, the exhaustive optimum
    (:func:`exhaustive_optimum`) and the clearance peer (:func:`_clearance_peer`).
    """
    from cgaplan.cga import make_config
    from cgaplan.planner.plan import solve
    from cgaplan.planner.redundancy import is_redundant

    config = make_config("default")
    rows = []
    for label, name in cases:
        problem = _case(name)
        solve(problem, make_config("default", max_generations=30), seed=0)
        fields, ours, drake = _peer_row(name, problem, config)
        row = {"label": label, "task": problem.task_kind, "redundant": bool(is_redundant(problem)),
               "n_k": problem.n_knots, "n_joints": problem.n_joints, **fields,
               "in_process_ratio": fields["cgaplan_s"] / fields["drake_s"]}
        if problem.orientation.tracked:
            row["cgaplan_max_orientation_error_deg"] = [r.selected.criteria.max_orientation_error_deg for r in ours]
            if drake.criteria is not None:
                row["drake_max_orientation_error_deg"] = drake.criteria.max_orientation_error_deg
        if "drake_dmin_all_m" in row:
            row["clearance_gap_m"] = [d - row["drake_dmin_all_m"] for d in row["cgaplan_dmin_all_m"]]
        if row["redundant"]:
            row.update(exhaustive_optimum(problem))
            row.update(_clearance_peer(problem, row["cgaplan_s"]))
        rows.append(row)
    return rows


# --- (h) the checks of one solution -----------------------------------------------------------
def bench_checks(plan: Plan) -> list[dict]:
    """ms to check one joint path: the certified swept clearance between knots alone, and all of
    :meth:`Objective.criteria` (knots, swept, between-knot deviation, limits, jumps), against one
    evaluation of the same path; on each timed case's path of a short run."""
    from cgaplan.cga import make_config
    from cgaplan.objective.objective import SWEPT_RESOLUTION_M, Objective
    from cgaplan.objective.sweep import swept_clearance, world_link_clearance
    from cgaplan.planner.plan import solve

    rows = []
    for label, name in EVAL_CASES:
        problem = _case(name)
        res = solve(problem, make_config("default", max_generations=30), seed=0)
        q = np.ascontiguousarray(res.selected.joint_path_rad.T)
        obj = Objective(problem)
        world = world_link_clearance(problem)
        swept = _timeit(lambda: swept_clearance(problem.robot, q, world, resolution_m=SWEPT_RESOLUTION_M,
                                                pairs=problem.self_pairs), max(3, plan.ref_reps))
        crit = _timeit(lambda: obj.criteria(q), max(3, plan.ref_reps))
        one = _timeit(lambda: obj(q[None]), plan.eval_reps)
        rows.append({"robot": label, "scenario": name, "n_k": problem.n_knots,
                     "dmin_swept_m": res.selected.criteria.dmin_swept_m, "swept_ms": swept["median_ms"],
                     "criteria_ms": crit["median_ms"], "evaluation_ms": one["median_ms"]})
    return rows


def _children_cpu_s() -> float:
    """User and system CPU seconds of this process's ended (and waited for) children."""
    t = os.times()
    return t.children_user + t.children_system


# --- (i) a cold start --------------------------------------------------------------------------
def bench_cold_start(threads: int | None = None, cases: tuple[str, ...] = COLD_CASES) -> list[dict]:
    """A whole ``solve`` process on an empty numba cache (a fresh install's first run, but for
    compiling cgaplan's own modules to bytecode, which an editable install's first import also
    does), then the same process again on the cache it filled: the process wall time, and from its
    JSON the compile time (``compile_time_s``) apart from the planning time (``wall_time_s``)."""
    rows = []
    for name in cases:
        with tempfile.TemporaryDirectory() as tmp:
            # the kernels' cache empty; Python's bytecode as the processes before left it (an empty
            # PYTHONPYCACHEPREFIX would recompile every installed package too, which no install does)
            env = process_env(NUMBA_CACHE_DIR=str(Path(tmp) / "numba"))
            row: dict = {"scenario": name}
            for run_label in ("cold", "warm"):
                out = Path(tmp) / f"{run_label}.json"
                t0, cpu0 = time.perf_counter(), _children_cpu_s()
                proc = subprocess.run(_solve_cmd(name, 0, threads) + ["--json", str(out)], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, check=False)
                # cpu_s: the process and what it waited for (a cold start's compile worker, when the
                # machine had a core to spare for it: then cpu_s exceeds process_s)
                side: dict = {"process_s": time.perf_counter() - t0, "cpu_s": _children_cpu_s() - cpu0,
                              "rc": proc.returncode, "announced": b"compiling kernels" in proc.stderr}
                if out.exists():
                    data = json.loads(out.read_text(encoding="utf-8"))
                    side.update(compile_s=float(data.get("compile_time_s", 0.0)),
                                compiled=bool(data.get("kernels_compiled", False)),
                                plan_s=float(data["wall_time_s"]), success=bool(data["success"]))
                else:
                    side["error"] = proc.stderr.decode(errors="replace").strip()[-500:]
                row[run_label] = side
            rows.append(row)
    return rows


# --- the whole run ---------------------------------------------------------------------------
def run(quick: bool = False, threads: int | None = None,
        log: Callable[[str], None] = lambda s: None) -> dict:
    from cgaplan.objective.kernel import set_threads

    plan = QUICK if quick else FULL
    threads = set_threads(threads)
    t0 = time.perf_counter()
    machine = machine_info(threads)
    out = {"quick": quick, "machine": machine}
    log("(a) evaluation: numpy reference vs fused kernel")
    out["evaluation"] = bench_evaluation(plan, threads)
    machine["threading_layer"] = _threading_layer()
    log("(b) whole generation")
    out["generation"] = bench_generation(plan)
    log(f"(c) time to success, {plan.seeds} seeds per case, in-process and whole process")
    out["success"] = bench_success(plan, threads, log)
    log("(d) roboticstoolbox ikine_LM baseline")
    out["rtb"] = bench_rtb()
    log("(e) scaling")
    out["scaling"] = bench_scaling(plan, log)
    log("(f) peak memory")
    out["memory"] = bench_memory(threads=threads)
    log("(g) peers: Drake per-waypoint IK")
    out["peers"] = bench_peers(threads)
    log("(h) checks of one solution")
    out["checks"] = bench_checks(plan)
    log("(i) cold start: a fresh numba cache")
    out["cold_start"] = bench_cold_start(threads)
    machine["load_average_end"] = list(os.getloadavg())
    out["bench_wall_s"] = time.perf_counter() - t0
    return out


def _f(v, fmt="{:.2f}") -> str:
    return "-" if v is None else fmt.format(v)


def markdown(res: dict) -> str:
    m = res["machine"]
    la0 = ", ".join(f"{x:.2f}" for x in m["load_average_start"])
    la1 = ", ".join(f"{x:.2f}" for x in m.get("load_average_end", []))
    lines = [
        f"# cgaplan benchmark{' (quick)' if res['quick'] else ''}",
        "",
        f"{m['date']} · {m['cpu']} · {m['cores']} cores ({m['usable_cores']} usable) · "
        f"kernel threads {m['kernel_threads']} ({m['threading_layer']}) · Python {m['python']} · "
        f"numpy {m['numpy']} · numba {m['numba']} · load average {la0} at start, {la1} at end",
        "",
        "## (a) One evaluation (eq. 12–19), N_p = 500, N_k = 100, two obstacles",
        "",
        "| robot | numpy reference ms | kernel ms, 1 thread | kernel ms, "
        f"{m['kernel_threads']} threads | speed-up |",
        "|---|---:|---:|---:|---:|",
    ]
    for r in res["evaluation"]:
        lines.append(f"| {r['robot']} | {r['numpy_ms']:.1f} | {r['kernel_1thread_ms']:.3f} | "
                     f"{r['kernel_ms']:.3f} | {r['speedup']:.0f}x |")
    lines += ["", "## (b) One whole CGA generation, N_p = 500, N_k = 100 (default preset)", "",
              "Ratio: one generation over one evaluation of the same population (1 = nothing but the "
              "evaluation). Unseeded: the same run without continuation seeding of fresh islands.", "",
              "| robot | generations timed | ms per generation | of which evaluation | generation / evaluation "
              "| unseeded ms per generation | unseeded generation / evaluation |",
              "|---|---:|---:|---:|---:|---:|---:|"]
    for r in res["generation"]:
        lines.append(f"| {r['robot']} | {r['generations']} | {r['ms_per_generation']:.2f} | "
                     f"{100 * r['eval_share']:.0f} % | {_f(r.get('ratio'))} | "
                     f"{_f(r.get('unseeded_ms_per_generation'))} | {_f(r.get('unseeded_ratio'))} |")
    n = res["success"][0]["seeds"] if res["success"] else 0
    lines += ["", f"## (c) Time to success over {n} seeds (default preset)", "",
              "| scenario | successes | median generations | in-process median s | in-process worst s "
              "| whole process median s | whole process worst s |",
              "|---|---:|---:|---:|---:|---:|---:|"]
    for r in res["success"]:
        lines.append(f"| {r['scenario']} | {r['successes']}/{r['seeds']} | "
                     f"{r['median_generations']:.0f} | {r['median_s']:.2f} | {r['worst_s']:.2f} | "
                     f"{r['process_median_s']:.2f} | {r['process_worst_s']:.2f} |")
    lines += ["", "## (d) roboticstoolbox `ikine_LM` per waypoint vs cgaplan (PUMA, seed 0)", "",
              "| scenario | method | time s | max deviation mm | D_minAll m | collides | "
              "in limits | max joint step rad |",
              "|---|---|---:|---:|---:|---|---|---:|"]
    for r in res["rtb"]:
        if "error" in r:
            lines.append(f"| {r['scenario']} | {r['error']} | | | | | | |")
            continue
        for label, key in ((f"ikine_LM ({r['rtb_failed_waypoints']} waypoints failed)", "rtb"),
                           ("cgaplan solve", "cgaplan")):
            s = r[key]
            lines.append(f"| {r['scenario']} | {label} | {s['time_s']:.3f} | "
                         f"{s['max_deviation_m'] * 1e3:.4f} | {s['dmin_all_m']:.4f} | "
                         f"{'yes' if s['collides'] else 'no'} | {'yes' if s['within_limits'] else 'no'} | "
                         f"{s['max_joint_step_rad']:.3f} |")
    sc = res["scaling"]
    lines += ["", f"## (e) Scaling (PUMA path 1 base; {sc['base']['generations']} generations a point)",
              "", "| parameter | values | ms per generation | evaluation ms | exponent (generation) "
              "| exponent (evaluation) |", "|---|---|---|---|---:|---:|"]
    for key, s in sc["sweeps"].items():
        vals = ", ".join(str(p["value"]) for p in s["points"])
        gen = ", ".join(f"{p['ms_per_generation']:.2f}" for p in s["points"])
        ev = ", ".join(f"{p['eval_ms']:.2f}" for p in s["points"])
        lines.append(f"| {key} | {vals} | {gen} | {ev} | {s['exponent_generation']:.2f} | "
                     f"{s['exponent_evaluation']:.2f} |")
    mem = res["memory"]
    lines += ["", "## (f) Peak memory", "",
              f"Peak resident set of `cgaplan solve {mem['scenario']}` (whole process): "
              f"{mem['peak_rss_mb']:.0f} MB."]
    if "peers" in res:
        lines += ["", *markdown_peers(res["peers"])]
    if "checks" in res:
        lines += ["", "## (h) Checking one solution (N_k = 100)", "",
                  "| robot | certified swept clearance ms | all criteria ms | one evaluation ms | D_swept m |",
                  "|---|---:|---:|---:|---:|"]
        for r in res["checks"]:
            lines.append(f"| {r['robot']} | {r['swept_ms']:.2f} | {r['criteria_ms']:.2f} | "
                         f"{r['evaluation_ms']:.3f} | {r['dmin_swept_m']:.4f} |")
    if "cold_start" in res:
        lines += ["", "## (i) Cold start: `cgaplan solve CASE --json FILE` on an empty numba cache, then warm", "",
                  "| scenario | cold process s | of which compiling s | planning s | said so on stderr "
                  "| warm process s | warm: loading kernels s | warm planning s |",
                  "|---|---:|---:|---:|---|---:|---:|---:|"]
        for r in res["cold_start"]:
            c, w = r["cold"], r["warm"]
            lines.append(f"| {r['scenario']} | {c['process_s']:.2f} | {_f(c.get('compile_s'))} | "
                         f"{_f(c.get('plan_s'))} | {'yes' if c['announced'] else 'no'} | {w['process_s']:.2f} | "
                         f"{_f(w.get('compile_s'))} | {_f(w.get('plan_s'))} |")
    lines += ["", f"Benchmark wall time {res['bench_wall_s']:.0f} s.", ""]
    return "\n".join(lines)


def markdown_peers(peers: dict) -> list[str]:
    """Section (g) as Markdown lines: one line when it was skipped."""
    head = "## (g) Peer: Drake per-waypoint IK (minimum-distance constraint, SNOPT) vs cgaplan"
    if "skipped" in peers:
        return [head, "", peers["skipped"]]
    rows = peers["rows"]
    lines = [head, "",
             f"In-process: cgaplan median of seeds 0–{rows[0]['seeds'] - 1 if rows else 0}, Drake "
             f"median of {rows[0]['reps'] if rows else 0} after a warm-up. Whole process: seed 0, "
             "one run each, after an untimed one, with Python's bytecode cache on (`process_env`), the "
             "two interleaved, which goes first alternating. "
             "Ratio: cgaplan ÷ Drake.", "",
             "| scenario | cgaplan in-process s | Drake in-process s | ratio | cgaplan process s "
             "| Drake process s | ratio | Drake branches | same branch | D_minAll cgaplan mm "
             "| D_minAll Drake mm |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        ours = r["cgaplan_dmin_all_m"][0] * 1e3
        peer = r.get("drake_dmin_all_m")
        valid = f"{r['cgaplan_successes']}/{r['seeds']} valid"
        lines.append(
            f"| {r['scenario']} | {r['cgaplan_s']:.3f} ({valid}) | {r['drake_s']:.3f}"
            f"{'' if r['drake_success'] else ' (no valid path)'} | {r['in_process_ratio']:.1f}x | "
            f"{r['cgaplan_process']['process_s']:.2f} | {r['drake_process']['process_s']:.2f} | "
            f"{r['process_ratio']:.1f}x | {r['drake_branches']} ({r['drake_completed']} followed to "
            f"the end) | {r.get('same_branch', 0)}/{r['seeds']} | {ours:.2f} | "
            f"{_f(None if peer is None else peer * 1e3)} |")
    if peers.get("task_rows"):
        lines += ["", *markdown_peer_tasks(peers["task_rows"])]
    return lines


def markdown_peer_tasks(rows: list[dict]) -> list[str]:
    """(g)'s second table, the orientation and redundancy cases, as Markdown lines."""
    seeds = rows[0]["seeds"] if rows else 0
    lines = ["Orientation and redundancy (in-process only: these cases are built in `cgaplan.apps.bench`, "
             "not scenarios that `cgaplan solve` and `drake_process` load by name, so they have no "
             f"whole-process columns). cgaplan: median of seeds 0–{seeds - 1} after one short untimed "
             "solve; Drake: median of "
             f"{rows[0]['reps'] if rows else 0} after a warm-up, pose and axis held within "
             "0.9 of the orientation tolerance. D_minAll and the clearance gap (cgaplan's selected "
             "D_minAll minus Drake's) per seed; optimum: the exhaustive oracle's best D_minAll of any "
             "step-limited path (redundant cases).", "",
             "| case | task | cgaplan in-process s | Drake in-process s | ratio | Drake branches | same branch "
             "| D_minAll cgaplan mm | D_minAll Drake mm | clearance gap mm | optimum mm |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        peer = r.get("drake_dmin_all_m")
        gap = r.get("clearance_gap_m")
        optimum = r.get("oracle_dmin_all_m")
        lines.append(
            f"| {r['label']} (`{r['scenario']}`) | {r['task']}{', redundant' if r['redundant'] else ''} | "
            f"{r['cgaplan_s']:.3f} ({r['cgaplan_successes']}/{r['seeds']} valid) | {r['drake_s']:.3f}"
            f"{'' if r['drake_success'] else ' (no valid path)'} | {r['in_process_ratio']:.2f}x | "
            f"{r['drake_branches']} ({r['drake_completed']} followed to the end) | "
            f"{r.get('same_branch', 0)}/{r['seeds']} | "
            f"{' / '.join(f'{d * 1e3:.1f}' for d in r['cgaplan_dmin_all_m'])} | "
            f"{_f(None if peer is None else peer * 1e3, '{:.1f}')} | "
            f"{'-' if gap is None else ' / '.join(f'{g * 1e3:+.1f}' for g in gap)} | "
            f"{_f(None if optimum is None else optimum * 1e3, '{:.1f}')} |")
    clear = [r for r in rows if "drake_clearance_s" in r]
    if clear:
        lines += ["", "Redundant cases against Drake raising its minimum-distance bound by bisection until "
                  "no start is followed to a valid path (to 1 mm; what a Drake user does for clearance: the "
                  "bound is a constraint, not an objective), once; its time counts every probe. Ratio: "
                  "cgaplan's in-process median ÷ that time.", "",
                  "| case | cgaplan in-process s | D_minAll cgaplan mm | Drake raising its bound s | probes "
                  "| D_minAll Drake mm | ratio | optimum mm |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|"]
        for r in clear:
            peer, optimum = r["drake_clearance_dmin_all_m"], r.get("oracle_dmin_all_m")
            lines.append(
                f"| {r['label']} | {r['cgaplan_s']:.3f} | "
                f"{' / '.join(f'{d * 1e3:.1f}' for d in r['cgaplan_dmin_all_m'])} | {r['drake_clearance_s']:.2f}"
                f"{'' if r['drake_clearance_success'] else ' (no valid path)'} | {len(r['drake_clearance_probes'])} | "
                f"{_f(None if peer is None else peer * 1e3, '{:.1f}')} | {r['clearance_peer_ratio']:.2f}x | "
                f"{_f(None if optimum is None else optimum * 1e3, '{:.1f}')} |")
    return lines


DEFAULT_OUT = "cgaplan-bench"


def default_out_dir() -> Path:
    """``cgaplan-bench/`` under the working directory: a new folder of its own, never the
    checkout's tracked ``benchmarks/results`` (which ``benchmarks/run.py --out`` updates on purpose)."""
    return Path.cwd() / DEFAULT_OUT


def checkout_results_dir() -> Path:
    """``benchmarks/results`` of the source checkout: where ``benchmarks/run.py`` records the
    published numbers (a deliberate update of tracked files, unlike ``cgaplan bench``)."""
    return Path(__file__).resolve().parents[3] / "benchmarks" / "results"


def out_dir_problem(out_dir: Path) -> str | None:
    """Why ``out_dir`` cannot take the results (None: it can): not a folder, or inside the
    installed package, whose files a result must never replace.

    >>> import cgaplan
    >>> out_dir_problem(Path(cgaplan.__file__).parent / "apps") is not None
    True
    """
    package = Path(__file__).resolve().parents[1]
    target = out_dir.resolve()
    if target == package or package in target.parents:
        return f"{str(out_dir)!r} is inside the cgaplan package ({package})"
    if target.exists() and not target.is_dir():
        return f"{str(out_dir)!r} is not a folder"
    return None


def write_results(res: dict, out_dir: Path, json_file: str | None = None) -> dict[str, Path]:
    """``latest.md``, ``latest.json`` and ``scaling.png`` (``quick.*`` for a quick run)."""
    from cgaplan.outputs.io import atomic_write_text, to_json_text

    stem = "quick" if res["quick"] else "latest"
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {"md": out_dir / f"{stem}.md", "json": out_dir / f"{stem}.json",
             "png": out_dir / ("scaling-quick.png" if res["quick"] else "scaling.png")}
    atomic_write_text(paths["md"], markdown(res))
    text = to_json_text(res)
    atomic_write_text(paths["json"], text)
    plot_scaling(res["scaling"], paths["png"])
    if json_file is not None:
        if json_file == "-":
            sys.stdout.write(text)
        else:
            atomic_write_text(json_file, text)
    return paths


def main(argv: list[str] | None = None) -> int:
    """``python benchmarks/run.py [--quick] [--json FILE] [--threads N] [--out DIR]``."""
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", dest="json_file")
    ap.add_argument("--threads", type=int)
    ap.add_argument("--out", type=Path)
    a = ap.parse_args(argv)
    if a.threads is not None and a.threads < 1:
        ap.error("--threads: must be >= 1")
    res = run(quick=a.quick, threads=a.threads, log=lambda s: print(s, file=sys.stderr, flush=True))
    write_results(res, a.out or checkout_results_dir(), a.json_file)
    print(markdown(res), file=sys.stderr if a.json_file == "-" else sys.stdout)
    return 0

