"""A solid box (cuboid), axis-aligned or rotated: a table, a cabinet, a machine housing.

Geometry. In the box frame (origin at :attr:`Box.center`, axes the columns of
:attr:`Box.rotation`) the solid is ``|x| <= hx, |y| <= hy, |z| <= hz`` with ``h = size / 2``. With
``a = |local| - h`` (per axis) the exact signed distance is ``|max(a, 0)| + min(max(a), 0)``:
outside, the Euclidean distance to the box; inside, minus the distance to the nearest face.

Orientation: ``euler_zyx`` = (yaw, pitch, roll) [rad], R = Rz(yaw) Ry(pitch) Rx(roll) (the
project's convention, :mod:`apf_mj.rotations`), or ``quat`` = (w, x, y, z), not both; neither:
axis-aligned.

The signed distance of a convex solid is a convex function, so along a capsule's segment it is
convex too: a golden-section search on the whole segment finds its exact minimum (to 1e-9 m).

MuJoCo geometry: one ``box`` geom (half sizes) in a static body at the centre, rotated; MuJoCo's
box is exact, so its distances agree with the analytic ones.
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
    check_sizes,
    check_vec3,
    golden_min,
    kernel,
    local_coordinates,
    orientation_params,
    set_orientation,
    to_world,
)
from .convex import prism_side, segment_prism

__all__ = ["Box", "capsule_clearance", "distance", "normal"]


# ---------------------------------------------------------------------------------------------
# Compiled kernels on Box.pack(): PACK = centre (3), the rotation R row-major (9; its columns are
# the box's axes in the world), the half sizes (3).
@kernel
def distance(prm, x, y, z):
    """Exact signed distance [m] to the box surface, negative inside (Box.distance)."""
    hx, hy, hz = prm[12], prm[13], prm[14]
    lx, ly, lz = local_coordinates(prm, x, y, z)
    ax, ay, az = abs(lx) - hx, abs(ly) - hy, abs(lz) - hz
    ox, oy, oz = max(ax, 0.0), max(ay, 0.0), max(az, 0.0)
    outside = math.sqrt(ox * ox + oy * oy + oz * oz)
    inside = min(max(ax, max(ay, az)), 0.0)
    return outside + inside


@kernel
def normal(prm, x, y, z, out):
    """Outward unit gradient of :func:`distance` into out (3,) (Box.normals): outside, from the
    nearest box point toward the point; inside (and on the surface), the nearest face's outward
    normal (ties: x, then y, then z; at a zero coordinate the + face)."""
    hx, hy, hz = prm[12], prm[13], prm[14]
    lx, ly, lz = local_coordinates(prm, x, y, z)
    sx = 1.0 if lx >= 0.0 else -1.0
    sy = 1.0 if ly >= 0.0 else -1.0
    sz = 1.0 if lz >= 0.0 else -1.0
    ax, ay, az = abs(lx) - hx, abs(ly) - hy, abs(lz) - hz
    if ax > 0.0 or ay > 0.0 or az > 0.0:
        ox, oy, oz = max(ax, 0.0), max(ay, 0.0), max(az, 0.0)
        n = math.sqrt(ox * ox + oy * oy + oz * oz)
        gx, gy, gz = sx * ox / n, sy * oy / n, sz * oz / n
    elif ax >= ay and ax >= az:
        gx, gy, gz = sx, 0.0, 0.0
    elif ay >= az:
        gx, gy, gz = 0.0, sy, 0.0
    else:
        gx, gy, gz = 0.0, 0.0, sz
    to_world(prm, gx, gy, gz, out)


@kernel
def capsule_clearance(prm, ax, ay, az, bx, by, bz, radius, cull):
    """Exact clearance [m] of the capsule (axis a-b, ``radius``) to the box (MuJoCo's box geom is
    the exact one): the axis in the box frame against the box as a prism
    (:func:`~apf_mj.obstacles.convex.segment_prism`), minus the radius."""
    hx, hy, hz = prm[12], prm[13], prm[14]
    lax, lay, laz = local_coordinates(prm, ax, ay, az)
    lbx, lby, lbz = local_coordinates(prm, bx, by, bz)
    ex, ey, length = prism_side(-hx, hy, hx, hy)
    d = segment_prism(lax, lay, laz, lbx, lby, lbz, -hx, hy, hx, hy, hz, ex, ey, length)
    return d - radius


@dataclass(frozen=True)
class Box(Obstacle):
    """A solid box.

    Attributes:
        center: the centre [m], world frame, each coordinate within +-MAX_COORDINATE = 100 m.
        size: the full edge lengths [m] along the box's local x, y, z, each in
            [MIN_SIZE, MAX_SIZE] = [1e-4, 100].
        euler_zyx: orientation (yaw, pitch, roll) [rad], each within +-4 pi, or None.
        quat: orientation (w, x, y, z), not zero (stored normalised), or None; not together with
            ``euler_zyx``. Neither: axis-aligned.
        rotation: derived, shape (3, 3), columns = the box's axes in the world (read-only).

    Raises:
        ValueError: on a bad field; the message names it (e.g. ``Box.size``).
    """

    # Compiled kernels (module functions above; set before the methods of the same name).
    DISTANCE_KERNEL: ClassVar = staticmethod(distance)
    NORMAL_KERNEL: ClassVar = staticmethod(normal)
    CAPSULE_KERNEL: ClassVar = staticmethod(capsule_clearance)
    KIND: ClassVar[str] = "box"
    PARAMS: ClassVar[tuple[Param, ...]] = (
        Param("center", 3, "m", "position", doc="centre", rangeable=True),
        Param("size", 3, "m", "size", doc="full edge lengths along local x, y, z", rangeable=True),
        *orientation_params("axis-aligned"),
    )
    PACK: ClassVar[tuple[str, ...]] = (
        "center_x",
        "center_y",
        "center_z",
        *(f"rotation_{i}{j}" for i in range(3) for j in range(3)),
        "half_x",
        "half_y",
        "half_z",
    )

    center: tuple[float, float, float]
    size: tuple[float, float, float]
    euler_zyx: tuple[float, float, float] | None = None
    quat: tuple[float, float, float, float] | None = None
    rotation: np.ndarray = field(init=False, repr=False, compare=False)
    if TYPE_CHECKING:  # cached in __post_init__; declared for the type checker only (no fields)
        _c: np.ndarray = field(init=False, repr=False, compare=False)
        _h: np.ndarray = field(init=False, repr=False, compare=False)

    #: Opaque colour of the MuJoCo geom (r, g, b, a): wood; red is kept for contacts in videos.
    RGBA = (0.7, 0.55, 0.38, 1.0)
    #: Bracket width [m] at which the golden-section search along a capsule stops.
    CAPSULE_TOL = 1e-9

    def __post_init__(self):
        cls = "Box"
        object.__setattr__(self, "center", check_vec3(cls, "center", self.center, MAX_COORDINATE))
        object.__setattr__(self, "size", check_sizes(cls, "size", self.size))
        set_orientation(self, cls)
        object.__setattr__(self, "_c", np.asarray(self.center))
        object.__setattr__(self, "_h", 0.5 * np.asarray(self.size))

    def moved(self, center, quat=None) -> Obstacle:
        """This box at ``center`` [m], turned to ``quat`` when given (validated then), its size
        unchanged (:meth:`Obstacle.moved`)."""
        if quat is not None:
            return super().moved(center, quat)
        return self._with_center(center)

    def pack(self) -> np.ndarray:
        """The kernels' parameters (slots named in :attr:`PACK`)."""
        return np.array(
            [*self.center, *np.asarray(self.rotation).reshape(9), *self._h], dtype=float
        )

    # ---------------------------------------------------------------- frames

    def to_local(self, points: np.ndarray) -> np.ndarray:
        """World points [m] (n, 3) -> box-frame points (n, 3), the kernels' arithmetic."""
        d = np.asarray(points, dtype=float).reshape(-1, 3) - self._c
        r = self.rotation
        dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
        return np.column_stack(
            [
                r[0, 0] * dx + r[1, 0] * dy + r[2, 0] * dz,
                r[0, 1] * dx + r[1, 1] * dy + r[2, 1] * dz,
                r[0, 2] * dx + r[1, 2] * dy + r[2, 2] * dz,
            ]
        )

    def from_local(self, points: np.ndarray) -> np.ndarray:
        """Box-frame points [m] (n, 3) or (3,) -> world points of the same shape."""
        return np.asarray(points, dtype=float) @ self.rotation.T + self._c

    def body_quat(self) -> np.ndarray:
        """Unit quaternion (w, x, y, z) of :attr:`rotation` (the MuJoCo body orientation)."""
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, np.ascontiguousarray(self.rotation).reshape(9))
        return q

    # ---------------------------------------------------------------- analytic geometry

    def distance(self, points: np.ndarray) -> np.ndarray | float:
        """Exact signed distance [m]: points (n, 3) -> (n,), (3,) -> float."""
        p, single = as_points(points)
        a = np.abs(self.to_local(p)) - self._h
        o = np.maximum(a, 0.0)
        outside = np.sqrt(o[:, 0] * o[:, 0] + o[:, 1] * o[:, 1] + o[:, 2] * o[:, 2])
        inside = np.minimum(np.maximum(a[:, 0], np.maximum(a[:, 1], a[:, 2])), 0.0)
        d = outside + inside
        return float(d[0]) if single else d

    def closest_points(self, points: np.ndarray) -> np.ndarray:
        """Nearest surface points [m], shape (n, 3) (or (3,)), world frame.

        Outside (or on the surface): the point clamped onto the box. Inside: the point moved onto
        the nearest face (ties: x, then y, then z; at a zero coordinate the + face).
        """
        p, single = as_points(points)
        q = self.to_local(p)
        h = self._h
        a = np.abs(q) - h
        local = np.clip(q, -h, h)
        inside = np.all(a < 0.0, axis=1)
        if np.any(inside):
            rows = np.flatnonzero(inside)
            k = np.argmax(a[inside], axis=1)
            local[rows, k] = np.where(q[rows, k] >= 0.0, h[k], -h[k])
        out = self.from_local(local)
        return out[0] if single else out

    def normals(self, points: np.ndarray) -> np.ndarray:
        """Unit gradient of :meth:`distance`, shape (n, 3): outside, from the nearest box point
        toward the point; inside, the nearest face's outward normal (as the kernel)."""
        q = self.to_local(points)
        s = np.where(q >= 0.0, 1.0, -1.0)
        a = np.abs(q) - self._h
        o = np.maximum(a, 0.0)
        n = np.sqrt(o[:, 0] * o[:, 0] + o[:, 1] * o[:, 1] + o[:, 2] * o[:, 2])
        outside = n > 0.0
        g = np.zeros_like(q)
        g[outside] = s[outside] * o[outside] / n[outside, None]
        rows = np.flatnonzero(~outside)
        k = np.argmax(a[rows], axis=1)
        g[rows, k] = s[rows, k]
        r = self.rotation
        gx, gy, gz = g[:, 0], g[:, 1], g[:, 2]
        return np.column_stack(
            [
                r[0, 0] * gx + r[0, 1] * gy + r[0, 2] * gz,
                r[1, 0] * gx + r[1, 1] * gy + r[1, 2] * gz,
                r[2, 0] * gx + r[2, 1] * gy + r[2, 2] * gz,
            ]
        )

    def capsule_distance(self, p0, p1, radius: float) -> float:
        """Exact signed distance [m] from the capsule (segment p0-p1, radius) to the box surface.

        The box's signed distance is convex, so along the segment it is a convex function of
        the segment parameter: a golden-section search on [0, 1] (both ends evaluated) converges
        to its minimum, to :attr:`CAPSULE_TOL` = 1e-9 m along the segment.
        """
        a, b, rad = check_capsule(p0, p1, radius)
        la = self.to_local(a)[0]
        ld = self.to_local(b)[0] - la
        x0, y0, z0 = float(la[0]), float(la[1]), float(la[2])
        dx, dy, dz = float(ld[0]), float(ld[1]), float(ld[2])
        hx, hy, hz = (float(v) for v in self._h)
        sqrt = math.sqrt

        def fun(s: float) -> float:  # the signed distance at a + s (b - a), box frame
            ax = abs(x0 + s * dx) - hx
            ay = abs(y0 + s * dy) - hy
            az = abs(z0 + s * dz) - hz
            if ax > 0.0 or ay > 0.0 or az > 0.0:
                ox = ax if ax > 0.0 else 0.0
                oy = ay if ay > 0.0 else 0.0
                oz = az if az > 0.0 else 0.0
                return sqrt(ox * ox + oy * oy + oz * oz)
            return max(ax, ay, az)

        seg_len = float(np.linalg.norm(b - a))
        if seg_len == 0.0:
            return fun(0.0) - rad
        return golden_min(fun, 0.0, 1.0, self.CAPSULE_TOL / seg_len) - rad

    # ---------------------------------------------------------------- MuJoCo geometry

    def add_to_spec(self, spec: mujoco.MjSpec, name: str) -> None:
        """Add a static body ``name`` at the centre, rotated, with one box geom ``name`` (half
        sizes), contype=2, conaffinity=1, group 1 and an opaque rgba (:attr:`RGBA`)."""
        body = spec.worldbody.add_body(
            name=name, pos=list(self.center), quat=self.body_quat().tolist()
        )
        body.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[float(v) for v in self._h],
            contype=OBSTACLE_CONTYPE,
            conaffinity=OBSTACLE_CONAFFINITY,
            group=OBSTACLE_GROUP,
            rgba=list(self.RGBA),
        )
