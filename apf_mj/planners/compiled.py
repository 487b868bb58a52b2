"""The APF planner with its step compiled (numba): the algorithm of the numpy reference
(:class:`apf_mj.planners.apf.APFPlanner`) in one call of :func:`apf_mj.kernels.step.apf_step`.

The reference costs ~200 us a step, nearly all of it numpy's per-call overhead on arrays of 3 to
80 elements; this one a few microseconds. It takes the same inputs and packs them once, at
construction, into the kernels' named layouts (:mod:`apf_mj.kernels.layout`): the robot's DH
table and ranges, its capsules and their samples, one record per repulsive field, the settings
and the goal. Tests hold it to the reference: the same decisions and joints to 1e-12 rad from
every state of the reference's trajectories, for every robot and setting.
"""

from __future__ import annotations

import numpy as np

from ..clearance import CapsuleSamples
from ..kernels.layout import (
    STATE,
    pack_capsules,
    pack_joints,
    pack_params,
    pack_samples,
    pack_self_pairs,
)
from ..kernels.step import apf_step
from ..local_minimum import LocalMinimumDetector
from .base import StepInfo, check_obstacle_update, field_table
from .problem import Problem

__all__ = ["FastAPFPlanner", "PlannerStack"]

_I = {name: i for i, name in enumerate(STATE.names or ())}  # field -> position in .item()


class FastAPFPlanner:
    """The compiled APF planner (see the module docstring); a :class:`~apf_mj.planners.Planner`.

    The first instance in a process compiles the kernels (about 10 s; numba caches them on disk
    for later processes).
    """

    def __init__(self, problem: Problem):
        settings, obstacles, goal = problem.settings, problem.obstacles, problem.goal
        self.settings = settings
        kin = problem.kinematics()
        model = kin.model
        self.robot = kin.robot
        n = self.robot.njoints
        samples = CapsuleSamples(kin, settings.sample_spacing)
        self._joints = pack_joints(self.robot, model)
        self._capsules = pack_capsules(kin)
        self._samples = pack_samples(samples)
        self._link_index = samples.link_index.astype(np.int64)
        self.obstacles = tuple(obstacles)
        self._fields = np.array([f.packed() for f in field_table(obstacles, settings, n)])
        # views into the fields' records, written by set_obstacle
        self._prm, self._vel = self._fields["prm"], self._fields["vel"]
        self._moving = self._fields["moving"]
        self._pairs = pack_self_pairs(self.robot, kin, settings.self_collision)
        self._params = pack_params(settings, goal, self.robot.tcp_matrix)
        self._state = np.zeros(1, STATE)
        self._q_out = np.zeros(n)
        self.detector = LocalMinimumDetector(
            settings.minimum_horizon, n, settings.minimum_threshold
        )
        self.q = np.zeros(n)
        self.reset(np.zeros(n))

    def reset(self, q0) -> None:
        """Start planning from q0 [rad], shape (n,), clamped to the joint ranges."""
        j = self._joints
        self.q = np.clip(np.asarray(q0, dtype=float), j["q_min"], j["q_max"])
        self._state[:] = 0
        self.detector.clear()
        self.steps = 0

    def set_subgoal(self, q_subgoal) -> None:
        """Attract the joints toward ``q_subgoal`` [rad] (apf-guided's waypoints) instead of the
        flange goal, from the next step on; None: back to the Cartesian goal (Eqs. 8-11)."""
        st = self._state[0]
        if q_subgoal is None:
            st["subgoal_mode"] = 0
            return
        st["subgoal"][: len(self.q)] = q_subgoal
        st["subgoal_mode"] = 1

    def set_goal(self, goal) -> None:
        """Plan toward ``goal`` (a :class:`~apf_mj.pose.Pose` of the TCP) from the next step on:
        a moving goal, a teleoperated target. The escape state and the local-minimum window
        carry over."""
        p = self._params[0]
        p["goal_pos"] = np.asarray(goal.position, dtype=float)
        p["goal_quat"] = np.asarray(goal.quat, dtype=float)

    def set_obstacle(self, index: int, obstacle, velocity=None) -> None:
        """Replace obstacle ``index`` (its field: the same kind, moved or resized) from the next
        step on, moving at ``velocity`` [m/s] (None: standing). A moving obstacle's repulsion
        is not faded near the goal and looks ``moving_lookahead`` ahead
        (:func:`apf_mj.kernels.step.repel`)."""
        v = check_obstacle_update(self.obstacles, index, obstacle, velocity)
        obstacles = list(self.obstacles)
        obstacles[index] = obstacle
        self.obstacles = tuple(obstacles)
        # field index = obstacle index (field_table: the obstacles first, then the floor); the
        # kind, influence and links stay, only the packed parameters change
        prm = obstacle.pack()
        row = self._prm[index]
        row[prm.size :] = 0.0
        row[: prm.size] = prm
        self._vel[index] = v
        self._moving[index] = 1 if (v[0] != 0.0 or v[1] != 0.0 or v[2] != 0.0) else 0

    def cancel_escape(self) -> None:
        """Stop the escape force now (apf-guided follows a global path instead)."""
        self._state[0]["escape_left"] = 0

    @property
    def local_minima(self) -> int:
        return int(self._state[0]["local_minima"])

    @property
    def escapes(self) -> int:
        return int(self._state[0]["escapes"])

    def step(self) -> StepInfo:
        """One planner step from the current q; advances it and returns what happened."""
        apf_step(
            self.q,
            self._q_out,
            self._joints,
            self._capsules,
            self._samples,
            self._link_index,
            self._fields,
            self._pairs,
            self._params,
            self._state,
            self.detector.arrays,
        )
        return self._finish()

    def _finish(self, st: tuple | None = None) -> StepInfo:
        """After the kernel: advance q (unless the goal is reached), and what the step did.
        ``st``: the state record as a tuple, read already (a stack reads its rows at once)."""
        if st is None:  # one .item() reads the record (a field at a time costs ~0.4 us each)
            st = self._state[0].item()
        reached = bool(st[_I["reached"]])
        if not reached:
            self.q = self._q_out.copy()
            self.steps += 1
        return StepInfo(
            q=self.q.copy(),
            position_error=st[_I["position_error"]],
            orientation_error=st[_I["orientation_error"]],
            reached=reached,
            n_critical=st[_I["n_critical"]],
            min_clearance=st[_I["min_clearance"]],
            local_minimum=bool(st[_I["local_minimum"]]),
            escaping=bool(st[_I["escaping"]]),
            escape_started=bool(st[_I["escape_started"]]),
            trapped=bool(st[_I["trapped"]]),
            self_clearance=st[_I["self_clearance"]],
            n_moving=st[_I["n_moving"]],
        )


class PlannerStack:
    """Several :class:`FastAPFPlanner` of one robot and one settings layout (a sweep variant's
    episodes), stepped by one kernel call (:func:`apf_mj.kernels.batch.apf_step_rows`).

    Each planner's per-episode arrays (its fields, goal, state and local-minimum window) become
    rows of stacked arrays, and the planner keeps views of its rows: its own methods
    (``set_goal``, ``set_obstacle``, ``set_subgoal``, ``step``) work on as before. Each row's
    step is the single kernel's, so the joints are the same to the bit.
    """

    #: what the planners of one stack share (the robot's packed arrays)
    SHARED = ("_joints", "_capsules", "_samples", "_link_index", "_pairs")

    def __init__(self, planners: list[FastAPFPlanner]):
        key = self.layout(planners[0])
        if any(self.layout(p) != key for p in planners[1:]):
            raise ValueError("the planners differ in their robot, fields or windows")
        self.planners = planners
        self.q = np.stack([p.q for p in planners])
        self.q_out = np.stack([p._q_out for p in planners])
        self.fields = np.stack([p._fields for p in planners])
        self.params = np.concatenate([p._params for p in planners])
        self.state = np.concatenate([p._state for p in planners])
        d = [p.detector for p in planners]
        self.meta = np.concatenate([x.meta for x in d])
        self.qs = np.stack([x.qs for x in d])
        self.steps = np.stack([x.steps for x in d])
        self.sums = np.stack([x.sums for x in d])
        for k, p in enumerate(planners):  # each planner now works on its rows
            p._fields = self.fields[k]
            p._prm, p._vel = p._fields["prm"], p._fields["vel"]
            p._moving = p._fields["moving"]
            p._params = self.params[k : k + 1]
            p._state = self.state[k : k + 1]
            p._q_out = self.q_out[k]
            det = p.detector
            det.meta, det.qs, det.steps, det.sums = (
                self.meta[k : k + 1],
                self.qs[k],
                self.steps[k],
                self.sums[k],
            )

    @classmethod
    def layout(cls, planner: FastAPFPlanner) -> bytes:
        """What planners must share to be stacked: the robot's packed arrays (their bytes) and
        the shapes of the fields and the local-minimum window."""
        parts = [getattr(planner, name) for name in cls.SHARED]
        shapes = (planner._fields.shape, planner.detector.qs.shape)
        return repr(shapes).encode() + b"|".join(
            repr((a.shape, a.dtype.descr)).encode() + a.tobytes() for a in parts
        )

    @staticmethod
    def compatible(planner) -> bool:
        """Whether ``planner`` can join a stack (the compiled APF planner itself)."""
        return type(planner) is FastAPFPlanner

    def step(self, rows) -> list[StepInfo]:
        """One step of each planner ``rows[k]`` (indices into :attr:`planners`), in one call."""
        from ..kernels.batch import apf_step_rows

        for k in rows:
            self.q[k] = self.planners[k].q
        first = self.planners[0]
        apf_step_rows(
            np.asarray(rows, dtype=np.int64),
            self.q,
            self.q_out,
            first._joints,
            first._capsules,
            first._samples,
            first._link_index,
            self.fields,
            first._pairs,
            self.params,
            self.state,
            self.meta,
            self.qs,
            self.steps,
            self.sums,
        )
        records = self.state[rows].tolist()  # every row's record in one call
        return [self.planners[k]._finish(st) for k, st in zip(rows, records)]
