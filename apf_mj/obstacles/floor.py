"""The floor (a horizontal plane) as an obstacle for the planner.

The scene always has a floor; MuJoCo reports robot-floor contacts, and the planner repels the
links from it like from any obstacle (the paper's MATLAB scenes have no floor). The floor's
MuJoCo geometry is added by :mod:`apf_mj.scene`, not by :meth:`Floor.add_to_spec`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import mujoco
import numpy as np

from .base import Obstacle, Param, as_points, check_capsule, kernel

__all__ = ["Floor", "capsule_clearance", "distance", "normal"]


# Compiled kernels on Floor.pack(): PACK = height.
@kernel
def distance(prm, x, y, z):
    """Signed distance [m] ``z - height`` (Floor.distance)."""
    height = prm[0]
    return z - height


@kernel
def normal(prm, x, y, z, out):
    """Straight up, into out (3,)."""
    out[0], out[1], out[2] = 0.0, 0.0, 1.0


@kernel
def capsule_clearance(prm, ax, ay, az, bx, by, bz, radius, cull):
    """Exact clearance [m] of the capsule (axis a-b, ``radius``) to the floor plane: its lower
    end's height minus the radius."""
    return min(az, bz) - prm[0] - radius


@dataclass(frozen=True)
class Floor(Obstacle):
    """The half-space z < ``height`` [m]. Not a scenario-file kind: the scene always has it."""

    # Compiled kernels (module functions above; set before the methods of the same name).
    DISTANCE_KERNEL: ClassVar = staticmethod(distance)
    NORMAL_KERNEL: ClassVar = staticmethod(normal)
    CAPSULE_KERNEL: ClassVar = staticmethod(capsule_clearance)
    KIND: ClassVar[str] = "floor"
    PARAMS: ClassVar[tuple[Param, ...]] = (
        Param("height", 1, "m", "position", default=0.0, doc="height of the plane"),
    )
    PACK: ClassVar[tuple[str, ...]] = ("height",)

    height: float = 0.0

    def __post_init__(self):
        if not math.isfinite(self.height):
            raise ValueError(f"Floor.height must be finite, got {self.height!r}")

    def pack(self) -> np.ndarray:
        """The kernels' parameters (slots named in :attr:`PACK`)."""
        return np.array([self.height], dtype=float)

    def distance(self, points):
        p, single = as_points(points)
        d = p[:, 2] - self.height
        return float(d[0]) if single else d

    def closest_points(self, points):
        p, single = as_points(points)
        out = p.copy()
        out[:, 2] = self.height
        return out[0] if single else out

    def normals(self, points):
        n = np.zeros((len(np.asarray(points).reshape(-1, 3)), 3))
        n[:, 2] = 1.0
        return n

    def capsule_distance(self, p0, p1, radius):
        a, b, r = check_capsule(p0, p1, radius)
        return float(min(a[2], b[2]) - self.height - r)

    def add_to_spec(self, spec: mujoco.MjSpec, name: str) -> None:
        raise NotImplementedError("the scene adds the floor plane itself")
