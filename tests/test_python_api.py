"""The Python API as users see it: scenarios built or changed in code are checked as files are
(``Scenario.validate``), the exports (``Start``, the obstacle kinds, ``Mode``, ``Outcome``,
``SweepRun``), ``Pose.from_euler_zyx``, ``with_settings`` keywords, the typed sweep result and
``help(apf_mj)`` naming every robot."""

from __future__ import annotations

import typing
from dataclasses import replace

import numpy as np
import pytest

import apf_mj
from apf_mj import ApfMjError, ApfMjTypeError, ApfMjValueError, Pose, ScenarioError, Start
from apf_mj.scenario import MAX_OBSTACLES, SCENARIO_DIR, load_scenario


@pytest.fixture(scope="module")
def gantry():
    return load_scenario("paper_gantry")  # ur5, a q start, a goal given as q (goal_q)


@pytest.fixture(scope="module")
def sphere():
    return load_scenario("paper_sphere")


def _file_expected(overrides: dict) -> tuple[str, str]:
    """(key, expected) of the error a scenario file gets with ``overrides``."""
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper_gantry", overrides)
    return info.value.key, info.value.expected


# ---- help(apf_mj) and the exports -------------------------------------------------------------
def test_the_module_docstring_names_every_robot():
    from apf_mj.robots import robot_names

    assert apf_mj.__doc__ is not None
    missing = [name for name in robot_names() if name not in apf_mj.__doc__]
    assert not missing, f"help(apf_mj) does not name {missing}"
    assert "(UR3, UR5, UR10)" not in apf_mj.__doc__


def test_start_the_obstacle_kinds_and_the_types_are_exported():
    from apf_mj import obstacles, scenario
    from apf_mj.episode import result
    from apf_mj.sweep import run

    expected = {
        "Start": scenario.Start,
        "Sphere": obstacles.Sphere,
        "Gantry": obstacles.Gantry,
        "Box": obstacles.Box,
        "Cylinder": obstacles.Cylinder,
        "Mode": result.Mode,
        "Outcome": result.Outcome,
        "SweepRun": run.SweepRun,
    }
    for name, obj in expected.items():
        assert name in apf_mj.__all__ and name in dir(apf_mj)
        assert getattr(apf_mj, name) is obj
    assert set(obstacles.KINDS.values()) == {
        apf_mj.Sphere,
        apf_mj.Gantry,
        apf_mj.Box,
        apf_mj.Cylinder,
    }


def test_mode_and_outcome_are_literal_types_of_the_signatures():
    from apf_mj.episode import MODES, OUTCOMES, EpisodeResult, run_episode

    assert typing.get_origin(apf_mj.Mode) is typing.Literal
    assert typing.get_args(apf_mj.Mode) == MODES == ("physics", "kinematic")
    assert typing.get_args(apf_mj.Outcome) == OUTCOMES and "reached" in OUTCOMES
    assert typing.get_type_hints(run_episode)["mode"] == apf_mj.Mode
    assert typing.get_type_hints(EpisodeResult)["outcome"] == apf_mj.Outcome
    assert apf_mj.Mode.__doc__ and apf_mj.Outcome.__doc__


def test_the_mode_is_still_checked_at_run_time(sphere):
    with pytest.raises(ApfMjValueError, match=r"mode: expected one of \['physics', 'kinematic'\]"):
        apf_mj.run_episode(sphere, mode="dynamic")  # type: ignore[arg-type]


# ---- Pose.from_euler_zyx ----------------------------------------------------------------------
def test_from_euler_zyx_is_a_scenario_files_pose(tmp_path):
    euler = ["-pi/2", 0.3, "pi/4"]
    f = tmp_path / "s.toml"
    f.write_text(
        'name = "s"\n[start]\nq = [0, -1.57, 0, 0, 1.57, 0]\n'
        f"[goal]\nposition = [0.4, 0.2, 0.3]\neuler_zyx = {euler!r}\n".replace("'", '"')
    )
    from_file = load_scenario(f).goal
    pose = Pose.from_euler_zyx((0.4, 0.2, 0.3), euler)
    assert pose == from_file  # bit for bit: the reader converts with this method
    np.testing.assert_allclose(pose.euler_zyx(), [-np.pi / 2, 0.3, np.pi / 4], atol=1e-12)
    numeric = Pose.from_euler_zyx(np.array([0.4, 0.2, 0.3]), np.array([-np.pi / 2, 0.3, np.pi / 4]))
    np.testing.assert_allclose(numeric.matrix(), pose.matrix(), atol=1e-15)
    down = Pose.from_euler_zyx((0.4, 0.1, 0.5), (0.0, "pi", 0.0))
    np.testing.assert_allclose(down.matrix()[:3, 2], [0.0, 0.0, -1.0], atol=1e-12)


@pytest.mark.parametrize(
    "euler, cls, match",
    [
        ((0.0, 0.0), ApfMjValueError, r"Pose.euler_zyx: expected 3 angles"),
        (
            (0.0, 0.0, 20.0),
            ApfMjValueError,
            r"Pose.euler_zyx\[2\]: expected a number in \[-12.5664",
        ),
        ((0.0, float("nan"), 0.0), ApfMjValueError, r"Pose.euler_zyx\[1\]: expected a finite"),
        ((0.0, "pi/", 0.0), ApfMjValueError, r"Pose.euler_zyx\[1\]: expected a number \(cannot"),
        ((0.0, None, 0.0), ApfMjTypeError, r"Pose.euler_zyx\[1\]: expected a number"),
        ("0 0 0", ApfMjTypeError, r"Pose.euler_zyx: expected 3 angles"),
        (0.5, ApfMjTypeError, r"Pose.euler_zyx: expected 3 angles"),
    ],
)
def test_from_euler_zyx_refuses_what_a_file_refuses(euler, cls, match):
    with pytest.raises(cls, match=match) as info:
        Pose.from_euler_zyx((0.0, 0.0, 0.0), euler)
    assert "\n" not in str(info.value)
    with pytest.raises(ApfMjValueError, match="Pose.position"):
        Pose.from_euler_zyx((0.0, 0.0, 1e3), (0.0, 0.0, 0.0))


# ---- Scenario.validate --------------------------------------------------------------------------
def test_a_start_of_the_wrong_length_is_one_line_naming_the_field(gantry):
    bad = replace(gantry, start=Start(q=(0.0,) * 5))
    msg = "Scenario.start.q: expected 6 joint angles [rad] for ur5, got 5"
    with pytest.raises(ApfMjValueError) as info:
        bad.validate()
    assert str(info.value) == msg and isinstance(info.value, ValueError)
    with pytest.raises(ApfMjValueError) as info:  # before the episode: no numpy shape mismatch
        apf_mj.run_episode(bad, mode="kinematic")
    assert str(info.value) == msg


def test_the_expectations_are_a_files(gantry):
    """A value a file may not hold gets the file's expectation, named Scenario.KEY."""
    q = list(gantry.start.q)
    q[5] = 9.0
    key, expected = _file_expected({"start.q": q})
    with pytest.raises(ApfMjValueError) as info:
        replace(gantry, start=Start(q=tuple(q))).validate()
    assert str(info.value) == f"Scenario.{key}: expected {expected}, got 9.0"
    assert key == "start.q[5]" and "wrist_3 joint range" in expected

    key, expected = _file_expected({"planner.algorithm": "nope"})
    with pytest.raises(ApfMjValueError) as info:
        replace(gantry, planner=replace(gantry.planner, algorithm="nope")).validate()
    assert str(info.value) == f"Scenario.{key}: expected {expected}, got 'nope'"

    budget = {"planner.max_steps": 1_000_000, "simulation.control_period": 1.0}
    key, expected = _file_expected(budget)
    over = replace(
        gantry,
        planner=replace(gantry.planner, max_steps=1_000_000),
        simulation=replace(gantry.simulation, control_period=1.0),
    )
    with pytest.raises(ApfMjValueError) as info:
        over.validate()
    assert str(info.value) == f"Scenario.{key}: expected {expected}, got 1000000"

    key, expected = _file_expected({"name": "a/b"})
    with pytest.raises(ApfMjValueError) as info:
        replace(gantry, name="a/b").validate()
    assert str(info.value) == f"Scenario.{key}: expected {expected}, got 'a/b'"


@pytest.mark.parametrize(
    "changes, cls, match",
    [
        (
            {"start": Start(q=(0.0, 0.0, 0.0, float("nan"), 0.0, 0.0))},
            ApfMjValueError,
            r"^Scenario.start.q\[3\]: expected a finite number \[rad\], got nan$",
        ),
        (
            {"start": Start(q=(0.0, 0.0, "x", 0.0, 0.0, 0.0))},
            ApfMjTypeError,  # type: ignore[arg-type]
            r"^Scenario.start.q\[2\]: expected a number \[rad\]",
        ),
        ({"start": Start(q="000000")}, ApfMjTypeError, r"^Scenario.start.q: expected 6 joint"),  # type: ignore[arg-type]
        (
            {"start": Start()},
            ApfMjValueError,
            r"^Scenario.start: expected exactly one of q, q_list or pose, got none$",
        ),
        ({"start": (0.0,) * 6}, ApfMjTypeError, r"^Scenario.start: expected a Start"),
        (
            {"start": Start(q_list=())},
            ApfMjValueError,
            r"^Scenario.start.q_list: expected a non-empty list of joint configurations",
        ),
        (
            {"start": Start(q_list=((0.0,) * 6, (0.0,) * 7))},
            ApfMjValueError,
            r"^Scenario.start.q_list\[1\]: expected 6 joint angles \[rad\] for ur5, got 7$",
        ),
        (
            {"start": Start(q=(0.0,) * 6, ik="all")},
            ApfMjValueError,
            r"^Scenario.start.ik: expected None",
        ),
        ({"goal": (0.4, 0.2, 0.3)}, ApfMjTypeError, r"^Scenario.goal: expected a Pose"),
        ({"goal_q": (0.0,) * 5}, ApfMjValueError, r"^Scenario.goal_q: expected 6 joint angles"),
        ({"robot": "ur6"}, ApfMjValueError, r"^Scenario.robot: expected one of \['ur3', 'ur5'"),
        ({"name": 3}, ApfMjTypeError, r"^Scenario.name: expected a non-empty string, got 3$"),
        ({"tool": 0.1}, ApfMjTypeError, r"^Scenario.tool: expected a Tool or None"),
        (
            {"planner": {"k_rep": 0.1}},
            ApfMjTypeError,
            r"^Scenario.planner: expected a PlannerSettings",
        ),
        (
            {"simulation": None},
            ApfMjTypeError,
            r"^Scenario.simulation: expected a SimulationSettings",
        ),
        (
            {"obstacle_paths": (None, None)},
            ApfMjValueError,
            r"^Scenario.obstacle_paths: expected \(\) or a tuple of 1",
        ),
    ],
)
def test_a_scenario_changed_in_code_is_checked(gantry, changes, cls, match):
    with pytest.raises(cls, match=match) as info:
        replace(gantry, **changes).validate()
    assert isinstance(info.value, ApfMjError) and "\n" not in str(info.value)


def test_a_start_pose_needs_its_ik_as_in_a_file(gantry):
    pose = gantry.goal
    key, expected = _file_expected(
        {"start": {"position": list(pose.position), "quat": list(pose.quat)}}
    )
    with pytest.raises(ApfMjValueError) as info:
        replace(gantry, start=Start(pose=pose)).validate()
    assert str(info.value) == f"Scenario.{key}: expected {expected}, got None"
    with pytest.raises(
        ApfMjValueError, match=r'^Scenario.start.ik: expected "all" or a solution index >= 0'
    ):
        replace(gantry, start=Start(pose=pose, ik=-1)).validate()
    for ik in ("all", 0):
        replace(gantry, start=Start(pose=pose, ik=ik)).validate()
    with pytest.raises(ApfMjTypeError, match=r"^Scenario.start.pose: expected a Pose"):
        replace(gantry, start=Start(pose=np.eye(4), ik="all")).validate()  # type: ignore[arg-type]


def test_a_goal_changed_without_its_goal_q_is_refused(gantry):
    assert gantry.goal_q is not None  # the file gives the goal as joint angles
    other = Pose.from_euler_zyx((0.4, 0.2, 0.3), (0.0, "pi", 0.0))
    with pytest.raises(
        ApfMjValueError, match=r"^Scenario.goal_q: expected the joint angles of the goal"
    ):
        replace(gantry, goal=other).validate()
    replace(gantry, goal=other, goal_q=None).validate()


def test_obstacles_are_of_the_registered_kinds(gantry):
    from apf_mj.obstacles import Floor

    ball = apf_mj.Sphere(center=(0.3, 0.1, 0.4), radius=0.05)
    replace(gantry, obstacles=(ball,)).validate()
    with pytest.raises(ApfMjTypeError, match=r"^Scenario.obstacles: expected a tuple of obstacles"):
        replace(gantry, obstacles=[ball]).validate()  # type: ignore[arg-type]
    with pytest.raises(
        ApfMjTypeError,
        match=r"^Scenario.obstacles\[1\]: expected an obstacle of a registered kind \(Sphere, "
        r"Gantry, Box, Cylinder",
    ):
        replace(gantry, obstacles=(ball, "box")).validate()  # type: ignore[arg-type]
    with pytest.raises(ApfMjTypeError, match="the floor is planner.avoid_floor"):
        replace(gantry, obstacles=(Floor(0.0),)).validate()
    many = (ball,) * (MAX_OBSTACLES + 1)
    with pytest.raises(
        ApfMjValueError,
        match=rf"^Scenario.obstacles: expected at most {MAX_OBSTACLES} obstacles, got "
        r"'101 of them'$",
    ):
        replace(gantry, obstacles=many).validate()


def test_settings_made_in_code_are_checked_as_they_are_made(gantry):
    key, expected = _file_expected({"planner.k_rep": -1.0})
    with pytest.raises(ApfMjValueError) as info:
        replace(gantry.planner, k_rep=-1.0)
    assert str(info.value).startswith(f"k_rep: expected {expected}") and key == "planner.k_rep"
    with pytest.raises(ApfMjValueError, match="timestep"):
        replace(gantry.simulation, timestep=0.0)
    assert issubclass(ApfMjValueError, ValueError)  # what `except ValueError` caught before


def test_every_shipped_scenario_passes_and_a_check_is_kept(gantry):
    for f in sorted(SCENARIO_DIR.glob("*.toml")):
        if f.name.startswith("sweep") or f.name.endswith("_sweep.toml"):
            continue
        try:
            sc = load_scenario(f)
        except ScenarioError as exc:  # an arm whose package is not installed here (panda, jaco)
            assert exc.key == "robot", exc
            continue
        assert sc.validate() is sc, f.name
    changed = replace(gantry, start=Start(q=(0.0,) * 5))
    with pytest.raises(ApfMjValueError):
        changed.validate()
    with pytest.raises(ApfMjValueError):  # a failed check is not kept: it fails again
        changed.validate()
    assert gantry.validate() is gantry and gantry.validate() is gantry


def test_validate_is_cheap(gantry):
    """One check costs about 0.1 ms with a goal_q (a forward kinematics), 10 us without; a
    checked scenario's next validate() is an attribute look-up. (Generous bounds: CI.)"""
    import timeit

    from apf_mj.scenario import validate

    n = 200
    assert timeit.timeit(lambda: validate(gantry), number=n) / n < 5e-3
    plain = replace(gantry, goal_q=None)
    assert timeit.timeit(lambda: validate(plain), number=n) / n < 1e-3
    assert timeit.timeit(gantry.validate, number=n) / n < 1e-4


# ---- the front ends call it ---------------------------------------------------------------------
def test_the_servo_checks_its_obstacles_and_settings_as_a_scenarios():
    from apf_mj.obstacles import Floor

    with pytest.raises(ApfMjValueError, match=r"^settings.algorithm: expected one of \['apf'"):
        apf_mj.Servo("ur5", (), apf_mj.PlannerSettings(algorithm="nope"))
    with pytest.raises(
        ApfMjTypeError, match=r"^obstacles\[0\]: expected an obstacle of a registered kind"
    ):
        apf_mj.Servo("ur5", [Floor(0.0)])
    with pytest.raises(ApfMjTypeError, match=r"^obstacles: expected a tuple of obstacles"):
        apf_mj.Servo("ur5", apf_mj.Sphere(center=(0.5, 0.0, 0.5), radius=0.1))  # type: ignore[arg-type]
    servo = apf_mj.Servo("ur5", [apf_mj.Sphere(center=(0.5, 0.0, 0.5), radius=0.1)])  # a list: fine
    assert isinstance(servo.obstacles, tuple) and len(servo.obstacles) == 1


def test_dm_env_checks_a_scenario_changed_in_code(gantry):
    pytest.importorskip("dm_control")
    from apf_mj import dm_env

    bad = replace(gantry, start=Start(q=(0.0,) * 5))
    with pytest.raises(ApfMjValueError, match=r"^Scenario.start.q: expected 6 joint angles"):
        dm_env.load(bad)
    with pytest.raises(ApfMjValueError, match=r"^Scenario.start.q: expected 6 joint angles"):
        dm_env.ApfTask(bad)


# ---- with_settings keywords ---------------------------------------------------------------------
def test_with_settings_takes_keywords(sphere):
    sc = apf_mj.with_settings(sphere, k_rep=0.1, step_size=np.float64(0.02), timestep=0.001)
    assert (sc.planner.k_rep, sc.planner.step_size, sc.simulation.timestep) == (0.1, 0.02, 0.001)
    assert type(sc.planner.step_size) is float and sphere.planner.k_rep != 0.1
    both = apf_mj.with_settings(sphere, {"planner.escape": False}, max_steps=np.int64(50))
    assert both.planner.escape is False and both.planner.max_steps == 50
    assert apf_mj.with_settings(sphere, overrides={"planner.escape": False}).planner.escape is False
    assert apf_mj.with_settings(sphere) == sphere


def test_with_settings_names_the_nearest_setting(sphere):
    with pytest.raises(ApfMjTypeError) as info:
        apf_mj.with_settings(sphere, k_rpe=0.1)
    assert str(info.value).startswith(
        "with_settings: unknown setting 'k_rpe', did you mean 'k_rep'?"
    )
    assert "\n" not in str(info.value)
    with pytest.raises(ApfMjTypeError, match="unknown setting 'timestpe', did you mean 'timestep'"):
        apf_mj.with_settings(sphere, timestpe=0.001)
    with pytest.raises(ApfMjTypeError, match=r"unknown setting 'zzz' \(a keyword names a field"):
        apf_mj.with_settings(sphere, zzz=1)
    with pytest.raises(ScenarioError) as err:
        apf_mj.with_settings(sphere, {"planner.step_sise": 0.1})
    assert err.value.key == "planner.step_sise" and "did you mean 'planner.step_size'?" in str(
        err.value
    )


def test_with_settings_keywords_are_checked_as_overrides(sphere):
    with pytest.raises(ScenarioError) as info:
        apf_mj.with_settings(sphere, k_rep=-1.0)
    assert info.value.key == "planner.k_rep"
    with pytest.raises(ScenarioError) as info:
        apf_mj.with_settings(sphere, max_steps=1_000_000, control_period=1.0)
    assert info.value.key == "planner.max_steps"
    with pytest.raises(ApfMjValueError, match="given both as a keyword and as overrides"):
        apf_mj.with_settings(sphere, {"planner.k_rep": 0.1}, k_rep=0.2)


# ---- run_sweep's SweepRun -----------------------------------------------------------------------
def _tiny_sweep(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(
        f'name = "tiny"\nbase = "{SCENARIO_DIR / "paper_sphere.toml"}"\nepisodes = 2\n'
        'seed = 1\nmode = "kinematic"\n\n[[variant]]\nalgorithm = "apf"\nmax_steps = 20\n'
    )
    return f


def test_run_sweep_returns_a_sweep_run_that_reads_as_its_dict(tmp_path):
    from apf_mj.sweep import read_rows, run_sweep

    f = _tiny_sweep(tmp_path)
    run = run_sweep(f, tmp_path / "out", workers=1, progress=False)
    assert isinstance(run, apf_mj.SweepRun) and not run.interrupted
    assert (run.tasks, run.skipped, run.rows_written, run.workers) == (2, 0, 2, 1)
    assert run.out == tmp_path / "out" and run.csv == str(tmp_path / "out" / "episodes.csv")
    assert len(read_rows(run.csv)) == 2 and run.ray is None and run.parts == ()
    # as the dict it was before
    assert run["tasks"] == 2 and run["new_rows"] == run.new_rows == 2 and run["csv"] == run.csv
    assert set(dict(run)) == {
        "tasks",
        "new_rows",
        "skipped",
        "wall_time",
        "csv",
        "workers",
        "notes",
    }
    assert dict(run) == run.summary and "ray" not in run
    again = run_sweep(f, tmp_path / "out", workers=1, progress=False)  # resumed: nothing to do
    assert (again.tasks, again.skipped, again.rows_written) == (0, 2, 0)


def test_an_interrupted_sweep_says_what_it_did(tmp_path, monkeypatch):
    from apf_mj.sweep import run as run_mod

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(run_mod, "_stream", interrupted)
    with pytest.raises(KeyboardInterrupt) as info:
        run_mod.run_sweep(_tiny_sweep(tmp_path), tmp_path / "out", workers=1, progress=False)
    stopped = info.value.run  # type: ignore[attr-defined]
    assert isinstance(stopped, apf_mj.SweepRun) and stopped.interrupted
    assert (stopped.tasks, stopped.rows_written) == (0, 0)


def test_a_sweep_set_gives_one_sweep_run_with_its_parts(tmp_path):
    from apf_mj.sweep import run_sweep

    for part in ("a", "b"):
        (tmp_path / f"{part}.toml").write_text(
            _tiny_sweep(tmp_path).read_text().replace('"tiny"', f'"{part}"').replace("= 2", "= 1")
        )
    (tmp_path / "set.toml").write_text('name = "both"\nparts = ["a.toml", "b.toml"]\n')
    run = run_sweep(tmp_path / "set.toml", tmp_path / "out", workers=1, progress=False)
    assert isinstance(run, apf_mj.SweepRun) and [p.out.name for p in run.parts] == ["a", "b"]
    assert (run.tasks, run.rows_written) == (2, 2) and run["new_rows"] == 2
    assert run.out == tmp_path / "out" and all(isinstance(p, apf_mj.SweepRun) for p in run.parts)
