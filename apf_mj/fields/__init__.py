"""Repulsive fields, one module per obstacle kind; :func:`make_field` picks the variant."""

from ..obstacles import Floor, Gantry, Obstacle, Sphere
from .base import MIN_CLEARANCE, RepulsiveField
from .floor import FloorField
from .gantry import LiteralGantryField, RadialGantryField, gantry_region
from .sphere import SphereField

__all__ = [
    "MIN_CLEARANCE",
    "FloorField",
    "LiteralGantryField",
    "RadialGantryField",
    "RepulsiveField",
    "SphereField",
    "gantry_region",
    "make_field",
]


def make_field(obstacle: Obstacle, gantry_field: str = "radial") -> RepulsiveField:
    """The repulsive field of ``obstacle``; ``gantry_field`` is "radial" or "literal"."""
    if isinstance(obstacle, Sphere):
        return SphereField(obstacle)
    if isinstance(obstacle, Floor):
        return FloorField(obstacle)
    if isinstance(obstacle, Gantry):
        if gantry_field == "radial":
            return RadialGantryField(obstacle)
        if gantry_field == "literal":
            return LiteralGantryField(obstacle)
        raise ValueError(f"gantry_field: expected 'radial' or 'literal', got {gantry_field!r}")
    raise TypeError(f"no repulsive field for {type(obstacle).__name__}")
