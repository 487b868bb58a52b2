"""Each scenario as a dm_control environment (the optional ``[dm]`` extra: dm-control).

``load(name)`` returns a :class:`dm_control.rl.control.Environment` whose physics is the
scenario's scene; reset/step follow dm_control's conventions (``dm_env.TimeStep``). The action is
the joint targets of the robot's position actuators [rad] (one per joint of the scenario's
robot); the observation holds the measured joints, the flange pose, the goal pose and the
smallest link-obstacle clearance. The reward is minus the flange's distance to the goal [m]; the
episode ends (discount 0) on a robot-obstacle or floor
contact and with discount 1 when the goal is within tolerance. :class:`APFPolicy` is the paper's
planner as a policy, so ``dm_control.viewer.launch(load("paper_gantry"), APFPolicy(...))`` shows
it in dm_control's viewer.
"""

from __future__ import annotations

import numpy as np

from .errors import ApfMjError

__all__ = ["APFPolicy", "ApfTask", "load"]

try:
    from dm_control import mujoco as dm_mujoco
    from dm_control.rl import control
    from dm_control.suite import base as suite_base
    from dm_env import specs
except ImportError as exc:  # pragma: no cover - exercised where dm-control is missing
    raise ApfMjError(
        "the dm_control environment needs dm-control: pip install 'apf-mj[dm]'"
    ) from exc

from .clearance import ClearanceMonitor
from .kinematics import Kinematics
from .planners import make_planner
from .rotations import quat_angle
from .scenario import Scenario, load_scenario
from .scene import build_scene


class ApfTask(suite_base.Task):
    """The scenario's planning problem as a dm_control task."""

    def __init__(self, scenario: Scenario, start_index: int = 0, random=None):
        super().__init__(random=random)
        self.scenario = scenario
        self.start_index = start_index
        self.scene = build_scene(scenario)
        self._kin = None

    def _setup(self, physics):
        if self._kin is None or self._kin.model is not physics.model.ptr:
            self._kin = Kinematics(physics.model.ptr)
            self._monitor = ClearanceMonitor(self._kin, self.scenario.obstacles)
        self._adr = self._kin.joint_qpos_adr

    def initialize_episode(self, physics):
        self._setup(physics)
        q0 = self.scenario.start_configurations()[self.start_index]
        with physics.reset_context():
            physics.data.qpos[self._adr] = q0
            physics.data.ctrl[:] = q0
        self._monitor.reset()

    def before_step(self, action, physics):
        physics.set_control(np.asarray(action, dtype=float))

    def action_spec(self, physics):
        m = physics.model.ptr
        return specs.BoundedArray(
            (m.nu,),
            float,
            m.actuator_ctrlrange[:, 0],
            m.actuator_ctrlrange[:, 1],
            name="joint_targets",
        )

    def _measure(self, physics):
        self._kin.update(physics.data.qpos[self._adr])
        return self._kin.flange_pos(), self._kin.flange_quat()

    def get_observation(self, physics):
        pos, quat = self._measure(physics)
        clear = self._monitor.update(physics.data.qpos[self._adr])
        goal = self.scenario.goal
        return {
            "qpos": physics.data.qpos[self._adr].copy(),
            "qvel": physics.data.qvel[self._kin.joint_dof_adr].copy(),
            "flange_pos": pos,
            "flange_quat": quat,
            "goal_pos": np.asarray(goal.position, dtype=float),
            "goal_quat": np.asarray(goal.quat, dtype=float),
            "min_clearance": np.array([clear if np.isfinite(clear) else 10.0]),
        }

    def get_reward(self, physics):
        pos, _ = self._measure(physics)
        return -float(np.linalg.norm(np.asarray(self.scenario.goal.position) - pos))

    def get_termination(self, physics):
        if self.scene.obstacle_contacts(physics.data.ptr) or self.scene.floor_contacts(
            physics.data.ptr
        ):
            return 0.0
        pos, quat = self._measure(physics)
        ps = self.scenario.planner
        if (
            np.linalg.norm(np.asarray(self.scenario.goal.position) - pos) <= ps.position_tolerance
            and quat_angle(self.scenario.goal.quat, quat) <= ps.orientation_tolerance
        ):
            return 1.0
        return None


class APFPolicy:
    """The APF planner as a dm_control policy: ``policy(time_step) -> joint targets``.

    It plans in configuration space from its own target, as :func:`apf_mj.episode.run_episode`
    does; a FIRST time step restarts it from the measured joints.
    """

    def __init__(self, env: control.Environment):
        task = env.task
        self._planner = make_planner(
            env.physics.model.ptr,
            task.scenario.obstacles,
            task.scenario.goal,
            task.scenario.planner,
            task.scenario.simulation.control_period,
        )

    def __call__(self, time_step) -> np.ndarray:
        if time_step.first():
            self._planner.reset(time_step.observation["qpos"])
        return self._planner.step().q


def load(
    scenario: str | Scenario, start_index: int = 0, *, time_limit: float | None = None, random=None
) -> control.Environment:
    """A dm_control environment of ``scenario`` (a file, a shipped name, or a Scenario)."""
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    task = ApfTask(sc, start_index, random=random)
    physics = dm_mujoco.Physics.from_xml_string(task.scene.to_xml())
    sim = sc.simulation
    if time_limit is None:
        time_limit = sc.planner.max_steps * sim.control_period
    return control.Environment(physics, task, time_limit=time_limit, n_sub_steps=sim.substeps)
