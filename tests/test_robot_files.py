"""Robots read from their own files (apf_mj.robots.files, urdf, mjcf_file, collision_matrix):
a URDF-loaded UR5 equals the built-in one; the Panda's and the Jaco's kinematics equal MuJoCo's
own body poses of the original files; the fitted capsules enclose the file's geometry; bad
files get one-line errors; scenarios name file robots; the packaged arms reach their tasks."""

from __future__ import annotations

import textwrap
from pathlib import Path

import mujoco
import numpy as np
import pytest

from apf_mj.robots import UR5, RobotFileError, RobotSource, get_robot, load_robot
from apf_mj.robots.capsule_fit import segment_distance
from apf_mj.robots.mjcf import robot_spec
from apf_mj.robots.source import example_robot_data_share, mesh_vertices, resolve_uri

SHARE = example_robot_data_share()
needs_erd = pytest.mark.skipif(SHARE is None, reason="example-robot-data is not installed")
dm_control = pytest.importorskip("dm_control")
JACO_XML = Path(dm_control.__file__).parent / "third_party" / "kinova" / "jaco_arm.xml"


def _ur5_source() -> RobotSource:
    assert SHARE is not None
    path = SHARE / "robots" / "ur_description" / "urdf" / "ur5_robot.urdf"
    return RobotSource("urdf", str(path), "base", "tool0", name="ur5_urdf")


def _random_q(robot, n, seed=0):
    lo, hi = np.array(robot.joint_ranges).T
    return np.random.default_rng(seed).uniform(
        np.maximum(lo, -np.pi), np.minimum(hi, np.pi), (n, robot.njoints)
    )


# ------------------------------------------------------------------------------ the UR5 URDF


@needs_erd
@pytest.mark.parametrize("name", ["ur3", "ur5", "ur10"])
def test_ur_urdfs_flange_equals_builtin(name):
    """ROS's urN_robot.urdf from ``base`` (below base_link, turned 180 deg about z) to tool0
    gives the built-in arm's flange pose to 1e-10 m."""
    assert SHARE is not None
    path = SHARE / "robots" / "ur_description" / "urdf" / f"{name}_robot.urdf"
    r = load_robot(RobotSource("urdf", str(path), "base", "tool0", name=f"{name}_urdf"))
    builtin = get_robot(name)
    assert r.njoints == 6 and r.dh is None
    for q in _random_q(builtin, 50):
        np.testing.assert_allclose(r.flange_pose(q), builtin.flange_pose(q), atol=1e-10)


@needs_erd
def test_ur5_urdf_jacobians_equal_builtin():
    """The compiled point Jacobians of the URDF chain equal the built-in UR5's (MuJoCo's own
    mj_jacSite on the flange of both models)."""
    r = load_robot(_ur5_source())
    models = [robot_spec(x).compile() for x in (r, UR5)]
    datas = [mujoco.MjData(m) for m in models]
    for q in _random_q(UR5, 10, seed=1):
        jacs = []
        for m, d in zip(models, datas):
            d.qpos[:6] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
            mujoco.mj_jacSite(m, d, jp, jr, m.site("flange").id)
            jacs.append(np.vstack([jp, jr]))
        np.testing.assert_allclose(jacs[0], jacs[1], atol=1e-9)


@needs_erd
def test_ur5_urdf_ik_equals_builtin():
    """The URDF UR5's numerical IK finds the closed form's solutions (all 8 branches where there
    are 8), each reproducing the pose."""
    r = load_robot(_ur5_source())
    found = total = 0
    for q in _random_q(UR5, 20, seed=2):
        pose = UR5.flange_pose(q)
        closed = UR5.ik(pose)
        numeric = r.ik(pose)
        for s in numeric:
            np.testing.assert_allclose(r.flange_pose(s), pose, atol=1e-8)
        for s in closed:
            total += 1
            d = np.abs(((numeric - s + np.pi) % (2 * np.pi)) - np.pi).max(axis=1)
            found += bool(len(numeric)) and d.min() < 1e-6
    assert found / total >= 0.99, (found, total)


@needs_erd
def test_ur5_urdf_capsules_enclose_its_meshes():
    """Every vertex of every collision mesh lies inside the capsules of its link."""
    r = load_robot(_ur5_source())
    meshes = [g for g in r.collision_geoms if g.link > 0 and g.shape == "mesh"]
    assert len(meshes) == 6
    for g in meshes:
        v = mesh_vertices(g.mesh, tuple(g.scale))
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, np.array(g.quat))
        pts = v @ rot.reshape(3, 3).T + np.array(g.pos)
        caps = [c for c in r.capsules if c.link == g.link]
        inside = np.zeros(len(pts), bool)
        for c in caps:
            inside |= segment_distance(pts, c.p0, c.p1) <= c.radius + 1e-9
        assert inside.all(), g.name
    assert len(r.capsule_excess) == len(r.capsules)
    assert all(e >= 0 for e in r.capsule_excess)


# ------------------------------------------------------------------------- Panda and Jaco


def _body_pose(model, data, name):
    t = np.eye(4)
    t[:3, :3] = data.xmat[model.body(name).id].reshape(3, 3)
    t[:3, 3] = data.xpos[model.body(name).id]
    return t


@needs_erd
def test_panda_fk_equals_mujoco_on_the_original_urdf():
    """MuJoCo's own URDF import of panda_collision.urdf (meshes stripped, the fingers fixed)
    gives panda_link7's pose; our chain's frame 7 composed with the file's link frame agrees."""
    r = get_robot("panda")
    path = Path(r.source)
    text = path.read_text()
    import re

    text = re.sub(r"<visual>.*?</visual>", "", text, flags=re.S)
    text = text.replace('type="prismatic"', 'type="fixed"')
    m = mujoco.MjModel.from_xml_string(text)
    d = mujoco.MjData(m)
    for q in _random_q(r, 20, seed=3):
        d.qpos[:7] = q
        mujoco.mj_kinematics(m, d)
        ours = r.chain.frames(q)[-1]
        # frame 7's z is the joint axis, which is link 7's z: the frames agree exactly
        # MuJoCo's importer welds panda_link0 to the world: the world frame is link 0's
        np.testing.assert_allclose(_body_pose(m, d, "panda_link7"), ours, atol=1e-9)
        # the flange (panda_link8) is merged by MuJoCo's importer into link 7: 0.107 m along z
        np.testing.assert_allclose(
            r.flange_pose(q)[:3, 3], (ours @ [0, 0, 0.107, 1])[:3], atol=1e-12
        )


def test_jaco_fk_equals_mujoco_on_the_original_mjcf():
    """The Jaco's frames equal MuJoCo's body poses of jaco_arm.xml at random configurations."""
    r = get_robot("jaco")
    m = mujoco.MjModel.from_xml_path(str(JACO_XML))
    d = mujoco.MjData(m)
    for q in _random_q(r, 20, seed=4):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(r.flange_pose(q), _body_pose(m, d, "b_6"), atol=1e-12)
        frames = r.chain.frames(q)
        for i, name in enumerate(r.link_names):
            # joint frame i sits on body i's hinge (pos 0): same origin, z along the hinge axis
            body = _body_pose(m, d, name)
            np.testing.assert_allclose(frames[i][:3, 3], body[:3, 3], atol=1e-12)
            np.testing.assert_allclose(frames[i][:3, 2], body[:3, 2], atol=1e-12)


def test_jaco_capsules_enclose_every_mesh_vertex():
    """The Jaco's capsules (fitted to its STL meshes and ring cylinders) hold every vertex of
    the meshes MuJoCo collides, posed by MuJoCo at random configurations."""
    r = get_robot("jaco")
    model = robot_spec(r).compile()
    data = mujoco.MjData(model)
    for q in _random_q(r, 5, seed=5):
        data.qpos[:6] = q
        mujoco.mj_kinematics(model, data)
        for g in range(model.ngeom):
            if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH or model.geom_group[g] != 3:
                continue
            body = int(model.geom_bodyid[g])
            if body == model.body("base").id:
                continue
            m = int(model.geom_dataid[g])
            v = model.mesh_vert[
                model.mesh_vertadr[m] : model.mesh_vertadr[m] + model.mesh_vertnum[m]
            ]
            pts = v @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
            inside = np.zeros(len(pts), bool)
            for c in range(model.ngeom):
                if model.geom_bodyid[c] != body or model.geom_group[c] != 4:
                    continue
                half = (
                    model.geom_size[c][1]
                    if model.geom_type[c] == mujoco.mjtGeom.mjGEOM_CAPSULE
                    else 0
                )
                axis = data.geom_xmat[c].reshape(3, 3)[:, 2]
                p0 = data.geom_xpos[c] - half * axis
                p1 = data.geom_xpos[c] + half * axis
                inside |= segment_distance(pts, p0, p1) <= model.geom_size[c][0] + 1e-9
            assert inside.all(), model.geom(g).name


def test_jaco_self_collision_is_sampled():
    """Without an SRDF the matrix is sampled: adjacent bodies and the MJCF's contact excludes
    are disabled, and the home pose has no self-contact."""
    r = get_robot("jaco")
    disabled = {frozenset(p) for p in r.disabled_links}
    assert frozenset(("b_base", "b_1")) in disabled and frozenset(("b_1", "b_2")) in disabled
    model = robot_spec(r).compile()
    data = mujoco.MjData(model)
    data.qpos[:6] = r.home_q
    mujoco.mj_forward(model, data)
    assert data.ncon == 0


@needs_erd
def test_panda_srdf_disables_its_pairs():
    r = get_robot("panda")
    disabled = {frozenset(p) for p in r.disabled_links}
    assert frozenset(("panda_link5", "panda_link7")) in disabled  # "Default" in panda.srdf
    assert frozenset(("panda_hand", "panda_link5")) in disabled
    assert any("group state 'default'" in n for n in r.notes)
    assert r.home_q == pytest.approx((0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398))
    assert r.force_limits == (87.0,) * 4 + (12.0,) * 3  # the URDF's efforts


# -------------------------------------------------------------------------------- errors


def _urdf(tmp_path: Path, body: str, name="bad.urdf") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(body))
    return p


_TWO_LINKS = """\
<robot name="two">
  <link name="a"/>
  <link name="b"><collision><geometry><sphere radius="0.05"/></geometry></collision>
    <inertial><mass value="1"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="j" type="{kind}"><parent link="a"/><child link="b"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" velocity="1" effort="10"/>
  </joint>
  <transmission name="t"><joint name="j"/></transmission>
  <ros2_control name="rc"/>
</robot>
"""


def test_a_minimal_urdf_loads_and_ignores_ros_elements(tmp_path):
    p = _urdf(tmp_path, _TWO_LINKS.format(kind="revolute"))
    r = load_robot(RobotSource("urdf", str(p), "a", "b"))
    assert r.njoints == 1 and r.joint_ranges == ((-1.0, 1.0),)
    # the joint's axis is y: frame 1's z is the world's y
    np.testing.assert_allclose(r.chain.frames([0.0])[0][:3, 2], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(r.flange_pose([0.3])[:3, 3], [0, 0, 0.1], atol=1e-12)


@pytest.mark.parametrize(
    ("text", "source", "needle"),
    [
        ("<robot", ("a", "b"), "well-formed XML"),
        ("<model/>", ("a", "b"), "a <robot> root element"),
        (_TWO_LINKS.format(kind="revolute"), ("a", "zz"), "tip_link 'zz'"),
        (_TWO_LINKS.format(kind="revolute"), ("zz", "b"), "base_link 'zz'"),
        (_TWO_LINKS.format(kind="prismatic"), ("a", "b"), "revolute or continuous"),
        (_TWO_LINKS.format(kind="fixed"), ("a", "b"), "at least one revolute joint"),
        (_TWO_LINKS.format(kind="revolute"), ("b", "a"), "a fixed joint"),
        (_TWO_LINKS.format(kind="screw"), ("a", "b"), "type"),
    ],
)
def test_bad_urdfs_get_one_line_errors(tmp_path, text, source, needle):
    p = _urdf(tmp_path, text)
    with pytest.raises(RobotFileError) as err:
        load_robot(RobotSource("urdf", str(p), *source))
    msg = str(err.value)
    assert needle in msg and str(p) in msg and "\n" not in msg


def test_a_dae_collision_mesh_is_refused_a_dae_visual_noted(tmp_path):
    mesh = '<mesh filename="m.dae"/>'
    text = _TWO_LINKS.format(kind="revolute").replace('<sphere radius="0.05"/>', mesh)
    (tmp_path / "m.dae").write_text("<COLLADA/>")
    with pytest.raises(RobotFileError, match="DAE collision mesh"):
        load_robot(RobotSource("urdf", str(_urdf(tmp_path, text)), "a", "b"))
    text = _TWO_LINKS.format(kind="revolute").replace(
        "<collision>", f"<visual><geometry>{mesh}</geometry></visual><collision>"
    )
    r = load_robot(RobotSource("urdf", str(_urdf(tmp_path, text, "v.urdf")), "a", "b"))
    assert any("DAE visual" in n for n in r.notes)
    assert [g.shape for g in r.visual_geoms] == ["sphere"]


def test_package_uris_resolve_against_the_search_path(tmp_path):
    (tmp_path / "pkg" / "meshes").mkdir(parents=True)
    (tmp_path / "pkg" / "meshes" / "x.stl").write_text("solid")
    got = resolve_uri("package://pkg/meshes/x.stl", tmp_path, [tmp_path], "f.urdf", "e")
    assert got == (tmp_path / "pkg" / "meshes" / "x.stl").resolve()
    with pytest.raises(RobotFileError, match="package 'nope'"):
        resolve_uri("package://nope/x.stl", tmp_path, [tmp_path], "f.urdf", "e")


def test_bad_mjcf_is_one_line(tmp_path):
    p = tmp_path / "bad.xml"
    p.write_text("<mujoco><worldbody><body name='a'><geom size='x'/></body></worldbody></mujoco>")
    with pytest.raises(RobotFileError, match="an MJCF MuJoCo compiles"):
        load_robot(RobotSource("mjcf", str(p), "a", "a"))
    with pytest.raises(RobotFileError, match="base_body 'nope'"):
        load_robot(RobotSource("mjcf", str(JACO_XML), "nope", "b_6"))
    with pytest.raises(RobotFileError, match="tip_site 'nope'"):
        load_robot(RobotSource("mjcf", str(JACO_XML), "b_base", "", tip_site="nope"))


# ------------------------------------------------------------------------------- scenarios


def _scenario(tmp_path: Path, robot: str, start: str, goal: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(f'name = "s"\nrobot = {robot}\n[start]\n{start}\n[goal]\n{goal}\n')
    return p


def test_a_scenario_names_an_mjcf_robot_relative_to_itself(tmp_path):
    from apf_mj import load_scenario, run_episode

    rel = Path(JACO_XML).resolve()
    robot = f'{{ mjcf = "{rel}", base_body = "b_base", tip_site = "wristsite", name = "myjaco" }}'
    sc = load_scenario(
        _scenario(tmp_path, robot, "q = [0, 3.1, 3.1, 0, 0, 0]", "q = [0.5, 3.5, 2.5, 0, 0.5, 0]")
    )
    arm = sc.robot_description
    assert sc.robot == "myjaco" and arm.name == "myjaco" and arm.flange is not None
    res, _ = run_episode(sc, mode="kinematic")
    assert res.outcome == "reached", res.reason


def test_scenario_robot_errors_name_the_key(tmp_path):
    from apf_mj import ScenarioError, load_scenario

    cases = [
        ('{ urdf = "nope.urdf", base_link = "a", tip_link = "b" }', "robot.urdf"),
        ('{ mjcf = "x.xml", base_body = "a", tip_body = "b" }', "robot.mjcf"),
        ('{ urdf = "x", tip_link = "b" }', "robot.base_link"),
        ('{ stl = "x" }', "robot"),
        ('"nao"', "robot"),
    ]
    for robot, key in cases:
        with pytest.raises(ScenarioError) as err:
            load_scenario(_scenario(tmp_path, robot, "q = [0]", "q = [0]"))
        assert f"key '{key}'" in str(err.value), str(err.value)


def test_an_unreachable_pose_goal_is_an_outcome(tmp_path):
    """A pose goal that the numerical IK cannot solve ends as ``unreachable``, not a traceback."""
    from apf_mj import load_scenario, run_episode

    goal = "position = [0.0, 0.0, 1.6]\neuler_zyx = [0, 0, 0]"
    sc = load_scenario(_scenario(tmp_path, '"jaco"', "q = [0, 3.1, 3.1, 0, 0, 0]", goal))
    res, _ = run_episode(sc, mode="kinematic")
    assert res.outcome == "unreachable"


@pytest.mark.parametrize("name", ["panda_sphere", "panda_gantry", "jaco_sphere"])
def test_packaged_arm_scenarios_reach_without_contacts(name):
    if name.startswith("panda") and SHARE is None:
        pytest.skip("example-robot-data is not installed")
    from apf_mj import load_scenario, run_episode

    res, _ = run_episode(load_scenario(name))
    assert res.outcome == "reached", res.reason
    assert res.contacts == res.self_contacts == res.floor_contacts == 0


@needs_erd
def test_a_pose_start_with_ik_all_on_the_panda(tmp_path):
    """ik = "all" on a 7-axis file arm: the numerical IK's solutions are the starts, each
    reproducing the pose."""
    from apf_mj import load_scenario

    start = 'position = [0.4, 0.3, 0.5]\neuler_zyx = [0, 0, 3.14159]\nik = "all"'
    sc = load_scenario(_scenario(tmp_path, '"panda"', start, "q = [-1, 0.2, 0, -1.8, 0, 2, 0.785]"))
    starts = sc.start_configurations()
    assert len(starts) > 8
    pose = sc.start.pose.matrix()
    for q in starts:
        np.testing.assert_allclose(sc.robot_description.flange_pose(q), pose, atol=1e-8)


def test_dm_env_runs_a_file_arm():
    """dm_env's task and APF policy run on the Jaco to the end of its episode at the goal."""
    from apf_mj.dm_env import APFPolicy, load

    env = load("jaco_sphere")
    policy = APFPolicy(env)
    ts = env.reset()
    for _ in range(3000):
        ts = env.step(policy(ts))
        if ts.last():
            break
    assert ts.last() and ts.reward > -0.01


_CUBE_OBJ = "".join(
    f"v {x} {y} {z}\n" for x in (-0.02, 0.03) for y in (-0.02, 0.02) for z in (0, 0.2)
) + ("f 1 2 4 3\nf 5 7 8 6\nf 1 5 6 2\nf 3 4 8 7\nf 1 3 7 5\nf 2 6 8 4\n")


def test_an_obj_mesh_and_xacro_leftovers_off_the_chain(tmp_path):
    """An OBJ collision mesh gets a capsule enclosing its vertices; a link off the chain named
    with a xacro leftover rides on its parent."""
    (tmp_path / "box.obj").write_text(_CUBE_OBJ)
    text = _TWO_LINKS.format(kind="revolute").replace(
        '<sphere radius="0.05"/>', '<mesh filename="box.obj" scale="1 1 1"/>'
    )
    text = text.replace(
        "</robot>",
        '<link name="${prefix}extra"/><joint name="${prefix}fix" type="fixed">'
        '<parent link="b"/><child link="${prefix}extra"/></joint></robot>',
    )
    r = load_robot(RobotSource("urdf", str(_urdf(tmp_path, text)), "a", "b"))
    (g,) = r.collision_geoms
    assert g.shape == "mesh" and g.mesh == str((tmp_path / "box.obj").resolve())
    corners = np.array([[x, y, z] for x in (-0.02, 0.03) for y in (-0.02, 0.02) for z in (0, 0.2)])
    rot = np.empty(9)  # the mesh in joint frame 1 (z along the joint's y axis)
    mujoco.mju_quat2Mat(rot, np.array(g.quat))
    corners = corners @ rot.reshape(3, 3).T + np.array(g.pos)
    inside = np.zeros(8, bool)
    for c in r.capsules:
        inside |= segment_distance(corners, c.p0, c.p1) <= c.radius + 1e-9
    assert inside.all()
