"""Self-collision: the robot's non-adjacent link capsules repel each other (numpy reference).

The pairs are :attr:`apf_mj.robots.Robot.self_collision_pairs` (capsules on links at least two
DH frames apart, less the neighbours a robot excludes). For each pair the closest points of the
two capsule axes, p_a and p_b, give the clearance d = |p_a - p_b| - r_a - r_b; within
``self_influence_distance`` rho_s, Eq. (12)'s force F (the planner's repulsion profile) pushes p_a
along u = (p_a - p_b) / |p_a - p_b| and p_b along -u, and Eq. (13) maps both through their point
Jacobians. MuJoCo checks the same pairs (explicit ``<pair>`` elements, :mod:`apf_mj.robots.mjcf`) in
the episode's contact verdict. The compiled twin is :mod:`apf_mj.kernels.self_collision`.
"""

from __future__ import annotations

import numpy as np

from .kernels.self_collision import PARALLEL

__all__ = ["SelfPairs", "segment_closest"]


def segment_closest(a0, a1, b0, b1) -> tuple[np.ndarray, np.ndarray, float]:
    """(p_a, p_b, distance): the closest points of segments a0-a1 and b0-b1 [m] (Ericson, Real-Time
    Collision Detection, 2005, section 5.1.9; for parallel segments p_a is the middle of the
    stretch of a that faces b, as :func:`apf_mj.kernels.self_collision.segment_closest`)."""
    a0, a1, b0, b1 = (np.asarray(v, dtype=float) for v in (a0, a1, b0, b1))
    d1, d2, r = a1 - a0, b1 - b0, a0 - b0
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    eps = 1e-15
    if a <= eps and e <= eps:
        s = t = 0.0
    elif a <= eps:
        s, t = 0.0, min(max(f / e, 0.0), 1.0)
    else:
        c = d1 @ r
        if e <= eps:
            s, t = min(max(-c / a, 0.0), 1.0), 0.0
        else:
            b = d1 @ d2
            denom = a * e - b * b
            if denom > PARALLEL * a * e:
                s = min(max((b * f - c * e) / denom, 0.0), 1.0)
            else:  # parallel: the middle of b's projection onto a, within a
                s0, s1 = -c / a, (b - c) / a
                lo, hi = max(min(s0, s1), 0.0), min(max(s0, s1), 1.0)
                s = 0.5 * (lo + hi) if lo <= hi else (0.0 if hi < 0.0 else 1.0)
            t = (b * s + f) / e
            if t < 0.0:
                t, s = 0.0, min(max(-c / a, 0.0), 1.0)
            elif t > 1.0:
                t, s = 1.0, min(max((b - c) / a, 0.0), 1.0)
    pa, pb = a0 + s * d1, b0 + t * d2
    return pa, pb, float(np.linalg.norm(pa - pb))


class SelfPairs:
    """The self-collision pairs of the robot of ``kin`` (an :class:`apf_mj.kinematics.Kinematics`).

    Attributes:
        pairs: (i, j) capsule indices, shape (k, 2).
        radii: (r_i, r_j) [m], shape (k, 2).
        links: (link of i, link of j), 1..n, shape (k, 2).
    """

    def __init__(self, kin, enabled: bool = True):
        self.kin = kin
        pairs = kin.robot.self_collision_pairs if enabled else ()
        self.pairs = np.array(pairs, dtype=int).reshape(-1, 2)
        self.radii = kin.capsule_radius[self.pairs]
        self.links = kin.capsule_link[self.pairs]

    def __len__(self) -> int:
        return len(self.pairs)

    def closest(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """At the last ``kin.update``: (p_a (k, 3), p_b (k, 3), surface clearance (k,) [m])."""
        segs = self.kin.capsule_segments()
        k = len(self.pairs)
        pa, pb, clear = np.empty((k, 3)), np.empty((k, 3)), np.empty(k)
        for m, (i, j) in enumerate(self.pairs):
            pa[m], pb[m], dist = segment_closest(segs[i, 0], segs[i, 1], segs[j, 0], segs[j, 1])
            clear[m] = dist - self.radii[m].sum()
        return pa, pb, clear

    def clearance(self) -> float:
        """The smallest self clearance [m] at the last ``kin.update`` (inf: no pairs)."""
        return float(self.closest()[2].min()) if len(self.pairs) else float("inf")
