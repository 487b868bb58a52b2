"""The planner: attraction vanishes at the goal, the paper's scenarios succeed collision-free,
local minima are detected and escaped, and Table 4 reproduces the paper's pattern."""

from dataclasses import replace

import numpy as np
import pytest

from apf_mj.attraction import attraction
from apf_mj.episode import run_episode
from apf_mj.kinematics import Kinematics
from apf_mj.planners import Problem
from apf_mj.planners.apf import APFPlanner
from apf_mj.scenario import load_scenario

from .conftest import TABLE3_GOAL


def test_attractive_torque_is_zero_at_the_goal(gantry_scene):
    kin = Kinematics(gantry_scene.model, gantry_scene.scenario.robot_description)
    kin.update(TABLE3_GOAL)
    att = attraction(
        kin.flange_pos(),
        kin.flange_quat(),
        kin.flange_pos(),
        kin.flange_quat(),
        kin.flange_jacobian(),
        1.0,
        1.0,
    )
    assert np.abs(att.torque).max() == 0.0
    # and q, -q are the same goal orientation
    att = attraction(
        kin.flange_pos(),
        -kin.flange_quat(),
        kin.flange_pos(),
        kin.flange_quat(),
        kin.flange_jacobian(),
        1.0,
        1.0,
    )
    assert np.abs(att.torque).max() < 1e-15


def test_attraction_descends_the_pose_error(gantry_scene):
    """A small step along T_att reduces both the position and the orientation error."""
    kin = Kinematics(gantry_scene.model, gantry_scene.scenario.robot_description)
    rng = np.random.default_rng(0)
    kin.update(TABLE3_GOAL)
    goal_p, goal_q = kin.flange_pos(), kin.flange_quat()
    from apf_mj.rotations import quat_angle

    for _ in range(20):
        q = np.array(TABLE3_GOAL) + rng.normal(scale=0.2, size=6)
        kin.update(q)
        att = attraction(
            goal_p, goal_q, kin.flange_pos(), kin.flange_quat(), kin.flange_jacobian(), 1.0, 0.0
        )
        e0 = np.linalg.norm(goal_p - kin.flange_pos())
        kin.update(q + 1e-3 * att.torque / np.linalg.norm(att.torque))
        assert np.linalg.norm(goal_p - kin.flange_pos()) < e0
        kin.update(q)
        att = attraction(
            goal_p, goal_q, kin.flange_pos(), kin.flange_quat(), kin.flange_jacobian(), 0.0, 1.0
        )
        a0 = quat_angle(goal_q, kin.flange_quat())
        kin.update(q + 1e-3 * att.torque / np.linalg.norm(att.torque))
        assert quat_angle(goal_q, kin.flange_quat()) < a0


def test_planner_step_is_bounded_by_c_and_respects_joint_ranges(gantry_scene):
    sc = load_scenario("paper_gantry")
    p = APFPlanner(Problem.from_scenario(sc, gantry_scene))
    p.reset(sc.start_configurations()[0])
    q = p.q.copy()
    for _ in range(50):
        info = p.step()
        assert np.linalg.norm(info.q - q) <= sc.planner.step_size + 1e-12
        assert np.all(info.q >= p.q_min) and np.all(info.q <= p.q_max)
        q = info.q


@pytest.mark.parametrize(
    "name, overrides",
    [
        ("paper_sphere", {}),
        ("paper_gantry", {}),
        # Eq. (20) literally pushes toward -x, -y everywhere in the bore (about 2 k_rep on the
        # axis): it reaches the Table 3 goal only with a weak gain (docs/planner.md, "Field
        # variants").
        ("paper_gantry", {"planner.gantry_field": "literal", "planner.k_rep": 0.0002}),
    ],
)
def test_paper_scenarios_reach_collision_free_kinematic(name, overrides):
    sc = load_scenario(name, overrides)
    r, _ = run_episode(sc, mode="kinematic")
    assert r.outcome == "reached", r.reason
    assert r.contacts == 0 and r.min_clearance > 0
    assert r.final_position_error <= sc.planner.position_tolerance
    assert r.final_orientation_error <= sc.planner.orientation_tolerance


def test_paper_gantry_physics_episode():
    """One full physics episode: reached, no MuJoCo contact, the servos tracked the plan."""
    sc = load_scenario("paper_gantry")
    r, traj = run_episode(sc, mode="physics", record=True)
    assert r.outcome == "reached", r.reason
    assert r.contacts == 0 and r.floor_contacts == 0
    assert r.min_clearance > 0.01
    assert r.final_position_error < 0.006 and r.final_orientation_error < 0.021
    assert r.max_tracking_error < 0.15
    a = traj.arrays()
    assert a["q"].shape == (len(a["time"]), 6) and np.all(np.diff(a["time"]) > 0)
    assert a["clearance"].min() >= r.min_clearance - 1e-9  # sampled >= exact minimum


TABLE4_PAPER_SETTINGS = {
    # The paper's profile (k/|dX| as printed) and a smaller goal fade: the near-goal local
    # minima of tests 6 and 7 appear as in the paper.
    "planner.repulsion_profile": "paper",
    "planner.repulsion_fade_distance": 0.1,
    "planner.k_rep": 0.001,
}


def test_table4_pattern_without_escape():
    """Table 4 with escape off: tests 1-5 reach the goal, 6 and 7 end in a local minimum."""
    sc = load_scenario("paper_table4", {**TABLE4_PAPER_SETTINGS, "planner.escape": False})
    outcomes = [
        run_episode(sc, start_index=i, mode="kinematic")[0]
        for i in range(len(sc.start_configurations()))
    ]
    assert [r.outcome for r in outcomes] == ["reached"] * 5 + ["local_minimum"] * 2
    assert all(r.contacts == 0 and r.min_clearance > 0 for r in outcomes)
    assert all(r.local_minima == 1 and r.escapes == 0 for r in outcomes[5:])


def test_escape_triggers_on_a_local_minimum():
    """With escape on, the same trap is detected and the perpendicular force is applied."""
    sc = load_scenario("paper_table4", {**TABLE4_PAPER_SETTINGS, "planner.max_escapes": 2})
    r, traj = run_episode(sc, start_index=5, mode="kinematic", record=True)
    assert r.local_minima >= 1 and r.escapes >= 1
    assert any(kind == "escape" for _, kind in traj.events)
    assert r.contacts == 0


def test_local_minimum_detector_ignores_steady_motion(gantry_scene):
    """Straight-line motion and geometric convergence are not local minima; oscillation is."""
    sc = load_scenario("paper_gantry")
    p = APFPlanner(Problem.from_scenario(sc, gantry_scene, settings=replace(sc.planner)))
    for q in np.linspace(0, 1, 60)[:, None] * np.ones(6):
        p.detector.push(q)
    assert not p.detector.trapped()
    p.detector.clear()
    for k in range(60):
        p.detector.push(0.5 * 0.9**k * np.ones(6))
    assert not p.detector.trapped()
    p.detector.clear()
    for k in range(60):
        p.detector.push(np.full(6, 0.01 * (k % 2)))
    assert p.detector.trapped()
