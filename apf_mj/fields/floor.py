"""Repulsion from the floor: k_rep / |dX| straight up (Eq. 12 for a plane)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..obstacles.floor import Floor
from .base import MIN_CLEARANCE, RepulsiveField

__all__ = ["FloorField"]


@dataclass(frozen=True)
class FloorField(RepulsiveField):
    obstacle: Floor

    def force(self, points, clearance, radius, k_rep):
        f = np.zeros((len(points), 3))
        f[:, 2] = k_rep / np.maximum(clearance, MIN_CLEARANCE)
        return f
