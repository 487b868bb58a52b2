"""Each scenario as a dm_control environment (the optional ``[dm]`` extra: dm-control).

``load(name)`` returns a :class:`dm_control.rl.control.Environment` whose physics is the
scenario's scene; reset/step follow dm_env's conventions (``dm_env.TimeStep``), and every spec
(``observation_spec()``, ``action_spec()``) is available before the first ``reset()``.

* Action: the joint targets of the robot's position actuators [rad], one per joint, within the
  joint ranges; one step is one control period (``simulation.control_period``).
* Observation: ``qpos``, ``qvel`` (the measured joints), ``flange_pos``, ``flange_quat`` (w, x,
  y, z), ``tcp_pos``, ``tcp_quat`` (the tool centre point: the flange without a tool),
  ``goal_pos``, ``goal_quat`` (the TCP's goal) and ``min_clearance`` (the smallest link-obstacle
  clearance [m], 10 when there is no obstacle), all float64.
* Reward: minus the TCP's distance to the goal [m] at every step, and on the step of a
  robot-obstacle, robot-floor or self contact minus :attr:`ApfTask.collision_penalty` more. The
  penalty defaults to ``step_limit * (|goal position| + the arm's reach)`` (the reach: the sum of
  its DH lengths |a| + |d|, or of its joint offsets' lengths for an arm from a file, and its
  TCP's offset), an upper bound of what the worst contact-free episode
  loses in all its steps: any episode that ends in a contact returns less than any episode that
  does not (holding still included), so crashing early never pays. ``load(...,
  collision_penalty=X)`` sets another.
* Episode end, dm_env's termination and truncation: a contact ends the episode
  (``StepType.LAST``, discount 0, outcome "collision"), and so does reaching the goal (TCP
  within ``planner.position_tolerance`` and ``planner.orientation_tolerance``: LAST, discount 0,
  outcome "reached"): both are terminations, no value after them. The time limit (``time_limit``,
  default ``planner.max_steps`` control periods: :attr:`ApfTask.step_limit` steps) truncates it:
  LAST with discount 1 (outcome "time_limit"), the state still has a value. A step that both
  terminates and reaches the time limit is a termination. :attr:`ApfTask.outcome` says which.

A moving scene (:mod:`apf_mj.motion`) moves its mocap obstacles to where they are before every
physics step (as the episode engine does; contacts are counted after every physics step too),
``goal_pos`` / ``goal_quat`` are the goal where it is then, and reaching
it terminates the episode only once every path has ended.

:class:`APFPolicy` is the paper's planner as a policy, so ``env = load("paper_gantry")``,
``dm_control.viewer.launch(env, APFPolicy(env))`` shows it in dm_control's viewer.
"""

from __future__ import annotations

import math

import numpy as np

from .checks import check_index, check_number, check_vector, fail
from .errors import ApfMjError, ApfMjTypeError, ApfMjValueError
from .readers.scenario import as_scenario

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

from .episode.engine import Contacts, at_goal
from .episode.observers import Clearance, World
from .kinematics import Kinematics
from .motion import Motion
from .planners import make_planner
from .planners.problem import Problem
from .scenario import Scenario
from .scene import build_scene
from .settings import MAX_SIM_TIME


class ApfTask(suite_base.Task):
    """The scenario's planning problem as a dm_control task (see the module docstring).

    Attributes:
        step_limit: control steps after which the episode is truncated (discount 1).
        collision_penalty: subtracted from the reward of a step with a contact (and the episode
            terminates, discount 0).
        outcome: how the last episode ended: "reached", "collision", "time_limit", or None while
            it runs.
    """

    def __init__(
        self,
        scenario: Scenario,
        start_index: int = 0,
        random=None,
        *,
        step_limit: int | None = None,
        collision_penalty: float | None = None,
    ):
        super().__init__(random=random)
        if not isinstance(scenario, Scenario):
            fail("scenario", "a Scenario (apf_mj.load_scenario)", scenario, ApfMjTypeError)
        self.scenario = scenario.validate()  # one made or changed in code: as a file's
        n_starts = len(scenario.start_configurations())
        self.start_index = check_index(start_index, n_starts, "start_index", "starts")
        if step_limit is None:
            step_limit = scenario.planner.max_steps
        if isinstance(step_limit, (bool, np.bool_)) or not isinstance(
            step_limit, (int, np.integer)
        ):
            fail("step_limit", "a whole number >= 1", step_limit, ApfMjTypeError)
        if step_limit < 1:
            fail("step_limit", "a whole number >= 1", step_limit)
        self.step_limit = int(step_limit)
        if collision_penalty is None:
            collision_penalty = self.step_limit * _distance_bound(scenario)
        self.collision_penalty = check_number(collision_penalty, "collision_penalty", lo=0.0)
        self.scene = build_scene(scenario)
        self.motion = Motion(scenario)
        self.world = World(self.motion, self.scene)
        self.outcome: str | None = None
        self._kin = None
        self._steps = 0
        self.contacts = Contacts()  # this control step's, counted after every physics step

    def _setup(self, physics):
        if self._kin is None or self._kin.model is not physics.model.ptr:
            self._kin = Kinematics(physics.model.ptr, self.scenario.robot_description)
            self._clearance = Clearance(self._kin, self.scenario.obstacles, self.world)
            self._adr = self._kin.joint_qpos_adr
        if isinstance(physics, _Physics):
            physics.task = self  # the engine's per-physics-step hooks: before_substep, sense

    def initialize_episode(self, physics):
        self._setup(physics)
        q0 = self.scenario.start_configurations()[self.start_index]
        with physics.reset_context():
            physics.data.qpos[self._adr] = q0
            physics.data.ctrl[:] = q0
            self.scene.move(physics.data.ptr, 0.0, self.motion)
        self._clearance.monitor.reset()
        self._steps = 0
        self.contacts = Contacts()
        self.outcome = None

    def before_step(self, action, physics):
        # finite, one per actuator (a finite target beyond a range is clamped to it, MuJoCo's
        # ctrlrange; a NaN would end in MuJoCo's PhysicsError, an inf be clamped silently)
        physics.set_control(check_vector(action, "action", physics.model.nu, " [rad]"))
        self._setup(physics)
        self.contacts = Contacts()
        self._steps += 1

    def before_substep(self, data) -> None:
        """Before every physics step: the mocap obstacles where their paths are (the engine's)."""
        self.world.move(data)

    def sense(self, data) -> None:
        """After every physics step: the contact sensors' counts (the engine's
        :class:`~apf_mj.episode.engine.Contacts`), so no physics step's contact is missed."""
        scene = self.scene
        self.contacts.add(
            scene.obstacle_contacts(data),
            scene.floor_contacts(data),
            scene.self_contacts(data),
            float(data.time),
        )

    def goal(self, physics):
        """The goal where it is now (a moving goal follows its path)."""
        return self.motion.goal(float(physics.data.time))

    def after_step(self, physics):
        if not isinstance(physics, _Physics):  # a physics of the caller's: the step's end only
            self.sense(physics.data.ptr)

    @property
    def _contact(self) -> bool:
        return self.contacts.any

    def action_spec(self, physics):
        m = physics.model.ptr
        return specs.BoundedArray(
            (m.nu,),
            float,
            m.actuator_ctrlrange[:, 0],
            m.actuator_ctrlrange[:, 1],
            name="joint_targets",
        )

    def observation_spec(self, physics):
        """The observation's specs, from the model alone (no reset needed)."""
        self._setup(physics)
        n = self._kin.njoints
        shapes = {
            "qpos": (n,),
            "qvel": (n,),
            "flange_pos": (3,),
            "flange_quat": (4,),
            "tcp_pos": (3,),
            "tcp_quat": (4,),
            "goal_pos": (3,),
            "goal_quat": (4,),
            "min_clearance": (1,),
        }
        return {k: specs.Array(s, np.float64, name=k) for k, s in shapes.items()}

    def _measure(self, physics):
        """The TCP's position and orientation (the goal applies to it)."""
        self._setup(physics)
        self._kin.update(physics.data.qpos[self._adr])
        return self._kin.tcp_pos(), self._kin.tcp_quat()

    def get_observation(self, physics):
        pos, quat = self._measure(physics)
        t = float(physics.data.time)
        for i in self.motion.moving:
            self._clearance.monitor.set_obstacle(i, self.world.obstacle(i, t))
        clear = self._clearance.monitor.update(physics.data.qpos[self._adr])
        goal = self.motion.goal(t)
        return {
            "qpos": physics.data.qpos[self._adr].astype(np.float64),
            "qvel": physics.data.qvel[self._kin.joint_dof_adr].astype(np.float64),
            "flange_pos": self._kin.flange_pos().astype(np.float64),
            "flange_quat": self._kin.flange_quat().astype(np.float64),
            "tcp_pos": np.asarray(pos, dtype=np.float64),
            "tcp_quat": np.asarray(quat, dtype=np.float64),
            "goal_pos": np.asarray(goal.position, dtype=np.float64),
            "goal_quat": np.asarray(goal.quat, dtype=np.float64),
            "min_clearance": np.array([clear if np.isfinite(clear) else 10.0], dtype=np.float64),
        }

    def _distance(self, physics) -> float:
        pos, _ = self._measure(physics)
        return float(np.linalg.norm(np.asarray(self.goal(physics).position) - pos))

    def get_reward(self, physics):
        reward = -self._distance(physics)
        return reward - self.collision_penalty if self._contact else reward

    def get_termination(self, physics):
        if self._contact:
            self.outcome = "collision"
            return 0.0
        self._setup(physics)
        if float(physics.data.time) >= self.motion.duration - 1e-9 and at_goal(
            self._kin, physics.data.qpos[self._adr], self.goal(physics), self.scenario.planner
        ):
            self.outcome = "reached"
            return 0.0
        if self._steps >= self.step_limit:
            self.outcome = "time_limit"
            return 1.0
        return None


class _Physics(dm_mujoco.Physics):
    """dm_control's Physics, stepping one physics step at a time with the task's hooks around
    each (the mocap obstacles moved before, the contacts counted after): the episode engine's
    substeps, so the verdict sees every physics step's contacts, not only the control step's
    last."""

    task: ApfTask | None = None

    def step(self, nstep: int = 1) -> None:
        task = self.task
        if task is None:
            super().step(nstep)
            return
        data = self.data.ptr
        for _ in range(nstep):
            task.before_substep(data)
            super().step(1)
            task.sense(data)


def _distance_bound(scenario: Scenario) -> float:
    """An upper bound of the TCP's distance to the goal [m]: |goal| + the arm's reach (the
    base at the origin; the reach: its DH lengths |a| + |d| (a file's arm: its joint offsets'
    lengths), and its TCP's offset)."""
    robot = scenario.robot_description
    if robot.dh is not None:
        reach = float(np.sum(np.abs(robot.dh.a)) + np.sum(np.abs(robot.dh.d)))
    else:  # a chain from a file: its joint offsets' lengths
        assert robot.chain is not None
        reach = float(np.sum(robot.chain.offset_lengths()))
    reach += float(np.linalg.norm(robot.tcp_matrix[:3, 3]))
    return float(np.linalg.norm(scenario.goal.position)) + reach


class APFPolicy:
    """The APF planner as a dm_control policy: ``policy(time_step) -> joint targets``.

    It plans in configuration space from its own target, as :func:`apf_mj.episode.run_episode`
    does; a FIRST time step restarts it from the measured joints. In a moving scene it sees the
    goal and the obstacles where they are at each step, with the obstacles' velocities.
    """

    def __init__(self, env: control.Environment):
        task = env.task
        self._env = env
        self._world = task.world
        self._planner = make_planner(Problem.from_scenario(task.scenario, task.scene))

    def __call__(self, time_step) -> np.ndarray:
        if time_step.first():
            self._planner.reset(time_step.observation["qpos"])
        if self._world.active:  # the engine's: the goal and obstacles where they are now
            self._world.to_planner(self._planner, float(self._env.physics.data.time))
        return self._planner.step().q


def load(
    scenario: str | Scenario,
    start_index: int = 0,
    *,
    time_limit: float | None = None,
    collision_penalty: float | None = None,
    random=None,
) -> control.Environment:
    """A dm_control environment of ``scenario`` (a file, a shipped name, or a Scenario).

    Args:
        start_index: which of the scenario's start configurations every episode starts from
            (0 .. k-1, checked here).
        time_limit: [s] of simulated time after which an episode is truncated (discount 1): a
            finite number > 0 and at most 3600 s (an episode's bound in files,
            :data:`apf_mj.settings.MAX_SIM_TIME`); default ``planner.max_steps`` control
            periods.
        collision_penalty: subtracted from the reward of the step with a contact; default
            ``step_limit * (|goal| + reach)`` (module docstring).
        random: the task's seed or ``numpy.random.RandomState`` (dm_control's convention).

    Raises:
        ApfMjValueError: a bad ``time_limit``, ``collision_penalty`` (ValueError); a
            ``start_index`` the scenario has not (ApfMjIndexError, also an IndexError).
        ApfMjTypeError: an argument of the wrong type.

    Actions must be finite, one per joint (ApfMjValueError at ``step``); a finite target
    beyond a joint's range is clamped to it (the actuators' control range).
    """
    sc = as_scenario(scenario).validate()  # (before its settings are read here)
    sim = sc.simulation
    step_limit = None
    if time_limit is not None:
        time_limit = check_number(
            time_limit, "time_limit", lo=0.0, open_lo=True, hi=MAX_SIM_TIME, unit=" [s]"
        )
        step_limit = max(1, math.ceil(time_limit / sim.control_period - 1e-9))
        if (step_limit - 1) * sim.control_period < sc.motion_duration - 1e-9:
            raise ApfMjValueError(
                f"time_limit: expected at least the paths' end, {sc.motion_duration:g} s (the "
                f"goal counts as reached once they have ended), got {time_limit!r}"
            )
    task = ApfTask(
        sc, start_index, random=random, step_limit=step_limit, collision_penalty=collision_penalty
    )
    physics = _Physics.from_xml_string(task.scene.to_xml())
    # The task ends episodes itself (termination before truncation), so no limit here.
    return control.Environment(physics, task, time_limit=float("inf"), n_sub_steps=sim.substeps)
