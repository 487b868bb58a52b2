"""Exact distances between a segment and simple convex solids: the kernels of every kind's exact
capsule clearance to its MuJoCo geometry (``CAPSULE_KERNEL``, :mod:`apf_mj.obstacles.base`).

All functions are allocation-free numba kernels on scalars (no numpy temporaries), so they cost
nanoseconds inside the compiled validity checker (:mod:`apf_mj.kernels.validity`):

* :func:`segment_params` / :func:`segment_distance`: the closest points of two segments
  (Ericson, *Real-Time Collision Detection* (2005), section 5.1.9);
* :func:`segment_point_distance`: a segment and a point;
* :func:`segment_prism`: a segment and a convex *trapezoidal prism*: in its own frame the set
  ``x0 <= x <= x1``, ``|y| <= w0 + (x - x0) (w1 - w0) / (x1 - x0)``, ``|z| <= hz``, a symmetric
  trapezoid extruded along z. A box is one (``x0 = -hx``, ``x1 = hx``, ``w0 = w1 = hy``), and
  so is each annular-sector prism of the gantry's MuJoCo ring (:meth:`Gantry.sector_vertices`).

:func:`segment_prism` is exact: when the segment misses the prism (Cyrus-Beck clipping against
its six face planes finds no overlap), the closest pair of a segment and a convex polyhedron is
either a segment end point and a face (its projection inside the face) or the segment and one
of the twelve edges (a vertex is an edge's end; a segment parallel to a face attains its
distance at an end point or at an edge too), so the minimum over those candidates is the
distance. When they overlap it returns minus the depth of the clipped stretch's middle point
below the nearest face plane (<= 0; not MuJoCo's penetration depth).
"""

from __future__ import annotations

import math

from .base import kernel

__all__ = [
    "PARALLEL",
    "prism_side",
    "segment_distance",
    "segment_params",
    "segment_point_distance",
    "segment_prism",
    "segment_prism_bound",
]

#: Segments whose directions' sin^2 of angle is below this count as parallel.
PARALLEL = 1e-10


@kernel
def segment_params(a0x, a0y, a0z, a1x, a1y, a1z, b0x, b0y, b0z, b1x, b1y, b1z):
    """(s, t): the closest points a0 + s (a1 - a0) and b0 + t (b1 - b0) of two segments, s and t
    in [0, 1] (Ericson 5.1.9). For (nearly) parallel segments (sin^2 of their angle below
    :data:`PARALLEL`), where they are not unique, s is the middle of the stretch of a0-a1 that
    faces b0-b1 (or its end nearest to it), so it does not jump with rounding."""
    d1x, d1y, d1z = a1x - a0x, a1y - a0y, a1z - a0z
    d2x, d2y, d2z = b1x - b0x, b1y - b0y, b1z - b0z
    rx, ry, rz = a0x - b0x, a0y - b0y, a0z - b0z
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    eps = 1e-15
    if a <= eps and e <= eps:
        return 0.0, 0.0
    if a <= eps:
        return 0.0, min(max(f / e, 0.0), 1.0)
    c = d1x * rx + d1y * ry + d1z * rz
    if e <= eps:
        return min(max(-c / a, 0.0), 1.0), 0.0
    b = d1x * d2x + d1y * d2y + d1z * d2z
    denom = a * e - b * b
    if denom > PARALLEL * a * e:
        s = min(max((b * f - c * e) / denom, 0.0), 1.0)
    else:  # parallel: the middle of b's projection onto a, within a
        s0, s1 = -c / a, (b - c) / a  # b0, b1 projected onto a0 + s d1
        lo, hi = max(min(s0, s1), 0.0), min(max(s0, s1), 1.0)
        s = 0.5 * (lo + hi) if lo <= hi else (0.0 if hi < 0.0 else 1.0)
    t = (b * s + f) / e
    if t < 0.0:
        t = 0.0
        s = min(max(-c / a, 0.0), 1.0)
    elif t > 1.0:
        t = 1.0
        s = min(max((b - c) / a, 0.0), 1.0)
    return s, t


@kernel
def segment_distance(a0x, a0y, a0z, a1x, a1y, a1z, b0x, b0y, b0z, b1x, b1y, b1z):
    """The distance [m] between the segments a0-a1 and b0-b1."""
    s, t = segment_params(a0x, a0y, a0z, a1x, a1y, a1z, b0x, b0y, b0z, b1x, b1y, b1z)
    ux = a0x + s * (a1x - a0x) - b0x - t * (b1x - b0x)
    uy = a0y + s * (a1y - a0y) - b0y - t * (b1y - b0y)
    uz = a0z + s * (a1z - a0z) - b0z - t * (b1z - b0z)
    return math.sqrt(ux * ux + uy * uy + uz * uz)


@kernel
def segment_point_distance(a0x, a0y, a0z, a1x, a1y, a1z, px, py, pz):
    """The distance [m] from the point p to the segment a0-a1 (clamped projection)."""
    dx, dy, dz = a1x - a0x, a1y - a0y, a1z - a0z
    dd = dx * dx + dy * dy + dz * dz
    t = 0.0
    if dd > 0.0:
        t = min(1.0, max(0.0, ((px - a0x) * dx + (py - a0y) * dy + (pz - a0z) * dz) / dd))
    ux, uy, uz = a0x + t * dx - px, a0y + t * dy - py, a0z + t * dz - pz
    return math.sqrt(ux * ux + uy * uy + uz * uz)


@kernel
def _planes(x, y, z, x0, w0, x1, hz, ex, ey):
    """The six face functions g = n . p - offset of the prism at p (outward unit normals):
    x-min, x-max, +y side, -y side, +z, -z."""
    return (
        x0 - x,
        x - x1,
        ex * (y - w0) - ey * (x - x0),
        ex * (-y - w0) - ey * (x - x0),
        z - hz,
        -z - hz,
    )


@kernel
def prism_side(x0, w0, x1, w1):
    """(ex, ey, length): the unit direction and the length of the prism's +y side in the
    cross-section, from (x0, w0) to (x1, w1)."""
    length = math.hypot(x1 - x0, w1 - w0)
    return (x1 - x0) / length, (w1 - w0) / length, length


@kernel
def segment_prism_bound(ax, ay, az, bx, by, bz, x0, w0, x1, hz, ex, ey):
    """A lower bound [m] of the distance from the segment a-b to the prism (see the module
    docstring; ``ex, ey`` of :func:`prism_side`), from its face planes: the largest over the
    faces of the nearer end's height above the plane (the whole segment is then outside it by
    that much); <= 0 when they may overlap."""
    ga = _planes(ax, ay, az, x0, w0, x1, hz, ex, ey)
    gb = _planes(bx, by, bz, x0, w0, x1, hz, ex, ey)
    lo = min(ga[0], gb[0])
    lo = max(lo, min(ga[1], gb[1]))
    lo = max(lo, min(ga[2], gb[2]))
    lo = max(lo, min(ga[3], gb[3]))
    lo = max(lo, min(ga[4], gb[4]))
    return max(lo, min(ga[5], gb[5]))


@kernel
def _end_to_faces(px, py, pz, x0, w0, x1, w1, hz, ex, ey, length, best):
    """min(best, the distance from p to each face whose plane p is outside of and onto which
    p projects inside the face)."""
    g0, g1, g2, g3, g4, g5 = _planes(px, py, pz, x0, w0, x1, hz, ex, ey)
    in_z = abs(pz) <= hz
    if 0.0 < g0 < best and in_z and abs(py) <= w0:
        best = g0
    if 0.0 < g1 < best and in_z and abs(py) <= w1:
        best = g1
    if 0.0 < g2 < best and in_z:
        u = ex * (px - x0) + ey * (py - w0)
        if 0.0 <= u <= length:
            best = g2
    if 0.0 < g3 < best and in_z:
        u = ex * (px - x0) + ey * (-py - w0)
        if 0.0 <= u <= length:
            best = g3
    in_xy = g0 <= 0.0 and g1 <= 0.0 and g2 <= 0.0 and g3 <= 0.0
    if 0.0 < g4 < best and in_xy:
        best = g4
    if 0.0 < g5 < best and in_xy:
        best = g5
    return best


@kernel
def _edge(ax, ay, az, bx, by, bz, ux, uy, uz, vx, vy, vz, best):
    d = segment_distance(ax, ay, az, bx, by, bz, ux, uy, uz, vx, vy, vz)
    return d if d < best else best


@kernel
def segment_prism(ax, ay, az, bx, by, bz, x0, w0, x1, w1, hz, ex, ey, length):
    """The distance [m] from the segment a-b to the trapezoidal prism (x0, w0, x1, w1, hz) (see
    the module docstring; ``ex, ey, length`` of :func:`prism_side`), both in the prism's frame;
    <= 0 when they overlap."""
    ga = _planes(ax, ay, az, x0, w0, x1, hz, ex, ey)
    gb = _planes(bx, by, bz, x0, w0, x1, hz, ex, ey)
    # overlap: clip the segment against the six half-spaces g <= 0 (Cyrus-Beck)
    t0, t1 = 0.0, 1.0
    for f in range(6):
        p, q = ga[f], gb[f]
        if p > 0.0 and q > 0.0:
            t0, t1 = 1.0, 0.0
            break
        if p > 0.0:
            t0 = max(t0, p / (p - q))
        elif q > 0.0:
            t1 = min(t1, p / (p - q))
    if t0 <= t1:
        tm = 0.5 * (t0 + t1)
        g = _planes(
            ax + tm * (bx - ax), ay + tm * (by - ay), az + tm * (bz - az), x0, w0, x1, hz, ex, ey
        )
        return min(0.0, max(g[0], max(g[1], max(g[2], max(g[3], max(g[4], g[5]))))))
    best = math.inf
    for k in range(2):  # the two cross-sections' edges, z = -hz and z = +hz
        z = hz if k else -hz
        best = _edge(ax, ay, az, bx, by, bz, x0, -w0, z, x0, w0, z, best)
        best = _edge(ax, ay, az, bx, by, bz, x1, -w1, z, x1, w1, z, best)
        best = _edge(ax, ay, az, bx, by, bz, x0, w0, z, x1, w1, z, best)
        best = _edge(ax, ay, az, bx, by, bz, x0, -w0, z, x1, -w1, z, best)
    best = _edge(ax, ay, az, bx, by, bz, x0, -w0, -hz, x0, -w0, hz, best)  # the extrusion's
    best = _edge(ax, ay, az, bx, by, bz, x0, w0, -hz, x0, w0, hz, best)
    best = _edge(ax, ay, az, bx, by, bz, x1, -w1, -hz, x1, -w1, hz, best)
    best = _edge(ax, ay, az, bx, by, bz, x1, w1, -hz, x1, w1, hz, best)
    best = _end_to_faces(ax, ay, az, x0, w0, x1, w1, hz, ex, ey, length, best)
    return _end_to_faces(bx, by, bz, x0, w0, x1, w1, hz, ex, ey, length, best)
