"""Repulsion from the hollow cylindrical gantry: Eqs. (18)-(25), literal and radial variants.

Both work in the gantry frame (Eq. 18: origin at the centre, local z along the bore axis; local
x, y as :class:`~apf_mj.obstacles.Gantry` defines them) and rotate the force back to the world
(Eq. 25). The paper's three regions, for a critical point at (X, Y, Z) in that frame, r its
distance from the axis, R the bore radius:

1. inside the gantry (|Z| <= L/2, r < R): |dX| = R - r (Eq. 19), F = -k [1/(R-X), 1/(R-Y), 0]
   (Eq. 20);
2. outside, outside the bore's extension (|Z| > L/2, r >= R): |dX| = |Z| - L/2 from the nearer
   face (Eq. 22), F = k/|dX| along that face's outward normal (Eq. 21);
3. outside, inside the extension (|Z| > L/2, r < R): |dX| from Eq. (23), F has Eq. (20)'s x, y
   components and Eq. (21)'s z component (Eq. 24).

``LiteralGantryField`` evaluates Eqs. (20), (21), (24) as printed. Their x and y components are not
symmetric about the axis: a point near the wall at X = -0.4 (R = 0.5) gets F_x = -k/0.9 < 0, toward
the wall it is near, and a point at Y = 0 still gets a y push (evaluated here and tested in
tests/test_fields.py). Distances are measured from the link's surface, so the literal formulas see a
bore shrunk by the capsule radius (R - rho) and faces moved out by it. The paper has no formula for
points beyond the outer wall or inside the material: there the literal field falls back to the
radial one.

``RadialGantryField`` keeps the paper's magnitude k/|dX| (the |dX| of Eqs. 19, 22, 23, i.e. the
exact clearance) and points from the nearest point of the true hollow cylinder toward the critical
point: symmetric about the axis, continuous across the regions, and it also covers the outer wall
and the back face. It is the default (:ref:`field-variants`); it is the generic
:class:`~apf_mj.fields.base.GradientField` (the gantry's distance gradient), under its old name.

:func:`literal_force` is the literal field compiled (numba), on :meth:`Gantry.pack`'s parameters,
for the compiled planner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..obstacles import Gantry
from ..obstacles.base import kernel, local_coordinates, to_world
from ..obstacles.gantry import distance as gantry_distance
from ..obstacles.gantry import normal as gantry_normal
from .base import MIN_CLEARANCE, GradientField, RepulsiveField

__all__ = ["LiteralGantryField", "RadialGantryField", "gantry_region", "literal_force"]


def gantry_region(gantry: Gantry, points: np.ndarray) -> np.ndarray:
    """The paper's region of each point, shape (n,): 1, 2, 3, or 0 (elsewhere: beyond the outer
    wall or inside the material)."""
    q = gantry.to_local(np.asarray(points, dtype=float).reshape(-1, 3))
    r = np.hypot(q[:, 0], q[:, 1])
    outside_axially = np.abs(q[:, 2]) > gantry.length / 2
    region = np.zeros(len(q), dtype=int)
    region[~outside_axially & (r < gantry.bore_radius)] = 1
    region[outside_axially & (r >= gantry.bore_radius)] = 2
    region[outside_axially & (r < gantry.bore_radius)] = 3
    return region


#: k_rep / |dX| along the outward normal of the exact hollow cylinder: the generic field.
RadialGantryField = GradientField


@dataclass(frozen=True)
class LiteralGantryField(RepulsiveField):
    """Eqs. (20), (21), (24) as printed (with the radial field where the paper has none)."""

    obstacle: Gantry

    def force(self, points, clearance, radius, k_rep):
        g = self.obstacle
        q = g.to_local(points)
        x, y, z = q[:, 0], q[:, 1], q[:, 2]
        region = gantry_region(g, points)
        r_eff = g.bore_radius - radius  # the bore as the link's axis sees it
        # Eq. (20): component by component, as printed.
        fx = -k_rep / np.maximum(r_eff - x, MIN_CLEARANCE)
        fy = -k_rep / np.maximum(r_eff - y, MIN_CLEARANCE)
        # Eq. (21): along the nearer face's outward normal, |dX| = (|Z| - L/2) - rho (Eq. 22).
        face_gap = np.maximum(np.abs(z) - g.length / 2 - radius, MIN_CLEARANCE)
        fz = np.sign(z) * k_rep / face_gap
        local = np.zeros_like(q)
        r1, r2, r3 = region == 1, region == 2, region == 3
        local[r1, 0], local[r1, 1] = fx[r1], fy[r1]  # Eq. (20)
        local[r2, 2] = fz[r2]  # Eq. (21)
        local[r3, 0], local[r3, 1], local[r3, 2] = fx[r3], fy[r3], fz[r3]  # Eq. (24)
        out = local @ g.rotation.T  # Eq. (25): back to the world frame
        other = region == 0
        if np.any(other):
            out[other] = RadialGantryField(g).force(
                points[other], clearance[other], radius[other], k_rep
            )
        return out


@kernel
def literal_force(prm, x, y, z, radius, k_rep, out):
    """:class:`LiteralGantryField` compiled: the force [world] at the critical point (x, y, z) on
    a capsule of ``radius`` [m], into out (3,); ``prm`` is :meth:`Gantry.pack` (its ``PACK``).

    Eqs. (20), (21), (24) as printed in the paper's regions 1-3, rotated back by Eq. (25); elsewhere
    (beyond the outer wall, inside the material) the radial field k_rep / |dX| along the distance
    gradient, with |dX| = distance - radius.
    """
    bore, half_length = prm[12], prm[14]
    lx, ly, lz = local_coordinates(prm, x, y, z)
    r = math.sqrt(lx * lx + ly * ly)
    outside = abs(lz) > half_length
    region = 0
    if not outside and r < bore:
        region = 1
    elif outside and r >= bore:
        region = 2
    elif outside and r < bore:
        region = 3
    if region == 0:
        clear = gantry_distance(prm, x, y, z) - radius
        gantry_normal(prm, x, y, z, out)
        mag = k_rep / max(clear, MIN_CLEARANCE)
        out[0] *= mag
        out[1] *= mag
        out[2] *= mag
        return
    r_eff = bore - radius  # the bore as the link's axis sees it
    ex = -k_rep / max(r_eff - lx, MIN_CLEARANCE)  # Eq. (20), component by component
    ey = -k_rep / max(r_eff - ly, MIN_CLEARANCE)
    gap = max(abs(lz) - half_length - radius, MIN_CLEARANCE)  # Eq. (22), from the link surface
    ez = (1.0 if lz > 0.0 else (-1.0 if lz < 0.0 else 0.0)) * k_rep / gap  # Eq. (21)
    fx = fy = fz = 0.0
    if region == 1:  # Eq. (20)
        fx, fy = ex, ey
    elif region == 2:  # Eq. (21)
        fz = ez
    else:  # Eq. (24)
        fx, fy, fz = ex, ey, ez
    to_world(prm, fx, fy, fz, out)  # Eq. (25)
