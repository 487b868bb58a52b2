"""Compiled obstacle geometry: signed distance, outward normal and the exact capsule distance of
every registered obstacle kind, and the exact capsule clearance to its MuJoCo geometry.

Each kind's own file (``apf_mj/obstacles/<kind>.py``) holds its kernels, ``distance(prm, x, y,
z)`` and ``normal(prm, x, y, z, out)``, on its packed parameters (``Kind.pack()``, slots named in
``Kind.PACK``). Here they are dispatched by kind index, the position of the kind in
:data:`apf_mj.obstacles.ALL_KINDS`: numba's ``literal_unroll`` turns the loop over the registry
into a chain of direct calls, as fast as a hand-written ``if`` chain (1.9 ns per distance
measured against 1.7 ns), so a new kind needs no line here.
"""

from __future__ import annotations

import math

import numpy as np
from numba import literal_unroll

from ..obstacles import ALL_KINDS
from . import njit

__all__ = ["KIND_INDEX", "capsule_clearance", "capsule_distance", "distance", "normal"]

#: Kind index of each registered obstacle class (its position in ALL_KINDS).
KIND_INDEX = {cls: i for i, cls in enumerate(ALL_KINDS)}

_DISTANCES = tuple(k.DISTANCE_KERNEL for k in ALL_KINDS)
_NORMALS = tuple(k.NORMAL_KERNEL for k in ALL_KINDS)
_CAPSULES = tuple(k.CAPSULE_KERNEL for k in ALL_KINDS)
_INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0  # 1 / golden ratio


@njit
def distance(kind, prm, x, y, z):
    """Signed distance [m] of the point (x, y, z) to the obstacle of kind ``kind``."""
    i = 0
    out = math.nan
    for f in literal_unroll(_DISTANCES):
        if i == kind:
            out = f(prm, x, y, z)
        i += 1
    return out


@njit
def normal(kind, prm, x, y, z, out):
    """Outward unit normal (the gradient of :func:`distance`) at (x, y, z), into out (3,)."""
    i = 0
    for f in literal_unroll(_NORMALS):
        if i == kind:
            f(prm, x, y, z, out)
        i += 1


@njit
def capsule_clearance(kind, prm, ax, ay, az, bx, by, bz, radius, cull):
    """Exact clearance [m] of the capsule (axis a-b, ``radius``) to the MuJoCo geometry of the
    obstacle of kind ``kind`` (its ``CAPSULE_KERNEL``; what ``mujoco.mj_geomDistance``
    measures), <= 0 when they overlap. With a finite ``cull``, below it it may return any value
    in [clearance, cull), at or above it any in [cull, clearance]; ``cull = inf``: the
    clearance itself."""
    i = 0
    out = math.nan
    for f in literal_unroll(_CAPSULES):
        if i == kind:
            out = f(prm, ax, ay, az, bx, by, bz, radius, cull)
        i += 1
    return out


@njit
def _along(kind, prm, a, d, s):
    return distance(kind, prm, a[0] + s * d[0], a[1] + s * d[1], a[2] + s * d[2])


@njit
def _golden(kind, prm, a, d, lo, hi, tol):
    """Golden-section minimum of the distance along a + s d for s in [lo, hi]."""
    best = min(_along(kind, prm, a, d, lo), _along(kind, prm, a, d, hi))
    c = hi - _INV_PHI * (hi - lo)
    e = lo + _INV_PHI * (hi - lo)
    fc = _along(kind, prm, a, d, c)
    fe = _along(kind, prm, a, d, e)
    while hi - lo > tol:
        if fc <= fe:
            hi, e, fe = e, c, fc
            c = hi - _INV_PHI * (hi - lo)
            fc = _along(kind, prm, a, d, c)
        else:
            lo, c, fc = c, e, fe
            e = lo + _INV_PHI * (hi - lo)
            fe = _along(kind, prm, a, d, e)
    return min(best, min(fc, fe))


@njit
def capsule_distance(kind, prm, a, b, radius):
    """Exact distance [m] from the capsule (axis a-b, ``radius``) to the obstacle's surface.

    The distance along the axis is sampled every 2 mm (17 to 2049 samples), then refined by a
    golden-section search around the best sample and up to three other local sample minima
    within one spacing of it, to 1e-9 m: exact for a convex obstacle (the distance along a
    segment is then convex) and for the gantry's meridian distance, whose minima along a
    capsule are separated by more than a spacing (the method of the numpy Obstacle classes).
    """
    d = b - a
    length = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    if length == 0.0:
        return distance(kind, prm, a[0], a[1], a[2]) - radius
    n = int(min(2049, max(17, math.ceil(length / 0.002) + 1)))
    f = np.empty(n)
    for i in range(n):
        f[i] = _along(kind, prm, a, d, i / (n - 1))
    ib = 0
    for i in range(1, n):
        if f[i] < f[ib]:
            ib = i
    spacing = length / (n - 1)
    tol = 1e-9 / length
    best = _golden(kind, prm, a, d, max(ib - 1, 0) / (n - 1), min(ib + 1, n - 1) / (n - 1), tol)
    best = min(best, f[ib])
    found = 0
    for i in range(n):
        if i == ib or found >= 3 or not f[i] < f[ib] + spacing:
            continue
        left = f[i - 1] if i > 0 else np.inf
        right = f[i + 1] if i < n - 1 else np.inf
        if f[i] < left and f[i] <= right:
            found += 1
            lo, hi = max(i - 1, 0) / (n - 1), min(i + 1, n - 1) / (n - 1)
            best = min(best, _golden(kind, prm, a, d, lo, hi, tol))
    return best - radius
