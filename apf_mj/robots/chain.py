"""A serial chain of revolute joints in its most general form: one fixed transform per joint.

Joint frame i (1..n) is placed in frame i-1 (frame 0: the robot's base) by a fixed rigid transform
``O_i``, then turned by the joint angle about its own z axis::

    ^0T_i = ^0T_{i-1} O_i RotZ(q_i)

Every frame's z axis is its joint's axis, and its origin lies on that axis. The paper's
modified-DH table (Eq. (1)) is the special case ``O_i = RotX(alpha_{i-1}) TransX(a_{i-1})
TransZ(d_i) RotZ(offset_i)``, since RotZ(theta) and TransZ(d) commute (:meth:`Chain.from_dh`).
A URDF or MJCF file's chain (:mod:`apf_mj.robots.files`) gives any ``O_i``: a joint's origin and
axis become the frame whose z axis is that axis.

The compiled kinematics (:func:`apf_mj.kernels.kinematics.fk`) evaluates exactly this product;
:meth:`Chain.frames` is its numpy reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .dh import DHTable, dh_transform

__all__ = ["Chain", "rot_z", "rotation_to_z"]

#: [m] how far a joint's axis may pass from its frame's origin, and how far from parallel (as a
#: sine) two axes may be, for the checks on a chain built from a file.
AXIS_TOL = 1e-9


def rot_z(theta: float) -> np.ndarray:
    """The 4x4 rotation about z by ``theta`` [rad]."""
    c, s = np.cos(theta), np.sin(theta)
    t = np.eye(4)
    t[:2, :2] = [[c, -s], [s, c]]
    return t


def rotation_to_z(axis) -> np.ndarray:
    """A 3x3 rotation R whose third column is the unit vector ``axis``: R maps z onto the axis.

    The other two columns are fixed by a rule (the smallest rotation from z, Rodrigues), so the
    frame is reproducible; for ``axis`` = z it is the identity, for -z a half turn about x.
    """
    a = np.asarray(axis, dtype=float)
    n = float(np.linalg.norm(a))
    if not n > 0:
        raise ValueError(f"a joint axis must be a non-zero vector, got {list(a)}")
    a = a / n
    z = np.array([0.0, 0.0, 1.0])
    c = float(a @ z)
    if c > 1 - 1e-15:
        return np.eye(3)
    if c < -1 + 1e-15:
        return np.diag([1.0, -1.0, -1.0])
    v = np.cross(z, a)
    s = float(np.linalg.norm(v))
    k = v / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * kx + (1 - c) * (kx @ kx)


@dataclass(frozen=True)
class Chain:
    """The kinematics of an n-joint revolute arm (module docstring).

    Attributes:
        origins: per joint, the top three rows of ``O_i`` (a 3x4 rigid transform, row-major, 12
            floats): frame i's placement in frame i-1 at q_i = 0.
    """

    origins: tuple[tuple[float, ...], ...]

    def __post_init__(self):
        if not self.origins:
            raise ValueError("a chain needs at least one joint")
        for i, o in enumerate(self.origins):
            if len(o) != 12 or not np.all(np.isfinite(o)):
                raise ValueError(f"chain joint {i + 1}: origin must be 12 finite floats (3x4)")
            r = np.asarray(o, dtype=float).reshape(3, 4)[:, :3]
            if not np.allclose(r @ r.T, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0:
                raise ValueError(f"chain joint {i + 1}: origin's rotation is not a rotation")

    @classmethod
    def from_matrices(cls, matrices) -> Chain:
        """A chain from n 4x4 (or 3x4) transforms ``O_i``."""
        m = np.asarray(matrices, dtype=float)
        return cls(tuple(tuple(float(x) for x in mi[:3, :4].ravel()) for mi in m))

    @classmethod
    def from_dh(cls, table: DHTable) -> Chain:
        """The chain of a modified-DH table: ``O_i`` is the matrix before Eq. (1) at
        theta = offset_i (module docstring)."""
        return cls.from_matrices(
            [
                dh_transform(table.a[i], table.alpha[i], table.d[i], table.offset[i])
                for i in range(table.njoints)
            ]
        )

    @property
    def njoints(self) -> int:
        return len(self.origins)

    def matrices(self) -> np.ndarray:
        """``O_i`` as an array (n, 4, 4)."""
        out = np.zeros((self.njoints, 4, 4))
        out[:, :3, :] = np.asarray(self.origins, dtype=float).reshape(-1, 3, 4)
        out[:, 3, 3] = 1.0
        return out

    def offset_lengths(self) -> np.ndarray:
        """|t_i| [m], i = 1..n: the length of frame i's origin offset in frame i-1, whatever the
        joint angles (a bound of the distance between consecutive joint axes' origins)."""
        return np.linalg.norm(self.matrices()[:, :3, 3], axis=1)

    def frames(self, q) -> np.ndarray:
        """World transforms ^0T_i of frames 1..n at joint angles q [rad], shape (n, 4, 4)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.njoints,):
            raise ValueError(f"q must have shape ({self.njoints},), got {q.shape}")
        out = np.empty((self.njoints, 4, 4))
        t = np.eye(4)
        for i, o in enumerate(self.matrices()):
            t = t @ o @ rot_z(q[i])
            out[i] = t
        return out

    def flange(self, q) -> np.ndarray:
        """^0T_n at joint angles q: the last frame (the flange), a 4x4 matrix."""
        return self.frames(q)[-1]
