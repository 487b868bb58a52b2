"""A flange pose: a position and a unit quaternion, as scenario files and sweeps give them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np

from .checks import check_position, check_quat
from .rotations import matrix_to_euler_zyx, matrix_to_quat, quat_to_matrix

__all__ = ["Pose"]


@dataclass(frozen=True)
class Pose:
    """A flange pose: position [m], shape (3,), and unit quaternion (w, x, y, z).

    Checked as a scenario file's pose (:mod:`apf_mj.checks`): three finite coordinates within
    +-100 m, and four finite quaternion entries of norm >= 1e-9, normalised; both kept as tuples
    of floats. Anything else raises :class:`~apf_mj.errors.ApfMjValueError` (or
    :class:`~apf_mj.errors.ApfMjTypeError` for what is not numbers).
    """

    position: tuple[float, float, float]
    quat: tuple[float, float, float, float]

    def __post_init__(self):
        object.__setattr__(self, "position", check_position(self.position, "Pose.position"))
        object.__setattr__(self, "quat", check_quat(self.quat, "Pose.quat"))

    @classmethod
    def from_matrix(cls, t: np.ndarray) -> Pose:
        t = np.asarray(t, dtype=float)
        return cls(
            cast("tuple[float, float, float]", tuple(float(x) for x in t[:3, 3])),
            cast(
                "tuple[float, float, float, float]",
                tuple(float(x) for x in matrix_to_quat(t[:3, :3])),
            ),
        )

    def matrix(self) -> np.ndarray:
        """The pose as a 4x4 homogeneous matrix."""
        t = np.eye(4)
        t[:3, :3] = quat_to_matrix(self.quat)
        t[:3, 3] = self.position
        return t

    def euler_zyx(self) -> np.ndarray:
        """(yaw, pitch, roll) [rad], the paper's tables' convention."""
        return matrix_to_euler_zyx(self.matrix()[:3, :3])
