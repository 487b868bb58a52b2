"""The episode's observers: small objects with one job each, called by the engine
(:class:`~apf_mj.episode.engine.Episode`) after the start and after every control tick.

Each has ``observe(ep, target, tracked)`` (the tick's measured state is in ``ep``: ``ep.q``,
``ep.t``, ``ep.tcp``, ``ep.tick``; ``ep.kinematics()`` at ``ep.q``) and ``fields()``, the
:class:`~apf_mj.episode.result.EpisodeResult` fields it owns. The engine calls them in the
order of :meth:`Episode.observers`, the order the single-episode loop always had (the clearance
first: the recorder reads it).

* :class:`World`: the moving scene - the goal and the obstacles where they are at a time, handed
  to the planner before each tick and to the mocap bodies before each physics step;
* :class:`Divergence`: the physics has blown up (checked before the contact verdict);
* :class:`Clearance`: the exact minimum clearance over the measured configurations;
* :class:`PathLength`: the measured TCP's path;
* :class:`GoalTracking`: how well the TCP followed a moving goal (:func:`tracking_figures`);
* :class:`Recorder`: the :class:`~apf_mj.episode.result.Trajectory`;
* :class:`Pacer`: a run paced to the wall clock, and its missed deadlines (called at each
  planner tick's end, not in the observers' list).
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

import numpy as np

from ..clearance import ClearanceMonitor
from .result import Trajectory, tracking_figures

if TYPE_CHECKING:
    from .engine import Episode

__all__ = [
    "MAX_JOINT_SPEED",
    "MAX_TRACKING_ERROR",
    "Clearance",
    "Divergence",
    "GoalTracking",
    "Pacer",
    "PathLength",
    "Recorder",
    "World",
    "warnings",
]

#: [rad/s] a joint faster than this means the physics blew up (a UR5 joint does about 3 rad/s).
MAX_JOINT_SPEED = 100.0
#: [rad] a measured joint this far from the planner's target has diverged.
MAX_TRACKING_ERROR = 1.0


def warnings(data) -> int:
    """MuJoCo's warnings so far in ``data`` (vectorised: a Python loop costs ~90 us)."""
    return int(data.warning.number.sum())


class World:
    """The moving scene (:mod:`apf_mj.motion`): the goal and the obstacles where they are at a
    time. The obstacles asked at one time are kept until another time is asked (a tick's end
    is the next tick's start: the clearance monitor's obstacle and the planner's are one)."""

    def __init__(self, motion, scene):
        self.motion = motion
        self.scene = scene
        self.moving = motion.moving  # indices of the obstacles that move
        self.tracks = motion.goal_path is not None
        self.active = bool(self.moving) or self.tracks
        self.goal = motion.goal(0.0)  # the goal now (a moving or teleoperated one changes)
        self._t: float | None = None
        self._seen: dict = {}

    def obstacle(self, i: int, t: float):
        """Obstacle ``i`` where it is at time t [s]."""
        if self._t != t:
            self._seen.clear()
            self._t = t
        if i not in self._seen:
            self._seen[i] = self.motion.obstacle(i, t)
        return self._seen[i]

    def to_planner(self, planner, t: float) -> None:
        """Hand ``planner`` the goal and the moving obstacles where they are at t [s]."""
        if self.tracks:
            self.goal = self.motion.goal(t)
            planner.set_goal(self.goal)
        for i in self.moving:
            planner.set_obstacle(i, self.obstacle(i, t), self.motion.velocity(i, t))

    def move(self, data) -> None:
        """Put the mocap bodies where their paths are at ``data.time`` (before a physics step)."""
        if self.active:
            self.scene.move(data, float(data.time), self.motion)


class Divergence:
    """The simulation has diverged: a MuJoCo warning (NaN or runaway state), a non-finite
    state, a joint faster than :data:`MAX_JOINT_SPEED` or the measured arm more than
    :data:`MAX_TRACKING_ERROR` from the planner's target. Keeps the largest tracking error."""

    def __init__(self, physics: bool):
        self.physics = physics
        self.max_tracking_error = 0.0
        self.warn0 = 0
        self._numbers: np.ndarray | None = None  # a live view of data.warning.number (~5 us anew)

    def start(self, data) -> None:
        """The warnings before the first tick (the start's own do not count)."""
        self._numbers = data.warning.number
        self.warn0 = int(self._numbers.sum())

    def check(self, ep: Episode, target, measured=None) -> str | None:
        """Why the simulation has diverged (a reason), or None. Before the contact verdict.
        ``measured``: (tracking error, joint speed) of the tick, computed already (the lockstep
        computes them for every episode at once: the same reductions)."""
        data = ep.data
        # MuJoCo's own checks (mj_checkPos/Vel/Acc) turn NaN or runaway (> 1e10) states into
        # warnings; a blow-up below that is caught by the state itself. (The lockstep, which
        # passes ``measured``, has checked its rollout's warnings: a tick with one is run
        # again by this engine.)
        if measured is None:
            numbers = self._numbers if self._numbers is not None else data.warning.number
            if int(numbers.sum()) > self.warn0:
                return "simulation diverged (MuJoCo warning: NaN or runaway state)"
        if not self.physics:
            return None if np.isfinite(data.qpos).all() else "simulation diverged (NaN state)"
        if measured is not None:
            err, speed = measured
        else:  # two reductions per tick (NaN propagates through max): a few us, not a dozen
            err = float(np.abs(target - data.qpos[ep.adr]).max())
            speed = float(np.abs(data.qvel).max())
        if err <= MAX_TRACKING_ERROR and speed <= MAX_JOINT_SPEED:
            self.max_tracking_error = max(self.max_tracking_error, err)
            return None
        if not (math.isfinite(err) and math.isfinite(speed)):
            return "simulation diverged (NaN or infinite state)"
        self.max_tracking_error = max(self.max_tracking_error, err)
        if speed > MAX_JOINT_SPEED:
            return f"simulation diverged (joint speed {speed:.3g} rad/s > {MAX_JOINT_SPEED:g})"
        return (
            f"simulation diverged (tracking error {err:.3g} rad > {MAX_TRACKING_ERROR:g}: "
            "the arm does not follow the planner)"
        )

    def observe(self, ep: Episode, target, tracked: bool) -> None:
        if not tracked:  # check() has not taken this tick's tracking error
            self.max_tracking_error = max(
                self.max_tracking_error, float(np.abs(target - ep.q).max())
            )

    def fields(self) -> dict:
        return {"max_tracking_error": self.max_tracking_error}


class Clearance:
    """The exact minimum clearance over the measured configurations
    (:class:`~apf_mj.clearance.ClearanceMonitor`), the obstacles where they are at each tick."""

    def __init__(self, kin, obstacles, world: World):
        self.monitor = ClearanceMonitor(kin, obstacles)
        self.world = world
        self.last = math.inf  # the tick's sampled clearance (the recorder's column)

    def measure(self, ep: Episode):
        """The obstacles where they are at the tick's time, then the measured configuration's
        :meth:`~apf_mj.clearance.ClearanceMonitor.measure_rows` row, or None (no compiled
        clearance: the engine measures with MuJoCo's kinematics)."""
        for i in self.world.moving:  # the clearance to the obstacles where they are now
            self.monitor.set_obstacle(i, self.world.obstacle(i, ep.t))
        monitor = self.monitor
        return monitor.measure_rows(ep.q[None, :])[0] if monitor.compiled else None

    def observe(self, ep: Episode, target, tracked: bool) -> None:
        tick = ep.tick
        if tick is None:
            self.last = self.monitor.update(ep.q, None, ep.kinematics().capsule_frames())
        else:
            self.last = self.monitor.add(ep.q, tick[0], tick[1], tick[3])

    @property
    def minimum(self) -> float:
        return float(self.monitor.minimum)

    def fields(self) -> dict:
        return {"min_clearance": self.minimum, "min_clearance_link": self.monitor.capsule}


class PathLength:
    """The measured TCP's path [m], summed tick to tick."""

    def __init__(self):
        self.length = 0.0
        self._last = None

    def observe(self, ep: Episode, target, tracked: bool) -> None:
        p = ep.tcp
        if self._last is not None:
            a = self._last
            dx, dy, dz = float(p[0] - a[0]), float(p[1] - a[1]), float(p[2] - a[2])
            self.length += math.sqrt(dx * dx + dy * dy + dz * dz)
        self._last = p

    def fields(self) -> dict:
        return {"path_length": self.length}


class GoalTracking:
    """How well the TCP followed a moving goal (a ``[goal_path]``): :func:`tracking_figures`
    over the ticks."""

    def __init__(self, goal_path):
        self.goal_path = goal_path
        self.times: list[float] = []
        self.tcps: list = []

    def observe(self, ep: Episode, target, tracked: bool) -> None:
        self.times.append(ep.t)
        self.tcps.append(ep.tcp)

    def fields(self) -> dict:
        figures = {"p50": None, "p95": None, "lag": None}
        if self.times:
            figures = tracking_figures(self.times, self.tcps, self.goal_path)
        return {
            "tracking_error_p50": figures["p50"],
            "tracking_error_p95": figures["p95"],
            "tracking_lag": figures["lag"],
        }


class Recorder:
    """The episode's :class:`~apf_mj.episode.result.Trajectory`, one row per tick."""

    def __init__(self, njoints: int, clearance: Clearance, world: World, teleoperated: bool):
        self.trajectory = Trajectory(njoints=njoints)
        self.clearance = clearance
        self.world = world
        self.teleoperated = teleoperated

    def event(self, t: float, info) -> None:
        """The planner's events of a step: a local minimum found, an escape started."""
        if info.local_minimum:
            self.trajectory.events.append((t, "local_minimum"))
        if info.escape_started:
            self.trajectory.events.append((t, "escape"))

    def observe(self, ep: Episode, target, tracked: bool) -> None:
        tr, t = self.trajectory, ep.t
        tr.time.append(t)
        tr.q.append(ep.q.copy())
        tr.target.append(np.array(target))
        tr.flange.append(ep.kinematics().flange_pos())
        tr.tcp.append(ep.tcp)
        tr.clearance.append(self.clearance.last)
        tr.contacts.append(ep.scene.obstacle_contacts(ep.data))
        motion = self.world.motion
        if self.teleoperated:
            tr.goal.append(np.asarray(self.world.goal.position, dtype=float))
            tr.goal_quat.append(np.asarray(self.world.goal.quat, dtype=float))
        else:
            tr.goal.append(motion.goal_position(t))
            tr.goal_quat.append(motion.goal_quat(t))
        tr.obstacles.append(motion.centers(t))

    def fields(self) -> dict:
        return {}


class Pacer:
    """Pace the ticks to the wall clock at ``realtime`` x (1: real time); a tick that ends
    after its deadline is a missed one (no burst to catch up: the next period starts then)."""

    def __init__(self, control_period: float, realtime: float):
        self.period = control_period / realtime
        self.deadline = time.perf_counter() + self.period
        self.missed = 0

    def restart(self) -> None:
        """The first tick's deadline, one period from now (after the planner is built)."""
        self.deadline = time.perf_counter() + self.period

    def tick(self) -> None:
        """At a planner tick's end (after its contact verdict): wait for its deadline."""
        now = time.perf_counter()
        if now > self.deadline:
            self.missed += 1
            self.deadline = now + self.period
        else:
            time.sleep(self.deadline - now)
            self.deadline += self.period

    def fields(self) -> dict:
        return {"missed_ticks": self.missed}
