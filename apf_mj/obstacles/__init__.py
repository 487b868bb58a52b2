"""Obstacles: exact analytic distances for the planner and MuJoCo geometry for the simulator.

* :class:`Sphere`: a solid sphere (exact everywhere, MuJoCo sphere geom).
* :class:`Gantry`: a hollow cylinder (CT/PET gantry); exact meridian-plane distance, MuJoCo ring
  of convex sector prisms that errs on the safe side by at most :attr:`Gantry.chord_error`.
* :class:`Floor`: the floor plane, for the planner (the scene adds its MuJoCo plane).
* :func:`capsule_points`: points evenly spaced along a capsule's segment.
"""

from .base import Obstacle, capsule_points
from .floor import Floor
from .gantry import Gantry
from .sphere import Sphere

__all__ = ["Floor", "Gantry", "Obstacle", "Sphere", "capsule_points"]
