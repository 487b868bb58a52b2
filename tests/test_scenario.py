"""Scenario files: the shipped ones load; every kind of bad input gets one clear line and exit 2."""

import math
import subprocess
import sys

import numpy as np
import pytest

from apf_mj.cli import main
from apf_mj.errors import ScenarioError
from apf_mj.obstacles import Gantry, Sphere
from apf_mj.scenario import SCENARIO_DIR, load_scenario, parse_angle

from .conftest import TABLE2_GOAL, TABLE3_START

GOOD = """
name = "t"
[start]
q = [0, "-pi/2", 0, "-pi/2", 0, 0]
[goal]
position = [0.4, 0.2, 0.3]
euler_zyx = [0, "pi/2", 0]
[[obstacles]]
type = "sphere"
center = [0.5, 0.5, 0.5]
radius = 0.1
[[obstacles]]
type = "gantry"
center = [0.65, 0.6, 0.2]
axis = [0, 1, 0]
bore_radius = 0.5
outer_radius = 0.9
length = 0.5
[planner]
step_size = 0.02
"""


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_paper_scenarios_load():
    s = load_scenario(SCENARIO_DIR / "paper_sphere.toml")
    assert isinstance(s.obstacles[0], Sphere) and s.obstacles[0].radius == 0.3
    assert np.allclose(s.goal_q, TABLE2_GOAL)
    g = load_scenario("paper_gantry")  # a bare name looks in scenarios/
    assert isinstance(g.obstacles[0], Gantry)
    assert np.allclose(g.start.q, TABLE3_START)


def test_paper_gantry_goal_is_inside_the_bore():
    """The Table 3 goal lies inside the bore (between the faces, within the bore radius)."""
    g = load_scenario("paper_gantry")
    gantry = g.obstacles[0]
    local = gantry.to_local(np.array(g.goal.position))
    assert abs(local[2]) < gantry.length / 2
    assert math.hypot(local[0], local[1]) < gantry.bore_radius
    # ... and the robot base is outside, in front of the front face.
    base = gantry.to_local(np.zeros(3))
    assert abs(base[2]) > gantry.length / 2


def test_good_file_and_defaults(tmp_path):
    s = load_scenario(_write(tmp_path, GOOD))
    assert s.planner.step_size == 0.02
    assert s.planner.influence_distance == 0.1  # default
    assert np.allclose(s.start.q, [0, -np.pi / 2, 0, -np.pi / 2, 0, 0])
    assert len(s.obstacles) == 2


def test_quaternion_goal(tmp_path):
    text = GOOD.replace('euler_zyx = [0, "pi/2", 0]', "quat = [2, 0, 0, 0]")
    s = load_scenario(_write(tmp_path, text))
    assert np.allclose(s.goal.quat, [1, 0, 0, 0])


def test_parse_angle():
    assert parse_angle("-pi/1.7") == pytest.approx(-math.pi / 1.7)
    assert parse_angle("4*pi/3") == pytest.approx(4 * math.pi / 3)
    assert parse_angle("0.5") == 0.5
    for bad in ("__import__('os')", "pi/0", "e", "1;2", ""):
        with pytest.raises(ValueError):
            parse_angle(bad)


BAD = [
    # (description, edit, key named in the message, words of the expectation)
    ("unknown top key", lambda t: 'colour = "red"\n' + t, "colour", "unknown key"),
    (
        "unknown planner key",
        lambda t: t.replace("step_size", "stepsize"),
        "planner.stepsize",
        "unknown key",
    ),
    ("missing name", lambda t: t.replace('name = "t"', ""), "name", "missing"),
    ("missing goal", lambda t: t.replace("[goal]", "[goal_]"), "goal_", "unknown key"),
    ("missing radius", lambda t: t.replace("radius = 0.1", ""), "obstacles[0].radius", "missing"),
    (
        "wrong type",
        lambda t: t.replace("radius = 0.1", 'radius = "big"'),
        "obstacles[0].radius",
        "a number",
    ),
    (
        "wrong type bool",
        lambda t: t.replace("step_size = 0.02", "step_size = true"),
        "planner.step_size",
        "float",
    ),
    ("NaN", lambda t: t.replace("radius = 0.1", "radius = nan"), "obstacles[0].radius", "finite"),
    (
        "NaN in vector",
        lambda t: t.replace("position = [0.4, 0.2, 0.3]", "position = [0.4, nan, 0.3]"),
        "goal.position[1]",
        "finite",
    ),
    (
        "negative radius",
        lambda t: t.replace("radius = 0.1", "radius = -0.3"),
        "obstacles[0].radius",
        "> 0",
    ),
    (
        "inner >= outer",
        lambda t: t.replace("bore_radius = 0.5", "bore_radius = 0.95"),
        "obstacles[1].bore_radius",
        "below outer_radius",
    ),
    (
        "goal pose twice",
        lambda t: t.replace("[goal]", "[goal]\nq = [0, 0, 0, 0, 0, 0]"),
        "goal.q",
        "given twice",
    ),
    (
        "orientation twice",
        lambda t: t.replace(
            'euler_zyx = [0, "pi/2", 0]', 'euler_zyx = [0, "pi/2", 0]\nquat = [1, 0, 0, 0]'
        ),
        "goal.quat",
        "given twice",
    ),
    (
        "short vector",
        lambda t: t.replace("center = [0.5, 0.5, 0.5]", "center = [0.5, 0.5]"),
        "obstacles[0].center",
        "3 numbers",
    ),
    (
        "bad angle",
        lambda t: t.replace('"-pi/2", 0, "-pi/2"', '"-pie/2", 0, "-pi/2"'),
        "start.q[1]",
        "expression of pi",
    ),
    (
        "unknown obstacle",
        lambda t: t.replace('type = "sphere"', 'type = "cube"'),
        "obstacles[0].type",
        "one of",
    ),
    (
        "zero axis",
        lambda t: t.replace("axis = [0, 1, 0]", "axis = [0, 0, 0]"),
        "obstacles[1].axis",
        "non-zero",
    ),
    ("bad toml", lambda t: t + "\n[[[\n", "(syntax)", "valid TOML"),
    (
        "bad planner variant",
        lambda t: t.replace("step_size = 0.02", 'gantry_field = "wavy"'),
        "planner.gantry_field",
        "radial",
    ),
]


@pytest.mark.parametrize("desc, edit, key, words", BAD, ids=[b[0] for b in BAD])
def test_bad_input_names_file_key_and_expectation(tmp_path, desc, edit, key, words):
    path = _write(tmp_path, edit(GOOD))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert str(path) in msg
    assert f"'{key}'" in msg
    assert words in msg


def test_cli_exit_code_2_and_one_line(tmp_path, capsys):
    path = _write(tmp_path, GOOD.replace("radius = 0.1", "radius = -0.3"))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "obstacles[0].radius" in err and "Traceback" not in err


def test_cli_missing_file_lists_shipped_scenarios(tmp_path, capsys):
    assert main(["scene", str(tmp_path / "nope.toml")]) == 2
    assert "paper_gantry" in capsys.readouterr().err


def test_console_script_exit_code(tmp_path):
    """The real process: exit code 2, no traceback on stderr."""
    path = _write(tmp_path, GOOD.replace("length = 0.5", "length = -1"))
    r = subprocess.run(
        [sys.executable, "-m", "apf_mj", "check", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "obstacles[1].length" in r.stderr


def test_check_validates_every_shipped_file(capsys):
    """`apf-mj check scenarios/*.toml` accepts every scenario and sweep file we ship."""
    files = sorted(str(p) for p in SCENARIO_DIR.glob("*.toml"))
    assert main(["check", *files]) == 0
    out = capsys.readouterr().out
    assert out.count(": ok") == len(files) and "sweep sweep_gantry" in out
