"""Repulsive fields; :func:`make_field` picks an obstacle's field from :data:`FIELDS`.

Every obstacle kind gets the generic :class:`GradientField` (Eq. 12 along its distance gradient:
the paper's sphere field, the floor's, the radial gantry field) unless :data:`FIELDS` names a
special field for its (kind, variant): only the literal gantry field of Eqs. (20), (21), (24).
``SphereField``, ``FloorField`` and ``RadialGantryField`` are the generic field's old names.
"""

from ..obstacles import Obstacle
from ..settings import FIELD_VARIANTS
from .base import MIN_CLEARANCE, TIE, GradientField, RepulsiveField
from .gantry import LiteralGantryField, RadialGantryField, gantry_region, literal_force

#: Eq. (12) for a sphere, and for the floor: the generic field under their old names.
SphereField = GradientField
FloorField = GradientField

#: Special fields: (obstacle KIND, variant) -> field class; anything else is a GradientField.
FIELDS: dict[tuple[str, str], type[RepulsiveField]] = {
    ("gantry", "literal"): LiteralGantryField,
}

__all__ = [
    "FIELDS",
    "FIELD_VARIANTS",
    "MIN_CLEARANCE",
    "TIE",
    "FloorField",
    "GradientField",
    "LiteralGantryField",
    "RadialGantryField",
    "RepulsiveField",
    "SphereField",
    "gantry_region",
    "literal_force",
    "make_field",
]


def make_field(obstacle: Obstacle, gantry_field: str = "radial") -> RepulsiveField:
    """The repulsive field of ``obstacle``; ``gantry_field`` is the variant, "radial" or
    "literal" (it changes the gantry's field only)."""
    if not isinstance(obstacle, Obstacle):
        raise TypeError(f"no repulsive field for {type(obstacle).__name__}")
    if gantry_field not in FIELD_VARIANTS:  # planner.gantry_field's choices
        raise ValueError(f"gantry_field: expected 'radial' or 'literal', got {gantry_field!r}")
    return FIELDS.get((obstacle.KIND, gantry_field), GradientField)(obstacle)
