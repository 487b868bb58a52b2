"""The repulsive-field interface: the planner sums what the fields return (Eq. 13).

A field belongs to one obstacle. Given critical points (on link capsule axes, world frame) and
their clearances (surface-to-surface distance: the obstacle's distance minus the capsule radius),
it returns the repulsive force at each point in the world frame.

:class:`GradientField` is the field of every obstacle kind unless :data:`apf_mj.fields.FIELDS`
names a special one: Eq. (12) along the obstacle's distance gradient.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import numpy as np

from ..obstacles import Obstacle

__all__ = ["GradientField", "MIN_CLEARANCE", "TIE", "RepulsiveField"]

#: [m] Clearances below this are clipped before 1/clearance is taken: a link touching the
#: obstacle gets a large but finite push (and the episode reports the contact). The home of the
#: constant: the numpy planner, the kernels (:mod:`apf_mj.kernels.profile`, compiled in as a
#: constant) and the gantry fields import it from here.
MIN_CLEARANCE = 1e-3
#: [m] Samples of a link whose clearance is within this of the link's nearest one are tied: the
#: first of them is the link's critical point (the numpy planner and :mod:`apf_mj.kernels.step`).
TIE = 1e-9


class RepulsiveField(abc.ABC):
    """Repulsion from one obstacle."""

    obstacle: Obstacle

    if TYPE_CHECKING:  # the subclasses are dataclasses whose one field is the obstacle

        def __init__(self, obstacle: Obstacle) -> None: ...

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Exact signed distance [m] from points (n, 3) to the obstacle surface, shape (n,)."""
        return cast(np.ndarray, self.obstacle.distance(points))  # a float only for a (3,) point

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


@dataclass(frozen=True)
class GradientField(RepulsiveField):
    """Eq. (12), repelling: k_rep / |dX| along the outward unit gradient of the obstacle's exact
    signed distance (:meth:`~apf_mj.obstacles.Obstacle.normals`), |dX| the clearance between the
    link's surface (capsule radius) and the obstacle, clipped below at :data:`MIN_CLEARANCE`.

    Eq. (12) as printed, k_rep / |dX| * (P_ob - P_cr) / |P_ob - P_cr|, points from the robot toward
    the obstacle, i.e. it attracts; we use the opposite direction, from the obstacle's nearest
    point P_ob toward the critical point P_cr. Outside an obstacle (P_cr - P_ob) / |P_cr - P_ob| is
    exactly the distance gradient, so this one field is the paper's sphere field (the gradient is
    the ray from the centre), the floor's (straight up) and the radial gantry field (the paper's
    magnitude, with |dX| of Eqs. 19, 22, 23, pointing away from the nearest point of the hollow
    cylinder), and it needs nothing new for a new kind (a box) but its ``normals``.
    """

    obstacle: Obstacle

    def force(self, points, clearance, radius, k_rep):
        u = self.obstacle.normals(points)
        return (k_rep / np.maximum(clearance, MIN_CLEARANCE))[:, None] * u
