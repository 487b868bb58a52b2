"""Clearances between the robot's link capsules and the obstacles, from the analytic distances.

:class:`CapsuleSamples` lays points along every capsule axis (the planner's critical-point
candidates). :class:`ClearanceMonitor` tracks the exact minimum clearance over an episode cheaply:
the sampled distances bound each capsule's exact distance from below (the distance is 1-Lipschitz,
so between samples it cannot drop by more than half a spacing), and the exact capsule distance is
computed only for capsules whose bound is below the episode's minimum so far.
"""

from __future__ import annotations

import numpy as np

from .kinematics import Kinematics
from .obstacles import Obstacle

__all__ = ["CapsuleSamples", "ClearanceMonitor", "capsule_clearances", "min_clearance"]


class CapsuleSamples:
    """Points every ``spacing`` [m] along each capsule axis of ``kin``'s robot (>= 2 per capsule).

    Attributes:
        capsule: capsule index of each sample, shape (m,).
        link: link (1..6) of each sample, shape (m,).
        radius: capsule radius at each sample [m], shape (m,).
        half_spacing: half the sample spacing of each capsule [m], shape (ncapsules,).
        link_index: (6, w) indices into the samples of each link, padded with m (a sentinel).
    """

    def __init__(self, kin: Kinematics, spacing: float):
        kin.update(np.zeros(6))
        segs = kin.capsule_segments()
        lengths = np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1)
        counts = np.maximum(2, np.ceil(lengths / spacing).astype(int) + 1)
        self.kin = kin
        self.capsule = np.repeat(np.arange(len(counts)), counts)
        self._t = np.concatenate([np.linspace(0.0, 1.0, n) for n in counts])[:, None]
        self.radius = kin.capsule_radius[self.capsule]
        self.link = kin.capsule_link[self.capsule]
        self.half_spacing = 0.5 * lengths / (counts - 1)
        self.starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        per_link = [np.flatnonzero(self.link == lk) for lk in range(1, 7)]
        width = max(len(p) for p in per_link)
        self.link_index = np.full((6, width), len(self.capsule))
        for i, p in enumerate(per_link):
            self.link_index[i, : len(p)] = p

    def __len__(self) -> int:
        return len(self.capsule)

    def points(self) -> np.ndarray:
        """World positions [m] of the samples at the last ``kin.update``, shape (m, 3)."""
        segs = self.kin.capsule_segments()
        a = segs[self.capsule, 0]
        return a + self._t * (segs[self.capsule, 1] - a)


class ClearanceMonitor:
    """The exact minimum link-obstacle clearance over many configurations.

    Call :meth:`update` after each ``kin.update``; :attr:`minimum` holds the smallest exact
    surface-to-surface clearance [m] seen, :attr:`capsule` and :attr:`obstacle` where it was.
    """

    def __init__(self, kin: Kinematics, obstacles, spacing: float = 0.02):
        self.kin = kin
        self.obstacles = tuple(obstacles)
        self.samples = CapsuleSamples(kin, spacing)
        self.reset()

    def reset(self) -> None:
        self.minimum = np.inf
        self.capsule = ""
        self.obstacle = -1

    def update(self) -> float:
        """Account for the current kinematics; returns this configuration's sampled clearance."""
        if not self.obstacles:
            return np.inf
        pts = self.samples.points()
        current = np.inf
        s = self.samples
        for j, obstacle in enumerate(self.obstacles):
            clear = obstacle.distance(pts) - s.radius
            per_cap = np.minimum.reduceat(clear, s.starts)
            current = min(current, float(per_cap.min()))
            bound = per_cap - s.half_spacing
            for i in np.flatnonzero(bound < self.minimum):
                p0, p1 = self.kin.capsule_segments()[i]
                exact = obstacle.capsule_distance(p0, p1, self.kin.capsule_radius[i])
                if exact < self.minimum:
                    self.minimum = exact
                    self.capsule = self.kin.capsule_names[i]
                    self.obstacle = j
        return current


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
