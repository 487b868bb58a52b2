"""Inputs that cannot hang, exhaust memory or end in a traceback (issue 19, "Hangs and memory",
"Tracebacks", "Smaller"): bounded file reading, finite goal-path CSVs, tools MuJoCo can build
(``check`` compiles the scene), bounded nesting and integer sizes, an invalid ``MUJOCO_GL``,
planner settings that keep an episode within its budgets, ``--set`` tables merged, sweep
variants with one label each."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from apf_mj.cli import _parse_overrides, main
from apf_mj.errors import ApfMjError, ScenarioError
from apf_mj.paths import MAX_CSV_FIELDS, MAX_CSV_LINE, MAX_WAYPOINTS, Path3
from apf_mj.readers.inputs import MAX_INPUT_BYTES, read_input_bytes
from apf_mj.robots import Tool
from apf_mj.scenario import (
    MAX_NESTING,
    SCENARIO_DIR,
    apply_overrides,
    load_scenario,
    nesting_depth,
    read_toml,
)
from apf_mj.settings import MAX_SEARCH_TIME, PLANNER_BOUNDS, PlannerSettings
from apf_mj.sweep import load_sweep

SPHERE = (SCENARIO_DIR / "paper_sphere.toml").read_text()
HEADER = 'name = "g"\n[start]\nq = [0, -1.5, 1.5, 0, 1.5, 0]\n'


def _cli(argv, capsys) -> tuple[int, str]:
    """Run the CLI in this process: exit code and stderr; a 2 is one ``apf-mj: error:`` line."""
    code = main(argv)
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.strip()]
    if code == 2:
        assert len(lines) == 1 and lines[0].startswith("apf-mj: error: "), err
    assert "Traceback" not in err
    return code, err


def _goal_path_scenario(tmp_path: Path, csv: str) -> Path:
    """A scenario whose goal follows the CSV ``csv`` (a TOML basic string, escapes allowed)."""
    f = tmp_path / "g.toml"
    f.write_text(HEADER + f'[goal_path]\ncsv = "{csv}"\n')
    return f


def _check_refuses(capsys, path: Path, *words: str) -> str:
    code, err = _cli(["check", str(path)], capsys)
    assert code == 2, err
    for w in words:
        assert w in err, err
    return err


# ---------------------------------------------------------------------------------------------
# 1. Bounded reading: regular files only, a size bound, a row and field bound for CSVs
def test_read_input_bytes_refuses_what_is_not_a_regular_file(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)  # reading it would block forever: refused at once
    for path, kind in ((fifo, "FIFO"), (Path("/dev/zero"), "device"), (tmp_path, "folder")):
        with pytest.raises(ScenarioError, match=f"a regular file, not .*{kind}") as info:
            read_input_bytes(path, key="k")
        assert "key 'k'" in str(info.value) and "\n" not in str(info.value)


def test_read_input_bytes_bounds_the_size_before_reading(tmp_path):
    f = tmp_path / "big.csv"
    with open(f, "wb") as fh:  # sparse: 64 MiB + 1 without writing them
        fh.truncate(MAX_INPUT_BYTES + 1)
    with pytest.raises(ScenarioError, match=f"at most {MAX_INPUT_BYTES} bytes"):
        read_input_bytes(f)
    small = tmp_path / "s.txt"
    small.write_bytes(b"x" * 11)
    with pytest.raises(ScenarioError, match="at most 10 bytes"):
        read_input_bytes(small, limit=10)
    assert read_input_bytes(small, limit=11) == b"x" * 11
    with pytest.raises(ScenarioError, match="readable file"):
        read_input_bytes(tmp_path / "missing")


def test_a_path_with_a_nul_byte_is_one_line_naming_the_key(tmp_path, capsys):
    f = _goal_path_scenario(tmp_path, "a\\u0000b.csv")
    err = _check_refuses(capsys, f, str(f), "'goal_path.csv'", "NUL")
    assert "\0" not in err
    with pytest.raises(ScenarioError, match="NUL"):
        read_input_bytes("a\0b.csv", key="goal_path.csv")
    with pytest.raises(ScenarioError, match="NUL"):
        load_scenario("a\0b.toml")


@pytest.mark.parametrize("target", ["/dev/zero", "fifo", "folder"])
def test_a_goal_path_csv_that_is_not_a_regular_file_is_refused_at_once(tmp_path, capsys, target):
    if target == "fifo":
        os.mkfifo(tmp_path / "fifo")
        target = str(tmp_path / "fifo")
    elif target == "folder":
        (tmp_path / "folder").mkdir()
        target = str(tmp_path / "folder")
    f = _goal_path_scenario(tmp_path, target)
    _check_refuses(capsys, f, target, "'goal_path.csv'", "a regular CSV file")


def test_scenario_files_that_are_not_regular_files_are_refused(tmp_path, capsys):
    os.mkfifo(tmp_path / "s.toml")
    _check_refuses(capsys, tmp_path / "s.toml", "a regular file, not a FIFO")
    _check_refuses(capsys, Path("/dev/zero"), "a regular file, not a device")
    with pytest.raises(ScenarioError, match="not a FIFO"):
        read_toml(tmp_path / "s.toml")


def test_a_goal_path_csv_has_bounded_lines_fields_and_rows(tmp_path):
    wide = tmp_path / "wide.csv"
    wide.write_text("t,x,y,z\n" + ",".join(["0"] * (MAX_CSV_FIELDS + 1)) + "\n")
    with pytest.raises(ScenarioError, match=f"at most {MAX_CSV_FIELDS} fields"):
        Path3.from_csv(wide)
    long = tmp_path / "long.csv"
    long.write_text("t,x,y,z\n0,0,0," + "0" * MAX_CSV_LINE + "\n")
    with pytest.raises(ScenarioError, match=f"at most {MAX_CSV_LINE} characters"):
        Path3.from_csv(long)
    no_newline = tmp_path / "nonl.csv"
    no_newline.write_bytes(b"t,x,y,z\n" + b"1" * (2 * MAX_CSV_LINE))
    with pytest.raises(ScenarioError, match="characters"):
        Path3.from_csv(no_newline)
    rows = tmp_path / "rows.csv"
    rows.write_text(
        "t,x,y,z\n" + "".join(f"{i * 1e-3},0.4,0.1,0.3\n" for i in range(MAX_WAYPOINTS + 1))
    )
    with pytest.raises(ScenarioError, match=f"at most {MAX_WAYPOINTS} rows"):
        Path3.from_csv(rows)
    twice = tmp_path / "twice.csv"
    twice.write_text("t,x,y,z,z\n0,0.4,0.1,0.3,0.2\n")
    with pytest.raises(ScenarioError, match="'z' twice"):
        Path3.from_csv(twice)


def test_a_good_csv_still_reads_with_a_bom_crlf_and_extra_columns(tmp_path):
    f = tmp_path / "p.csv"
    f.write_bytes(
        "\ufefft,x,y,z,qw,qx,qy,qz,note\r\n0,0.4,0.1,0.3,1,0,0,0,a\r\n\r\n1,0.5,0.1,0.3,0,1,0,0,b\r\n".encode()
    )
    p = Path3.from_csv(f)
    assert len(p) == 2 and p.oriented and np.allclose(p.quats[1], [0, 1, 0, 0])


# ---------------------------------------------------------------------------------------------
# 2. Goal-path CSV values: finite, and quaternions bounded as a waypoint table's
@pytest.mark.parametrize(
    "row, column",
    [
        ("0,0.4,0.1,0.3,nan,0,0,0", "qw"),
        ("0,0.4,0.1,0.3,1,inf,0,0", "qx"),
        ("0,0.4,0.1,0.3,1e308,1e308,0,0", "quat"),
        ("0,0.4,0.1,0.3,1,0,0,-inf", "qz"),
        ("0,nan,0.1,0.3,1,0,0,0", "x"),
        ("inf,0.4,0.1,0.3,1,0,0,0", "t"),
    ],
)
def test_non_finite_csv_values_are_refused_by_check(tmp_path, capsys, row, column):
    (tmp_path / "p.csv").write_text("t,x,y,z,qw,qx,qy,qz\n" + row + "\n")
    f = _goal_path_scenario(tmp_path, "p.csv")
    _check_refuses(capsys, f, str(tmp_path / "p.csv"), "goal_path.csv line 2", column)


def test_a_quaternion_of_huge_components_never_becomes_nan():
    from apf_mj.paths import _quat

    q = _quat(np.array([1e308, 1e308, 0.0, 0.0]), "k", None)
    assert np.all(np.isfinite(q)) and np.isclose(np.linalg.norm(q), 1.0)


# ---------------------------------------------------------------------------------------------
# 3. A tool MuJoCo can build; check compiles the scene
@pytest.mark.parametrize("key", ["length", "radius"])
def test_a_tool_too_small_to_compile_is_refused_by_check(tmp_path, capsys, key):
    tool = {"length": 0.1, "radius": 0.02, key: 1e-7}
    f = tmp_path / "t.toml"
    f.write_text(SPHERE + f"\n[tool]\nlength = {tool['length']}\nradius = {tool['radius']}\n")
    _check_refuses(capsys, f, str(f), f"'tool.{key}'", "[0.0001, 2]")
    with pytest.raises(ValueError, match=f"tool.{key}"):
        Tool(**tool)


def test_the_smallest_tool_compiles_and_runs(tmp_path, capsys):
    import apf_mj

    f = tmp_path / "t.toml"
    f.write_text(SPHERE + "\n[tool]\nlength = 1e-4\nradius = 1e-4\n")
    assert _cli(["check", str(f)], capsys)[0] == 0
    sc = load_scenario(f, {"planner.max_steps": 5})
    r, _ = apf_mj.run_episode(sc)
    assert r.steps >= 1


def test_a_scene_mujoco_cannot_compile_is_one_scenario_error():
    from apf_mj.scene import build_scene

    tool = Tool(0.1, 0.02)
    object.__setattr__(tool, "length", 1e-7)  # past the bounds, as a future field might be
    sc = replace(load_scenario("paper_sphere"), tool=tool)
    with pytest.raises(ScenarioError, match=r"key '\(scene\)'.*MuJoCo can compile") as info:
        build_scene(sc)
    assert "\n" not in str(info.value)


def test_check_compiles_the_scene(monkeypatch, capsys):
    import apf_mj.scene

    def refuse(scenario, **kw):
        raise ScenarioError(scenario.path, "(scene)", "a scene MuJoCo can compile")

    monkeypatch.setattr(apf_mj.scene, "build_scene", refuse)
    for name in ("paper_sphere", "sweep_sphere"):
        code, err = _cli(["check", name], capsys)
        assert code == 2 and "(scene)" in err


# ---------------------------------------------------------------------------------------------
# 4. Nesting depth, files and --set
def test_a_dotted_key_20000_levels_deep_is_one_line(tmp_path, capsys):
    f = tmp_path / "deep.toml"
    f.write_text('name = "x"\n' + ".".join(["a"] * 20_000) + " = 1\n")
    _check_refuses(capsys, f, str(f), f"nested at most {MAX_NESTING} deep")


def test_overrides_nested_too_deep_are_one_line():
    deep_key = ".".join(["planner"] + ["a"] * 20_000)
    with pytest.raises(ScenarioError, match=f"at most {MAX_NESTING} deep"):
        load_scenario("paper_sphere", {deep_key: 1})
    value: object = 1
    for _ in range(40):
        value = [value]
    with pytest.raises(ScenarioError, match=f"at most {MAX_NESTING} deep"):
        load_scenario("paper_sphere", {"planner.k_rep": value})
    with pytest.raises(ScenarioError, match="nested at most"):
        apply_overrides({"a": value}, {})
    assert nesting_depth({"a": [1, {"b": 2}]}) == 3 and nesting_depth(5) == 0


def test_set_values_nested_too_deep_are_one_line(capsys):
    deep = "[" * 40 + "]" * 40
    code, err = _cli(["run", "paper_sphere", "--kinematic", "--set", f"planner={deep}"], capsys)
    assert code == 2 and "nested at most" in err
    code, err = _cli(["run", "paper_sphere", "--set", "planner.k_rep=" + "[" * 5000], capsys)
    assert code == 2 and "--set planner.k_rep" in err


# ---------------------------------------------------------------------------------------------
# 5. Integers of over 4300 digits
def test_a_huge_integer_in_a_file_is_one_line(tmp_path, capsys):
    f = tmp_path / "big.toml"
    f.write_text(SPHERE.replace("[planner]", "[planner]\nmax_steps = " + "1" * 5000))
    _check_refuses(capsys, f, str(f), "digits")


def test_a_huge_integer_in_set_is_one_line_naming_the_option(capsys):
    argv = ["run", "paper_sphere", "--kinematic", "--set", "planner.max_steps=" + "1" * 5000]
    code, err = _cli(argv, capsys)
    assert code == 2 and "--set planner.max_steps" in err and "digits" in err
    with pytest.raises(ApfMjError, match="--set planner.max_steps"):
        _parse_overrides(["planner.max_steps=" + "9" * 4400])


# ---------------------------------------------------------------------------------------------
# 6. An invalid MUJOCO_GL
def _apf_mj(*argv: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "bogus"}
    return subprocess.run(
        [sys.executable, "-m", "apf_mj", *argv],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=300,
    )


@pytest.mark.slow  # a system test: five apf-mj commands in subprocesses
def test_an_invalid_mujoco_gl_stops_only_the_commands_that_render(tmp_path):
    for argv in (["--version"], ["list"], ["check", "paper_sphere"]):
        done = _apf_mj(*argv, cwd=tmp_path)
        assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    for argv in (
        ["render", "paper_sphere", "--out", str(tmp_path / "v")],
        ["run", "paper_sphere", "--kinematic", "--video", str(tmp_path / "v.mp4")],
    ):
        done = _apf_mj(*argv, cwd=tmp_path)
        lines = [x for x in done.stderr.splitlines() if x.strip()]
        assert done.returncode == 2 and len(lines) == 1, done.stderr
        assert lines[0].startswith("apf-mj: error: MUJOCO_GL='bogus'"), done.stderr
    assert not (tmp_path / "v").exists() and not (tmp_path / "v.mp4").exists()


def test_an_invalid_mujoco_gl_still_runs_an_episode(tmp_path):
    done = _apf_mj("run", "paper_sphere", "--kinematic", "--json", cwd=tmp_path)
    assert done.returncode == 0 and '"outcome": "reached"' in done.stdout, done.stderr


# ---------------------------------------------------------------------------------------------
# 7. Planner settings that keep an episode within its budgets
@pytest.mark.parametrize(
    "key, value",
    [
        ("ompl_velocity_scale", 1e-6),
        ("ompl_velocity_scale", 1e-300),
        ("ompl_acceleration", 1e-300),
        ("ompl_jerk", 1e-300),
        ("guided_waypoint_spacing", 1e-9),
    ],
)
def test_runaway_planner_settings_are_refused_at_load(key, value):
    with pytest.raises(ScenarioError, match=f"planner.{key}") as info:
        load_scenario("paper_sphere", {f"planner.{key}": value})
    assert "\n" not in str(info.value)


def test_the_bounds_and_the_checks_agree_on_every_end():
    for name, (lo, hi, open_lo) in PLANNER_BOUNDS.items():
        ends = [hi] if open_lo else [lo, hi]
        for v in ends:
            v = type(getattr(PlannerSettings(), name))(v)
            if name == "guided_max_queries":  # with ompl_budget's default (3 s) within 1 h
                assert v * PlannerSettings().ompl_budget <= MAX_SEARCH_TIME
            PlannerSettings(**{name: v})  # no ValueError
    assert PlannerSettings(guided_max_queries=0).guided_max_queries == 0
    load_scenario("paper_sphere", {"planner.guided_max_queries": 0})


def test_the_oracle_search_per_episode_is_bounded():
    with pytest.raises(ValueError, match="ompl_budget \\* guided_max_queries"):
        PlannerSettings(ompl_budget=600.0, guided_max_queries=1000)
    with pytest.raises(ScenarioError, match="planner.guided_max_queries"):
        load_scenario(
            "paper_sphere", {"planner.ompl_budget": 600.0, "planner.guided_max_queries": 7}
        )


def test_a_timed_path_is_sampled_for_at_most_max_ticks():
    pytest.importorskip("ruckig")
    from apf_mj.global_planning.trajectory import time_parameterise

    path = np.array([[0.0] * 6, [12.0] * 6])
    timed = time_parameterise(path, 0.01, 0.01, 0.01, 0.008, max_ticks=1000)
    assert timed.q.shape == (1000, 6) and timed.duration > 1000 * 0.008
    full = time_parameterise(path, 1.0, 2.0, 20.0, 0.008, max_ticks=10**6)
    assert np.array_equal(full.q[-1], path[-1])


def test_guided_waypoints_are_capped():
    from apf_mj.planners.guided import MAX_GUIDED_WAYPOINTS, waypoints

    path = np.array([[0.0] * 7, [30.0] * 7, [0.0] * 7])
    w = waypoints(path, 1e-9)
    assert len(w) <= MAX_GUIDED_WAYPOINTS + 1 and np.array_equal(w[-1], path[-1])
    w = waypoints(path, 0.1)
    assert np.all(np.linalg.norm(np.diff(w, axis=0), axis=1) <= 0.1 + 1e-12)


@pytest.mark.parametrize(
    "key",
    ["ompl_velocity_scale", "ompl_acceleration", "ompl_jerk", "guided_waypoint_spacing", "q0"],
)
def test_the_slowest_settings_run_an_episode(key):
    pytest.importorskip("ompl")
    pytest.importorskip("ruckig")
    import apf_mj

    algorithm = "apf-guided" if key.startswith("guided") or key == "q0" else "ompl"
    over = {"planner.algorithm": algorithm, "planner.max_steps": 300}
    if key == "q0":  # no oracle query at all: the paper's APF with its escape
        over["planner.guided_max_queries"] = 0
    else:
        over[f"planner.{key}"] = PLANNER_BOUNDS[key][0]
    r, _ = apf_mj.run_episode(load_scenario("paper_gantry", over), mode="kinematic")
    assert r.outcome in ("reached", "step_budget", "local_minimum"), r


# ---------------------------------------------------------------------------------------------
# 8. --set tables are merged into the file's
def test_a_set_table_is_merged_into_the_files_table():
    over = _parse_overrides(["planner={k_rep=0.01}"])
    sc = load_scenario("paper_sphere", over)
    assert sc.planner.k_rep == 0.01
    assert sc.planner.self_collision is False  # the file's [planner] key is kept
    merged = apply_overrides({"a": {"b": {"c": 1, "d": 2}}}, {"a": {"b": {"c": 3}}})
    assert merged == {"a": {"b": {"c": 3, "d": 2}}}
    assert apply_overrides({"a": [1]}, {"a": {"x": 1}}) == {"a": {"x": 1}}  # no table: replaced
    # a pose table is a new pose, whole (its keys are alternatives of one another)
    sc = load_scenario(
        "paper_sphere", {"goal": {"position": [0.5, 0.1, 0.4], "quat": [1, 0, 0, 0]}}
    )
    assert sc.goal_q is None and sc.goal.position == (0.5, 0.1, 0.4)


# ---------------------------------------------------------------------------------------------
# 9. Sweep variants with one label each
@pytest.mark.parametrize(
    "variants, key",
    [
        ("[variants]\nk_rep = [0.01, 0.01]\n", "variants"),
        (
            "[[variant]]\nescape = true\n[[variant]]\nk_rep = 0.01\n[[variant]]\nescape = true\n",
            "variant[2]",
        ),
        ("[[variant]]\n[[variant]]\n", "variant[1]"),
    ],
)
def test_sweep_variants_with_one_label_are_refused(tmp_path, capsys, variants, key):
    f = tmp_path / "s.toml"
    f.write_text(
        f'name = "s"\nbase = "{SCENARIO_DIR / "paper_sphere.toml"}"\nepisodes = 2\nseed = 1\n'
        + variants
    )
    with pytest.raises(ScenarioError, match="repeats variant") as info:
        load_sweep(f)
    assert f"key '{key}'" in str(info.value) and str(f) in str(info.value)
    _check_refuses(capsys, f, str(f), f"'{key}'")
