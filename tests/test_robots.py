"""The robot descriptions (apf_mj.robots): every arm's model, kinematics, IK, servos, scenarios.

Each registered robot is checked the way the UR5 always was: its generated MJCF against a plain
numpy evaluation of its DH table, its point Jacobians against finite differences, its closed-form
IK by round trips, its servos by a step and a hold, its file in models/ by the generator. A
seven-joint arm built in the test checks that nothing assumes six joints.
"""

from __future__ import annotations

import dataclasses
import json

import mujoco
import numpy as np
import pytest

from apf_mj.clearance import CapsuleSamples
from apf_mj.episode import run_episode
from apf_mj.errors import ScenarioError
from apf_mj.kinematics import Kinematics
from apf_mj.robots import (
    IIWA7,
    ROBOTS,
    UR3,
    UR5,
    UR10,
    Capsule,
    Robot,
    UnknownRobotError,
    get_robot,
)
from apf_mj.robots.dh import DHTable, fk_flange, fk_frames
from apf_mj.robots.ik import URInverseKinematics, ik_all, ik_solutions, wrap_angle
from apf_mj.robots.mjcf import ROBOT_TEXT, _text, model_xml, robot_spec
from apf_mj.scenario import load_scenario, scenario_from_dict
from apf_mj.scene import build_scene

from .conftest import TABLE2_START

PI = np.pi
NAMES = list(ROBOTS)
#: The UR arms: their shared capsule layout and closed-form IK are tested here (the iiwa7's
#: in tests/test_iiwa7.py).
UR_NAMES = [n for n, r in ROBOTS.items() if isinstance(r.ik, URInverseKinematics)]
#: A configuration of each arm with 0.5 rad to spare inside every joint range (the servo step),
#: and one stretched out sideways (the gravity hold); the UR arms use Table 2's start.
TEST_Q = {"iiwa7": (0.3, 0.6, -0.4, -1.0, 0.5, 0.8, 0.2)}
SIDEWAYS_Q = {"iiwa7": (0.0, PI / 2, 0.0, 0.0, 0.0, 0.0, 0.0)}


def _test_q(robot) -> tuple[float, ...]:
    return TEST_Q.get(robot.name, TABLE2_START)


def _sideways_q(robot) -> tuple[float, ...]:
    return SIDEWAYS_Q.get(robot.name, (0.0,) * robot.njoints)


@pytest.fixture(scope="module", params=NAMES)
def robot(request) -> Robot:
    return ROBOTS[request.param]


@pytest.fixture(scope="module", params=UR_NAMES)
def ur_robot(request) -> Robot:
    return ROBOTS[request.param]


@pytest.fixture(scope="module")
def kin(robot) -> Kinematics:
    return Kinematics(robot_spec(robot).compile(), robot)


def _plain_dh(q, table: DHTable) -> np.ndarray:
    """Frames 1..n of the modified-DH chain, written out again (not apf_mj.robots.dh's loop)."""
    t = np.eye(4)
    out = []
    for a, al, d, th in zip(table.a, table.alpha, table.d, q):
        ct, st, ca, sa = np.cos(th), np.sin(th), np.cos(al), np.sin(al)
        t = t @ np.array(
            [
                [ct, -st, 0, a],
                [st * ca, ct * ca, -sa, -d * sa],
                [st * sa, ct * sa, ca, d * ca],
                [0, 0, 0, 1],
            ]
        )
        out.append(t)
    return np.array(out)


# ---- the registry ---------------------------------------------------------------------------
def test_registry():
    assert ROBOTS == {"ur3": UR3, "ur5": UR5, "ur10": UR10, "iiwa7": IIWA7}
    assert UR_NAMES == ["ur3", "ur5", "ur10"]
    for name, r in ROBOTS.items():
        assert get_robot(name) is r and r.name == name
        assert r.model_path.name == f"{name}.xml"
    with pytest.raises(
        UnknownRobotError, match=r"unknown robot 'ur7'.*'ur3', 'ur5', 'ur10', 'iiwa7'"
    ):
        get_robot("ur7")
    with pytest.raises(UnknownRobotError):
        get_robot(["ur5"])  # not even a name


def test_robot_data_have_one_entry_per_joint(robot):
    n = robot.njoints
    for key in ("joint_names", "link_names", "joint_ranges", "velocity_limits", "masses"):
        assert len(getattr(robot, key)) == n, key
    for key in ("kp", "kv", "force_limits", "home_q"):
        assert len(getattr(robot, key)) == n, key
    assert {c.link for c in robot.capsules} == set(range(1, n + 1))


def test_a_robot_with_mismatched_data_is_refused():
    with pytest.raises(ValueError, match="masses has 5 entries"):
        dataclasses.replace(UR5, masses=UR5.masses[:5])
    with pytest.raises(ValueError, match="capsule 'x' on link 7"):
        dataclasses.replace(UR5, capsules=(*UR5.capsules, Capsule("x", 7, (0, 0, 0), (0, 0, 1), 1)))


def test_published_numbers():
    """The DH tables, masses and speed limits of docs/robots.md, "Robots"."""
    assert UR3.dh.d == (0.1519, 0.0, 0.0, 0.11235, 0.08535, 0.0819)
    assert UR3.dh.a == (0.0, 0.0, -0.24365, -0.21325, 0.0, 0.0)
    assert UR10.dh.d == (0.1273, 0.0, 0.0, 0.163941, 0.1157, 0.0922)
    assert UR10.dh.a == (0.0, 0.0, -0.612, -0.5723, 0.0, 0.0)
    for r in (UR3, UR5, UR10):
        assert np.allclose(r.dh.alpha, (0, PI / 2, 0, 0, PI / 2, -PI / 2))
    assert (UR3.base_mass, *UR3.masses) == (2.0, 2.0, 3.42, 1.26, 0.8, 0.8, 0.35)
    assert (UR10.base_mass, *UR10.masses) == (4.0, 7.778, 12.93, 3.87, 1.96, 1.96, 0.202)
    deg = np.degrees
    assert np.allclose(deg(UR5.velocity_limits), 180)
    assert np.allclose(deg(UR3.velocity_limits), (180, 180, 180, 360, 360, 360))
    assert np.allclose(deg(UR10.velocity_limits), (120, 120, 180, 180, 180, 180))
    assert UR3.force_limits == (56, 56, 28, 12, 12, 12)
    assert UR10.force_limits == (330, 330, 150, 56, 56, 56)


def test_capsule_offsets_sum_to_d4(ur_robot):
    """Shoulder - elbow + wrist offsets along the joint axes = d4: the capsules follow the real
    links while the kinematics is the DH table's; the chain of capsules has no gaps."""
    robot = ur_robot
    kin = Kinematics(robot_spec(robot).compile(), robot)
    caps = {c.name: c for c in robot.capsules}
    shoulder = -caps["shoulder"].p1[1]
    forearm = caps["forearm"].p0[2]
    wrist = -caps["wrist_1"].p0[2]
    assert shoulder - (shoulder - forearm) + wrist == pytest.approx(robot.dh.d[3], abs=1e-15)
    kin.update(TABLE2_START)
    segs = kin.capsule_segments()
    names = list(kin.capsule_names)
    for a, b in [("upper_arm", "elbow"), ("elbow", "forearm"), ("forearm", "wrist_1")]:
        ends, starts = segs[names.index(a)], segs[names.index(b)]
        assert min(np.linalg.norm(e - s) for e in ends for s in starts) < 1e-9
    assert np.linalg.norm(segs[names.index("wrist_3")] - kin.flange_pos(), axis=1).min() < 1e-9


# ---- the models -----------------------------------------------------------------------------
def test_committed_model_is_what_the_generator_writes(robot):
    """models/<robot>.xml equals the generator's output (rerun `apf-mj model` after a change)."""
    assert robot.model_path.read_text() == model_xml(robot)


def test_committed_model_loads_names_its_robot_and_matches_dh(robot):
    m = mujoco.MjModel.from_xml_path(str(robot.model_path))
    assert _text(m, ROBOT_TEXT) == robot.name  # the file says which robot it is
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(-PI, PI, robot.njoints)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        t = fk_flange(q, robot.dh)
        assert np.allclose(d.site("flange").xpos, t[:3, 3], atol=1e-9)
        assert np.allclose(d.site("flange").xmat.reshape(3, 3), t[:3, :3], atol=1e-9)


def test_model_names_keyframe_masses_and_gains(robot):
    m = robot_spec(robot).compile()
    assert [m.joint(i).name for i in range(m.njnt)] == list(robot.joint_names)
    assert [m.actuator(i).name for i in range(m.nu)] == list(robot.joint_names)
    assert np.allclose(m.key("home").qpos, robot.home_q)
    assert m.body_subtreemass[m.body("base").id] == pytest.approx(
        robot.base_mass + sum(robot.masses), abs=1e-9
    )
    assert np.allclose(m.jnt_range, robot.joint_ranges)
    assert np.allclose(m.actuator_gainprm[:, 0], robot.kp)
    assert np.allclose(-m.actuator_biasprm[:, 2], robot.kv)
    assert np.allclose(m.actuator_forcerange[:, 1], robot.force_limits)


def test_kinematics_plans_for_the_robot_it_is_given():
    """The caller names the robot (a Robot or a registry name); none is read from the model's
    text, so a renamed copy of a registered robot works on the same model (issue 21)."""
    sc = load_scenario("ur3_sphere")
    scene = build_scene(sc)
    assert Kinematics(scene.model, sc.robot_description).robot is UR3
    assert Kinematics(scene.model, "ur3").robot is UR3
    mine = dataclasses.replace(UR3, name="my_ur3")
    kin, ref = Kinematics(scene.model, mine), Kinematics(scene.model, UR3)
    q = np.array(sc.start_configurations()[0])
    kin.update(q)
    ref.update(q)
    assert kin.robot is mine and np.allclose(kin.tcp_pose(), ref.tcp_pose(), atol=1e-15)
    with pytest.raises(TypeError, match="robot"):
        Kinematics(scene.model, 3)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="robot"):
        Kinematics(scene.model)  # type: ignore[call-arg]


# ---- kinematics -----------------------------------------------------------------------------
def test_fk_matches_numpy_dh_at_random_configurations(robot, kin):
    """The model's flange and link frames equal the robot's DH chain to 1e-9 (100 configs)."""
    rng = np.random.default_rng(1)
    n = robot.njoints
    for _ in range(100):
        lo, hi = np.array(robot.joint_ranges).T
        q = rng.uniform(lo, hi)
        kin.update(q)
        ref = _plain_dh(q, robot.dh)
        assert np.abs(kin.flange_pose() - ref[-1]).max() < 1e-9
        assert np.abs(fk_frames(q, robot.dh) - ref).max() < 1e-12
        for link in range(1, n + 1):
            pos, rot = kin.link_frame(link)
            assert np.abs(pos - ref[link - 1][:3, 3]).max() < 1e-9
            assert np.abs(rot - ref[link - 1][:3, :3]).max() < 1e-9


def test_point_jacobians_match_finite_differences(robot, kin):
    """J_v (Eq. 7) at random points on every link, and the flange Jacobian, equal central
    differences (< 1e-6)."""
    rng = np.random.default_rng(2)
    n, h = robot.njoints, 1e-6
    for _ in range(15):
        q = rng.uniform(-PI, PI, n)
        links = rng.integers(1, n + 1, 10)
        local = rng.uniform(-0.2, 0.2, (10, 3))

        def points(qq, links=links, local=local):
            kin.update(qq)
            return np.array([kin.point(lk, p) for lk, p in zip(links, local)])

        p0 = points(q)
        jac = kin.linear_jacobians(p0, links)
        jf = kin.flange_jacobian()
        assert jac.shape == (10, 3, n) and jf.shape == (6, n)
        fd = np.zeros_like(jac)
        fdf = np.zeros(jf[:3].shape)
        for k in range(n):
            dq = np.zeros(n)
            dq[k] = h
            plus = points(q + dq)
            fplus = kin.flange_pos()
            minus = points(q - dq)
            fminus = kin.flange_pos()
            fd[:, :, k] = (plus - minus) / (2 * h)
            fdf[:, k] = (fplus - fminus) / (2 * h)
        assert np.abs(jac - fd).max() < 1e-6
        assert np.abs(jf[:3] - fdf).max() < 1e-6
        for i, lk in enumerate(links):  # later joints do not move the point
            assert np.all(jac[i][:, lk:] == 0.0)


# ---- inverse kinematics ---------------------------------------------------------------------
def _generic(robot, q, margin=1e-3) -> bool:
    """Away from the wrist (sin q5), elbow (sin q3) and shoulder singularities."""
    if abs(np.sin(q[4])) < margin or abs(np.sin(q[2])) < margin:
        return False
    p5 = fk_frames(q, robot.dh)[4][:3, 3]
    return np.hypot(p5[0], p5[1]) ** 2 - robot.dh.d[3] ** 2 > margin


def test_ik_round_trips(ur_robot):
    """Every solution reproduces the pose, and the configuration itself is one of them (up to
    2 pi), at random configurations of each UR arm."""
    robot = ur_robot
    rng = np.random.default_rng(7)
    done = 0
    while done < 60:
        q = rng.uniform(-PI, PI, robot.njoints)
        if not _generic(robot, q):
            continue
        done += 1
        pose = fk_flange(q, robot.dh)
        sols = ik_all(pose, robot)
        assert sols.ndim == 2 and sols.shape[1] == robot.njoints and 1 <= len(sols) <= 8
        for s in sols:
            f = fk_flange(s, robot.dh)
            assert np.abs(f - pose).max() < 1e-9
        assert np.any(np.all(np.abs(wrap_angle(sols - q)) < 1e-6, axis=1))
        # the same through the robot's own ik, and its name
        assert np.array_equal(robot.ik(pose), sols)
        assert np.array_equal(ik_solutions(pose, robot.name), sols)


def test_ik_defaults_to_the_ur5_and_knows_each_arm():
    q = np.array([0.3, -1.0, 1.2, -0.5, 0.8, 0.1])
    pose = fk_flange(q, UR5.dh)
    assert np.array_equal(ik_all(pose), ik_all(pose, UR5))
    # each arm solves with its own table: the UR10 reaches the UR5's pose otherwise
    sols = ik_all(pose, UR10)
    assert len(sols) > 0 and not np.any(np.all(np.abs(wrap_angle(sols - q)) < 1e-3, axis=1))
    for s in sols:
        assert np.abs(fk_flange(s, UR10.dh) - pose).max() < 1e-9
    far = fk_flange([0.0, -0.3, 0.4, -0.2, 1.0, 0.0], UR5.dh)  # beyond the UR3's reach
    assert len(ik_all(far, UR5)) > 0
    assert ik_all(far, UR3).shape == (0, 6)
    assert f"{URInverseKinematics(UR3.dh).max_wrist_reach:.4g}" in _reason(far, UR3)
    with pytest.raises(ValueError, match="closed form needs"):
        URInverseKinematics(dataclasses.replace(UR5.dh, d=(0.1, 0.1, 0, 0.1, 0.1, 0.1)))


def _reason(pose, robot) -> str:
    from apf_mj.robots.ik import UnreachablePoseError

    with pytest.raises(UnreachablePoseError) as info:
        ik_solutions(pose, robot)
    return str(info.value)


# ---- servos ---------------------------------------------------------------------------------
def _settle(m, d, steps):
    peak = np.full(m.nu, -np.inf)
    for _ in range(steps):
        mujoco.mj_step(m, d)
        peak = np.maximum(peak, d.qpos[: m.nu])
    return peak


def test_servos_hold_under_gravity(robot):
    """Position actuators hold a pose under gravity to better than 0.005 rad."""
    m = robot_spec(robot).compile()
    for q in (_test_q(robot), _sideways_q(robot)):  # ... also stretched out sideways
        d = mujoco.MjData(m)
        d.qpos[:] = d.ctrl[:] = q
        _settle(m, d, 1000)
        assert np.abs(d.qpos - q).max() < 0.005


def test_servo_step_response(robot):
    """On every joint, a 0.5 rad step settles within 0.005 rad in 3 s and overshoots by less
    than 1 %."""
    m = robot_spec(robot).compile()
    q0 = np.array(_test_q(robot))
    for joint in range(robot.njoints):
        d = mujoco.MjData(m)
        d.qpos[:] = d.ctrl[:] = q0
        d.ctrl[joint] += 0.5
        peak = _settle(m, d, 1500)
        assert abs(d.qpos[joint] - q0[joint] - 0.5) < 0.005, joint
        assert peak[joint] - q0[joint] < 0.5 * 1.01, joint
        assert peak[joint] - q0[joint] > 0.45, joint  # it did move


# ---- scenarios ------------------------------------------------------------------------------
def _doc(**over) -> dict:
    d = {
        "name": "t",
        "robot": "ur3",
        "start": {"q": [0, "-pi/2", 0, "-pi/2", 0, 0]},
        "goal": {"q": [0.5, "-pi/2", 0.3, "-pi/2", 0, 0]},
    }
    d.update(over)
    return d


def test_scenario_selects_its_robot():
    sc = scenario_from_dict(_doc())
    assert sc.robot == "ur3" and sc.robot_description is UR3
    # the goal pose is the UR3's forward kinematics of goal.q
    assert np.allclose(sc.goal.matrix(), fk_flange(sc.goal_q, UR3.dh), atol=1e-12)
    scene = build_scene(sc)
    assert _text(scene.model, ROBOT_TEXT) == "ur3"
    assert scenario_from_dict({**_doc(), "robot": "ur5"}).robot_description is UR5
    d = _doc()
    del d["robot"]
    assert scenario_from_dict(d).robot == "ur5"  # the default


def test_a_pose_start_uses_the_robots_ik():
    q = np.array([0.4, -1.2, 1.0, -1.4, 1.1, 0.2])
    pose = fk_flange(q, UR10.dh)
    from apf_mj.rotations import matrix_to_euler_zyx

    start = {"position": pose[:3, 3].tolist(), "euler_zyx": matrix_to_euler_zyx(pose).tolist()}
    sc = scenario_from_dict(_doc(robot="ur10", start={**start, "ik": "all"}))
    starts = sc.start_configurations()
    assert np.any(np.all(np.abs(wrap_angle(starts - q)) < 1e-6, axis=1))
    for s in starts:
        assert np.abs(fk_flange(s, UR10.dh)[:3, 3] - pose[:3, 3]).max() < 1e-7


@pytest.mark.parametrize(
    "over, key, expected",
    [
        ({"robot": "ur7"}, "robot", "one of ['ur3', 'ur5', 'ur10', 'iiwa7', 'panda', 'jaco']"),
        ({"robot": 5}, "robot", "one of ['ur3', 'ur5', 'ur10', 'iiwa7', 'panda', 'jaco']"),
        ({"robot": ["ur3"]}, "robot", "one of ['ur3', 'ur5', 'ur10', 'iiwa7', 'panda', 'jaco']"),
        ({"start": {"q": [0, 0, 4, 0, 0, 0]}}, "start.q[2]", "ur3 elbow joint range"),
        ({"start": {"q": [0, 0, 0, 0, 0]}}, "start.q", "a list of 6 numbers"),
        ({"goal": {"q": [0, 0, 0, 0, 0, 7]}}, "goal.q[5]", "ur3 wrist_3 joint range"),
    ],
)
def test_bad_robot_or_joints_are_one_clear_error(over, key, expected):
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(_doc(**over), "x.toml")
    assert info.value.key == key
    assert expected in str(info.value)
    assert str(info.value).startswith("x.toml: key ")


@pytest.mark.parametrize("name, arm", [("ur3_sphere", UR3), ("ur10_gantry", UR10)])
def test_shipped_scenario_reaches_without_contacts(name, arm):
    """The paper's problems scaled to the UR3 and UR10: reached in physics, no MuJoCo contact."""
    sc = load_scenario(name)
    assert sc.robot_description is arm
    result, traj = run_episode(sc, record=True)
    assert result.outcome == "reached", result.reason
    assert result.contacts == 0 and result.floor_contacts == 0
    assert result.min_clearance > 0.01
    assert len(result.final_q) == arm.njoints
    assert traj.arrays()["q"].shape[1] == arm.njoints


def test_trajectory_csv_has_a_column_per_joint(tmp_path):
    sc = scenario_from_dict(_doc())
    sc = dataclasses.replace(sc, planner=dataclasses.replace(sc.planner, max_steps=5))
    _, traj = run_episode(sc, mode="kinematic", record=True)
    traj.write_csv(tmp_path / "t.csv")
    header = (tmp_path / "t.csv").read_text().splitlines()[0].split(",")
    assert header[2:14] == [f"q{i}" for i in range(1, 7)] + [f"target{i}" for i in range(1, 7)]


# ---- nothing assumes six joints -------------------------------------------------------------
def _seven_joint_robot() -> Robot:
    """A 7-joint arm (a modified-DH table of the Panda's proportions) with one capsule per link
    from its frame's origin to the next frame's."""
    table = DHTable(
        a=(0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088),
        alpha=(0.0, -PI / 2, PI / 2, PI / 2, -PI / 2, PI / 2, PI / 2),
        d=(0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.107),
        offset=(0.0,) * 7,
    )
    caps = []
    for i in range(7):
        if i + 1 < 7:
            a, al, d = table.a[i + 1], table.alpha[i + 1], table.d[i + 1]
            end = (a, -d * np.sin(al), d * np.cos(al))
        else:
            end = (0.0, 0.0, 0.05)
        if np.linalg.norm(end) < 1e-6:
            end = (0.0, 0.0, 0.06)
        caps.append(Capsule(f"link{i + 1}", i + 1, (0.0, 0.0, 0.0), tuple(end), 0.05))
    n = 7
    # frames 2k and 2k+1 share origins: the capsules around them touch by construction
    exclude = tuple(
        (f"link{i}", f"link{j}") for i in range(1, 8) for j in range(i + 2, 8) if j - i == 2
    )
    return Robot(
        name="seven",
        self_collision_exclude=exclude,
        dh=table,
        joint_names=tuple(f"joint{i}" for i in range(1, n + 1)),
        link_names=tuple(f"link{i}_body" for i in range(1, n + 1)),
        joint_ranges=((-2.8, 2.8),) * n,
        velocity_limits=(2.0,) * n,
        capsules=tuple(caps),
        masses=(2.0,) * n,
        base_mass=3.0,
        kp=(2000.0,) * n,
        kv=(200.0,) * n,
        force_limits=(80.0,) * n,
        armature=0.1,
        home_q=(0.0,) * n,
    )


def test_a_seven_joint_robot_runs_through_everything(monkeypatch, tmp_path):
    """Model, kinematics, samples, reference planner, clearance monitor, episode, CSV: n = 7."""
    seven = _seven_joint_robot()
    monkeypatch.setitem(ROBOTS, "seven", seven)
    m = robot_spec(seven).compile()
    assert m.nu == m.njnt == 7 and _text(m, ROBOT_TEXT) == "seven"
    kin = Kinematics(m, seven)
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = rng.uniform(-2.8, 2.8, 7)
        kin.update(q)
        assert np.abs(kin.flange_pose() - _plain_dh(q, seven.dh)[-1]).max() < 1e-9
    assert kin.flange_jacobian().shape == (6, 7)
    samples = CapsuleSamples(kin, 0.025)
    assert samples.link_index.shape[0] == 7
    # no closed form: the numerical IK of its chain solves its poses
    pose = seven.flange_pose(np.array([0.3, -0.5, 0.2, -1.5, 0.1, 1.2, 0.4]))
    sols = ik_all(pose, seven)
    assert len(sols) > 0
    for s in sols:
        assert np.abs(seven.flange_pose(s) - pose).max() < 1e-8
    with pytest.raises(ValueError, match="no seven element"):
        Kinematics(robot_spec(UR3).compile(), seven)

    doc = {
        "name": "seven",
        "robot": "seven",
        "start": {"q": [0, -0.3, 0, -2.0, 0, 1.8, 0.7]},
        "goal": {"q": [0.6, -0.1, 0.2, -1.8, 0.1, 1.7, 0.7]},
        "obstacles": [{"type": "sphere", "center": [0.9, 0.9, 0.9], "radius": 0.1}],
        "planner": {"implementation": "reference", "max_steps": 400},
    }
    sc = scenario_from_dict(doc)
    result, traj = run_episode(sc, record=True)
    assert result.outcome == "reached", result.reason
    assert result.contacts == 0 and len(result.final_q) == 7
    traj.write_csv(tmp_path / "t.csv")
    header = (tmp_path / "t.csv").read_text().splitlines()[0].split(",")
    assert "q7" in header and "target7" in header and "q8" not in header
    with pytest.raises(ScenarioError, match="a list of 7 numbers"):
        scenario_from_dict({**doc, "start": {"q": [0] * 6}})


# ---- the command line and sweeps ------------------------------------------------------------
def test_cli_model_writes_each_robot(tmp_path, capsys):
    from apf_mj.cli import main

    for name, r in ROBOTS.items():
        out = tmp_path / f"{name}.xml"
        assert main(["model", "--robot", name, "--out", str(out)]) == 0
        assert out.read_text() == model_xml(r)
    assert main(["model", "--out", str(tmp_path / "default.xml")]) == 0  # the UR5, as before
    assert (tmp_path / "default.xml").read_text() == model_xml(UR5)
    capsys.readouterr()


def test_cli_runs_the_ur3_scenario(capsys):
    from apf_mj.cli import main

    assert main(["run", "ur3_sphere", "--json"]) == 0
    row = json.loads(capsys.readouterr().out.splitlines()[0])
    assert row["outcome"] == "reached" and row["contacts"] == 0 and row["floor_contacts"] == 0


def test_a_sweep_on_a_ur3_base(tmp_path):
    from apf_mj.scenario import SCENARIO_DIR
    from apf_mj.sweep import columns, load_sweep, problem

    p = tmp_path / "s.toml"
    p.write_text(
        f'name = "s"\nbase = "{SCENARIO_DIR / "ur3_sphere.toml"}"\nepisodes = 2\nseed = 1\n'
        'mode = "kinematic"\n[start]\n'
        'q_low = ["-pi/1.7 - 0.1", "-pi/3", "pi/4", "pi/6", "pi/4", 0]\n'
        'q_high = ["-pi/1.7 + 0.1", "-pi/3", "pi/4", "pi/6", "pi/4", 0.2]\n'
    )
    sweep = load_sweep(p)
    cols = columns(sweep)
    assert [c for c in cols if c.startswith("start_q")] == [f"start_q{j}" for j in range(1, 7)]
    assert [c for c in cols if c.startswith("final_q")] == [f"final_q{j}" for j in range(1, 7)]
    sc, params = problem(sweep, 1)
    assert sc.robot == "ur3" and params["problem_note"] == ""
    bad = p.read_text().replace('"pi/4", 0]', '"pi/4"]')
    p.write_text(bad)
    with pytest.raises(ScenarioError, match="q_low"):
        load_sweep(p)
