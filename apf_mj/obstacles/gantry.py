"""A hollow-cylinder obstacle: the gantry (bore) of a CT/PET scanner.

Geometry. In the gantry frame (origin at :attr:`Gantry.center`, local z along :attr:`Gantry.axis`)
the solid is the set of points with ``R <= r <= R_out`` and ``|z| <= L/2``, where
``r = sqrt(x^2 + y^2)``, ``R`` the bore radius, ``R_out`` the outer radius and ``L`` the length.
It is a solid of revolution, so the nearest surface point of any point lies in the point's
meridian half-plane and the exact 3-D signed distance equals the 2-D signed distance from
``(r, z)`` to the rectangle ``[R, R_out] x [-L/2, L/2]``.

Local frame (deterministic x/y completion). ``z = axis / |axis|``; ``x`` is world +x projected
onto the plane normal to ``z`` and normalised, or world +y projected if ``|z_x| > 0.9`` (the axis
is within about 26 degrees of world x); ``y = z cross x`` (right-handed). For the paper's axis
(0, 1, 0) this gives x = (1, 0, 0), y = (0, 0, -1), z = (0, 1, 0).

MuJoCo geometry. Mesh geoms collide as their convex hull, so one ring mesh would fill the bore.
The ring is instead ``segments`` = N convex annular-sector prisms (8 vertices each) in one body:
inner vertices on the bore circle (the flat inner face lies inside the bore by at most
``R (1 - cos(pi/N))``), outer vertices at ``R_out / cos(pi/N)`` (the flat outer face is tangent
to the outer cylinder, its edges outside it by ``R_out (1/cos(pi/N) - 1)``), both at z = +-L/2.
The union of the prisms contains the true solid (MuJoCo errs on the safe side: its distances are
never larger than the exact ones) and lies within ``chord_error`` of it.
"""

from __future__ import annotations

import functools
import math
import numbers
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar

import mujoco
import numpy as np

from .base import (
    MAX_COORDINATE,
    MIN_SIZE,
    OBSTACLE_CONAFFINITY,
    OBSTACLE_CONTYPE,
    OBSTACLE_GROUP,
    Obstacle,
    Param,
    as_points,
    check_capsule,
    check_size,
    check_vec3,
    kernel,
    local_coordinates,
    to_world,
)
from .base import golden_min as _golden_min
from .convex import segment_prism, segment_prism_bound

__all__ = ["Gantry", "capsule_clearance", "distance", "normal"]


# ---------------------------------------------------------------------------------------------
# Compiled kernels on Gantry.pack(): PACK = centre (3), the rotation R row-major (9; its columns
# are the local x, y, z axes in the world), bore radius, outer radius, half length, the
# rectangle's centre in r, (bore + outer) / 2; then the MuJoCo ring: the number of sectors N,
# cos and sin of 2 pi / N, sector 0's prism (x0, w0, x1, w1: Gantry.sector_vertices) and its
# side's unit direction and length (convex.prism_side).
@kernel
def distance(prm, x, y, z):
    """Signed distance [m]: the meridian-plane distance to the rectangle [R, R_out] x [-L/2, L/2]
    (Gantry.distance)."""
    bore, outer, half_length, mid_radius = prm[12], prm[13], prm[14], prm[15]
    lx, ly, lz = local_coordinates(prm, x, y, z)
    r = math.sqrt(lx * lx + ly * ly)
    half_wall = 0.5 * (outer - bore)
    qr = abs(r - mid_radius) - half_wall
    qz = abs(lz) - half_length
    if qr > 0.0 or qz > 0.0:
        return math.hypot(max(qr, 0.0), max(qz, 0.0))
    return max(qr, qz)


@kernel
def normal(prm, x, y, z, out):
    """Outward unit gradient of :func:`distance` into out (3,) (Gantry.normals): the gradient of
    the rectangle distance in the meridian half-plane, along the point's radial direction (local
    +x on the axis); inside the material, toward the nearest face."""
    bore, outer, half_length, mid_radius = prm[12], prm[13], prm[14], prm[15]
    lx, ly, lz = local_coordinates(prm, x, y, z)
    r = math.sqrt(lx * lx + ly * ly)
    half_wall = 0.5 * (outer - bore)
    sr = 1.0 if r >= mid_radius else -1.0
    sz = 1.0 if lz >= 0.0 else -1.0
    qr = abs(r - mid_radius) - half_wall
    qz = abs(lz) - half_length
    if qr <= 0.0 and qz <= 0.0:
        gr = 1.0 if qr >= qz else 0.0
        gz = 0.0 if qr >= qz else 1.0
    else:
        gr = max(qr, 0.0)
        gz = max(qz, 0.0)
    n = math.sqrt(gr * gr + gz * gz)
    gr, gz = sr * gr / n, sz * gz / n
    if r > 0.0:
        ux, uy = lx / r, ly / r
    else:
        ux, uy = 1.0, 0.0
    to_world(prm, gr * ux, gr * uy, gz, out)


@kernel
def _sector(lax, lay, laz, lbx, lby, lbz, c, s, prm, radius, cull, best, skipped):
    """One sector (its angle's cosine c and sine s) of :func:`capsule_clearance`: the axis a-b
    (gantry frame) turned by minus its angle against sector 0's prism; (best, skipped)."""
    hz = prm[14]
    x0, w0, x1, w1 = prm[19], prm[20], prm[21], prm[22]
    ex, ey, length = prm[23], prm[24], prm[25]
    # x' = c x + s y, y' = -s x + c y
    pax, pay = c * lax + s * lay, c * lay - s * lax
    pbx, pby = c * lbx + s * lby, c * lby - s * lbx
    low = segment_prism_bound(pax, pay, laz, pbx, pby, lbz, x0, w0, x1, hz, ex, ey) - radius
    if low < best:
        if low >= cull:
            skipped = min(skipped, low)
        else:
            d = segment_prism(pax, pay, laz, pbx, pby, lbz, x0, w0, x1, w1, hz, ex, ey, length)
            best = min(best, d - radius)
    return best, skipped


@kernel
def capsule_clearance(prm, ax, ay, az, bx, by, bz, radius, cull):
    """Exact clearance [m] of the capsule (axis a-b, ``radius``) to the MuJoCo ring of sector
    prisms (:meth:`Gantry.add_to_spec`): the axis in the gantry frame, turned into each
    sector's frame (by -2 pi k / N about local z), against sector 0's prism
    (:func:`~apf_mj.obstacles.convex.segment_prism`). The sectors are visited outward from the
    one facing the axis's middle, so the nearest is usually found first; a sector whose
    face-plane bound (:func:`~apf_mj.obstacles.convex.segment_prism_bound`) is no nearer than
    the best so far or than ``cull`` is skipped, and with a finite ``cull`` the first sector
    found nearer than it is returned (the contract of ``CAPSULE_KERNEL``: exact with
    ``cull = inf``)."""
    n = int(prm[16])
    cs, ss = prm[17], prm[18]
    lax, lay, laz = local_coordinates(prm, ax, ay, az)
    lbx, lby, lbz = local_coordinates(prm, bx, by, bz)
    step = 2.0 * math.pi / n
    k0 = int(math.floor(math.atan2(lay + lby, lax + lbx) / step + 0.5)) % n
    c0, s0 = math.cos(k0 * step), math.sin(k0 * step)
    best, skipped = _sector(
        lax, lay, laz, lbx, lby, lbz, c0, s0, prm, radius, cull, math.inf, math.inf
    )
    if best < cull < math.inf:
        return best
    cf, sf = c0, s0  # sector k0 + i (forward) and k0 - i (backward)
    cb, sb = c0, s0
    for i in range(1, n // 2 + 1):
        cf, sf = cf * cs - sf * ss, sf * cs + cf * ss
        best, skipped = _sector(
            lax, lay, laz, lbx, lby, lbz, cf, sf, prm, radius, cull, best, skipped
        )
        if best < cull < math.inf:
            return best
        if 2 * i == n:  # N even: the opposite sector is reached from both sides
            break
        cb, sb = cb * cs + sb * ss, sb * cs - cb * ss
        best, skipped = _sector(
            lax, lay, laz, lbx, lby, lbz, cb, sb, prm, radius, cull, best, skipped
        )
        if best < cull < math.inf:
            return best
    return min(best, skipped)


@dataclass(frozen=True)
class Gantry(Obstacle):
    """A hollow cylinder (CT/PET gantry) with its bore along ``axis``.

    Attributes:
        center: centre of the ring [m], world frame, three finite numbers, each within
            +-MAX_COORDINATE = 100 m.
        axis: direction of the bore axis, three finite numbers, not zero; stored normalised
            (scaled by its largest component first, so neither huge nor tiny values overflow).
        bore_radius: inner radius R [m], in [MIN_SIZE, MAX_SIZE] = [1e-4, 100].
        outer_radius: outer radius R_out [m], in [1e-4, 100], at least bore_radius + MIN_SIZE
            (a wall of 0.1 mm or more).
        length: extent along the axis L [m], in [1e-4, 100] (the faces are at local z = +-L/2).
        segments: number N of convex prisms of the MuJoCo collision ring, in
            [MIN_SEGMENTS, MAX_SEGMENTS] = [3, 256] (default 32).
        rotation: derived, shape (3, 3), columns = local x, y, z axes in world (read-only).

    Raises:
        ValueError: on a bad field; the message names it (e.g. ``Gantry.bore_radius``).
    """

    # Compiled kernels (module functions above; set before the methods of the same name).
    DISTANCE_KERNEL: ClassVar = staticmethod(distance)
    NORMAL_KERNEL: ClassVar = staticmethod(normal)
    CAPSULE_KERNEL: ClassVar = staticmethod(capsule_clearance)
    #: Bounds of :attr:`segments` (256 prisms compile in a few milliseconds).
    MIN_SEGMENTS = 3
    MAX_SEGMENTS = 256
    KIND: ClassVar[str] = "gantry"
    PARAMS: ClassVar[tuple[Param, ...]] = (
        Param("center", 3, "m", "position", doc="centre of the ring", rangeable=True),
        Param("axis", 3, "", "direction", default=(0.0, 0.0, 1.0), doc="bore axis direction"),
        Param("bore_radius", 1, "m", "size", doc="inner radius R", rangeable=True),
        Param("outer_radius", 1, "m", "size", doc="outer radius R_out > R", rangeable=True),
        Param("length", 1, "m", "size", doc="extent L along the axis", rangeable=True),
        Param(
            "segments",
            1,
            "",
            "int",
            default=32,
            doc="convex prisms of the MuJoCo ring",
            bounds=(MIN_SEGMENTS, MAX_SEGMENTS),
        ),
    )
    PACK: ClassVar[tuple[str, ...]] = (
        "center_x",
        "center_y",
        "center_z",
        *(f"rotation_{i}{j}" for i in range(3) for j in range(3)),
        "bore_radius",
        "outer_radius",
        "half_length",
        "mid_radius",
        "segments",
        "sector_step_cos",
        "sector_step_sin",
        "sector_x0",
        "sector_w0",
        "sector_x1",
        "sector_w1",
        "sector_side_x",
        "sector_side_y",
        "sector_side_length",
    )

    center: tuple[float, float, float]
    axis: tuple[float, float, float]
    bore_radius: float
    outer_radius: float
    length: float
    segments: int = 32
    rotation: np.ndarray = field(init=False, repr=False, compare=False)
    if TYPE_CHECKING:  # cached in __post_init__; declared for the type checker only (no fields)
        _c: np.ndarray = field(init=False, repr=False, compare=False)
        _rc: float = field(init=False, repr=False, compare=False)
        _hr: float = field(init=False, repr=False, compare=False)
        _hz: float = field(init=False, repr=False, compare=False)

    #: Semi-transparent colour of the MuJoCo geoms (r, g, b, a).
    RGBA = (0.55, 0.6, 0.75, 0.35)
    #: Spacing [m] of the samples along a capsule segment before the golden-section refinement.
    CAPSULE_SAMPLE_SPACING = 0.002
    #: Bracket width [m] at which the golden-section refinement stops.
    CAPSULE_TOL = 1e-9

    def __post_init__(self):
        cls = "Gantry"
        object.__setattr__(self, "center", check_vec3(cls, "center", self.center, MAX_COORDINATE))
        axis = np.asarray(check_vec3(cls, "axis", self.axis))
        # Scale by the largest component first: |(1e308, 1e308, 0)| overflows, |1e-200 e_x|
        # underflows; the scaled vector's norm lies in [1, sqrt(3)].
        big = float(np.abs(axis).max())
        if not big > 0.0:
            raise ValueError(f"Gantry.axis must be a non-zero vector, got {self.axis!r}")
        z = axis / big
        z = z / float(np.linalg.norm(z))
        object.__setattr__(self, "axis", (float(z[0]), float(z[1]), float(z[2])))
        r_in = check_size(cls, "bore_radius", self.bore_radius)
        r_out = check_size(cls, "outer_radius", self.outer_radius)
        if not r_in < r_out:
            raise ValueError(
                f"Gantry.bore_radius must be below outer_radius, got bore_radius={r_in!r}, "
                f"outer_radius={r_out!r}"
            )
        if not r_out - r_in >= MIN_SIZE * (1.0 - 1e-6):  # slack: 0.5001 - 0.5 < 1e-4
            raise ValueError(
                f"Gantry.outer_radius must exceed Gantry.bore_radius by >= {MIN_SIZE:g} m (the "
                f"wall), got bore_radius={r_in!r}, outer_radius={r_out!r}"
            )
        object.__setattr__(self, "bore_radius", r_in)
        object.__setattr__(self, "outer_radius", r_out)
        object.__setattr__(self, "length", check_size(cls, "length", self.length))
        seg = self.segments
        lo, hi = self.MIN_SEGMENTS, self.MAX_SEGMENTS
        if isinstance(seg, bool) or not isinstance(seg, numbers.Integral) or not lo <= seg <= hi:
            raise ValueError(f"Gantry.segments must be an integer in [{lo}, {hi}], got {seg!r}")
        object.__setattr__(self, "segments", int(seg))

        ref = np.array([0.0, 1.0, 0.0]) if abs(z[0]) > 0.9 else np.array([1.0, 0.0, 0.0])
        x = ref - (ref @ z) * z
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        rot = np.column_stack([x, y, z])
        rot.setflags(write=False)
        object.__setattr__(self, "rotation", rot)
        # Cached constants for the inner loops.
        object.__setattr__(self, "_c", np.asarray(self.center))
        object.__setattr__(self, "_rc", 0.5 * (r_in + r_out))  # rectangle centre in r
        object.__setattr__(self, "_hr", 0.5 * (r_out - r_in))  # rectangle half-width in r
        object.__setattr__(self, "_hz", 0.5 * self.length)  # rectangle half-height in z

    def moved(self, center, quat=None) -> Obstacle:
        """This gantry at ``center`` [m], its other parameters unchanged (:meth:`Obstacle.moved`;
        a gantry path takes no orientation)."""
        if quat is not None:
            raise ValueError("Gantry: a path of a gantry takes no orientation")
        return self._with_center(center)

    def pack(self) -> np.ndarray:
        """The kernels' parameters (slots named in :attr:`PACK`)."""
        v = self.sector_vertices()  # inner(-), inner(+), outer(-), outer(+) at z = -L/2, ...
        x0, w0, x1, w1 = v[1, 0], v[1, 1], v[3, 0], v[3, 1]
        length = math.hypot(x1 - x0, w1 - w0)
        step = 2.0 * math.pi / self.segments
        return np.array(
            [
                *self.center,
                *np.asarray(self.rotation).reshape(9),
                self.bore_radius,
                self.outer_radius,
                0.5 * self.length,
                0.5 * (self.bore_radius + self.outer_radius),
                self.segments,
                math.cos(step),
                math.sin(step),
                x0,
                w0,
                x1,
                w1,
                (x1 - x0) / length,
                (w1 - w0) / length,
                length,
            ],
            dtype=float,
        )

    # ---------------------------------------------------------------- frames and tolerances

    def to_local(self, points: np.ndarray) -> np.ndarray:
        """World points [m] (n, 3) or (3,) -> gantry-frame points of the same shape."""
        p = np.asarray(points, dtype=float)
        return (p - self._c) @ self.rotation

    def from_local(self, points: np.ndarray) -> np.ndarray:
        """Gantry-frame points [m] (n, 3) or (3,) -> world points of the same shape."""
        p = np.asarray(points, dtype=float)
        return p @ self.rotation.T + self._c

    @property
    def quat(self) -> np.ndarray:
        """Unit quaternion (w, x, y, z) of :attr:`rotation` (the MuJoCo body orientation)."""
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, np.ascontiguousarray(self.rotation).reshape(9))
        return q

    @property
    def chord_error_inner(self) -> float:
        """How far [m] the flat inner faces of the MuJoCo prisms reach into the bore."""
        return self.bore_radius * (1.0 - math.cos(math.pi / self.segments))

    @property
    def chord_error_outer(self) -> float:
        """How far [m] the outer edges of the MuJoCo prisms stick out of the outer cylinder."""
        return self.outer_radius * (1.0 / math.cos(math.pi / self.segments) - 1.0)

    @property
    def chord_error(self) -> float:
        """Largest deviation [m] of the MuJoCo ring from the exact solid (it only adds material).

        MuJoCo distances lie in ``[exact - chord_error, exact]``.
        """
        return max(self.chord_error_inner, self.chord_error_outer)

    def sector_vertices(self) -> np.ndarray:
        """The 8 vertices [m] of the MuJoCo prism of sector 0, shape (8, 3), gantry frame.

        Sector 0 spans the angles [-pi/N, pi/N] about local x; sector k is it rotated by
        ``2 pi k / N`` about local z. Order: inner(-), inner(+), outer(-), outer(+) at z = -L/2,
        then the same at z = +L/2.
        """
        h = math.pi / self.segments
        r_o = self.outer_radius / math.cos(h)
        c, s = math.cos(h), math.sin(h)
        ring = [
            (self.bore_radius * c, -self.bore_radius * s),
            (self.bore_radius * c, self.bore_radius * s),
            (r_o * c, -r_o * s),
            (r_o * c, r_o * s),
        ]
        hz = self._hz
        return np.array([(x, y, -hz) for x, y in ring] + [(x, y, hz) for x, y in ring])

    # ---------------------------------------------------------------- analytic geometry

    def _meridian_sd(self, r: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Signed 2-D distance [m] from (r, z) to the rectangle [R, R_out] x [-L/2, L/2]."""
        qr = np.abs(r - self._rc) - self._hr
        qz = np.abs(z) - self._hz
        outside = np.hypot(np.maximum(qr, 0.0), np.maximum(qz, 0.0))
        inside = np.minimum(np.maximum(qr, qz), 0.0)
        return outside + inside

    def _meridian_sd_scalar(self, r: float, z: float) -> float:
        """Scalar (pure-Python, fast for one point) version of :meth:`_meridian_sd`."""
        qr = abs(r - self._rc) - self._hr
        qz = abs(z) - self._hz
        if qr > 0.0 or qz > 0.0:
            return math.hypot(max(qr, 0.0), max(qz, 0.0))
        return max(qr, qz)

    def distance(self, points: np.ndarray) -> np.ndarray | float:
        """Exact signed distance [m] to the gantry surface, negative inside the material.

        Points in the bore or outside the ring are positive. points (n, 3) -> (n,),
        (3,) -> float. Vectorised: transform to the gantry frame, then the 2-D meridian distance.
        """
        p, single = as_points(points)
        q = (p - self._c) @ self.rotation
        d = self._meridian_sd(np.hypot(q[:, 0], q[:, 1]), q[:, 2])
        return float(d[0]) if single else d

    def closest_points(self, points: np.ndarray) -> np.ndarray:
        """Nearest surface points [m], shape (n, 3) (or (3,) for a (3,) input), world frame.

        The 2-D nearest point (r_c, z_c) of the rectangle boundary in the meridian half-plane is
        mapped back along the point's radial direction; on the axis (r == 0) the local +x
        direction is used. For a point inside the material the nearest of the four faces is
        taken (ties: inner wall, outer wall, -z face, +z face).
        """
        p, single = as_points(points)
        q = (p - self._c) @ self.rotation
        r = np.hypot(q[:, 0], q[:, 1])
        z = q[:, 2]
        r_in, r_out, hz = self.bore_radius, self.outer_radius, self._hz
        # Outside (or on the boundary): clamping onto the rectangle gives the nearest point.
        rc = np.clip(r, r_in, r_out)
        zc = np.clip(z, -hz, hz)
        inside = (r > r_in) & (r < r_out) & (np.abs(z) < hz)
        if np.any(inside):
            ri, zi = r[inside], z[inside]
            gaps = np.stack([ri - r_in, r_out - ri, zi + hz, hz - zi], axis=1)
            k = np.argmin(gaps, axis=1)
            rci = np.where(k == 0, r_in, np.where(k == 1, r_out, ri))
            zci = np.where(k == 2, -hz, np.where(k == 3, hz, zi))
            rc[inside] = rci
            zc[inside] = zci
        on_axis = r == 0.0
        safe_r = np.where(on_axis, 1.0, r)
        ux = np.where(on_axis, 1.0, q[:, 0] / safe_r)
        uy = np.where(on_axis, 0.0, q[:, 1] / safe_r)
        local = np.column_stack([rc * ux, rc * uy, zc])
        out = local @ self.rotation.T + self._c
        return out[0] if single else out

    def normals(self, points: np.ndarray) -> np.ndarray:
        """Unit gradient of :meth:`distance`, shape (n, 3): the direction away from the gantry.

        The gradient of the 2-D rectangle distance in the meridian half-plane, mapped back along
        the point's radial direction (local +x on the axis). Outside the rectangle it points from
        the nearest boundary point to the point; inside the material, toward the nearest face.
        """
        q = (np.asarray(points, dtype=float).reshape(-1, 3) - self._c) @ self.rotation
        r = np.sqrt(q[:, 0] ** 2 + q[:, 1] ** 2)
        z = q[:, 2]
        sr = np.where(r >= self._rc, 1.0, -1.0)
        sz = np.where(z >= 0.0, 1.0, -1.0)
        qr = np.abs(r - self._rc) - self._hr
        qz = np.abs(z) - self._hz
        gr = np.maximum(qr, 0.0)
        gz = np.maximum(qz, 0.0)
        inside = (qr <= 0.0) & (qz <= 0.0)
        gr = np.where(inside, (qr >= qz).astype(float), gr)
        gz = np.where(inside, (qr < qz).astype(float), gz)
        n = np.sqrt(gr * gr + gz * gz)
        gr, gz = sr * gr / n, sz * gz / n
        safe_r = np.where(r > 0.0, r, 1.0)
        ux = np.where(r > 0.0, q[:, 0] / safe_r, 1.0)
        uy = np.where(r > 0.0, q[:, 1] / safe_r, 0.0)
        local = np.column_stack([gr * ux, gr * uy, gz])
        return local @ self.rotation.T

    def capsule_distance(self, p0, p1, radius: float) -> float:
        """Signed distance [m] from the capsule (segment p0-p1, radius) to the gantry surface.

        ``min_t distance(p0 + t (p1 - p0)) - radius`` over t in [0, 1], computed as:

        1. dense vectorised sampling of the segment, spacing <= :attr:`CAPSULE_SAMPLE_SPACING`
           (at least 17 and at most 2049 samples);
        2. golden-section minimisation (no scipy) of the scalar distance on the bracket of the
           two sample intervals around the best sample until the bracket is shorter than
           :attr:`CAPSULE_TOL` = 1e-9 m; if the samples within one spacing of the best are not
           one contiguous run (a second basin), also around up to 3 other local sample minima.

        The result is a value of the distance actually attained on the segment, so it never
        under-estimates the clearance; since the distance is 1-Lipschitz it exceeds the true
        minimum by at most half a sample spacing (1 mm) even if a basin were missed, and by
        <= 1e-9 m when the minimum's bracket is unimodal (the usual case).
        """
        a, b, rad = check_capsule(p0, p1, radius)
        rot = self.rotation
        la = (a - self._c) @ rot
        ld = (b - a) @ rot
        x0, y0, z0 = float(la[0]), float(la[1]), float(la[2])
        dx, dy, dz = float(ld[0]), float(ld[1]), float(ld[2])
        seg_len = math.sqrt(dx * dx + dy * dy + dz * dz)
        sd = self._meridian_sd_scalar
        if seg_len == 0.0:
            return sd(math.hypot(x0, y0), z0) - rad

        n = int(min(2049, max(17, math.ceil(seg_len / self.CAPSULE_SAMPLE_SPACING) + 1)))
        t = _unit_grid(n)
        f = self._meridian_sd(np.hypot(x0 + t * dx, y0 + t * dy), z0 + t * dz)
        i_best = int(np.argmin(f))
        f_best = float(f[i_best])
        spacing = seg_len / (n - 1)

        # Samples within one spacing of the best. A contiguous run is one basin: refine around
        # the best only. Otherwise also refine the best local sample minima of the other runs.
        near = np.flatnonzero(f < f_best + spacing)
        cand = [i_best]
        if near[-1] - near[0] + 1 != near.size:
            left = np.concatenate(([np.inf], f[:-1]))[near]
            right = np.concatenate((f[1:], [np.inf]))[near]
            fn = f[near]
            minima = near[(fn < left) & (fn <= right)]
            minima = minima[np.argsort(f[minima])]
            cand += [int(i) for i in minima if i != i_best][:3]

        rc, hr, hz = self._rc, self._hr, self._hz
        sqrt, hypot = math.sqrt, math.hypot

        def fun(s: float) -> float:  # inlined _meridian_sd_scalar along the segment
            x = x0 + s * dx
            y = y0 + s * dy
            qr = abs(sqrt(x * x + y * y) - rc) - hr
            qz = abs(z0 + s * dz) - hz
            if qr > 0.0 or qz > 0.0:
                return hypot(qr if qr > 0.0 else 0.0, qz if qz > 0.0 else 0.0)
            return qr if qr > qz else qz

        tol = self.CAPSULE_TOL / seg_len  # bracket tolerance in t
        best = f_best
        for i in cand:
            lo = t[max(i - 1, 0)]
            hi = t[min(i + 1, n - 1)]
            best = min(best, _golden_min(fun, float(lo), float(hi), tol))
        return best - rad

    # ---------------------------------------------------------------- MuJoCo geometry

    def add_to_spec(self, spec: mujoco.MjSpec, name: str) -> None:
        """Add a static body ``name`` (at :attr:`center`, local z along :attr:`axis`).

        It holds ``segments`` mesh geoms ``f"{name}_seg{k:02d}"``, all instances of one convex
        8-vertex sector mesh ``f"{name}_sector"`` rotated by ``2 pi k / N`` about the axis, with
        contype=2, conaffinity=1, group 1 and a semi-transparent rgba (:attr:`RGBA`). The body is
        static (no joint), so its inertia is irrelevant; it is given explicitly because MuJoCo
        cannot infer one from the sector meshes of a very small ring (0.1 mm).
        """
        mesh_name = f"{name}_sector"
        spec.add_mesh(name=mesh_name, uservert=self.sector_vertices().reshape(-1).tolist())
        body = spec.worldbody.add_body(name=name, pos=list(self.center), quat=self.quat.tolist())
        body.explicitinertial = True
        body.mass = 1.0
        body.inertia = [1.0, 1.0, 1.0]
        n = self.segments
        for k in range(n):
            ang = 2.0 * math.pi * k / n
            body.add_geom(
                name=f"{name}_seg{k:02d}",
                type=mujoco.mjtGeom.mjGEOM_MESH,
                meshname=mesh_name,
                quat=[math.cos(0.5 * ang), 0.0, 0.0, math.sin(0.5 * ang)],
                contype=OBSTACLE_CONTYPE,
                conaffinity=OBSTACLE_CONAFFINITY,
                group=OBSTACLE_GROUP,
                rgba=list(self.RGBA),
            )


@functools.lru_cache(maxsize=64)
def _unit_grid(n: int) -> np.ndarray:
    """``np.linspace(0, 1, n)``, cached and read-only."""
    t = np.linspace(0.0, 1.0, n)
    t.setflags(write=False)
    return t
