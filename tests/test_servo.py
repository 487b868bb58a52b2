"""The servo API (apf_mj.servo): the episode loop's targets, a moving goal, a moving obstacle."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from apf_mj.episode import run_episode
from apf_mj.planners.compiled import FastAPFPlanner
from apf_mj.pose import Pose
from apf_mj.robots.mjcf import robot_spec
from apf_mj.scenario import load_scenario
from apf_mj.servo import Servo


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
    fresh = FastAPFPlanner(robot_spec(sc.robot_description).compile(), (ball,), goal, sc.planner)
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
