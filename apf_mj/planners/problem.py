"""The explicit planning problem a planner is built from: the robot, the obstacles, the goal, the
motion of a moving scene, the settings and the control period.

Every planner's constructor takes one :class:`Problem` (the registry:
:mod:`apf_mj.planners.registry`), so no planner recovers its robot from a model's MJCF text:
``Servo(replace(UR5, name="my_ur5"))`` plans for that robot as given. A problem built from a
scenario's scene (:meth:`Problem.from_scenario`) carries the scene's compiled model, which the
planners that need the obstacles as MuJoCo geoms (mink's collision constraints) use; without one,
:meth:`Problem.scene_model` composes the robot and the obstacles itself.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import mujoco

from ..pose import Pose
from ..robots import Robot
from ..settings import PlannerSettings, SimulationSettings

if TYPE_CHECKING:
    from ..kinematics import Kinematics
    from ..motion import Motion
    from ..scenario import Scenario
    from ..scene import Scene

__all__ = ["Problem", "robot_model"]

#: (robot, its compiled robot-only model): the last few robots planned for in this process.
_ROBOT_MODELS: list[tuple[Robot, mujoco.MjModel]] = []


def robot_model(robot: Robot) -> mujoco.MjModel:
    """The robot's own compiled model (:func:`apf_mj.robots.mjcf.robot_spec`), cached per robot
    object (a sweep plans thousands of episodes for one robot; compiling costs milliseconds)."""
    for r, m in _ROBOT_MODELS:
        if r is robot:
            return m
    from ..robots.mjcf import robot_spec

    model = robot_spec(robot).compile()
    _ROBOT_MODELS.insert(0, (robot, model))
    del _ROBOT_MODELS[8:]
    return model


@dataclass(frozen=True)
class Problem:
    """What a planner plans: ``robot``'s TCP to ``goal`` among ``obstacles``.

    Attributes:
        robot: the :class:`~apf_mj.robots.Robot` (with its tool, if any).
        obstacles: the obstacles (:mod:`apf_mj.obstacles`), in the order ``set_obstacle``
            indexes them; where they stand at the start.
        goal: the TCP goal :class:`~apf_mj.pose.Pose` at the start.
        settings: the planner settings (``settings.algorithm`` picks the planner).
        control_period: [s] the time one planner step stands for (the ompl baseline follows a
            timed path).
        motion: the scene's :class:`~apf_mj.motion.Motion` (a moving goal or obstacles), or
            None; the episode engine hands the planner the goal and obstacles where they are at
            each tick, so a planner need not read it.
        model: a compiled model that holds this robot (built by
            :func:`apf_mj.robots.mjcf.robot_spec`) and, as ``obstacle_0``.., these obstacles:
            the scenario's scene model. None: the planners compile what they need.
    """

    robot: Robot
    obstacles: tuple = ()
    goal: Pose = field(default_factory=lambda: Pose((0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)))
    settings: PlannerSettings = field(default_factory=PlannerSettings)
    control_period: float = SimulationSettings.control_period
    motion: Motion | None = None
    model: mujoco.MjModel | None = None

    @classmethod
    def from_scenario(
        cls, scenario: Scenario, scene: Scene | None = None, **changes: Any
    ) -> Problem:
        """The problem of ``scenario`` at its start: its robot (with its tool), its obstacles
        where they are at t = 0, its goal, planner settings and control period, and its scene's
        model when ``scene`` is given. ``changes`` replace fields (e.g. ``goal=``)."""
        from ..motion import Motion

        motion = Motion(scenario)
        kw: dict[str, Any] = {
            "robot": scenario.robot_description,
            "obstacles": tuple(motion.obstacles(0.0)),
            "goal": motion.goal(0.0),
            "settings": scenario.planner,
            "control_period": scenario.simulation.control_period,
            "motion": motion if motion.active else None,
            "model": scene.model if scene is not None else None,
        }
        kw.update(changes)
        return cls(**kw)

    def robot_model(self) -> mujoco.MjModel:
        """A compiled model holding the robot: :attr:`model`, else the robot's own."""
        return self.model if self.model is not None else robot_model(self.robot)

    def kinematics(self) -> Kinematics:
        """A new :class:`~apf_mj.kinematics.Kinematics` of :attr:`robot` (on
        :meth:`robot_model`)."""
        from ..kinematics import Kinematics

        return Kinematics(self.robot_model(), self.robot)

    def scene_model(self) -> mujoco.MjModel:
        """A compiled model with the robot and the obstacles as ``obstacle_0``.. (contype 2) and
        a floor: :attr:`model`, else composed from the robot's spec and the obstacles (each a
        mocap body, so that a planner's copy of it can move them)."""
        if self.model is not None:
            return self.model
        from ..robots.mjcf import robot_spec

        spec = robot_spec(self.robot)
        spec.worldbody.add_geom(
            name="floor",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[3, 3, 0.05],
            pos=[0, 0, self.settings.floor_height],
            contype=2,
            conaffinity=1,
        )
        for i, obstacle in enumerate(self.obstacles):
            obstacle.add_to_spec(spec, f"obstacle_{i}")
            spec.body(f"obstacle_{i}").mocap = True  # any may move (set_obstacle: mink)
        model = spec.compile()
        object.__setattr__(self, "model", model)  # composed once per problem
        return model
