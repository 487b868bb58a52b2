"""Kinematics against the paper's tables, a plain numpy DH evaluation and finite differences."""

import mujoco
import numpy as np
import pytest

from apf_mj.kinematics import Kinematics
from apf_mj.robots.dh import UR5_DH, dh_transform, fk_flange, fk_frames
from apf_mj.rotations import (
    euler_zyx_to_matrix,
    matrix_to_euler_zyx,
    matrix_to_quat,
    orientation_error,
    quat_angle,
    quat_to_matrix,
)

from .conftest import TABLE2_GOAL, TABLE2_START, TABLE3_GOAL, TABLE3_START


@pytest.fixture(scope="module")
def kin(gantry_scene):
    return Kinematics(gantry_scene.model, gantry_scene.scenario.robot_description)


def _angle_diff(a, b):
    return np.abs((np.asarray(a) - np.asarray(b) + np.pi) % (2 * np.pi) - np.pi)


@pytest.mark.parametrize(
    "q, position, euler",
    [
        (TABLE2_START, (0.01, 0.65, 0.45), (-2.68, -0.34, 1.77)),
        (TABLE2_GOAL, (0.66, -0.06, 0.23), (-1.96, -0.8, 0.21)),
        (TABLE3_GOAL, (0.65, 0.44, 0.09), (1.09, -0.37, 1.96)),
    ],
)
def test_fk_matches_paper_tables(kin, q, position, euler):
    """FK of the tables' joint angles gives their printed poses (1 cm, 0.02 rad)."""
    kin.update(q)
    assert np.abs(kin.flange_pos() - position).max() < 0.01
    assert _angle_diff(matrix_to_euler_zyx(kin.flange_mat()), euler).max() < 0.02


def test_fk_table3_start_gimbal_lock(kin):
    """Table 3 start: pitch is -pi/2, so only yaw + roll = 2.62 is defined (as printed)."""
    kin.update(TABLE3_START)
    assert np.abs(kin.flange_pos() - (0.024, 0.095, 0.9)).max() < 0.01
    yaw, pitch, roll = matrix_to_euler_zyx(kin.flange_mat())
    assert abs(pitch + np.pi / 2) < 0.02
    assert _angle_diff(yaw + roll, 2.62) < 0.02
    # The printed triple (0, -pi/2, 2.62) is the same rotation.
    assert np.abs(euler_zyx_to_matrix(0, -np.pi / 2, 2.62) - kin.flange_mat()).max() < 0.02


def _plain_dh_fk(q):
    """Eq. (1) written out once more, independently of apf_mj.robots.dh's loop."""
    t = np.eye(4)
    for a, al, d, th in zip(UR5_DH.a, UR5_DH.alpha, UR5_DH.d, q):
        ct, st, ca, sa = np.cos(th), np.sin(th), np.cos(al), np.sin(al)
        t = t @ np.array(
            [
                [ct, -st, 0, a],
                [st * ca, ct * ca, -sa, -d * sa],
                [st * sa, ct * sa, ca, d * ca],
                [0, 0, 0, 1],
            ]
        )
    return t


def test_fk_matches_numpy_dh_at_random_configurations(kin):
    """MuJoCo's flange frame and every link frame equal the DH chain to 1e-9."""
    rng = np.random.default_rng(1)
    for _ in range(200):
        q = rng.uniform(-2 * np.pi, 2 * np.pi, 6)
        kin.update(q)
        ref = _plain_dh_fk(q)
        assert np.abs(kin.flange_pose() - ref).max() < 1e-9
        assert np.abs(fk_flange(q) - ref).max() < 1e-12
        frames = fk_frames(q)
        for link in range(1, 7):
            pos, rot = kin.link_frame(link)
            assert np.abs(pos - frames[link - 1][:3, 3]).max() < 1e-9
            assert np.abs(rot - frames[link - 1][:3, :3]).max() < 1e-9


def test_dh_transform_is_the_printed_matrix():
    """^{i-1}T_i = RotX(alpha) TransX(a) RotZ(theta) TransZ(d)."""
    a, al, d, th = 0.3, 0.7, -0.2, 1.1
    rx = np.eye(4)
    rx[1:3, 1:3] = [[np.cos(al), -np.sin(al)], [np.sin(al), np.cos(al)]]
    tx = np.eye(4)
    tx[0, 3] = a
    rz = np.eye(4)
    rz[:2, :2] = [[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]]
    tz = np.eye(4)
    tz[2, 3] = d
    assert np.allclose(dh_transform(a, al, d, th), rx @ tx @ rz @ tz, atol=1e-15)


def _random_link_points(rng, n):
    links = rng.integers(1, 7, n)
    local = rng.uniform(-0.2, 0.2, (n, 3))
    return links, local


def test_point_jacobians_match_finite_differences(kin):
    """J_v of Eq. (7) at random points on every link equals central differences (< 1e-6)."""
    rng = np.random.default_rng(2)
    h = 1e-6
    for _ in range(30):
        q = rng.uniform(-np.pi, np.pi, 6)
        links, local = _random_link_points(rng, 12)
        kin.update(q)
        pts = np.array([kin.point(lk, p) for lk, p in zip(links, local)])
        jac = kin.linear_jacobians(pts, links)
        fd = np.zeros_like(jac)
        for k in range(6):
            dq = np.zeros(6)
            dq[k] = h
            kin.update(q + dq)
            plus = np.array([kin.point(lk, p) for lk, p in zip(links, local)])
            kin.update(q - dq)
            minus = np.array([kin.point(lk, p) for lk, p in zip(links, local)])
            fd[:, :, k] = (plus - minus) / (2 * h)
        assert np.abs(jac - fd).max() < 1e-6
        for i, lk in enumerate(links):  # Eq. (7): later joints do not move the point
            assert np.all(jac[i][:, lk:] == 0.0)


def test_angular_jacobian_matches_finite_differences(kin):
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        link = int(rng.integers(1, 7))
        kin.update(q)
        jw = kin.angular_jacobian(link)
        r0 = kin.link_frame(link)[1]
        for k in range(6):
            dq = np.zeros(6)
            dq[k] = h
            kin.update(q + dq)
            rp = kin.link_frame(link)[1]
            kin.update(q - dq)
            rm = kin.link_frame(link)[1]
            w = (rp - rm) / (2 * h) @ r0.T  # skew matrix of the angular velocity
            assert np.abs(np.array([w[2, 1], w[0, 2], w[1, 0]]) - jw[:, k]).max() < 1e-6


def test_point_jacobian_matches_mj_jac(kin):
    """The batched Jacobian equals MuJoCo's own mj_jac, and the paper's row order is [J_w; J_v]."""
    rng = np.random.default_rng(4)
    m, d = kin.model, kin.data
    for _ in range(20):
        kin.update(rng.uniform(-np.pi, np.pi, 6))
        mujoco.mj_comPos(m, d)  # mj_jac needs it; Kinematics does not
        link = int(rng.integers(1, 7))
        p = kin.point(link, rng.uniform(-0.2, 0.2, 3))
        jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jac(m, d, jacp, jacr, p, int(kin.link_body_ids[link - 1]))
        dof = kin.joint_dof_adr
        assert (
            np.abs(kin.point_jacobian(link, p) - np.vstack([jacp[:, dof], jacr[:, dof]])).max()
            < 1e-12
        )
        assert (
            np.abs(
                kin.point_jacobian(link, p, paper_order=True)
                - np.vstack([jacr[:, dof], jacp[:, dof]])
            ).max()
            < 1e-12
        )


def test_capsule_segments_follow_the_links(kin):
    kin.update(TABLE2_START)
    segs = kin.capsule_segments()
    assert segs.shape == (len(kin.capsule_names), 2, 3)
    # Consecutive capsules of the chain touch end to start: the arm has no gaps.
    names = list(kin.capsule_names)
    for a, b in [
        ("upper_arm", "elbow"),
        ("elbow", "forearm"),
        ("forearm", "wrist_1"),
        ("wrist_2", "wrist_3"),
    ]:
        ends = segs[names.index(a)]
        starts = segs[names.index(b)]
        assert min(np.linalg.norm(e - s) for e in ends for s in starts) < 1e-9
    assert np.linalg.norm(segs[names.index("wrist_3")] - kin.flange_pos(), axis=1).min() < 1e-9


def test_orientation_error_properties():
    """Eq. (10) (restoring sign): zero at the goal, q and -q alike, half the rotation vector."""
    rng = np.random.default_rng(5)
    for _ in range(50):
        qf = rng.normal(size=4)
        qf /= np.linalg.norm(qf)
        assert np.abs(orientation_error(qf, qf)).max() < 1e-15
        assert np.abs(orientation_error(qf, -qf)).max() < 1e-15
        qc = rng.normal(size=4)
        qc /= np.linalg.norm(qc)
        assert np.allclose(orientation_error(qf, qc), orientation_error(qf, -qc))
        assert np.allclose(orientation_error(qf, qc), orientation_error(-qf, qc))
        # A small rotation w about the world axes carries qc to qf: e_o ~ w / 2.
        w = rng.normal(size=3) * 1e-4
        rc = quat_to_matrix(qc)
        ang = np.linalg.norm(w)
        k = w / ang
        kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        rot = np.eye(3) + np.sin(ang) * kx + (1 - np.cos(ang)) * kx @ kx
        qf2 = matrix_to_quat(rot @ rc)
        assert np.allclose(orientation_error(qf2, qc), w / 2, atol=1e-9)
        assert quat_angle(qf2, qc) == pytest.approx(ang, rel=1e-6)


def test_euler_round_trip():
    rng = np.random.default_rng(6)
    for _ in range(100):
        e = rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi])
        assert np.allclose(matrix_to_euler_zyx(euler_zyx_to_matrix(*e)), e, atol=1e-12)
