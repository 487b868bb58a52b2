"""Closed-form UR5 inverse kinematics (apf_mj.robots.ik) against the modified-DH forward
kinematics."""

from __future__ import annotations

import numpy as np
import pytest

from apf_mj.errors import ApfMjError
from apf_mj.robots.dh import UR5_DH, fk_flange, fk_frames
from apf_mj.robots.ik import MAX_WRIST_REACH, UnreachablePoseError, ik_all, ik_solutions, wrap_angle

PI = np.pi
Q_START = np.array([4 * PI / 3, -PI / 2, 0.0, 0.0, PI, 0.0])  # Table 3 start (singular wrist)
Q_GOAL = np.array([7 * PI / 6, -PI / 8, PI / 6, PI / 8, 3 * PI / 4, PI / 4])  # Table 3 goal


def _contains(sols: np.ndarray, q, tol: float = 1e-6) -> bool:
    d = np.abs(wrap_angle(sols - np.asarray(q)[None, :]))
    return bool(np.any(np.all(d < tol, axis=1)))


def _assert_valid(sols: np.ndarray, pose: np.ndarray, tol: float = 1e-9) -> None:
    assert sols.ndim == 2 and sols.shape[1] == 6 and len(sols) <= 8
    assert np.all(sols >= -PI) and np.all(sols <= PI)
    for q in sols:
        f = fk_flange(q)
        np.testing.assert_allclose(f[:3, 3], pose[:3, 3], rtol=0, atol=tol)
        np.testing.assert_allclose(f[:3, :3], pose[:3, :3], rtol=0, atol=tol)
    for i in range(len(sols)):
        for j in range(i + 1, len(sols)):
            assert np.max(np.abs(wrap_angle(sols[i] - sols[j]))) >= 1e-6, (i, j)


def _generic(q: np.ndarray, margin: float = 1e-3) -> bool:
    """Away from the wrist (sin q5), elbow (sin q3) and shoulder singularities."""
    if abs(np.sin(q[4])) < margin or abs(np.sin(q[2])) < margin:
        return False
    p5 = fk_frames(q)[4][:3, 3]
    return np.hypot(p5[0], p5[1]) ** 2 - UR5_DH.d[3] ** 2 > margin


def _random_generic(n: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        q = rng.uniform(-PI, PI, 6)
        if _generic(q):
            out.append(q)
    return out


def test_random_roundtrip():
    counts = {}
    for q in _random_generic(300, seed=20240611):
        pose = fk_flange(q)
        sols = ik_all(pose)
        _assert_valid(sols, pose)
        assert _contains(sols, wrap_angle(q)), q
        counts[len(sols)] = counts.get(len(sols), 0) + 1
    # Most of the workspace has all 8 branches; counts are always even (elbow up/down pairs).
    assert counts.get(8, 0) > 150
    assert all(k % 2 == 0 for k in counts)


@pytest.mark.parametrize(
    "q",
    [
        Q_GOAL,
        [0.3, -1.2, 1.1, -0.7, 1.0, 0.5],
        [-2.0, -0.8, -1.5, 0.4, -2.2, -1.3],
        [1.0, -2.0, 0.9, 2.5, 0.6, 3.0],
        [2.5, -1.0, 2.0, -1.5, -1.2, 0.1],
    ],
)
def test_generic_pose_has_eight_distinct_solutions(q):
    pose = fk_flange(q)
    sols = ik_all(pose)
    assert sols.shape == (8, 6)
    _assert_valid(sols, pose)
    assert _contains(sols, wrap_angle(q))
    np.testing.assert_array_equal(ik_solutions(pose), sols)


def test_table3_goal_contains_goal():
    pose = fk_flange(Q_GOAL)
    sols = ik_all(pose)
    _assert_valid(sols, pose)
    assert _contains(sols, wrap_angle(Q_GOAL))


def test_table3_start_singular_wrist():
    pose = fk_flange(Q_START)
    sols = ik_solutions(pose)
    assert len(sols) >= 1
    _assert_valid(sols, pose)
    assert _contains(sols, wrap_angle(Q_START))  # q6_free = 0 is the start's own q6
    singular = np.abs(np.sin(sols[:, 4])) < 1e-6
    assert singular.any() and not singular.all()
    np.testing.assert_allclose(sols[singular, 5], 0.0, atol=1e-12)


@pytest.mark.parametrize("q6_free", [-0.7, -2.5])
def test_singular_wrist_uses_q6_free(q6_free):
    for pose in (fk_flange(Q_START), fk_flange([0.4, -1.0, 1.2, 0.3, 0.0, 1.1])):
        sols = ik_all(pose, q6_free=q6_free)
        _assert_valid(sols, pose)
        singular = np.abs(np.sin(sols[:, 4])) < 1e-6
        assert singular.any()
        np.testing.assert_allclose(sols[singular, 5], q6_free, atol=1e-12)


def test_nearly_singular_wrist_still_exact():
    q = np.array([0.4, -1.0, 1.2, 0.3, 1e-6, 1.1])
    pose = fk_flange(q)
    sols = ik_all(pose)
    _assert_valid(sols, pose)
    assert _contains(sols, q, tol=1e-5)


def test_far_pose_is_unreachable():
    pose = np.eye(4)
    pose[:3, 3] = (2.0, 0.0, 0.0)
    sols = ik_all(pose)
    assert sols.shape == (0, 6)
    with pytest.raises(UnreachablePoseError, match="reach") as info:
        ik_solutions(pose)
    assert isinstance(info.value, ApfMjError)
    np.testing.assert_array_equal(info.value.pose, pose)
    assert f"{MAX_WRIST_REACH:.4g}" in str(info.value)


def test_wrist_centre_on_base_axis_has_no_q1():
    pose = np.eye(4)
    pose[:3, 3] = (0.0, 0.0, 0.5 + UR5_DH.d[5])  # wrist centre at (0, 0, 0.5)
    assert ik_all(pose).shape == (0, 6)
    with pytest.raises(UnreachablePoseError, match="q1"):
        ik_solutions(pose)


def test_elbow_cannot_close():
    # Wrist centre 0.9 m from the shoulder (inside the crude reach sphere, q1 exists), but with
    # z6 along x the lever d5 cannot point outwards, so a2, a3 would have to span > 0.817 m.
    pose = np.eye(4)
    pose[:3, :3] = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]  # RotY(pi/2)
    pose[:3, 3] = np.array([0.0, 0.9, UR5_DH.d[0]]) + UR5_DH.d[5] * pose[:3, 2]
    assert np.linalg.norm(pose[:3, 3] - UR5_DH.d[5] * pose[:3, 2] - [0, 0, UR5_DH.d[0]]) < (
        MAX_WRIST_REACH
    )
    assert ik_all(pose).shape == (0, 6)
    with pytest.raises(UnreachablePoseError, match="elbow cannot close"):
        ik_solutions(pose)


def test_non_rigid_rotation_gives_nothing():
    pose = fk_flange(Q_GOAL)
    pose[:3, :3] *= 1.01
    assert ik_all(pose).shape == (0, 6)
    with pytest.raises(UnreachablePoseError):
        ik_solutions(pose)


def test_deterministic_order():
    pose = fk_flange(Q_GOAL)
    a, b = ik_all(pose), ik_all(pose.copy())
    np.testing.assert_array_equal(a, b)
    keys = np.round(a, 9)
    assert [tuple(k) for k in keys] == sorted(tuple(k) for k in keys)


def test_bad_input():
    with pytest.raises(ValueError, match="4x4"):
        ik_all(np.eye(3))
    bad = np.eye(4)
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        ik_all(bad)
    with pytest.raises(TypeError):
        ik_solutions(np.eye(4), bogus=1)
