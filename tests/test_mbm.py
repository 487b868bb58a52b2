"""MotionBenchMaker import (apf_mj.readers.mbm, apf_mj.sweep.variation): frames, goal queries,
variations and bad files, on small problem sets written here in MotionBenchMaker's format (its
own files are not part of this repository)."""

from __future__ import annotations

import math
import textwrap
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("yaml")

from apf_mj.errors import ScenarioError  # noqa: E402
from apf_mj.readers.mbm import (  # noqa: E402
    UR5_BASE_LINK,
    UR5_TOOL,
    ee_link_in_tool0,
    import_problem,
    read_problem,
)
from apf_mj.rotations import quat_to_matrix  # noqa: E402
from apf_mj.scenario import load_scenario  # noqa: E402
from apf_mj.sweep import load_sweep, problem  # noqa: E402

SCENE = """\
world:
  collision_objects:
    - header: {frame_id: base_link}
      id: Can1
      primitives: [{type: cylinder, dimensions: [0.14, 0.03]}]
      primitive_poses: [{position: [0.6, 0.1, 0.3], orientation: [0, 0, 0, 1]}]
    - header: {frame_id: base_link}
      id: shelf
      primitives: [{type: box, dimensions: [0.4, 0.8, 0.04]}]
      primitive_poses: [{position: [0.7, 0, 0.21], orientation: [0, 0, 0.383, 0.924]}]
"""
VARIATION = """\
- names: ["World"]
  position: [0.1, 0.1, 0.05]
  orientation: [0, 0, 0.5]
  type: "uniform"
- names: ["Can1"]
  position: [0, 0.2, 0]
  orientation: [0, 0, 0]
  type: "uniform"
"""
QUERIES = """\
goal_queries:
  - objects: ["Can1"]
    tag: "Front"
    offset:
      position: [-0.2, 0.0, 0.02]
      orientation: [0, 0, 0, 1]
      position_tol: [0.01, 0.01, 0.01]
      orientation_tol: [0.01, 0.01, 0.01]
    attached: "False"
"""
ROBOT = {
    "ur5": """\
robot_state:
  joint_state:
    name: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint,
           wrist_2_joint, wrist_3_joint, finger]
    position: [1.57, -1.5707, 0.0, -1.5707, -1.57, 3.14, 0]
""",
    "panda": """\
robot_state:
  joint_state:
    name: [panda_finger_joint1, panda_joint1, panda_joint2, panda_joint3, panda_joint4,
           panda_joint5, panda_joint6, panda_joint7]
    position: [0.065, 0, -0.785, 0, -2.356, 0, 1.571, 0.785]
""",
}


def _set(tmp_path: Path, robot: str = "ur5", **files) -> Path:
    root = tmp_path / "motion_bench_maker"
    texts = {"scene": SCENE, "variation": VARIATION, "queries": QUERIES} | files
    (root / "configs" / "scenes" / "t").mkdir(parents=True)
    (root / "configs" / "robots").mkdir(parents=True)
    (root / "configs" / "problems").mkdir(parents=True)
    for k, text in texts.items():
        (root / "configs" / "scenes" / "t" / f"{k}.yaml").write_text(text)
    (root / "configs" / "robots" / f"{robot}.yaml").write_text(ROBOT[robot])
    pkg = "package://motion_bench_maker/configs"
    spec = textwrap.dedent(
        f"""\
        robot_description: {pkg}/robots/{robot}.yaml
        scene: {pkg}/scenes/t/scene.yaml
        queries: {pkg}/scenes/t/queries.yaml
        variation: {pkg}/scenes/t/variation.yaml
        planning_group: arm
        samples: 20
        base_offset: {{position: [0, 0, -0.5], orientation: [0, 0, 0, 1]}}
        ee_offset: {{position: [0.03, 0, 0], orientation: [0, 0, 0, 1]}}
        """
    )
    path = root / "configs" / "problems" / f"t_{robot}.yaml"
    path.write_text(spec)
    return path


def _mat(position, quat_xyzw) -> np.ndarray:
    x, y, z, w = quat_xyzw
    t = np.eye(4)
    t[:3, :3] = quat_to_matrix((w, x, y, z))
    t[:3, 3] = position
    return t


def _rz(a: float) -> np.ndarray:
    t = np.eye(4)
    t[:2, :2] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
    return t


def _ur5_base() -> np.ndarray:
    """MotionBenchMaker's UR5 root -> apf-mj's base: base_link (raised, turned 1.57) then ROS's
    base below it (turned by -pi)."""
    x, y, z, yaw = UR5_BASE_LINK
    b = _rz(yaw)
    b[:3, 3] = (x, y, z)
    return b @ _rz(-math.pi)


def test_ee_link_in_tool0_matches_the_ur5_urdf():
    """ROS's ur5_robot.urdf: tool0^-1 ee_link at random configurations is the importer's fixed
    transform (so a query for MotionBenchMaker's ee_link lands on the right flange pose)."""
    from apf_mj.robots import RobotSource, load_robot
    from apf_mj.robots.source import example_robot_data_share

    share = example_robot_data_share()
    if share is None:
        pytest.skip("example-robot-data is not installed")
    urdf = str(share / "robots" / "ur_description" / "urdf" / "ur5_robot.urdf")
    tool0 = load_robot(RobotSource("urdf", urdf, "base", "tool0", name="t0"))
    ee = load_robot(RobotSource("urdf", urdf, "base", "ee_link", name="ee"))
    for q in np.random.default_rng(0).uniform(-3, 3, (5, 6)):
        rel = np.linalg.inv(tool0.flange_pose(q)) @ ee.flange_pose(q)
        np.testing.assert_allclose(rel, ee_link_in_tool0(), atol=1e-9)


def test_ur5_frames_obstacles_and_goal(tmp_path):
    """Obstacles: base_offset O, the base link B, apf-mj's base A: A^-1 O B P. The goal: the can's
    pose times the query offset, ee_offset^-1, ee_link -> tool0 and the tool (the TCP)."""
    p = read_problem(_set(tmp_path))
    a = _ur5_base()
    x, y, z, yaw = UR5_BASE_LINK
    b = _rz(yaw)
    b[:3, 3] = (x, y, z)
    o = np.eye(4)
    o[2, 3] = -0.5
    can = np.linalg.inv(a) @ o @ b @ _mat([0.6, 0.1, 0.3], [0, 0, 0, 1])
    c = p.obstacles[0]
    assert c["type"] == "cylinder" and c["radius"] == 0.03 and c["length"] == 0.14
    np.testing.assert_allclose(c["center"], can[:3, 3], atol=1e-9)
    np.testing.assert_allclose(quat_to_matrix(c["quat"]), can[:3, :3], atol=1e-9)
    shelf = np.linalg.inv(a) @ o @ b @ _mat([0.7, 0, 0.21], [0, 0, 0.383, 0.924])
    np.testing.assert_allclose(p.obstacles[1]["center"], shelf[:3, 3], atol=1e-9)
    assert p.obstacles[1]["size"] == [0.4, 0.8, 0.04]
    ee_offset = np.eye(4)
    ee_offset[0, 3] = 0.03
    tcp = (
        can
        @ _mat([-0.2, 0, 0.02], [0, 0, 0, 1])
        @ np.linalg.inv(ee_offset)
        @ np.linalg.inv(ee_link_in_tool0())
        @ UR5_TOOL.matrix()
    )
    doc = p.scenario()
    np.testing.assert_allclose(doc["goal"]["position"], tcp[:3, 3], atol=1e-9)
    np.testing.assert_allclose(quat_to_matrix(doc["goal"]["quat"]), tcp[:3, :3], atol=1e-9)
    assert doc["start"]["q"] == [1.57, -1.5707, 0.0, -1.5707, -1.57, 3.14]
    assert doc["planner"]["floor_height"] == pytest.approx(-0.9144)


def test_panda_frames_are_the_root(tmp_path):
    p = read_problem(_set(tmp_path, "panda"))
    np.testing.assert_allclose(p.obstacles[0]["center"], [0.6, 0.1, -0.2], atol=1e-12)
    assert p.robot == "panda" and p.tool is None and len(p.start) == 7
    # a floor below everything: the lowest obstacle's reach and the world noise's
    assert p.scenario()["planner"]["floor_height"] < -0.2 - 0.07 - 0.05


def test_the_sweep_draws_world_and_object_variations(tmp_path):
    """Every drawn scene is the nominal one moved by one world pose (about the root's z, within
    its bounds) and the can by one more pose in its own frame (y within +-0.2); the goal follows
    the drawn can."""
    scenario, sweep = import_problem(_set(tmp_path, "panda"), tmp_path / "out", seed=5)
    base = load_scenario(scenario)
    sw = load_sweep(sweep)
    sw_draws = replace(sw, reject_collisions=False)  # the draws alone, not their validity
    assert sw.episodes == 20 and [v["algorithm"] for v in sw.variants] == [
        "apf",
        "apf-guided",
        "mink",
        "ompl",
    ]
    shelf0 = np.asarray(base.obstacles[1].center)
    can0 = np.asarray(base.obstacles[0].center)
    yaws, lateral = [], []
    for i in range(20):
        sc, params = problem(sw_draws, i)
        shelf, can = sc.obstacles[1], sc.obstacles[0]
        # world: the shelf's rotation about z relative to its nominal one
        rel = shelf.rotation @ base.obstacles[1].rotation.T
        yaw = math.atan2(rel[1, 0], rel[0, 0])
        assert abs(yaw) <= 0.5 + 1e-9 and abs(rel[2, 2] - 1) < 1e-9
        w = np.eye(4)
        w[:3, :3] = rel
        w[:3, 3] = np.asarray(shelf.center) - rel @ shelf0
        assert np.all(np.abs(w[:3, 3]) <= [0.1, 0.1, 0.05 + 1e-9])
        yaws.append(yaw)
        # the can: the world pose, then a shift along its own y
        moved = w[:3, :3] @ can0 + w[:3, 3]
        local = can.rotation.T @ (np.asarray(can.center) - moved)
        assert abs(local[0]) < 1e-9 and abs(local[2]) < 1e-9 and abs(local[1]) <= 0.2 + 1e-9
        lateral.append(local[1])
        # the goal: the can's pose times the query
        q = sw.goal_queries[0]
        goal = np.eye(4)
        goal[:3, :3] = can.rotation
        goal[:3, 3] = can.center
        goal = goal @ _mat(q.position, [*q.quat[1:], q.quat[0]])
        np.testing.assert_allclose(sc.goal.position, goal[:3, 3], atol=1e-9)
        assert params["goal_query"] == "Can1_Front"
    assert np.std(yaws) > 0.1 and np.std(lateral) > 0.05  # the draws vary


@pytest.mark.parametrize(
    ("edit", "key", "words"),
    [
        ({"queries": QUERIES.replace('"Can1"', '"Can9"')}, "goal_queries[0].objects", "Can9"),
        ({"variation": VARIATION.replace('["Can1"]', '["Nope"]')}, "[1].names", "Nope"),
        ({"scene": SCENE.replace("cylinder", "cone")}, "primitives[0].type", "box, cylinder"),
        ({"scene": SCENE + "    - id: m\n      meshes: [{}]\n"}, "meshes", "meshes are not"),
        ({"queries": "start_queries: [1]\n" + QUERIES}, "start_queries", "not supported"),
        ({"variation": "names: 1\n"}, "(file)", "a list of variations"),
        ({"scene": "world: [\n"}, "(file)", "well-formed YAML"),
    ],
)
def test_bad_sets_are_one_line_errors(tmp_path, edit, key, words):
    path = _set(tmp_path, **edit)
    with pytest.raises(ScenarioError) as err:
        read_problem(path)
    msg = str(err.value)
    assert key in msg and words in msg and "\n" not in msg


def test_an_unknown_robot_and_a_missing_file(tmp_path):
    path = _set(tmp_path)
    path.write_text(path.read_text().replace("robots/ur5.yaml", "robots/fetch.yaml"))
    with pytest.raises(ScenarioError, match="robot_description"):
        read_problem(path)
    (path.parents[1] / "robots" / "fetch.yaml").write_text(ROBOT["ur5"])
    with pytest.raises(ScenarioError, match="the arms apf-mj has"):
        read_problem(path)


def test_the_cli_writes_both_files(tmp_path):
    from apf_mj.cli import main

    assert main(["mbm", str(_set(tmp_path)), "--out", str(tmp_path / "o"), "--samples", "7"]) == 0
    assert load_sweep(tmp_path / "o" / "t_ur5_sweep.toml").episodes == 7
    assert main(["mbm", str(tmp_path / "nope.yaml"), "--out", str(tmp_path / "o")]) == 2


def test_the_draw_checker_uses_the_floor_height(tmp_path):
    """A sweep's collision check of drawn starts and goals puts the floor where the scenario
    does (planner.floor_height), not at z = 0: an arm reaching below its base is free above a
    floor 1 m down, and touches a floor at 0."""
    from apf_mj.sweep.problems import _Checker

    q_down = np.array([0.0, 0.6, 0.8, 0.0, 0.0, 0.0])  # the UR5 reaching below its base
    verdicts = {}
    for height in (0.0, -1.0):
        base = tmp_path / f"b{height}.toml"
        base.write_text(
            'name = "b"\nrobot = "ur5"\n[start]\nq = [0, -1.57, 0, 0, 0, 0]\n'
            f"[goal]\nq = [0.5, -1.2, 0.3, 0, 0, 0]\n[planner]\nfloor_height = {height}\n"
        )
        sweep = tmp_path / f"s{height}.toml"
        sweep.write_text(f'name = "s"\nbase = "{base.name}"\nepisodes = 1\nseed = 1\n')
        checker = _Checker(load_sweep(sweep))
        checker.kin.update(q_down)
        assert checker.kin.capsule_segments()[:, :, 2].min() < -0.1
        verdicts[height] = checker.free(q_down, ())
    assert verdicts == {0.0: False, -1.0: True}


def test_the_scene_planner_and_oracle_floors_follow_the_height():
    """planner.floor_height moves MuJoCo's floor plane, the planner's floor field and the
    validity checker's floor together."""
    import mujoco

    from apf_mj.global_planning.validity import ValidityChecker
    from apf_mj.planners.base import field_table
    from apf_mj.scene import build_scene

    sc = load_scenario("paper_sphere", {"planner.floor_height": -0.8})
    m = build_scene(sc).model
    assert m.geom_pos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")][2] == -0.8
    floor = field_table((), sc.planner, 6)[-1].obstacle
    assert floor.height == -0.8
    q_down = np.array([0.0, 0.6, 0.8, 0.0, 0.0, 0.0])
    for height, valid in ((0.0, False), (-0.8, True)):
        checker = ValidityChecker.for_robot(
            sc.robot_description, (), margin=0.0, floor_height=height
        )
        assert checker.is_valid(q_down) is valid
