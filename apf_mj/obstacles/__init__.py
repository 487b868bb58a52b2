"""Obstacles: exact analytic distances for the planner and MuJoCo geometry for the simulator.

* :class:`Sphere`: a solid sphere (exact everywhere, MuJoCo sphere geom).
* :class:`Gantry`: a hollow cylinder (CT/PET gantry); exact meridian-plane distance, MuJoCo ring
  of convex sector prisms that errs on the safe side by at most :attr:`Gantry.chord_error`.
* :class:`Box`: a solid box, axis-aligned or rotated (exact everywhere, MuJoCo box geom).
* :class:`Cylinder`: a solid capped cylinder of any orientation (exact everywhere, MuJoCo
  cylinder geom).
* :class:`Floor`: the floor plane, for the planner (the scene adds its MuJoCo plane).
* :func:`capsule_points`: points evenly spaced along a capsule's segment.

:data:`KINDS` registers the scenario-file kinds (TOML ``type`` -> class): adding a kind is its
own file (``PARAMS``, ``pack``, kernels, MuJoCo geometry) and one line here. :data:`ALL_KINDS`
is the registered kinds in order, then the floor: the compiled planner's kind index is the
position in it.
"""

from .base import Obstacle, Param, capsule_points
from .box import Box
from .cylinder import Cylinder
from .floor import Floor
from .gantry import Gantry
from .sphere import Sphere

#: The scenario-file obstacle kinds: ``type = "..."`` -> class (one line per kind).
KINDS: dict[str, type[Obstacle]] = {
    "sphere": Sphere,
    "gantry": Gantry,
    "box": Box,
    "cylinder": Cylinder,
}

#: Every obstacle class with compiled kernels: the registered kinds in order, then the floor.
ALL_KINDS: tuple[type[Obstacle], ...] = (*KINDS.values(), Floor)

__all__ = [
    "ALL_KINDS",
    "KINDS",
    "Box",
    "Cylinder",
    "Floor",
    "Gantry",
    "Obstacle",
    "Param",
    "Sphere",
    "capsule_points",
]
