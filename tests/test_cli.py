"""The command-line contract: exit statuses, JSON keys, and one-line errors for bad input."""

import json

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


@pytest.mark.parametrize("text, name, expected", [
    ("robot: [unclosed", "s.yaml", "scenario: cannot parse s.yaml"),
    ("{\"robot\": ", "s.json", "scenario: cannot parse s.json"),
    ("robot = ", "s.toml", "scenario: cannot parse s.toml"),
    ("- 1\n- 2\n", "s.yaml", "scenario: the file must hold a mapping"),
    ("x", "s.txt", "is neither a built-in name nor"),
])
def test_unparseable_files(tmp_path, capsys, text, name, expected):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    rc, _, err = run(capsys, "solve", str(p))
    assert rc == 2 and expected in err and len(err.strip().splitlines()) == 1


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
    assert lines[0] == "knot,t_index,joint1_rad,joint2_rad" and len(lines) == 21


def test_unreachable_path_exits_1_and_still_writes_json(tmp_path, capsys):
    data = with_change(["path", "points"], [[1.5, 0.0], [1.5, 0.4]])
    data["cga"] = {"max_generations": 30}
    j = tmp_path / "r.json"
    rc, out, _ = run(capsys, "solve", write(tmp_path, data), "--json", str(j))
    assert rc == 1 and "FAILED" in out
    assert json.loads(j.read_text())["success"] is False


def test_json_to_stdout_keeps_stdout_parseable(capsys):
    rc, out, err = run(capsys, "solve", "2r-path2", "--json", "-", "--max-generations", "5", "--no-polish")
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
    assert c.read_text().splitlines()[0].startswith("knot,t_s,")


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
    assert rc == 2 and "robot: closed-form branches are built in only" in err


def test_exported_builtin_is_editable_data():
    data = export_data("2r-path1")
    assert data["robot"]["links"][0] == {"alpha": 0.0, "a": 0.5, "d": 0.0, "limits": [-180.0, 180.0]}
