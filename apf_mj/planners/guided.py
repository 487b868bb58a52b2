"""``apf-guided``: the paper's APF as the reactive layer, a global joint-space path as its guide.

The paper calls its planner "successful in local planning as a part of global path planning" and
leaves local minima near the goal open. Most of them are not escapable locally: the goal
configuration on the start's IK branch touches an obstacle or the floor, and only a change of
branch reaches the goal. This planner keeps the paper's APF step (its repulsion, weights, step
and timing: :mod:`apf_mj.kernels.step`) and adds a global view:

1. **When to ask.** At the start, when the goal's IK solution nearest the start in joint space
   is not valid (within ``ompl_margin`` of an obstacle or the floor: a purely local method
   converges to it and cannot occupy it), and whenever the local-minimum test of Section 3 fires
   (while approaching the goal or while following a path), it asks the feasibility oracle
   (:mod:`apf_mj.global_planning.oracle`: RRT-Connect to any collision-free goal configuration,
   with the margin) for a path from where the arm is. At most ``guided_max_queries`` per episode.
2. **Following.** The path is cut into waypoints at most ``guided_waypoint_spacing`` [rad] apart.
   The APF step then attracts the joints toward the current waypoint, T_att = k_j (q_w - q)
   (``guided_k_att_joint``), in place of the Cartesian attraction of Eqs. (8)-(11), with the
   paper's repulsion unchanged (no goal fade, full steps); a waypoint within
   ``guided_advance`` [rad] gives way to the next.
3. **The last stretch.** Within ``guided_handover`` [rad] of the path's last configuration (a
   valid goal configuration) the paper's Cartesian goal attraction takes over again and brings
   the flange to the goal pose on that branch.
4. **The escape force** (Section 3) stays: a local minimum for which the oracle finds no path
   (``infeasible`` or ``unknown`` within ``ompl_budget``), or one past the query limit, gets the
   paper's perpendicular escape as before.

Each query is seeded ``ompl_seed + k`` (k = the query's number in the episode), so episodes are
the same on every run and worker count, as long as each query finishes within its budget.
"""

from __future__ import annotations

from collections import deque
from dataclasses import replace

import mujoco
import numpy as np

from ..global_planning.oracle import START_IN_COLLISION, Feasibility, goal_configurations, solve
from ..global_planning.validity import ValidityChecker
from ..kinematics import Kinematics
from ..settings import PlannerSettings
from .apf import APFPlanner
from .base import StepInfo
from .compiled import FastAPFPlanner

__all__ = ["GuidedAPFPlanner", "waypoints"]

HISTORY = 2000  # planner steps remembered for the way back into the margin (16 s at 125 Hz)
#: Most waypoints of one path (1e6 rows of 7 joints: 56 MB): a longer path at the given spacing
#: is cut more coarsely, evenly (settings.py bounds the spacing at >= 1 mrad, see there).
MAX_GUIDED_WAYPOINTS = 1_000_000


def waypoints(path: np.ndarray, spacing: float) -> np.ndarray:
    """The joint-space path (k, n) with points inserted so that consecutive ones are at most
    ``spacing`` [rad] apart (Euclidean in joint space); the given points are kept. At most
    about :data:`MAX_GUIDED_WAYPOINTS` points: a longer path gets a larger spacing."""
    path = np.asarray(path, dtype=float)
    lengths = np.linalg.norm(np.diff(path, axis=0), axis=1)
    total = float(lengths.sum())
    if total / spacing > MAX_GUIDED_WAYPOINTS - len(path):
        spacing = total / max(1, MAX_GUIDED_WAYPOINTS - len(path))
    counts = [max(1, int(np.ceil(d / spacing))) for d in lengths]
    out = np.empty((1 + sum(counts), path.shape[1]))
    out[0] = path[0]
    k = 1
    for a, b, m in zip(path[:-1], path[1:], counts):
        out[k : k + m] = a + (b - a) * (np.arange(1, m + 1) / m)[:, None]
        k += m
    return out


class GuidedAPFPlanner:
    """The ``apf-guided`` planner (see the module docstring); a
    :class:`~apf_mj.planners.Planner`.

    Attributes:
        global_queries: oracle queries made since the last reset.
        guided: whether the last step followed a global path.
        last_answer: the oracle's last :class:`~apf_mj.global_planning.oracle.Feasibility`.
    """

    def __init__(self, model: mujoco.MjModel, obstacles, goal, settings: PlannerSettings):
        self.settings = settings
        # the APF layer in the implementation asked for, as make_planner picks it for "apf"
        from .. import kernels

        apf_settings = replace(settings, algorithm="apf")
        self.apf: APFPlanner | FastAPFPlanner
        if settings.implementation == "fast" and kernels.available():
            self.apf = FastAPFPlanner(model, obstacles, goal, apf_settings)
        else:  # "reference": the numpy twin (tests/test_subgoal_twin.py)
            self.apf = APFPlanner(model, obstacles, goal, apf_settings)
        kin = Kinematics(model)
        self._kin = kin
        self._stale = False
        self.robot = kin.robot
        self.goal = goal
        self.obstacles = tuple(obstacles)
        self.checker = ValidityChecker(kin, self.obstacles, margin=settings.ompl_margin)
        self._n = self.robot.njoints
        self.reset(np.zeros(self._n))

    # -- the Planner interface ---------------------------------------------------------------
    @property
    def q(self) -> np.ndarray:
        return self.apf.q

    @q.setter
    def q(self, value) -> None:
        self.apf.q = np.asarray(value, dtype=float)

    @property
    def local_minima(self) -> int:
        return self.apf.local_minima

    @property
    def escapes(self) -> int:
        return self.apf.escapes

    def set_goal(self, goal) -> None:
        """Plan toward ``goal`` from the next step on; the next global query plans to it."""
        self.goal = goal
        self.apf.set_goal(goal)

    def set_obstacle(self, index: int, obstacle, velocity=None) -> None:
        """Obstacle ``index`` moved: the APF layer sees it at once (with its velocity); the
        global layer's next query plans around where it is then (a snapshot: it cannot
        foresee the obstacle's motion)."""
        self.apf.set_obstacle(index, obstacle, velocity)
        obstacles = list(self.obstacles)
        obstacles[index] = obstacle
        self.obstacles = tuple(obstacles)
        self._stale = True

    def reset(self, q0) -> None:
        self.apf.reset(q0)
        self._history: deque = deque([self.apf.q.copy()], maxlen=HISTORY)
        self._path: np.ndarray | None = None
        self._index = 0
        self.apf.set_subgoal(None)
        self.global_queries = 0
        self.guided = False
        self.last_answer: Feasibility | None = None
        self.trap_reason = None
        if self.settings.guided_max_queries > 0 and self._own_branch_blocked():
            self._plan()

    def step(self) -> StepInfo:
        self._advance()
        info = self.apf.step()
        self._history.append(self.apf.q.copy())
        if info.local_minimum and self.global_queries < self.settings.guided_max_queries:
            if self._plan():  # a path: follow it instead of escaping
                self.apf.cancel_escape()
                info.escaping = info.escape_started = info.trapped = False
        self.guided = self._path is not None
        return info

    # -- the global layer ----------------------------------------------------------------------
    def _own_branch_blocked(self) -> bool:
        """Whether the goal configuration nearest the start in joint space is not valid."""
        q = self.apf.q
        goals = goal_configurations(
            self.robot, self.goal.matrix(), q, self.checker.q_min, self.checker.q_max
        )
        if len(goals) == 0:
            return False  # the episode's own goal check reports an unreachable goal
        nearest = goals[int(np.argmin(np.linalg.norm(goals - q, axis=1)))]
        return not self.checker.is_valid(nearest)

    def _query(self, q) -> Feasibility:
        s = self.settings
        if self._stale:  # an obstacle moved since the checker was built
            self.checker = ValidityChecker(self._kin, self.obstacles, margin=s.ompl_margin)
            self._stale = False
        self.global_queries += 1
        self.last_answer = answer = solve(
            self.robot,
            self.goal,
            self.obstacles,
            q,
            budget=s.ompl_budget,
            seed=s.ompl_seed + self.global_queries - 1,
            checker=self.checker,
        )
        return answer

    def _plan(self) -> bool:
        """Ask the oracle for a path from the current q; follow it when there is one.

        A trapped arm may already be inside the margin (the oracle then answers "start in
        collision"): the path then starts with the arm's own way back, through the
        configurations it planned, to the latest one that is valid, and the query is made
        from there (one more query)."""
        s = self.settings
        answer = self._query(self.apf.q)
        back = np.empty((0, self._n))
        if (
            not answer.feasible
            and answer.reason.startswith(START_IN_COLLISION)
            and self.global_queries < s.guided_max_queries
        ):
            history = list(self._history)
            for k in range(len(history) - 1, -1, -1):
                if self.checker.is_valid(history[k]):
                    back = np.array(history[k:][::-1])  # from the arm back to the valid one
                    answer = self._query(history[k])
                    break
        if not answer.feasible:
            return False
        assert answer.path is not None  # a feasible answer has a path
        path = answer.path if len(back) == 0 else np.vstack([back, answer.path[1:]])
        self._path = waypoints(path, s.guided_waypoint_spacing)
        self._index = 1
        self.apf.detector.clear()  # a new motion: the local-minimum window starts again
        self.apf.set_subgoal(self._path[self._index])
        return True

    def _advance(self) -> None:
        """Move the waypoint along the path; hand over to the Cartesian goal at its end."""
        if self._path is None:
            return
        s = self.settings
        q = self.apf.q
        last = len(self._path) - 1
        while self._index < last and np.linalg.norm(self._path[self._index] - q) < s.guided_advance:
            self._index += 1
        if self._index == last and np.linalg.norm(self._path[last] - q) < s.guided_handover:
            self._path = None  # the last stretch: the paper's Cartesian attraction again
            self.apf.detector.clear()
            self.apf.set_subgoal(None)
            return
        self.apf.set_subgoal(self._path[self._index])
