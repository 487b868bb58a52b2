"""A flange pose: a position and a unit quaternion, as scenario files and sweeps give them."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from .checks import check_number, check_position, check_quat, fail
from .errors import ApfMjTypeError
from .readers.angles import parse_angle
from .rotations import euler_zyx_to_matrix, matrix_to_euler_zyx, matrix_to_quat, quat_to_matrix

__all__ = ["MAX_EULER", "Pose"]

#: Largest |euler angle| [rad] of a pose (a scenario file's and :meth:`Pose.from_euler_zyx`'s):
#: two turns either way.
MAX_EULER = 4 * math.pi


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
    def from_euler_zyx(cls, position: Any, euler_zyx: Any) -> Pose:
        """The pose at ``position`` [m] turned by ZYX Euler angles ``euler_zyx`` = (yaw, pitch,
        roll) [rad], as a scenario file's ``position`` and ``euler_zyx`` give it: R = Rz(yaw)
        Ry(pitch) Rx(roll) (the paper's tables' convention,
        :func:`apf_mj.rotations.euler_zyx_to_matrix`; :meth:`euler_zyx` is its inverse).

        Each angle is a number or, as in a file, an expression of ``pi`` (``"-pi/2"``,
        :func:`apf_mj.readers.angles.parse_angle`), finite and within +-:data:`MAX_EULER`
        (4 pi). ``Pose.from_euler_zyx((0.4, 0.1, 0.5), (0.0, "pi", 0.0))``: the flange facing
        down.

        Raises:
            ApfMjValueError: not three angles, one not finite or beyond 4 pi, a bad expression;
                a bad position (:class:`Pose`'s checks).
            ApfMjTypeError: what is not numbers (nor expressions).
        """
        e = _euler_angles(euler_zyx, "Pose.euler_zyx")
        quat = matrix_to_quat(euler_zyx_to_matrix(*e))
        return cls(
            position,
            cast("tuple[float, float, float, float]", tuple(float(x) for x in quat)),
        )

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


def _euler_angles(value: Any, what: str) -> tuple[float, float, float]:
    """``value`` as three angles [rad]: numbers or expressions of pi, each within +-MAX_EULER."""
    expected = "3 angles [rad] (yaw, pitch, roll): numbers or expressions of pi"
    if isinstance(value, (str, bytes, dict)):
        fail(what, expected, value, ApfMjTypeError)
    try:
        items = list(value)
    except TypeError:
        fail(what, expected, value, ApfMjTypeError)
    if len(items) != 3:
        fail(what, expected, value)
    out = []
    for i, x in enumerate(items):
        key = f"{what}[{i}]"
        if isinstance(x, str):
            try:
                x = parse_angle(x)
            except ValueError as exc:
                fail(key, f"a number ({exc})", x)
        x = check_number(x, key, unit=" [rad] or an expression of pi")
        if not -MAX_EULER <= x <= MAX_EULER:
            fail(key, f"a number in [{-MAX_EULER:g}, {MAX_EULER:g}] [rad]", x)
        out.append(x)
    return cast("tuple[float, float, float]", tuple(out))
