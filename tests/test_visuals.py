"""The arms' visual geoms (apf_mj/robots/visuals.py): visual only, along the joint axes, and
the collision capsules, masses, inertias and dynamics exactly as before they came."""

import re

import mujoco
import numpy as np
import pytest

from apf_mj.robots import ROBOTS, Tool
from apf_mj.robots.mjcf import model_xml, robot_spec
from apf_mj.robots.visuals import (
    VisualGeom,
    capsule_style,
    iiwa_style,
    style_of,
    ur_style,
    visual_style,
)

from .test_robots import _seven_joint_robot

CASES = dict(ROBOTS)
CASES["ur5+tool"] = ROBOTS["ur5"].with_tool(Tool(0.15, 0.02))
CASES["iiwa7+tool"] = ROBOTS["iiwa7"].with_tool(Tool(0.2, 0.02))

#: Masses, COMs, principal inertias and their frames (bodies 1..n: the base, then the links;
#: flattened, 15 digits) of the models as generated before the visual geoms changed (commit
#: c9d73bd, when the visuals were one capsule per collision capsule).
BEFORE = {
    "ur3": (
        "2 2 3.42 1.26 0.8 0.8 0.35",
        (
            "0 0 0.043 0 -0.0599 0 -0.121825 0 0.1198 -0.106625 0 0.0273 0 0 -0.042525 0 0 "
            "-0.042675 0 0 -0.01105"
        ),
        (
            "0.004096 0.00328066666666667 0.00328066666666667 0.00419200666666667 "
            "0.00419200666666667 0.0036 0.0194122969125 0.0194122969125 0.00498636 0.0052789340625 "
            "0.0052789340625 0.001008 0.0007272335 0.0007272335 0.00049 0.0007306415 0.0007306415 "
            "0.00049 0.0001792 0.000103845291666667 0.000103845291666667"
        ),
        (
            "0.500000000000001 0.500000000000001 -0.500000000000001 0.500000000000001 "
            "0.707106781186548 0.707106781186548 0 0 0.500000000000001 0.500000000000001 "
            "0.500000000000001 0.500000000000001 0.500000000000001 0.500000000000001 "
            "0.500000000000001 0.500000000000001 1 0 0 0 1 0 0 0 0.500000000000001 "
            "0.500000000000001 -0.500000000000001 0.500000000000001"
        ),
    ),
    "ur5": (
        "4 3.7 8.393 2.33 1.219 1.219 0.1879",
        (
            "0 0 0.04 0 -0.067925 0 -0.2125 0 0.13585 -0.196125 0 0.01615 0 0 -0.0465 0 0 "
            "-0.047325 0 0 -0.01115"
        ),
        (
            "0.0113 0.0072 0.0072 0.00896509152083333 0.00896509152083333 0.0065494625 "
            "0.131577760416667 0.131577760416667 0.01049125 0.03069363609375 0.03069363609375 "
            "0.00163828125 0.0013397449975 0.0013397449975 0.000922301495 0.001373571485625 "
            "0.001373571485625 0.0009270495 0.00017371355 9.46435075833333e-05 9.46435075833333e-05"
        ),
        (
            "0.500000000000001 0.500000000000001 -0.500000000000001 0.500000000000001 "
            "0.707106781186548 0.707106781186548 0 0 0.500000000000001 0.500000000000001 "
            "0.500000000000001 0.500000000000001 0.500000000000001 0.500000000000001 "
            "0.500000000000001 0.500000000000001 1 0 0 0 1 0 0 0 0.500000000000001 "
            "0.500000000000001 -0.500000000000001 0.500000000000001"
        ),
    ),
    "ur10": (
        "4 7.778 12.93 3.87 1.96 1.96 0.202",
        (
            "0 0 0.043 0 -0.1104705 0 -0.306 0 0.220941 -0.28615 0 0.049041 0 0 -0.05745 0 0 "
            "-0.05785 0 0 -0.0125"
        ),
        (
            "0.01805 0.0114903333333333 0.0114903333333333 0.0425780200326015 0.0425780200326015 "
            "0.021875625 0.4217539725 0.4217539725 0.036365625 0.109110551025 0.109110551025 "
            "0.006966 0.0031485783 0.0031485783 0.0019845 0.00317871003333333 0.00317871003333333 "
            "0.0019845 0.000204525 0.000112783333333333 0.000112783333333333"
        ),
        (
            "0.500000000000001 0.500000000000001 -0.500000000000001 0.500000000000001 "
            "0.707106781186548 0.707106781186548 0 0 0.500000000000001 0.500000000000001 "
            "0.500000000000001 0.500000000000001 0.500000000000001 0.500000000000001 "
            "0.500000000000001 0.500000000000001 1 0 0 0 1 0 0 0 0.500000000000001 "
            "0.500000000000001 -0.500000000000001 0.500000000000001"
        ),
    ),
    "iiwa7": (
        "3.863 2.7025 2.7258 3.175 2.73 1.69 1.8 0.4",
        "0 0 0.07 0 0 -0.05725 0 -0.09225 0 0 0 -0.10775 0 0.092 0 0 0 -0.108 0 0 0 0 0 -0.005",
        (
            "0.0178 0.0171 0.0141 0.00624818 0.00607662755208334 0.00607662755208334 "
            "0.0108832675875 0.0108832675875 0.0063020496 0.0159576161458333 0.0159576161458333 "
            "0.0073406 0.01085812 0.01085812 0.00631176 0.00852435999999999 0.00852435999999999 "
            "0.00390728 0.0039204 0.0031752 0.0031752 0.00018 9.33333333333333e-05 "
            "9.33333333333333e-05"
        ),
        (
            "0 0.707106781186549 0 0.707106781186549 0.500000000000001 0.500000000000001 "
            "-0.500000000000001 0.500000000000001 0.707106781186548 0.707106781186548 0 0 1 0 0 0 "
            "0.707106781186548 0.707106781186548 0 0 1 0 0 0 0.500000000000001 0.500000000000001 "
            "-0.500000000000001 0.500000000000001 0.500000000000001 0.500000000000001 "
            "-0.500000000000001 0.500000000000001"
        ),
    ),
    "ur5+tool": (
        "4 3.7 8.393 2.33 1.219 1.219 0.1879",
        (
            "0 0 0.04 0 -0.067925 0 -0.2125 0 0.13585 -0.196125 0 0.01615 0 0 -0.0465 0 0 "
            "-0.047325 0 0 0.075"
        ),
        (
            "0.0113 0.0072 0.0072 0.00896509152083333 0.00896509152083333 0.0065494625 "
            "0.131577760416667 0.131577760416667 0.01049125 0.03069363609375 0.03069363609375 "
            "0.00163828125 0.0013397449975 0.0013397449975 0.000922301495 0.001373571485625 "
            "0.001373571485625 0.0009270495 0.0003711025 0.0003711025 3.758e-05"
        ),
        (
            "0.500000000000001 0.500000000000001 -0.500000000000001 0.500000000000001 "
            "0.707106781186548 0.707106781186548 0 0 0.500000000000001 0.500000000000001 "
            "0.500000000000001 0.500000000000001 0.500000000000001 0.500000000000001 "
            "0.500000000000001 0.500000000000001 1 0 0 0 1 0 0 0 1 0 0 0"
        ),
    ),
    "iiwa7+tool": (
        "3.863 2.7025 2.7258 3.175 2.73 1.69 1.8 0.4",
        "0 0 0.07 0 0 -0.05725 0 -0.09225 0 0 0 -0.10775 0 0.092 0 0 0 -0.108 0 0 0 0 0 0.1",
        (
            "0.0178 0.0171 0.0141 0.00624818 0.00607662755208334 0.00607662755208334 "
            "0.0108832675875 0.0108832675875 0.0063020496 0.0159576161458333 0.0159576161458333 "
            "0.0073406 0.01085812 0.01085812 0.00631176 0.00852435999999999 0.00852435999999999 "
            "0.00390728 0.0039204 0.0031752 0.0031752 0.00137333333333333 0.00137333333333333 8e-05"
        ),
        (
            "0 0.707106781186549 0 0.707106781186549 0.500000000000001 0.500000000000001 "
            "-0.500000000000001 0.500000000000001 0.707106781186548 0.707106781186548 0 0 1 0 0 0 "
            "0.707106781186548 0.707106781186548 0 0 1 0 0 0 0.500000000000001 0.500000000000001 "
            "-0.500000000000001 0.500000000000001 1 0 0 0"
        ),
    ),
}


def _visual_geoms(m):
    return [i for i in range(m.ngeom) if m.geom_group[i] == 2]


@pytest.mark.parametrize("name", list(CASES))
def test_visual_geoms_are_visual_only(name):
    """Group 2, no contacts, zero density; every body (base and links) carries some."""
    m = robot_spec(CASES[name]).compile()
    vis = _visual_geoms(m)
    assert vis
    assert (m.geom_contype[vis] == 0).all() and (m.geom_conaffinity[vis] == 0).all()
    spec = robot_spec(CASES[name])
    for g in spec.geoms:
        if g.classname.name == "visual":
            assert g.density == 0.0 and g.group == 2
    assert {int(m.geom_bodyid[i]) for i in vis} == set(range(1, m.nbody))
    # every geom is either visual (group 2) or a collision capsule (group 3)
    assert sorted(set(m.geom_group.tolist())) == [2, 3]


@pytest.mark.parametrize("name", list(CASES))
def test_masses_and_inertias_are_unchanged(name):
    m = robot_spec(CASES[name]).compile()
    mass, ipos, inertia, iquat = (np.array(v.split(), dtype=float) for v in BEFORE[name])
    np.testing.assert_allclose(m.body_mass[1:], mass, rtol=1e-12, atol=0)
    np.testing.assert_allclose(m.body_ipos[1:].ravel(), ipos, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.body_inertia[1:].ravel(), inertia, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(np.abs(m.body_iquat[1:].ravel()), np.abs(iquat), atol=1e-12)


@pytest.mark.parametrize("name", list(CASES))
def test_collision_geoms_are_the_capsules(name):
    """One group-3 capsule per Robot.capsules entry, exactly where the description puts it."""
    robot = CASES[name]
    m = robot_spec(robot).compile()
    coll = [i for i in range(m.ngeom) if m.geom_group[i] == 3]
    assert [m.geom(i).name for i in coll] == [c.name for c in robot.capsules]
    for c in robot.capsules:
        g = m.geom(c.name)
        assert g.type == mujoco.mjtGeom.mjGEOM_CAPSULE
        assert (g.contype, g.conaffinity) == (1, 2)
        assert m.body(int(g.bodyid[0])).name == robot.link_names[c.link - 1]
        p0, p1 = np.asarray(c.p0), np.asarray(c.p1)
        np.testing.assert_allclose(g.size[:2], [c.radius, np.linalg.norm(p1 - p0) / 2], atol=1e-12)
        np.testing.assert_allclose(g.pos, (p0 + p1) / 2, atol=1e-12)
        axis = np.zeros(9)
        mujoco.mju_quat2Mat(axis, g.quat)
        np.testing.assert_allclose(
            np.abs(axis.reshape(3, 3)[:, 2] @ (p1 - p0)), np.linalg.norm(p1 - p0), atol=1e-9
        )


@pytest.mark.parametrize("name", ["ur5", "iiwa7", "ur5+tool"])
def test_dynamics_do_not_see_the_visual_geoms(name):
    """The model steps exactly (bit for bit) as the same model without its visual geoms."""
    xml = model_xml(CASES[name])
    bare = "\n".join(
        line for line in xml.splitlines() if not re.match(r'\s*<geom [^>]*class="visual"', line)
    )
    assert bare != xml
    results = []
    for text in (xml, bare):
        m = mujoco.MjModel.from_xml_string(text)
        d = mujoco.MjData(m)
        q0 = np.array(CASES[name].home_q) + 0.2
        d.qpos[:] = q0
        d.ctrl[:] = q0 + 0.3
        for _ in range(200):
            mujoco.mj_step(m, d)
        results.append((d.qpos.copy(), d.qvel.copy(), d.qfrc_actuator.copy()))
    for a, b in zip(*results):
        assert np.array_equal(a, b)


def test_each_family_has_its_style():
    assert all(style_of(ROBOTS[n]) is ur_style for n in ("ur3", "ur5", "ur10"))
    assert style_of(ROBOTS["iiwa7"]) is iiwa_style
    assert style_of(CASES["ur5+tool"]) is ur_style
    assert style_of(_seven_joint_robot()) is capsule_style
    m = robot_spec(_seven_joint_robot()).compile()  # an unknown arm: its capsules, drawn
    assert len(_visual_geoms(m)) == 1 + 7


def _world_axis(d, gid):
    return d.geom_xmat[gid].reshape(3, 3)[:, 2]


def _off_axis(point, anchor, axis):
    r = np.asarray(point) - anchor
    return np.linalg.norm(r - (r @ axis) * axis)


@pytest.mark.parametrize("name", ["ur3", "ur5", "ur10"])
def test_ur_housings_lie_along_the_joint_axes(name):
    """At random configurations each joint's housing cylinder is coaxial with its joint, as
    wide as its capsule; the upper arm and forearm tubes are slimmer than the housings."""
    robot = ROBOTS[name]
    m = robot_spec(robot).compile()
    d = mujoco.MjData(m)
    caps = {c.name: c.radius for c in robot.capsules}
    housing_capsule = ("shoulder", "shoulder", "elbow", "wrist_1", "wrist_2", "wrist_2")
    rng = np.random.default_rng(1)
    for _ in range(5):
        d.qpos[:] = rng.uniform(-np.pi, np.pi, 6)
        mujoco.mj_kinematics(m, d)
        for j in range(6):
            g = m.geom(f"joint_{j + 1}_visual").id
            assert m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER
            axis, anchor = d.xaxis[j], d.xanchor[j]
            assert abs(abs(_world_axis(d, g) @ axis) - 1) < 1e-9
            assert _off_axis(d.geom_xpos[g], anchor, axis) < 1e-9
            assert m.geom_size[g, 0] == pytest.approx(caps[housing_capsule[j]])
            cap = m.geom(f"joint_{j + 1}_cap_visual").id  # its cap, on the same axis
            assert _off_axis(d.geom_xpos[cap], anchor, axis) < 1e-9
    for tube, housings in (("upper_arm", (2, 3)), ("forearm", (3, 4))):
        r = m.geom(f"{tube}_visual").size[0]
        assert all(r < 0.85 * m.geom(f"joint_{k}_visual").size[0] for k in housings)
    assert m.geom("base_visual").size[0] == pytest.approx(robot.base_size[0])


def test_iiwa_housings_lie_along_the_pitch_joints():
    robot = ROBOTS["iiwa7"]
    m = robot_spec(robot).compile()
    d = mujoco.MjData(m)
    d.qpos[:] = [0.3, 0.6, 0.2, -1.3, 0.3, 1.0, 0.2]
    mujoco.mj_kinematics(m, d)
    for name, joint in (("shoulder", 1), ("elbow", 3), ("wrist", 5)):
        g = m.geom(f"{name}_visual").id
        axis, anchor = d.xaxis[joint], d.xanchor[joint]
        assert abs(abs(_world_axis(d, g) @ axis) - 1) < 1e-9
        assert _off_axis(d.geom_xpos[g], anchor, axis) < 1e-9
    # KUKA orange on the pitch links, light grey on the roll links
    orange = m.mat("robot_orange").rgba
    assert orange[0] > 0.9 and orange[2] < 0.2
    assert np.array_equal(m.mat_rgba[m.geom("link2_visual").matid[0]], orange)
    assert m.mat_rgba[m.geom("link3_visual").matid[0]][:3].min() > 0.8


@pytest.mark.parametrize("name", ["ur5+tool", "iiwa7+tool"])
def test_the_tool_is_drawn_in_amber(name):
    robot = CASES[name]
    m = robot_spec(robot).compile()
    g = m.geom("tool_visual")
    assert g.type == mujoco.mjtGeom.mjGEOM_CAPSULE and g.group == 2
    assert g.size[0] == pytest.approx(robot.tool.radius)
    assert g.size[1] == pytest.approx(robot.tool.length / 2)
    assert m.body(int(g.bodyid[0])).name == robot.link_names[-1]
    r, gr, b, _ = m.mat_rgba[g.matid[0]]
    assert r > 0.8 and 0.5 < gr < 0.8 and b < 0.3  # amber
    assert "tool_visual" not in {x.name for x in visual_style(ROBOTS[name[:-5]]).geoms}


def test_visual_geom_is_validated():
    with pytest.raises(ValueError, match="shape"):
        VisualGeom("x", 1, "cone", (0, 0, 0), (0, 0, 1), 0.1, "m")
    with pytest.raises(ValueError, match="p1"):
        VisualGeom("x", 1, "sphere", (0, 0, 0), (0, 0, 1), 0.1, "m")
    with pytest.raises(ValueError, match="radius"):
        VisualGeom("x", 1, "capsule", (0, 0, 0), (0, 0, 1), 0.0, "m")


def test_committed_models_name_their_materials():
    """The model files carry the visual materials (regenerate with `apf-mj model`)."""
    for robot in ROBOTS.values():
        text = robot.model_path.read_text()
        for name in visual_style(robot).materials:
            assert re.search(rf'<material name="{name}"', text)
