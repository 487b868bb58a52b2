"""A tool on the flange: its capsule, its TCP goal, its IK, and that modelling it matters."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from apf_mj.episode import run_episode
from apf_mj.errors import ScenarioError
from apf_mj.kinematics import Kinematics
from apf_mj.pose import Pose
from apf_mj.robots import UR5, Tool
from apf_mj.robots.dh import fk_flange
from apf_mj.robots.ik import ik_all
from apf_mj.robots.mjcf import TOOL_TEXT, _text, robot_spec
from apf_mj.scenario import load_scenario, scenario_from_dict
from apf_mj.scene import build_scene

TOOL = Tool(0.15, 0.02)


def test_the_tcp_is_the_tool_tip_and_its_jacobian_is_the_tips():
    """The model's tcp site is the flange frame moved by the tool length along its z axis, the
    model names its tool, and the TCP Jacobian equals finite differences of the TCP."""
    robot = UR5.with_tool(TOOL)
    m = robot_spec(robot).compile()
    assert [float(x) for x in _text(m, TOOL_TEXT).split()] == [TOOL.length, TOOL.radius]
    kin = Kinematics(m, robot)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 6)
        kin.update(q)
        t = fk_flange(q, UR5.dh) @ TOOL.matrix()
        assert np.allclose(kin.tcp_pose(), t, atol=1e-9)
        assert np.allclose(robot.tcp_pose(q), t, atol=1e-12)
        jac = kin.tcp_jacobian()
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = 1e-6
            kin.update(q + dq)
            plus = kin.tcp_pos()
            kin.update(q - dq)
            assert np.allclose((plus - kin.tcp_pos()) / 2e-6, jac[:3, j], atol=1e-6)
    assert [c.name for c in robot.capsules][-1] == "tool"
    assert m.geom("tool").size[0] == pytest.approx(0.02)


def test_the_ik_of_a_tool_solves_for_the_tcp():
    """Every IK solution of a TCP pose puts the tool tip there; without the tool the same pose
    gives the flange there."""
    robot = UR5.with_tool(TOOL)
    q = np.array([0.3, -1.2, 1.1, -0.6, 1.4, 0.2])
    target = robot.tcp_pose(q)
    sols = ik_all(target, robot)
    assert len(sols) >= 2
    for s in sols:
        assert np.allclose(robot.tcp_pose(s), target, atol=1e-7)
    assert not np.allclose(fk_flange(sols[0], UR5.dh), target, atol=1e-3)


def test_a_tool_table_is_validated():
    data = {
        "name": "t",
        "start": {"q": [0, -1.5, 0, -1.5, 0, 0]},
        "goal": {"q": [0.3, -1.5, 0.2, -1.5, 0, 0]},
    }
    for tool, key in (
        ({"length": 0.1}, "tool.radius"),
        ({"length": -0.1, "radius": 0.02}, "tool.length"),
        ({"length": 0.1, "radius": 0.02, "mass": 1}, "tool.mass"),
        ("long", "tool"),
    ):
        with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
            scenario_from_dict({**data, "tool": tool})
    sc = scenario_from_dict({**data, "tool": {"length": 0.1, "radius": 0.02}})
    # goal.q means the TCP's pose with a tool
    assert np.allclose(sc.goal.matrix(), sc.robot_description.tcp_pose(sc.goal_q), atol=1e-9)


def test_paper_gantry_tool_is_reached_without_contact():
    """The shipped Table 3 task with a 0.15 m tool: the tool tip reaches the goal in physics,
    with 0 contacts, the tool's capsule counted in the clearance."""
    sc = load_scenario("paper_gantry_tool")
    r, traj = run_episode(sc, record=True)
    assert r.outcome == "reached", r.reason
    assert r.contacts == 0 and r.floor_contacts == 0 and r.self_contacts == 0
    assert r.final_position_error < 0.01
    assert r.min_clearance > 0
    arrays = traj.arrays()
    tip_to_flange = np.linalg.norm(arrays["tcp"] - arrays["flange"], axis=1)
    assert np.allclose(tip_to_flange, 0.15, atol=1e-6)


def test_an_unmodelled_tool_would_touch_the_gantry():
    """Plan for the bare flange (its goal the flange pose under the tool goal) and replay that
    motion with the tool mounted: the tool hits the gantry, although the bare arm's motion was
    free; the modelled tool's episode (above) touches nothing."""
    tool_sc = load_scenario("paper_gantry_tool")
    flange_goal = tool_sc.goal.matrix() @ np.linalg.inv(tool_sc.tool.matrix())
    bare = replace(tool_sc, tool=None, goal=Pose.from_matrix(flange_goal))
    r, traj = run_episode(bare, mode="kinematic", record=True)
    assert r.contacts == 0
    scene = build_scene(tool_sc)
    m, d = scene.model, mujoco.MjData(scene.model)
    kin = Kinematics(m, tool_sc.robot_description)
    hits = 0
    for q in traj.q:
        d.qpos[kin.joint_qpos_adr] = q
        mujoco.mj_forward(m, d)
        hits += scene.obstacle_contacts(d)
    assert hits > 0
