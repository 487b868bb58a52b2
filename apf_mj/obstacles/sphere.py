"""A solid sphere obstacle (the paper's first experiment)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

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
    kernel,
)
from .convex import segment_point_distance

__all__ = ["Sphere", "capsule_clearance", "distance", "normal"]


# Compiled kernels on Sphere.pack(): PACK = centre (3), radius.
@kernel
def distance(prm, x, y, z):
    """Signed distance [m] ``|p - c| - r`` (Sphere.distance)."""
    cx, cy, cz, r = prm[0], prm[1], prm[2], prm[3]
    dx, dy, dz = x - cx, y - cy, z - cz
    return math.sqrt(dx * dx + dy * dy + dz * dz) - r


@kernel
def normal(prm, x, y, z, out):
    """The unit vector from the centre toward the point into out (3,); +x at the centre."""
    cx, cy, cz = prm[0], prm[1], prm[2]
    dx, dy, dz = x - cx, y - cy, z - cz
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    if n > 0.0:
        out[0], out[1], out[2] = dx / n, dy / n, dz / n
    else:
        out[0], out[1], out[2] = 1.0, 0.0, 0.0


@kernel
def capsule_clearance(prm, ax, ay, az, bx, by, bz, radius, cull):
    """Exact clearance [m] of the capsule (axis a-b, ``radius``) to the sphere (MuJoCo's sphere
    geom is the exact one): the centre's distance to the axis minus both radii."""
    return segment_point_distance(ax, ay, az, bx, by, bz, prm[0], prm[1], prm[2]) - prm[3] - radius


@dataclass(frozen=True)
class Sphere(Obstacle):
    """A solid sphere.

    Attributes:
        center: the centre, three finite numbers [m], world frame (stored as a tuple of floats),
            each within +-MAX_COORDINATE = 100 m.
        radius: the radius [m], in [MIN_SIZE, MAX_SIZE] = [1e-4, 100].

    Raises:
        ValueError: on a non-finite or out-of-bounds centre or radius; the message names the
            field (``Sphere.center`` / ``Sphere.radius``).
    """

    # Compiled kernels (module functions above; set before the methods of the same name).
    DISTANCE_KERNEL: ClassVar = staticmethod(distance)
    NORMAL_KERNEL: ClassVar = staticmethod(normal)
    CAPSULE_KERNEL: ClassVar = staticmethod(capsule_clearance)
    KIND: ClassVar[str] = "sphere"
    PARAMS: ClassVar[tuple[Param, ...]] = (
        Param("center", 3, "m", "position", doc="centre", rangeable=True),
        Param("radius", 1, "m", "size", doc="radius", rangeable=True),
    )
    PACK: ClassVar[tuple[str, ...]] = ("center_x", "center_y", "center_z", "radius")
    #: A sweep may place the centre between the start flange and the goal (``between_low``,
    #: ``between_high``: the fraction of the way; ``offset``: a uniform cube half-width [m]).
    SWEEP_BETWEEN: ClassVar[str | None] = "center"

    center: tuple[float, float, float]
    radius: float

    #: Opaque colour of the MuJoCo geom (r, g, b, a).
    RGBA = (0.35, 0.65, 0.55, 1.0)  # teal: red is kept for contacts in videos

    def __post_init__(self):
        center = check_vec3("Sphere", "center", self.center, MAX_COORDINATE)
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "radius", check_size("Sphere", "radius", self.radius))

    def moved(self, center, quat=None) -> Obstacle:
        """This sphere at ``center`` [m], its other parameters unchanged (:meth:`Obstacle.moved`;
        a sphere path takes no orientation)."""
        if quat is not None:
            raise ValueError("Sphere: a path of a sphere takes no orientation")
        return self._with_center(center)

    def pack(self) -> np.ndarray:
        """The kernels' parameters (slots named in :attr:`PACK`)."""
        return np.array([*self.center, self.radius], dtype=float)

    # ---------------------------------------------------------------- analytic geometry

    def distance(self, points: np.ndarray) -> np.ndarray | float:
        """Signed distance [m] ``|p - center| - radius``: points (n, 3) -> (n,), (3,) -> float."""
        p, single = as_points(points)
        d = np.linalg.norm(p - np.asarray(self.center), axis=1) - self.radius
        return float(d[0]) if single else d

    def closest_points(self, points: np.ndarray) -> np.ndarray:
        """Nearest surface points [m], shape (n, 3) (or (3,)): ``center + radius * unit(p - c)``.

        At the centre itself every surface point is nearest; +x of the world is returned.
        """
        p, single = as_points(points)
        c = np.asarray(self.center)
        v = p - c
        n = np.linalg.norm(v, axis=1)
        at_center = n == 0.0
        u = np.empty_like(v)
        u[~at_center] = v[~at_center] / n[~at_center, None]
        u[at_center] = (1.0, 0.0, 0.0)
        out = c + self.radius * u
        return out[0] if single else out

    def normals(self, points: np.ndarray) -> np.ndarray:
        """Unit vectors from the centre toward each point, shape (n, 3) (+x at the centre)."""
        v = np.asarray(points, dtype=float).reshape(-1, 3) - self.center
        n = np.sqrt((v * v).sum(axis=1))
        out = v / np.where(n > 0.0, n, 1.0)[:, None]
        out[n == 0.0] = (1.0, 0.0, 0.0)
        return out

    def capsule_distance(self, p0, p1, radius: float) -> float:
        """Exact signed distance [m] from the capsule (p0-p1, radius) to the sphere surface.

        The distance from the centre to the segment (clamped projection) minus both radii.
        """
        a, b, r = check_capsule(p0, p1, radius)
        c = np.asarray(self.center)
        d = b - a
        dd = float(d @ d)
        t = 0.0 if dd == 0.0 else min(1.0, max(0.0, float((c - a) @ d) / dd))
        q = a + t * d - c
        return math.sqrt(float(q @ q)) - self.radius - r

    # ---------------------------------------------------------------- MuJoCo geometry

    def add_to_spec(self, spec: mujoco.MjSpec, name: str) -> None:
        """Add a static body ``name`` at the centre with one sphere geom, also named ``name``.

        The geom has contype=2, conaffinity=1, group 1 and an opaque rgba (:attr:`RGBA`).
        """
        body = spec.worldbody.add_body(name=name, pos=list(self.center))
        body.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[self.radius, 0.0, 0.0],
            contype=OBSTACLE_CONTYPE,
            conaffinity=OBSTACLE_CONAFFINITY,
            group=OBSTACLE_GROUP,
            rgba=list(self.RGBA),
        )
