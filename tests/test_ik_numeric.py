"""The numerical inverse kinematics (apf_mj.robots.ik_numeric.NumericIK) against the closed forms
and an independent forward kinematics (Chain.flange, Robot.flange_pose)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from apf_mj.robots import IIWA7, UR5
from apf_mj.robots.ik import ik_all, wrap_angle
from apf_mj.robots.ik_numeric import NumericIK

PI = np.pi


@pytest.fixture(scope="module")
def ur5_ik() -> NumericIK:
    return NumericIK.from_robot(UR5)


@pytest.fixture(scope="module")
def iiwa_ik() -> NumericIK:
    return NumericIK.from_robot(IIWA7)


def _random_q(robot, rng) -> np.ndarray:
    lo, hi = np.array(robot.joint_ranges).T
    return rng.uniform(lo, hi)


def _contains(sols: np.ndarray, q, tol: float = 1e-6) -> bool:
    if len(sols) == 0:
        return False
    return bool(np.any(np.all(np.abs(wrap_angle(sols - q)) < tol, axis=1)))


def _assert_reproduces(robot, sols: np.ndarray, pose: np.ndarray, tol: float = 1e-8) -> None:
    for q in sols:
        f = robot.flange_pose(q)
        np.testing.assert_allclose(f[:3, 3], pose[:3, 3], rtol=0, atol=tol)
        np.testing.assert_allclose(f[:3, :3], pose[:3, :3], rtol=0, atol=tol)


def _assert_in_ranges_and_distinct(robot, sols: np.ndarray) -> None:
    lo, hi = np.array(robot.joint_ranges).T
    assert np.all(sols >= lo) and np.all(sols <= hi)
    for i in range(len(sols)):
        d = np.abs(wrap_angle(sols[i + 1 :] - sols[i]))
        assert np.all(d.max(axis=1) >= 1e-6), i


def test_ur5_finds_every_closed_form_solution(ur5_ik):
    rng = np.random.default_rng(20)
    poses = 200
    complete = eight = 0
    for _ in range(poses):
        q = _random_q(UR5, rng)
        pose = UR5.flange_pose(q)
        sols = ur5_ik(pose)
        ref = ik_all(pose, UR5)
        assert sols.shape[1] == 6
        assert _contains(sols, q)  # wrapped into the ranges: q itself, up to 2 pi
        # every numeric solution is one: by the chain's own numpy FK
        for s in sols:
            f = UR5.chain.flange(s)
            assert np.linalg.norm(f[:3, 3] - pose[:3, 3]) < 1e-8
            assert np.abs(f[:3, :3] - pose[:3, :3]).max() < 1e-8
        _assert_in_ranges_and_distinct(UR5, sols)
        # the UR ranges hold [-pi, pi] on every joint: the canonical wrap is the closed form's
        assert np.all(sols >= -PI) and np.all(sols < PI)
        found = all(_contains(sols, r) for r in ref)
        complete += found
        eight += found and len(ref) == 8
    assert complete >= 0.99 * poses
    assert eight > poses // 2  # most random poses have all 8 branches, and they are found


def test_ur5_solutions_are_sorted_and_reproducible(ur5_ik):
    pose = UR5.flange_pose(np.array([0.3, -1.2, 1.0, -0.5, 0.8, 0.2]))
    a, b = ur5_ik(pose), NumericIK.from_robot(UR5)(pose)
    np.testing.assert_array_equal(a, b)
    assert [tuple(r) for r in np.round(a, 9)] == sorted(tuple(r) for r in np.round(a, 9))


def test_iiwa7_solutions_exist_and_are_valid(iiwa_ik):
    rng = np.random.default_rng(7)
    for _ in range(8):
        pose = IIWA7.flange_pose(_random_q(IIWA7, rng))
        sols, reason = iiwa_ik.solve(pose)
        assert reason == "" and sols.shape[1] == 7 and len(sols) > 0
        _assert_reproduces(IIWA7, sols, pose)
        _assert_in_ranges_and_distinct(IIWA7, sols)
        # spread over the self-motion: several values of the redundancy parameter q3
        assert len(np.unique(np.round(sols[:, 2], 6))) >= 3


def test_iiwa7_without_the_redundancy_grid():
    ik = NumericIK.from_robot(IIWA7, redundant=False, seeds=16)
    pose = IIWA7.flange_pose(np.array([0.2, 0.5, -0.3, -1.1, 0.4, 0.9, -0.2]))
    sols = ik(pose)
    assert len(sols) > 0
    _assert_reproduces(IIWA7, sols, pose)
    _assert_in_ranges_and_distinct(IIWA7, sols)


@pytest.mark.parametrize("robot", [UR5, IIWA7], ids=lambda r: r.name)
def test_unreachable_pose_gives_no_solution_and_a_reason(robot, ur5_ik, iiwa_ik):
    ik = ur5_ik if robot is UR5 else iiwa_ik
    pose = np.eye(4)
    pose[:3, 3] = (5.0, 0.0, 0.5)
    sols, reason = ik.solve(pose)
    assert sols.shape == (0, robot.njoints)
    assert reason and "reach" in reason
    assert ik(pose).shape == (0, robot.njoints)


def test_a_non_rigid_pose_gives_no_solution_and_says_so(ur5_ik):
    pose = UR5.flange_pose(np.array([0.3, -1.2, 1.0, -0.5, 0.8, 0.2]))
    pose[:3, :3] *= 1.5
    sols, reason = ur5_ik.solve(pose)
    assert sols.shape == (0, 6) and "rotation" in reason


def test_solutions_outside_every_range_give_a_reason():
    pose = UR5.flange_pose(np.array([0.3, -1.2, 1.0, -0.5, 0.8, 0.2]))
    q1 = ik_all(pose, UR5)[:, 0]
    free = next(a for a in np.linspace(-PI, PI, 37) if np.all(np.abs(wrap_angle(q1 - a)) > 0.3))
    ranges = ((free - 0.1, free + 0.1),) + UR5.joint_ranges[1:]
    sols, reason = NumericIK(UR5.chain, ranges).solve(pose)
    assert sols.shape == (0, 6)
    assert "joint limit" in reason


def test_angles_are_wrapped_into_shifted_ranges():
    """A range not holding [-pi, pi] gets the representative in the 2 pi window about its
    middle; a narrow one keeps only the solutions inside it."""
    ranges = ((0.0, 4 * PI), (-PI, 0.0)) + UR5.joint_ranges[2:]
    ik = NumericIK(UR5.chain, ranges)
    pose = UR5.flange_pose(np.array([0.3, -1.2, 1.0, -0.5, 0.8, 0.2]))
    sols = ik(pose)
    ref = ik_all(pose, UR5)
    inside = ref[ref[:, 1] <= 0.0]
    assert len(sols) == len(inside) > 0
    assert np.all((sols[:, 0] >= PI) & (sols[:, 0] < 3 * PI))
    assert np.all((sols[:, 1] >= -PI) & (sols[:, 1] <= 0.0))
    assert all(_contains(sols, r) for r in inside)
    _assert_reproduces(UR5, sols, pose)


def test_a_flange_transform_is_solved_for():
    flange = np.eye(4)
    flange[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    flange[:3, 3] = (0.01, -0.02, 0.15)
    ik = NumericIK(UR5.chain, UR5.joint_ranges, flange)
    q = np.array([-0.7, -1.9, 1.4, 0.3, -1.1, 2.0])
    pose = UR5.chain.flange(q) @ flange
    sols = ik(pose)
    assert _contains(sols, q)
    for s in sols:
        np.testing.assert_allclose(UR5.chain.flange(s) @ flange, pose, rtol=0, atol=1e-8)
    # the identity flange is the same solver as none, and as a robot's flange_matrix
    assert NumericIK(UR5.chain, UR5.joint_ranges, np.eye(4)) == NumericIK(
        UR5.chain, UR5.joint_ranges
    )


@pytest.mark.parametrize(
    "pose",
    [
        np.full((4, 4), np.nan),
        np.where(np.eye(4) > 0, np.inf, 0.0),
        np.eye(3),
        np.eye(4)[:3],
        np.zeros(16),
    ],
    ids=["nan", "inf", "3x3", "3x4", "flat"],
)
def test_bad_pose_raises(ur5_ik, pose):
    with pytest.raises(ValueError):
        ur5_ik(pose)
    with pytest.raises(ValueError):
        ur5_ik.solve(pose)


def test_bad_parameters_raise():
    with pytest.raises(ValueError):
        NumericIK(UR5.chain, UR5.joint_ranges[:5])
    with pytest.raises(ValueError):
        NumericIK(UR5.chain, ((1.0, -1.0),) * 6)
    with pytest.raises(ValueError):
        NumericIK(UR5.chain, UR5.joint_ranges, seeds=0)
    with pytest.raises(ValueError):
        NumericIK(UR5.chain, UR5.joint_ranges, tol=0.0)
    with pytest.raises(ValueError):
        NumericIK(UR5.chain, UR5.joint_ranges, redundant=True)  # 6 joints: nothing to sample
    with pytest.raises(ValueError):
        NumericIK(UR5.chain, UR5.joint_ranges, np.zeros((4, 4)))  # not a rigid transform
    with pytest.raises(ValueError):
        NumericIK.from_robot(IIWA7, redundant_joint=7)


def test_last_time(ur5_ik):
    fresh = NumericIK.from_robot(UR5, seeds=8)
    assert np.isnan(fresh.last_time)
    pose = UR5.flange_pose(np.array([0.3, -1.2, 1.0, -0.5, 0.8, 0.2]))
    fresh(pose)
    first = fresh.last_time
    assert first > 0
    far = np.eye(4)
    far[0, 3] = 5.0
    fresh.solve(far)
    assert fresh.last_time > 0 and fresh.last_time != first


def test_eq_hash_repr():
    a, b = NumericIK.from_robot(UR5), NumericIK.from_robot(UR5)
    assert a == b and hash(a) == hash(b) and len({a, b}) == 1
    assert a != NumericIK.from_robot(UR5, seeds=32)
    assert a != NumericIK.from_robot(UR5, seed=1)
    assert a != NumericIK.from_robot(UR5, name="other")
    assert a != NumericIK.from_robot(IIWA7)
    assert "ur5" in repr(a) and "seeds=64" in repr(a)
    assert "redundant_joint=2" in repr(NumericIK.from_robot(IIWA7))
    # it can be a robot's ik: Robots are frozen and hashed
    robot = dataclasses.replace(UR5, ik=a)
    assert hash(robot) == hash(dataclasses.replace(UR5, ik=b))
    pose = UR5.flange_pose(np.array([0.3, -1.2, 1.0, -0.5, 0.8, 0.2]))
    np.testing.assert_array_equal(ik_all(pose, robot), a(pose))
