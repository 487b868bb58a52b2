"""Collision capsules fitted to a link's collision geometry: the planner's capsules, conservative.

The planner (and MuJoCo's contacts) see each link as capsules: a segment ``p0``-``p1`` and a
radius, in the link's frame. This module fits them to what a robot file gives, a mesh's vertices
(:func:`fit_points`) or a MuJoCo primitive geom (:func:`fit_primitive`). Every fit *encloses* the
geometry: each capsule's radius is, in the end, the largest distance of its points from its
segment, as :func:`segment_distance` computes it (so :func:`enclosed` holds exactly), and a chain
of capsules encloses the whole convex hull, not only the vertices (:func:`fit_points` says why).
A clearance measured on the capsules therefore never overstates the real one. Tightness comes
second; :attr:`Fit.excess` says what the enclosure costs (the relative volume the capsules add).

One capsule per shape when it fits well; a chain of capsules along a principal axis when one
capsule would be much larger than the shape (an elbow, an L-shaped bracket). numpy and scipy only.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import scipy.spatial  # type: ignore[import-untyped]
from scipy.optimize import minimize_scalar  # type: ignore[import-untyped]
from scipy.spatial import ConvexHull

from ..errors import ApfMjValueError

__all__ = [
    "PRIMITIVE_SHAPES",
    "Fit",
    "FittedCapsule",
    "enclosed",
    "fit_points",
    "fit_primitive",
    "segment_distance",
]

FloatArray = npt.NDArray[np.float64]

#: The MuJoCo geom types :func:`fit_primitive` takes (a mesh goes to :func:`fit_points`).
PRIMITIVE_SHAPES = ("sphere", "capsule", "cylinder", "box")

_RADII = 65  # radii on the coarse grid of the radius search (then a bounded refinement)
_FLAT = 1e-9  # a singular value below this fraction of the largest: the points span fewer dims
_MC_SAMPLES = 20_000  # Monte Carlo samples per capsule of a chain's union volume
_MC_SEED = 0  # the union volume's fixed seed: a fit is reproducible
# qhull's error: public in scipy.spatial since scipy 1.8 or so; a RuntimeError in every version
_QhullError: type[Exception] = getattr(scipy.spatial, "QhullError", RuntimeError)


@dataclass(frozen=True)
class FittedCapsule:
    """A capsule: the points within ``radius`` [m] of the segment ``p0``-``p1`` [m] (link frame).

    ``p0 == p1`` is a sphere.
    """

    p0: tuple[float, float, float]
    p1: tuple[float, float, float]
    radius: float

    @property
    def length(self) -> float:
        """The segment's length [m]."""
        return float(np.linalg.norm(np.subtract(self.p1, self.p0)))

    @property
    def volume(self) -> float:
        """The capsule's volume [m^3]: a cylinder and a sphere."""
        return _capsule_volume(self.radius, self.length)


@dataclass(frozen=True)
class Fit:
    """Capsules enclosing one piece of collision geometry, and what they cost in volume.

    Attributes
    ----------
    capsules
        The capsules (one, or a chain along the shape), in the link's frame.
    hull_volume
        [m^3] the volume of the enclosed shape: the convex hull of a mesh's points (0 for points
        that span no volume: a flat plate, a segment, a point); exact for a primitive.
    capsule_volume
        [m^3] the volume of the union of the capsules: exact for one capsule; for a chain a Monte
        Carlo estimate with a fixed seed (the 1/count estimator: samples drawn inside each
        capsule, each weighted by one over the number of capsules holding it; exact for capsules
        that do not overlap, within about 0.5 % of the overlaps otherwise, never above the sum of
        the capsules' volumes). Never below ``hull_volume`` (the capsules enclose the shape: an
        estimate or a rounding below it is raised to it), so :attr:`excess` is never negative.
    """

    capsules: tuple[FittedCapsule, ...]
    hull_volume: float
    capsule_volume: float

    @property
    def excess(self) -> float:
        """``capsule_volume / hull_volume - 1``: the relative volume the capsules add.

        Never negative (see ``capsule_volume``). For a shape without volume (``hull_volume ==
        0``) it is ``inf``, or 0 where the capsules have no volume either (one point, repeated or
        not; points on a line whose fit rounds to a radius of exactly 0).
        """
        if self.hull_volume > 0:
            return self.capsule_volume / self.hull_volume - 1.0
        return 0.0 if self.capsule_volume <= 0 else math.inf

    @property
    def pieces(self) -> int:
        """How many capsules."""
        return len(self.capsules)


class _Hull(NamedTuple):
    """The convex hull of a point set: its vertices, its edges (vertex index pairs; the
    triangulated facets' edges, diagonals included), its volume (0 below three dimensions), the
    dimension it was computed in (0: a point, 1: a segment, 2: a polygon, 3: a polyhedron)."""

    vertices: FloatArray
    edges: npt.NDArray[np.intp]
    volume: float
    dim: int


# ----------------------------------------------------------------------------------- public API


def segment_distance(points: npt.ArrayLike, p0: npt.ArrayLike, p1: npt.ArrayLike) -> FloatArray:
    """The distance of each point from the segment ``p0``-``p1``.

    Parameters
    ----------
    points : array_like, shape (k, 3)
        The points.
    p0, p1 : array_like, shape (3,)
        The segment's ends (equal ends: the distance from that point).

    Returns
    -------
    numpy.ndarray, shape (k,)
        The distances, in the points' unit.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    a = np.asarray(p0, dtype=float)
    ab = np.asarray(p1, dtype=float) - a
    ap = p - a
    length2 = float(ab @ ab)
    s = np.clip(ap @ ab / length2, 0.0, 1.0) if length2 > 0 else np.zeros(len(p))
    return np.asarray(np.linalg.norm(ap - s[:, None] * ab, axis=1), dtype=float)


def enclosed(
    points: npt.ArrayLike, capsules: Fit | Iterable[FittedCapsule], tol: float = 1e-9
) -> bool:
    """Whether every point lies within some capsule (``tol`` [m] of slack).

    Parameters
    ----------
    points : array_like, shape (k, 3)
        The points.
    capsules : Fit or iterable of FittedCapsule
        The capsules (a :class:`Fit`: its capsules).
    tol : float
        Slack added to every radius.

    Returns
    -------
    bool
        True when each point's distance from some capsule's segment is at most its radius + tol.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    caps = capsules.capsules if isinstance(capsules, Fit) else tuple(capsules)
    inside = np.zeros(len(p), dtype=bool)
    for c in caps:
        inside |= segment_distance(p, c.p0, c.p1) <= c.radius + tol
    return bool(inside.all())


def fit_points(
    points: npt.ArrayLike, *, max_pieces: int = 3, split_gain: float = 0.25, margin: float = 0.0
) -> Fit:
    """Capsules enclosing a point set (a mesh's vertices): one, or a chain of up to ``max_pieces``.

    One capsule: on each candidate axis (the three principal axes of the hull's vertices and the
    direction of their diameter), the axis line goes through the centre of the smallest circle
    enclosing the points' projections across it (Welzl), which gives the smallest radius ``r0``
    for that line. For a radius ``r >= r0`` the tightest ends are ``t0 = min_i (t_i + h_i)`` and
    ``t1 = max_i (t_i - h_i)`` with ``h_i = sqrt(r^2 - d_i^2)`` (``t``: the coordinate along the
    axis, ``d``: the distance from the line); where ``t0 >= t1`` one point of the line serves
    (a sphere). The radius minimising ``pi r^2 (t1 - t0) + 4/3 pi r^3`` is searched between
    ``r0`` and the radius of the sphere on the line (a grid, then a bounded refinement), and the
    axis with the least volume wins.

    A chain, tried only when it could pay (the single capsule's volume above ``hull_volume /
    (1 - split_gain)``, or a flat shape; never for points on a line or one point, which one
    capsule of radius 0 fits exactly): the hull is cut by planes across one of the
    principal axes into 2..``max_pieces`` slabs of equal length, and each slab's piece of the hull
    gets its own capsule as above. A chain of n pieces replaces the best fit so far when its
    volume is more than ``split_gain`` (relative) below it; of the three axes, the least volume.

    Why a chain encloses the whole hull, not only the vertices: the hull's piece in a slab is the
    convex hull of the hull's vertices in the slab and of the points where the hull's edges cross
    the slab's two planes (a vertex of a polytope cut by a half-space is a vertex of the polytope
    or an edge's crossing of the plane; the second plane is parallel to the first, so the edges
    the first cut makes, which lie in its plane, cross no other). Each slab's capsule is fitted to
    exactly those points, and a capsule is convex, so it encloses that piece; the pieces make up
    the hull. The crossing points come from ``scipy.spatial.ConvexHull``'s (triangulated) facets.

    Parameters
    ----------
    points : array_like, shape (k, 3)
        The points [m], in the link's frame (k >= 1, finite).
    max_pieces : int
        The most capsules (1: always one).
    split_gain : float
        The relative volume a longer chain must save, in [0, 1).
    margin : float
        [m] added to every radius after the fit (>= 0).

    Returns
    -------
    Fit
        The capsules; ``hull_volume`` from the convex hull of the points (0 for points that span
        no volume, where :attr:`Fit.excess` is ``inf``).

    Raises
    ------
    ApfMjValueError
        For points not of shape (k, 3), not finite or empty, or a bad option.
    """
    p = _as_points(points)
    _check_options(max_pieces, split_gain, margin)
    hull = _hull(p)
    axes = _principal_axes(hull.vertices)
    capsules: tuple[FittedCapsule, ...] = (
        _fit_one(hull.vertices, _candidate_axes(hull.vertices, axes)),
    )
    volume = capsules[0].volume
    could_pay = hull.volume <= 0 or volume * (1 - split_gain) > hull.volume
    if max_pieces > 1 and hull.dim >= 2 and could_pay:  # a point or a segment: one capsule
        capsules, volume = _best_chain(hull, axes, max_pieces, split_gain, capsules, volume)
    return _finish(_cover(p, capsules), hull.volume, margin)


def fit_primitive(
    shape: str,
    size: Sequence[float] | npt.ArrayLike,
    pos: Sequence[float] | npt.ArrayLike = (0.0, 0.0, 0.0),
    quat: Sequence[float] | npt.ArrayLike = (1.0, 0.0, 0.0, 0.0),
    *,
    margin: float = 0.0,
    tight: bool = False,
) -> Fit:
    """The capsule enclosing a MuJoCo primitive geom placed at ``pos``, turned by ``quat``.

    * ``sphere`` (r,): a zero-length capsule (``p0 == p1``), exact.
    * ``capsule`` (r, half_length) along the geom's z: itself, exact.
    * ``cylinder`` (r, half_length) along z: the capsule of its radius and axis (it encloses the
      cylinder, caps beyond its ends). ``tight=True``: the least-volume capsule on that axis
      instead (a larger radius, a shorter segment: enclosing the two rim circles is enough).
    * ``box`` (three half-sizes): the least-volume capsule enclosing its 8 corners (so the box),
      on the box's axis that gives the least volume (its longest axis, but for near-cubes and
      plates), by the radius search of :func:`fit_points`.

    Parameters
    ----------
    shape : str
        One of :data:`PRIMITIVE_SHAPES`.
    size : array_like
        MuJoCo's ``size`` (entries beyond the shape's are ignored, as MuJoCo does) [m].
    pos : array_like, shape (3,)
        The geom's position in the link frame [m].
    quat : array_like, shape (4,)
        The geom's orientation in the link frame, (w, x, y, z) (normalised here).
    margin : float
        [m] added to the radius (>= 0).
    tight : bool
        A cylinder's least-volume capsule on its axis rather than its own radius.

    Returns
    -------
    Fit
        One capsule; ``hull_volume`` is the primitive's exact volume.

    Raises
    ------
    ApfMjValueError
        For an unknown shape, a size too short, negative or not finite, a bad pos or quat.
    """
    dims = _primitive_size(shape, size)
    centre, rot = _placement(pos, quat)
    _check_options(1, 0.0, margin)
    if shape == "box":
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        v = centre + (corners * dims[:3]) @ rot.T
        axes = [rot[:, 0], rot[:, 1], rot[:, 2], *_principal_axes(v)]
        hull_volume = 8.0 * float(np.prod(dims[:3]))
        return _finish(_cover(v, (_fit_one(v, axes),)), hull_volume, margin)
    r = float(dims[0])
    half = float(dims[1]) if shape != "sphere" else 0.0
    a, b = -half, half
    if shape == "cylinder" and tight and half > 0:
        t, d = np.array([-half, half]), np.array([r, r])
        r = _best_radius(t, d)
        a, b = _ends_one(r, t, d)
    axis = rot[:, 2]
    capsule = FittedCapsule(_tuple3(centre + a * axis), _tuple3(centre + b * axis), r)
    return _finish((capsule,), _primitive_volume(shape, dims), margin)


# ------------------------------------------------------------------------------ input checking


def _as_points(points: npt.ArrayLike) -> FloatArray:
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as e:
        raise ApfMjValueError(f"points: expected a (k, 3) array of numbers, got {e}") from None
    if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0:
        raise ApfMjValueError(f"points: expected shape (k, 3) with k >= 1, got {p.shape}")
    if not np.isfinite(p).all():
        raise ApfMjValueError("points: expected finite coordinates, got NaN or inf")
    return p


def _check_options(max_pieces: int, split_gain: float, margin: float) -> None:
    if isinstance(max_pieces, bool) or not isinstance(max_pieces, (int, np.integer)):
        raise ApfMjValueError(f"max_pieces: expected an int >= 1, got {max_pieces!r}")
    if max_pieces < 1:
        raise ApfMjValueError(f"max_pieces: expected an int >= 1, got {max_pieces}")
    if not (_is_real(split_gain) and 0.0 <= split_gain < 1.0):
        raise ApfMjValueError(f"split_gain: expected a number in [0, 1), got {split_gain!r}")
    if not (_is_real(margin) and math.isfinite(margin) and margin >= 0.0):
        raise ApfMjValueError(f"margin: expected a finite number >= 0, got {margin!r}")


def _is_real(x: object) -> bool:
    """A real number (not a bool, a string, None)."""
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool)


def _floats(what: str, value: object) -> FloatArray:
    """``value`` as a flat float array, or ApfMjValueError (not numpy's TypeError/ValueError)."""
    try:
        return np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError) as e:
        raise ApfMjValueError(f"{what}: expected numbers, got {value!r} ({e})") from None


def _primitive_size(shape: str, size: Sequence[float] | npt.ArrayLike) -> FloatArray:
    needs = {"sphere": 1, "capsule": 2, "cylinder": 2, "box": 3}
    if not isinstance(shape, str) or shape not in needs:
        raise ApfMjValueError(
            f"shape: expected one of {', '.join(PRIMITIVE_SHAPES)} (a mesh: fit_points on its "
            f"vertices), got {shape!r}"
        )
    dims = _floats("size", size)
    n = needs[shape]
    if len(dims) < n or not np.isfinite(dims[:n]).all() or (dims[:n] < 0).any():
        raise ApfMjValueError(
            f"size: expected {n} finite non-negative numbers for a {shape}, got {dims.tolist()}"
        )
    return dims[:n]


def _placement(
    pos: Sequence[float] | npt.ArrayLike, quat: Sequence[float] | npt.ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """The geom's position and rotation matrix from MuJoCo's pos and (w, x, y, z) quat."""
    c = _floats("pos", pos)
    q = _floats("quat", quat)
    if c.shape != (3,) or not np.isfinite(c).all():
        raise ApfMjValueError(f"pos: expected 3 finite numbers, got {c.tolist()}")
    norm = float(np.linalg.norm(q)) if q.shape == (4,) and np.isfinite(q).all() else 0.0
    if norm == 0.0:
        raise ApfMjValueError(f"quat: expected 4 finite numbers (w, x, y, z), not 0, got {q}")
    w, x, y, z = q / norm
    rot = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return c, rot


def _primitive_volume(shape: str, dims: FloatArray) -> float:
    r = float(dims[0])
    if shape == "sphere":
        return 4.0 / 3.0 * math.pi * r**3
    if shape == "capsule":
        return _capsule_volume(r, 2.0 * float(dims[1]))
    return math.pi * r * r * 2.0 * float(dims[1])  # the cylinder


# ----------------------------------------------------------------------------------- geometry


def _capsule_volume(radius: float, length: float) -> float:
    return math.pi * radius * radius * length + 4.0 / 3.0 * math.pi * radius**3


def _tuple3(v: FloatArray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def _perpendicular(u: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two unit vectors making a right-handed orthonormal frame with the unit vector ``u``."""
    helper = np.eye(3)[int(np.argmin(np.abs(u)))]
    e1 = np.cross(u, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(u, e1)


def _hull(points: FloatArray) -> _Hull:
    """The convex hull of ``points``, in as many dimensions as they span (3 down to 0)."""
    centred = points - points.mean(axis=0)
    _, s, vt = np.linalg.svd(centred, full_matrices=False)
    rank = int(np.sum(s > _FLAT * s[0])) if len(s) and s[0] > 0 else 0
    for dim in range(rank, 0, -1):
        try:
            return _hull_in(points, centred @ vt[:dim].T, dim)
        except _QhullError:  # nearly flat for qhull: one dimension less (_cover makes it exact)
            continue
    return _Hull(points[:1], np.zeros((0, 2), dtype=np.intp), 0.0, 0)


def _hull_in(points: FloatArray, coords: FloatArray, dim: int) -> _Hull:
    """The hull of ``points`` from their coordinates ``coords`` (k, dim) in the span they have."""
    if dim == 1:
        ends = [int(coords[:, 0].argmin()), int(coords[:, 0].argmax())]
        return _Hull(points[ends], np.array([[0, 1]], dtype=np.intp), 0.0, 1)
    h = ConvexHull(coords)
    simplices = np.asarray(h.simplices, dtype=np.intp)
    if dim == 3:
        simplices = np.concatenate(
            [simplices[:, [0, 1]], simplices[:, [1, 2]], simplices[:, [2, 0]]]
        )
    keep = np.unique(np.concatenate([h.vertices, simplices.ravel()]))
    index = np.full(len(points), -1, dtype=np.intp)
    index[keep] = np.arange(len(keep))
    edges = np.unique(np.sort(index[simplices], axis=1), axis=0)
    return _Hull(points[keep], edges, float(h.volume) if dim == 3 else 0.0, dim)


def _principal_axes(points: FloatArray) -> list[FloatArray]:
    """The three principal axes of ``points`` (largest spread first; any frame for one point)."""
    centred = points - points.mean(axis=0)
    if len(points) < 2 or not centred.any():
        return list(np.eye(3))
    # the 3 x 3 scatter matrix's eigenvectors (an SVD of the points with full_matrices would
    # build a k x k matrix: most of a mesh fit's time)
    _, vecs = np.linalg.eigh(centred.T @ centred)
    return list(vecs.T[::-1])


def _candidate_axes(v: FloatArray, axes: list[FloatArray]) -> list[FloatArray]:
    """The principal ``axes`` and the direction of the points' (approximate) diameter."""
    a = v[int(np.argmax(np.linalg.norm(v - v.mean(axis=0), axis=1)))]
    b = v[int(np.argmax(np.linalg.norm(v - a, axis=1)))]
    span = float(np.linalg.norm(b - a))
    return [*axes, (b - a) / span] if span > 0 else list(axes)


# ------------------------------------------------------------------ smallest enclosing circle


def _min_circle(xy: FloatArray) -> tuple[float, float]:
    """The centre of the smallest circle enclosing the 2-d points ``xy`` (Welzl, incremental,
    on the points' hull vertices in a fixed shuffled order)."""
    pts = xy
    if len(xy) > 3:
        try:
            pts = xy[ConvexHull(xy).vertices]
        except _QhullError:  # collinear or repeated: the circle of the points themselves
            pts = xy
    order = np.random.default_rng(_MC_SEED).permutation(len(pts))
    p = [(float(x), float(y)) for x, y in pts[order]]
    c, r2 = p[0], 0.0
    for i in range(1, len(p)):
        if _outside(p[i], c, r2):
            c, r2 = _circle_with(p[:i], p[i])
    return c


def _outside(p: tuple[float, float], c: tuple[float, float], r2: float) -> bool:
    return (p[0] - c[0]) ** 2 + (p[1] - c[1]) ** 2 > r2 * (1 + 1e-12)


def _circle_with(
    p: list[tuple[float, float]], q: tuple[float, float]
) -> tuple[tuple[float, float], float]:
    """The smallest circle enclosing ``p`` with ``q`` on its boundary."""
    c, r2 = q, 0.0
    for j in range(len(p)):
        if _outside(p[j], c, r2):
            c = ((q[0] + p[j][0]) / 2, (q[1] + p[j][1]) / 2)
            r2 = (q[0] - c[0]) ** 2 + (q[1] - c[1]) ** 2
            for k in range(j):
                if _outside(p[k], c, r2):
                    c, r2 = _circumcircle(q, p[j], p[k])
    return c, r2


def _circumcircle(
    a: tuple[float, float], b: tuple[float, float], c: tuple[float, float]
) -> tuple[tuple[float, float], float]:
    """The circle through three points (collinear: the one on the farthest pair as diameter)."""
    bx, by, cx, cy = b[0] - a[0], b[1] - a[1], c[0] - a[0], c[1] - a[1]
    d = 2.0 * (bx * cy - by * cx)
    b2, c2 = bx * bx + by * by, cx * cx + cy * cy
    if abs(d) <= 1e-14 * max(b2, c2, 1e-300):
        pairs = [(a, b), (a, c), (b, c)]
        u, v = max(pairs, key=lambda uv: (uv[0][0] - uv[1][0]) ** 2 + (uv[0][1] - uv[1][1]) ** 2)
        m = ((u[0] + v[0]) / 2, (u[1] + v[1]) / 2)
        return m, (u[0] - m[0]) ** 2 + (u[1] - m[1]) ** 2
    ux, uy = (cy * b2 - by * c2) / d, (bx * c2 - cx * b2) / d
    return (a[0] + ux, a[1] + uy), ux * ux + uy * uy


# ------------------------------------------------------------------------------ one capsule


def _ends(r: FloatArray, t: FloatArray, d: FloatArray) -> tuple[FloatArray, FloatArray]:
    """For each radius in ``r`` (q,): the tightest ends t0 = min(t + h), t1 = max(t - h)."""
    h = np.sqrt(np.maximum(r[:, None] ** 2 - d[None, :] ** 2, 0.0))
    return (t + h).min(axis=1), (t - h).max(axis=1)


def _volumes(r: FloatArray, t: FloatArray, d: FloatArray) -> FloatArray:
    t0, t1 = _ends(r, t, d)
    return np.asarray(np.pi * r**2 * np.maximum(t1 - t0, 0.0) + 4.0 / 3.0 * np.pi * r**3)


def _ends_one(r: float, t: FloatArray, d: FloatArray) -> tuple[float, float]:
    """The segment [a, b] on the line for radius ``r`` (a point where t0 >= t1: a sphere)."""
    t0, t1 = (float(x[0]) for x in _ends(np.array([r]), t, d))
    return (t0, t1) if t0 < t1 else ((t0 + t1) / 2, (t0 + t1) / 2)


def _best_radius(t: FloatArray, d: FloatArray) -> float:
    """The radius of least capsule volume for points at ``t`` along a line, ``d`` from it."""
    r0 = float(d.max())
    mid = (float(t.min()) + float(t.max())) / 2
    r_sphere = float(np.sqrt(((t - mid) ** 2 + d**2).max()))  # a sphere on the line: L = 0
    if r_sphere <= r0:
        return r0
    grid = r0 + (r_sphere - r0) * np.linspace(0.0, 1.0, _RADII) ** 2  # dense near r0: L drops
    v = _volumes(grid, t, d)
    k = int(v.argmin())
    lo, hi = float(grid[max(k - 1, 0)]), float(grid[min(k + 1, _RADII - 1)])
    res = minimize_scalar(
        lambda r: float(_volumes(np.array([r]), t, d)[0]),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-10 * r_sphere},
    )
    return float(res.x) if float(res.fun) < float(v[k]) else float(grid[k])


def _fit_on_axis(points: FloatArray, u: FloatArray) -> FittedCapsule:
    """The least-volume capsule along the unit direction ``u`` enclosing ``points``."""
    origin = points.mean(axis=0)
    x = points - origin
    e1, e2 = _perpendicular(u)
    yz = np.stack([x @ e1, x @ e2], axis=1)
    cy, cz = _min_circle(yz)
    t = x @ u
    d = np.hypot(yz[:, 0] - cy, yz[:, 1] - cz)
    r = _best_radius(t, d)
    a, b = _ends_one(r, t, d)
    base = origin + cy * e1 + cz * e2
    p0, p1 = base + a * u, base + b * u
    r = max(r, float(segment_distance(points, p0, p1).max()))
    return FittedCapsule(_tuple3(p0), _tuple3(p1), r)


def _fit_one(points: FloatArray, axes: Iterable[FloatArray]) -> FittedCapsule:
    """The least-volume capsule enclosing ``points`` over the candidate ``axes``."""
    fits = [_fit_on_axis(points, u / np.linalg.norm(u)) for u in axes]
    return min(fits, key=lambda c: c.volume)


# ----------------------------------------------------------------------------------- chains


def _best_chain(
    hull: _Hull,
    axes: list[FloatArray],
    max_pieces: int,
    split_gain: float,
    capsules: tuple[FittedCapsule, ...],
    volume: float,
) -> tuple[tuple[FittedCapsule, ...], float]:
    """The fewest capsules that each save more than ``split_gain`` over the best fit before."""
    for n in range(2, max_pieces + 1):
        chains = [_fit_chain(hull, u, n) for u in axes]
        volumes = [_union_volume(c) for c in chains]
        k = int(np.argmin(volumes))
        if volumes[k] < (1.0 - split_gain) * volume:
            capsules, volume = chains[k], volumes[k]
    return capsules, volume


def _fit_chain(hull: _Hull, u: FloatArray, n: int) -> tuple[FittedCapsule, ...]:
    """One capsule per slab of ``n`` equal slabs across ``u``, each enclosing its hull piece."""
    v = hull.vertices
    t = v @ u
    lo, hi = float(t.min()), float(t.max())
    planes = lo + (hi - lo) * np.arange(n + 1) / n
    planes[0], planes[-1] = lo, hi  # exactly: the extreme vertices lie in the end slabs
    cuts = [_crossings(hull, t, float(c)) for c in planes]
    pieces = []
    for j in range(n):
        inside = v[(t >= planes[j]) & (t <= planes[j + 1])]
        slab = np.concatenate([inside, cuts[j], cuts[j + 1]])
        pieces.append(_fit_one(slab, _candidate_axes(slab, _principal_axes(slab))))
    return tuple(pieces)


def _crossings(hull: _Hull, t: FloatArray, c: float) -> FloatArray:
    """Where the hull's edges cross the plane ``t == c`` (t: the vertices' coordinates)."""
    e = hull.edges
    ta, tb = t[e[:, 0]], t[e[:, 1]]
    cross = (np.minimum(ta, tb) < c) & (np.maximum(ta, tb) > c)
    a, b = hull.vertices[e[cross, 0]], hull.vertices[e[cross, 1]]
    w = (c - ta[cross]) / (tb[cross] - ta[cross])
    return np.asarray(a + w[:, None] * (b - a))


def _sample_inside(rng: np.random.Generator, cap: FittedCapsule, n: int) -> FloatArray:
    """``n`` points drawn uniformly inside the capsule, directly (no rejection): each in the
    cylinder with its share of the volume, else in the ball, whose half beyond the segment's
    middle moves to the far end (the two half balls are the caps)."""
    a, r, length = np.asarray(cap.p0), cap.radius, cap.length
    u = (np.asarray(cap.p1) - a) / length if length > 0 else np.array([0.0, 0.0, 1.0])
    e1, e2 = _perpendicular(u)
    in_cylinder = rng.random(n) * cap.volume < math.pi * r * r * length
    k = int(in_cylinder.sum())
    local = np.empty((n, 3))
    phi = rng.uniform(0.0, 2.0 * math.pi, k)
    rho = r * np.sqrt(rng.random(k))
    local[in_cylinder] = np.column_stack(
        [rng.uniform(0.0, length, k), rho * np.cos(phi), rho * np.sin(phi)]
    )
    ball = rng.normal(size=(n - k, 3))
    ball *= (r * np.cbrt(rng.random(n - k)) / np.linalg.norm(ball, axis=1))[:, None]
    ball[:, 0] += np.where(ball[:, 0] > 0, length, 0.0)
    local[~in_cylinder] = ball
    return np.asarray(a + local @ np.stack([u, e1, e2]))


def _union_volume(capsules: Sequence[FittedCapsule]) -> float:
    """The volume of the union: exact for one capsule, else the fixed-seed 1/count estimate."""
    if len(capsules) == 1:
        return capsules[0].volume
    rng = np.random.default_rng(_MC_SEED)
    total = 0.0
    for i, c in enumerate(capsules):
        if c.volume <= 0:
            continue
        x = _sample_inside(rng, c, _MC_SAMPLES)
        count = np.ones(len(x))
        for j, o in enumerate(capsules):
            if j != i:
                count += segment_distance(x, o.p0, o.p1) <= o.radius
        total += c.volume * float(np.mean(1.0 / count))
    return total


# ------------------------------------------------------------------------------- the result


def _cover(points: FloatArray, capsules: Sequence[FittedCapsule]) -> tuple[FittedCapsule, ...]:
    """The capsules, each grown where a point lies outside every one (rounding, or a hull qhull
    saw flatter than it is): the point goes to the capsule it is least outside."""
    dist = np.stack([segment_distance(points, c.p0, c.p1) for c in capsules])
    radii = np.array([c.radius for c in capsules])
    outside = (dist > radii[:, None]).all(axis=0)
    if not outside.any():
        return tuple(capsules)
    owner = np.argmin(dist - radii[:, None], axis=0)
    out = list(capsules)
    for i in np.unique(owner[outside]):
        r = max(out[i].radius, float(dist[i, outside & (owner == i)].max()))
        out[i] = FittedCapsule(out[i].p0, out[i].p1, r)
    return tuple(out)


def _finish(capsules: Sequence[FittedCapsule], hull_volume: float, margin: float) -> Fit:
    """The Fit, radii grown by ``margin``. The union encloses the shape, so its volume is at
    least ``hull_volume``: an estimate (or a rounding) below it is raised to it (excess >= 0)."""
    grown = tuple(FittedCapsule(c.p0, c.p1, c.radius + margin) for c in capsules)
    return Fit(grown, float(hull_volume), max(_union_volume(grown), float(hull_volume)))
