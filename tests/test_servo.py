"""The servo API (apf_mj.servo): the episode loop's targets, a moving goal, a moving obstacle."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from apf_mj.episode import run_episode
from apf_mj.planners import Problem
from apf_mj.planners.compiled import FastAPFPlanner
from apf_mj.pose import Pose
from apf_mj.robots import UR5
from apf_mj.scenario import load_scenario
from apf_mj.servo import Servo
from apf_mj.settings import PlannerSettings


@pytest.mark.parametrize("name", ["paper_sphere", "paper_gantry_tool", "iiwa7_gantry"])
def test_the_servo_gives_the_episode_loops_targets(name):
    """For the same robot, obstacles, settings, goal and start, ``step()`` (open loop) returns
    the targets a kinematic episode sent to the arm, to 1e-12 rad."""
    sc = load_scenario(name)
    _, traj = run_episode(sc, mode="kinematic", record=True)
    targets = traj.arrays()["target"][1:]  # row 0 is the start
    servo = Servo(sc.robot, sc.obstacles, sc.planner, goal=sc.goal, tool=sc.tool)
    servo.reset(sc.start_configurations()[0])
    for want in targets:
        got = servo.step()
        assert np.abs(got - want).max() < 1e-12
    assert servo.last is not None and servo.robot.njoints == targets.shape[1]


def test_a_moved_goal_and_obstacle_plan_as_a_planner_built_with_them():
    """After set_goal and set_obstacle the next step equals that of a planner constructed with
    the new goal and obstacle from the same configuration."""
    sc = load_scenario("paper_sphere")
    q0 = sc.start_configurations()[0]
    servo = Servo(sc.robot, sc.obstacles, sc.planner, goal=sc.goal)
    servo.reset(q0)
    servo.step()
    goal = Pose(position=(0.3, 0.4, 0.3), quat=sc.goal.quat)
    ball = replace(sc.obstacles[0], center=(0.4, 0.35, 0.25))
    servo.set_goal(goal)
    servo.set_obstacle(0, ball)
    q = servo.q
    fresh = FastAPFPlanner(Problem(sc.robot_description, (ball,), goal, sc.planner))
    fresh.reset(q)
    info = fresh.step()
    got = servo.step()
    # the window and escape state carry over in the servo; this step has no escape either way
    assert np.abs(got - info.q).max() < 1e-12
    assert servo.last.min_clearance == pytest.approx(info.min_clearance, abs=1e-12)
    assert servo.last.position_error == pytest.approx(info.position_error, abs=1e-12)


def test_closed_loop_steps_start_from_the_measured_joints():
    sc = load_scenario("paper_sphere")
    servo = Servo(sc.robot, sc.obstacles, sc.planner, goal=sc.goal)
    q = np.array(sc.start_configurations()[0])
    servo.reset(q)
    measured = q + 0.01
    target = servo.step(measured)
    assert 0 < np.abs(target - measured).max() <= sc.planner.step_size + 1e-12
    with pytest.raises(ValueError, match="q_measured"):
        servo.step([0.0, 1.0])
    with pytest.raises(TypeError, match="Sphere"):
        from apf_mj.obstacles import Box

        servo.set_obstacle(0, Box(center=(0.5, 0.0, 0.2), size=(0.1, 0.1, 0.1)))
    with pytest.raises(IndexError):
        servo.set_obstacle(3, sc.obstacles[0])


# ---- the planner the settings name (issue 21) -------------------------------------------------
def test_a_robot_that_is_no_registered_one_plans():
    """The robot is given, not recovered from the model's MJCF text: a renamed UR5 steps, and
    plans as the UR5 does."""
    mine = replace(UR5, name="my_ur5")
    goal = Pose.from_matrix(UR5.tcp_pose(UR5.home_q))
    goal = Pose(position=np.asarray(goal.position) + (0.05, 0.0, -0.05), quat=goal.quat)
    servo, ref = Servo(mine, goal=goal), Servo("ur5", goal=goal)
    assert servo.robot.name == "my_ur5" and servo.planner.robot is mine
    for _ in range(20):
        got = servo.step()
        assert np.abs(got - ref.step()).max() == 0.0
    assert np.abs(got - UR5.home_q).max() > 0.01


def test_mink_steps_in_the_servo():
    pytest.importorskip("mink")
    from apf_mj.planners.mink import MinkPlanner

    sc = load_scenario("paper_sphere")
    servo = Servo("ur5", sc.obstacles, PlannerSettings(algorithm="mink"), goal=sc.goal)
    assert isinstance(servo.planner, MinkPlanner)
    q = np.array(sc.start_configurations()[0])
    servo.reset(q)
    target = servo.step()
    assert 0 < np.abs(target - q).max() <= PlannerSettings().step_size + 1e-9
    # a moved obstacle (its velocity ignored: mink takes positions, as in an episode) and a
    # measured configuration the next solve starts from
    moved = replace(sc.obstacles[0], center=(0.4, 0.35, 0.25))
    servo.set_obstacle(0, moved, velocity=(0.0, 0.1, 0.0))
    assert servo.obstacles[0] == moved
    body = servo.planner.configuration.model.body("obstacle_0").id
    assert servo.planner.configuration.data.xpos[body] == pytest.approx(moved.center)
    measured = target + 0.01
    target = servo.step(measured)
    assert 0 < np.abs(target - measured).max() <= PlannerSettings().step_size + 1e-9


def test_the_reference_implementation_gives_the_fast_ones_targets():
    from apf_mj.planners.apf import APFPlanner

    sc = load_scenario("paper_sphere")
    reference = replace(sc.planner, implementation="reference")
    ref = Servo(sc.robot, sc.obstacles, reference, goal=sc.goal)
    fast = Servo(sc.robot, sc.obstacles, sc.planner, goal=sc.goal)
    assert type(ref.planner) is APFPlanner and type(fast.planner) is FastAPFPlanner
    q0 = sc.start_configurations()[0]
    ref.reset(q0)
    fast.reset(q0)
    for _ in range(40):
        assert np.abs(ref.step() - fast.step()).max() < 1e-9
    q = fast.q + 0.02
    assert np.abs(ref.step(q) - fast.step(q)).max() < 1e-9


def test_apf_khatib_in_the_servo_is_the_episodes():
    sc = load_scenario("paper_sphere", {"planner.algorithm": "apf-khatib"})
    servo = Servo(sc.robot, sc.obstacles, sc.planner, goal=sc.goal)
    assert servo.planner.settings.repulsion_profile == "firas"
    _, traj = run_episode(sc, mode="kinematic", record=True)
    servo.reset(sc.start_configurations()[0])
    for want in traj.arrays()["target"][1:30]:
        assert np.abs(servo.step() - want).max() < 1e-12


@pytest.mark.parametrize("algorithm", ["apf-guided", "ompl"])
def test_the_global_planners_step_in_the_servo(algorithm):
    pytest.importorskip("ompl")
    pytest.importorskip("ruckig")
    from apf_mj.planners.guided import GuidedAPFPlanner
    from apf_mj.planners.ompl_baseline import OmplPlanner

    sc = load_scenario("paper_sphere", {"planner.algorithm": algorithm})
    servo = Servo(sc.robot, sc.obstacles, sc.planner, goal=sc.goal)
    assert type(servo.planner) is {"apf-guided": GuidedAPFPlanner, "ompl": OmplPlanner}[algorithm]
    q = np.array(sc.start_configurations()[0])
    servo.reset(q)
    for _ in range(5):
        target = servo.step()
    assert servo.last is not None and not servo.last.trapped
    assert 0 < np.abs(target - q).max() < 0.5
    servo.set_obstacle(0, replace(sc.obstacles[0], center=(0.4, 0.35, 0.25)), velocity=(0, 0.1, 0))
    assert np.all(np.isfinite(servo.step()))
