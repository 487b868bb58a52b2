"""One planning episode in MuJoCo: the planner drives the position servos, contacts are sensed.

An episode composes the scenario's scene (or reuses one), puts the arm at a start configuration
and, at every control tick (``simulation.control_period``), takes one planner step and writes the
new joint target to the position actuators, then steps the physics. The planner integrates its
own joint target (Eqs. 16-17, as the paper plans in configuration space); the simulated arm
tracks it and MuJoCo's contact sensors judge whether the motion touched an obstacle.

In a moving scene (a ``[goal_path]``, an obstacle ``path``: :mod:`apf_mj.motion`) every tick
first hands the planner the goal and the obstacles where they are at the tick's time, with the
obstacles' velocities; the mocap bodies move with their paths at every physics step. The goal
counts as reached only once every path has ended (before, the planner holds it or tracks it),
and the result has the tracking figures (:func:`tracking_figures`).

``realtime``: the loop is paced to the wall clock (one tick per ``control_period / realtime``
seconds), and a tick that ends after its deadline is counted in ``missed_ticks``.

``mode="kinematic"`` skips the physics: the arm is put at each planned configuration and MuJoCo
only runs collision detection (``mj_forward``) there. Both modes record the same metrics.

Faults are outcomes, never exceptions: see :data:`OUTCOMES`. The simulation has ``diverged`` when
MuJoCo warns (NaN or runaway state), or, checked after every control tick and before the contact
verdict (a blown-up arm flails into everything), when the state is non-finite, a joint moves
faster than :data:`MAX_JOINT_SPEED` (100 rad/s; a UR5 joint manages about 3) or the measured arm
is more than :data:`MAX_TRACKING_ERROR` (1 rad) from the planner's target.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import mujoco
import numpy as np

from .checks import as_scenario, check_index, check_joints, check_number, fail
from .clearance import ClearanceMonitor, min_clearance
from .errors import ApfMjTypeError, ApfMjValueError
from .kinematics import Kinematics
from .motion import Motion
from .planners import make_planner
from .robots import get_robot
from .rotations import quat_angle
from .scenario import Scenario
from .scene import Scene, build_scene

__all__ = [
    "MODES",
    "OUTCOMES",
    "STEP_TIME_KEYS",
    "TRACKING_WARMUP",
    "EpisodeResult",
    "Trajectory",
    "run_episode",
    "tracking_figures",
]

OUTCOMES = (
    "reached",
    "local_minimum",
    "step_budget",
    "collision",
    "diverged",
    "start_in_collision",
    "goal_in_collision",
    "unreachable",
)
MODES = ("physics", "kinematic")
#: The statistics of one planner step in :attr:`EpisodeResult.planner_step_us` [us].
STEP_TIME_KEYS = ("p50", "p98", "p99", "mean", "max")
#: [s] the tracking error's percentiles leave out the first second (the arm catching up).
TRACKING_WARMUP = 1.0
#: [s] the largest lag :func:`tracking_figures` looks for.
MAX_LAG = 2.0
#: [rad/s] a joint faster than this means the physics blew up (a UR5 joint does about 3 rad/s).
MAX_JOINT_SPEED = 100.0
#: [rad] a measured joint this far from the planner's target has diverged.
MAX_TRACKING_ERROR = 1.0


@dataclass
class Trajectory:
    """An episode's time series, one row per control tick (and per settle tick)."""

    time: list = field(default_factory=list)  # [s]
    q: list = field(default_factory=list)  # measured joints [rad], (njoints,) each
    target: list = field(default_factory=list)  # planner targets [rad], (njoints,) each
    flange: list = field(default_factory=list)  # measured flange position [m], (3,) each
    tcp: list = field(default_factory=list)  # measured TCP position [m] (the flange's origin
    # when the robot carries no tool), (3,) each
    clearance: list = field(default_factory=list)  # sampled min clearance [m]
    contacts: list = field(default_factory=list)  # robot-obstacle contacts at the tick
    goal: list = field(default_factory=list)  # the goal position at the tick [m], (3,) each
    goal_quat: list = field(default_factory=list)  # ... and its orientation (w, x, y, z)
    obstacles: list = field(default_factory=list)  # each obstacle's centre [m], (k, 3) each
    events: list = field(default_factory=list)  # (time, "local_minimum" | "escape" | ...)
    njoints: int | None = None  # the robot's joints (None: from the first row)

    def joint_count(self) -> int:
        """The robot's number of joints: :attr:`njoints`, else the length of the first q."""
        if self.njoints is not None:
            return self.njoints
        return len(self.q[0]) if self.q else 0

    def arrays(self) -> dict[str, np.ndarray]:
        """The series as arrays: time (n,), q (n, njoints), target (n, njoints), flange (n, 3),
        ..."""
        return {
            k: np.asarray(getattr(self, k))
            for k in (
                "time",
                "q",
                "target",
                "flange",
                "tcp",
                "clearance",
                "contacts",
                "goal",
                "goal_quat",
                "obstacles",
            )
        }

    def write_csv(self, path, episode: int = 0, *, append: bool = False) -> None:
        """Write (or append) the series as CSV with a header: one row per tick (columns q1..qn
        and target1..targetn for the robot's n joints, then the flange, the TCP, the clearance,
        the contacts, the goal pose ``goal_x, goal_y, goal_z, goal_qw, goal_qx, goal_qy,
        goal_qz`` and each obstacle's centre ``obstacle0_x, obstacle0_y, obstacle0_z, ...``)."""
        import csv

        n = self.joint_count()
        k = len(self.obstacles[0]) if self.obstacles else 0
        cols = (
            ["episode", "time"]
            + [f"q{i}" for i in range(1, n + 1)]
            + [f"target{i}" for i in range(1, n + 1)]
            + ["flange_x", "flange_y", "flange_z", "tcp_x", "tcp_y", "tcp_z", "clearance"]
            + ["contacts"]
            + (["goal_x", "goal_y", "goal_z"] if self.goal else [])
            + (["goal_qw", "goal_qx", "goal_qy", "goal_qz"] if self.goal_quat else [])
            + [f"obstacle{j}_{c}" for j in range(k) for c in "xyz"]
        )
        mode = "a" if append else "w"
        with open(path, mode, newline="") as fh:
            w = csv.writer(fh)
            if not append or fh.tell() == 0:
                w.writerow(cols)
            tcps = self.tcp if len(self.tcp) == len(self.time) else self.flange
            m = len(self.time)
            goals = self.goal if len(self.goal) == m else [()] * m
            quats = self.goal_quat if len(self.goal_quat) == m else [()] * m
            obs = self.obstacles if len(self.obstacles) == m else [np.empty((0, 3))] * m
            for t, q, tg, fl, tp, c, n, g, gq, o in zip(
                self.time,
                self.q,
                self.target,
                self.flange,
                tcps,
                self.clearance,
                self.contacts,
                goals,
                quats,
                obs,
            ):
                w.writerow(
                    [
                        episode,
                        f"{t:.4f}",
                        *(f"{x:.6f}" for x in q),
                        *(f"{x:.6f}" for x in tg),
                        *(f"{x:.6f}" for x in fl),
                        *(f"{x:.6f}" for x in tp),
                        f"{c:.6f}",
                        int(n),
                        *(f"{x:.6f}" for x in g),
                        *(f"{x:.6f}" for x in gq),
                        *(f"{x:.6f}" for x in np.ravel(o)),
                    ]
                )


@dataclass
class EpisodeResult:
    """What an episode did. Every field is in ``apf-mj run --json`` (README, "Episode fields")."""

    scenario: str
    start_index: int
    mode: str
    outcome: str
    reason: str
    steps: int  # planner steps taken
    sim_time: float  # [s] simulated (physics mode) or steps * control_period
    final_position_error: float  # [m] of the measured TCP (the flange without a tool) at the end
    final_orientation_error: float  # [rad]
    contacts: int  # robot-obstacle contacts MuJoCo reported, summed over physics steps
    contact_steps: int  # physics steps with at least one such contact
    first_contact_time: float | None  # [s]
    floor_contacts: int
    self_contacts: int  # contacts between two of the robot's own links (self-collision)
    min_clearance: float  # [m] exact, over the episode's measured configurations
    min_clearance_link: str
    max_tracking_error: float  # [rad] largest |target - measured| over the episode
    local_minima: int
    escapes: int
    path_length: float  # [m] of the measured TCP
    planner_step_us: dict = field(metadata={"keys": STEP_TIME_KEYS})  # [us] of one step
    wall_time: float  # [s]
    start_q: list = field(metadata={"per_joint": True})
    final_q: list = field(metadata={"per_joint": True})
    global_queries: int = 0  # global (oracle) queries the planner made (apf-guided; else 0)
    # Tracking a moving goal (a [goal_path]; None otherwise): the TCP-to-goal distance over the
    # ticks after the first second, p50 and p95 [m], and the lag [s] (tracking_figures)
    tracking_error_p50: float | None = None
    tracking_error_p95: float | None = None
    tracking_lag: float | None = None
    #: ticks that ended after their deadline in a run paced to the wall clock (None: not paced)
    missed_ticks: int | None = None

    def to_dict(self) -> dict:
        d = asdict(self)
        for k, v in d.items():  # JSON has no inf/nan
            if isinstance(v, float) and not math.isfinite(v):
                d[k] = None
        return d

    @property
    def success(self) -> bool:
        return self.outcome == "reached"

    @classmethod
    def flat_columns(cls, njoints: int, exclude=()) -> list[str]:
        """The fields as flat columns, in field order (a sweep's CSV columns): a dict field NAME
        as NAME_KEY for each key its metadata declares (``planner_step_us_p50``...), a per-joint
        list NAME as NAME1..NAMEn for ``njoints`` joints, any other field as its name."""
        cols: list[str] = []
        for f in fields(cls):
            if f.name in exclude:
                continue
            if "keys" in f.metadata:
                cols += [f"{f.name}_{k}" for k in f.metadata["keys"]]
            elif f.metadata.get("per_joint"):
                cols += [f"{f.name}{j}" for j in range(1, njoints + 1)]
            else:
                cols.append(f.name)
        return cols

    def flat(self, exclude=()) -> dict:
        """This result as one flat row in :meth:`flat_columns`' names (:meth:`to_dict`'s values)."""
        d = self.to_dict()
        out: dict = {}
        for f in fields(self):
            if f.name in exclude:
                continue
            v = d[f.name]
            if "keys" in f.metadata:
                out.update({f"{f.name}_{k}": v.get(k) for k in f.metadata["keys"]})
            elif f.metadata.get("per_joint"):
                out.update({f"{f.name}{j}": x for j, x in enumerate(v, 1)})
            else:
                out[f.name] = v
        return out


def _timing(samples_ns: list) -> dict:
    if not samples_ns:
        return dict.fromkeys(STEP_TIME_KEYS)
    a = np.asarray(samples_ns, dtype=float) / 1000.0
    p50, p98, p99 = np.percentile(a, (50, 98, 99))
    return {
        "p50": float(p50),
        "p98": float(p98),
        "p99": float(p99),
        "mean": float(a.mean()),
        "max": float(a.max()),
    }


def tracking_figures(times, tcp, goal_position, warmup: float = TRACKING_WARMUP) -> dict:
    """How well the TCP tracked a moving goal: ``{"p50", "p95", "lag"}``.

    Args:
        times: tick times [s], shape (m,).
        tcp: the measured TCP positions [m], shape (m, 3).
        goal_position: the goal's :class:`~apf_mj.paths.Path3` (vectorised), or its position
            as a function of time [s] -> (3,) [m].
        warmup: ticks before this time [s] are left out (the arm catching up).

    Returns:
        p50 and p95 of |tcp(t) - goal(t)| [m] over the ticks from ``warmup`` on, and the lag
        [s]: the delay tau in [0, MAX_LAG] (a grid of the tick spacing) that minimises the mean of
        |tcp(t) - goal(t - tau)| over the same ticks. None each when no tick is that late.
    """
    t = np.asarray(times, dtype=float)
    p = np.asarray(tcp, dtype=float)
    keep = t >= warmup
    if not keep.any():
        return {"p50": None, "p95": None, "lag": None}
    t, p = t[keep], p[keep]
    from .paths import Path3

    if isinstance(goal_position, Path3):
        at = goal_position.positions_at
    else:

        def at(ts):
            return np.array([goal_position(x) for x in ts])

    err = np.linalg.norm(p - at(t), axis=1)
    p50, p95 = np.percentile(err, (50, 95))
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    lags = np.arange(0.0, MAX_LAG + 1e-12, dt) if dt > 0 else np.zeros(1)
    means = [float(np.linalg.norm(p - at(t - lag), axis=1).mean()) for lag in lags]
    return {"p50": float(p50), "p95": float(p95), "lag": float(lags[int(np.argmin(means))])}


def _warnings(data: mujoco.MjData) -> int:
    # Vectorised: iterating over data.warning in Python costs ~90 us.
    return int(data.warning.number.sum())


def run_episode(
    scenario: Scenario,
    q0=None,
    *,
    start_index: int = 0,
    mode: str = "physics",
    scene: Scene | None = None,
    record: bool = False,
    on_tick=None,
    realtime: float | None = None,
    goal_source=None,
) -> tuple[EpisodeResult, Trajectory | None]:
    """Run one episode of ``scenario``.

    Args:
        scenario: the scenario (or a scenario file or shipped name, loaded).
        q0: start configuration [rad], shape (njoints,), finite and within the joint ranges (as
            a scenario file's ``q``); default: the scenario's start ``start_index``.
        start_index: which of the scenario's start configurations (also reported; with a
            ``q0``, only reported: a whole number >= 0).
        mode: "physics" (MuJoCo dynamics) or "kinematic" (planner only, contacts checked).
        scene: a compiled scene of this scenario to reuse (sweep workers compile once).
        record: also return the :class:`Trajectory`.
        on_tick: called as ``on_tick(model, data)`` after every control tick (the live viewer
            syncs there); returning False stops the episode (outcome ``step_budget``).
        realtime: pace the ticks to the wall clock at this speed (1: real time) and count the
            ticks that missed their deadline (``missed_ticks``); None: as fast as it goes.
        goal_source: called as ``goal_source(model, data)`` before every tick; a Pose it
            returns is the goal from then on (teleoperation: :mod:`apf_mj.teleop`), None keeps
            the goal. The episode then never counts as reached: it runs until ``on_tick``
            stops it or the steps run out.

    Returns:
        (result, trajectory or None).

    Raises:
        ApfMjValueError: a bad ``q0``, ``mode`` or ``realtime``, a scene of another scenario.
        ApfMjIndexError: a ``start_index`` that is not one of the scenario's starts.
        ApfMjTypeError: an argument of the wrong type.
    """
    scenario = as_scenario(scenario)
    if not isinstance(mode, str) or mode not in MODES:
        fail("mode", f"one of {list(MODES)}", mode)
    if realtime is not None:
        realtime = check_number(realtime, "realtime", lo=0.0, open_lo=True, unit=" or None")
    if scene is not None and not isinstance(scene, Scene):
        fail(
            "scene",
            "a Scene of this scenario (apf_mj.scene.build_scene) or None",
            scene,
            ApfMjTypeError,
        )
    for name, fn in (("on_tick", on_tick), ("goal_source", goal_source)):
        if fn is not None and not callable(fn):
            fail(name, "a function or None", fn, ApfMjTypeError)
    if q0 is None:
        starts = scenario.start_configurations()
        start_index = check_index(start_index, len(starts), "start_index", "start configurations")
        q0 = starts[start_index]
    else:
        start_index = check_index(start_index, None, "start_index", "start configurations")
        q0 = check_joints(get_robot(scenario.robot), q0, "q0")
    t_wall = time.perf_counter()
    scene = scene or build_scene(scenario)
    model = scene.model
    sim = scenario.simulation
    ps = scenario.planner
    motion = Motion(scenario)
    if motion.moving != scene.motion.moving:
        raise ApfMjValueError(
            "scene: its moving obstacles (mocap bodies) are not the scenario's: build the scene "
            "of this scenario (apf_mj.scene.build_scene)"
        )
    moving = motion.moving  # indices of the obstacles that move
    tracks = motion.goal_path is not None
    q0 = np.asarray(q0, dtype=float)
    data = mujoco.MjData(model)
    kin = Kinematics(model)  # measured state
    adr = kin.joint_qpos_adr
    obstacles0 = motion.obstacles(0.0)
    monitor = ClearanceMonitor(kin, obstacles0)
    traj = Trajectory(njoints=kin.njoints) if record else None
    goal_now = motion.goal(0.0)
    st: dict[str, Any] = {
        "contacts": 0,
        "contact_steps": 0,
        "first": None,
        "floor": 0,
        "self": 0,
        "self_first": None,
        "track": 0.0,
        "path": 0.0,
        "last_flange": None,
        "missed": 0,
        "times": [],
        "tcps": [],
    }

    def result(outcome, reason, steps, planner=None, timings=()):
        kin.update(data.qpos[adr])
        pos, quat = kin.tcp_pos(), kin.tcp_quat()
        final = goal_now if goal_source is not None else scenario.goal
        pe = float(np.linalg.norm(np.asarray(final.position) - pos))
        oe = quat_angle(final.quat, quat)
        figures = {"p50": None, "p95": None, "lag": None}
        if tracks and st["times"]:
            figures = tracking_figures(st["times"], st["tcps"], motion.goal_path)
        return EpisodeResult(
            scenario=scenario.name,
            start_index=start_index,
            mode=mode,
            outcome=outcome,
            reason=reason,
            steps=steps,
            sim_time=float(data.time),
            final_position_error=pe,
            final_orientation_error=oe,
            contacts=st["contacts"],
            contact_steps=st["contact_steps"],
            first_contact_time=st["first"],
            floor_contacts=st["floor"],
            self_contacts=st["self"],
            min_clearance=float(monitor.minimum),
            min_clearance_link=monitor.capsule,
            max_tracking_error=st["track"],
            local_minima=planner.local_minima if planner else 0,
            escapes=planner.escapes if planner else 0,
            path_length=st["path"],
            planner_step_us=_timing(list(timings)),
            wall_time=time.perf_counter() - t_wall,
            start_q=q0.tolist(),
            final_q=data.qpos[adr].tolist(),
            global_queries=int(getattr(planner, "global_queries", 0)) if planner else 0,
            tracking_error_p50=figures["p50"],
            tracking_error_p95=figures["p95"],
            tracking_lag=figures["lag"],
            missed_ticks=st["missed"] if realtime is not None else None,
        ), traj

    seen: dict = {"t": None}  # the moving obstacles at the last time asked (a tick's end is
    # the next tick's start: the monitor's and the planner's obstacle are one)

    def obstacle_at(i: int, t: float):
        if seen["t"] != t:
            seen.clear()
            seen["t"] = t
        if i not in seen:
            seen[i] = motion.obstacle(i, t)
        return seen[i]

    def sense(target) -> None:
        """Read the contact sensors after a forward or a physics step."""
        n = scene.obstacle_contacts(data)
        if n:
            st["contacts"] += n
            st["contact_steps"] += 1
            if st["first"] is None:
                st["first"] = float(data.time)
        st["floor"] += scene.floor_contacts(data)
        n_self = scene.self_contacts(data)
        if n_self:
            st["self"] += n_self
            if st["self_first"] is None:
                st["self_first"] = float(data.time)

    def diverged(target) -> str | None:
        """Why the simulation has diverged (a reason), or None. Before the contact verdict."""
        # MuJoCo's own checks (mj_checkPos/Vel/Acc) turn NaN or runaway (> 1e10) states into
        # warnings; a blow-up below that is caught by the state itself.
        if _warnings(data) > warn0:
            return "simulation diverged (MuJoCo warning: NaN or runaway state)"
        if mode != "physics":
            return None if np.isfinite(data.qpos).all() else "simulation diverged (NaN state)"
        # Two reductions per tick (NaN propagates through max): a few us, not a dozen.
        err = float(np.abs(target - data.qpos[adr]).max())
        speed = float(np.abs(data.qvel).max())
        if err <= MAX_TRACKING_ERROR and speed <= MAX_JOINT_SPEED:
            st["track"] = max(st["track"], err)  # observe() need not compute it again
            return None
        if not (math.isfinite(err) and math.isfinite(speed)):
            return "simulation diverged (NaN or infinite state)"
        st["track"] = max(st["track"], err)
        if speed > MAX_JOINT_SPEED:
            return f"simulation diverged (joint speed {speed:.3g} rad/s > {MAX_JOINT_SPEED:g})"
        return (
            f"simulation diverged (tracking error {err:.3g} rad > {MAX_TRACKING_ERROR:g}: "
            "the arm does not follow the planner)"
        )

    def observe(target, tracked: bool = False) -> bool:
        """Record the tick; ``tracked``: diverged() has already taken its tracking error."""
        q = data.qpos[adr]
        kin.update(q)
        t = float(data.time)
        if moving:  # the clearance to the obstacles where they are now
            for i in moving:
                monitor.set_obstacle(i, obstacle_at(i, t))
        clear = monitor.update(q)
        if not tracked:
            st["track"] = max(st["track"], float(np.abs(target - q).max()))
        tcp = kin.tcp_pos()
        if st["last_flange"] is not None:
            st["path"] += float(np.linalg.norm(tcp - st["last_flange"]))
        st["last_flange"] = tcp
        if tracks:
            st["times"].append(t)
            st["tcps"].append(tcp)
        if traj is not None:
            traj.time.append(t)
            traj.q.append(q.copy())
            traj.target.append(np.array(target))
            traj.flange.append(kin.flange_pos())
            traj.tcp.append(tcp)
            traj.clearance.append(clear)
            traj.contacts.append(scene.obstacle_contacts(data))
            if goal_source is not None:
                traj.goal.append(np.asarray(goal_now.position, dtype=float))
                traj.goal_quat.append(np.asarray(goal_now.quat, dtype=float))
            else:
                traj.goal.append(motion.goal_position(t))
                traj.goal_quat.append(motion.goal_quat(t))
            traj.obstacles.append(motion.centers(t))
        return on_tick is None or on_tick(model, data) is not False

    # ---- the start and the goal --------------------------------------------------------
    data.qpos[adr] = q0
    data.ctrl[:] = q0
    scene.move(data, 0.0, motion)
    if scene.goal_mocap >= 0 and not tracks:
        scene.set_goal_marker(data, goal_now)
    mujoco.mj_forward(model, data)
    sense(q0)
    observe(q0)
    if st["contacts"] or monitor.minimum < 0:
        return result(
            "start_in_collision",
            f"the start touches an obstacle (clearance {monitor.minimum:.4f} m, "
            f"{st['contacts']} contacts)",
            0,
        )
    if st["floor"]:
        return result(
            "start_in_collision", f"the start touches the floor ({st['floor']} contacts)", 0
        )
    if st["self"]:
        return result(
            "start_in_collision", f"the start folds the arm onto itself ({st['self']} contacts)", 0
        )
    # the goal where it ends, among the obstacles where they end
    goal_fault = _goal_fault(scenario, kin, motion.obstacles(motion.duration))
    if goal_fault is not None:
        return result(*goal_fault, 0)

    planner = make_planner(model, obstacles0, goal_now, ps, sim.control_period)
    planner.reset(q0)
    for i in moving:  # moving from the start: the planner knows their velocities
        planner.set_obstacle(i, obstacles0[i], motion.velocity(i, 0.0))
    timings: list[int] = []
    substeps = sim.substeps
    warn0 = _warnings(data)
    outcome, reason = "step_budget", f"no goal within {ps.max_steps} planner steps"
    steps = 0
    period = sim.control_period / realtime if realtime is not None else 0.0
    deadline = time.perf_counter() + period
    for steps in range(1, ps.max_steps + 1):
        t_tick = float(data.time)
        if steps > 1:  # the goal and the obstacles where they are at the tick's time
            if tracks:
                goal_now = motion.goal(t_tick)
                planner.set_goal(goal_now)
            for i in moving:
                planner.set_obstacle(i, obstacle_at(i, t_tick), motion.velocity(i, t_tick))
        if goal_source is not None:
            g = goal_source(model, data)
            if g is not None:
                goal_now = g
                planner.set_goal(g)
        t0 = time.perf_counter_ns()
        info = planner.step()
        timings.append(time.perf_counter_ns() - t0)
        if traj is not None:
            if info.local_minimum:
                traj.events.append((float(data.time), "local_minimum"))
            if info.escape_started:
                traj.events.append((float(data.time), "escape"))
        if (
            info.reached
            and goal_source is None
            and t_tick >= motion.duration - 1e-9  # (the physics clock sums its timesteps)
            and (motion.duration == 0.0 or _at_goal(kin, info.q, goal_now, ps))
        ):  # (a moving scene: the episode checks the planner's word against the goal now)
            outcome, reason = "reached", "goal within tolerance"
            steps -= 1  # the last step only confirmed the goal
            break
        if info.trapped:
            outcome = "local_minimum"
            # a planner that gives up for another reason says it (the ompl baseline: no path)
            reason = getattr(planner, "trap_reason", None) or (
                "local minimum, escape off"
                if not ps.escape
                else f"local minimum after {planner.escapes} escapes"
            )
            break
        target = info.q
        if mode == "physics":
            data.ctrl[:] = target
            for _ in range(substeps):
                if moving or tracks:
                    scene.move(data, float(data.time), motion)
                mujoco.mj_step(model, data)
                sense(target)
        else:
            data.qpos[adr] = target
            data.time += sim.control_period
            if moving or tracks:
                scene.move(data, float(data.time), motion)
            mujoco.mj_forward(model, data)
            sense(target)
        why = diverged(target)
        if why is not None:
            outcome, reason = "diverged", why
            break
        if not observe(target, tracked=mode == "physics"):
            outcome, reason = "step_budget", "stopped by the caller"
            break
        if st["contacts"] or st["floor"] or st["self"]:
            outcome = "collision"
            if st["contacts"]:
                reason = f"robot-obstacle contact at t = {st['first']:.3f} s"
            elif st["floor"]:
                reason = f"robot-floor contact at t = {data.time:.3f} s"
            else:
                reason = (
                    f"self-collision at t = {st['self_first']:.3f} s: {_self_pair(model, data)}"
                )
            break
        if realtime is not None:  # pace to the wall clock; a late tick is a missed one
            now = time.perf_counter()
            if now > deadline:
                st["missed"] += 1
                deadline = now + period  # start the next period now: no burst to catch up
            else:
                time.sleep(deadline - now)
                deadline += period
    else:
        steps = ps.max_steps

    if outcome == "reached" and mode == "physics" and sim.settle_time > 0:
        target = planner.q
        for _ in range(int(round(sim.settle_time / sim.control_period))):
            for _ in range(substeps):
                if moving or tracks:
                    scene.move(data, float(data.time), motion)
                mujoco.mj_step(model, data)
                sense(target)
            why = diverged(target)
            if why is not None:
                outcome, reason = "diverged", why + " while settling"
                break
            if not observe(target, tracked=True):
                break
        if outcome == "reached" and (st["contacts"] or st["floor"] or st["self"]):
            outcome = "collision"
            reason = "contact while settling"
    return result(outcome, reason, steps, planner, timings)


def _at_goal(kin: Kinematics, q, goal, ps) -> bool:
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
        from .robots.ik import ik_all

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
