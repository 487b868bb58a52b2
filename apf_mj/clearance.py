"""Exact clearances between the robot's link capsules and the obstacles (analytic distances)."""

from __future__ import annotations

import numpy as np

from .kinematics import Kinematics
from .obstacles import Obstacle

__all__ = ["capsule_clearances", "min_clearance"]


def capsule_clearances(kin: Kinematics, obstacles) -> np.ndarray:
    """Signed surface-to-surface distance [m] of every capsule to every obstacle.

    Uses the frames of the last :meth:`Kinematics.update`. Shape (ncapsules, nobstacles);
    negative where a capsule penetrates an obstacle.
    """
    segs = kin.capsule_segments()
    out = np.empty((len(segs), len(obstacles)))
    for j, obstacle in enumerate(obstacles):
        for i, (p0, p1) in enumerate(segs):
            out[i, j] = obstacle.capsule_distance(p0, p1, kin.capsule_radius[i])
    return out


def min_clearance(kin: Kinematics, obstacles: tuple[Obstacle, ...]) -> tuple[float, str, int]:
    """(smallest clearance [m], name of that capsule, index of that obstacle); inf when none."""
    if not obstacles:
        return float("inf"), "", -1
    c = capsule_clearances(kin, obstacles)
    i, j = np.unravel_index(int(np.argmin(c)), c.shape)
    return float(c[i, j]), kin.capsule_names[i], int(j)
