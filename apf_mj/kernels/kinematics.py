"""Compiled kinematics of a serial revolute arm (any number of joints): its chain of fixed joint
transforms (:mod:`apf_mj.robots.chain`; a modified-DH table is one).

The numpy references are :meth:`apf_mj.robots.chain.Chain.frames` and :mod:`apf_mj.robots.dh`
(and MuJoCo's ``mj_kinematics`` in :class:`apf_mj.kinematics.Kinematics`); tests hold these
kernels to them.
"""

from __future__ import annotations

import math

import numpy as np

from . import njit

__all__ = [
    "add_point_torque",
    "flange_jacobian",
    "fk",
    "mat2quat",
    "point_jacobian",
    "tcp_frame",
]


@njit
def fk(joints, q, rot, org):
    """World rotation ``rot`` (n, 3, 3) and origin ``org`` (n, 3) of joint frames 1..n.

    ``joints`` is a :data:`~apf_mj.kernels.layout.JOINT` array; frame i is placed in frame i-1 by
    its fixed transform ``origin`` (3x4), then turned by q_i about its own z axis:
    ^0T_i = ^0T_{i-1} O_i RotZ(q_i) (:mod:`apf_mj.robots.chain`). For a modified-DH arm ``O_i``
    is the matrix printed before Eq. (1) at theta = offset, so this is Eq. (1).
    """
    r = np.eye(3)
    p = np.zeros(3)
    nr = np.empty((3, 3))
    for i in range(joints.shape[0]):
        o = joints[i].origin
        ct, st = math.cos(q[i]), math.sin(q[i])
        # M = O_i RotZ(q_i): columns (O0 ct + O1 st, O1 ct - O0 st, O2), translation O3
        for k in range(3):
            p_k = p[k] + r[k, 0] * o[0, 3] + r[k, 1] * o[1, 3] + r[k, 2] * o[2, 3]
            r0 = r[k, 0] * o[0, 0] + r[k, 1] * o[1, 0] + r[k, 2] * o[2, 0]
            r1 = r[k, 0] * o[0, 1] + r[k, 1] * o[1, 1] + r[k, 2] * o[2, 1]
            nr[k, 0] = r0 * ct + r1 * st
            nr[k, 1] = r1 * ct - r0 * st
            nr[k, 2] = r[k, 0] * o[0, 2] + r[k, 1] * o[1, 2] + r[k, 2] * o[2, 2]
            org[i, k] = p_k
        for k in range(3):
            p[k] = org[i, k]
            for c in range(3):
                r[k, c] = nr[k, c]
                rot[i, k, c] = nr[k, c]


@njit
def tcp_frame(rot, org, p, tcp, quat):
    """The TCP of the last frame: its position ``tcp`` (3,) = o_n + R_n t and orientation
    ``quat`` (4,) of R_n R_t, where (R_t, t) is the TCP in frame n (``p.tcp_rot``, ``p.tcp``:
    the flange's placement and the tool, :attr:`apf_mj.robots.Robot.tcp_matrix`)."""
    n = rot.shape[0]
    m = np.empty((3, 3))
    for k in range(3):
        tcp[k] = (
            org[n - 1, k]
            + rot[n - 1, k, 0] * p.tcp[0]
            + rot[n - 1, k, 1] * p.tcp[1]
            + rot[n - 1, k, 2] * p.tcp[2]
        )
        for c in range(3):
            m[k, c] = (
                rot[n - 1, k, 0] * p.tcp_rot[0, c]
                + rot[n - 1, k, 1] * p.tcp_rot[1, c]
                + rot[n - 1, k, 2] * p.tcp_rot[2, c]
            )
    mat2quat(m, quat)


@njit
def mat2quat(r, out):
    """Unit quaternion (w, x, y, z) of a rotation matrix, w >= 0 (as mju_mat2Quat)."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0:
        out[0] = 0.5 * math.sqrt(1 + tr)
        out[1] = 0.25 * (r[2, 1] - r[1, 2]) / out[0]
        out[2] = 0.25 * (r[0, 2] - r[2, 0]) / out[0]
        out[3] = 0.25 * (r[1, 0] - r[0, 1]) / out[0]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        out[1] = 0.5 * math.sqrt(1 + r[0, 0] - r[1, 1] - r[2, 2])
        out[0] = 0.25 * (r[2, 1] - r[1, 2]) / out[1]
        out[2] = 0.25 * (r[0, 1] + r[1, 0]) / out[1]
        out[3] = 0.25 * (r[0, 2] + r[2, 0]) / out[1]
    elif r[1, 1] > r[2, 2]:
        out[2] = 0.5 * math.sqrt(1 - r[0, 0] + r[1, 1] - r[2, 2])
        out[0] = 0.25 * (r[0, 2] - r[2, 0]) / out[2]
        out[1] = 0.25 * (r[0, 1] + r[1, 0]) / out[2]
        out[3] = 0.25 * (r[1, 2] + r[2, 1]) / out[2]
    else:
        out[3] = 0.5 * math.sqrt(1 - r[0, 0] - r[1, 1] + r[2, 2])
        out[0] = 0.25 * (r[1, 0] - r[0, 1]) / out[3]
        out[1] = 0.25 * (r[0, 2] + r[2, 0]) / out[3]
        out[2] = 0.25 * (r[1, 2] + r[2, 1]) / out[3]
    n = math.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2 + out[3] ** 2)
    s = 1.0 / n if out[0] >= 0 else -1.0 / n
    for k in range(4):
        out[k] *= s


@njit
def flange_jacobian(rot, org, jac):
    """Jacobian (6, n) of the last frame's origin, rows [J_v; J_w] (Eq. 7): column j is
    (z_j x (p - o_j); z_j) for a revolute joint about z_j."""
    point_jacobian(rot, org, org[rot.shape[0] - 1], jac)


@njit
def point_jacobian(rot, org, fp, jac):
    """Jacobian (6, n) of a point ``fp`` (3,) fixed to the last frame (the TCP), rows
    [J_v; J_w] (Eq. 7), into ``jac``."""
    n = rot.shape[0]
    for j in range(n):
        zx, zy, zz = rot[j, 0, 2], rot[j, 1, 2], rot[j, 2, 2]
        rx, ry, rz = fp[0] - org[j, 0], fp[1] - org[j, 1], fp[2] - org[j, 2]
        jac[0, j] = zy * rz - zz * ry
        jac[1, j] = zz * rx - zx * rz
        jac[2, j] = zx * ry - zy * rx
        jac[3, j], jac[4, j], jac[5, j] = zx, zy, zz


@njit
def add_point_torque(rot, org, frame, x, y, z, force, inv_clearance, torque, weights):
    """Eq. (13) for one critical point on DH frame ``frame`` (0-based) at (x, y, z):
    torque += J_v^T force, with J_v's columns z_j x (p - o_j) for the joints j <= frame (Eq. 7:
    later joints do not move the point); and the Eq. (15) weights += |J_v|^T 1 / |dX|."""
    for j in range(frame + 1):
        zx, zy, zz = rot[j, 0, 2], rot[j, 1, 2], rot[j, 2, 2]
        rx, ry, rz = x - org[j, 0], y - org[j, 1], z - org[j, 2]
        j0 = zy * rz - zz * ry
        j1 = zz * rx - zx * rz
        j2 = zx * ry - zy * rx
        torque[j] += j0 * force[0] + j1 * force[1] + j2 * force[2]
        weights[j] += (abs(j0) + abs(j1) + abs(j2)) * inv_clearance
