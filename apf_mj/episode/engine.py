"""The episode engine: one episode's lifecycle, in the manner of dm_control's ``Task`` hooks.

::

    ep = Episode(scenario, scene=scene)        # the problem: scenario, start, scene, mode
    fault = ep.initialize_episode(q0)          # the arm at q0, the start and goal checked,
                                               # the planner built (None: the episode can run)
    while ep.outcome is None:
        target = ep.before_step()              # the planner's step (None: it ended the episode)
        if target is None: break
        ep.substeps(target)                    # the physics steps (or one kinematic forward)
        ep.after_step(target)                  # sensing, divergence, the observers, the verdict
    ep.settle()                                # a reached arm settles in physics
    result = ep.result()

:meth:`Episode.run` is that loop; :func:`apf_mj.episode.run_episode`, the sweep workers (one
episode at a time, or many in lockstep: :mod:`apf_mj.episode.batch`), the viewer and teleoperation
use it, and :mod:`apf_mj.dm_env` and :class:`~apf_mj.servo.Servo` share its parts (the planner
problem, the contact counts, the observers). The observers (:mod:`.observers`) each do one job.

Contacts are counted after every physics step (MuJoCo's contact sensors: robot-obstacle,
robot-floor and self-collision); :class:`Contacts` keeps the counts and their first times.
"""

from __future__ import annotations

import time
from typing import cast

import mujoco
import numpy as np

from ..clearance import min_clearance
from ..kinematics import Kinematics
from ..motion import Motion
from ..planners import Planner, make_planner
from ..planners.problem import Problem
from ..rotations import quat_angle
from ..scenario import Scenario
from ..scene import Scene, build_scene
from . import observers as obs
from .result import EpisodeResult, Outcome, Trajectory, timing

__all__ = ["Contacts", "Episode", "at_goal"]


class Contacts:
    """Robot-obstacle, robot-floor and self-collision contacts, counted per physics step."""

    def __init__(self) -> None:
        self.obstacle = 0  # contacts summed over physics steps
        self.steps = 0  # physics steps with at least one robot-obstacle contact
        self.first: float | None = None  # [s] the first robot-obstacle contact
        self.floor = 0
        self.self_ = 0
        self.self_first: float | None = None

    def add(self, n_obstacle: int, n_floor: int, n_self: int, t: float) -> None:
        """One physics step's (or forward's) counts, at time t [s]."""
        if n_obstacle:
            self.obstacle += n_obstacle
            self.steps += 1
            if self.first is None:
                self.first = t
        self.floor += n_floor
        if n_self:
            self.self_ += n_self
            if self.self_first is None:
                self.self_first = t

    @property
    def any(self) -> bool:
        return bool(self.obstacle or self.floor or self.self_)

    def fields(self) -> dict:
        return {
            "contacts": self.obstacle,
            "contact_steps": self.steps,
            "first_contact_time": self.first,
            "floor_contacts": self.floor,
            "self_contacts": self.self_,
        }


class Episode:
    """One episode of ``scenario`` (see the module docstring). Arguments as
    :func:`apf_mj.episode.run_episode`'s, checked there.

    Its attributes read by the observers, the batch driver and callers:

    * ``model``, ``data``: the scene's model and this episode's MjData;
    * ``kin``: the measured arm's kinematics (:meth:`kinematics`: at ``q``);
    * ``q``, ``t``, ``tcp``: the measured joints [rad], the time [s] and the TCP position [m] of
      the last tick;
    * ``steps``: planner steps taken;
    * ``outcome``, ``reason``: how it ended (None while it runs);
    * ``planner``: the planner (None before :meth:`initialize_episode` built it).
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        start_index: int = 0,
        mode: str = "physics",
        scene: Scene | None = None,
        record: bool = False,
        on_tick=None,
        realtime: float | None = None,
        goal_source=None,
    ):
        self.t_wall = time.perf_counter()
        self.scenario = scenario
        self.start_index = start_index
        self.mode = mode
        self.scene = scene or build_scene(scenario)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        self.kin = Kinematics(self.model, scenario.robot_description)
        self.adr = self.kin.joint_qpos_adr
        self.on_tick = on_tick
        self.goal_source = goal_source
        motion = Motion(scenario)
        self.world = obs.World(motion, self.scene)
        self.contacts = Contacts()
        self.divergence = obs.Divergence(physics=mode == "physics")
        self.clearance = obs.Clearance(self.kin, motion.obstacles(0.0), self.world)
        self.path = obs.PathLength()
        self.tracking = obs.GoalTracking(motion.goal_path) if self.world.tracks else None
        self.recorder = (
            obs.Recorder(self.kin.njoints, self.clearance, self.world, goal_source is not None)
            if record
            else None
        )
        self.pacer = obs.Pacer(scenario.simulation.control_period, realtime) if realtime else None
        self.planner: Planner | None = None
        self.q0 = np.zeros(self.kin.njoints)
        self.q = self.q0
        self.t = 0.0
        self.tcp = np.zeros(3)
        self.steps = 0
        self.outcome: str | None = None
        self.reason = ""
        self._timings: list[int] = []
        self._t_tick = 0.0  # the time of the tick being planned
        self._stopped = False  # on_tick returned False
        self._observers: list | None = None
        self.tick = None  # the last tick's measurements (observe) or None
        self._kin_at_q = False  # whether kin is at q (kinematics())

    # ---- the observers --------------------------------------------------------------------
    def observers(self) -> list:
        """The observers, in the order they see each tick (the clearance first)."""
        if self._observers is None:
            out: list = [self.clearance, self.divergence, self.path]
            self._observers = out + [o for o in (self.tracking, self.recorder) if o is not None]
        return self._observers

    def observe(self, target, tracked: bool = False, tick=None) -> None:
        """The measured state of the tick to every observer, then ``on_tick``. ``tracked``:
        the divergence check has already taken this tick's tracking error. ``tick``: the
        measured configuration's :meth:`~apf_mj.clearance.ClearanceMonitor.measure_rows` row,
        then the joints and the time, computed already (the lockstep measures many episodes
        in one call); else measured here from :attr:`data`."""
        if tick is None:
            self.q = self.data.qpos[self.adr]
            self.t = float(self.data.time)
            tick = self.clearance.measure(self)
        else:  # the lockstep's: the joints and the time too (its data is written at the end)
            self.q, self.t = tick[4], tick[5]
        self.tick = tick
        if tick is None:  # no compiled clearance: MuJoCo's kinematics
            self.kin.update(self.q)
            self._kin_at_q = True
            self.tcp = self.kin.tcp_pos()
        else:  # one compiled forward kinematics gave it all (MuJoCo's frames to ~1e-15 m)
            self._kin_at_q = False
            self.tcp = tick[2]
        for o in self.observers():
            o.observe(self, target, tracked)
        if self.on_tick is not None and self.on_tick(self.model, self.data) is False:
            self._stopped = True

    def kinematics(self) -> Kinematics:
        """:attr:`kin` at the last tick's measured joints (updated when first asked)."""
        if not self._kin_at_q:
            self.kin.update(self.q)
            self._kin_at_q = True
        return self.kin

    def sense(self) -> None:
        """The contact sensors' counts after a forward or a physics step."""
        n_obstacle, n_floor, n_self = self.scene.contact_counts(self.data)
        if n_obstacle or n_floor or n_self:
            self.contacts.add(n_obstacle, n_floor, n_self, float(self.data.time))

    # ---- the lifecycle --------------------------------------------------------------------
    def initialize_episode(self, q0) -> tuple[str, str] | None:
        """Put the arm at ``q0`` (its servos holding it), check the start and the goal, build
        the planner. Returns (outcome, reason) when the episode cannot run, else None."""
        self.q0 = q0 = np.asarray(q0, dtype=float)
        data, world = self.data, self.world
        data.qpos[self.adr] = q0
        data.ctrl[:] = q0
        self.scene.move(data, 0.0, world.motion)
        if self.scene.goal_mocap >= 0 and not world.tracks:
            self.scene.set_goal_marker(data, world.goal)
        mujoco.mj_forward(self.model, data)
        self.sense()
        self.observe(q0)
        fault = self._start_fault() or _goal_fault(
            self.scenario, self.kin, world.motion.obstacles(world.motion.duration)
        )
        if fault is not None:
            self.outcome, self.reason = fault
            return fault
        obstacles0 = world.motion.obstacles(0.0)
        problem = Problem.from_scenario(
            self.scenario, self.scene, obstacles=tuple(obstacles0), goal=world.goal
        )
        self.planner = planner = make_planner(problem)
        planner.reset(q0)
        for i in world.moving:  # moving from the start: the planner knows their velocities
            planner.set_obstacle(i, obstacles0[i], world.motion.velocity(i, 0.0))
        self.divergence.start(data)
        self.reason = f"no goal within {self.scenario.planner.max_steps} planner steps"
        if self.pacer is not None:
            self.pacer.restart()
        return None

    def _start_fault(self) -> tuple[str, str] | None:
        c, minimum = self.contacts, self.clearance.minimum
        if c.obstacle or minimum < 0:
            return (
                "start_in_collision",
                f"the start touches an obstacle (clearance {minimum:.4f} m, {c.obstacle} contacts)",
            )
        if c.floor:
            return "start_in_collision", f"the start touches the floor ({c.floor} contacts)"
        if c.self_:
            return (
                "start_in_collision",
                f"the start folds the arm onto itself ({c.self_} contacts)",
            )
        return None

    def before_step(self):
        """The tick's planner step: the goal and the obstacles where they are now, then one
        step. Returns its joint target [rad], or None when the step ended the episode (the goal
        reached, a local minimum it cannot escape, the step budget spent)."""
        if not self.prepare_step():
            return None
        assert self.planner is not None, "initialize_episode first"
        t0 = time.perf_counter_ns()
        info = self.planner.step()
        return self.take_step(info, time.perf_counter_ns() - t0)

    def prepare_step(self) -> bool:
        """Before the planner's step: the goal and the obstacles where they are at the tick's
        time (the lockstep steps many planners between this and :meth:`take_step`). False:
        the step budget is spent (the episode ended)."""
        ps, world, planner = self.scenario.planner, self.world, self.planner
        assert planner is not None, "initialize_episode first"
        if self.steps >= ps.max_steps:
            self.outcome = "step_budget"
            return False
        self.steps += 1
        self._t_tick = self.t  # the last tick's measured time (the lockstep's data lags)
        if self.steps > 1:  # the goal and the obstacles where they are at the tick's time
            world.to_planner(planner, self._t_tick)
        if self.goal_source is not None:
            g = self.goal_source(self.model, self.data)
            if g is not None:
                world.goal = g
                planner.set_goal(g)
        return True

    def take_step(self, info, elapsed_ns: int):
        """After the planner's step ``info`` (which took ``elapsed_ns``): its joint target
        [rad], or None when it ended the episode (reached, or trapped)."""
        ps, world, planner = self.scenario.planner, self.world, self.planner
        assert planner is not None, "initialize_episode first"
        self._timings.append(elapsed_ns)
        if self.recorder is not None:
            self.recorder.event(self._t_tick, info)
        duration = world.motion.duration
        if (
            info.reached
            and self.goal_source is None
            and self._t_tick >= duration - 1e-9  # (the physics clock sums its timesteps)
            and (duration == 0.0 or at_goal(self.kin, info.q, world.goal, ps))
        ):  # (a moving scene: the episode checks the planner's word against the goal now)
            self.outcome, self.reason = "reached", "goal within tolerance"
            self.steps -= 1  # the last step only confirmed the goal
            return None
        if info.trapped:
            self.outcome = "local_minimum"
            # a planner that gives up for another reason says it (the ompl baseline: no path)
            self.reason = getattr(planner, "trap_reason", None) or (
                "local minimum, escape off"
                if not ps.escape
                else f"local minimum after {planner.escapes} escapes"
            )
            return None
        return info.q

    def substeps(self, target) -> None:
        """The tick's physics: ``substeps`` MuJoCo steps toward ``target``, the contacts counted
        after each; kinematic mode: the arm put at ``target``, one forward."""
        model, data, world = self.model, self.data, self.world
        if self.mode == "physics":
            data.ctrl[:] = target
            for _ in range(self.scenario.simulation.substeps):
                world.move(data)
                mujoco.mj_step(model, data)
                self.sense()
        else:
            data.qpos[self.adr] = target
            data.time += self.scenario.simulation.control_period
            world.move(data)
            mujoco.mj_forward(model, data)
            self.sense()

    def after_step(self, target, measured=None, tick=None) -> str | None:
        """After the tick's physics: the divergence check, the observers, the contact verdict,
        the wall-clock pacing. Returns the outcome when the tick ended the episode.
        ``measured``: the tick's (tracking error, joint speed), ``tick``: what the observers
        measure (:meth:`observe`), computed already (lockstep)."""
        why = self.divergence.check(self, target, measured)
        if why is not None:
            self.outcome, self.reason = "diverged", why
            return self.outcome
        self.observe(target, tracked=self.mode == "physics", tick=tick)
        if self._stopped:
            self.outcome, self.reason = "step_budget", "stopped by the caller"
            return self.outcome
        if self.contacts.any:
            self.outcome, self.reason = "collision", self._collision_reason()
            return self.outcome
        if self.pacer is not None:
            self.pacer.tick()
        return None

    def _collision_reason(self) -> str:
        c = self.contacts
        if c.obstacle:
            return f"robot-obstacle contact at t = {c.first:.3f} s"
        if c.floor:
            return f"robot-floor contact at t = {self.data.time:.3f} s"
        return f"self-collision at t = {c.self_first:.3f} s: {_self_pair(self.model, self.data)}"

    def should_terminate(self) -> bool:
        """Whether the episode has ended (its outcome is set)."""
        return self.outcome is not None

    def settle_ticks(self) -> int:
        """Ticks a reached arm settles for in physics (``simulation.settle_time``)."""
        sim = self.scenario.simulation
        if self.outcome != "reached" or self.mode != "physics" or sim.settle_time <= 0:
            return 0
        return int(round(sim.settle_time / sim.control_period))

    def settle_tick(self, target, measured=None, tick=None) -> bool:
        """After one settle tick's physics: False when it ended the settling (diverged, or
        stopped by the caller)."""
        why = self.divergence.check(self, target, measured)
        if why is not None:
            self.outcome, self.reason = "diverged", why + " while settling"
            return False
        self.observe(target, tracked=True, tick=tick)
        return not self._stopped

    def settle(self) -> None:
        """A reached arm holds the goal for ``simulation.settle_time`` in physics; a contact
        then is a collision."""
        n = self.settle_ticks()
        if n == 0:
            return
        assert self.planner is not None
        target = self.planner.q
        for _ in range(n):
            self.substeps(target)
            if not self.settle_tick(target):
                break
        self.end_settle()

    def end_settle(self) -> None:
        if self.outcome == "reached" and self.contacts.any:
            self.outcome, self.reason = "collision", "contact while settling"

    def run(self, q0) -> tuple[EpisodeResult, Trajectory | None]:
        """The whole episode from ``q0``: the lifecycle of the module docstring."""
        if self.initialize_episode(q0) is None:
            while not self.should_terminate():
                target = self.before_step()
                if target is None:
                    break
                self.substeps(target)
                self.after_step(target)
            self.settle()
        return self.result()

    # ---- the result -----------------------------------------------------------------------
    def result(self) -> tuple[EpisodeResult, Trajectory | None]:
        """The episode's :class:`EpisodeResult` (and its trajectory when recording)."""
        data, kin, planner = self.data, self.kin, self.planner
        kin.update(data.qpos[self.adr])
        pos, quat = kin.tcp_pos(), kin.tcp_quat()
        final = self.world.goal if self.goal_source is not None else self.scenario.goal
        fields: dict = {}
        for o in self.observers():
            fields.update(o.fields())
        if self.tracking is None:
            fields.update(tracking_error_p50=None, tracking_error_p95=None, tracking_lag=None)
        result = EpisodeResult(
            scenario=self.scenario.name,
            start_index=self.start_index,
            mode=self.mode,
            outcome=cast("Outcome", self.outcome or "step_budget"),  # one of OUTCOMES
            reason=self.reason,
            steps=self.steps,
            sim_time=float(data.time),
            final_position_error=float(np.linalg.norm(np.asarray(final.position) - pos)),
            final_orientation_error=quat_angle(final.quat, quat),
            **self.contacts.fields(),
            local_minima=planner.local_minima if planner else 0,
            escapes=planner.escapes if planner else 0,
            planner_step_us=timing(self._timings),
            wall_time=time.perf_counter() - self.t_wall,
            start_q=self.q0.tolist(),
            final_q=data.qpos[self.adr].tolist(),
            global_queries=int(getattr(planner, "global_queries", 0)) if planner else 0,
            missed_ticks=self.pacer.missed if self.pacer is not None else None,
            **fields,
        )
        return result, self.recorder.trajectory if self.recorder is not None else None


def at_goal(kin: Kinematics, q, goal, ps) -> bool:
    """Whether the TCP at q is within both tolerances of ``goal`` (a planner that plans to a goal
    it saw once, the ompl baseline, may say "reached" at a goal that has moved since)."""
    kin.update(q)
    pos_err = float(np.linalg.norm(np.asarray(goal.position) - kin.tcp_pos()))
    slack = 1e-9  # MuJoCo's kinematics and the planner's agree to rounding, not to the bit
    return pos_err <= ps.position_tolerance + slack and (
        quat_angle(goal.quat, kin.tcp_quat()) <= ps.orientation_tolerance + slack
    )


def _self_pair(m: mujoco.MjModel, data: mujoco.MjData) -> str:
    """The first self-collision pair in ``data``'s contacts, "capsule_a / capsule_b"."""
    for c in data.contact[: data.ncon]:
        a, b = m.geom(c.geom1).name, m.geom(c.geom2).name
        if a and b and m.geom_contype[c.geom1] == m.geom_contype[c.geom2] == 1:
            return f"{a} / {b}"
    return "two of its links"


def _goal_fault(scenario: Scenario, kin: Kinematics, obstacles=None) -> tuple[str, str] | None:
    """("unreachable" | "goal_in_collision", reason), or None when the goal is usable (among
    ``obstacles``, default the scenario's)."""
    obstacles = scenario.obstacles if obstacles is None else obstacles
    if scenario.goal_q is not None:
        candidates = np.array([scenario.goal_q])
    else:
        from ..robots.ik import ik_all

        candidates = ik_all(scenario.goal.matrix(), kin.robot)
        if len(candidates) == 0:
            return "unreachable", "the goal pose has no inverse-kinematics solution"
    if not obstacles:
        return None
    clearances = []
    for q in candidates:
        kin.update(q)
        clearances.append(min_clearance(kin, obstacles)[0])
    if max(clearances) < 0:
        return (
            "goal_in_collision",
            f"every arm configuration at the goal touches an obstacle "
            f"(best clearance {max(clearances):.4f} m)",
        )
    return None
