"""Issue 19, the Python API and dm_env: values given in code follow the rules of scenario files.

Every bad value raises an ApfMjError that is also the built-in exception Python users expect
(ApfMjValueError: a ValueError; ApfMjTypeError: a TypeError; ApfMjIndexError: a ValueError and an
IndexError), with one message ``WHAT: expected ..., got ...``.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import apf_mj
from apf_mj.checks import MAX_POSITION, check_joints
from apf_mj.episode import run_episode
from apf_mj.errors import ApfMjError, ApfMjIndexError, ApfMjTypeError, ApfMjValueError
from apf_mj.pose import Pose
from apf_mj.robots import UR5
from apf_mj.scenario import ScenarioError, load_scenario
from apf_mj.servo import Servo

NAN, INF = float("nan"), float("inf")


@pytest.fixture(scope="module")
def sphere():
    return load_scenario("paper_sphere", {"planner.max_steps": 20})


@pytest.fixture(scope="module")
def servo(sphere):
    return Servo(sphere.robot, sphere.obstacles, sphere.planner, goal=sphere.goal)


# ---- the error classes ----------------------------------------------------------------------
def test_the_error_classes_are_apf_mj_errors_and_builtin_ones():
    assert issubclass(ApfMjValueError, ApfMjError) and issubclass(ApfMjValueError, ValueError)
    assert issubclass(ApfMjTypeError, ApfMjError) and issubclass(ApfMjTypeError, TypeError)
    assert issubclass(ApfMjIndexError, ApfMjValueError) and issubclass(ApfMjIndexError, IndexError)
    for name in ("ApfMjValueError", "ApfMjTypeError", "ApfMjIndexError"):
        assert name in apf_mj.__all__ and getattr(apf_mj, name).__name__ == name


def test_the_position_bound_is_a_scenario_files():
    from apf_mj.obstacles.base import MAX_COORDINATE

    assert MAX_POSITION == MAX_COORDINATE


# ---- Pose ---------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [NAN, INF, -INF, 1e300, 100.5])
def test_a_pose_refuses_a_position_that_is_not_finite_or_beyond_100_m(bad):
    with pytest.raises(ApfMjValueError, match=r"Pose\.position: expected"):
        Pose((0.3, bad, 0.2), (1.0, 0.0, 0.0, 0.0))


@pytest.mark.parametrize("bad", [(0, 0, 0, 0), (1e-12, 0, 0, 0), (NAN, 0, 0, 1), (INF, 0, 0, 0)])
def test_a_pose_refuses_a_zero_or_non_finite_quaternion(bad):
    with pytest.raises(ApfMjValueError, match=r"Pose\.quat: expected"):
        Pose((0.3, 0.1, 0.2), bad)


@pytest.mark.parametrize(
    "position, quat",
    [
        (None, (1, 0, 0, 0)),
        ("abc", (1, 0, 0, 0)),
        ((0, 0, 0), "wxyz"),
        ((True, 0, 0), (1, 0, 0, 0)),
    ],
)
def test_a_pose_refuses_what_is_not_numbers(position, quat):
    with pytest.raises(ApfMjTypeError, match="Pose"):
        Pose(position, quat)


def test_a_pose_refuses_another_length():
    with pytest.raises(ApfMjValueError, match=r"Pose\.position: expected 3"):
        Pose((0.1, 0.2), (1, 0, 0, 0))
    with pytest.raises(ApfMjValueError, match=r"Pose\.quat: expected 4"):
        Pose((0.1, 0.2, 0.3), (1, 0, 0))


def test_a_pose_normalises_its_quaternion_and_keeps_floats():
    p = Pose(np.array([0.1, 0.2, 0.3]), (2, 0, 0, 0))
    assert p.quat == (1.0, 0.0, 0.0, 0.0) and p.position == (0.1, 0.2, 0.3)
    assert all(type(x) is float for x in (*p.position, *p.quat))
    big = Pose((0, 0, 0), (1e300, 1e300, 0, 0))  # no overflow
    assert big.quat == pytest.approx((math.sqrt(0.5), math.sqrt(0.5), 0, 0))
    unit = (0.5000000000000001, 0.5, 0.5, 0.4999999999999999)  # kept bit for bit
    assert Pose((0, 0, 0), unit).quat == unit


# ---- Servo --------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [[NAN] * 6, [INF] * 6, [0.0] * 5, [100.0] * 6])
def test_servo_reset_refuses_bad_joints(servo, bad):
    with pytest.raises(ApfMjValueError, match=r"^q"):
        servo.reset(bad)


def test_servo_reset_refuses_joints_outside_their_range_as_files_do(servo):
    q = [0.0] * 6
    q[2] = 7.0
    with pytest.raises(ApfMjValueError) as exc:
        servo.reset(q)
    assert str(exc.value).startswith("q[2]: expected an angle within the ur5")
    with pytest.raises(ScenarioError) as file_exc:
        load_scenario("paper_sphere", {"start.q": q})
    # the same rule and the same words as a scenario file's
    assert str(exc.value).split("expected ")[1].split(", got")[0] in str(file_exc.value)


def test_servo_step_refuses_non_finite_measured_joints_and_clamps_finite_ones(sphere, servo):
    servo.reset(sphere.start_configurations()[0])
    with pytest.raises(ApfMjValueError, match="q_measured"):
        servo.step([NAN] * 6)
    q = np.array(sphere.start_configurations()[0])
    q[0] = UR5.joint_ranges[0][1] + 1e-6  # a measurement a hair beyond the limit
    assert np.all(np.isfinite(servo.step(q)))


@pytest.mark.parametrize("bad", [NAN, INF, 1e300])
def test_servo_set_goal_takes_only_checked_poses(servo, bad):
    with pytest.raises(ApfMjValueError):
        servo.set_goal(Pose((bad, 0.0, 0.3), (1, 0, 0, 0)))
    with pytest.raises(ApfMjTypeError, match="goal: expected a Pose"):
        servo.set_goal(((0.3, 0.2, 0.3), (1, 0, 0, 0)))
    with pytest.raises(ApfMjTypeError, match="goal"):
        Servo("ur5", goal="home")


def test_servo_set_obstacle_refuses_an_index_it_has_not(sphere, servo):
    with pytest.raises(ApfMjIndexError, match=r"obstacle index: expected an index in \[0, 0\]"):
        servo.set_obstacle(5, sphere.obstacles[0])
    with pytest.raises(ApfMjIndexError):
        servo.set_obstacle(-1, sphere.obstacles[0])
    with pytest.raises(ApfMjTypeError, match="obstacle index"):
        servo.set_obstacle("0", sphere.obstacles[0])
    with pytest.raises(ApfMjValueError, match="velocity"):
        servo.set_obstacle(0, sphere.obstacles[0], velocity=(NAN, 0, 0))
    servo.set_obstacle(np.int64(0), sphere.obstacles[0])  # numpy's ints are ints


def test_servo_arguments_of_the_wrong_type():
    with pytest.raises(ApfMjTypeError, match="robot"):
        Servo(5)
    with pytest.raises(ApfMjTypeError, match="settings"):
        Servo("ur5", settings={"k_rep": 0.1})
    with pytest.raises(ApfMjValueError, match="period"):
        Servo("ur5", period=INF)


# ---- run_episode --------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [[NAN] * 6, [100.0] * 6, [0.0] * 7])
def test_run_episode_refuses_a_bad_start(sphere, bad):
    with pytest.raises(ApfMjValueError, match=r"^q0"):
        run_episode(sphere, bad, mode="kinematic")


@pytest.mark.parametrize("bad", [99, -1, 1])
def test_run_episode_refuses_a_start_index_it_has_not(sphere, bad):
    with pytest.raises(ApfMjIndexError, match=r"start_index: expected an index in \[0, 0\]"):
        run_episode(sphere, start_index=bad, mode="kinematic")
    with pytest.raises(ApfMjTypeError, match="start_index"):
        run_episode(sphere, start_index="0", mode="kinematic")


def test_run_episode_takes_a_scenario_name(sphere):
    r, _ = run_episode("paper_sphere", mode="kinematic")
    want, _ = run_episode(load_scenario("paper_sphere"), mode="kinematic")
    assert (r.outcome, r.steps, r.final_q) == (want.outcome, want.steps, want.final_q)


@pytest.mark.parametrize("bad", [None, 5, {"name": "paper_sphere"}])
def test_run_episode_refuses_what_is_not_a_scenario(bad):
    with pytest.raises(ApfMjTypeError, match="scenario: expected a Scenario"):
        run_episode(bad)


def test_run_episode_refuses_bad_options(sphere):
    with pytest.raises(ApfMjValueError, match="mode"):
        run_episode(sphere, mode="fast")
    with pytest.raises(ApfMjValueError, match="realtime"):
        run_episode(sphere, realtime=NAN)
    with pytest.raises(ApfMjTypeError, match="on_tick"):
        run_episode(sphere, on_tick=3)


def test_check_joints_is_one_rule():
    with pytest.raises(ApfMjTypeError):
        check_joints(UR5, ["a"] * 6, "q")
    with pytest.raises(ApfMjValueError):
        check_joints(UR5, [10**400] * 6, "q")
    assert check_joints(UR5, [7.0] * 6, "q", in_range=False).tolist() == [7.0] * 6


# ---- time_parameterise ----------------------------------------------------------------------
@pytest.mark.parametrize("bad", [NAN, INF])
def test_time_parameterise_refuses_a_non_finite_path(bad):
    pytest.importorskip("ruckig")
    from apf_mj.global_planning.trajectory import time_parameterise

    path = [[0.0, 0.0], [bad, 1.0]]
    with pytest.raises(ApfMjValueError, match="path: expected finite"):
        time_parameterise(path, 1.0, 1.0, 1.0, 0.01)
    with pytest.raises(ApfMjValueError, match="dt"):
        time_parameterise([[0.0], [1.0]], 1.0, 1.0, 1.0, INF)


# ---- with_settings and overrides --------------------------------------------------------------
def test_with_settings_refuses_what_is_not_a_scenario(sphere):
    with pytest.raises(ApfMjTypeError, match="scenario: expected a Scenario"):
        apf_mj.with_settings(None, {"planner.escape": False})
    with pytest.raises(ApfMjTypeError, match="overrides"):
        apf_mj.with_settings(sphere, [("planner.escape", False)])
    with pytest.raises(ApfMjTypeError, match="overrides key"):
        apf_mj.with_settings(sphere, {1: 2})
    named = apf_mj.with_settings("paper_sphere", {"planner.escape": False})
    assert named.planner.escape is False


def test_numpy_scalars_are_accepted_as_overrides(sphere):
    values = {
        "planner.max_steps": np.int64(50),
        "planner.escape": np.bool_(False),
        "planner.k_rep": np.float64(0.01),
    }
    for sc in (apf_mj.with_settings(sphere, values), load_scenario("paper_sphere", values)):
        p = sc.planner
        assert (p.max_steps, p.escape, p.k_rep) == (50, False, 0.01)
        assert (type(p.max_steps), type(p.escape), type(p.k_rep)) == (int, bool, float)
    q = np.array(sphere.start_configurations()[0])
    assert load_scenario("paper_sphere", {"start.q": q}).start.q == tuple(q.tolist())
    with pytest.raises(ApfMjTypeError, match="overrides"):
        load_scenario("paper_sphere", [("planner.k_rep", 0.1)])


# ---- replay -------------------------------------------------------------------------------
def test_replay_refuses_a_variant_or_start_it_has_not():
    from apf_mj.sweep import replay

    with pytest.raises(ApfMjIndexError, match="variant: expected an index"):
        replay("sweep_sphere", 0, 99)
    with pytest.raises(ApfMjIndexError, match="episode"):
        replay("sweep_sphere", -1, 0)
    with pytest.raises(ApfMjTypeError, match="variant"):
        replay("sweep_sphere", 0, "apf")


def test_run_scenario_refuses_a_start_of_the_wrong_type(sphere):
    with pytest.raises(ApfMjTypeError, match="start"):
        apf_mj.run_scenario(sphere, start="0")
    with pytest.raises(ApfMjTypeError, match="scenario"):
        apf_mj.run_scenario(None)


# ---- dm_env -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def dm():
    pytest.importorskip("dm_control")
    from apf_mj import dm_env

    return dm_env


@pytest.mark.parametrize("bad", [INF, -INF, NAN, 1e300, 3601.0])
def test_dm_env_refuses_a_time_limit_that_is_not_finite(dm, bad):
    with pytest.raises(ApfMjValueError, match="time_limit"):
        dm.load("paper_sphere", time_limit=bad)
    with pytest.raises(ApfMjTypeError, match="time_limit"):
        dm.load("paper_sphere", time_limit="1")


@pytest.mark.parametrize("bad", [99, -1, 1])
def test_dm_env_checks_the_start_index_at_load(dm, bad):
    with pytest.raises(ApfMjIndexError, match="start_index"):
        dm.load("paper_sphere", start_index=bad)


@pytest.mark.parametrize("bad", [NAN, INF, -INF])
def test_dm_env_refuses_a_non_finite_action(dm, bad):
    env = dm.load("paper_sphere", time_limit=0.1)
    q0 = env.reset().observation["qpos"].copy()
    q = q0.copy()
    q[1] = bad
    with pytest.raises(ApfMjValueError, match="action: expected 6 finite"):
        env.step(q)
    with pytest.raises(ApfMjValueError, match="action"):
        env.step(q[:5])
    ts = env.step(q0)  # the environment is still usable
    assert np.all(np.isfinite(ts.observation["qpos"]))


def test_dm_env_refuses_bad_options(dm, sphere):
    with pytest.raises(ApfMjTypeError, match="scenario"):
        dm.load(None)
    with pytest.raises(ApfMjValueError, match="collision_penalty"):
        dm.load(sphere, collision_penalty=INF)
    with pytest.raises(ApfMjTypeError, match="step_limit"):
        dm.ApfTask(sphere, step_limit=2.5)
    with pytest.raises(ApfMjTypeError, match="scenario"):
        dm.ApfTask("paper_sphere")
    env = dm.load(replace(sphere), start_index=np.int64(0), time_limit=np.float64(0.1))
    assert env.task.step_limit >= 1
