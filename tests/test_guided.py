"""apf-guided: the paper's APF with a global path where it is trapped (Table 4 test 7)."""

import numpy as np
import pytest

pytest.importorskip("ompl")

from apf_mj.episode import run_episode  # noqa: E402
from apf_mj.planners import Problem, make_planner  # noqa: E402
from apf_mj.planners.guided import GuidedAPFPlanner, waypoints  # noqa: E402
from apf_mj.scenario import load_scenario  # noqa: E402
from apf_mj.scene import build_scene  # noqa: E402


def test_waypoints_keep_the_path_and_bound_the_gaps():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.35]])
    w = waypoints(path, 0.1)
    assert np.allclose(w[0], path[0]) and np.allclose(w[-1], path[-1])
    assert any(np.allclose(x, path[1]) for x in w)
    assert np.linalg.norm(np.diff(w, axis=0), axis=1).max() <= 0.1 + 1e-12


def test_table4_test7_is_reached_where_the_papers_apf_is_trapped():
    """Table 4's test 7 (start 6): the paper's APF ends in a local minimum; apf-guided reaches
    the goal in physics with zero contacts, by one global query."""
    paper = load_scenario("paper_table4")
    r, _ = run_episode(paper, start_index=6, mode="physics")
    assert r.outcome == "local_minimum"
    sc = load_scenario("paper_table4", {"planner.algorithm": "apf-guided"})
    r, _ = run_episode(sc, start_index=6, mode="physics")
    assert r.outcome == "reached", r.reason
    assert r.contacts == 0 and r.floor_contacts == 0 and r.min_clearance > 0


def test_guided_planner_asks_once_and_is_deterministic():
    sc = load_scenario("paper_table4", {"planner.algorithm": "apf-guided"})
    scene = build_scene(sc)
    qs = []
    for _ in range(2):
        p = make_planner(Problem.from_scenario(sc, scene))
        assert isinstance(p, GuidedAPFPlanner)
        p.reset(sc.start_configurations()[6])
        traj = []
        for _ in range(sc.planner.max_steps):
            info = p.step()
            traj.append(info.q)
            if info.reached or info.trapped:
                break
        assert info.reached and p.global_queries == 1 and p.last_answer.feasible
        qs.append(np.array(traj))
    assert qs[0].shape == qs[1].shape and np.array_equal(qs[0], qs[1])


def test_guided_is_the_papers_apf_where_that_is_not_trapped():
    """On a problem the paper's APF solves directly, apf-guided asks nothing and steps alike."""
    base = load_scenario("paper_gantry")
    guided = load_scenario("paper_gantry", {"planner.algorithm": "apf-guided"})
    a, _ = run_episode(base, mode="kinematic")
    b, _ = run_episode(guided, mode="kinematic")
    assert a.outcome == b.outcome == "reached" and a.steps == b.steps
    assert np.allclose(a.final_q, b.final_q, atol=1e-12)


def test_a_trapped_arm_inside_the_margin_backs_out_along_its_own_way(monkeypatch):
    """sweep_sphere problem 80: trapped with the upper arm 1.4 cm from the sphere, inside the
    2 cm margin. Down the clearance ladder the oracle plans from there at the 1 cm rung (one
    query). With the 2 cm rung alone it answers "start in collision"; apf-guided then plans
    from the latest valid configuration of its own trajectory and goes back to it first."""
    import apf_mj.planners.guided as guided
    from apf_mj.sweep import load_sweep, replay

    variants = [v.get("algorithm") for v in load_sweep("sweep_sphere").variants]
    _, _, r, _ = replay("sweep_sphere", 80, variants.index("apf-guided"), 0)
    assert r.outcome == "reached", r.reason
    assert r.contacts == 0 and r.floor_contacts == 0 and r.global_queries == 1

    monkeypatch.setattr(guided, "LADDER", (0.02,))  # no lower rung: the way back
    _, _, r, _ = replay("sweep_sphere", 80, variants.index("apf-guided"), 0)
    assert r.outcome == "reached", r.reason
    assert r.contacts == 0 and r.floor_contacts == 0 and r.global_queries == 2


def test_the_last_stretch_is_followed_directly_to_the_goal_configuration():
    """Table 4's test 7: apf-guided follows its path's last stretch without the field, at most
    step_size per step, toward the path's last configuration (an IK solution of the goal pose),
    and is reached on the way. A moved obstacle or goal hands the stretch back to the field."""
    sc = load_scenario("paper_table4", {"planner.algorithm": "apf-guided"})
    scene = build_scene(sc)
    p = make_planner(Problem.from_scenario(sc, scene))
    assert isinstance(p, GuidedAPFPlanner)
    p.reset(sc.start_configurations()[6])
    direct_steps, info = 0, None
    for _ in range(sc.planner.max_steps):
        q0 = p.q.copy()
        info = p.step()
        if p._direct:
            direct_steps += 1
            assert np.linalg.norm(info.q - q0) <= sc.planner.step_size + 1e-12
        if info.reached:
            break
    assert info is not None and info.reached and direct_steps > 0
    # reached within the tolerances on the way to the path's end (a few mrad before it)
    assert p._path is not None and np.linalg.norm(p.q - p._path[-1]) < 0.02
    assert p.checker.path_valid(p._path) or p._checker(0.005).path_valid(p._path)

    p.reset(sc.start_configurations()[6])
    while not p._direct:
        p.step()
    p.set_obstacle(0, sc.obstacles[0])  # it "moved" (to where it is): the path is stale
    assert not p._direct and p._path_stale
    assert not p._go_direct()


def test_building_the_planner_asks_nothing_its_reset_asks_from_the_start(monkeypatch):
    """The planner is built at q = 0 and reset to the episode's start: only the reset may ask
    the oracle (a query from q = 0 would search for up to ompl_budget per rung, for nothing)."""
    asked = []
    monkeypatch.setattr(GuidedAPFPlanner, "_plan", lambda self: asked.append(self.q.copy()))
    monkeypatch.setattr(GuidedAPFPlanner, "_own_branch_blocked", lambda self: True)
    sc = load_scenario("paper_table4", {"planner.algorithm": "apf-guided"})
    planner = make_planner(Problem.from_scenario(sc, build_scene(sc)))
    assert asked == []
    q0 = sc.start_configurations()[0]
    planner.reset(q0)
    assert len(asked) == 1 and np.array_equal(asked[0], q0)


def test_the_budget_doubles_after_a_timeout_within_the_episodes_search_bound(monkeypatch):
    """Each query that timed out at some rung ("unknown") doubles the next one's budget, up to
    BUDGET_GROWTH times ompl_budget; the budgets granted sum to at most ompl_budget *
    guided_max_queries, after which the planner asks no more (it escapes as the paper does)."""
    import apf_mj.planners.guided as guided
    from apf_mj.global_planning.oracle import Feasibility, Ladder

    budgets, seeds = [], []

    def timed_out(robot, goal, obstacles, q, *, budget, seed, **_):
        budgets.append(budget)
        seeds.append(seed)
        a = Feasibility("unknown", "no path within the budget", None, 1.0, 8, 8, 0.02, seed,
                        budget, 10)  # fmt: skip
        return Ladder(a, None, {0.02: a})

    monkeypatch.setattr(guided, "solve_ladder", timed_out)
    sc = load_scenario(
        "paper_table4",
        {"planner.algorithm": "apf-guided", "planner.ompl_budget": 2.0,
         "planner.guided_max_queries": 6},
    )  # fmt: skip
    p = make_planner(Problem.from_scenario(sc, build_scene(sc)))
    assert isinstance(p, GuidedAPFPlanner)
    p.reset(sc.start_configurations()[6])  # trapped: the Section 3 test asks, again and again
    for _ in range(sc.planner.max_steps):
        if p.step().trapped:
            break
    # 2, 4, then 8 (the cap, 4x) cut to what is left of 2 * 6 = 12 s: 6; then nothing more
    assert budgets == [2.0, 4.0, 6.0], budgets
    assert seeds == [sc.planner.ompl_seed + k for k in range(3)]
    assert p.global_queries == 3 and p.search_granted == pytest.approx(12.0)
    assert guided.BUDGET_GROWTH == 4.0

    budgets.clear()
    p.reset(sc.start_configurations()[6])  # a new episode: the growth and the pool start again
    p.step()
    while not budgets and not p.step().trapped:
        pass
    assert budgets[:1] == [2.0]
