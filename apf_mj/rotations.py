"""Rotations: ZYX Euler angles as printed in the paper's tables, unit quaternions and Eq. (10).

Quaternions follow MuJoCo: ``(w, x, y, z)`` with the scalar first.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "euler_zyx_to_matrix",
    "matrix_to_euler_zyx",
    "matrix_to_quat",
    "quat_to_matrix",
    "orientation_error",
    "quat_angle",
]


def euler_zyx_to_matrix(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) [rad]: the (yaw, pitch, roll) triples of Tables 2 and 3."""
    cz, sz = np.cos(yaw), np.sin(yaw)
    cy, sy = np.cos(pitch), np.sin(pitch)
    cx, sx = np.cos(roll), np.sin(roll)
    return np.array(
        [
            [cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx],
            [sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx],
            [-sy, cy * sx, cy * cx],
        ]
    )


def matrix_to_euler_zyx(r: np.ndarray) -> np.ndarray:
    """Inverse of :func:`euler_zyx_to_matrix`, (yaw, pitch, roll) [rad], pitch in [-pi/2, pi/2].

    At gimbal lock (|pitch| = pi/2) only yaw + roll (pitch = -pi/2) or yaw - roll (pitch = pi/2)
    is defined; roll is then reported as that combination and yaw as 0, as the paper's Table 3 does.
    """
    r = np.asarray(r, dtype=float)
    sp = -r[2, 0]
    pitch = np.arcsin(np.clip(sp, -1.0, 1.0))
    if abs(abs(sp) - 1.0) < 1e-9:
        # Gimbal lock: R = Rz(yaw) Ry(-+pi/2) Rx(roll) depends on yaw +- roll only.
        if sp < 0:  # pitch = -pi/2: r01 = -sin(yaw + roll), r02 = -cos(yaw + roll)
            roll = np.arctan2(-r[0, 1], -r[0, 2])
        else:  # pitch = +pi/2: r01 = sin(roll - yaw), r02 = cos(roll - yaw)
            roll = np.arctan2(r[0, 1], r[0, 2])
        return np.array([0.0, pitch, roll])
    yaw = np.arctan2(r[1, 0], r[0, 0])
    roll = np.arctan2(r[2, 1], r[2, 2])
    return np.array([yaw, pitch, roll])


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix, with w >= 0."""
    import mujoco

    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(r, dtype=float).reshape(9))
    return q if q[0] >= 0 else -q


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrix of a quaternion (w, x, y, z); the quaternion is normalised first."""
    import mujoco

    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q)
    r = np.empty(9)
    mujoco.mju_quat2Mat(r, q)
    return r.reshape(3, 3)


def orientation_error(q_goal, q_current) -> np.ndarray:
    """Quaternion orientation error e_o, Eq. (10), with the sign that makes Eq. (9) restoring.

    Eq. (10) as printed, eta_f eps_c - eta_c eps_f + S(eps_f) eps_c, points from the goal to the
    current orientation; a moment k e_o along it turns the flange away from the goal. We use its
    negative, e_o = eta_c eps_f - eta_f eps_c - S(eps_f) eps_c (Siciliano et al., Eq. 3.91): for a
    small rotation it is half the rotation vector that carries the current frame to the goal, in
    the world frame. q and -q are the same orientation: the current quaternion is flipped into the
    goal's hemisphere first, so e_o(q, -q) = 0.
    """
    qf = np.asarray(q_goal, dtype=float)
    qc = np.asarray(q_current, dtype=float)
    if qf @ qc < 0.0:
        qc = -qc
    eta_f, fx, fy, fz = qf
    eta_c, cx, cy, cz = qc
    # eta_c eps_f - eta_f eps_c - eps_f x eps_c, written out (np.cross is slow on 3-vectors).
    return np.array(
        [
            eta_c * fx - eta_f * cx - (fy * cz - fz * cy),
            eta_c * fy - eta_f * cy - (fz * cx - fx * cz),
            eta_c * fz - eta_f * cz - (fx * cy - fy * cx),
        ]
    )


def quat_angle(q_a, q_b) -> float:
    """Angle [rad] of the rotation between two orientations, in [0, pi]."""
    c = abs(float(np.dot(q_a, q_b))) / (np.linalg.norm(q_a) * np.linalg.norm(q_b))
    return 2.0 * float(np.arccos(min(1.0, c)))
