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

Obstacle kinds are registered (:data:`apf_mj.obstacles.KINDS`). Each kind declares, in its own
file and once: its TOML ``type`` (:attr:`Obstacle.KIND`), its parameters (:attr:`Obstacle.PARAMS`,
a tuple of :class:`Param`), from which the scenario reader, the sweep ranges
(``<param>_low``/``<param>_high``), the sweep's CSV columns and its range checks follow; its
packed float64 parameters for the compiled planner (:meth:`Obstacle.pack`, slots named in
:attr:`Obstacle.PACK`) and its numba kernels on them (:attr:`Obstacle.DISTANCE_KERNEL`,
:attr:`Obstacle.NORMAL_KERNEL`, :attr:`Obstacle.CAPSULE_KERNEL`).
"""

from __future__ import annotations

import abc
import math
import numbers
from dataclasses import dataclass
from typing import Any, ClassVar

import mujoco
import numpy as np

try:
    import numba

    #: Decorator of the obstacle kernels: compiled, cached on disk, no fast-math (the kernels
    #: then agree with the numpy methods to rounding).
    kernel = numba.njit(cache=True, fastmath=False, nogil=True)
except ImportError:  # pragma: no cover - numba is a dependency

    def kernel(f):
        return f


__all__ = [
    "MAX_ANGLE",
    "MAX_COORDINATE",
    "MAX_PACK",
    "MAX_SIZE",
    "MIN_SIZE",
    "OBSTACLE_CONAFFINITY",
    "OBSTACLE_CONTYPE",
    "OBSTACLE_GROUP",
    "REQUIRED",
    "VALUE_KINDS",
    "Obstacle",
    "Param",
    "capsule_points",
    "kernel",
    "local_coordinates",
    "to_world",
]

#: Collision bits of obstacle geoms (the robot uses contype=1, conaffinity=2). Bit 4 of the
#: conaffinity: a robot file's geoms on link 1 (contype 4) collide with obstacles but not with
#: the floor, which the base they stand on stands on (:mod:`apf_mj.robots.mjcf`).
OBSTACLE_CONTYPE = 2
OBSTACLE_CONAFFINITY = 1 | 4
#: Geom group of obstacle geoms (visibility toggles in the viewer).
OBSTACLE_GROUP = 1
#: Largest |coordinate| [m] of an obstacle centre (and of a scenario's start or goal position).
MAX_COORDINATE = 100.0
#: Smallest and largest radius, length or wall thickness [m] of an obstacle.
MIN_SIZE = 1e-4
MAX_SIZE = 100.0
#: Largest |angle| [rad] of an obstacle's orientation (as of a scenario's poses): two turns.
MAX_ANGLE = 4 * math.pi
#: Most float64 slots of an obstacle's packed parameters (:meth:`Obstacle.pack`).
MAX_PACK = 26

#: What a parameter's value is, with its size: a point or a height [m] (1 or 3), a length or
#: lengths [m] (1 or 3), a direction (3, not zero; normalised by the kind), ZYX Euler angles
#: (yaw, pitch, roll) [rad] (3), a quaternion (w, x, y, z) (4, not zero; normalised by the kind),
#: a whole number (1).
VALUE_KINDS = {
    "position": (1, 3),
    "size": (1, 3),
    "direction": (3,),
    "angles": (3,),
    "quat": (4,),
    "int": (1,),
}
#: The bounds of each component of a value of each kind (an "int" parameter gives its own).
KIND_BOUNDS = {
    "position": (-MAX_COORDINATE, MAX_COORDINATE),
    "size": (MIN_SIZE, MAX_SIZE),
    "angles": (-MAX_ANGLE, MAX_ANGLE),
}


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: The default of a parameter that must be given.
REQUIRED: Any = _Required()


@dataclass(frozen=True)
class Param:
    """One parameter of an obstacle kind, declared once in the kind's file.

    Attributes:
        name: the TOML key and the dataclass field of the kind.
        size: number of values: 1, 3, or 4 (a quaternion).
        unit: "m", "rad" or "" (a pure number).
        kind: what the value is, a key of :data:`VALUE_KINDS` ("position", "size", "direction",
            "angles", "quat", "int"); it fixes how a scenario file is read and bounded.
        default: the value when the key is absent (None: the kind's own default, e.g. no
            orientation), or :data:`REQUIRED`.
        doc: one line for the reader (the table of :ref:`obstacle-kinds`).
        rangeable: whether a sweep may draw it from ``<name>_low``/``<name>_high`` (such a
            parameter also gets CSV columns in the sweep's results).
        bounds: (lo, hi) of each component; None: :data:`KIND_BOUNDS` of its kind.
        excludes: parameters that may not be given together with this one (``quat`` excludes
            ``euler_zyx``).
    """

    name: str
    size: int
    unit: str
    kind: str
    default: Any = REQUIRED
    doc: str = ""
    rangeable: bool = False
    bounds: tuple[float, float] | None = None
    excludes: tuple[str, ...] = ()

    def __post_init__(self):
        sizes = VALUE_KINDS.get(self.kind)
        if sizes is None:
            raise ValueError(f"Param {self.name}: kind must be one of {sorted(VALUE_KINDS)}")
        if self.size not in sizes:
            raise ValueError(f"Param {self.name}: a {self.kind} has size {sizes}, not {self.size}")
        if self.kind == "int" and self.bounds is None:
            raise ValueError(f"Param {self.name}: an int parameter needs bounds")
        if self.rangeable and self.kind not in KIND_BOUNDS:
            raise ValueError(f"Param {self.name}: only positions, sizes and angles are rangeable")

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    @property
    def limits(self) -> tuple[float, float] | None:
        """(lo, hi) of every component, or None (a direction or a quaternion: any non-zero)."""
        return self.bounds if self.bounds is not None else KIND_BOUNDS.get(self.kind)

    @property
    def columns(self) -> tuple[str, ...]:
        """Column names of the value in a table (a sweep's CSV): ``name``, or ``name_x`` ...
        (``name_w`` ... for a quaternion)."""
        if self.size == 1:
            return (self.name,)
        parts = "wxyz" if self.size == 4 else "xyz"
        return tuple(f"{self.name}_{c}" for c in parts)

    def flatten(self, value) -> tuple:
        """The value as a tuple of ``size`` numbers (None: a tuple of Nones)."""
        if value is None:
            return (None,) * self.size
        if self.size == 1:
            return (value,)
        return tuple(float(x) for x in value)


class Obstacle(abc.ABC):
    """A static rigid obstacle with exact signed-distance queries and a MuJoCo representation.

    Class attributes every kind declares:

    * ``KIND``: its TOML ``type`` ("sphere"); ``PARAMS``: its :class:`Param` tuple, in the order
      of the dataclass fields (the order sweeps draw them in);
    * ``PACK``: the names of the float64 slots of :meth:`pack` (at most :data:`MAX_PACK`);
    * ``DISTANCE_KERNEL``: numba ``distance(prm, x, y, z) -> float``, the signed distance [m] of
      the point to the surface (negative inside), on ``prm = self.pack()``;
    * ``NORMAL_KERNEL``: numba ``normal(prm, x, y, z, out)``, writes the outward unit gradient of
      that distance into ``out`` (3,) (a fixed direction where it is not unique);
    * ``CAPSULE_KERNEL``: numba ``capsule_clearance(prm, ax, ay, az, bx, by, bz, radius, cull)``,
      the exact clearance [m] of the capsule (axis a-b, ``radius``) to the kind's *MuJoCo*
      geometry (:meth:`add_to_spec`; what ``mujoco.mj_geomDistance`` measures), <= 0 when they
      overlap. That geometry must contain the analytic solid and lie within the kind's
      ``chord_error`` (0 when absent) of it. With a finite ``cull`` a kernel may stop early:
      when the clearance is below ``cull`` it may return any value in [clearance, cull), and
      when it is at least ``cull``, any value in [cull, clearance]; ``cull = inf`` gives the
      clearance itself (the validity checker, :mod:`apf_mj.kernels.validity`);
    * ``SWEEP_BETWEEN`` (optional): the name of a position parameter that a sweep may place at a
      fraction of the way from the start flange to the goal (``between_low``/``between_high``,
      ``offset``); None: the kind has no such placement.
    """

    KIND: ClassVar[str] = ""
    PARAMS: ClassVar[tuple[Param, ...]] = ()
    PACK: ClassVar[tuple[str, ...]] = ()
    DISTANCE_KERNEL: ClassVar[Any] = None
    NORMAL_KERNEL: ClassVar[Any] = None
    CAPSULE_KERNEL: ClassVar[Any] = None
    SWEEP_BETWEEN: ClassVar[str | None] = None

    @classmethod
    def param(cls, name: str) -> Param:
        """The declared parameter ``name`` (KeyError if the kind has none)."""
        for p in cls.PARAMS:
            if p.name == name:
                return p
        raise KeyError(f"{cls.__name__} has no parameter {name!r}")

    def moved(self, center, quat=None) -> Obstacle:
        """This obstacle with its centre at ``center`` [m] (and, for a kind with an
        orientation, turned to the quaternion ``quat``), its other parameters unchanged: an
        obstacle moving along a path (:mod:`apf_mj.motion`). A new object, validated as the
        kind's constructor validates; kinds override it with a faster copy."""
        from dataclasses import replace

        kw: dict[str, Any] = {"center": tuple(float(x) for x in center)}
        if quat is not None:
            kw["quat"] = tuple(float(x) for x in quat)
            if any(p.name == "euler_zyx" for p in self.PARAMS):
                kw["euler_zyx"] = None
        return replace(self, **kw)  # type: ignore[type-var]

    def _with_center(self, center) -> Obstacle:
        """A copy with another centre (checked: three finite numbers within MAX_COORDINATE),
        its cached ``_c`` updated when it has one: the fast path of :meth:`moved`."""
        c = _fast_point(type(self).__name__, center)
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        object.__setattr__(new, "center", c)
        if "_c" in self.__dict__:
            object.__setattr__(new, "_c", np.asarray(c))
        return new

    def pack(self) -> np.ndarray:
        """The kernels' parameters: float64, shape (len(PACK),), slot i named ``PACK[i]``."""
        raise NotImplementedError(f"{type(self).__name__} has no packed parameters")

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


def _fast_point(cls: str, value) -> tuple[float, float, float]:
    """Three finite floats within +-MAX_COORDINATE (ValueError naming ``cls.center``)."""
    try:
        x, y, z = float(value[0]), float(value[1]), float(value[2])
        ok = len(value) == 3
    except (TypeError, ValueError, IndexError):
        ok = False
    if not ok or not all(math.isfinite(v) and abs(v) <= MAX_COORDINATE for v in (x, y, z)):
        raise ValueError(
            f"{cls}.center must be three finite numbers within +-{MAX_COORDINATE:g} m, got "
            f"{value!r}"
        )
    return (x, y, z)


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
    cls: str, field: str, value, bound: float | None = None, unit: str = "m"
) -> tuple[float, float, float]:
    """Validate a dataclass field that must be three finite numbers; returns a tuple of floats.

    With ``bound``, every component must also lie in [-bound, bound] (in ``unit``).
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
        raise ValueError(f"{cls}.{field} must lie within +-{bound:g} {unit}, got {value!r}")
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


def check_sizes(cls: str, field: str, value) -> tuple[float, float, float]:
    """Validate three lengths [m], each a finite number in [MIN_SIZE, MAX_SIZE]; as a tuple."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 3:
        raise ValueError(f"{cls}.{field} must be three numbers [m], got {value!r}")
    out = []
    for v in value:
        v = float(v) if isinstance(v, np.floating) else v
        try:
            out.append(check_size(cls, field, v))
        except ValueError:
            raise ValueError(
                f"{cls}.{field} must be three numbers in [{MIN_SIZE:g}, {MAX_SIZE:g}] [m], got "
                f"{value!r}"
            ) from None
    return (out[0], out[1], out[2])


def orientation_params(default: str) -> tuple[Param, Param]:
    """The ``euler_zyx`` and ``quat`` parameters of a kind that may be turned (a box, a
    cylinder), exclusive of each other; ``default`` says what neither means."""
    return (
        Param(
            "euler_zyx",
            3,
            "rad",
            "angles",
            default=None,
            doc=f"orientation (yaw, pitch, roll), R = Rz Ry Rx; default {default}",
            excludes=("quat",),
        ),
        Param(
            "quat",
            4,
            "",
            "quat",
            default=None,
            doc="orientation as a quaternion (w, x, y, z), instead of euler_zyx",
            excludes=("euler_zyx",),
        ),
    )


def set_orientation(obj, cls: str) -> None:
    """Check ``obj``'s ``euler_zyx`` / ``quat`` fields (at most one; each validated and stored
    back) and set its read-only ``rotation`` (the identity when neither is given): the
    orientation of a box or a cylinder."""
    from ..rotations import euler_zyx_to_matrix, quat_to_matrix

    if obj.euler_zyx is not None and obj.quat is not None:
        raise ValueError(
            f"{cls}.quat must not be given together with {cls}.euler_zyx (the orientation is "
            "given twice)"
        )
    if obj.euler_zyx is not None:
        e = check_vec3(cls, "euler_zyx", obj.euler_zyx, MAX_ANGLE, unit="rad")
        object.__setattr__(obj, "euler_zyx", e)
        rot = euler_zyx_to_matrix(*e)
    elif obj.quat is not None:
        q = check_quat(cls, "quat", obj.quat)
        object.__setattr__(obj, "quat", q)
        rot = quat_to_matrix(q)
    else:
        rot = np.eye(3)
    rot = np.ascontiguousarray(rot, dtype=float)
    rot.setflags(write=False)
    object.__setattr__(obj, "rotation", rot)


def check_quat(cls: str, field: str, value) -> tuple[float, float, float, float]:
    """Validate a quaternion (w, x, y, z): four finite numbers, not all zero; returns it
    normalised (scaled by its largest component first, so huge or tiny values are fine)."""
    try:
        q = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{cls}.{field} must be four finite numbers, got {value!r}") from None
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise ValueError(f"{cls}.{field} must be four finite numbers (w, x, y, z), got {value!r}")
    big = float(np.abs(q).max())
    if not big > 0.0:
        raise ValueError(f"{cls}.{field} must be a non-zero quaternion, got {value!r}")
    q = q / big
    q = q / float(np.linalg.norm(q))
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


_INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0  # 1/golden ratio, 0.618...


def golden_min(fun, lo: float, hi: float, tol: float) -> float:
    """Golden-section search for the minimum of ``fun`` on [lo, hi]; returns the best value seen.

    Stops when the bracket is shorter than ``tol``. The end points are evaluated too, so a
    minimum at a bracket end (e.g. the segment's end point) is found exactly. Exact (to ``tol``)
    for a unimodal ``fun``, e.g. any convex one.
    """
    f_lo, f_hi = fun(lo), fun(hi)
    best = min(f_lo, f_hi)
    c = hi - _INV_PHI * (hi - lo)
    d = lo + _INV_PHI * (hi - lo)
    fc, fd = fun(c), fun(d)
    while hi - lo > tol:
        if fc <= fd:
            hi, d, fd = d, c, fc
            c = hi - _INV_PHI * (hi - lo)
            fc = fun(c)
        else:
            lo, c, fc = c, d, fd
            d = lo + _INV_PHI * (hi - lo)
            fd = fun(d)
    return min(best, fc, fd)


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


# ---------------------------------------------------------------------------------------------
# Kernels shared by the kinds placed by a centre and a rotation: their PACK starts with the
# centre (slots 0-2) and the rotation R row-major (slots 3-11; its columns are the local axes in
# the world).
@kernel
def local_coordinates(prm, x, y, z):
    """The local coordinates R^T (p - c) of the world point (x, y, z)."""
    cx, cy, cz = prm[0], prm[1], prm[2]
    r00, r01, r02 = prm[3], prm[4], prm[5]
    r10, r11, r12 = prm[6], prm[7], prm[8]
    r20, r21, r22 = prm[9], prm[10], prm[11]
    dx, dy, dz = x - cx, y - cy, z - cz
    lx = r00 * dx + r10 * dy + r20 * dz
    ly = r01 * dx + r11 * dy + r21 * dz
    lz = r02 * dx + r12 * dy + r22 * dz
    return lx, ly, lz


@kernel
def to_world(prm, fx, fy, fz, out):
    """A local vector rotated to the world frame (R f), into out (3,)."""
    r00, r01, r02 = prm[3], prm[4], prm[5]
    r10, r11, r12 = prm[6], prm[7], prm[8]
    r20, r21, r22 = prm[9], prm[10], prm[11]
    out[0] = r00 * fx + r01 * fy + r02 * fz
    out[1] = r10 * fx + r11 * fy + r12 * fz
    out[2] = r20 * fx + r21 * fy + r22 * fz
