"""The planner as a controller for a real control loop, no middleware needed (issue 13).

::

    servo = apf_mj.servo.Servo("ur5", obstacles, goal=pose)   # settings: PlannerSettings()
    servo.reset(q_measured)
    while running:                                 # at the control rate, e.g. 500 Hz - 1 kHz
        servo.set_goal(teleop_pose())              # optional: a moving goal
        servo.set_obstacle(0, replace(ball, center=tracked_center()), velocity=v)  # a moving one
        q_target = servo.step(q_measured)          # send to the position controller

One :meth:`Servo.step` is one step of the planner ``settings.algorithm`` names, built as every
front end builds it (:func:`apf_mj.planners.make_planner` from a :class:`~apf_mj.planners.
Problem`): by default the compiled APF step (:class:`~apf_mj.planners.compiled.FastAPFPlanner`;
``implementation="reference"``: the numpy one), a joint target at most ``step_size`` from the
configuration it starts from; "apf-khatib", "mink", "apf-guided" and "ompl" (where OMPL is
installed) as in an episode. ``step(q_measured)`` starts from the measured joints (closing the
loop on the arm); ``step()`` without an argument starts from its own last target, exactly as an
episode's planner does (tested: the same targets as :func:`apf_mj.episode.run_episode` in
kinematic mode). The APF planners plan on the analytic obstacles with the robot's own model
(no scene is built); mink composes the robot, the obstacles and a floor into a model for its
collision constraints. What a call costs: ``.venv/bin/python benchmarks/servo.py``.

A moving obstacle's velocity matters (:ref:`moving`): its repulsion is not faded
near the goal and looks ``moving_lookahead`` seconds ahead. Pass it to :meth:`Servo.set_obstacle`
when a tracker gives it; without it, the servo estimates it from the centres of two calls on
consecutive steps, ``(c_k - c_{k-1}) / period``. A planner that takes no velocity ignores it, as
in an episode (mink: positions only; ompl: its path is planned once, at :meth:`Servo.reset`).
"""

from __future__ import annotations

import numpy as np

from .checks import check_joints, check_number, fail
from .errors import ApfMjTypeError
from .planners import Problem, make_planner
from .planners.base import StepInfo, check_obstacle_update
from .planners.problem import robot_model
from .pose import Pose
from .robots import Robot, Tool, get_robot
from .scenario import check_obstacles, check_planner
from .settings import PlannerSettings

__all__ = ["Servo"]


class Servo:
    """The planner, one step per call (see the module docstring).

    Args:
        robot: a :class:`~apf_mj.robots.Robot` or a registry name ("ur5", "iiwa7", ...).
        obstacles: the obstacles (:mod:`apf_mj.obstacles`), in the order :meth:`set_obstacle`
            indexes them.
        settings: planner settings (default :class:`~apf_mj.settings.PlannerSettings`):
            ``algorithm`` picks the planner, ``implementation`` the APF's.
        goal: the TCP goal pose (default: the TCP at the robot's home pose).
        tool: a :class:`~apf_mj.robots.Tool` on the flange, or None.
        period: the control period [s] (one step per period), for the velocity estimate of an
            obstacle moved without one.

    Every argument is checked (:mod:`apf_mj.checks`, the rules of scenario files): joints finite
    and of the robot's length, a goal a :class:`~apf_mj.pose.Pose` (finite, within 100 m, a
    quaternion of non-zero norm), obstacle indices in range, the obstacles and the settings as
    a scenario's (:func:`apf_mj.scenario.check_obstacles`, :func:`apf_mj.scenario.check_planner`:
    registered kinds, at most 100, an algorithm of the registry).
    :class:`~apf_mj.errors.ApfMjValueError` (a ValueError), :class:`~apf_mj.errors.
    ApfMjTypeError` (a TypeError) or :class:`~apf_mj.errors.ApfMjIndexError` (a ValueError and
    an IndexError) otherwise.

    Attributes:
        last: the :class:`~apf_mj.planners.base.StepInfo` of the last step (None before).
    """

    def __init__(
        self,
        robot: Robot | str = "ur5",
        obstacles=(),
        settings: PlannerSettings | None = None,
        *,
        goal: Pose | None = None,
        tool: Tool | None = None,
        period: float = 0.008,
    ):
        if not isinstance(robot, (str, Robot)):
            fail("robot", 'a Robot or a robot name ("ur5", ...)', robot, ApfMjTypeError)
        if tool is not None and not isinstance(tool, Tool):
            fail("tool", "a Tool or None", tool, ApfMjTypeError)
        if settings is not None and not isinstance(settings, PlannerSettings):
            fail("settings", "a PlannerSettings or None", settings, ApfMjTypeError)
        self.period = check_number(period, "period", lo=0.0, open_lo=True, unit=" [s]")
        arm = (get_robot(robot) if isinstance(robot, str) else robot).with_tool(tool)
        self.robot = arm
        self.settings = check_planner(settings or PlannerSettings(), "settings")  # as a file's
        model = robot_model(arm)
        jnt = [model.joint(name).id for name in arm.joint_names]
        self._q_min = model.jnt_range[jnt, 0].copy()
        self._q_max = model.jnt_range[jnt, 1].copy()
        if goal is None:
            goal = Pose.from_matrix(arm.tcp_pose(arm.home_q))
        self.goal = _check_goal(goal)
        self._obstacles = check_obstacles(obstacles, "obstacles")  # as a scenario's
        self.problem = Problem(arm, self._obstacles, goal, self.settings, self.period)
        """The :class:`~apf_mj.planners.Problem` the planner was built from."""
        self.planner = make_planner(self.problem)
        """The planner (:class:`~apf_mj.planners.Planner`) ``settings.algorithm`` names."""
        self.last: StepInfo | None = None
        self._steps = 0
        # index -> (step, centre) of the last set_obstacle call, and of the last one before
        # that call's step (the velocity estimate's reference)
        self._last: dict[int, tuple[int, np.ndarray]] = {}
        self._seen: dict[int, tuple[int, np.ndarray]] = {}
        self.reset(arm.home_q)

    @property
    def obstacles(self) -> tuple:
        """The obstacles as the planner sees them now."""
        return self._obstacles

    @property
    def q(self) -> np.ndarray:
        """The last target [rad] (the configuration the next ``step()`` starts from)."""
        return self.planner.q.copy()

    def reset(self, q) -> None:
        """Start from joint configuration q [rad]: clears the local-minimum window and the
        escape. q: one finite angle per joint, each within its joint's range (as a scenario
        file's ``q``; ApfMjValueError otherwise)."""
        self.planner.reset(check_joints(self.robot, q, "q"))
        self.last = None
        self._last, self._seen = {}, {}  # no velocity estimate across a reset

    def set_goal(self, goal: Pose) -> None:
        """Track ``goal`` (the TCP's pose, a :class:`~apf_mj.pose.Pose`) from the next step on."""
        self.goal = _check_goal(goal)
        self.planner.set_goal(goal)

    def set_obstacle(self, index: int, obstacle, velocity=None) -> None:
        """Obstacle ``index`` is now ``obstacle`` (the same kind: moved, turned or resized),
        moving at ``velocity`` [m/s]; None: estimated from the centre of the last call in the
        previous step, (c_k - c_{k-1}) / period, else zero. The obstacle keeps this velocity
        (and its reach) until the next call.

        Raises:
            ApfMjIndexError: ``index`` is not an obstacle's (0 .. n-1).
            ApfMjTypeError: a whole number it is not, or another kind of obstacle.
            ApfMjValueError: a velocity that is not three finite numbers.
        """
        check_obstacle_update(self.obstacles, index, obstacle, velocity)
        centre = np.asarray(getattr(obstacle, "center", (0.0, 0.0, 0.0)), dtype=float)
        seen = self._seen.get(index)  # (step, centre) of the last call before this step
        last = self._last.get(index)
        if last is not None and last[0] < self._steps:
            seen = last  # the last call was in an earlier step: it is the reference now
        if velocity is None and seen is not None and seen[0] == self._steps - 1:
            velocity = (centre - seen[1]) / self.period
        if seen is not None:
            self._seen[index] = seen
        self._last[index] = (self._steps, centre)
        self.planner.set_obstacle(index, obstacle, velocity)
        obstacles = list(self._obstacles)
        obstacles[index] = obstacle
        self._obstacles = tuple(obstacles)

    def step(self, q_measured=None) -> np.ndarray:
        """One planner step; returns the joint target [rad], shape (n,).

        Args:
            q_measured: the arm's measured joints [rad], finite, one per joint; the step starts
                there (clamped to the ranges: a measurement may overshoot a limit a little).
                None: from the last target (open loop, as an episode's planner).
        """
        if q_measured is not None:
            q = check_joints(self.robot, q_measured, "q_measured", in_range=False)
            self.planner.q = np.clip(q, self._q_min, self._q_max)
        self.last = self.planner.step()
        self._steps += 1
        return self.last.q.copy()


def _check_goal(goal) -> Pose:
    """``goal`` if it is a Pose (which checked its values when it was made)."""
    if not isinstance(goal, Pose):
        fail("goal", "a Pose (position, quat)", goal, ApfMjTypeError)
    return goal
