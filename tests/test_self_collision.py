"""Self-collision: the pairs, their distances against MuJoCo's own, the contact verdict, and the
planner's repulsion between links."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from apf_mj.episode import run_episode
from apf_mj.kernels.self_collision import segment_closest as kernel_segment_closest
from apf_mj.kinematics import Kinematics
from apf_mj.planners import Problem
from apf_mj.planners.apf import APFPlanner
from apf_mj.robots import ROBOTS, UR5
from apf_mj.robots.mjcf import robot_spec
from apf_mj.scenario import load_scenario
from apf_mj.scene import build_scene
from apf_mj.self_collision import SelfPairs, segment_closest

#: The Experiment 3 start pose's IK solution 0 folds the UR5's wrist into its forearm.
FOLDED_UR5 = (0.173, -2.991, 1.376, 1.616, -2.969, -3.142)


def _ranges(robot):
    return np.array(robot.joint_ranges).T


def test_segment_closest_matches_mujoco_capsule_distance():
    """The closest points of two capsule axes give MuJoCo's own capsule-capsule distance
    (mj_geomDistance), numpy and compiled alike, parallel segments included."""
    spec = mujoco.MjSpec()
    for name in ("a", "b"):
        b = spec.worldbody.add_body(name=name, mocap=True)
        b.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.03, 0.1, 0])
    m = spec.compile()
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    fromto = np.empty(6)
    checked = 0
    for k in range(300):
        a0, b0 = rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.3, 0.3, 3)
        ua = rng.normal(size=3)
        ub = ua.copy() if k % 5 == 0 else rng.normal(size=3)  # every fifth pair parallel
        ua, ub = 0.1 * ua / np.linalg.norm(ua), 0.1 * ub / np.linalg.norm(ub)
        segs = ((a0 - ua, a0 + ua), (b0 - ub, b0 + ub))
        for i, (c, u) in enumerate(((a0, ua), (b0, ub))):
            d.mocap_pos[i] = c
            quat = np.empty(4)
            mujoco.mju_quatZ2Vec(quat, u)
            d.mocap_quat[i] = quat
        mujoco.mj_forward(m, d)
        dist = mujoco.mj_geomDistance(m, d, 0, 1, 1.0, fromto)
        pa, pb, axis = segment_closest(*segs[0], *segs[1])
        qa, qb = np.empty(3), np.empty(3)
        axis_k = kernel_segment_closest(*segs[0], *segs[1], qa, qb)
        assert axis == pytest.approx(axis_k, abs=1e-12)
        assert np.allclose(pa, qa, atol=1e-12) and np.allclose(pb, qb, atol=1e-12)
        assert np.linalg.norm(pa - pb) == pytest.approx(axis, abs=1e-12)
        if dist < 1.0:  # within mj_geomDistance's search distance
            assert axis - 0.06 == pytest.approx(dist, abs=1e-6)
            checked += 1
    assert checked > 200


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_pairs_are_non_adjacent_and_excluded_neighbours_never_touch(name):
    """Every pair lies on links two frames apart or more; the excluded neighbours never touch
    over random configurations; at the home pose every pair keeps 4 cm, twice the planner's
    2 cm influence distance (the UR3's forearm and wrist 2 are the nearest, 4.5 cm apart)."""
    robot = ROBOTS[name]
    caps = robot.capsules
    for i, j in robot.self_collision_pairs:
        assert abs(caps[i].link - caps[j].link) >= 2
    kin = Kinematics(robot_spec(robot).compile(), robot)
    names = [c.name for c in caps]
    excluded = [(names.index(a), names.index(b)) for a, b in robot.self_collision_exclude]
    pairs = SelfPairs(kin)
    lo, hi = _ranges(robot)
    rng = np.random.default_rng(0)
    for _ in range(400):
        kin.update(rng.uniform(lo, hi))
        segs = kin.capsule_segments()
        for i, j in excluded:
            gap = segment_closest(*segs[i], *segs[j])[2] - caps[i].radius - caps[j].radius
            assert gap > 0, (name, names[i], names[j])
    kin.update(robot.home_q)
    assert pairs.clearance() > 0.04


def test_a_folded_arm_is_a_self_collision_in_mujoco_and_in_the_planner():
    """A configuration that folds the UR5's wrist into its forearm: MuJoCo's contact_self sensor
    counts it, only self-collision pairs touch, the planner's clearance is negative, and an
    episode starting there is start_in_collision."""
    sc = load_scenario("paper_experiment3")
    scene = build_scene(sc)
    m, d = scene.model, mujoco.MjData(scene.model)
    kin = Kinematics(m, sc.robot_description)
    d.qpos[kin.joint_qpos_adr] = FOLDED_UR5
    mujoco.mj_forward(m, d)
    assert scene.self_contacts(d) > 0
    pair_names = {
        frozenset((UR5.capsules[i].name, UR5.capsules[j].name)) for i, j in UR5.self_collision_pairs
    }
    robot_robot = 0
    for c in d.contact[: d.ncon]:
        if m.geom_contype[c.geom1] == m.geom_contype[c.geom2] == 1:
            robot_robot += 1
            assert frozenset((m.geom(c.geom1).name, m.geom(c.geom2).name)) in pair_names
    assert robot_robot == scene.self_contacts(d)
    kin.update(FOLDED_UR5)
    assert SelfPairs(kin).clearance() < -0.03
    r, _ = run_episode(sc, np.array(FOLDED_UR5), mode="kinematic")
    assert r.outcome == "start_in_collision" and "folds the arm onto itself" in r.reason


def test_adjacent_links_never_collide_in_mujoco():
    """Adjacent links (and the excluded neighbours) have no contact pair: a sharply bent elbow
    touches nothing of its own neighbours."""
    m = robot_spec(UR5).compile()
    d = mujoco.MjData(m)
    d.qpos[:] = [0, -np.pi / 2, 2.8, 0, 0, 0]
    mujoco.mj_forward(m, d)
    names = {c.name: c.link for c in UR5.capsules}
    for c in d.contact[: d.ncon]:
        a, b = m.geom(c.geom1).name, m.geom(c.geom2).name
        assert abs(names[a] - names[b]) >= 2


def test_the_self_repulsion_pushes_the_links_apart():
    """With no attraction and no obstacle, from random UR5 poses with one self-collision pair
    within the influence distance, one small step increases that pair's clearance: the step is
    along (J_a - J_b)^T u, so the clearance's rate is a weighted sum of squares (>= 0). Without
    the self term the arm does not move."""
    overrides = {
        "planner.self_collision": True,
        "planner.k_att_position": 0.0,
        "planner.k_att_orientation": 0.0,
        "planner.repulsion_fade_distance": 0.0,
        "planner.step_size": 0.002,
        "planner.k_joint_limit": 0.0,
        "planner.avoid_floor": False,
    }
    sc = load_scenario("paper_sphere", overrides)
    scene = build_scene(sc)
    problem = Problem(sc.robot_description, (), sc.goal, sc.planner, model=scene.model)
    p = APFPlanner(problem)
    off = APFPlanner(
        replace(
            problem,
            settings=load_scenario(
                "paper_sphere", {**overrides, "planner.self_collision": False}
            ).planner,
        )
    )
    lo, hi = _ranges(UR5)
    rng = np.random.default_rng(11)
    tried = 0
    while tried < 40:
        q0 = rng.uniform(lo, hi)
        p.kin.update(q0)
        clear = p.self_pairs.closest()[2]
        near = clear < sc.planner.self_influence_distance
        if near.sum() != 1 or clear.min() < 0.005:
            continue
        k = int(np.argmax(near))
        p.reset(q0)
        q1 = p.step().q
        if np.abs(q1 - q0).max() < 1e-9:  # a degenerate pose: the force passes through the axes
            continue
        tried += 1
        p.kin.update(q1)
        assert p.self_pairs.closest()[2][k] > clear[k]
        off.reset(q0)
        assert np.abs(off.step().q - q0).max() < 1e-12


def test_the_planner_no_longer_passes_through_itself():
    """Experiment 3's start 6: without the self term the arm swings its forearm through its
    shoulder (MuJoCo reports the self-collision); with it, no self-contact happens."""
    q0 = load_scenario("paper_experiment3").start_configurations()[6]
    off, _ = run_episode(load_scenario("paper_experiment3"), q0, mode="kinematic")
    assert off.outcome == "collision" and "self-collision" in off.reason and off.self_contacts
    sc = load_scenario("paper_experiment3", {"planner.self_collision": True})
    on, _ = run_episode(sc, q0, mode="kinematic")
    assert on.self_contacts == 0 and on.outcome != "collision"


def test_a_folded_iiwa_with_a_tool_is_noticed():
    """The iiwa's own capsules never touch within its joint ranges (0 of 2000 random poses), but
    with a 0.2 m tool the arm can fold the tool onto its first link: MuJoCo's contact_self
    sensor, the planner's pair clearance and the episode's start check all see it."""
    from apf_mj.robots import IIWA7, Tool
    from apf_mj.scenario import scenario_from_dict

    q = (2.556, 1.729, 1.384, -2.059, -0.344, 2.0934, 0.144)
    robot = IIWA7.with_tool(Tool(0.2, 0.03))
    m = robot_spec(robot).compile()
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    names = {(m.geom(c.geom1).name, m.geom(c.geom2).name) for c in d.contact[: d.ncon]}
    assert ("link1", "tool") in names or ("tool", "link1") in names
    kin = Kinematics(m, robot)
    kin.update(q)
    assert SelfPairs(kin).clearance() < -0.02
    doc = {
        "name": "folded",
        "robot": "iiwa7",
        "tool": {"length": 0.2, "radius": 0.03},
        "start": {"q": list(q)},
        "goal": {"q": list(IIWA7.home_q)},
    }
    r, _ = run_episode(scenario_from_dict(doc), mode="kinematic")
    assert r.outcome == "start_in_collision" and "folds" in r.reason
