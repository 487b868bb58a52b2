"""apf_mj.robots.capsule_fit: the fitted capsules enclose what they are fitted to (every vertex
of random clouds and of the Jaco's collision meshes, the whole convex hull for a chain, densely
sampled primitive surfaces at random poses), the degenerate inputs, the bad ones, and tightness
figures (an exact capsule, a long thin box, an L-shaped set split into a chain)."""

from __future__ import annotations

import importlib.util
import math
import struct
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.spatial import ConvexHull, Delaunay

from apf_mj.errors import ApfMjValueError
from apf_mj.robots.capsule_fit import (
    PRIMITIVE_SHAPES,
    Fit,
    FittedCapsule,
    enclosed,
    fit_points,
    fit_primitive,
    segment_distance,
)

TOL = 1e-9  # [m] the enclosure's slack
_DM_CONTROL = importlib.util.find_spec("dm_control")
KINOVA = (
    Path(_DM_CONTROL.origin).parent / "third_party" / "kinova"
    if _DM_CONTROL is not None and _DM_CONTROL.origin is not None
    else Path("/nonexistent")
)


def _outside(points: np.ndarray, fit: Fit) -> float:
    """How far [m] the worst point lies outside every capsule (<= 0: all inside), computed
    independently of the module (dense sampling of each segment would do too)."""
    p = np.asarray(points, dtype=float)
    gaps = []
    for c in fit.capsules:
        a, b = np.asarray(c.p0), np.asarray(c.p1)
        ab = b - a
        n2 = float(ab @ ab)
        s = np.clip((p - a) @ ab / n2, 0, 1) if n2 > 0 else np.zeros(len(p))
        gaps.append(np.linalg.norm(p - a - s[:, None] * ab, axis=1) - c.radius)
    return float(np.min(gaps, axis=0).max())


def _check(points: np.ndarray, fit: Fit) -> None:
    assert enclosed(points, fit, tol=TOL)
    assert _outside(points, fit) <= TOL
    assert fit.excess >= 0 and not math.isnan(fit.excess)
    assert fit.capsule_volume >= fit.hull_volume >= 0
    assert all(c.radius >= 0 and np.isfinite([*c.p0, *c.p1, c.radius]).all() for c in fit.capsules)


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _random_quat(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def _hull_samples(points: np.ndarray, rng: np.random.Generator, n: int = 20_000) -> np.ndarray:
    """Points inside the convex hull (uniform in its box, kept inside) and on its facets."""
    hull = ConvexHull(points)
    inside = Delaunay(points[hull.vertices])
    x = rng.uniform(points.min(axis=0), points.max(axis=0), size=(n, 3))
    x = x[inside.find_simplex(x) >= 0]
    tri = points[np.repeat(hull.simplices, 20, axis=0)]
    w = rng.dirichlet(np.ones(3), size=len(tri))
    return np.concatenate([x, np.einsum("ni,nij->nj", w, tri), points[hull.vertices]])


# ---------------------------------------------------------------------------------------------
# segment_distance, enclosed.
def test_segment_distance_against_a_sampled_segment():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(60, 3))
    a, b = rng.normal(size=3), rng.normal(size=3)
    line = a + np.linspace(0, 1, 20_001)[:, None] * (b - a)
    brute = np.array([np.linalg.norm(line - x, axis=1).min() for x in p])
    d = segment_distance(p, a, b)
    assert d.shape == (60,)
    assert (d <= brute + 1e-12).all() and (brute - d).max() < 1e-3
    np.testing.assert_allclose(segment_distance(p, a, a), np.linalg.norm(p - a, axis=1))


def test_enclosed_takes_a_fit_or_capsules():
    cap = FittedCapsule((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.5)
    assert cap.length == pytest.approx(1.0)
    assert cap.volume == pytest.approx(math.pi * 0.25 + 4 / 3 * math.pi * 0.125)
    pts = np.array([[1.5, 0.0, 0.0], [0.5, 0.5, 0.0]])
    assert enclosed(pts, [cap]) and enclosed(pts, iter([cap]))
    assert enclosed(pts, Fit((cap,), 0.0, cap.volume))
    assert not enclosed([[1.5 + 1e-6, 0.0, 0.0]], [cap])
    assert enclosed([[1.5 + 1e-6, 0.0, 0.0]], [cap], tol=1e-5)


# ---------------------------------------------------------------------------------------------
# Point sets.
@pytest.mark.parametrize("seed", range(4))
def test_random_clouds_enclosed(seed):
    rng = np.random.default_rng(seed)
    k = int(rng.integers(4, 400))
    scales = rng.uniform(0.005, 0.5, 3)
    p = (rng.normal(size=(k, 3)) * scales) @ _rotation(rng).T + rng.normal(size=3)
    fit = fit_points(p)
    _check(p, fit)
    assert np.isfinite(fit.excess)
    if fit.pieces > 1:  # a chain encloses the whole hull, not only the vertices
        assert _outside(_hull_samples(p, rng), fit) <= TOL


def test_uniform_cube_and_ball():
    rng = np.random.default_rng(1)
    cube = rng.uniform(-0.1, 0.1, (500, 3))
    ball = rng.normal(size=(500, 3))
    ball /= np.linalg.norm(ball, axis=1)[:, None]
    for p in (cube, ball):
        fit = fit_points(p)
        _check(p, fit)
        assert fit.pieces == 1
    assert fit_points(ball).excess < 0.1  # a sphere's points: nearly their own sphere


def test_chain_for_an_l_shape():
    rng = np.random.default_rng(2)
    arm_x = rng.uniform(0, 1, (300, 3)) * [0.5, 0.05, 0.05]
    arm_y = rng.uniform(0, 1, (300, 3)) * [0.05, 0.5, 0.05]
    p = np.concatenate([arm_x, arm_y]) @ _rotation(rng).T + [0.3, -0.2, 0.1]
    chain, single = fit_points(p), fit_points(p, max_pieces=1)
    _check(p, chain)
    _check(p, single)
    assert single.pieces == 1
    assert chain.pieces >= 2
    assert chain.excess < single.excess
    assert chain.hull_volume == pytest.approx(single.hull_volume)
    assert _outside(_hull_samples(p, rng), chain) <= TOL
    assert fit_points(p, max_pieces=2).pieces == 2


def test_margin_and_reproducibility():
    rng = np.random.default_rng(3)
    p = rng.normal(size=(100, 3)) * [0.3, 0.05, 0.05]
    a, b = fit_points(p), fit_points(p, margin=0.01)
    assert a == fit_points(p)  # a fixed seed: the same fit
    assert a.pieces == b.pieces
    for ca, cb in zip(a.capsules, b.capsules):
        assert cb.radius == pytest.approx(ca.radius + 0.01)
        assert (ca.p0, ca.p1) == (cb.p0, cb.p1)
    assert b.capsule_volume > a.capsule_volume


# ---------------------------------------------------------------------------------------------
# Degenerate point sets.
def test_one_point_and_duplicates():
    for p in ([[0.1, -0.2, 0.3]], np.tile([[0.1, -0.2, 0.3]], (50, 1))):
        fit = fit_points(p)
        _check(np.asarray(p), fit)
        assert fit.pieces == 1
        assert fit.capsules[0].radius == 0 and fit.capsules[0].length == 0
        assert fit.hull_volume == 0 and fit.excess == 0
    rng = np.random.default_rng(4)
    p = np.repeat(rng.normal(size=(12, 3)), 7, axis=0)  # every point 7 times
    once, repeated = fit_points(np.unique(p, axis=0)), fit_points(p)
    _check(p, repeated)
    assert repeated.pieces == once.pieces
    assert repeated.capsule_volume == pytest.approx(once.capsule_volume, rel=1e-3)


@pytest.mark.parametrize("k", [2, 3, 4, 5])
def test_few_points(k):
    rng = np.random.default_rng(k)
    p = rng.normal(size=(k, 3))
    fit = fit_points(p)
    _check(p, fit)
    if k == 2:  # a segment: one capsule of radius ~0
        assert fit.pieces == 1 and fit.capsules[0].radius < 1e-12
    if k <= 3:
        assert fit.hull_volume == 0 and fit.excess == math.inf


def test_collinear_points():
    rng = np.random.default_rng(5)
    d = rng.normal(size=3)
    p = rng.normal(size=3) + rng.uniform(-2, 2, (40, 1)) * d
    fit = fit_points(p)
    _check(p, fit)
    assert fit.pieces == 1
    assert fit.capsules[0].radius < 1e-12
    assert fit.capsules[0].length == pytest.approx(np.ptp(p @ d) / np.linalg.norm(d))
    p2 = p + rng.normal(size=p.shape) * 1e-12  # nearly collinear
    _check(p2, fit_points(p2))


def test_coplanar_points():
    rng = np.random.default_rng(6)
    flat = np.column_stack([rng.uniform(-0.2, 0.2, (100, 2)) * [1, 0.3], np.zeros(100)])
    for noise in (0.0, 1e-13):
        p = (flat + rng.normal(size=flat.shape) * noise) @ _rotation(rng).T + [1, 2, 3]
        fit = fit_points(p)
        _check(p, fit)
        assert fit.hull_volume == 0 and fit.excess == math.inf  # no volume to compare with
    disc = rng.normal(size=(300, 2))
    disc = np.column_stack([disc / np.linalg.norm(disc, axis=1)[:, None] * 0.1, np.zeros(300)])
    _check(disc, fit_points(disc))  # a chain may be smaller than the disc's sphere
    fit = fit_points(disc, max_pieces=1)
    _check(disc, fit)
    assert fit.capsules[0].radius == pytest.approx(0.1, rel=1e-6)
    assert fit.capsules[0].length < 1e-6
    plate = np.concatenate([flat, flat + [0, 0, 1e-3]])  # a thin plate with a volume
    fit = fit_points(plate)
    _check(plate, fit)
    assert np.isfinite(fit.excess)


def test_far_from_the_origin():
    rng = np.random.default_rng(7)
    p = rng.normal(size=(200, 3)) * [0.2, 0.03, 0.02] + 1e3
    fit = fit_points(p)
    assert enclosed(p, fit, tol=1e-9)


# ---------------------------------------------------------------------------------------------
# Bad input.
@pytest.mark.parametrize(
    "points",
    [
        [[0.0, 0.0, np.nan]],
        [[0.0, np.inf, 0.0], [1.0, 1.0, 1.0]],
        np.zeros((0, 3)),
        [],
        [0.0, 0.0, 0.0],
        np.zeros((4, 2)),
        np.zeros((2, 3, 3)),
        [["a", "b", "c"]],
        None,
    ],
)
def test_bad_points(points):
    with pytest.raises(ApfMjValueError, match="points"):
        fit_points(points)


@pytest.mark.parametrize(
    "options",
    [
        {"max_pieces": 0},
        {"max_pieces": 2.0},
        {"max_pieces": True},
        {"split_gain": 1.0},
        {"split_gain": -0.1},
        {"split_gain": math.nan},
        {"split_gain": "0.2"},
        {"margin": -1e-3},
        {"margin": math.inf},
        {"margin": None},
    ],
)
def test_bad_options(options):
    with pytest.raises(ValueError, match=next(iter(options))):
        fit_points(np.eye(3), **options)


@pytest.mark.parametrize(
    ("args", "what"),
    [
        (("mesh", (0.1,)), "shape"),
        (("ellipsoid", (0.1, 0.2, 0.3)), "shape"),
        ((["box"], (0.1, 0.2, 0.3)), "shape"),
        (("box", (0.1, 0.2)), "size"),
        (("capsule", (0.1,)), "size"),
        (("sphere", ()), "size"),
        (("sphere", (-0.1,)), "size"),
        (("cylinder", (0.1, np.nan)), "size"),
        (("cylinder", ("a", "b")), "size"),
        (("sphere", (0.1,), (0.0, 0.0)), "pos"),
        (("sphere", (0.1,), (0.0, np.inf, 0.0)), "pos"),
        (("sphere", (0.1,), (0, 0, 0), (0, 0, 0, 0)), "quat"),
        (("sphere", (0.1,), (0, 0, 0), (1, 0, 0)), "quat"),
        (("sphere", (0.1,), (0, 0, 0), (1, 0, np.nan, 0)), "quat"),
    ],
)
def test_bad_primitives(args, what):
    with pytest.raises(ApfMjValueError, match=what):
        fit_primitive(*args)
    with pytest.raises(ApfMjValueError, match="margin"):
        fit_primitive("sphere", (0.1,), margin=-1.0)


# ---------------------------------------------------------------------------------------------
# Primitives.
def _surface(shape: str, size: np.ndarray, rng: np.random.Generator, n: int = 6000) -> np.ndarray:
    """Points on the surface of a primitive in its own frame (MuJoCo's size convention)."""
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    if shape == "sphere":
        return size[0] * u
    if shape == "box":
        x = rng.uniform(-1, 1, (n, 3))
        face = rng.integers(0, 3, n)
        x[np.arange(n), face] = rng.choice([-1.0, 1.0], n)
        corners = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)])
        return np.concatenate([x, corners]) * size[:3]
    r, h = size[0], size[1]
    phi = rng.uniform(0, 2 * np.pi, n)
    ring = np.column_stack([np.cos(phi), np.sin(phi)])
    side = np.column_stack([r * ring, rng.uniform(-h, h, n)])
    rims = np.column_stack([r * ring, h * rng.choice([-1.0, 1.0], n)])
    if shape == "capsule":
        caps = r * u + np.outer(np.sign(u[:, 2]) * h, [0, 0, 1])
        return np.concatenate([side, rims, caps])
    disc = np.column_stack([r * np.sqrt(rng.uniform(0, 1, n))[:, None] * ring, rims[:, 2]])
    return np.concatenate([side, rims, disc])  # the cylinder


def _placed(local: np.ndarray, pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    return np.asarray(local @ rot.reshape(3, 3).T + pos)


def _exact_volume(shape: str, s: np.ndarray) -> float:
    return {
        "sphere": lambda: 4 / 3 * math.pi * s[0] ** 3,
        "capsule": lambda: math.pi * s[0] ** 2 * 2 * s[1] + 4 / 3 * math.pi * s[0] ** 3,
        "cylinder": lambda: math.pi * s[0] ** 2 * 2 * s[1],
        "box": lambda: 8 * s[0] * s[1] * s[2],
    }[shape]()


@pytest.mark.parametrize("shape", PRIMITIVE_SHAPES)
@pytest.mark.parametrize("tight", [False, True])
def test_primitives_enclosed_at_random_poses(shape, tight):
    rng = np.random.default_rng(10 + 2 * PRIMITIVE_SHAPES.index(shape) + tight)
    for _ in range(5):
        size = rng.uniform(0.005, 0.3, 3)
        size[rng.integers(0, 3)] *= rng.choice([1.0, 10.0, 0.05])  # long, flat, or not
        pos, quat = rng.normal(size=3) * 0.5, rng.normal(size=4) * rng.uniform(0.1, 10)
        fit = fit_primitive(shape, size, pos, quat, tight=tight)
        surface = _placed(_surface(shape, size, rng), pos, quat / np.linalg.norm(quat))
        _check(surface, fit)
        assert fit.pieces == 1
        assert np.isfinite(fit.excess)
        assert fit.hull_volume == pytest.approx(_exact_volume(shape, size[:3]))


def test_primitive_exact_fits():
    rng = np.random.default_rng(8)
    for _ in range(5):
        r, h = rng.uniform(0.01, 0.2, 2)
        pos, quat = rng.normal(size=3), _random_quat(rng)
        fit = fit_primitive("capsule", (r, h, 123.0), pos, quat)
        assert fit.excess == pytest.approx(0.0, abs=1e-12)
        (c,) = fit.capsules
        axis = np.zeros(9)
        mujoco.mju_quat2Mat(axis, quat)
        z = axis.reshape(3, 3)[:, 2]
        np.testing.assert_allclose(c.p0, pos - h * z, atol=1e-12)
        np.testing.assert_allclose(c.p1, pos + h * z, atol=1e-12)
        assert c.radius == r
        sphere = fit_primitive("sphere", (r,), pos, quat)
        assert sphere.excess == pytest.approx(0.0, abs=1e-12)
        assert sphere.capsules[0].p0 == sphere.capsules[0].p1 == tuple(pos)
    fat = fit_primitive("capsule", (0.1, 0.0))  # a sphere as a capsule
    assert fat.excess == pytest.approx(0.0, abs=1e-12)


def test_cylinder_and_box_tightness():
    # the cylinder's own capsule: 2 r / (3 h) more; the tight one trades radius for length
    loose = fit_primitive("cylinder", (0.1, 0.05))
    tight = fit_primitive("cylinder", (0.1, 0.05), tight=True)
    assert loose.excess == pytest.approx(2 * 0.1 / (3 * 0.05))
    assert tight.excess < loose.excess
    long_loose = fit_primitive("cylinder", (0.02, 0.5))
    assert long_loose.excess == pytest.approx(2 * 0.02 / (3 * 0.5))
    assert fit_primitive("cylinder", (0.02, 0.5), tight=True).excess <= long_loose.excess + 1e-12
    # a long thin box: its square section in a circle costs pi / 2 - 1 = 57 %, the ends a little
    box = fit_primitive(
        "box", (0.02, 0.02, 0.5), (0.1, 0.2, 0.3), _random_quat(np.random.default_rng(9))
    )
    assert math.pi / 2 - 1 <= box.excess < 0.65
    assert box.capsules[0].length == pytest.approx(1.0, abs=0.01)
    cube = fit_primitive("box", (0.1, 0.1, 0.1))
    assert 0 < cube.excess < math.pi * math.sqrt(3) / 2 - 1  # better than the corner sphere
    flat = fit_primitive("box", (0.2, 0.2, 0.0))  # a plate: no volume
    assert flat.excess == math.inf and fit_primitive("box", (0, 0, 0)).excess == 0
    assert fit_primitive("cylinder", (0.1, 0.2), margin=0.01).capsules[0].radius == pytest.approx(
        0.11
    )


# ---------------------------------------------------------------------------------------------
# The Jaco's collision meshes.
def _mesh_vertices(xml: Path) -> dict[str, np.ndarray]:
    model = mujoco.MjModel.from_xml_path(str(xml))
    out = {}
    for i in range(model.nmesh):
        a, n = model.mesh_vertadr[i], model.mesh_vertnum[i]
        out[model.mesh(i).name] = np.asarray(model.mesh_vert[a : a + n], dtype=float)
    return out


def _stl_vertices(path: Path) -> np.ndarray:
    """The vertices of a binary STL file, in the file's frame (MuJoCo recentres its copy)."""
    data = path.read_bytes()
    (count,) = struct.unpack_from("<I", data, 80)
    rec = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    tri = np.frombuffer(data, dtype=rec, count=count, offset=84)["v"]
    return np.unique(tri.reshape(-1, 3).astype(float), axis=0)


@pytest.fixture(scope="module")
def jaco_meshes():
    if not (KINOVA / "jaco_arm.xml").exists():
        pytest.skip("dm_control's Kinova Jaco files are not installed")
    meshes = _mesh_vertices(KINOVA / "jaco_arm.xml")
    meshes.update(_mesh_vertices(KINOVA / "jaco_hand.xml"))
    return meshes


def test_jaco_meshes_enclosed(jaco_meshes):
    assert len(jaco_meshes) >= 5
    for name, v in jaco_meshes.items():
        fit = fit_points(v)
        _check(v, fit)
        assert np.isfinite(fit.excess), name
        assert fit.excess < 2.0, (name, fit.excess)
        assert fit.hull_volume == pytest.approx(ConvexHull(v).volume, rel=1e-6)


def test_jaco_stl_files_enclosed(jaco_meshes):
    for name in ("arm", "finger_distal"):
        v = _stl_vertices(KINOVA / "meshes_decimated" / f"{name}.stl")
        assert len(v) >= 100
        fit = fit_points(v, margin=0.002)
        _check(v, fit)
        # the file's frame or MuJoCo's: the same shape, the same volume
        assert fit.hull_volume == pytest.approx(ConvexHull(jaco_meshes[name]).volume, rel=1e-4)
