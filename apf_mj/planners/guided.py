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
   down the clearance ladder: ``ompl_margin``, 1 cm, 5 mm, with the goal zone) for a path from
   where the arm is. At most ``guided_max_queries`` per episode.
2. **Following.** The path is cut into waypoints at most ``guided_waypoint_spacing`` [rad] apart.
   The APF step then attracts the joints toward the current waypoint, T_att = k_j (q_w - q)
   (``guided_k_att_joint``), in place of the Cartesian attraction of Eqs. (8)-(11), with the
   paper's repulsion unchanged (no goal fade, full steps); a waypoint within
   ``guided_advance`` [rad] gives way to the next.
3. **The last stretch.** Within ``guided_handover`` [rad] of the path's last configuration (a
   valid goal configuration, an IK solution of the goal pose) the arm follows the path directly,
   without the field: at most ``step_size`` [rad] a step (the paper's normalised step length),
   waypoint to waypoint, to the goal configuration. The repulsion would hold a goal that lies
   inside the transit margin out of reach (the joint-space equilibrium k_j |q_w - q| =
   |T_rep|); that stretch was checked by the oracle at the goal zone's margin
   (``ompl_goal_margin`` within ``ompl_goal_radius`` of the goal configuration). A stall while
   following a path (the Section 3 test) is met the same way, from where the arm is, when the
   straight segment to the current waypoint keeps 5 mm; else the oracle is asked again. Once an
   obstacle or the goal moves the path is stale: the field follows its waypoints instead.
4. **The escape force** (Section 3) stays: a local minimum for which the oracle finds no path
   (``infeasible`` or ``unknown`` within its budget), or one past the query limit, gets the
   paper's perpendicular escape as before.
5. **The search budget grows after a timeout.** A query searches up to ``ompl_budget`` [s] of
   work per rung of the ladder (:data:`apf_mj.global_planning.oracle.STATES_PER_SECOND`
   configuration checks a second). When RRT-Connect ran out of it at any rung (the answer
   ``unknown``: no path and no proof there is none), the next query's budget doubles, up to
   :data:`BUDGET_GROWTH` times ``ompl_budget``; the budgets an episode grants sum to at most
   ``ompl_budget * guided_max_queries`` (the bound of :data:`apf_mj.settings.MAX_SEARCH_TIME`),
   so a growing budget leaves fewer queries. A start query (1) that timed out is asked again
   at once, from the start, with the grown budget (and the next seed). A choice of ours (the
   paper has no global layer): on MotionBenchMaker's bookshelf (Panda) the queries from a
   trapped configuration deeper in the shelf kept timing out at 3 s.

Each query is seeded ``ompl_seed + k`` (k = the query's number in the episode), and its budget is
work, not wall time, so episodes are the same on every run, machine load and worker count. The
start query is the feasibility label's own query (the same start, goal, seed, budget and
ladder): where the label found a path, so does the episode.
"""

from __future__ import annotations

from collections import deque
from dataclasses import replace

import numpy as np

from ..global_planning.oracle import (
    LADDER,
    START_IN_COLLISION,
    Feasibility,
    goal_configurations,
    solve_ladder,
)
from ..global_planning.validity import ValidityChecker
from ..rotations import quat_angle
from .apf import APFPlanner
from .base import StepInfo
from .compiled import FastAPFPlanner
from .factories import apf
from .problem import Problem

__all__ = ["BUDGET_GROWTH", "GuidedAPFPlanner", "waypoints"]

#: The most an ``unknown`` answer multiplies the next query's budget by (doubling each time).
BUDGET_GROWTH = 4.0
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

    def __init__(self, problem: Problem):
        settings, obstacles, goal = problem.settings, problem.obstacles, problem.goal
        self.settings = settings
        # the APF layer in the implementation asked for, as the registry's "apf" builds it
        # ("reference": the numpy twin, tests/test_subgoal_twin.py)
        self.apf: APFPlanner | FastAPFPlanner = apf(
            replace(problem, settings=replace(settings, algorithm="apf"))
        )
        kin = problem.kinematics()
        self._kin = kin
        self._stale = False
        self.robot = kin.robot
        self.goal = goal
        self.obstacles = tuple(obstacles)
        self._checkers: dict[float, ValidityChecker] = {}
        self.checker = self._checker(settings.ompl_margin)
        self._n = self.robot.njoints
        self._direct = False  # following the path directly (the last stretch, or a stall)
        self._path_stale = False  # an obstacle moved since the path was planned
        self._clear(np.zeros(self._n))  # (no query: the episode's reset(q0) asks, from q0)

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
        """Plan toward ``goal`` from the next step on; the next global query plans to it. A
        goal that moved leaves the path's direct following (its end is the old goal's)."""
        if goal != self.goal:
            self._leave_direct()
        self.goal = goal
        self.apf.set_goal(goal)

    def _leave_direct(self) -> None:
        """The path no longer fits the scene (an obstacle or the goal moved): no direct
        following of it from now on; the field follows its waypoints as before."""
        self._path_stale = True
        if self._direct:
            self._direct = False
            if self._path is not None:
                self.apf.set_subgoal(self._path[self._index])

    def set_obstacle(self, index: int, obstacle, velocity=None) -> None:
        """Obstacle ``index`` moved: the APF layer sees it at once (with its velocity); the
        global layer's next query plans around where it is then (a snapshot: it cannot
        foresee the obstacle's motion)."""
        self.apf.set_obstacle(index, obstacle, velocity)
        self._leave_direct()  # the path was planned among the obstacles as they were
        obstacles = list(self.obstacles)
        obstacles[index] = obstacle
        self.obstacles = tuple(obstacles)
        self._stale = True

    def reset(self, q0) -> None:
        """Start from q0; where the goal configuration nearest q0 is not valid, ask the oracle
        for a path at once (the module docstring, 1)."""
        self._clear(q0)
        if self.settings.guided_max_queries > 0 and self._own_branch_blocked():
            if not self._plan() and self._timed_out and self._can_query():
                self._plan()  # the start query ran out of time: once more, the budget grown

    def _clear(self, q0) -> None:
        """The planner at q0 with no path and no query made."""
        self.apf.reset(q0)
        self._history: deque = deque([self.apf.q.copy()], maxlen=HISTORY)
        self._path: np.ndarray | None = None
        self._index = 0
        self._direct = False
        self._path_stale = False
        self.apf.set_subgoal(None)
        self.global_queries = 0
        self.search_granted = 0.0  # [s] of search budget the queries so far were given
        self._timed_out = False  # the last query ran out of time at some rung ("unknown")
        self._growth = 1.0  # the next query's budget / ompl_budget (doubles after "unknown")
        self.guided = False
        self.last_answer: Feasibility | None = None
        self.trap_reason: str | None = None

    def step(self) -> StepInfo:
        self._advance()
        if self._direct:
            info = self._direct_step()
        else:
            info = self.apf.step()
        self._history.append(self.apf.q.copy())
        if info.local_minimum and self._path is not None and self._go_direct():
            # stalled on a path (the repulsion holds the arm): the rest of the path, checked
            # by the oracle, is followed directly from here
            self.apf.cancel_escape()
            info.escaping = info.escape_started = info.trapped = False
        elif info.local_minimum and self._can_query():
            if self._plan():  # a path: follow it instead of escaping
                self.apf.cancel_escape()
                info.escaping = info.escape_started = info.trapped = False
        self.guided = self._path is not None
        return info

    # -- the direct final approach -------------------------------------------------------------
    def _go_direct(self) -> bool:
        """Follow the rest of the path directly from the arm's q, where the joint-space segment
        from q to the current waypoint keeps the ladder's last margin (5 mm, or the zone's
        margin if smaller): True when switched."""
        if self._path is None or self._path_stale:
            return False  # (an obstacle moved since the path was planned: the field follows)
        q = self.apf.q
        target = self._path[self._index]
        if not self._checker(self._last_rung()).motion_valid(q, target):
            return False
        self._direct = True
        self.apf.set_subgoal(None)
        return True

    def _last_rung(self) -> float:
        """The clearance a directly followed segment keeps: the ladder's last rung (5 mm), or
        the goal zone's or the transit margin where smaller."""
        s = self.settings
        return min(LADDER[-1], s.ompl_margin, s.ompl_goal_margin)

    def _rungs(self) -> tuple[float, ...]:
        """The margins a query tries: ``ompl_margin``, then the ladder's smaller ones."""
        s = self.settings
        return tuple(sorted({s.ompl_margin, *(m for m in LADDER if m < s.ompl_margin)}))

    def _direct_step(self) -> StepInfo:
        """One step along the path, without the field: at most ``step_size`` [rad] toward the
        current waypoint (the paper's normalised step length), the waypoints in turn, to the
        path's end, a goal configuration (an IK solution of the goal pose: reached there)."""
        assert self._path is not None
        s = self.settings
        q = self.apf.q.copy()
        kin = self._kin
        kin.update(q)
        pos_err = float(np.linalg.norm(np.asarray(self.goal.position) - kin.tcp_pos()))
        ang_err = quat_angle(np.asarray(self.goal.quat), kin.tcp_quat())
        last = len(self._path) - 1
        reached = pos_err <= s.position_tolerance and ang_err <= s.orientation_tolerance
        # at the path's end and not at the goal: cannot happen (the end is an IK solution of
        # the goal pose), but if it did, the planner gives up rather than stand still
        stuck = not reached and self._index == last and np.array_equal(q, self._path[last])
        if stuck:
            self.trap_reason = (
                f"the global path ended {pos_err:.4f} m / {ang_err:.4f} rad from the goal"
            )
        if not reached and not stuck:
            budget = s.step_size
            while budget > 0.0:
                d = self._path[self._index] - q
                dist = float(np.linalg.norm(d))
                if dist <= budget:
                    q = self._path[self._index].copy()
                    budget -= dist
                    if self._index == last:
                        break
                    self._index += 1
                else:
                    q = q + d * (budget / dist)
                    budget = 0.0
            self.apf.q = q
        return StepInfo(
            q=self.apf.q.copy(),
            position_error=pos_err,
            orientation_error=ang_err,
            reached=reached,
            n_critical=0,
            min_clearance=float("inf"),
            trapped=stuck,
        )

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

    def _checker(self, margin: float) -> ValidityChecker:
        """The validity checker of ``margin`` (one per margin, rebuilt after obstacles moved)."""
        if self._stale:  # an obstacle moved since the checkers were built
            self._checkers.clear()
            self._stale = False
        if margin not in self._checkers:
            self._checkers[margin] = ValidityChecker(
                self._kin, self.obstacles, margin=margin, floor_height=self.settings.floor_height
            )
        if margin == self.settings.ompl_margin:
            self.checker = self._checkers[margin]
        return self._checkers[margin]

    def _can_query(self) -> bool:
        """Whether the episode may ask once more: fewer than ``guided_max_queries`` queries,
        and search budget left of ``ompl_budget * guided_max_queries`` (the module docstring,
        5)."""
        s = self.settings
        return s.guided_max_queries > self.global_queries and self.search_granted < self._pool

    @property
    def _pool(self) -> float:
        """[s] of search budget one episode may grant: ``ompl_budget * guided_max_queries``
        (``ompl_budget`` > 0, settings.py)."""
        return self.settings.ompl_budget * self.settings.guided_max_queries

    def _query(self, q) -> Feasibility:
        """One global query (it counts once): the oracle down the clearance ladder from
        ``ompl_margin`` (2 cm) to 5 mm, with the goal zone of ``ompl_goal_margin`` and
        ``ompl_goal_radius``; the first path found is the answer. Its budget per rung is
        ``ompl_budget`` times the growth (the module docstring, 5), at most what is left."""
        s = self.settings
        self.global_queries += 1
        budget = min(s.ompl_budget * self._growth, max(0.0, self._pool - self.search_granted))
        self.search_granted += budget
        ladder = solve_ladder(
            self.robot,
            self.goal,
            self.obstacles,
            q,
            budget=budget,
            seed=s.ompl_seed + self.global_queries - 1,
            checkers=self._checker,
            ladder=self._rungs(),
            goal_margin=s.ompl_goal_margin,
            goal_radius=s.ompl_goal_radius,
        )
        self._timed_out = any(a.answer == "unknown" for a in ladder.answers.values())
        if self._timed_out:
            self._growth = min(BUDGET_GROWTH, 2.0 * self._growth)
        self.last_answer = answer = ladder.answer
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
            and self._can_query()
        ):
            history = list(self._history)
            lowest = self._checker(min(self._rungs()))  # a start the query accepts
            for k in range(len(history) - 1, -1, -1):
                if lowest.is_valid(history[k]):
                    back = np.array(history[k:][::-1])  # from the arm back to the valid one
                    answer = self._query(history[k])
                    break
        if not answer.feasible:
            return False
        assert answer.path is not None  # a feasible answer has a path
        path = answer.path if len(back) == 0 else np.vstack([back, answer.path[1:]])
        self._path = waypoints(path, s.guided_waypoint_spacing)
        self._index = 1
        self._direct = False
        self._path_stale = False
        self.apf.detector.clear()  # a new motion: the local-minimum window starts again
        self.apf.set_subgoal(self._path[self._index])
        return True

    def _advance(self) -> None:
        """Move the waypoint along the path; follow its last stretch directly."""
        if self._path is None or self._direct:
            return
        s = self.settings
        q = self.apf.q
        last = len(self._path) - 1
        while self._index < last and np.linalg.norm(self._path[self._index] - q) < s.guided_advance:
            self._index += 1
        if (
            self._index == last
            and np.linalg.norm(self._path[last] - q) < s.guided_handover
            and self._go_direct()
        ):
            return  # the last stretch: straight to the goal configuration, the path's end
        self.apf.set_subgoal(self._path[self._index])
