"""The floor (a horizontal plane) as an obstacle for the planner.

The scene always has a floor; MuJoCo reports robot-floor contacts, and the planner repels the
links from it like from any obstacle (the paper's MATLAB scenes have no floor). The floor's
MuJoCo geometry is added by :mod:`apf_mj.scene`, not by :meth:`Floor.add_to_spec`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from .base import Obstacle, as_points, check_capsule

__all__ = ["Floor"]


@dataclass(frozen=True)
class Floor(Obstacle):
    """The half-space z < ``height`` [m]."""

    height: float = 0.0

    def __post_init__(self):
        if not math.isfinite(self.height):
            raise ValueError(f"Floor.height must be finite, got {self.height!r}")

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
