"""The obstacle interface, shared validation helpers and :func:`capsule_points`.

Every obstacle gives two views of the same solid:

* exact analytic geometry (:meth:`Obstacle.distance`, :meth:`Obstacle.closest_points`,
  :meth:`Obstacle.capsule_distance`), used by the planner's repulsive field and for clearance
  statistics;
* MuJoCo collision geometry (:meth:`Obstacle.add_to_spec`), used by the simulator's contacts.

Conventions: lengths in metres [m], points as numpy arrays of shape (n, 3) or (3,), signed
distances negative inside the solid. Obstacle geometry is bounded (a robot cell, not a planet):
every coordinate of a centre within :data:`MAX_COORDINATE` = 100 m of the origin, every radius,
length and wall thickness in [:data:`MIN_SIZE`, :data:`MAX_SIZE`] = [0.1 mm, 100 m]. Obstacle
geoms use ``contype=2, conaffinity=1`` and the robot ``contype=1, conaffinity=2``, so only
robot-vs-obstacle pairs are checked by MuJoCo.
"""

from __future__ import annotations

import abc
import math
import numbers

import mujoco
import numpy as np

__all__ = [
    "MAX_COORDINATE",
    "MAX_SIZE",
    "MIN_SIZE",
    "OBSTACLE_CONAFFINITY",
    "OBSTACLE_CONTYPE",
    "OBSTACLE_GROUP",
    "Obstacle",
    "capsule_points",
]

#: Collision bits of obstacle geoms (the robot uses contype=1, conaffinity=2).
OBSTACLE_CONTYPE = 2
OBSTACLE_CONAFFINITY = 1
#: Geom group of obstacle geoms (visibility toggles in the viewer).
OBSTACLE_GROUP = 1
#: Largest |coordinate| [m] of an obstacle centre (and of a scenario's start or goal position).
MAX_COORDINATE = 100.0
#: Smallest and largest radius, length or wall thickness [m] of an obstacle.
MIN_SIZE = 1e-4
MAX_SIZE = 100.0


class Obstacle(abc.ABC):
    """A static rigid obstacle with exact signed-distance queries and a MuJoCo representation."""

    @abc.abstractmethod
    def distance(self, points: np.ndarray) -> np.ndarray | float:
        """Signed distance [m] from points to the obstacle surface, negative inside the solid.

        Args:
            points: shape (n, 3) [m], or (3,) for one point. World frame.

        Returns:
            shape (n,) [m], or a Python float for a (3,) input. Vectorised (no loop over points).
        """

    @abc.abstractmethod
    def closest_points(self, points: np.ndarray) -> np.ndarray:
        """The nearest point of the obstacle surface to each point.

        Args:
            points: shape (n, 3) [m], or (3,) for one point. World frame.

        Returns:
            shape (n, 3) [m] (or (3,) for a (3,) input), each on the surface, so that
            ``|distance(p)| == |p - closest_points(p)|``.
        """

    @abc.abstractmethod
    def normals(self, points: np.ndarray) -> np.ndarray:
        """Unit gradient of :meth:`distance` at each point: the direction away from the obstacle.

        Args:
            points: shape (n, 3) [m], world frame.

        Returns:
            shape (n, 3), unit vectors (where the gradient is not unique, any one of its values).
        """

    @abc.abstractmethod
    def capsule_distance(self, p0, p1, radius: float) -> float:
        """Signed distance [m] from a capsule to the obstacle surface (negative when they overlap).

        Args:
            p0, p1: the capsule's segment end points, shape (3,) [m], world frame.
            radius: the capsule radius [m], >= 0.

        Returns:
            ``min over the segment of distance(point) - radius`` [m].
        """

    @abc.abstractmethod
    def add_to_spec(self, spec: mujoco.MjSpec, name: str) -> None:
        """Add the obstacle to ``spec.worldbody`` as a static body ``name`` with named geoms."""


def capsule_points(p0, p1, n: int) -> np.ndarray:
    """``n`` points evenly spaced along the segment p0-p1, both ends included.

    Args:
        p0, p1: shape (3,) [m].
        n: number of points, >= 2 (n = 1 gives the midpoint).

    Returns:
        shape (n, 3) [m]; row 0 is p0 and row n-1 is p1.
    """
    p0 = as_point(p0, "p0")
    p1 = as_point(p1, "p1")
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    if n == 1:
        return (0.5 * (p0 + p1))[None, :]
    t = np.linspace(0.0, 1.0, int(n))
    return p0 + t[:, None] * (p1 - p0)


# --------------------------------------------------------------------------------------------
# Helpers shared by the obstacle classes (private to the package).
# --------------------------------------------------------------------------------------------


def as_points(points) -> tuple[np.ndarray, bool]:
    """Points as a float array of shape (n, 3), and whether the input was a single (3,) point."""
    p = np.asarray(points, dtype=float)
    if p.ndim == 1 and p.shape[0] == 3:
        return p[None, :], True
    if p.ndim == 2 and p.shape[1] == 3:
        return p, False
    raise ValueError(f"points must have shape (n, 3) or (3,), got {p.shape}")


def as_point(value, what: str) -> np.ndarray:
    """One finite 3-vector as a float array of shape (3,); ValueError naming ``what`` otherwise."""
    p = np.asarray(value, dtype=float)
    if p.shape != (3,):
        raise ValueError(f"{what} must be a 3-vector [m], got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{what} must be finite, got {tuple(p.tolist())}")
    return p


def check_vec3(
    cls: str, field: str, value, bound: float | None = None
) -> tuple[float, float, float]:
    """Validate a dataclass field that must be three finite numbers; returns a tuple of floats.

    With ``bound``, every component must also lie in [-bound, bound].
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{cls}.{field} must be three finite numbers, got {value!r}") from None
    if arr.shape != (3,):
        raise ValueError(f"{cls}.{field} must be three numbers, got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{cls}.{field} must be finite, got {value!r}")
    if bound is not None and not np.all(np.abs(arr) <= bound):
        raise ValueError(f"{cls}.{field} must lie within +-{bound:g} m, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def check_positive(cls: str, field: str, value) -> float:
    """Validate a dataclass field that must be a finite number > 0; returns it as a float."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{cls}.{field} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{cls}.{field} must be finite, got {value!r}")
    if v <= 0.0:
        raise ValueError(f"{cls}.{field} must be > 0 [m], got {value!r}")
    return v


def check_size(cls: str, field: str, value) -> float:
    """Validate a radius or length [m]: a finite number in [MIN_SIZE, MAX_SIZE]; as a float."""
    v = check_positive(cls, field, value)
    if not MIN_SIZE <= v <= MAX_SIZE:
        raise ValueError(
            f"{cls}.{field} must be in [{MIN_SIZE:g}, {MAX_SIZE:g}] [m], got {value!r}"
        )
    return v


def check_capsule(p0, p1, radius) -> tuple[np.ndarray, np.ndarray, float]:
    """Validate capsule arguments: two finite 3-vectors and a finite radius >= 0."""
    try:
        ab = np.asarray((p0, p1), dtype=float)
        ok = ab.shape == (2, 3) and math.isfinite(float(ab.sum()))
    except (TypeError, ValueError):
        ok = False
    if not ok:  # slow path: raise naming the offending argument (or accept a huge finite sum)
        ab = np.stack([as_point(p0, "p0"), as_point(p1, "p1")])
    if isinstance(radius, bool) or not isinstance(radius, numbers.Real):
        raise ValueError(f"radius must be a number, got {radius!r}")
    r = float(radius)
    if not math.isfinite(r) or r < 0.0:
        raise ValueError(f"radius must be finite and >= 0 [m], got {radius!r}")
    return ab[0], ab[1], r
