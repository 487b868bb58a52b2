"""Compiled self-collision repulsion: the robot's non-adjacent link capsules push each other apart.

The numpy reference is :mod:`apf_mj.self_collision`; tests hold the two together and the
distances to MuJoCo's own capsule-capsule collision.

For each self-collision pair (capsules a, b on links at least two frames apart:
:attr:`apf_mj.robots.Robot.self_collision_pairs`) the closest points p_a, p_b of the two capsule
axes give the surface clearance d = |p_a - p_b| - r_a - r_b. Within the influence distance
rho_s (``self_influence_distance``) both points are critical: Eq. (12)'s force (with the
planner's repulsion profile) F = k_rep / d * profile(d) * u, u = (p_a - p_b) / |p_a - p_b|, acts on
p_a and -F on p_b, and Eq. (13) maps both to joint torques through their point Jacobians (Eq. 7).
The joints that move both points (j <= min(link a, link b)) see the two cancel, as an internal
force should; the joints between the two links turn them apart.
"""

from __future__ import annotations

import math

import numpy as np

from ..obstacles.convex import PARALLEL as _PARALLEL
from ..obstacles.convex import segment_distance, segment_params
from . import njit
from .kinematics import add_point_torque
from .profile import magnitude

__all__ = ["PARALLEL", "segment_closest", "self_clearance", "self_repel"]

#: Segments whose directions' sin^2 of angle is below this count as parallel.
PARALLEL = _PARALLEL


@njit
def segment_closest(a0, a1, b0, b1, pa, pb):
    """Closest points pa on segment a0-a1 and pb on b0-b1 (written into pa, pb); returns their
    distance [m]. Ericson, Real-Time Collision Detection (2005), section 5.1.9
    (:func:`apf_mj.obstacles.convex.segment_params`, on scalars: no temporaries), except for
    (nearly) parallel segments (sin^2 of their angle below :data:`PARALLEL`), where the closest
    points are not unique: pa is then the middle of the stretch of a0-a1 that faces b0-b1 (or
    its end nearest to it), so the point the force acts on does not jump with rounding."""
    s, t = segment_params(
        a0[0], a0[1], a0[2], a1[0], a1[1], a1[2], b0[0], b0[1], b0[2], b1[0], b1[1], b1[2]
    )
    pa[0] = a0[0] + s * (a1[0] - a0[0])
    pa[1] = a0[1] + s * (a1[1] - a0[1])
    pa[2] = a0[2] + s * (a1[2] - a0[2])
    pb[0] = b0[0] + t * (b1[0] - b0[0])
    pb[1] = b0[1] + t * (b1[1] - b0[1])
    pb[2] = b0[2] + t * (b1[2] - b0[2])
    dx, dy, dz = pa[0] - pb[0], pa[1] - pb[1], pa[2] - pb[2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit
def self_clearance(pairs, ends):
    """Smallest surface clearance [m] over the self-collision ``pairs`` (a
    :data:`~apf_mj.kernels.layout.SELF_PAIR` array) with capsule axes ``ends`` (ncap, 2, 3);
    inf when there are none. Allocation-free (:func:`apf_mj.obstacles.convex.segment_distance`)."""
    low = np.inf
    for i in range(pairs.shape[0]):
        pr = pairs[i]
        a, b = ends[pr.a], ends[pr.b]
        d = segment_distance(
            a[0, 0], a[0, 1], a[0, 2], a[1, 0], a[1, 1], a[1, 2],
            b[0, 0], b[0, 1], b[0, 2], b[1, 0], b[1, 1], b[1, 2],
        )  # fmt: skip
        d -= pr.ra + pr.rb
        if d < low:
            low = d
    return low


@njit
def self_repel(pairs, capsules, ends, rot, org, influence, p, t_rep, alpha):
    """Adds the self-collision repulsion (see the module docstring) into ``t_rep`` (n,) and the
    Eq. (15) weights into ``alpha`` (n,), with the planner's Eq. (12) magnitude and profile
    (:func:`~apf_mj.kernels.profile.magnitude`; ``p`` a PARAMS record). Returns (pairs within
    the influence distance, smallest self clearance [m])."""
    pa = np.empty(3)
    pb = np.empty(3)
    force = np.empty(3)
    low = np.inf
    n_crit = 0
    for i in range(pairs.shape[0]):
        pr = pairs[i]
        dist = segment_closest(ends[pr.a, 0], ends[pr.a, 1], ends[pr.b, 0], ends[pr.b, 1], pa, pb)
        clear = dist - pr.ra - pr.rb
        if clear < low:
            low = clear
        if not clear < influence or dist < 1e-12:
            continue
        n_crit += 1
        mag = magnitude(p, clear, influence) / dist
        for k in range(3):
            force[k] = mag * (pa[k] - pb[k])
        inv = 1.0 / max(clear, 1e-3)
        add_point_torque(
            rot, org, capsules[pr.a].frame, pa[0], pa[1], pa[2], force, inv, t_rep, alpha
        )
        for k in range(3):
            force[k] = -force[k]
        add_point_torque(
            rot, org, capsules[pr.b].frame, pb[0], pb[1], pb[2], force, inv, t_rep, alpha
        )
    return n_crit, low
