"""Compiled validity checks of the global planner (:mod:`apf_mj.global_planning.validity`).

A configuration is valid when it is inside the joint ranges, every link capsule keeps at least
the margin [m] from every field's obstacle (only the links a field acts on: the floor's are
2..n), and every self-collision pair (``pairs``: SELF_PAIR records) keeps at least
``self_margin`` [m] (their exact capsule clearance, :func:`.self_collision.self_clearance`).

The clearance is *exact* in MuJoCo's own geometry: each kind's ``CAPSULE_KERNEL``
(:func:`.geometry.capsule_clearance`) is the capsule's distance to what ``mj_geomDistance``
measures (the gantry's sector prisms, the box and sphere geoms, the floor plane). Cheaper tiers
decide most pairs first (:func:`_pair`): the analytic solid lies inside MuJoCo's geometry and
within ``allowance`` [m] of it (the gantry's chord error), and an obstacle's analytic signed
distance is 1-Lipschitz, so the sampled analytic clearance is an upper bound of MuJoCo's and the
sampled clearance minus half the sample spacing and the allowance a lower bound.

The margin may taper near goal configurations (the *goal zone*, ``goals`` (k, n),
``zone_radius``, ``zone_margin``): a state q with d(q) = min_k sum_j R_j |q_j - g_kj| <=
``zone_radius`` (R_j = ``reach[j]``) is checked at ``zone_margin``, every other state at the
margin given (:func:`state_margin`); k = 0 goals: no zone.

A motion is the straight joint-space segment between two configurations; it is checked at states
so close that no point of any link moves by more than ``step`` [m] from one to the next
(a joint step dq_j moves a point at distance r_j from joint j's axis by at most r_j |dq_j|, and
``reach[j]`` bounds r_j over every link point and every configuration), each state at its own
margin.

Arguments: the :mod:`.layout` records of the joints, capsules and samples (a capsule's samples
are contiguous: ``first[c]`` to ``first[c + 1]``, shape (ncap + 1,)), the FIELD records of the
obstacles and the floor (``links``: the links each applies to), ``allowance`` per field [m]
(how far MuJoCo's collision geometry may reach beyond the exact solid), ``half_spacing`` per
capsule [m], the self pairs and their margin, ``reach`` (n,), and the goal zone.
"""

from __future__ import annotations

import math

import numpy as np

from ..obstacles import Floor
from . import njit
from .clearance import capsule_ends
from .geometry import KIND_INDEX, capsule_clearance, distance
from .kinematics import fk
from .self_collision import self_clearance

#: The floor's kind index: its distance (z) is affine, so a capsule's exact floor clearance is
#: that of its lower end, no sampling needed.
FLOOR_KIND = KIND_INDEX[Floor]

__all__ = [
    "clearance_bound",
    "goal_distance",
    "motion_steps",
    "motion_valid",
    "pair_bounds",
    "state_margin",
    "state_valid",
]


@njit
def _ends(joints, capsules, q, rot, org, ends):
    """World end points of every capsule axis at q into ends (ncap, 2, 3)."""
    fk(joints, q, rot, org)
    capsule_ends(rot, org, capsules, ends)


@njit
def _pair(fd, c, samples, first, half_spacing, allowance, ends, cull):
    """Capsule c's clearance [m] to the MuJoCo geometry of the field ``fd``'s obstacle, exact
    with ``cull = inf``; with a finite ``cull``, some value in [cull, clearance] when the
    clearance is at least ``cull``, else some value in [clearance, cull). In tiers:

    * the floor: exact (its distance, z, is affine along the axis: least at an end);
    * the centre bound d(centre) - radius - half the length - ``allowance`` (1-Lipschitz; the
      MuJoCo geometry lies within ``allowance`` of the analytic solid) >= ``cull``: clear;
    * the sampled analytic minimum minus the radius < ``cull``: blocked (the MuJoCo geometry
      contains the analytic solid, so it is an upper bound of the clearance);
    * that minus half the sample spacing and ``allowance`` >= ``cull``: clear (a lower bound);
    * else the exact kernel (:func:`.geometry.capsule_clearance`)."""
    s0, s1 = first[c], first[c + 1]
    radius = samples[s0].radius
    e = ends[c]
    if fd.kind == FLOOR_KIND or cull == math.inf:
        return capsule_clearance(
            fd.kind, fd.prm, e[0, 0], e[0, 1], e[0, 2], e[1, 0], e[1, 1], e[1, 2], radius, cull
        )
    ax, ay, az = e[1, 0] - e[0, 0], e[1, 1] - e[0, 1], e[1, 2] - e[0, 2]
    half_len = 0.5 * math.sqrt(ax * ax + ay * ay + az * az)
    whole = (
        distance(fd.kind, fd.prm, e[0, 0] + 0.5 * ax, e[0, 1] + 0.5 * ay, e[0, 2] + 0.5 * az)
        - radius
        - half_len
        - allowance
    )
    if whole >= cull:
        return whole
    low = math.inf
    for i in range(s0, s1):
        t = samples[i].t
        d = distance(fd.kind, fd.prm, e[0, 0] + t * ax, e[0, 1] + t * ay, e[0, 2] + t * az)
        if d < low:
            low = d
    upper = low - radius
    if upper < cull:
        return upper
    lower = upper - half_spacing[c] - allowance
    if lower >= cull:
        return max(lower, whole)
    return capsule_clearance(
        fd.kind, fd.prm, e[0, 0], e[0, 1], e[0, 2], e[1, 0], e[1, 1], e[1, 2], radius, cull
    )


@njit
def _bound(
    joints,
    capsules,
    samples,
    first,
    fields,
    allowance,
    half_spacing,
    pairs,
    self_margin,
    q,
    margin,
    rot,
    org,
    ends,
):
    """The clearance at q (see the module docstring) against ``margin``: the least
    :func:`_pair` value over the capsules and the fields that act on their links (each decided
    against ``margin`` as its cull); it stops at the first below ``margin`` and returns it, so
    the result is >= ``margin`` exactly when the exact clearance is. -inf outside the joint
    ranges. With a finite ``margin``, a self-collision pair nearer than ``self_margin`` returns
    margin - (its shortfall), below ``margin``; ``margin = -inf`` gives the exact obstacle
    clearance itself and leaves the pairs out."""
    n = joints.shape[0]
    for j in range(n):
        if not joints[j].q_min <= q[j] <= joints[j].q_max:
            return -math.inf
    _ends(joints, capsules, q, rot, org, ends)
    cull = margin if margin > -math.inf else math.inf  # margin -inf: the exact clearance
    best = math.inf
    for c in range(capsules.shape[0]):
        bit = 1 << capsules[c].frame  # link (frame + 1) as a field's link bit
        for fi in range(fields.shape[0]):
            fd = fields[fi]
            if fd.links & bit:
                low = _pair(fd, c, samples, first, half_spacing, allowance[fi], ends, cull)
                if low < best:
                    best = low
                    if low < margin:
                        return low
    # the self-collision pairs last: most rejected states fail on an obstacle first
    if margin > -math.inf and pairs.shape[0] > 0:
        short = self_clearance(pairs, ends) - self_margin
        if short < 0.0:
            return margin + short
    return best


@njit
def goal_distance(reach, goals, q):
    """d(q) = min_k sum_j R_j |q_j - g_kj| [m]: no link surface point is farther than this
    from where it is at the nearest goal configuration g_k (``goals`` (k, n)); inf for k = 0."""
    best = math.inf
    for k in range(goals.shape[0]):
        d = 0.0
        for j in range(q.shape[0]):
            d += reach[j] * abs(q[j] - goals[k, j])
        if d < best:
            best = d
    return best


@njit
def state_margin(reach, goals, zone_radius, zone_margin, margin, q):
    """The obstacle margin [m] of the state q: ``zone_margin`` within the goal zone
    (:func:`goal_distance` <= ``zone_radius``), else ``margin``."""
    if goals.shape[0] > 0 and goal_distance(reach, goals, q) <= zone_radius:
        return zone_margin
    return margin


@njit
def _buffers(joints, capsules):
    """The work arrays of one configuration's kinematics: joint rotations (n, 3, 3), origins
    (n, 3) and the capsules' end points (ncap, 2, 3)."""
    n = joints.shape[0]
    return np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((capsules.shape[0], 2, 3))


@njit
def pair_bounds(
    joints,
    capsules,
    samples,
    first,
    fields,
    allowance,
    half_spacing,
    pairs,
    self_margin,
    reach,
    goals,
    zone_radius,
    zone_margin,
    q,
    out,
):
    """The exact clearance [m] of every capsule and field at q into out (ncap, nf); inf where
    the field does not act on the capsule's link (the self-collision ``pairs`` are not in it)."""
    rot, org, ends = _buffers(joints, capsules)
    _ends(joints, capsules, q, rot, org, ends)
    for c in range(capsules.shape[0]):
        bit = 1 << capsules[c].frame
        for fi in range(fields.shape[0]):
            fd = fields[fi]
            out[c, fi] = (
                _pair(fd, c, samples, first, half_spacing, allowance[fi], ends, math.inf)
                if fd.links & bit
                else math.inf
            )


@njit
def clearance_bound(
    joints,
    capsules,
    samples,
    first,
    fields,
    allowance,
    half_spacing,
    pairs,
    self_margin,
    reach,
    goals,
    zone_radius,
    zone_margin,
    q,
    margin,
):
    """The smallest link-obstacle clearance [m] at q against ``margin`` (no goal zone): >=
    ``margin`` exactly when the configuration keeps it (then a lower bound of the clearance),
    some value below ``margin`` otherwise (the first found). -inf outside the joint ranges.
    ``margin = -inf`` gives the exact clearance itself."""
    rot, org, ends = _buffers(joints, capsules)
    args = (joints, capsules, samples, first, fields, allowance, half_spacing, pairs, self_margin)
    return _bound(*args, q, margin, rot, org, ends)


@njit
def state_valid(
    joints,
    capsules,
    samples,
    first,
    fields,
    allowance,
    half_spacing,
    pairs,
    self_margin,
    reach,
    goals,
    zone_radius,
    zone_margin,
    q,
    margin,
):
    """Whether q is valid at its own margin (:func:`state_margin` of ``margin``)."""
    rot, org, ends = _buffers(joints, capsules)
    args = (joints, capsules, samples, first, fields, allowance, half_spacing, pairs, self_margin)
    m = state_margin(reach, goals, zone_radius, zone_margin, margin, q)
    return _bound(*args, q, m, rot, org, ends) >= m


@njit
def motion_steps(reach, q0, q1, step):
    """How many equal sub-steps the segment q0 -> q1 needs so that no link point moves more
    than ``step`` [m] in one: ceil(sum_j reach_j |q1_j - q0_j| / step), at least 1."""
    moved = 0.0
    for j in range(q0.shape[0]):
        moved += reach[j] * abs(q1[j] - q0[j])
    return max(1, int(math.ceil(moved / step)))


@njit
def motion_valid(
    joints,
    capsules,
    samples,
    first,
    fields,
    allowance,
    half_spacing,
    pairs,
    self_margin,
    reach,
    goals,
    zone_radius,
    zone_margin,
    q0,
    q1,
    margin,
    step,
):
    """Whether every checked state of the segment q0 -> q1 is valid, each at its own margin
    (:func:`state_margin` of ``margin``): q1 first, then the interior states k / N
    (N = :func:`motion_steps`) coarse to fine (the midpoint, then the quarters, ...), so a
    blocked segment is usually rejected after a few states. q0 is taken as valid (the planner
    only grows from valid states). Returns (valid, states checked)."""
    n = joints.shape[0]
    rot, org, ends = _buffers(joints, capsules)
    q = np.empty(n)
    args = (joints, capsules, samples, first, fields, allowance, half_spacing, pairs, self_margin)
    m = state_margin(reach, goals, zone_radius, zone_margin, margin, q1)
    if _bound(*args, q1, m, rot, org, ends) < m:
        return False, 1
    total = motion_steps(reach, q0, q1, step)
    checked = 1
    stride = 1
    while stride * 2 < total:
        stride *= 2
    while stride >= 1:
        # the indices whose lowest set bit is `stride`: stride, 3 stride, 5 stride, ...
        k = stride
        while k < total:
            t = k / total
            for j in range(n):
                q[j] = q0[j] + t * (q1[j] - q0[j])
            checked += 1
            m = state_margin(reach, goals, zone_radius, zone_margin, margin, q)
            if _bound(*args, q, m, rot, org, ends) < m:
                return False, checked
            k += 2 * stride
        stride //= 2
    return True, checked
