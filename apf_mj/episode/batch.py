"""Many episodes in lockstep: one Python loop per control tick drives N episodes of one scene.

Each tick, every running episode takes its planner step (:meth:`Episode.before_step`), then one
``mujoco.rollout`` call runs the tick's physics steps of all N (MuJoCo's own loop in C: no Python
call per physics step), and each episode reads its rows back: the state after every physics step
(its time) and the sensor data after every physics step (the contact sensors). The observers and
the verdict then run as in the single-episode loop (:meth:`Episode.after_step`).

The verdict stays exactly the single-episode engine's, and so do the rows, because the lockstep
only takes the ticks whose physics cannot differ:

* a physics step's result depends on the solver's warm start only when a constraint is active
  (a contact, a joint at its limit; the scenes have no equality or friction-loss constraints:
  :func:`lockstep_model` checks), and a rollout starts each tick from a zero warm start;
* so an episode whose tick sees any contact (a count in any contact sensor after any of its
  physics steps), a joint within its limit margin, or a state MuJoCo reset (a warning: its
  time jumps) leaves the lockstep and is run again from its start by the single-episode engine.
  Such episodes end in a collision or a divergence anyway; their rows are the single engine's.

What runs in lockstep: physics mode, standing obstacles and goal (no ``[goal_path]``, no
obstacle ``path``), no recording, no ``on_tick``, no pacing, no ``goal_source``: a sweep's
episodes. Everything else runs :meth:`Episode.run`.
"""

from __future__ import annotations

import time
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from .engine import Episode
from .result import EpisodeResult

__all__ = ["lockstep_model", "run_lockstep"]

_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
_CTRL = int(mujoco.mjtState.mjSTATE_CTRL)


def lockstep_model(model: mujoco.MjModel) -> bool:
    """Whether ``model``'s physics steps are free of constraints but contacts and joint limits
    (the ones the lockstep sees): no equality constraints, no friction loss, no tendons."""
    return (
        model.neq == 0
        and model.ntendon == 0
        and not np.any(model.dof_frictionloss)
        and not np.any(model.jnt_actfrclimited)
    )


def can_lockstep(ep: Episode) -> bool:
    """Whether episode ``ep`` (not yet initialised) may run in lockstep (module docstring)."""
    return (
        ep.mode == "physics"
        and not ep.world.active
        and ep.recorder is None
        and ep.on_tick is None
        and ep.pacer is None
        and ep.goal_source is None
        and lockstep_model(ep.model)
    )


class _Lockstep:
    """The arrays of one scene's lockstep: initial states, controls, outputs (grown to the
    batch), and what a tick's rows are checked against."""

    def __init__(self, model: mujoco.MjModel, substeps: int, adr, sensor_adr: np.ndarray):
        self.model = model
        self.substeps = substeps
        self.nstate = mujoco.mj_stateSize(model, _SPEC)
        self.data = mujoco.MjData(model)  # the rollout's own (one thread: the calling one)
        self.warned = 0  # MuJoCo's warnings in it so far
        self.runner = mj_rollout.Rollout(nthread=0)
        self.sensor_adr = sensor_adr
        # joint limits: a limited joint within its margin of a limit has a constraint
        jnt = np.flatnonzero(model.jnt_limited)
        self.limit_qadr = model.jnt_qposadr[jnt]
        self.lo = model.jnt_range[jnt, 0] + model.jnt_margin[jnt]
        self.hi = model.jnt_range[jnt, 1] - model.jnt_margin[jnt]
        self.dt = float(model.opt.timestep)
        self.qadr = np.asarray(adr)  # the robot's joints in qpos
        self.vslice = slice(1 + model.nq, 1 + model.nq + model.nv)  # qvel in the state
        self._n = 0
        self.monitor: Any = None  # the group's measuring clearance monitor (shared)

    def share_clearance(self, episodes: list[Episode]) -> None:
        """Measure the group's configurations in one call per tick when every episode's
        clearance monitor is compiled, with the same robot, samples and obstacles (a scene's
        episodes are): :meth:`~apf_mj.clearance.ClearanceMonitor.measure_rows`."""
        monitors = [ep.clearance.monitor for ep in episodes]
        first = monitors[0]
        if not all(m.compiled for m in monitors):
            return
        key = _packed(first)
        if all(m is first or _packed(m) == key for m in monitors):
            self.monitor = first

    def _grow(self, n: int) -> None:
        if n <= self._n:
            return
        m, k = self.model, self.substeps
        self.state0 = np.zeros((n, self.nstate))
        self.ctrl = np.zeros((n, k, m.nu))
        self.warm = np.zeros((n, m.nv))
        self.states = np.zeros((n, k, self.nstate))
        self.sensors = np.zeros((n, k, m.nsensordata))
        self.models = [m] * n
        self._n = n

    def start(self, episodes: list[Episode]) -> None:
        """The episodes' states after their start (their data, once): the lockstep carries each
        episode's state from tick to tick in :attr:`cur` (rows: the episodes' indices)."""
        self.cur = np.zeros((len(episodes), self.nstate))
        for k, ep in enumerate(episodes):
            mujoco.mj_getState(self.model, ep.data, self.cur[k], _SPEC)

    def step(
        self, ks: list[int], episodes: list[Episode], targets: list
    ) -> tuple[list, list, list]:
        """One tick of physics for ``episodes`` (their indices ``ks`` in :attr:`cur`) toward
        ``targets``. Each exact episode's data gets the tick's time and measured joints (what
        the observers and the result read; the full state stays in :attr:`cur`). Returns, per
        episode, whether the tick was exact (module docstring; False: the episode must be run
        again by the single-episode engine), its (tracking error, joint speed), and what its
        observers measure (:meth:`Episode.observe`'s ``tick``, None: from its data)."""
        n = len(episodes)
        self._grow(n)
        idx = np.asarray(ks)
        state0, states, sensors = self.state0[:n], self.states[:n], self.sensors[:n]
        state0[:] = self.cur[idx]
        target = np.asarray(targets)
        self.ctrl[:n] = target[:, None, :]
        self.runner.rollout(
            self.models[:n],
            [self.data],
            state0,
            self.ctrl[:n],
            control_spec=_CTRL,
            skip_checks=True,
            nstep=self.substeps,
            initial_warmstart=self.warm[:n],
            state=states,
            sensordata=sensors,
            chunk_size=None,
        )
        final = states[:, -1, :]
        exact = self._exact(state0, states, sensors)
        self.cur[idx[exact]] = final[exact]
        q = final[:, 1 + self.qadr]  # the state: time, then qpos
        # the divergence check's two reductions, for all at once (the same per row)
        err = np.abs(target - q).max(axis=1).tolist()
        speed = np.abs(final[:, self.vslice]).max(axis=1).tolist()
        times = final[:, 0].tolist()
        if self.monitor is not None:  # the observers take q and t with the measurements
            rows = self.monitor.measure_rows(np.ascontiguousarray(q))
            ticks: list = [(*r, qj, tj) for r, qj, tj in zip(rows, q, times)]
        else:  # the observers measure from the episodes' data
            ticks = [None] * n
            for j, ep in enumerate(episodes):
                if exact[j]:
                    data = ep.data
                    data.time = times[j]
                    data.qpos[ep.adr] = q[j]
        return exact.tolist(), list(zip(err, speed)), ticks

    def sync(self, ep: Episode, k: int) -> None:
        """Episode ``ep`` (index k) has ended: its data gets its last state (the result reads
        it)."""
        mujoco.mj_setState(self.model, ep.data, self.cur[k], _SPEC)

    def _exact(self, state0, states, sensors) -> np.ndarray:
        """Per episode, whether its tick was exact: no contact counted after any physics step,
        no state reset (a MuJoCo warning sets the time back to 0), no joint within its limit
        margin (:func:`~apf_mj.kernels.batch.exact_rows`); none of the tick's is when the
        rollout raised a MuJoCo warning (its row is not known: each is run again)."""
        n = len(state0)
        warned = int(self.data.warning.number.sum())  # a warning in any row of the rollout
        if warned > self.warned:
            self.warned = warned
            return np.zeros(n, dtype=bool)
        from ..kernels.batch import exact_rows

        exact = np.empty(n, dtype=bool)
        exact_rows(
            state0, states, sensors, self.sensor_adr, self.limit_qadr, self.lo, self.hi,
            self.substeps * self.dt, exact,
        )  # fmt: skip
        return exact


def _packed(monitor) -> bytes:
    """A compiled monitor's packed robot, samples and obstacles, as bytes (equal: the same
    numbers)."""
    c = monitor._fast
    parts = (c._joints, c._capsules, c._samples, c._fields, c._tcp, monitor.samples.half_spacing)
    return b"".join(a.tobytes() for a in parts)


def run_lockstep(episodes: list[Episode], starts: list) -> list[EpisodeResult]:
    """Run ``episodes`` (fresh :class:`Episode` objects of one scene, each accepted by
    :func:`can_lockstep`) from their start configurations ``starts``, in lockstep. Returns
    their results, in order: the same as ``ep.run(q0)`` each, timing fields aside."""
    results: list[EpisodeResult | None] = [None] * len(episodes)
    rerun: list[int] = []
    running: list[int] = []
    for k, (ep, q0) in enumerate(zip(episodes, starts)):
        if ep.initialize_episode(q0) is None:
            running.append(k)
        else:
            results[k] = ep.result()[0]
    if running:
        first = episodes[running[0]]
        lock = _Lockstep(
            first.model,
            first.scenario.simulation.substeps,
            first.adr,
            first.scene.sensor_addresses(),
        )
        lock.share_clearance([episodes[k] for k in running])
        lock.start(episodes)
        settling: dict[int, int] = {}  # episode -> settle ticks left
        rows = _planner_stacks(episodes, running)
        while running:
            ticking, targets = [], []
            for k, target in _targets(episodes, running, settling, rows):
                if target is None:
                    lock.sync(episodes[k], k)
                    results[k] = episodes[k].result()[0]
                else:
                    ticking.append(k)
                    targets.append(target)
            if not ticking:
                break
            exact, measured, ticks = lock.step(ticking, [episodes[k] for k in ticking], targets)
            running = []
            for k, target, ok, m, tick in zip(ticking, targets, exact, measured, ticks):
                if not ok:
                    rerun.append(k)
                elif _after_tick(episodes[k], k, target, settling, m, tick):
                    running.append(k)
                else:
                    lock.sync(episodes[k], k)
                    results[k] = episodes[k].result()[0]
    for k in rerun:  # the single-episode engine, from the start
        ep = episodes[k]
        again = Episode(ep.scenario, start_index=ep.start_index, mode=ep.mode, scene=ep.scene)
        results[k] = again.run(starts[k])[0]
    return [r for r in results if r is not None]


def _planner(ep: Episode) -> Any:
    assert ep.planner is not None, "initialize_episode first"
    return ep.planner


def _planner_stacks(episodes: list[Episode], running: list[int]) -> dict[int, tuple]:
    """episode -> (its :class:`~apf_mj.planners.compiled.PlannerStack`, its row): the compiled
    planners, one stack per layout (a variant's episodes share one), each stepped by one kernel
    call a tick. Other planners are not in the map (they step one by one)."""
    from ..planners.compiled import PlannerStack

    groups: dict[bytes, list[int]] = {}
    for k in running:
        planner = _planner(episodes[k])
        if PlannerStack.compatible(planner):
            groups.setdefault(PlannerStack.layout(planner), []).append(k)
    out: dict[int, tuple] = {}
    for ks in groups.values():
        if len(ks) > 1:
            stack = PlannerStack([_planner(episodes[k]) for k in ks])
            out.update({k: (stack, r) for r, k in enumerate(ks)})
    return out


def _targets(episodes: list[Episode], running: list[int], settling: dict[int, int], rows: dict):
    """(episode, its target for this tick or None when it has ended), for each running one:
    the planners' steps (the stacked ones in one call), or the settle target."""
    out: dict[int, Any] = {}
    planning = []
    for k in running:
        if k in settling:
            out[k] = _planner(episodes[k]).q
        elif episodes[k].prepare_step():
            planning.append(k)
        else:
            out[k] = None
    _step_planners(episodes, planning, rows, out)
    for k in planning:  # a step that ended the episode: a reached one settles first
        if out[k] is None:
            n = episodes[k].settle_ticks()
            if n > 0:
                settling[k] = n
                out[k] = _planner(episodes[k]).q
    return [(k, out[k]) for k in running]


def _step_planners(episodes: list[Episode], planning: list[int], rows: dict, out: dict) -> None:
    """The planner steps of the episodes ``planning``: each stack's in one call, the others one
    by one; each episode's target (or None) into ``out``."""
    by_stack: dict[int, tuple] = {}  # id(stack) -> (stack, [episode], [row])
    for k in planning:
        if k in rows:
            stack, r = rows[k]
            entry = by_stack.setdefault(id(stack), (stack, [], []))
            entry[1].append(k)
            entry[2].append(r)
    for stack, ks, rs in by_stack.values():
        t0 = time.perf_counter_ns()
        infos = stack.step(rs)
        each = (time.perf_counter_ns() - t0) // len(ks)  # the call's time, shared
        for k, info in zip(ks, infos):
            out[k] = episodes[k].take_step(info, each)
    for k in planning:
        if k not in rows:
            t0 = time.perf_counter_ns()
            info = _planner(episodes[k]).step()
            out[k] = episodes[k].take_step(info, time.perf_counter_ns() - t0)


def _after_tick(ep: Episode, k: int, target, settling: dict[int, int], measured, tick) -> bool:
    """The tick's observers and verdict; whether the episode runs on."""
    if k not in settling:
        return ep.after_step(target, measured, tick) is None
    settling[k] -= 1
    if ep.settle_tick(target, measured, tick) and settling[k] > 0:
        return True
    ep.end_settle()
    del settling[k]
    return False
