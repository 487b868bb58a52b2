"""The repulsive-field interface: the planner sums what the fields return (Eq. 13).

A field belongs to one obstacle. Given critical points (on link capsule axes, world frame) and
their clearances (surface-to-surface distance: the obstacle's distance minus the capsule radius),
it returns the repulsive force at each point in the world frame.
"""

from __future__ import annotations

import abc

import numpy as np

from ..obstacles import Obstacle

__all__ = ["RepulsiveField", "MIN_CLEARANCE"]

# Clearances below this [m] are clipped before 1/clearance is taken: a link touching the obstacle
# gets a large but finite push (and the episode reports the contact).
MIN_CLEARANCE = 1e-3


class RepulsiveField(abc.ABC):
    """Repulsion from one obstacle."""

    obstacle: Obstacle

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Exact signed distance [m] from points (n, 3) to the obstacle surface, shape (n,)."""
        return self.obstacle.distance(points)

    @abc.abstractmethod
    def force(
        self, points: np.ndarray, clearance: np.ndarray, radius: np.ndarray, k_rep: float
    ) -> np.ndarray:
        """Repulsive forces at critical points, world frame.

        Args:
            points: critical points on capsule axes [m], shape (k, 3).
            clearance: their surface-to-surface clearance [m], shape (k,).
            radius: the capsule radius at each point [m], shape (k,).
            k_rep: the gain k_rep.

        Returns:
            Forces, shape (k, 3), pointing away from the obstacle.
        """
