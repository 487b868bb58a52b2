"""Joint-limit repulsion (Eq. 12 in joint space) and the null-space projection of redundant arms:
the numpy and compiled versions, their properties, and the planner near a limit."""

from __future__ import annotations

import numpy as np
import pytest

from apf_mj.episode import run_episode
from apf_mj.joint_limits import NULL_SPACE_DAMPING, joint_limit_torque, null_space_project
from apf_mj.kernels import joint_limits as kernel
from apf_mj.kernels.layout import pack_joints
from apf_mj.kinematics import Kinematics
from apf_mj.planners import Problem
from apf_mj.planners.apf import APFPlanner
from apf_mj.robots import ROBOTS, UR5
from apf_mj.robots.mjcf import robot_spec
from apf_mj.scenario import load_scenario
from apf_mj.scene import build_scene


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_the_joint_limit_torque_pushes_away_and_matches_its_kernel(name):
    robot = ROBOTS[name]
    lo, hi = np.array(robot.joint_ranges).T
    joints = pack_joints(robot)
    rng = np.random.default_rng(2)
    k, rho = 0.01, 0.2
    for _ in range(200):
        q = rng.uniform(lo, hi)
        # put some joints within rho of a limit, some at it
        pick = rng.random(len(q)) < 0.4
        q[pick] = np.where(rng.random(pick.sum()) < 0.5, lo[pick], hi[pick]) + rng.uniform(
            -rho, rho, pick.sum()
        )
        q = np.clip(q, lo, hi)
        t, count = joint_limit_torque(q, lo, hi, k, rho)
        out = np.empty(len(q))
        assert kernel.joint_limit_torque(joints, q, k, rho, out) == count
        assert np.allclose(out, t, rtol=0, atol=1e-12)
        near_lo, near_hi = q - lo < rho, hi - q < rho
        assert np.all(t[near_lo & ~near_hi] > 0) and np.all(t[near_hi & ~near_lo] < 0)
        assert np.all(t[~near_lo & ~near_hi] == 0)
    # k (1/d - 1/rho): 0 at rho, k (1/0.05 - 1/0.2) = 15 k at 5 cm rad, capped at 1 mrad
    q = lo.copy()
    q[0] = lo[0] + 0.05
    t, _ = joint_limit_torque(q, lo, hi, k, rho)
    assert t[0] == pytest.approx(k * (1 / 0.05 - 1 / rho))
    assert t[1] == pytest.approx(k * (1 / 1e-3 - 1 / rho))


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_the_null_space_part_leaves_the_tcp_where_it_is(name):
    """J N z is lambda^2 (J J^T + lambda^2 I)^-1 J z: about 0 for a redundant arm; N z equals its
    kernel; for a 6-joint arm away from singularities N z is about 0 (no self-motion)."""
    robot = ROBOTS[name]
    kin = Kinematics(robot_spec(robot).compile(), robot)
    lo, hi = np.array(robot.joint_ranges).T
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(lo, hi)
        kin.update(q)
        jac = kin.tcp_jacobian()
        z = rng.normal(size=robot.njoints)
        nz = null_space_project(jac, z)
        out = np.empty(robot.njoints)
        kernel.null_space_project(jac, z, out)
        assert np.allclose(out, nz, atol=1e-10)
        a = jac @ jac.T + NULL_SPACE_DAMPING**2 * np.eye(6)
        expected = NULL_SPACE_DAMPING**2 * np.linalg.solve(a, jac @ z)
        assert np.allclose(jac @ nz, expected, atol=1e-9)
        smallest = np.linalg.svd(jac, compute_uv=False)[-1]
        if robot.njoints == 6 and smallest > 0.05:
            assert np.linalg.norm(nz) < 0.05 * np.linalg.norm(z)
        if robot.njoints > 6:
            assert np.linalg.norm(nz) > 1e-3 * np.linalg.norm(z)  # a real self-motion


def test_the_planner_keeps_off_a_limit_the_attraction_pulls_it_into():
    """The UR5's wrist 3 starts 0.15 rad below its +2 pi limit while the goal's wrist angle is
    0.2 rad beyond it (the same pose as 0.2 - 2 pi): the attraction turns joint 6 into the limit.
    With the clamp only, the planner rides the limit; with the joint-limit term it stops short
    of it."""
    start = np.array([-1.85, -1.05, 0.785, 0.524, 0.785, 2 * np.pi - 0.15])
    goal = start.copy()
    goal[5] = 0.2  # physically 2 pi + 0.2
    overrides = {"start.q": start.tolist(), "goal.q": goal.tolist(), "planner.max_steps": 300}
    q6 = {}
    for k in (0.0, 0.01):
        sc = load_scenario("paper_sphere", {**overrides, "planner.k_joint_limit": k})
        scene = build_scene(sc)
        p = APFPlanner(Problem.from_scenario(sc, scene))
        p.reset(start)
        highest = -np.inf
        for _ in range(300):
            info = p.step()
            highest = max(highest, info.q[5])
            if info.reached or info.trapped:
                break
        q6[k] = highest
    assert q6[0.0] == pytest.approx(2 * np.pi)  # the clamp
    assert q6[0.01] < 2 * np.pi - 0.01


@pytest.mark.parametrize("joint, side", [(3, -1), (3, 1), (4, -1), (4, 1)])
def test_episodes_that_start_near_a_limit_stay_in_range_and_reach(joint, side):
    """Physics episodes of the Table 2 task whose start has a wrist joint 0.1 rad from a limit of
    its +-2 pi range: no measured joint leaves its range, the arm keeps off the limit, and the goal
    is reached. With the clamp alone (k_joint_limit = 0) two of these starts ride the limit
    until the step budget runs out (measured in kinematic mode: docs/planner.md, "Joint limits")."""
    sc0 = load_scenario("paper_sphere")
    start = np.array(sc0.start_configurations()[0])
    lo, hi = np.array(UR5.joint_ranges).T
    start[joint] = (hi[joint] if side > 0 else lo[joint]) - side * 0.1
    sc = load_scenario("paper_sphere", {"start.q": start.tolist()})
    r, traj = run_episode(sc, record=True)
    q = traj.arrays()["q"]
    assert min((q - lo).min(), (hi - q).min()) > 0.02
    assert r.outcome == "reached", r.reason
    assert r.contacts == 0


@pytest.mark.parametrize("joint, side", [(3, 1), (4, -1)])
def test_without_the_term_the_planner_rides_the_limit(joint, side):
    """The same starts with the clamp alone: the planned joint sits on its limit and the goal is
    not reached within the budget."""
    sc0 = load_scenario("paper_sphere")
    start = np.array(sc0.start_configurations()[0])
    lo, hi = np.array(UR5.joint_ranges).T
    limit = hi[joint] if side > 0 else lo[joint]
    start[joint] = limit - side * 0.1
    sc = load_scenario(
        "paper_sphere",
        {"start.q": start.tolist(), "planner.k_joint_limit": 0.0, "planner.max_steps": 1500},
    )
    r, traj = run_episode(sc, mode="kinematic", record=True)
    assert r.outcome != "reached"
    assert np.abs(traj.arrays()["target"][:, joint] - limit).min() < 1e-9


@pytest.mark.parametrize(
    "name, joint, side",
    [
        ("iiwa7_sphere", 3, 1),
        ("iiwa7_sphere", 4, -1),
        ("iiwa7_sphere", 6, 1),
        ("iiwa7_gantry", 2, -1),
        ("iiwa7_gantry", 4, -1),
        ("iiwa7_gantry", 5, 1),
    ],
)
def test_iiwa_episodes_that_start_near_a_limit_stay_in_range_and_reach(name, joint, side):
    """The iiwa's +-120 and +-170 degree ranges bind: physics episodes whose start has one joint
    0.1 rad from a limit keep every measured joint inside its range (by more than 5 mrad) and
    reach the goal; with the clamp alone (and no null-space term) each of these plans rides the
    limit (kinematic mode)."""
    sc0 = load_scenario(name)
    start = np.array(sc0.start_configurations()[0])
    lo, hi = np.array(sc0.robot_description.joint_ranges).T
    limit = hi[joint] if side > 0 else lo[joint]
    start[joint] = limit - side * 0.1
    r, traj = run_episode(load_scenario(name, {"start.q": start.tolist()}), record=True)
    q = traj.arrays()["q"]
    assert min((q - lo).min(), (hi - q).min()) > 0.005
    assert r.outcome == "reached", r.reason
    assert r.contacts == 0 and r.self_contacts == 0
    bare = load_scenario(
        name,
        {"start.q": start.tolist(), "planner.k_joint_limit": 0.0, "planner.null_space_gain": 0.0},
    )
    _, traj = run_episode(bare, mode="kinematic", record=True)
    q = traj.arrays()["target"]
    assert min((q - lo).min(), (hi - q).min()) < 1e-9
