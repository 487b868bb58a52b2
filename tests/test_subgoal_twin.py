"""The subgoal mode of apf-guided (T_att = k_j (q_w - q) in place of Eqs. 8-11) in both
implementations: the numpy reference (apf_mj.planners.apf) and the compiled step
(apf_mj.planners.compiled) agree step for step, as tests/test_fast_planner.py holds them for the
Cartesian step; and apf-guided on either gives the same episode."""

import numpy as np
import pytest

from apf_mj.episode import run_episode
from apf_mj.errors import ApfMjValueError
from apf_mj.planners import Problem, make_planner
from apf_mj.planners.apf import APFPlanner
from apf_mj.planners.compiled import FastAPFPlanner
from apf_mj.planners.guided import GuidedAPFPlanner, waypoints
from apf_mj.scenario import load_scenario
from apf_mj.scene import build_scene

ADVANCE = 0.05  # [rad] a waypoint this near gives way to the next (guided_advance)
HANDOVER = 0.1  # [rad] this near the path's end: Cartesian again (guided_handover)
MAX_STEPS = 1500
SWITCH_AT = 40  # [steps] the switch to another path


def _decisions(info):
    return (
        info.reached,
        info.local_minimum,
        info.escaping,
        info.escape_started,
        info.trapped,
        info.n_critical,
        info.n_moving,
    )


def _assert_same(a, b, ref, fast, k):
    """One step of both planners: the same joints to 1e-12, the same decisions and counts."""
    where = f"step {k}"
    assert np.abs(a.q - b.q).max() < 1e-12, where
    assert _decisions(a) == _decisions(b), where
    assert a.position_error == pytest.approx(b.position_error, abs=1e-12), where
    assert a.orientation_error == pytest.approx(b.orientation_error, abs=1e-12), where
    assert a.min_clearance == pytest.approx(b.min_clearance, abs=1e-12), where
    assert a.self_clearance == pytest.approx(b.self_clearance, abs=1e-12), where
    assert (ref.local_minima, ref.escapes, ref.steps) == (
        fast.local_minima,
        fast.escapes,
        fast.steps,
    )


def _path(sc, ref, source, query=0):
    """A joint-space path from the reference's q: the oracle's (query ``query`` seeded as
    apf-guided seeds it), or straight to the goal's configuration (it ends in the gantry's
    influence, where the arm stalls: local minima in subgoal mode), after the first query
    with a detour of 0.3 rad on the first three joints."""
    q = ref.q.copy()
    if source == "oracle":
        pytest.importorskip("ompl")
        from apf_mj.global_planning.oracle import check_feasibility

        answer = check_feasibility(sc, q, seed=sc.planner.ompl_seed + query)
        assert answer.feasible, answer.reason
        return waypoints(answer.path, 0.1)
    if query == 0:
        return waypoints(np.array([q, sc.goal_q]), 0.1)
    d = np.zeros(len(q))
    d[:3] = 0.3
    mid = np.clip(q + d, ref.q_min, ref.q_max)
    return waypoints(np.array([q, mid, sc.goal_q]), 0.1)


def _drive(name, start, source, overrides=None, velocity=None):
    """Both planners from the same states (the fast one held on the reference's q after each
    step) along the same waypoints, with the events apf-guided produces: waypoints advancing,
    a switch to another path mid-way, escapes cancelled (the first, third, ...) or left to run
    (the second, ...), and subgoal mode left after the third local minimum on the path (a
    straight path ends in the gantry's influence: the arm stalls near its end) or near the end
    of the oracle's (a valid goal configuration), as apf-guided hands over. Returns what
    happened."""
    sc = load_scenario(name, overrides or {})
    scene = build_scene(sc)
    problem = Problem(sc.robot_description, sc.obstacles, sc.goal, sc.planner, model=scene.model)
    ref = APFPlanner(problem)
    fast = FastAPFPlanner(problem)
    q0 = np.asarray(sc.start_configurations()[start], dtype=float)
    ref.reset(q0)
    fast.reset(q0)
    if velocity is not None:  # the gantry moves (its field looks moving_lookahead ahead)
        ref.set_obstacle(0, sc.obstacles[0], velocity)
        fast.set_obstacle(0, sc.obstacles[0], velocity)
    path = _path(sc, ref, source)
    index = 1
    switched = False
    seen = {"subgoal steps": 0, "cartesian steps": 0, "switches": 0, "cancelled": 0}
    seen.update({"escape steps in subgoal mode": 0, "left": 0, "minima on path": 0})
    seen["moving in subgoal mode"] = 0
    info = None
    for k in range(MAX_STEPS):
        if path is not None:
            last = len(path) - 1
            while index < last and np.linalg.norm(path[index] - ref.q) < ADVANCE:
                index += 1
            if not switched and k == SWITCH_AT:  # mid-way: another path (a new query)
                path, index, switched = _path(sc, ref, source, query=1), 1, True
                seen["switches"] += 1
            elif seen["minima on path"] >= 3 or (
                source == "oracle"
                and index == len(path) - 1
                and np.linalg.norm(path[-1] - ref.q) < HANDOVER
            ):
                path = None  # the last stretch: the Cartesian goal again
                seen["left"] += 1
        q_w = None if path is None else path[index].copy()
        ref.set_subgoal(q_w)
        fast.set_subgoal(q_w)
        a, b = ref.step(), fast.step()
        _assert_same(a, b, ref, fast, k)
        seen["subgoal steps" if q_w is not None else "cartesian steps"] += 1
        if q_w is not None:
            seen["escape steps in subgoal mode"] += a.escaping
            seen["minima on path"] += a.local_minimum
            seen["moving in subgoal mode"] += a.n_moving > 0
        if a.escape_started and q_w is not None and ref.escapes % 2 == 1:
            ref.cancel_escape()  # apf-guided: a path instead of the escape
            fast.cancel_escape()
            seen["cancelled"] += 1
        info = a
        if a.reached or a.trapped:
            break
        fast.q = ref.q.copy()  # hold the fast planner on the reference path (no drift)
    return seen, info


CASES = [
    # the UR5 in the gantry (Table 4's start 7, which the paper's APF cannot solve; Table 3's)
    ("paper_table4", 6, "straight", None),
    ("paper_table4", 0, "straight", {"planner.self_collision": True}),
    ("paper_gantry", 0, "straight", {"planner.repulsion_profile": "paper"}),
    # the 7-axis arm: its null-space term is off in subgoal mode, on again after it
    ("iiwa7_gantry", 0, "straight", None),
    (
        "iiwa7_gantry",
        0,
        "straight",
        {
            "planner.null_space_gain": 5.0,
            "planner.k_joint_limit": 0.05,
            "planner.joint_limit_distance": 1.0,
        },
    ),
]


@pytest.mark.parametrize("name, start, source, overrides", CASES)
def test_subgoal_steps_equal_the_reference(name, start, source, overrides):
    """Stalled on a straight joint path into the gantry: local minima and escapes in subgoal
    mode, one cancelled, a switch of path mid-way, then the Cartesian goal again."""
    seen, _ = _drive(name, start, source, overrides)
    assert seen["switches"] == 1 and seen["left"] == 1, seen
    assert seen["cancelled"] >= 1 and seen["escape steps in subgoal mode"] > 0, seen
    assert seen["subgoal steps"] > 100 and seen["cartesian steps"] > 0, seen


def test_subgoal_steps_with_a_moving_obstacle_equal_the_reference():
    """The gantry moving toward the arm: its unfaded repulsion and its share of the step in
    subgoal mode (full steps already) are the same in both."""
    seen, _ = _drive("paper_table4", 6, "straight", velocity=(0.0, -0.1, 0.0))
    assert seen["moving in subgoal mode"] > 0 and seen["switches"] == 1, seen


@pytest.mark.parametrize(
    "name, start", [("paper_table4", 6), ("paper_table4", 5), ("iiwa7_gantry", 0)]
)
def test_oracle_path_steps_equal_the_reference(name, start):
    """Along the oracle's path (OMPL) to a valid goal configuration, switched mid-way, then
    handed over to the Cartesian goal: the same steps to the end."""
    seen, info = _drive(name, start, "oracle")
    assert seen["switches"] == 1 and seen["left"] == 1, seen
    assert seen["subgoal steps"] > 20 and seen["cartesian steps"] > 0, seen
    assert info.reached or info.trapped or seen["cartesian steps"] > 0


@pytest.mark.parametrize("planner_class", [APFPlanner, FastAPFPlanner])
def test_subgoal_mode_state(planner_class):
    """set_subgoal and cancel_escape leave the escape count and the window as they are;
    reset leaves subgoal mode; set_subgoal(None) is the Cartesian step again."""
    sc = load_scenario("paper_table4")
    scene = build_scene(sc)
    p = planner_class(Problem.from_scenario(sc, scene))
    q0 = np.asarray(sc.start_configurations()[0], dtype=float)
    p.reset(q0)
    cartesian = p.step().q
    p.reset(q0)
    p.set_subgoal(q0 + 0.5)
    moved = p.step().q
    assert not np.allclose(moved, cartesian)
    p.reset(q0)  # reset: the Cartesian goal
    assert np.array_equal(p.step().q, cartesian)
    p.reset(q0)
    p.set_subgoal(q0 + 0.5)
    p.set_subgoal(None)
    assert np.array_equal(p.step().q, cartesian)
    p.cancel_escape()  # nothing to cancel: no change
    assert p.escapes == 0 and p.local_minima == 0


def test_reference_subgoal_is_checked_and_copied():
    sc = load_scenario("paper_table4")
    scene = build_scene(sc)
    problem = Problem(sc.robot_description, sc.obstacles, sc.goal, sc.planner, model=scene.model)
    p = APFPlanner(problem)
    for bad in ([0.0] * 5, [np.nan] * 6, "abc"):
        with pytest.raises((ApfMjValueError, TypeError)):
            p.set_subgoal(bad)
    q_w = np.zeros(6)
    p.set_subgoal(q_w)
    q_w[:] = 1.0  # the planner keeps its own copy
    fast = FastAPFPlanner(problem)
    fast.set_subgoal(np.zeros(6))
    assert np.abs(p.step().q - fast.step().q).max() < 1e-12


@pytest.mark.parametrize("start", [6, 5])
def test_guided_episode_is_the_same_on_numpy(start):
    """apf-guided honours planner.implementation; on the numpy reference it gives the compiled
    one's episode (Table 4 starts that need a global path): outcome, steps, queries, joints."""
    pytest.importorskip("ompl")
    rows = []
    for impl in ("reference", "fast"):
        sc = load_scenario(
            "paper_table4", {"planner.algorithm": "apf-guided", "planner.implementation": impl}
        )
        p = make_planner(Problem.from_scenario(sc, build_scene(sc)))
        assert isinstance(p, GuidedAPFPlanner)
        assert isinstance(p.apf, APFPlanner if impl == "reference" else FastAPFPlanner)
        rows.append(run_episode(sc, start_index=start, mode="kinematic", record=True))
    (a, ta), (b, tb) = rows
    assert a.outcome == b.outcome == "reached", (a.reason, b.reason)
    assert (a.steps, a.global_queries, a.local_minima, a.escapes) == (
        b.steps,
        b.global_queries,
        b.local_minima,
        b.escapes,
    )
    assert a.global_queries >= 1
    assert np.abs(np.subtract(a.final_q, b.final_q)).max() < 1e-9
    qa, qb = np.asarray(ta.q), np.asarray(tb.q)
    assert qa.shape == qb.shape and np.abs(qa - qb).max() < 1e-9
