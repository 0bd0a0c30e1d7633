"""The command-line contract: exit statuses, JSON keys, and one-line errors for bad input."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from cgaplan.cli.app import main
from cgaplan.scenario import BUILTIN_SCENARIOS, export_data

GOOD = {
    "name": "cli-case",
    "robot": {"dh": "standard", "angle_unit": "deg", "links": [
        {"a": 0.5, "limits": [-180, 180]}, {"a": 0.5, "limits": [-180, 180]}]},
    "task": ["x", "y"],
    "path": {"points": [[0.3, 0.2], [0.4, 0.3]], "samples": 20},
    "obstacles": [{"center": [-0.5, 0.5, 0.0], "radius": 0.05}],
    "cga": {"max_generations": 300},
}


def write(tmp_path, data, name="s.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data) if name.endswith((".yaml", ".yml")) else data, encoding="utf-8")
    return str(p)


def run(capsys, *args):
    rc = main(list(args))
    out, err = capsys.readouterr()
    return rc, out, err


def with_change(path, value):
    data = json.loads(json.dumps(GOOD))
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


BAD = [
    (with_change(["colour"], "red"), "colour: unknown key"),
    (with_change(["robot", "links", 0, "lenght"], 1.0), "robot.links.0.lenght: unknown key"),
    (with_change(["cga", "populaton"], 10), "cga: unknown CGA parameter 'populaton'"),
    (with_change(["cga", "population"], 1), "cga.population"),
    (with_change(["robot", "links", 1, "limits"], [90, -90]), "robot.links.1.limits: lower limit must be below the upper"),
    (with_change(["robot", "link_radius"], -0.1), "robot.link_radius: radii must be >= 0"),
    (with_change(["robot", "link_radius"], [0.1, 0.2, 0.3]), "robot.link_radius"),
    (with_change(["obstacles", 0, "radius"], -1), "obstacles.0.radius"),
    (with_change(["obstacles", 0, "center"], [0, 0]), "obstacles.0.center"),
    (with_change(["path", "points"], [[0.3, 0.2]]), "path: at least 2 path points"),
    (with_change(["path", "points"], [[0.3, 0.2], [0.4, 0.3, 0.0]]), "path: every point must have the same number"),
    (with_change(["path", "points"], [[0.3, 0.2, 0.1, 0.0], [0.4, 0.3, 0.0, 0.0]]), "path.points: each point needs 3 coordinates"),
    (with_change(["path", "samples"], 1), "path.samples"),
    (with_change(["tolerance"], 0), "tolerance"),
    (with_change(["safety_distance"], float("nan")), "safety_distance"),
    (with_change(["robot", "links", 0, "a"], float("inf")), "robot.links.0.a: must be a finite number"),
    (with_change(["robot", "links", 0, "a"], "long"), "robot.links.0.a"),
    (with_change(["task"], ["x", "x"]), "task"),
    (with_change(["task"], ["w"]), "task.0"),
    (with_change(["robot"], "kuka"), "robot"),
    (with_change(["path"], {"points": [[0, 0], [1, 1]], "csv": "p.csv"}), "path: give exactly one of points, csv or builtin"),
    (with_change(["path"], {"csv": "missing.csv"}), "path.csv: cannot read"),
    (with_change(["path"], {"builtin": "seed-path-9"}), "path.builtin"),
    (with_change(["robot", "links"], [{"a": 0.5, "fixed": 0}]), "robot.links: the robot needs at least one joint"),
    (with_change(["robot", "links", 0, "fixed"], 10), "robot.links.0: a fixed row has no limits"),
    (with_change(["path"], {"builtin": "seed-path-1", "duration_s": 3.0}), "path: duration_s and update_rate_hz go together"),
    (with_change(["cga", "repair"], "squash"), "cga.repair"),
    (with_change(["name"], KeyError) | {"robot": None}, "robot"),
    # sizes, by the memory a run needs
    (with_change(["path", "samples"], 100_000_000), "path.samples: a run of 300 individuals x 2 joints x 100000000 knots"),
    (with_change(["path", "samples"], 1e13), "path.samples: a run of"),
    (with_change(["cga", "population"], 10_000_000), "cga.population: a run of 10000000 individuals"),
    (with_change(["path"], {"points": [[0.3, 0.2], [0.4, 0.3]], "duration_s": 1e6, "update_rate_hz": 1e6}),
     "path.duration_s: a run of 300 individuals x 2 joints x 1e+12 knots needs about"),
    (with_change(["path"], {"points": [[0.3, 0.2], [0.4, 0.3]], "duration_s": 1e300, "update_rate_hz": 36}),
     "path.duration_s: a run of"),
    (with_change(["path"], {"points": [[0.3, 0.2], [0.4, 0.3]], "duration_s": 1e300, "update_rate_hz": 1e300}),
     "path.duration_s: duration_s * update_rate_hz is too large"),
    # physical ranges
    (with_change(["robot", "links", 0, "a"], 1e308), "robot.links.0.a: must be within +-1000 m"),
    (with_change(["robot", "links", 1, "limits"], [-1e300, 180]), "robot.links.1.limits.0: must be within +-3600"),
    (with_change(["obstacles", 0, "center"], [0, 0, -2e3]), "obstacles.0.center.2: must be within +-1000 m"),
    (with_change(["path", "points"], [[0.3, 0.2], [0.4, 1e9]]), "path.points.1.1: must be within +-1000 m"),
    (with_change(["robot", "link_radius"], 5e3), "robot.link_radius: radii must be at most 1000 m"),
    (with_change(["penalty"], {"w_nc": 1e300}), "penalty.w_nc"),
    (with_change(["robot", "links"], [{"a": 0.01}] * 101), "robot.links: List should have at most 100 items"),
    # every float finite, the cga mapping included
    (with_change(["robot", "link_radius"], float("inf")), "robot.link_radius: must be a finite number"),
    (with_change(["penalty"], {"p_min": float("inf")}), "penalty.p_min: must be a finite number"),
    (with_change(["cga", "mutation_decades"], [-1.0, float("inf")]), "cga.mutation_decades.1: must be a finite number"),
    (with_change(["cga", "watch_factor"], float("inf")), "cga.watch_factor: must be a finite number"),
    (with_change(["cga", "knotwise_radius"], float("nan")), "cga.knotwise_radius: must be a finite number"),
    (with_change(["tolerance"], float("-inf")), "tolerance: must be a finite number"),
]


@pytest.mark.parametrize("data, expected", BAD, ids=[e for _, e in BAD])
def test_bad_scenario_is_one_line_exit_2(tmp_path, capsys, data, expected):
    path = write(tmp_path, data)
    out_json = tmp_path / "out.json"
    rc, out, err = run(capsys, "solve", path, "--json", str(out_json))
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert expected in lines[0], lines[0]
    assert "Traceback" not in err and not out_json.exists()


DEEP = 100_000


@pytest.mark.parametrize("text, name, expected", [
    ("robot: [unclosed", "s.yaml", "scenario: cannot parse s.yaml"),
    ("{\"robot\": ", "s.json", "scenario: cannot parse s.json"),
    ("robot = ", "s.toml", "scenario: cannot parse s.toml"),
    ("- 1\n- 2\n", "s.yaml", "scenario: the file must hold a mapping"),
    ("x", "s.txt", "is neither a built-in name nor"),
    ('{"a": ' + "[" * DEEP + "]" * DEEP + "}", "s.json", "scenario: cannot parse s.json: nested deeper than 64"),
    ("a: " + "[" * DEEP + "]" * DEEP, "s.yaml", "scenario: cannot parse s.yaml: nested deeper than 64"),
    ("a = " + "[" * DEEP + "]" * DEEP, "s.toml", "scenario: cannot parse s.toml: nested deeper than 64"),
    ("name: x\nrobot: planar-2r\nrobot: puma560\n", "s.yaml", "cannot parse s.yaml: duplicate key 'robot' (line 3)"),
    ('{"robot": "planar-2r", "robot": "puma560"}', "s.json", "cannot parse s.json: duplicate key 'robot'"),
    ('robot = "planar-2r"\nrobot = "puma560"\n', "s.toml", "cannot parse s.toml: Cannot overwrite a value"),
    ("name: !!python/object/apply:os.getcwd []\n", "s.yaml", "could not determine a constructor for the tag"),
    ("a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdefgh", "bcdefghi")),
     "s.yaml", "scenario: more than 1000000 values"),
])
def test_unparseable_files(tmp_path, capsys, text, name, expected):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    rc, _, err = run(capsys, "solve", str(p))
    assert rc == 2 and expected in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_csv_error_names_the_line_and_echoes_little(tmp_path, capsys):
    csv = tmp_path / "p.csv"
    secret = "s3cret-" * 20
    csv.write_text(f"0.3,0.2\n{secret}\n")
    data = with_change(["path"], {"csv": str(csv)})
    rc, _, err = run(capsys, "solve", write(tmp_path, data))
    assert rc == 2 and err.splitlines() == [
        f"error: path.csv: {str(csv)!r} line 2: not a number: '{secret[:40]}...'"]


@pytest.mark.parametrize("args, expected", [
    (["solve", "no-such-scenario"], "no file 'no-such-scenario'"),
    (["solve", "2r-path1", "--seed", "-3"], "--seed: must be >= 0"),
    (["solve", "2r-path1", "--preset", "fast"], "--preset: unknown preset"),
    (["solve", "2r-path1", "--max-generations", "0"], "--max-generations: must be >= 1"),
    (["solve", "2r-path1", "--threads", "0"], "--threads: must be >= 1"),
    (["solve", "2r-path1", "--seed", "abc"], "--seed"),
    (["solve", "2r-path1", "--bogus"], "No such option: --bogus"),
    (["export", "nope", "x.yaml"], "NAME: no built-in scenario 'nope'"),
])
def test_bad_usage_exit_2(capsys, args, expected):
    rc, _, err = run(capsys, *args)
    assert rc == 2 and expected in err and "Traceback" not in err


def test_good_scenario_solves_and_writes_json_and_csv(tmp_path, capsys):
    path = write(tmp_path, GOOD)
    j, c = tmp_path / "r.json", tmp_path / "r.csv"
    rc, out, _ = run(capsys, "solve", path, "--json", str(j), "--csv", str(c), "--seed", "4")
    assert rc == 0 and "success" in out
    data = json.loads(j.read_text())
    for key in ("scenario", "seed", "preset", "success", "termination", "generations", "wall_time_s",
                "fitness", "total_deviation_m", "max_deviation_m", "dmin_all_m", "dmin_all_point",
                "collisions", "within_limits", "joint_path_rad", "solutions"):
        assert key in data
    assert data["success"] and data["seed"] == 4 and data["collisions"] == 0
    assert len(data["joint_path_rad"]) == 20 and len(data["joint_path_rad"][0]) == 2
    assert sum(s["selected"] for s in data["solutions"]) == 1
    assert 1 <= data["dmin_all_point"] <= 20
    lines = c.read_text().splitlines()
    # untimed (no duration, tool speed or limits): path points, not fake times
    assert lines[0] == "knot,q1_rad,q2_rad" and len(lines) == 21
    assert [float(v) for v in lines[1].split(",")[1:]] == data["joint_path_rad"][0]


def test_failed_run_exits_1_and_still_writes_json(tmp_path, capsys):
    # an obstacle on the path: every joint path that follows it collides
    data = with_change(["obstacles"], [{"center": [0.35, 0.25, 0.0], "radius": 0.05}])
    data["cga"] = {"max_generations": 30}
    j = tmp_path / "r.json"
    rc, out, _ = run(capsys, "solve", write(tmp_path, data), "--json", str(j))
    assert rc == 1 and "FAILED" in out
    assert json.loads(j.read_text())["success"] is False


@pytest.fixture
def no_planning(monkeypatch):
    """Fail the test if a run starts: the checks under test come before any generation."""
    import cgaplan.apps.batch as batch
    import cgaplan.planner.plan as plan

    def refuse(*args, **kwargs):
        raise AssertionError("planning started")

    monkeypatch.setattr(plan, "solve", refuse)
    monkeypatch.setattr(batch, "run_batch", refuse)


@pytest.mark.parametrize("points, expected", [
    # knots t = k/19 along the segment: (1.2 - 0.7 t, 0.1 t) is beyond 1.001 m for k = 0..5
    ([[1.2, 0.0], [0.5, 0.1]], "error: path: point 1 of 20 is 1.2000 m from the first joint in x, y, beyond the "
                               "arm's reach of 1.0000 m: no joint path can follow it; 5 more points are out of reach"),
    # (0.5, 0.1 + 1.4 t): beyond 1.001 m from k = 11 (y = 0.9105, sqrt(0.25 + 0.9105^2) = 1.0388) to 19
    ([[0.5, 0.1], [0.5, 1.5]], "error: path: point 12 of 20 is 1.0388 m from the first joint in x, y, beyond the "
                               "arm's reach of 1.0000 m: no joint path can follow it; 8 more points are out of reach"),
])
def test_unreachable_point_is_said_before_any_generation(tmp_path, capsys, no_planning, points, expected):
    j = tmp_path / "r.json"
    rc, out, err = run(capsys, "solve", write(tmp_path, with_change(["path", "points"], points)), "--json", str(j))
    assert rc == 1 and out == "" and err.splitlines() == [expected]
    assert not j.exists()


def test_inner_reach_is_said_for_a_3d_task(tmp_path, capsys, no_planning):
    data = with_change(["robot", "links", 1, "a"], 0.2) | {"task": ["x", "y", "z"]}
    data["path"] = {"points": [[0.1, 0.0, 0.0], [0.5, 0.0, 0.0]], "samples": 5}
    rc, _, err = run(capsys, "solve", write(tmp_path, data))
    assert rc == 1 and err.splitlines() == [
        "error: path: point 1 of 5 is 0.1000 m from the first joint, inside its inner reach of 0.3000 m: "
        "no joint path can follow it; 1 more points are out of reach"]


OUTPUTS = [
    (["--json", "{dir}"], "--json: '{dir}' is a folder, not a file"),
    (["--csv", "{dir}"], "--csv: '{dir}' is a folder, not a file"),
    (["--report", "{dir}"], "--report: '{dir}' is a folder, not a file"),
    (["--json", "{file}/r.json"], "--json: cannot write below '{file}': it is not a folder"),
    (["--csv", "{file}/a/r.csv"], "--csv: cannot write below '{file}': it is not a folder"),
    (["--report", "{file}/r.html"], "--report: cannot write below '{file}': it is not a folder"),
    (["--json", ""], "--json: the path is empty"),
    (["--csv", ""], "--csv: the path is empty"),
    (["--report", ""], "--report: the path is empty"),
    (["--plots", ""], "--plots: the path is empty"),
    (["--plots", "{file}"], "--plots: '{file}' exists and is not a folder"),
    (["--plots", "{file}/figs"], "--plots: cannot write below '{file}': it is not a folder"),
    (["--json", "{dir}/r.json", "--csv", "{dir}/./r.json"], "--csv: '{dir}/./r.json' is also the --json output"),
]


@pytest.mark.parametrize("args, expected", OUTPUTS, ids=[e for _, e in OUTPUTS])
def test_bad_output_paths_are_refused_before_planning(tmp_path, capsys, no_planning, args, expected):
    plain = tmp_path / "plain"
    plain.write_text("not a folder")
    fill = {"dir": str(tmp_path), "file": str(plain)}
    rc, out, err = run(capsys, "solve", "2r-path1", *[a.format(**fill) for a in args])
    assert rc == 2 and err.splitlines() == ["error: " + expected.format(**fill)]


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")
def test_read_only_output_folder_is_refused_even_for_root(capsys, no_planning):
    rc, _, err = run(capsys, "solve", "2r-path1", "--json", "/proc/self/r.json")
    assert rc == 2 and err.startswith("error: --json: cannot write in '/proc/self': ") and err.count("\n") == 1


@pytest.mark.parametrize("make", ["folder", "below a file"])
def test_batch_out_is_checked_before_any_run(tmp_path, capsys, no_planning, make):
    plain = tmp_path / "plain"
    plain.write_text("x")
    out = tmp_path / "runs" if make == "folder" else plain / "runs.jsonl"
    out.mkdir() if make == "folder" else None
    rc, _, err = run(capsys, "batch", "2r-path2", "--seeds", "1", "--out", str(out))
    assert rc == 2 and len(err.splitlines()) == 1 and err.startswith("error: --out: ")
    assert not list(tmp_path.glob("**/*.partial"))


def test_export_and_branches_check_their_files(tmp_path, capsys):
    rc, _, err = run(capsys, "export", "2r-path1", str(tmp_path / "x" / "y.yaml"))
    assert rc == 2 and err == f"error: FILE: the folder {str(tmp_path / 'x')!r} does not exist\n"
    assert not (tmp_path / "x").exists()  # a mistyped folder is reported, not made
    (tmp_path / "x.yaml").write_text("mine")
    rc, _, err = run(capsys, "export", "2r-path1", str(tmp_path / "x.yaml" / "z.yaml"))
    assert rc == 2 and err.startswith("error: FILE: cannot write below ")
    rc, _, err = run(capsys, "export", "2r-path1", str(tmp_path / "x.yaml"))
    assert rc == 2 and err.endswith("exists (--force overwrites it)\n") and (tmp_path / "x.yaml").read_text() == "mine"
    rc, _, err = run(capsys, "export", "2r-path1", str(tmp_path / "x.yaml"), "--force")
    assert rc == 0 and "robot" in (tmp_path / "x.yaml").read_text()
    rc, _, err = run(capsys, "branches", "2r-path1", "--json", str(tmp_path))
    assert rc == 2 and err.strip() == f"error: --json: {str(tmp_path)!r} is a folder, not a file"


def test_json_to_stdout_keeps_stdout_parseable(capsys):
    # the paper's CGA (no continuation seeding) is not on the path after 5 generations: exit code 1
    rc, out, err = run(capsys, "solve", "2r-path2", "--json", "-", "--max-generations", "5", "--no-polish",
                       "--preset", "paper")
    assert rc == 1
    data = json.loads(out)
    assert data["generations"] == 5 and data["polish"]["enabled"] is False
    assert "2r-path2" in err  # the human summary moved to stderr


def test_times_from_update_rate(tmp_path, capsys):
    data = with_change(["path"], {"points": [[0.3, 0.2], [0.4, 0.3]], "duration_s": 0.5, "update_rate_hz": 36})
    j, c = tmp_path / "r.json", tmp_path / "r.csv"
    rc, _, _ = run(capsys, "solve", write(tmp_path, data), "--json", str(j), "--csv", str(c))
    d = json.loads(j.read_text())
    assert d["n_knots"] == 18  # eq. 11: 0.5 s * 36 Hz
    assert d["knot_times_s"][1] == pytest.approx(1 / 36)
    lines = c.read_text().splitlines()
    assert lines[0] == "t_s,q1_rad,q2_rad,q1_rad_s,q2_rad_s,q1_rad_s2,q2_rad_s2" and len(lines) == 19
    rows = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    np.testing.assert_allclose(rows[:, 0], np.arange(18) / 36, rtol=0, atol=1e-15)
    np.testing.assert_allclose(rows[:, 1:3], d["joint_path_rad"], rtol=0, atol=1e-12)
    # the duration timing starts and ends at rest (to the round-off of the clamped spline's derivative
    # evaluated at its last knot, which moves with the last bits of the path)
    np.testing.assert_allclose(rows[[0, -1], 3:5], 0.0, rtol=0, atol=1e-12)
    # the summary: 17 intervals of 1/36 s, given times, no limits to break
    t = d["trajectory"]
    assert t["method"] == "duration" and t["duration_s"] == pytest.approx(17 / 36)
    assert t["limits_hold"] and t["worst"] is None


def test_trajectory_file_is_a_joint_trajectory_message(tmp_path, capsys):
    data = with_change(["path"], {"points": [[0.3, 0.2], [0.4, 0.3]], "duration_s": 0.5, "update_rate_hz": 36})
    f = tmp_path / "t.json"
    rc, _, _ = run(capsys, "solve", write(tmp_path, data), "--trajectory", str(f), "--max-generations", "5",
                   "--no-polish")
    msg = json.loads(f.read_text())
    assert msg["joint_names"] == ["q1", "q2"] and len(msg["points"]) == 18
    assert msg["points"][1]["time_from_start"] == {"sec": 0, "nanosec": 27777778}  # 1/36 s to the ns


def test_trajectory_without_timing_is_refused_before_planning(tmp_path, capsys, no_planning):
    rc, _, err = run(capsys, "solve", "2r-path1", "--trajectory", str(tmp_path / "t.json"))
    assert rc == 2 and err.count("\n") == 1
    assert err.startswith("error: --trajectory: the scenario has no timing: add path.duration_s")
    assert not (tmp_path / "t.json").exists()


@pytest.mark.parametrize("suffix", [".yaml", ".json", ".toml"])
def test_export_round_trips(tmp_path, capsys, suffix):
    f = tmp_path / f"e{suffix}"
    rc, _, _ = run(capsys, "export", "puma-path1", str(f))
    assert rc == 0
    from cgaplan.scenario import load_scenario
    a, _ = load_scenario(str(f))
    b, _ = load_scenario("puma-path1")
    assert a.build_robot().rows == b.build_robot().rows
    assert (a.desired_path() == b.desired_path()).all()


def test_scenarios_lists_builtins(capsys):
    rc, out, _ = run(capsys, "scenarios")
    assert rc == 0 and all(name in out for name in BUILTIN_SCENARIOS)


def test_branches_json(tmp_path, capsys):
    j = tmp_path / "b.json"
    rc, _, _ = run(capsys, "branches", "2r-path1", "--json", str(j))
    rows = json.loads(j.read_text())["solutions"]
    assert rc == 0 and len(rows) == 2
    for r in rows:
        assert {"label", "joint_limit_feasible", "collision_free", "dmin_all_m", "dmin_all_point",
                "dmin_all_center_m"} <= set(r)


def test_branches_refuses_custom_robots(tmp_path, capsys):
    rc, _, err = run(capsys, "branches", write(tmp_path, GOOD))
    assert rc == 2 and "has no closed-form IK" in err


def test_exported_builtin_is_editable_data():
    data = export_data("2r-path1")
    assert data["robot"]["links"][0] == {"alpha": 0.0, "a": 0.5, "d": 0.0, "limits": [-180.0, 180.0]}


def test_sigint_while_importing_is_one_line():
    # -X importtime reports each module as it is imported: the signal is sent once typer is in,
    # with rich, numpy, numba and the planner still to come
    proc = subprocess.Popen([sys.executable, "-X", "importtime", "-m", "cgaplan", "scenarios"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        seen = []
        for line in proc.stderr:
            seen.append(line)
            if line.split("|")[-1].strip() == "typer":
                proc.send_signal(signal.SIGINT)
                break
        _, rest = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    err = "".join(seen) + rest
    assert "Traceback" not in err
    assert proc.returncode == 130 and err.splitlines()[-1] == "error: interrupted"


def test_ctrl_c_in_batch_prints_no_worker_tracebacks(tmp_path):
    # compile the kernels into numba's on-disk cache first, so the runs are short
    subprocess.run([sys.executable, "-m", "cgaplan", "solve", "2r-path2", "--max-generations", "2",
                    "--no-polish"], capture_output=True, timeout=300)
    out = tmp_path / "runs.jsonl"
    partial = tmp_path / "runs.jsonl.partial"
    # a terminal's Ctrl-C goes to the whole process group, the Dask workers included
    proc = subprocess.Popen([sys.executable, "-m", "cgaplan", "batch", "2r-path2", "--seeds", "12",
                             "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and proc.poll() is None:
            if partial.exists() and partial.read_text(encoding="utf-8").count("\n") >= 1:
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert "Traceback" not in err and "KeyboardInterrupt" not in err and "CancelledError" not in err
    assert proc.returncode == 130 and err.splitlines()[-1] == "error: interrupted"
    kept = [json.loads(line) for line in partial.read_text(encoding="utf-8").splitlines()]
    assert kept and f"kept {len(kept)} finished run(s) in {partial}" in err and not out.exists()


@pytest.mark.parametrize("command", [[], ["solve"], ["branches"], ["scenarios"], ["export"], ["batch"],
                                     ["reproduce"], ["bench"]])
def test_help_shows_flags_as_flags(command, capsys):
    # a flag takes no value: --help must not print <bool> beside one (not even beside --help)
    assert main([*command, "--help"]) == 0
    out = capsys.readouterr().out
    assert "--help" in out and "<bool>" not in out


def test_the_console_script_loads_numba_without_scipy_linalg_and_scipy_stays_whole():
    """The console script's start (:func:`cgaplan.cli.entry.numba_without_scipy_blas`): numba's
    array kernels load without importing scipy.linalg, a kernel then runs, and scipy.linalg (with
    its BLAS, which numba's ``np.dot`` needs) imports as ever afterwards."""
    pytest.importorskip("scipy")
    code = """
import sys
import numba, numpy as np
from cgaplan.cli.entry import numba_without_scipy_blas
numba_without_scipy_blas()
assert "numba.np.arraymath" in sys.modules
assert "scipy.linalg" not in sys.modules, "scipy.linalg imported"
assert "scipy.linalg.cython_blas" not in sys.modules  # no 'absent' marker left behind
from cgaplan.cga.operators import knot_gap
from cgaplan.cga.breed import extend_branch
kids = np.zeros((1, 2, 5))
extend_branch(kids, np.ones((1, 5)), np.array([0]), np.array([0.5]))
import scipy.linalg.cython_blas
dot = numba.njit(lambda a, b: np.dot(a, b))
assert dot(np.ones((3, 3)), np.ones(3)).tolist() == [3.0, 3.0, 3.0]
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "ok"
