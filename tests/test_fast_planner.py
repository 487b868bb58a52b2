"""The compiled planner step equals the numpy reference (apf_mj.planner) step for step."""

import numpy as np
import pytest

from apf_mj.episode import run_episode
from apf_mj.planners import Problem
from apf_mj.planners.apf import APFPlanner
from apf_mj.planners.compiled import FastAPFPlanner
from apf_mj.scenario import load_scenario
from apf_mj.scene import build_scene

PAPER_PROFILE = {
    "planner.repulsion_profile": "paper",
    "planner.repulsion_fade_distance": 0.1,
    "planner.k_rep": 0.001,
    "planner.max_escapes": 3,
}
CASES = [
    ("paper_sphere", {}, 0),
    ("paper_gantry", {}, 0),
    ("paper_gantry", {"planner.gantry_field": "literal"}, 0),
    ("paper_table4", {}, 6),
    ("paper_table4", PAPER_PROFILE, 5),
    ("paper_box", {}, 0),
    ("ur3_sphere", {}, 0),
    ("ur10_gantry", {}, 0),
    # the Table 4 start 1 holds the wrist within 1-2 cm of the forearm: self-repulsion acts
    ("paper_table4", {"planner.self_collision": True}, 1),
    ("paper_table4", {"planner.self_collision": True, **PAPER_PROFILE}, 1),
    # a tool on the flange; the 7-axis arm with its null-space term and tight joint limits
    ("paper_gantry_tool", {}, 0),
    ("iiwa7_sphere", {}, 0),
    ("iiwa7_gantry", {}, 0),
    ("iiwa7_gantry", {"planner.null_space_gain": 5.0, "planner.joint_limit_distance": 1.0}, 0),
    ("iiwa7_sphere", {"planner.paper_weights": False, "planner.self_influence_distance": 0.3}, 0),
]
# Every planner setting that changes what the step computes, on each robot and obstacle kind.
FLAGS = [
    {"planner.escape": False},
    {"planner.paper_weights": False},
    {"planner.repulsion_profile": "paper"},
    {"planner.repulsion_profile": "firas", "planner.k_rep": 1.0},
    {"planner.avoid_floor": False},
    {"planner.repulsion_fade_distance": 0.0},
    {"planner.gantry_field": "literal"},
    {"planner.minimum_horizon": 10, "planner.minimum_threshold": 0.5, "planner.escape_steps": 5},
    {"planner.sample_spacing": 0.05, "planner.influence_distance": 0.2},
    {"planner.self_collision": True, "planner.self_influence_distance": 0.3},
    {
        "planner.self_collision": True,
        "planner.self_influence_distance": 0.3,
        "planner.paper_weights": False,
        "planner.repulsion_profile": "firas",
        "planner.k_rep": 1.0,
    },
    # joint limits within 3 rad: the term acts on most joints
    {"planner.k_joint_limit": 0.05, "planner.joint_limit_distance": 3.0},
]
CASES += [
    (name, {"planner.max_steps": 600, **flags}, 0)
    for name in ("paper_box", "ur3_sphere", "ur10_gantry")
    for flags in FLAGS
]


@pytest.mark.parametrize("name, overrides, start", CASES)
def test_every_step_equals_the_reference(name, overrides, start):
    """From every state on the reference's own trajectory (window and escapes included), one
    fast step gives the same joints to 1e-12 and the same decisions."""
    sc = load_scenario(name, overrides)
    scene = build_scene(sc)
    problem = Problem(sc.robot_description, sc.obstacles, sc.goal, sc.planner, model=scene.model)
    ref = APFPlanner(problem)
    fast = FastAPFPlanner(problem)
    q0 = sc.start_configurations()[start]
    ref.reset(q0)
    fast.reset(q0)
    for _ in range(sc.planner.max_steps):
        a, b = ref.step(), fast.step()
        assert np.abs(a.q - b.q).max() < 1e-12
        assert (
            a.reached,
            a.local_minimum,
            a.escaping,
            a.escape_started,
            a.trapped,
            a.n_critical,
        ) == (b.reached, b.local_minimum, b.escaping, b.escape_started, b.trapped, b.n_critical)
        assert a.position_error == pytest.approx(b.position_error, abs=1e-12)
        assert a.min_clearance == pytest.approx(b.min_clearance, abs=1e-12)
        assert a.self_clearance == pytest.approx(b.self_clearance, abs=1e-12)
        if a.reached or a.trapped:
            break
        fast.q = ref.q.copy()  # hold the fast planner on the reference path (no drift)
    assert ref.local_minima == fast.local_minima and ref.escapes == fast.escapes


@pytest.mark.parametrize(
    "name",
    # table4: every start of the paper's seven, whole episodes (a system test, slow)
    ["paper_sphere", "paper_gantry", pytest.param("paper_table4", marks=pytest.mark.slow)],
)
def test_whole_episodes_agree(name):
    """Left to run on their own, both give the same episodes on the paper's scenarios."""
    for i in range(len(load_scenario(name).start_configurations())):
        rows = []
        for impl in ("reference", "fast"):
            sc = load_scenario(name, {"planner.implementation": impl})
            r, _ = run_episode(sc, start_index=i, mode="kinematic")
            rows.append(r)
        a, b = rows
        assert (a.outcome, a.local_minima, a.escapes) == (b.outcome, b.local_minima, b.escapes)
        if a.escapes == 0:
            assert a.steps == b.steps
            assert np.abs(np.subtract(a.final_q, b.final_q)).max() < 1e-6
        # With escapes the arm oscillates in the trap and rounding differences (1e-16 per
        # step, test_every_step_equals_the_reference) grow: the step counts may differ.
