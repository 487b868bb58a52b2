"""The planner registry (issue 21): every front end builds the planner ``planner.algorithm``
names from an explicit Problem, and adding a planner is one class and one registry line."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import apf_mj
from apf_mj.errors import ApfMjTypeError, ApfMjValueError
from apf_mj.planners import ALGORITHMS, PLANNERS, Problem, StepInfo, make_planner, registry
from apf_mj.planners.apf import APFPlanner
from apf_mj.planners.compiled import FastAPFPlanner
from apf_mj.robots import UR5
from apf_mj.scenario import load_scenario
from apf_mj.scene import build_scene
from apf_mj.servo import Servo
from apf_mj.settings import PlannerSettings


class Hold:
    """The smallest planner: it holds the configuration it was reset to."""

    built: list[Problem] = []

    def __init__(self, problem: Problem):
        Hold.built.append(problem)
        self.kin = problem.kinematics()
        self.q = np.zeros(problem.robot.njoints)
        self.local_minima = self.escapes = 0

    def reset(self, q0) -> None:
        self.q = np.asarray(q0, dtype=float).copy()

    def set_goal(self, goal) -> None:
        pass

    def set_obstacle(self, index: int, obstacle, velocity=None) -> None:
        pass

    def step(self) -> StepInfo:
        return StepInfo(self.q.copy(), 1.0, 1.0, False, 0, float("inf"))


@pytest.fixture
def hold(monkeypatch):
    """The registry with "hold" in it: the one line a new planner adds."""
    monkeypatch.setitem(PLANNERS, "hold", "tests.test_planner_registry:Hold")
    Hold.built.clear()
    return replace(PlannerSettings(), algorithm="hold")


def test_one_registry_line_adds_a_planner(hold):
    sc = load_scenario("paper_sphere")
    problem = Problem.from_scenario(sc, build_scene(sc), settings=hold)
    p = make_planner(problem)
    assert isinstance(p, Hold) and isinstance(p, apf_mj.planners.Planner)
    assert Hold.built == [problem] and p.kin.robot is sc.robot_description
    q0 = sc.start_configurations()[0]
    p.reset(q0)
    assert np.array_equal(p.step().q, q0)


def test_the_servo_builds_a_registered_planner(hold):
    servo = Servo("ur5", settings=hold)
    assert isinstance(servo.planner, Hold)
    problem = Hold.built[-1]
    assert problem.robot is servo.robot and problem.control_period == servo.period
    q = np.array(UR5.home_q) + 0.1
    servo.reset(q)
    assert np.array_equal(servo.step(), q)


def test_an_unknown_algorithm_is_one_line_naming_the_choices():
    settings = replace(PlannerSettings(), algorithm="nope")  # (checked where it is built)
    with pytest.raises(ApfMjValueError) as err:
        make_planner(Problem(UR5, settings=settings))
    assert str(err.value) == f"planner.algorithm: expected one of {list(PLANNERS)}, got 'nope'"


def test_the_algorithms_have_one_home():
    assert ALGORITHMS is registry.ALGORITHMS
    assert ALGORITHMS == tuple(registry.PLANNERS)
    assert apf_mj.Problem is Problem and "Problem" in apf_mj.__all__


@pytest.mark.parametrize(
    ("implementation", "cls"), [("fast", FastAPFPlanner), ("reference", APFPlanner)]
)
def test_apf_honours_the_implementation(implementation, cls):
    sc = load_scenario("paper_sphere")
    settings = replace(sc.planner, implementation=implementation)
    for algorithm in ("apf", "apf-khatib"):
        p = make_planner(Problem.from_scenario(sc, settings=replace(settings, algorithm=algorithm)))
        assert type(p) is cls
    assert p.settings.repulsion_profile == "firas" and not p.settings.escape


def test_a_problem_from_a_scenario_is_its_start():
    sc = load_scenario("crossing_sphere")
    scene = build_scene(sc)
    problem = Problem.from_scenario(sc, scene)
    assert problem.robot == sc.robot_description and problem.model is scene.model
    assert problem.settings == sc.planner
    assert problem.control_period == sc.simulation.control_period
    assert problem.motion is not None and len(problem.obstacles) == len(sc.obstacles)
    assert problem.scene_model() is scene.model


def test_a_composed_scene_holds_the_obstacles_as_mocap_bodies():
    sc = load_scenario("paper_sphere")
    m = Problem(UR5, sc.obstacles, sc.goal).scene_model()
    assert m.body("obstacle_0").mocapid[0] >= 0 and m.geom("floor").contype == 2


def test_make_planner_takes_a_problem():
    sc = load_scenario("paper_sphere")
    with pytest.raises(ApfMjTypeError, match="expected a Problem"):
        make_planner(build_scene(sc).model)
