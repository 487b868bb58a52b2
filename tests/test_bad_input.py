"""Bad input gets one clean error line (exit code 2), never a traceback, a hang or a runaway
allocation; what `apf-mj check` accepts, `apf-mj run` can use."""

from __future__ import annotations

import copy
import io
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import apf_mj.episode as episode_mod
import apf_mj.episode.observers as observers_mod
from apf_mj.clearance import CapsuleSamples
from apf_mj.cli import main
from apf_mj.errors import ApfMjError, ScenarioError
from apf_mj.kinematics import Kinematics
from apf_mj.obstacles import Gantry, Sphere
from apf_mj.render import MAX_FRAMES, RenderError, VideoSettings, frame_ticks
from apf_mj.robots.mjcf import JOINT_NAMES, JOINT_RANGES
from apf_mj.runs import _child
from apf_mj.scenario import (
    MAX_EXPRESSION_DEPTH,
    SCENARIO_DIR,
    load_scenario,
    parse_angle,
    read_toml,
    scenario_from_dict,
)
from apf_mj.scene import build_scene
from apf_mj.settings import (
    PLANNER_BOUNDS,
    SIMULATION_BOUNDS,
    PlannerSettings,
    SimulationSettings,
)

SPHERE = read_toml(SCENARIO_DIR / "paper_sphere.toml")
GANTRY = read_toml(SCENARIO_DIR / "paper_gantry.toml")
EXPERIMENT3 = read_toml(SCENARIO_DIR / "paper_experiment3.toml")


def _with(doc: dict, **keys) -> dict:
    """A copy of doc with dotted keys set: _with(SPHERE, **{"planner.k_rep": 0})."""
    doc = copy.deepcopy(doc)
    for key, value in keys.items():
        node = doc
        *parents, last = key.split(".")
        for p in parents:
            node = node[int(p)] if isinstance(node, list) else node.setdefault(p, {})
        node[int(last) if isinstance(node, list) else last] = value
    return doc


def _rejects(doc: dict, key: str, *words: str) -> str:
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(doc, "s.toml")
    msg = str(info.value)
    assert f"key '{key}'" in msg, msg
    for w in words:
        assert w in msg, msg
    assert "\n" not in msg and len(msg) < 600, msg
    return msg


# ---------------------------------------------------------------------------------------------
# 1. Angle expressions
@pytest.mark.parametrize(
    "text",
    [
        "(-1)**0.5",  # complex
        "-" * 3000 + "1",  # RecursionError before
        "+".join(["pi"] * 5000),  # long
        "-" * (MAX_EXPRESSION_DEPTH + 2) + "1",  # short but deep
        "9**9**9**9",  # OverflowError
        "1e308*10",  # inf
        "10**400",  # too large for a float
    ],
)
def test_parse_angle_rejects_every_bad_expression_with_value_error(text):
    with pytest.raises(ValueError) as info:
        parse_angle(text)
    assert len(str(info.value)) < 300


def test_parse_angle_still_reads_the_papers_expressions():
    assert parse_angle("-pi/1.7") == pytest.approx(-math.pi / 1.7)
    assert parse_angle("4*pi/3 + 0.3") == pytest.approx(4 * math.pi / 3 + 0.3)
    assert parse_angle("--1") == 1.0
    assert parse_angle("2**-3") == 0.125
    assert parse_angle("(" * 40 + "pi" + ")" * 40) == math.pi  # brackets are no operators


def test_bad_expression_in_a_file_is_a_scenario_error_naming_the_key():
    q = ["-pi/1.7", "-pi/3", "pi/4", "pi/6", "pi/4", "(-1)**0.5"]
    _rejects(_with(SPHERE, **{"start.q": q}), "start.q[5]", "expression of pi")
    q[5] = "-" * 3000 + "1"
    _rejects(_with(SPHERE, **{"start.q": q}), "start.q[5]", "at most 200 characters")


# ---------------------------------------------------------------------------------------------
# 2. Geometry that passed validation and crashed the run
def test_huge_gantry_axis_is_normalised_not_zeroed():
    doc = _with(GANTRY)
    doc["obstacles"][0]["axis"] = [1e308, 1e308, 0]
    g = scenario_from_dict(doc).obstacles[0]
    assert np.allclose(g.axis, [math.sqrt(0.5), math.sqrt(0.5), 0])
    assert np.allclose(Gantry((0, 0, 0), (1e-320, 0, 0), 0.5, 0.9, 0.5).axis, [1, 0, 0])


def test_huge_goal_quat_is_normalised():
    doc = _with(SPHERE)
    doc["goal"] = {"position": [0.5, 0.1, 0.3], "quat": [1e308, 1e308, 0, 0]}
    assert np.allclose(scenario_from_dict(doc).goal.quat, [math.sqrt(0.5), math.sqrt(0.5), 0, 0])
    doc["goal"]["quat"] = [0, 0, 0, 0]
    _rejects(doc, "goal.quat", "non-zero")


@pytest.mark.parametrize(
    "doc, field, value, key, words",
    [
        (GANTRY, "length", 1e-300, "obstacles[0].length", "[0.0001, 100]"),
        (GANTRY, "length", 1e3, "obstacles[0].length", "[0.0001, 100]"),
        (GANTRY, "segments", 100000, "obstacles[0].segments", "[3, 256]"),
        (GANTRY, "segments", 2, "obstacles[0].segments", "[3, 256]"),
        (GANTRY, "center", [1e300, 0, 0], "obstacles[0].center[0]", "[-100, 100]"),
        (GANTRY, "outer_radius", 0.50001, "obstacles[0].outer_radius", "wall"),
        (SPHERE, "radius", 1e-300, "obstacles[0].radius", "[0.0001, 100]"),
        (SPHERE, "radius", 1e300, "obstacles[0].radius", "[0.0001, 100]"),
        (SPHERE, "center", [0, -101, 0], "obstacles[0].center[1]", "[-100, 100]"),
    ],
)
def test_obstacle_geometry_is_bounded(doc, field, value, key, words):
    doc = copy.deepcopy(doc)
    doc["obstacles"][0][field] = value
    _rejects(doc, key, words)


def test_poses_and_obstacle_count_are_bounded():
    far = {"position": [1e300, 0, 0], "euler_zyx": [0, 0, 0]}
    _rejects(_with(SPHERE, goal=far), "goal.position[0]", "[-100, 100]")
    spun = {"position": [0.5, 0, 0.3], "euler_zyx": [0, 100.0, 0]}
    _rejects(_with(SPHERE, goal=spun), "goal.euler_zyx[1]")
    many = _with(SPHERE, obstacles=SPHERE["obstacles"] * 101)
    _rejects(many, "obstacles", "at most 100")


def test_obstacle_classes_enforce_the_same_bounds():
    for make, field in [
        (lambda: Sphere((0, 0, 0), 1e-300), "Sphere.radius"),
        (lambda: Sphere((0, 0, 1e3), 0.1), "Sphere.center"),
        (lambda: Gantry((0, 0, 0), (0, 1, 0), 0.5, 0.9, 1e-300), "Gantry.length"),
        (lambda: Gantry((0, 0, 0), (0, 1, 0), 0.5, 0.9, 0.5, segments=257), "Gantry.segments"),
        (lambda: Gantry((0, 0, 0), (0, 1, 0), 0.5, 0.5 + 1e-9, 0.5), "Gantry.outer_radius"),
    ]:
        with pytest.raises(ValueError, match=field.replace(".", r"\.")):
            make()


def test_the_smallest_gantry_compiles_and_runs():
    """A 0.1 mm ring: MuJoCo could not infer an inertia from its meshes (the body is static)."""
    doc = copy.deepcopy(GANTRY)
    doc["obstacles"][0].update(
        center=[0.65, 0.6, 0.2], bore_radius=1e-4, outer_radius=2e-4, length=1e-4, segments=256
    )
    sc = scenario_from_dict(_with(doc, **{"planner.max_steps": 3}))
    r, _ = episode_mod.run_episode(sc)
    assert r.outcome == "step_budget"


# ---------------------------------------------------------------------------------------------
# 3. Planner and simulation settings
@pytest.mark.parametrize(
    "key, value, words",
    [
        ("planner.sample_spacing", 1e-9, ">= 0.001"),
        ("planner.sample_spacing", 0.0, ">= 0.001"),
        ("planner.slow_down_distance", 0.0, "> 0"),
        ("planner.k_rep", 1e308, "<= 1e+06"),
        ("planner.step_size", 2.0, "<= 1"),
        ("planner.max_steps", 10**12, "[1, 1000000]"),
        ("planner.minimum_horizon", 10**12, "[3, 10000]"),
        ("planner.escape_steps", 10**9, "[1, 100000]"),
        ("planner.max_escapes", 10**9, "[1, 10000]"),
        ("simulation.settle_time", 1e6, "<= 60"),
        ("simulation.settle_time", 1e308, "<= 60"),
        ("simulation.timestep", 1e-9, ">= 1e-05"),
        ("simulation.control_period", 2.0, "<= 1"),
    ],
)
def test_settings_are_bounded(key, value, words):
    doc = _with(SPHERE, **{key: value})
    if key == "simulation.timestep":
        doc["simulation"]["control_period"] = value
    _rejects(doc, key, words)


def test_an_episode_is_bounded_in_simulated_time_and_physics_steps():
    long = _with(SPHERE, **{"planner.max_steps": 1_000_000})  # 8000 s at 125 Hz
    _rejects(long, "planner.max_steps", "3600 s")
    fine = {"timestep": 1e-5, "control_period": 1e-3, "settle_time": 0.5}
    steps = _with(SPHERE, simulation=fine, **{"planner.max_steps": 1_000_000})  # 1e8 steps
    _rejects(steps, "simulation.timestep", "1e+07 physics steps")
    settle = {"timestep": 1e-5, "control_period": 1e-5, "settle_time": 10.0}  # 1e6 periods
    _rejects(_with(SPHERE, simulation=settle), "simulation.settle_time", "control periods")


def test_every_number_setting_has_bounds_that_hold_the_defaults():
    for cls, bounds in ((PlannerSettings, PLANNER_BOUNDS), (SimulationSettings, SIMULATION_BOUNDS)):
        d = cls()
        numbers = {k for k, v in d.to_dict().items() if type(v) in (int, float)}
        assert numbers == set(bounds)
        for k, (lo, hi, _) in bounds.items():
            assert lo <= getattr(d, k) <= hi


def test_the_sample_count_is_bounded_where_it_is_computed():
    sc = load_scenario("paper_sphere")
    kin = Kinematics(build_scene(sc).model, sc.robot_description)
    for spacing in (1e-9, 0.0, float("nan")):
        with pytest.raises(ValueError, match="sample spacing"):
            CapsuleSamples(kin, spacing)
    assert len(CapsuleSamples(kin, 1e-3)) < 8 * 500


# ---------------------------------------------------------------------------------------------
# 4. The name is a file name
@pytest.mark.parametrize(
    "name", ["../../escaped", "/tmp/abs_escape", "a/b", "..", ".hidden", "a..b", "x" * 101, "a b"]
)
def test_names_that_are_not_plain_file_names_are_rejected(name):
    _rejects(_with(SPHERE, name=name), "name", "plain file name")


def test_outputs_named_after_a_scenario_stay_in_their_folder(tmp_path):
    assert _child(tmp_path, "ok.mp4") == tmp_path / "ok.mp4"
    for bad in ("../x.mp4", "/tmp/x.mp4", "a/b.mp4", ".."):
        with pytest.raises(ApfMjError, match="plain file name"):
            _child(tmp_path, bad)


def test_render_refuses_an_escaping_name(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text((SCENARIO_DIR / "paper_sphere.toml").read_text())
    out = tmp_path / "videos"
    code = main(["render", str(f), "--out", str(out), "--set", 'name="../../escaped"'])
    assert code == 2
    assert "--set name: expected a plain file name" in capsys.readouterr().err  # the option's
    assert not any(tmp_path.parent.rglob("escaped*"))


# ---------------------------------------------------------------------------------------------
# 5. Joint angles outside the joint ranges
def test_joint_ranges_are_the_models():
    m = build_scene(load_scenario("paper_sphere")).model
    jnt = [m.joint(n).id for n in JOINT_NAMES]
    assert np.allclose(m.jnt_range[jnt], JOINT_RANGES)


@pytest.mark.parametrize(
    "key, q, bad_key",
    [
        ("start.q", [10, 0, 0, 0, 0, 0], "start.q[0]"),
        ("start.q", [0, -1.5, 4.0, 0, 0, 0], "start.q[2]"),
        ("goal.q", [0, -1.5, 0, 0, 0, -7], "goal.q[5]"),
    ],
)
def test_joint_angles_outside_the_ranges_are_rejected(key, q, bad_key):
    msg = _rejects(_with(SPHERE, **{key: q}), bad_key, "joint range")
    assert "pi" in msg  # the range, in multiples of pi too


def test_q_list_entries_are_checked_and_the_range_ends_allowed():
    ok = [["pi", "-2*pi", "-pi", "2*pi", 0, 0]]
    assert scenario_from_dict(_with(SPHERE, start={"q_list": ok})).start.q_list
    bad = [ok[0], [0, 0, 3.5, 0, 0, 0]]
    _rejects(_with(SPHERE, start={"q_list": bad}), "start.q_list[1][2]", "elbow")


# ---------------------------------------------------------------------------------------------
# 6. A physics blow-up is `diverged`, not `collision`
def _kick(tick: int, **state):
    n = {"k": 0}

    def on_tick(model, data):
        n["k"] += 1
        if n["k"] == tick:
            for name, value in state.items():
                getattr(data, name)[:] = value
        return True

    return on_tick


def test_a_blow_up_below_mujocos_warning_is_diverged():
    """1000 rad/s stays below MuJoCo's own check (1e10); the arm flails into the floor."""
    sc = load_scenario("paper_sphere", {"planner.max_steps": 40})
    r, _ = episode_mod.run_episode(sc, on_tick=_kick(10, qvel=1000.0))
    assert r.outcome == "diverged" and "rad/s" in r.reason
    assert r.max_tracking_error > 1.0


def test_without_the_state_check_the_same_blow_up_was_a_collision(monkeypatch):
    monkeypatch.setattr(observers_mod, "MAX_JOINT_SPEED", math.inf)
    monkeypatch.setattr(observers_mod, "MAX_TRACKING_ERROR", math.inf)
    sc = load_scenario("paper_sphere", {"planner.max_steps": 40})
    r, _ = episode_mod.run_episode(sc, on_tick=_kick(10, qvel=1000.0))
    assert r.outcome == "collision"


def test_tracking_error_beyond_a_radian_is_diverged(monkeypatch):
    monkeypatch.setattr(observers_mod, "MAX_JOINT_SPEED", math.inf)
    sc = load_scenario("paper_sphere", {"planner.max_steps": 40})
    r, _ = episode_mod.run_episode(sc, on_tick=_kick(10, ctrl=0.0, qpos=3.0))
    assert r.outcome == "diverged" and "tracking error" in r.reason


# ---------------------------------------------------------------------------------------------
# 7. Output paths and options of the command line
def _cli(argv, capsys) -> tuple[int, str]:
    code = main(argv)
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.strip()]
    if code == 2:
        assert len(lines) == 1 and lines[0].startswith("apf-mj: error: "), err
    assert "Traceback" not in err
    return code, err


@pytest.fixture()
def a_file(tmp_path) -> Path:
    f = tmp_path / "plain.txt"
    f.write_text("x")
    return f


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "paper_sphere", "--kinematic", "--trajectory", "{f}/t.csv"],
        ["run", "paper_sphere", "--kinematic", "--video", "{f}/v.mp4"],
        ["run", "paper_sphere", "--kinematic", "--plots", "{f}/plots"],
        ["render", "paper_sphere", "--kinematic", "--out", "{f}/videos"],
        ["scene", "paper_sphere", "--xml", "{f}/s.xml"],
        ["model", "--out", "{f}/m.xml"],
    ],
)
def test_an_output_under_a_file_is_one_line(argv, a_file, capsys):
    argv = [a.replace("{f}", str(a_file)) for a in argv]
    code, err = _cli(argv, capsys)
    assert code == 2
    assert f"cannot write {a_file}/" in err and "is a file" in err


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (a full disk)")
@pytest.mark.parametrize(
    "argv",
    [
        ["run", "paper_sphere", "--kinematic", "--set", "planner.max_steps=3", "--trajectory"],
        ["scene", "paper_sphere", "--xml"],
        ["model", "--out"],
    ],
)
def test_a_device_as_output_is_one_line_and_stays_a_device(argv, capsys):
    """/dev/full (a full disk, once the proxy for one) is refused as a special file: an atomic
    rename would replace the device node (a full disk itself: test_results' RLIMIT_FSIZE)."""
    code, err = _cli([*argv, "/dev/full"], capsys)
    assert code == 2 and "cannot write /dev/full: it exists and is not a regular file" in err
    assert os.path.exists("/dev/full") and not os.path.isfile("/dev/full")


def test_trajectory_into_a_missing_folder_makes_it(tmp_path, capsys):
    out = tmp_path / "new" / "dir" / "t.csv"
    code, _ = _cli(
        [
            "run",
            "paper_sphere",
            "--kinematic",
            "--set",
            "planner.max_steps=3",
            "--trajectory",
            str(out),
        ],
        capsys,
    )
    assert code == 1 and out.read_text().startswith("episode,time")


class _ClosedPipe(io.StringIO):
    def write(self, s):
        raise BrokenPipeError(32, "Broken pipe")

    def flush(self):
        raise BrokenPipeError(32, "Broken pipe")


def test_a_closed_stdout_ends_quietly(monkeypatch, capsys):
    monkeypatch.setattr(sys, "stdout", _ClosedPipe())
    assert main(["check", "paper_sphere"]) == 1
    assert capsys.readouterr().err == ""


def test_a_closed_stdout_in_a_real_process(tmp_path):
    """`apf-mj check ... | head -0`: no traceback, no 'Exception ignored' at exit."""
    files = sorted(str(p) for p in SCENARIO_DIR.glob("*.toml"))
    r, w = os.pipe()
    os.close(r)  # the reader has gone before the first line
    p = subprocess.run(
        [sys.executable, "-m", "apf_mj", "check", *files],
        stdout=w,
        stderr=subprocess.PIPE,
        text=True,
        timeout=60,
    )
    os.close(w)
    assert p.returncode == 1 and p.stderr == "", p.stderr


@pytest.mark.parametrize(
    "argv, option",
    [
        (["run", "paper_sphere", "--video", "v.mp4", "--speed", "1e-300"], "--speed"),
        (["run", "paper_sphere", "--speed", "nan"], "--speed"),
        (["render", "paper_sphere", "--width", "5000"], "--width"),
        (["render", "paper_sphere", "--height", "0"], "--height"),
        (["render", "paper_sphere", "--fps", "100000"], "--fps"),
        (["run", "paper_sphere", "--start", "-1"], "--start"),
        (["bench", "--repeats", "0"], "--repeats"),
        (["bench", "--sweep-episodes", "0"], "--sweep-episodes"),
        (["view", "paper_sphere", "--realtime", "0"], "--realtime"),
        (["view", "paper_sphere", "--realtime", "-1"], "--realtime"),
        (["view", "paper_sphere", "--realtime", "inf"], "--realtime"),
    ],
)
def test_bad_options_exit_2_naming_the_option(argv, option, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert option in err and "Traceback" not in err


def test_bench_itself_refuses_zero_repeats(capsys):
    from apf_mj.bench import main as bench_main
    from apf_mj.bench import run_bench

    with pytest.raises(SystemExit) as info:
        bench_main(["--repeats", "0"])
    assert info.value.code == 2
    with pytest.raises(ValueError, match="repeats"):
        run_bench(repeats=0)


def test_view_start_out_of_range_is_one_line(capsys):
    code, err = _cli(["view", "paper_sphere", "--start", "5"], capsys)
    assert code == 2 and "--start" in err


def test_video_settings_are_bounded():
    for kw, field in [
        ({"speed": 1e-300}, "speed"),
        ({"speed": 1e3}, "speed"),
        ({"width": 10**6}, "width"),
        ({"height": 10**6}, "height"),
        ({"fps": 10**4}, "fps"),
        ({"max_path_points": 1}, "max_path_points"),
    ]:
        with pytest.raises(ValueError, match=field):
            VideoSettings(**kw)


def test_too_many_frames_is_a_render_error():
    with pytest.raises(RenderError, match="raise the speed"):
        frame_ticks(np.array([0.0, 1e6]), VideoSettings())
    assert len(frame_ticks(np.array([0.0, 10.0]), VideoSettings())) == 301 < MAX_FRAMES


# ---------------------------------------------------------------------------------------------
# 8. `check` rejects what `run` could not use
def test_an_unreachable_start_pose_or_ik_index_is_rejected_at_load():
    far = _with(EXPERIMENT3, **{"start.position": [5.0, 0, 0]})
    _rejects(far, "start.position", "inverse-kinematics")
    _rejects(_with(EXPERIMENT3, **{"start.ik": 8}), "start.ik", "below 8")


CHECK_CASES = {
    "complex angle": ({"start.q": [0, "(-1)**0.5", 0, 0, 0, 0]}, "start.q[1]"),
    "zero spacing": ({"planner.sample_spacing": 0.0}, "planner.sample_spacing"),
    "long settle": ({"simulation.settle_time": 1e6}, "simulation.settle_time"),
    "escaping name": ({"name": "../../escaped"}, "name"),
    "start out of range": ({"start.q": [10, 0, 0, 0, 0, 0]}, "start.q[0]"),
    "tiny sphere": ({"obstacles.0.radius": 1e-300}, "obstacles[0].radius"),
    "huge horizon": ({"planner.minimum_horizon": 10**12}, "planner.minimum_horizon"),
}


@pytest.mark.parametrize("case", sorted(CHECK_CASES))
def test_check_rejects_what_run_cannot_use(case, tmp_path, capsys):
    keys, bad_key = CHECK_CASES[case]
    doc = _with(SPHERE, **keys)
    f = tmp_path / "s.toml"
    f.write_text(_dump(doc))
    code, err = _cli(["check", str(f)], capsys)
    assert code == 2 and f"'{bad_key}'" in err and str(f) in err


def _dump(doc: dict) -> str:
    """A tiny TOML writer for the scenario documents above (tables, arrays of tables)."""

    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    lines = [f"{k} = {value(v)}" for k, v in doc.items() if not isinstance(v, (dict, list))]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines += [f"[{k}]"] + [f"{kk} = {value(vv)}" for kk, vv in v.items()]
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for t in v:
                lines += [f"[[{k}]]"] + [f"{kk} = {value(vv)}" for kk, vv in t.items()]
        elif isinstance(v, list):
            lines.append(f"{k} = {value(v)}")
    return "\n".join(lines) + "\n"


def test_what_check_accepts_runs():
    """Values at the edges of every bound load and run a few planner steps in physics."""
    edges = {
        "planner.sample_spacing": 1e-3,
        "planner.k_rep": 1e6,
        "planner.step_size": 1.0,
        "planner.minimum_horizon": 10_000,
        "planner.max_steps": 5,
        "simulation.timestep": 1e-5,
        "simulation.control_period": 1e-5,
        "simulation.settle_time": 1.0,
    }
    for impl in ("fast", "reference"):
        sc = scenario_from_dict(_with(SPHERE, **edges, **{"planner.implementation": impl}))
        r, _ = episode_mod.run_episode(sc)
        assert r.outcome in episode_mod.OUTCOMES


def test_view_episode_refuses_a_zero_realtime():
    from apf_mj.viewer import view_episode

    with pytest.raises(ApfMjError, match="realtime"):
        view_episode(load_scenario("paper_sphere"), realtime=0.0)


def test_huge_or_deeply_nested_files_and_long_values_are_one_short_line(tmp_path):
    big = tmp_path / "big.toml"
    big.write_text('name = "x"\n' + "# padding\n" * 200_000)
    with pytest.raises(ScenarioError, match="at most 1048576 bytes"):
        load_scenario(big)
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 100_000)
    with pytest.raises(ScenarioError, match="nested too deeply"):
        load_scenario(deep)
    msg = _rejects(_with(SPHERE, name="y" * 5000), "name")
    assert len(msg) < 600
    many = _with(SPHERE, start={"q_list": [[0, -1.5, 0, 0, 0, 0]] * 1001})
    _rejects(many, "start.q_list", "at most 1000")
