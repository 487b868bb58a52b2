"""The KUKA LBR iiwa 7 R800 (apf_mj.robots.iiwa7) and its arm-angle IK (apf_mj.robots.ik_sew)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from apf_mj.episode import run_episode
from apf_mj.robots import IIWA7, ROBOTS
from apf_mj.robots.dh import UR5_DH, fk_flange, fk_frames
from apf_mj.robots.ik import UnreachablePoseError, ik_all, ik_solutions, wrap_angle
from apf_mj.robots.ik_sew import SEWInverseKinematics
from apf_mj.robots.mjcf import ROBOT_TEXT, _text, robot_spec
from apf_mj.scenario import load_scenario

PI = np.pi
LO, HI = np.array(IIWA7.joint_ranges).T
#: 0.5 rad inside every joint range, away from the shoulder, elbow and wrist singularities.
TEST_Q = np.array([0.3, 0.6, -0.4, -1.0, 0.5, 0.8, 0.2])


def _random_q(rng, n: int) -> np.ndarray:
    return rng.uniform(LO, HI, (n, 7))


# ---- the description ------------------------------------------------------------------------
def test_registered():
    assert ROBOTS["iiwa7"] is IIWA7 and IIWA7.njoints == 7
    assert IIWA7.joint_names == tuple(f"joint_{i}" for i in range(1, 8))
    assert IIWA7.link_names == tuple(f"link_{i}" for i in range(1, 8))


def test_stands_upright_at_zero():
    """q = 0: the arm straight up, the flange at (0, 0, 1.266) m with the base frame's axes."""
    t = fk_flange(np.zeros(7), IIWA7.dh)
    np.testing.assert_allclose(t[:3, 3], (0.0, 0.0, 1.266), atol=1e-12)
    np.testing.assert_allclose(t[:3, :3], np.eye(3), atol=1e-12)
    origins = fk_frames(np.zeros(7), IIWA7.dh)[:, :3, 3]
    np.testing.assert_allclose(origins[:, 2], (0.34, 0.34, 0.74, 0.74, 1.14, 1.14, 1.266))


def test_joint_axes_turn_as_kukas():
    """At q = 0 the joint axes are +z, +y, +z, -y, +z, +y, +z (KUKA's A1-A7), so a positive
    joint 2 tips the arm towards +x."""
    axes = fk_frames(np.zeros(7), IIWA7.dh)[:, :3, 2]
    z, y = (0, 0, 1), (0, 1, 0)
    np.testing.assert_allclose(axes, [z, y, z, -np.array(y), z, y, z], atol=1e-12)
    assert fk_flange([0, 0.5, 0, 0, 0, 0, 0], IIWA7.dh)[0, 3] > 0.4  # 0.926 sin(0.5)


def test_published_numbers():
    """The DH table, ranges, speeds, torques and masses of the module docstring."""
    assert IIWA7.dh.a == (0.0,) * 7 and IIWA7.dh.offset == (0.0,) * 7
    assert IIWA7.dh.d == (0.34, 0.0, 0.40, 0.0, 0.40, 0.0, 0.126)
    np.testing.assert_allclose(
        IIWA7.dh.alpha, (0, -PI / 2, PI / 2, PI / 2, -PI / 2, -PI / 2, PI / 2)
    )
    np.testing.assert_allclose(np.degrees(HI), (170, 120, 170, 120, 170, 120, 175))
    np.testing.assert_allclose(LO, -HI)
    np.testing.assert_allclose(np.degrees(IIWA7.velocity_limits), (98, 98, 100, 130, 140, 180, 180))
    assert IIWA7.force_limits == (176, 176, 110, 110, 110, 40, 40)
    assert IIWA7.masses == (2.7025, 2.7258, 3.175, 2.73, 1.69, 1.8, 0.4)
    assert IIWA7.base_mass == 3.863


def test_committed_model_matches_the_dh_table():
    """models/iiwa7.xml: its flange site is the DH chain's flange to 1e-9 (configurations within
    the joint ranges)."""
    m = mujoco.MjModel.from_xml_path(str(IIWA7.model_path))
    assert _text(m, ROBOT_TEXT) == "iiwa7" and m.nu == m.njnt == 7
    d = mujoco.MjData(m)
    for q in _random_q(np.random.default_rng(11), 50):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        t = fk_flange(q, IIWA7.dh)
        np.testing.assert_allclose(d.site("flange").xpos, t[:3, 3], atol=1e-9)
        np.testing.assert_allclose(d.site("flange").xmat.reshape(3, 3), t[:3, :3], atol=1e-9)


def test_home_is_clear_of_the_floor_and_of_itself():
    """At the home keyframe (and at q = 0) no capsule reaches within 5 cm of the floor and no
    self-collision pair touches."""
    m = robot_spec(IIWA7).compile()
    d = mujoco.MjData(m)
    for q in (IIWA7.home_q, np.zeros(7)):
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        assert d.ncon == 0
        for c in IIWA7.capsules:
            g = d.geom(c.name)
            half = m.geom(c.name).size[1]
            lowest = g.xpos[2] - abs(g.xmat.reshape(3, 3)[2, 2]) * half - c.radius
            assert lowest > 0.05, c.name


def test_no_self_contact_within_the_joint_ranges():
    """The capsules and the excluded neighbour pairs (Robot.self_collision_exclude) leave no
    self-contact at random configurations within the ranges: the capsules round off the real
    links without making the arm collide with itself where the real one does not."""
    m = robot_spec(IIWA7).compile()
    d = mujoco.MjData(m)
    for q in _random_q(np.random.default_rng(5), 300):
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        assert d.ncon == 0, q


# ---- inverse kinematics ---------------------------------------------------------------------
def _assert_valid(sols: np.ndarray, pose: np.ndarray) -> None:
    assert sols.ndim == 2 and sols.shape[1] == 7 and len(sols) >= 1
    assert np.all(sols >= LO) and np.all(sols <= HI)
    for q in sols:
        f = fk_flange(q, IIWA7.dh)
        assert np.abs(f[:3, 3] - pose[:3, 3]).max() < 1e-9
        assert np.abs(f[:3, :3] - pose[:3, :3]).max() < 1e-9
    for i in range(len(sols)):
        d = np.abs(wrap_angle(sols[i + 1 :] - sols[i])).max(axis=1)
        assert np.all(d >= 1e-6), i
    keys = [tuple(k) for k in np.round(sols, 9)]
    assert keys == sorted(keys)


def test_ik_reproduces_random_reachable_poses():
    """For random q within the ranges: every solution reproduces q's flange pose, lies within the
    ranges and is distinct; sampled at q's own arm angle the solver returns q itself; and every
    solution's arm angle is one of the sampled ones."""
    ik = IIWA7.ik
    for q in _random_q(np.random.default_rng(2024), 80):
        pose = fk_flange(q, IIWA7.dh)
        sols = ik_all(pose, "iiwa7")
        _assert_valid(sols, pose)
        np.testing.assert_array_equal(ik_solutions(pose, IIWA7), sols)
        np.testing.assert_array_equal(ik(pose), sols)
        own = ik(pose, psi=ik.arm_angle(q))
        assert np.any(np.all(np.abs(wrap_angle(own - q)) < 1e-6, axis=1)), q
        psi = np.array([ik.arm_angle(s) for s in sols])
        off_grid = np.abs(wrap_angle(psi[:, None] - ik.psi[None, :])).min(axis=1)
        assert off_grid.max() < 1e-6


def test_a_generic_pose_has_solutions_over_the_arm_angle():
    """The redundancy: a generic pose has solutions at many arm angles, not just the 8 branches
    of one."""
    pose = fk_flange(TEST_Q, IIWA7.dh)
    sols = ik_all(pose, "iiwa7")
    _assert_valid(sols, pose)
    psi = {round(IIWA7.ik.arm_angle(s), 6) for s in sols}
    assert len(sols) > 8 and len(psi) >= 8
    # one of them is near TEST_Q itself (a loose tolerance: the arm angles are 22.5 deg apart)
    assert np.abs(wrap_angle(sols - TEST_Q)).max(axis=1).min() < 0.5


def test_the_upright_candle_has_q3_free():
    """q = 0 (stretched, singular shoulder and wrist): q3 takes the sampled values, q7 undoes it,
    and q = 0 itself is among the solutions."""
    pose = fk_flange(np.zeros(7), IIWA7.dh)
    sols = ik_all(pose, "iiwa7")
    _assert_valid(sols, pose)
    assert np.any(np.all(np.abs(sols) < 1e-9, axis=1))
    assert len(sols) > 1


@pytest.mark.parametrize(
    "wrist",
    [
        (1.2, 0.0, 0.34),  # beyond d3 + d5 = 0.8 m from the shoulder
        (0.2, 0.0, 0.34),  # so near that the elbow would fold past 120 deg
    ],
)
def test_unreachable_wrist_centre_gives_none(wrist):
    pose = np.eye(4)
    pose[:3, 3] = np.array(wrist) + (0.0, 0.0, IIWA7.dh.d[6])  # flange above the wrist centre
    assert ik_all(pose, "iiwa7").shape == (0, 7)
    sols, reason = IIWA7.ik.solve(pose)
    assert sols.shape == (0, 7) and reason
    with pytest.raises(UnreachablePoseError):
        ik_solutions(pose, "iiwa7")


def test_non_rigid_rotation_gives_nothing():
    pose = fk_flange(TEST_Q, IIWA7.dh)
    pose[:3, :3] *= 1.01
    assert ik_all(pose, "iiwa7").shape == (0, 7)


def test_bad_input():
    with pytest.raises(ValueError, match="4x4"):
        ik_all(np.eye(3), "iiwa7")
    bad = np.eye(4)
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        IIWA7.ik(bad)
    with pytest.raises(ValueError, match="SEW closed form needs"):
        SEWInverseKinematics(UR5_DH, IIWA7.joint_ranges[:6])


# ---- servos ---------------------------------------------------------------------------------
def _settle(m, d, steps):
    peak = np.full(m.nu, -np.inf)
    for _ in range(steps):
        mujoco.mj_step(m, d)
        peak = np.maximum(peak, d.qpos[: m.nu])
    return peak


def test_servos_hold_under_gravity():
    """The home pose, a bent one and the arm stretched out sideways hold to 0.005 rad."""
    m = robot_spec(IIWA7).compile()
    for q in (IIWA7.home_q, TEST_Q, (0.0, PI / 2, 0.0, 0.0, 0.0, 0.0, 0.0)):
        d = mujoco.MjData(m)
        d.qpos[:] = d.ctrl[:] = q
        _settle(m, d, 1000)
        assert np.abs(d.qpos - q).max() < 0.005


def test_servo_step_response():
    """On every joint a 0.5 rad step settles within 0.005 rad in 3 s, without overshoot (1 %)."""
    m = robot_spec(IIWA7).compile()
    for joint in range(7):
        d = mujoco.MjData(m)
        d.qpos[:] = d.ctrl[:] = TEST_Q
        d.ctrl[joint] += 0.5
        peak = _settle(m, d, 1500)
        assert abs(d.qpos[joint] - TEST_Q[joint] - 0.5) < 0.005, joint
        assert 0.45 < peak[joint] - TEST_Q[joint] < 0.5 * 1.01, joint


# ---- scenarios ------------------------------------------------------------------------------
@pytest.mark.parametrize("algorithm", ["apf", "mink", "apf-guided"])
@pytest.mark.parametrize("name", ["iiwa7_sphere", "iiwa7_gantry"])
def test_shipped_scenario_reaches_without_contacts(name, algorithm):
    """The paper's two problems placed for the iiwa: reached in physics, no MuJoCo contact, by
    the paper's planner, the mink baseline and the guided planner."""
    sc = load_scenario(name, {"planner.algorithm": algorithm})
    assert sc.robot_description is IIWA7
    result, traj = run_episode(sc, record=True)
    assert result.outcome == "reached", result.reason
    assert result.contacts == 0 and result.floor_contacts == 0 and result.self_contacts == 0
    assert result.min_clearance > 0.01
    assert traj.arrays()["q"].shape[1] == 7
