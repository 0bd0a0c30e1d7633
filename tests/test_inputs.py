"""Bad input at the library level: document loading, size caps, CSV errors, output-path checks."""

import doctest
import os
import re
import time

import numpy as np
import pytest

from cgaplan import scenario as S
from cgaplan.model import paths
from cgaplan.model.paths import read_csv_points, short_echo
from cgaplan.outputs import io
from cgaplan.outputs.io import OutputPathError, atomic_write_bytes, check_output_dir, check_output_file
from cgaplan.scenario import ScenarioError, check_size, nonfinite_path, parse_scenario, read_data, run_bytes


@pytest.mark.parametrize("module", [S, paths, io])
def test_doctests(module):
    assert doctest.testmod(module).failed == 0


def load(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return read_data(p)


# --- documents ---------------------------------------------------------------------

DEEP = 100_000


# (the 100 000-deep YAML flow document, slow to scan, is tests/test_cli.py's)
@pytest.mark.parametrize("name, text", [
    ("d.json", '{"a": ' + "[" * DEEP + "]" * DEEP + "}"),
    ("d.toml", "a = " + "[" * DEEP + "]" * DEEP),
    ("block.yaml", "a:\n" + "".join("  " * i + "-\n" for i in range(1, 3000))),
])
def test_very_deep_documents_are_one_error(tmp_path, name, text):
    with pytest.raises(ScenarioError, match=f"scenario: cannot parse {name}: nested deeper than"):
        load(tmp_path, name, text)


def test_moderately_deep_document_is_refused_after_parsing(tmp_path):
    data = load(tmp_path, "d.json", '{"a": ' + "[" * 100 + "]" * 100 + "}")
    with pytest.raises(ScenarioError, match="scenario: nested deeper than 64 levels"):
        parse_scenario(data)


@pytest.mark.parametrize("name, text, key", [
    ("s.yaml", "name: a\nrobot: planar-2r\nrobot: puma560\n", "'robot' (line 3)"),
    ("s.yaml", "path: {samples: 3, samples: 4}\n", "'samples' (line 1)"),
    ("s.json", '{"name": "a", "robot": "planar-2r", "robot": "puma560"}', "'robot'"),
    ("s.json", '{"path": {"csv": "a.csv", "csv": "b.csv"}}', "'csv'"),
])
def test_duplicate_keys_are_refused(tmp_path, name, text, key):
    with pytest.raises(ScenarioError, match=re.escape(f"cannot parse {name}: duplicate key {key}")):
        load(tmp_path, name, text)


def test_toml_refuses_duplicate_keys_itself(tmp_path):
    with pytest.raises(ScenarioError, match=r"cannot parse s.toml: Cannot overwrite a value \(at line 2"):
        load(tmp_path, "s.toml", 'robot = "planar-2r"\nrobot = "puma560"\n')


def test_yaml_merge_keys_may_be_overridden(tmp_path):
    # '<<' then an explicit key is YAML's way of overriding, not a duplicate
    data = load(tmp_path, "s.yaml", "base: &b {a: 1, b: 2}\nx:\n  <<: *b\n  a: 3\n")
    assert data["x"] == {"a": 3, "b": 2}


def test_yaml_tags_never_build_objects(tmp_path):
    marker = tmp_path / "ran"
    with pytest.raises(ScenarioError, match="could not determine a constructor for the tag"):
        load(tmp_path, "s.yaml", f"name: !!python/object/apply:os.system ['touch {marker}']\n")
    assert not marker.exists()


def test_billion_laughs_is_refused_fast(tmp_path):
    # nine levels of nine aliases: 9^9 = 387 420 489 strings once expanded
    text = "a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi"))
    t0 = time.perf_counter()
    data = load(tmp_path, "s.yaml", text)
    with pytest.raises(ScenarioError, match="scenario: more than 1000000 values"):
        parse_scenario(data)
    assert time.perf_counter() - t0 < 2.0


def test_aliases_stacked_deep_are_refused(tmp_path):
    # each anchor is 30 levels deep, but each nests the one before: 41 x 31 levels once expanded
    text = "a0: &a0 " + "[" * 30 + "x" + "]" * 30 + "\n" + "".join(
        f"a{i}: &a{i} " + "[" * 30 + f"*a{i - 1}" + "]" * 30 + "\n" for i in range(1, 41))
    data = load(tmp_path, "s.yaml", text)
    with pytest.raises(ScenarioError, match="scenario: nested deeper than 64 levels"):
        parse_scenario(data)


def test_values_inside_tuples_are_counted():
    # YAML's !!pairs builds tuples: they are walked like lists
    deep = [1]
    for _ in range(70):
        deep = [deep]
    check_size({"pairs": [("a", [1, 2])] * 10})
    with pytest.raises(ScenarioError, match="nested deeper"):
        check_size({"pairs": [("a", deep)]})


def test_a_self_referencing_yaml_document_is_refused(tmp_path):
    data = load(tmp_path, "s.yaml", "a: &a [*a]\n")
    with pytest.raises(ScenarioError, match="nested deeper than"):
        check_size(data)


def test_check_size_counts_shared_values_at_each_use():
    leaf = list(range(99))  # a list of 99 values: 100 with itself
    check_size({"a": [leaf] * 9_999})  # 1 + 1 + 9 999 * 100 = 999 902 values
    with pytest.raises(ScenarioError, match="more than 1000000 values"):
        check_size({"a": [leaf] * 10_000})  # 1 000 002


def test_nonfinite_path_finds_nested_values():
    assert nonfinite_path({"a": [1.0, {"b": (2.0, float("nan"))}]}) == ["a", "1", "b", "1"]
    assert nonfinite_path({"a": [1, "inf", True, None]}) is None


# --- sizes -----------------------------------------------------------------------------

def test_run_bytes_by_hand():
    # 2 individuals, 1 joint, 10 knots: 8 bytes * 2 * 10 * (5 * 1 + 6) = 1760
    assert run_bytes(2, 1, 10) == 1760
    assert run_bytes(10**400, 3, 100) > S.MAX_RUN_BYTES  # no overflow for absurd counts


def test_run_bytes_bounds_a_measured_run():
    """The estimate is above the peak traced by tracemalloc for a real run (the kernel's own
    small tile buffers aside)."""
    import tracemalloc

    from cgaplan.planner.plan import solve

    sc, _ = S.load_scenario("puma-path1")
    problem = sc.compile()
    config = sc.config("default", population=200, max_generations=3, early_stop=False, polish={"enabled": False})
    solve(problem, config, seed=0)  # kernels compiled outside the trace
    tracemalloc.start()
    try:
        solve(problem, config, seed=0)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    estimate = run_bytes(200, problem.n_joints, problem.n_knots)
    assert peak < estimate < 3 * peak


def scenario(**path):
    return {"robot": "planar-2r", "task": ["x", "y"], "path": {"points": [[0.3, 0.2], [0.4, 0.3]], **path}}


def test_the_knot_count_is_blamed_even_for_a_small_population():
    data = scenario(samples=10**8) | {"cga": {"population": 8}}
    with pytest.raises(ScenarioError, match=r"^path.samples: a run of 8 individuals x 2 joints x 100000000 knots"):
        parse_scenario(data)


def test_a_large_population_is_blamed_on_the_population():
    sc = parse_scenario(scenario(samples=100) | {"cga": {"population": 10**7}})  # the knots are fine
    with pytest.raises(ScenarioError, match=r"^cga.population: a run of 10000000 individuals"):
        S.check_run_size(sc.compile(), sc.config())
    with pytest.raises(ScenarioError, match=r"^--population: "):
        S.check_run_size(sc.compile(), sc.config(population=10**7), "--population")


def test_knots_from_rate_are_checked_before_conversion():
    with pytest.raises(ScenarioError, match="path.duration_s: duration_s [*] update_rate_hz is too large"):
        parse_scenario(scenario(duration_s=1e300, update_rate_hz=1e300))
    with pytest.raises(ScenarioError, match="path.duration_s: a run of .* x 1e[+]12 knots"):
        parse_scenario(scenario(duration_s=1e6, update_rate_hz=1e6))


def test_a_long_csv_path_is_checked_when_read(tmp_path):
    (tmp_path / "p.csv").write_text("0.3,0.2\n" * 300_000)
    sc = parse_scenario({"robot": "planar-2r", "task": ["x", "y"], "path": {"csv": "p.csv"},
                         "cga": {"population": 2000}})
    with pytest.raises(ScenarioError, match="^path.csv: a run of 300 individuals x 2 joints x 300000 knots"):
        sc.compile(tmp_path)


def test_every_seed_case_is_far_below_the_caps():
    for name in S.BUILTIN_SCENARIOS:
        sc, _ = S.load_scenario(name)
        for preset in ("paper", "default"):
            S.check_run_size(sc.compile(), sc.config(preset))


# --- CSV -------------------------------------------------------------------------------

def test_csv_error_names_file_and_line_and_echoes_little(tmp_path):
    f = tmp_path / "p.csv"
    secret = "root:$6$" + "x" * 200
    f.write_text(f"x,y\n0.3,0.2\n0.4,{secret},0.1\n")
    with pytest.raises(ValueError) as exc:
        read_csv_points(f)
    msg = str(exc.value)
    assert msg.startswith(f"{str(f)!r} line 3: not a number: ")
    assert secret not in msg and len(msg) < len(str(f)) + 80


def test_csv_header_is_allowed_only_first(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("x,y\n0.3,0.2\n0.4,0.3\n")
    np.testing.assert_array_equal(read_csv_points(f), [[0.3, 0.2], [0.4, 0.3]])
    f.write_text("0.3,0.2\nx,y\n")
    with pytest.raises(ValueError, match="line 2: not a number: 'x'"):
        read_csv_points(f)


def test_csv_rows_of_different_lengths_name_both_lines(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("# seam\n0.3,0.2\n0.4,0.3,0.0\n")
    with pytest.raises(ValueError, match="line 3: 3 values, but line 2 has 2"):
        read_csv_points(f)


def test_csv_that_is_not_text(tmp_path):
    f = tmp_path / "p.csv"
    f.write_bytes(b"0.3,0.2\n\xff\xfe\x00\x01\n")
    with pytest.raises(ValueError, match="is not UTF-8 text"):
        read_csv_points(f)


def test_short_echo():
    assert short_echo("abc") == "abc"
    assert short_echo("a\tb\x00" + "c" * 60) == "a?b?" + "c" * 36 + "..."


# --- output paths ----------------------------------------------------------------------

def test_output_file_checks(tmp_path):
    plain = tmp_path / "plain"
    plain.write_text("x")
    check_output_file("--json", tmp_path / "new" / "deeper" / "r.json")  # folders are made later
    check_output_file("--json", plain)  # replaced whole
    for path, msg in [("", "--json: the path is empty"),
                      (tmp_path, "is a folder, not a file"),
                      (plain / "r.json", "cannot write below .*plain': it is not a folder"),
                      (plain / "a" / "r.json", "cannot write below .*plain': it is not a folder")]:
        with pytest.raises(OutputPathError, match=msg):
            check_output_file("--json", path)
    assert not (tmp_path / "new").exists()  # checking made nothing
    assert sorted(os.listdir(tmp_path)) == ["plain"]


@pytest.mark.skipif(not os.path.exists("/dev/null"), reason="needs /dev/null")
def test_a_device_is_not_replaced():
    with pytest.raises(OutputPathError, match="is not a regular file"):
        check_output_file("--csv", "/dev/null")


def test_output_dir_checks(tmp_path):
    plain = tmp_path / "plain"
    plain.write_text("x")
    check_output_dir("--plots", tmp_path)
    check_output_dir("--plots", tmp_path / "a" / "b")
    for path, msg in [("", "the path is empty"), (plain, "exists and is not a folder"),
                      (plain / "figs", "it is not a folder")]:
        with pytest.raises(OutputPathError, match=msg):
            check_output_dir("--plots", path)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes in read-only folders")
def test_read_only_folder_by_permission(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o555)
    with pytest.raises(OutputPathError, match="cannot write in .*ro'"):
        check_output_file("--json", ro / "r.json")


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")
def test_read_only_folder_even_for_root():
    # /proc takes no new files, whoever asks: the probe sees what os.access would not
    with pytest.raises(OutputPathError, match="--report: cannot write in '/proc/self'"):
        check_output_file("--report", "/proc/self/r.html")


def test_atomic_write_syncs_before_the_rename(tmp_path, monkeypatch):
    events = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(os, "fsync", lambda fd: (events.append("fsync"), real_fsync(fd))[1])
    monkeypatch.setattr(os, "replace", lambda a, b: (events.append("replace"), real_replace(a, b))[1])
    atomic_write_bytes(tmp_path / "f.bin", b"data")
    assert events == ["fsync", "replace"] and (tmp_path / "f.bin").read_bytes() == b"data"
