"""The repulsion profile of Eq. (12), compiled: the magnitude of a repulsive force at a clearance.

The numpy reference is :meth:`apf_mj.planners.apf.APFPlanner.repulsive_forces` (the radial
fields); the self-collision repulsion (:mod:`apf_mj.kernels.self_collision`) uses the same
magnitude.
"""

from __future__ import annotations

from ..fields.base import MIN_CLEARANCE  # [m] 1/|dX| is taken of at least this (a constant)
from . import njit

__all__ = ["MIN_CLEARANCE", "PROFILE_CONTINUOUS", "PROFILE_FIRAS", "PROFILE_PAPER", "magnitude"]

PROFILE_PAPER, PROFILE_CONTINUOUS, PROFILE_FIRAS = 0, 1, 2  # layout.PROFILES


@njit
def gain(p):
    """The gain the field's 1/|dX| force is computed with: k_rep, or 1 for the FIRAS profile."""
    return 1.0 if p.profile == PROFILE_FIRAS else p.k_rep


@njit
def scale(p, clear, influence):
    """The profile's factor on a k/|dX| force: 1 ("paper"), 1 - |dX| / rho_0 ("continuous"),
    or Khatib's eta (1/|dX| - 1/rho_0) / |dX| ("firas")."""
    if p.profile == PROFILE_CONTINUOUS:  # vanishes at rho_0
        return 1.0 - max(clear, 0.0) / influence
    if p.profile == PROFILE_FIRAS:  # Khatib: eta (1/rho - 1/rho_0) / rho^2
        rho = max(clear, MIN_CLEARANCE)
        return p.k_firas * (1.0 / rho - 1.0 / influence) / rho
    return 1.0


@njit
def magnitude(p, clear, influence):
    """|F| of Eq. (12) with the profile: gain / max(|dX|, 1 mm) times :func:`scale`."""
    return gain(p) / max(clear, MIN_CLEARANCE) * scale(p, clear, influence)
