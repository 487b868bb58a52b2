"""The feasibility oracle: is there a collision-free joint-space path from a start configuration
to *any* arm configuration at the goal pose?

1. The start must be valid (:class:`~apf_mj.global_planning.validity.ValidityChecker`, with the
   margin), else ``infeasible``: "start in collision".
2. The goal pose's IK solutions (every branch; none: ``infeasible``, "the goal pose has no IK
   solution"), each joint shifted by the multiple of 2 pi nearest the start's angle that keeps it
   within its range; the valid ones are the goal configurations (none: ``infeasible``, "no
   collision-free goal configuration").
   With a goal zone (``goal_margin``, ``goal_radius``: :func:`solve`) the goal configurations,
   and the states near them, keep the zone's smaller margin.
3. One RRT-Connect query (OMPL) in joint space from the start to any of them (``ob.GoalStates``),
   with the checker's states and motions, within ``budget`` (:data:`STATES_PER_SECOND`: a
   budget of work, not of wall time): a path is simplified
   (OMPL's vertex reduction and rope shortcutting, with the same checks), verified again edge
   by edge, and the answer is
   ``feasible``; no path within the budget is ``unknown`` (not a proof of infeasibility).

:func:`solve_ladder` asks down the clearance ladder (:data:`LADDER`: 2 cm, 1 cm, 5 mm) until a
rung has a path: a problem's label is ``feasible`` when there is a path keeping 5 mm, and its
``feasible_margin`` the largest rung with one.

OMPL's random numbers are seeded from ``seed`` before any of its objects exists, and the search
stops after a number of configuration checks, not after a time, so the same problem and seed
give the same answer and path in every run and process, on a busy machine as on a quiet one
(unless the wall-clock backstop, :data:`WALL_FACTOR` times the budget, stops it first).
Every OMPL object lives inside :func:`plan_path` only, so nanobind reports no leaked references
at interpreter exit.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ApfMjError
from .validity import ValidityChecker

__all__ = [
    "ANSWERS",
    "LADDER",
    "Feasibility",
    "Ladder",
    "check_feasibility",
    "goal_configurations",
    "plan_path",
    "require_ompl",
    "solve",
    "solve_ladder",
]

#: The oracle's answers.
ANSWERS = ("feasible", "infeasible", "unknown")
#: A query's budget is work: ``budget`` [s] allows ``budget * STATES_PER_SECOND`` configuration
#: checks (states and the states of motion checks, :attr:`ValidityChecker.states_checked`), so
#: that its answer does not depend on the machine's speed or load. A choice of ours: with a
#: wall-clock budget, a query at the edge of its budget answered "feasible" when it labelled a
#: problem and "unknown" when apf-guided asked the same query (same seed) in an episode on a
#: busier machine (MotionBenchMaker's bookshelf, Panda). 150,000 checks per second: the
#: checker's rate in long searches among the Panda's bookshelf (120,000-127,000 checks/s on the
#: 2-core development machine; the UR5's gantry searches check 230,000/s and more).
STATES_PER_SECOND = 150_000
#: The wall-clock backstop: a query stops after ``WALL_FACTOR * budget + WALL_SLACK`` seconds
#: even with checks left (a machine a quarter as fast; the slack covers OMPL's set-up, some
#: milliseconds, for the smallest budgets); only then can its answer differ.
WALL_FACTOR = 4.0
WALL_SLACK = 0.5  # [s]
#: Reasons of an ``infeasible`` answer.
START_IN_COLLISION = "start in collision"
NO_IK = "the goal pose has no IK solution"
NO_FREE_GOAL = "no collision-free goal configuration"


def require_ompl() -> tuple[Any, Any, Any]:
    """OMPL's Python modules (base, geometric, util), or an ApfMjError naming the extra."""
    try:
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou
    except ImportError:
        raise ApfMjError(
            "global planning needs OMPL: pip install 'apf-mj[plan]' (or pip install ompl ruckig)"
        ) from None
    return ob, og, ou


@dataclass
class Feasibility:
    """The oracle's answer for one start and goal.

    Attributes:
        answer: "feasible", "infeasible" or "unknown" (no path within the budget).
        reason: a sentence (for "infeasible": one of the reasons in the module docstring first).
        path: the simplified joint-space path [rad], shape (k, n), start first, a goal
            configuration last; None unless feasible.
        time_ms: wall time of the whole query [ms] (checks, IK, OMPL set-up, search,
            simplification, verification; not building the checker).
        ik_solutions: the goal pose's IK solutions.
        goal_configurations: how many of them are valid (the query's goals).
        margin: [m] the clearance the path keeps (see ValidityChecker).
        seed: OMPL's seed.
        budget: [s] the search's time limit.
        states_checked: configurations the checker evaluated.
        start_q: [rad] the start.
        search_ms: [ms] of RRT-Connect's search (0 when it did not run).
        simplify_ms: [ms] of the path's simplification (0 when it did not run).
    """

    answer: str
    reason: str
    path: np.ndarray | None
    time_ms: float
    ik_solutions: int
    goal_configurations: int
    margin: float
    seed: int
    budget: float
    states_checked: int
    start_q: list = field(default_factory=list)
    search_ms: float = 0.0
    simplify_ms: float = 0.0

    @property
    def feasible(self) -> bool:
        return self.answer == "feasible"

    def to_dict(self) -> dict:
        """JSON-ready: the path as a list of lists (or null)."""
        return {
            "answer": self.answer,
            "reason": self.reason,
            "time_ms": self.time_ms,
            "ik_solutions": self.ik_solutions,
            "goal_configurations": self.goal_configurations,
            "waypoints": 0 if self.path is None else len(self.path),
            "margin": self.margin,
            "seed": self.seed,
            "budget": self.budget,
            "states_checked": self.states_checked,
            "search_ms": self.search_ms,
            "simplify_ms": self.simplify_ms,
            "start_q": list(self.start_q),
            "path": None if self.path is None else np.asarray(self.path).tolist(),
        }


def _nearest_shift(value: float, reference: float, lo: float, hi: float) -> float | None:
    """value + 2 pi k nearest ``reference`` within [lo, hi] (None: no shift fits)."""
    two_pi = 2.0 * math.pi
    k0 = round((reference - value) / two_pi)
    best = None
    for k in (k0, k0 - 1, k0 + 1, k0 - 2, k0 + 2):
        v = value + k * two_pi
        if lo <= v <= hi and (best is None or abs(v - reference) < abs(best - reference)):
            best = v
    return best


def goal_configurations(robot, pose: np.ndarray, q_start, q_min, q_max) -> np.ndarray:
    """Every IK solution of the flange pose ``pose`` (4x4), each joint shifted by the multiple of
    2 pi nearest ``q_start`` within [q_min, q_max]; solutions with a joint that fits no shift
    are dropped. Shape (k, n)."""
    from ..robots.ik import ik_all

    sols = ik_all(pose, robot)
    out = []
    for s in sols:
        row = [_nearest_shift(v, r, lo, hi) for v, r, lo, hi in zip(s, q_start, q_min, q_max)]
        if all(v is not None for v in row):
            out.append(row)
    return np.array(out, dtype=float).reshape(-1, robot.njoints)


def plan_path(
    checker: ValidityChecker, q_start, goals, *, budget: float, seed: int, timings=None
) -> np.ndarray | None:
    """One RRT-Connect query from ``q_start`` to any row of ``goals`` (valid configurations),
    within ``budget`` [s] of work (``budget * STATES_PER_SECOND`` configuration checks, at
    most ``WALL_FACTOR * budget + WALL_SLACK`` seconds): the simplified path (k, n), or None.
    Every OMPL object is local. ``timings`` (a dict) receives ``search_ms`` and ``simplify_ms``."""
    timings = {} if timings is None else timings
    ob, og, ou = require_ompl()
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    ou.RNG.setSeed(int(seed))  # before any OMPL object (each RNG is seeded when it is made)
    n = checker.njoints
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for j in range(n):
        bounds.setLow(j, float(checker.q_min[j]))
        bounds.setHigh(j, float(checker.q_max[j]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    si = ss.getSpaceInformation()

    def state_valid(state) -> bool:
        return checker.is_valid(state[0:n])

    motion_validator: Any = ob.MotionValidator  # OMPL has no type stubs

    class Motion(motion_validator):
        def checkMotion(self, a, b) -> bool:  # noqa: N802 (OMPL's name)
            return checker.motion_valid(a[0:n], b[0:n])

    ss.setStateValidityChecker(state_valid)
    si.setStateValidityCheckingResolution(checker.resolution(space.getMaximumExtent()))
    si.setMotionValidator(Motion(si))
    start = space.allocState()
    start[0:n] = [float(x) for x in q_start]
    ss.setStartState(start)
    goal = ob.GoalStates(si)
    for g in goals:
        st = space.allocState()
        st[0:n] = [float(x) for x in g]
        goal.addState(st)
    ss.setGoal(goal)
    ss.setPlanner(og.RRTConnect(si))
    limit = checker.states_checked + max(1, int(budget * STATES_PER_SECOND))

    def out_of_work() -> bool:
        return checker.states_checked >= limit

    work = ob.PlannerTerminationCondition(out_of_work)
    backstop = ob.timedPlannerTerminationCondition(WALL_FACTOR * float(budget) + WALL_SLACK)
    t0 = time.perf_counter()
    ss.solve(ob.plannerOrTerminationCondition(work, backstop))
    timings["search_ms"] = 1000.0 * (time.perf_counter() - t0)
    if not ss.haveExactSolutionPath():
        return None
    t0 = time.perf_counter()
    # Simplification (with the same checks): random vertex reduction, then OMPL's deterministic
    # rope shortcutting, then vertex reduction again. Measured on the 7 Table 4 starts and 10
    # sweep_gantry problems: joint-space length 5.5 rad (mean) in 6.8 ms (p50), where OMPL's
    # simplifyMax (reduce and shortcut until no gain) gave 6.9 rad in 14.9 ms.
    p = ss.getSolutionPath()
    simplifier = ss.getPathSimplifier()
    simplifier.reduceVertices(p)
    simplifier.ropeShortcutPath(p)
    simplifier.reduceVertices(p)
    timings["simplify_ms"] = 1000.0 * (time.perf_counter() - t0)
    path = np.array([list(p.getState(i)[0:n]) for i in range(p.getStateCount())], dtype=float)
    return path


# complexity 17: argument checks, then one early answer per way a query ends; split, labels scatter
def solve(
    robot,
    goal,
    obstacles,
    q_start,
    *,
    budget: float,
    seed: int,
    margin: float | None = None,
    checker: ValidityChecker | None = None,
    goal_margin: float | None = None,
    goal_radius: float = 0.0,
    floor_height: float = 0.0,
) -> Feasibility:
    """The oracle's answer for ``robot`` (a Robot) from ``q_start`` [rad] to the flange pose
    ``goal`` (a Pose) among ``obstacles``, within ``budget`` [s] of search, OMPL seeded with
    ``seed`` (1 .. 2^31 - 1). ``checker`` (reusable, one per scene) or ``margin`` [m] sets the
    validity checks (the transit margin).

    The goal zone (the margin's taper): with ``goal_margin`` [m] (None: none), the goal
    configurations are checked at min(goal_margin, margin), and so is every state whose links
    are all within ``goal_radius`` [m] of where they are at a valid goal configuration
    (:meth:`ValidityChecker.set_goal_zone`); every other state keeps the transit margin."""
    budget = float(budget)
    if not (math.isfinite(budget) and budget > 0):
        raise ValueError(f"budget: expected a number > 0 [s], got {budget!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed: expected a whole number, got {seed!r}")
    seed = int(seed)
    if not 1 <= seed <= 2**31 - 1:
        raise ValueError(f"seed: expected a whole number in [1, {2**31 - 1}], got {seed!r}")
    if checker is None:
        if margin is None:
            raise ValueError("solve: give a margin [m] or a checker")
        checker = ValidityChecker.for_robot(
            robot, obstacles, margin=margin, floor_height=floor_height
        )
    t0 = time.perf_counter()  # the query, not the checker's set-up (and kernel compilation)
    q_start = np.asarray(q_start, dtype=float)
    checks0 = checker.states_checked
    n_ik = n_goals = 0
    timings: dict = {}

    def answer(kind: str, reason: str, path=None) -> Feasibility:
        return Feasibility(
            answer=kind,
            reason=reason,
            path=path,
            time_ms=1000.0 * (time.perf_counter() - t0),
            ik_solutions=n_ik,
            goal_configurations=n_goals,
            margin=checker.margin,
            seed=seed,
            budget=budget,
            states_checked=checker.states_checked - checks0,
            start_q=q_start.tolist(),
            search_ms=timings.get("search_ms", 0.0),
            simplify_ms=timings.get("simplify_ms", 0.0),
        )

    if not checker.is_valid(q_start):
        if not np.all((checker.q_min <= q_start) & (q_start <= checker.q_max)):
            why = "a joint is outside its range"
        else:
            bound, capsule, what = checker.nearest(q_start)
            why = f"{capsule} is {bound:.4f} m from {what}, within the margin {checker.margin:g} m"
        return answer("infeasible", f"{START_IN_COLLISION}: {why}")
    if robot.ik is None:
        raise ApfMjError(f"the oracle needs the IK of the goal pose: robot {robot.name!r} has none")
    candidates = goal_configurations(robot, goal.matrix(), q_start, checker.q_min, checker.q_max)
    n_ik = len(candidates)
    if n_ik == 0:
        return answer("infeasible", NO_IK)
    zone = checker.margin if goal_margin is None else min(float(goal_margin), checker.margin)
    try:
        if zone < checker.margin:  # the goal configurations themselves at the zone's margin
            checker.set_goal_zone(candidates, 0.0, zone)
        goals = [g for g in candidates if checker.is_valid(g)]
        n_goals = len(goals)
        if not goals:
            bound, capsule, what = max((checker.nearest(g) for g in candidates), key=lambda x: x[0])
            return answer(
                "infeasible",
                f"{NO_FREE_GOAL}: each of the {n_ik} IK solutions has a link within the margin "
                f"{zone:g} m of an obstacle or the floor (the best: {capsule} "
                f"{bound:.4f} m from {what})",
            )
        if zone < checker.margin:
            checker.set_goal_zone(np.array(goals), float(goal_radius), zone)
        path = plan_path(checker, q_start, goals, budget=budget, seed=seed, timings=timings)
        if path is None:
            work = int(budget * STATES_PER_SECOND)
            return answer(
                "unknown",
                f"no path found within the budget of {budget:g} s ({work:,} configuration checks)",
            )
        if not checker.path_valid(path):  # OMPL checked it with these checks; a safety net
            return answer("unknown", "the planner's path failed the final check")
    finally:
        if zone < checker.margin:
            checker.set_goal_zone(None, 0.0, checker.margin)
    return answer(
        "feasible",
        f"a path of {len(path)} waypoints to one of {n_goals} goal configurations",
        path,
    )


#: The clearance ladder of a problem's feasibility label [m]: the largest at which a path
#: exists is its ``feasible_margin``; ``feasible`` means a path at the last rung, 5 mm.
LADDER = (0.02, 0.01, 0.005)


@dataclass
class Ladder:
    """The oracle's answers down the clearance ladder (:func:`solve_ladder`).

    Attributes:
        answer: the answer at the largest margin with a path, or else at the smallest margin
            tried (its ``answer`` is then "infeasible" or "unknown").
        margin: [m] the largest margin with a path (None: none).
        answers: {margin: the answer at that margin} for every rung tried.
    """

    answer: Feasibility
    margin: float | None
    answers: dict[float, Feasibility]

    @property
    def time_ms(self) -> float:
        return sum(a.time_ms for a in self.answers.values())


def solve_ladder(
    robot,
    goal,
    obstacles,
    q_start,
    *,
    budget: float,
    seed: int,
    checkers,
    ladder: tuple[float, ...] = LADDER,
    goal_margin: float | None = None,
    goal_radius: float = 0.0,
) -> Ladder:
    """:func:`solve` at each margin of ``ladder`` (largest first) until one has a path.

    ``checkers(margin)`` returns the validity checker of that margin (one per scene and margin,
    reused). A margin whose answer is ``infeasible`` because the *start* or every *goal
    configuration* is within it settles nothing for the smaller ones (the next rung is tried);
    the ladder stops at the first path. Each rung uses the same seed and budget."""
    answers: dict[float, Feasibility] = {}
    last: Feasibility | None = None
    for m in sorted(ladder, reverse=True):
        last = answers[m] = solve(
            robot,
            goal,
            obstacles,
            q_start,
            budget=budget,
            seed=seed,
            checker=checkers(m),
            goal_margin=goal_margin,
            goal_radius=goal_radius,
        )
        if last.feasible:
            return Ladder(last, m, answers)
        if last.reason == NO_IK:
            break  # no margin has an IK solution
    assert last is not None, "an empty ladder"
    return Ladder(last, None, answers)


def check_feasibility(
    scenario,
    q_start=None,
    *,
    start_index: int = 0,
    budget: float | None = None,
    seed: int | None = None,
    margin: float | None = None,
    checker: ValidityChecker | None = None,
) -> Feasibility:
    """The oracle's answer for ``scenario``'s goal from ``q_start`` (default: its start
    ``start_index``). ``budget`` [s], ``seed`` and ``margin`` [m] default to the scenario's
    ``planner.ompl_budget``, ``ompl_seed`` and ``ompl_margin``; ``checker`` (one per scene, to
    reuse) overrides the margin. The goal zone is the scenario's ``ompl_goal_margin`` and
    ``ompl_goal_radius`` (see :func:`solve`)."""
    ps = scenario.planner
    if q_start is None:
        q_start = scenario.start_configurations()[start_index]
    return solve(
        scenario.robot_description,
        scenario.goal,
        scenario.obstacles,
        q_start,
        budget=ps.ompl_budget if budget is None else budget,
        seed=ps.ompl_seed if seed is None else seed,
        margin=ps.ompl_margin if margin is None else margin,
        checker=checker,
        goal_margin=ps.ompl_goal_margin,
        goal_radius=ps.ompl_goal_radius,
        floor_height=ps.floor_height,
    )
