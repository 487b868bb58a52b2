"""The ``ompl`` baseline: a global plan, followed in time.

At :meth:`OmplPlanner.reset` it asks the feasibility oracle (:mod:`apf_mj.global_planning.oracle`:
RRT-Connect in joint space from the start to any collision-free IK solution of the goal, the path
simplified, every state and motion checked with ``ompl_margin``) and time-parameterises the path
with ruckig (:mod:`apf_mj.global_planning.trajectory`) within ``ompl_velocity_scale`` times the
robot's joint speed limits, ``ompl_acceleration`` and ``ompl_jerk``, sampled every control period.
Each :meth:`~OmplPlanner.step` then returns the next sample: one step is one control period. The
goal is ``reached`` when the trajectory is done and the flange is within the tolerances (it ends on
an IK solution of the goal, so it is, to 1e-7 m).

When the oracle finds no path (``infeasible`` or ``unknown``) the first step is ``trapped`` and
:attr:`OmplPlanner.trap_reason` says why; the episode ends as ``local_minimum`` with that reason.
The planning time is spent in ``reset`` (:attr:`OmplPlanner.plan_time_ms`), not in the steps.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..rotations import quat_angle
from .base import StepInfo
from .problem import Problem

if TYPE_CHECKING:  # imported lazily at run time (OMPL and Ruckig are optional)
    from ..global_planning.oracle import Feasibility
    from ..global_planning.trajectory import TimedPath

__all__ = ["OmplPlanner"]


class OmplPlanner:
    """The oracle's path, time-parameterised, as a planner with the APF planner's interface.

    Args:
        problem: the robot, obstacles, goal, settings and the control period (one step of the
            timed path); the checks are analytic, on the robot's kinematics.
    """

    def __init__(self, problem: Problem):
        from ..global_planning.oracle import require_ompl
        from ..global_planning.trajectory import require_ruckig
        from ..global_planning.validity import ValidityChecker

        require_ompl()
        require_ruckig()
        settings, goal = problem.settings, problem.goal
        self.settings = settings
        self.goal = goal
        self.obstacles = tuple(problem.obstacles)
        self.control_period = float(problem.control_period)
        self.kin = problem.kinematics()
        self._checkers: dict[float, ValidityChecker] = {}
        self.checker = self._checker(settings.ompl_margin)
        self.goal_pos = np.asarray(goal.position, dtype=float)
        self.goal_quat = np.asarray(goal.quat, dtype=float)
        self.plan: Feasibility | None = None
        self.timed: TimedPath | None = None
        self.trap_reason: str | None = None
        self.plan_time_ms = 0.0
        self.q = np.zeros(self.kin.njoints)
        self._k = 0

    def _checker(self, margin: float):
        """The validity checker of ``margin`` (one per margin of the ladder)."""
        from ..global_planning.validity import ValidityChecker

        if margin not in self._checkers:
            self._checkers[margin] = ValidityChecker(
                self.kin, self.obstacles, margin=margin, floor_height=self.settings.floor_height
            )
        return self._checkers[margin]

    @property
    def local_minima(self) -> int:
        return 0

    @property
    def escapes(self) -> int:
        return 0

    def set_goal(self, goal) -> None:
        """Ignored: the baseline plans once, at :meth:`reset`, to the goal it had then."""

    def set_obstacle(self, index: int, obstacle, velocity=None) -> None:
        """Ignored: the baseline's path is planned once, at :meth:`reset`, around the obstacles
        where they were then (a global planner offline; apf-guided replans)."""

    def reset(self, q0) -> None:
        from ..global_planning.oracle import LADDER, solve_ladder
        from ..global_planning.trajectory import time_parameterise

        s = self.settings
        self.q = np.clip(np.asarray(q0, dtype=float), self.checker.q_min, self.checker.q_max)
        self._k = 0
        self.timed = None
        # down the clearance ladder from ompl_margin to 5 mm, with the goal zone (as the
        # feasibility labels and apf-guided): the path with the largest clearance found
        rungs = tuple(sorted({s.ompl_margin, *(m for m in LADDER if m < s.ompl_margin)}))
        ladder = solve_ladder(
            self.kin.robot,
            self.goal,
            self.obstacles,
            self.q,
            checkers=self._checker,
            ladder=rungs,
            budget=s.ompl_budget,
            seed=s.ompl_seed,
            goal_margin=s.ompl_goal_margin,
            goal_radius=s.ompl_goal_radius,
        )
        self.plan = plan = ladder.answer
        self.plan_time_ms = ladder.time_ms
        if not plan.feasible:
            self.trap_reason = f"no path: {plan.answer}, {plan.reason}"
            return
        self.trap_reason = None
        v_max = s.ompl_velocity_scale * np.asarray(self.kin.robot.velocity_limits, dtype=float)
        assert plan.path is not None  # a feasible answer has a path
        self.timed = time_parameterise(
            plan.path,
            v_max,
            s.ompl_acceleration,
            s.ompl_jerk,
            self.control_period,
            max_ticks=s.max_steps,  # an episode plays no more: memory <= max_steps ticks
        )

    def step(self) -> StepInfo:
        s = self.settings
        self.kin.update(self.q)
        pos_err = float(np.linalg.norm(self.goal_pos - self.kin.tcp_pos()))
        ang_err = quat_angle(self.goal_quat, self.kin.tcp_quat())
        reached = trapped = False
        if self.timed is None:
            trapped = True
        elif self._k < len(self.timed.q):
            self.q = self.timed.q[self._k].copy()
            self._k += 1
        elif pos_err <= s.position_tolerance and ang_err <= s.orientation_tolerance:
            reached = True
        else:  # cannot happen: the path ends on an IK solution of the goal
            trapped = True
            self.trap_reason = (
                f"the trajectory ended {pos_err:.4f} m / {ang_err:.4f} rad from the goal"
            )
        return StepInfo(
            q=self.q.copy(),
            position_error=pos_err,
            orientation_error=ang_err,
            reached=reached,
            n_critical=0,
            min_clearance=float("inf"),
            trapped=trapped,
        )
