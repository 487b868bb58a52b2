"""Modified Denavit-Hartenberg kinematics, evaluated literally with numpy.

This is the paper's own formulation (Table 1, the transform printed before Eq. (1), and Eq. (1)),
for any number of joints. A robot's table (:attr:`apf_mj.robots.Robot.dh`; the UR5's is
:data:`UR5_DH`) builds its MJCF (:mod:`apf_mj.robots.mjcf`) and is the independent reference
that the MuJoCo-based kinematics (:mod:`apf_mj.kinematics`) is tested against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["UR5_DH", "DHTable", "dh_transform", "fk_frames", "fk_flange"]


@dataclass(frozen=True)
class DHTable:
    """A modified-DH table: row i holds a_{i-1} [m], alpha_{i-1} [rad], d_i [m], offset [rad]."""

    a: tuple[float, ...]
    alpha: tuple[float, ...]
    d: tuple[float, ...]
    offset: tuple[float, ...]

    def __post_init__(self):
        n = len(self.a)
        if not (len(self.alpha) == len(self.d) == len(self.offset) == n) or n == 0:
            raise ValueError(
                "DH table columns a, alpha, d, offset must have the same non-zero length"
            )

    @property
    def njoints(self) -> int:
        return len(self.a)


# Table 1 of the paper (mm converted to m). No joint offsets.
UR5_DH = DHTable(
    a=(0.0, 0.0, -0.425, -0.39225, 0.0, 0.0),
    alpha=(0.0, np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2),
    d=(0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823),
    offset=(0.0,) * 6,
)


def dh_transform(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """The 4x4 matrix ^{i-1}T_i printed before Eq. (1), exactly as printed."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st, 0.0, a],
            [st * ca, ct * ca, -sa, -d * sa],
            [st * sa, ct * sa, ca, d * ca],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def fk_frames(q, table: DHTable = UR5_DH) -> np.ndarray:
    """World transforms ^0T_i of frames 1..n, shape (n, 4, 4), by chaining the DH matrices."""
    q = np.asarray(q, dtype=float)
    if q.shape != (table.njoints,):
        raise ValueError(f"q must have shape ({table.njoints},), got {q.shape}")
    out = np.empty((table.njoints, 4, 4))
    t = np.eye(4)
    for i in range(table.njoints):
        t = t @ dh_transform(table.a[i], table.alpha[i], table.d[i], q[i] + table.offset[i])
        out[i] = t
    return out


def fk_flange(q, table: DHTable = UR5_DH) -> np.ndarray:
    """Eq. (1): ^0T_n = ^0T_1 ... ^{n-1}T_n, the flange frame as a 4x4 matrix."""
    return fk_frames(q, table)[-1]
