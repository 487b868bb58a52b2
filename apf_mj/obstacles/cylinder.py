"""A solid cylinder, capped and of any orientation: a can, a post, a bottle (MotionBenchMaker's
scenes are boxes and cylinders).

Geometry. In the cylinder frame (origin at :attr:`Cylinder.center`, axes the columns of
:attr:`Cylinder.rotation`, the axis along local z, as MuJoCo's cylinder geom and MoveIt's
``CYLINDER`` primitive) the solid is ``sqrt(x^2 + y^2) <= r, |z| <= h`` with ``h = length / 2``.
With ``a = (rho - r, |z| - h)`` the exact signed distance is ``|max(a, 0)| + min(max(a), 0)``:
outside, the Euclidean distance to the cylinder; inside, minus the distance to the nearest face
(the side or a cap).

Orientation: ``euler_zyx`` = (yaw, pitch, roll) [rad], R = Rz(yaw) Ry(pitch) Rx(roll) (the
project's convention, :mod:`apf_mj.rotations`), or ``quat`` = (w, x, y, z), not both; neither:
the axis along world z.

The signed distance of a convex solid is convex, so along a capsule's segment it is convex too:
a golden-section search on the whole segment finds its exact minimum (to 1e-9 m), in Python
(:meth:`Cylinder.capsule_distance`) and in the compiled kernel alike.

MuJoCo geometry: one ``cylinder`` geom (radius, half length) in a static body at the centre,
rotated; MuJoCo's cylinder is exact, so its distances agree with the analytic ones (to MuJoCo's
convex-collision tolerance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar

import mujoco
import numpy as np

from .base import (
    MAX_COORDINATE,
    OBSTACLE_CONAFFINITY,
    OBSTACLE_CONTYPE,
    OBSTACLE_GROUP,
    Obstacle,
    Param,
    as_points,
    check_capsule,
    check_size,
    check_vec3,
    golden_min,
    kernel,
    local_coordinates,
    orientation_params,
    set_orientation,
    to_world,
)

__all__ = ["Cylinder", "capsule_clearance", "distance", "normal"]

_INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0
#: [m] the bracket along a capsule's segment at which the golden-section searches stop.
_TOL = 1e-9


# ---------------------------------------------------------------------------------------------
# Compiled kernels on Cylinder.pack(): PACK = centre (3), the rotation R row-major (9; its
# columns are the cylinder's axes in the world), the radius, the half length.
@kernel
def _local_distance(r, h, lx, ly, lz):
    rho = math.sqrt(lx * lx + ly * ly)
    ar, az = rho - r, abs(lz) - h
    orr, oz = max(ar, 0.0), max(az, 0.0)
    return math.sqrt(orr * orr + oz * oz) + min(max(ar, az), 0.0)


@kernel
def distance(prm, x, y, z):
    """Exact signed distance [m] to the cylinder surface, negative inside (Cylinder.distance)."""
    lx, ly, lz = local_coordinates(prm, x, y, z)
    return _local_distance(prm[12], prm[13], lx, ly, lz)


@kernel
def normal(prm, x, y, z, out):
    """Outward unit gradient of :func:`distance` into out (3,) (Cylinder.normals): outside, from
    the nearest cylinder point toward the point; inside (and on the surface), the nearest face's
    outward normal (ties: the side; on the axis the radial direction is local +x; at z = 0 the
    + cap)."""
    r, h = prm[12], prm[13]
    lx, ly, lz = local_coordinates(prm, x, y, z)
    rho = math.sqrt(lx * lx + ly * ly)
    ux, uy = (lx / rho, ly / rho) if rho > 0.0 else (1.0, 0.0)
    sz = 1.0 if lz >= 0.0 else -1.0
    ar, az = rho - r, abs(lz) - h
    if ar > 0.0 or az > 0.0:
        orr, oz = max(ar, 0.0), max(az, 0.0)
        n = math.sqrt(orr * orr + oz * oz)
        gx, gy, gz = ux * orr / n, uy * orr / n, sz * oz / n
    elif ar >= az:
        gx, gy, gz = ux, uy, 0.0
    else:
        gx, gy, gz = 0.0, 0.0, sz
    to_world(prm, gx, gy, gz, out)


@kernel
def capsule_clearance(prm, ax, ay, az, bx, by, bz, radius, cull):
    """Exact clearance [m] of the capsule (axis a-b, ``radius``) to the cylinder (MuJoCo's
    cylinder geom is the exact one): the least signed distance along the axis (convex: a
    golden-section search to 1e-9 m), minus the radius. ``cull`` is not used (the search is
    exact at every clearance)."""
    r, h = prm[12], prm[13]
    lax, lay, laz = local_coordinates(prm, ax, ay, az)
    lbx, lby, lbz = local_coordinates(prm, bx, by, bz)
    dx, dy, dz = lbx - lax, lby - lay, lbz - laz
    length = math.sqrt(dx * dx + dy * dy + dz * dz)
    f_lo = _local_distance(r, h, lax, lay, laz)
    f_hi = _local_distance(r, h, lbx, lby, lbz)
    best = min(f_lo, f_hi)
    if length == 0.0:
        return best - radius
    tol = _TOL / length
    lo, hi = 0.0, 1.0
    c = hi - _INV_PHI * (hi - lo)
    d = lo + _INV_PHI * (hi - lo)
    fc = _local_distance(r, h, lax + c * dx, lay + c * dy, laz + c * dz)
    fd = _local_distance(r, h, lax + d * dx, lay + d * dy, laz + d * dz)
    while hi - lo > tol:
        if fc <= fd:
            hi, d, fd = d, c, fc
            c = hi - _INV_PHI * (hi - lo)
            fc = _local_distance(r, h, lax + c * dx, lay + c * dy, laz + c * dz)
        else:
            lo, c, fc = c, d, fd
            d = lo + _INV_PHI * (hi - lo)
            fd = _local_distance(r, h, lax + d * dx, lay + d * dy, laz + d * dz)
    return min(best, fc, fd) - radius


@dataclass(frozen=True)
class Cylinder(Obstacle):
    """A solid capped cylinder.

    Attributes:
        center: the centre [m] (the middle of the axis), world frame, each coordinate within
            +-MAX_COORDINATE = 100 m.
        radius: [m], in [MIN_SIZE, MAX_SIZE] = [1e-4, 100].
        length: the full length along the axis [m], in [MIN_SIZE, MAX_SIZE].
        euler_zyx: orientation (yaw, pitch, roll) [rad], each within +-4 pi, or None.
        quat: orientation (w, x, y, z), not zero (stored normalised), or None; not together with
            ``euler_zyx``. Neither: the axis along world z.
        rotation: derived, shape (3, 3), columns = the cylinder's axes in the world (the third
            is its axis; read-only).

    Raises:
        ValueError: on a bad field; the message names it (e.g. ``Cylinder.radius``).
    """

    DISTANCE_KERNEL: ClassVar = staticmethod(distance)
    NORMAL_KERNEL: ClassVar = staticmethod(normal)
    CAPSULE_KERNEL: ClassVar = staticmethod(capsule_clearance)
    KIND: ClassVar[str] = "cylinder"
    PARAMS: ClassVar[tuple[Param, ...]] = (
        Param("center", 3, "m", "position", doc="centre (the middle of the axis)", rangeable=True),
        Param("radius", 1, "m", "size", doc="radius", rangeable=True),
        Param("length", 1, "m", "size", doc="full length along the axis (local z)", rangeable=True),
        *orientation_params("the axis along world z"),
    )
    PACK: ClassVar[tuple[str, ...]] = (
        "center_x",
        "center_y",
        "center_z",
        *(f"rotation_{i}{j}" for i in range(3) for j in range(3)),
        "radius",
        "half_length",
    )
    #: A sweep may place the centre between the start flange and the goal.
    SWEEP_BETWEEN: ClassVar[str | None] = "center"

    center: tuple[float, float, float]
    radius: float
    length: float
    euler_zyx: tuple[float, float, float] | None = None
    quat: tuple[float, float, float, float] | None = None
    rotation: np.ndarray = field(init=False, repr=False, compare=False)
    if TYPE_CHECKING:  # cached in __post_init__; declared for the type checker only (no fields)
        _c: np.ndarray = field(init=False, repr=False, compare=False)

    #: Opaque colour of the MuJoCo geom (r, g, b, a): a steel grey-blue (red is for contacts).
    RGBA = (0.45, 0.55, 0.7, 1.0)
    #: Bracket width [m] at which the golden-section search along a capsule stops.
    CAPSULE_TOL = _TOL

    def __post_init__(self):
        cls = "Cylinder"
        object.__setattr__(self, "center", check_vec3(cls, "center", self.center, MAX_COORDINATE))
        object.__setattr__(self, "radius", check_size(cls, "radius", self.radius))
        object.__setattr__(self, "length", check_size(cls, "length", self.length))
        set_orientation(self, cls)
        object.__setattr__(self, "_c", np.asarray(self.center))

    @property
    def half_length(self) -> float:
        return 0.5 * self.length

    @property
    def axis(self) -> np.ndarray:
        """The unit axis in the world (the third column of :attr:`rotation`)."""
        return np.asarray(self.rotation[:, 2])

    def moved(self, center, quat=None) -> Obstacle:
        """This cylinder at ``center`` [m], turned to ``quat`` when given (validated then)
        (:meth:`Obstacle.moved`)."""
        if quat is not None:
            return super().moved(center, quat)
        return self._with_center(center)

    def pack(self) -> np.ndarray:
        """The kernels' parameters (slots named in :attr:`PACK`)."""
        return np.array(
            [*self.center, *np.asarray(self.rotation).reshape(9), self.radius, self.half_length],
            dtype=float,
        )

    # ---------------------------------------------------------------- frames

    def to_local(self, points: np.ndarray) -> np.ndarray:
        """World points [m] (n, 3) -> cylinder-frame points (n, 3)."""
        return (np.asarray(points, dtype=float).reshape(-1, 3) - self._c) @ self.rotation

    def from_local(self, points: np.ndarray) -> np.ndarray:
        """Cylinder-frame points [m] (n, 3) or (3,) -> world points of the same shape."""
        return np.asarray(points, dtype=float) @ self.rotation.T + self._c

    def body_quat(self) -> np.ndarray:
        """Unit quaternion (w, x, y, z) of :attr:`rotation` (the MuJoCo body orientation)."""
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, np.ascontiguousarray(self.rotation).reshape(9))
        return q

    # ---------------------------------------------------------------- analytic geometry

    def _parts(self, q: np.ndarray):
        rho = np.hypot(q[:, 0], q[:, 1])
        return rho, rho - self.radius, np.abs(q[:, 2]) - self.half_length

    def distance(self, points: np.ndarray) -> np.ndarray | float:
        """Exact signed distance [m]: points (n, 3) -> (n,), (3,) -> float."""
        p, single = as_points(points)
        _, ar, az = self._parts(self.to_local(p))
        d = np.hypot(np.maximum(ar, 0.0), np.maximum(az, 0.0)) + np.minimum(np.maximum(ar, az), 0.0)
        return float(d[0]) if single else d

    def _radial(self, q: np.ndarray, rho: np.ndarray) -> np.ndarray:
        """The unit radial direction (x, y) of local points (on the axis: +x)."""
        u = np.zeros((len(q), 2))
        u[:, 0] = 1.0
        off = rho > 0.0
        u[off] = q[off, :2] / rho[off, None]
        return u

    def closest_points(self, points: np.ndarray) -> np.ndarray:
        """Nearest surface points [m], shape (n, 3) (or (3,)), world frame.

        Outside (or on the surface): the point clamped onto the cylinder. Inside: the point moved
        onto the nearest face (ties: the side; on the axis toward local +x).
        """
        p, single = as_points(points)
        q = self.to_local(p)
        rho, ar, az = self._parts(q)
        u = self._radial(q, rho)
        local = q.copy()
        local[:, :2] = u * np.minimum(rho, self.radius)[:, None]
        local[:, 2] = np.clip(q[:, 2], -self.half_length, self.half_length)
        inside = (ar < 0.0) & (az < 0.0)
        side = inside & (ar >= az)
        cap = inside & ~side
        local[side, :2] = u[side] * self.radius
        local[cap, 2] = np.where(q[cap, 2] >= 0.0, self.half_length, -self.half_length)
        out = self.from_local(local)
        return out[0] if single else out

    def normals(self, points: np.ndarray) -> np.ndarray:
        """Unit gradient of :meth:`distance`, shape (n, 3) (as the kernel)."""
        q = self.to_local(points)
        rho, ar, az = self._parts(q)
        u = self._radial(q, rho)
        sz = np.where(q[:, 2] >= 0.0, 1.0, -1.0)
        orr, oz = np.maximum(ar, 0.0), np.maximum(az, 0.0)
        n = np.hypot(orr, oz)
        g = np.zeros_like(q)
        outside = n > 0.0
        g[outside, :2] = u[outside] * (orr[outside] / n[outside])[:, None]
        g[outside, 2] = sz[outside] * oz[outside] / n[outside]
        side = ~outside & (ar >= az)
        cap = ~outside & ~side
        g[side, :2] = u[side]
        g[cap, 2] = sz[cap]
        return g @ self.rotation.T

    def capsule_distance(self, p0, p1, radius: float) -> float:
        """Exact signed distance [m] from the capsule (segment p0-p1, radius) to the cylinder
        surface: the cylinder's signed distance is convex, so a golden-section search along the
        segment converges to its minimum (to :attr:`CAPSULE_TOL` = 1e-9 m)."""
        a, b, rad = check_capsule(p0, p1, radius)
        la = self.to_local(a)[0]
        ld = self.to_local(b)[0] - la
        r, h = self.radius, self.half_length

        def fun(s: float) -> float:
            x, y, z = la + s * ld
            ar, az = math.hypot(x, y) - r, abs(z) - h
            return math.hypot(max(ar, 0.0), max(az, 0.0)) + min(max(ar, az), 0.0)

        seg_len = float(np.linalg.norm(ld))
        if seg_len == 0.0:
            return fun(0.0) - rad
        return golden_min(fun, 0.0, 1.0, self.CAPSULE_TOL / seg_len) - rad

    # ---------------------------------------------------------------- MuJoCo geometry

    def add_to_spec(self, spec: mujoco.MjSpec, name: str) -> None:
        """Add a static body ``name`` at the centre, rotated, with one cylinder geom ``name``
        (radius, half length), the obstacles' contact bits, group 1 and an opaque rgba."""
        body = spec.worldbody.add_body(
            name=name, pos=list(self.center), quat=self.body_quat().tolist()
        )
        body.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[self.radius, self.half_length, 0.0],
            contype=OBSTACLE_CONTYPE,
            conaffinity=OBSTACLE_CONAFFINITY,
            group=OBSTACLE_GROUP,
            rgba=list(self.RGBA),
        )
