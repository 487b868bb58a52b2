"""Repulsion from a spherical obstacle: Eq. (12), with the sign that repels.

Eq. (12) as printed, k_rep / |dX| * (P_ob - P_cr) / |P_ob - P_cr|, points from the robot toward
the obstacle, i.e. it attracts. We use the opposite direction, from the sphere's nearest point
P_ob toward the critical point P_cr: F = k_rep / |dX| * (P_cr - P_ob) / |P_cr - P_ob|, with |dX| the
clearance between the link's surface (capsule radius) and the sphere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..obstacles import Sphere
from .base import MIN_CLEARANCE, RepulsiveField

__all__ = ["SphereField"]


@dataclass(frozen=True)
class SphereField(RepulsiveField):
    """Eq. (12) (repelling) for a :class:`~apf_mj.obstacles.Sphere`."""

    obstacle: Sphere

    def force(self, points, clearance, radius, k_rep):
        # The nearest sphere point P_ob lies on the ray from the centre: P_cr - P_ob is along it.
        u = self.obstacle.normals(points)
        return (k_rep / np.maximum(clearance, MIN_CLEARANCE))[:, None] * u
