"""The obstacle registry and every kind's compiled kernels (numba) against its numpy methods.

For every kind of :data:`apf_mj.obstacles.ALL_KINDS`: ``DISTANCE_KERNEL`` equals
:meth:`~apf_mj.obstacles.Obstacle.distance` and ``NORMAL_KERNEL`` equals
:meth:`~apf_mj.obstacles.Obstacle.normals` at random obstacles and points (property-based,
derandomised), and the normal is the finite-difference gradient of the distance away from its
kinks; ``CAPSULE_KERNEL`` equals ``mujoco.mj_geomDistance`` between one capsule and the kind's
MuJoCo geometry. Also the literal gantry field's kernel against :class:`LiteralGantryField`.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from apf_mj.fields import LiteralGantryField, literal_force  # noqa: E402
from apf_mj.obstacles import (  # noqa: E402
    ALL_KINDS,
    KINDS,
    Box,
    Cylinder,
    Floor,
    Gantry,
    Obstacle,
    Sphere,
)
from apf_mj.obstacles.base import MAX_PACK, VALUE_KINDS  # noqa: E402

PROPERTY = settings(max_examples=150, derandomize=True, deadline=None, database=None)

coord = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
vec3 = st.tuples(coord, coord, coord)
length = st.floats(0.02, 1.0)
angle = st.floats(-math.pi, math.pi)


@st.composite
def spheres(draw):
    return Sphere(draw(vec3), draw(length))


@st.composite
def gantries(draw):
    axis = draw(vec3.filter(lambda v: max(abs(x) for x in v) > 0.05))
    bore = draw(st.floats(0.05, 0.8))
    wall = draw(st.floats(0.02, 0.5))
    return Gantry(draw(vec3), axis, bore, bore + wall, draw(length))


@st.composite
def boxes(draw):
    how = draw(st.sampled_from(["aligned", "euler", "quat"]))
    size = draw(st.tuples(length, length, length))
    if how == "euler":
        return Box(draw(vec3), size, euler_zyx=draw(st.tuples(angle, angle, angle)))
    if how == "quat":
        q = draw(st.tuples(coord, coord, coord, coord).filter(lambda q: max(map(abs, q)) > 0.05))
        return Box(draw(vec3), size, quat=q)
    return Box(draw(vec3), size)


@st.composite
def cylinders(draw):
    how = draw(st.sampled_from(["aligned", "euler", "quat"]))
    r, h = draw(length), draw(length)
    if how == "euler":
        return Cylinder(draw(vec3), r, h, euler_zyx=draw(st.tuples(angle, angle, angle)))
    if how == "quat":
        q = draw(st.tuples(coord, coord, coord, coord).filter(lambda q: max(map(abs, q)) > 0.05))
        return Cylinder(draw(vec3), r, h, quat=q)
    return Cylinder(draw(vec3), r, h)


@st.composite
def floors(draw):
    return Floor(draw(coord))


OBSTACLES = {
    Sphere: spheres(),
    Gantry: gantries(),
    Box: boxes(),
    Cylinder: cylinders(),
    Floor: floors(),
}


def test_every_kind_has_a_strategy():
    assert set(OBSTACLES) == set(ALL_KINDS)


@st.composite
def obstacle_and_point(draw, kind):
    """An obstacle of ``kind`` and a point near it: an offset from its centre (or, for a
    gantry and a box, also a point given in its own frame: on its axis, on a face)."""
    obs = draw(OBSTACLES[kind])
    centre = np.asarray(getattr(obs, "center", (0.0, 0.0, obs.height if kind is Floor else 0)))
    off = np.asarray(draw(st.tuples(*[st.floats(-2.0, 2.0)] * 3)))
    if kind in (Gantry, Box, Cylinder) and draw(st.booleans()):
        if kind in (Gantry, Cylinder) and draw(st.booleans()):
            off[:2] = 0.0  # on the axis
        return obs, obs.from_local(off)
    return obs, centre + off


def _kernel_distance(obs: Obstacle, p) -> float:
    return type(obs).DISTANCE_KERNEL(obs.pack(), float(p[0]), float(p[1]), float(p[2]))


def _kernel_normal(obs: Obstacle, p) -> np.ndarray:
    out = np.full(3, np.nan)
    type(obs).NORMAL_KERNEL(obs.pack(), float(p[0]), float(p[1]), float(p[2]), out)
    return out


def _near_kink(obs: Obstacle, p, eps: float) -> bool:
    """Whether the gradient jumps within ``eps`` of p (an edge, an axis, a medial plane)."""
    stencil = np.asarray(p) + eps * np.vstack([np.eye(3), -np.eye(3), np.zeros((1, 3))])
    n = obs.normals(stencil)
    return bool(np.abs(n[:-1] - n[-1]).max() > 1e-3)


# ---------------------------------------------------------------------------------------------
# The registry and the declarations.
def test_registry():
    assert list(KINDS) == ["sphere", "gantry", "box", "cylinder"]
    assert ALL_KINDS == (*KINDS.values(), Floor)
    for name, cls in KINDS.items():
        assert cls.KIND == name and issubclass(cls, Obstacle)
    assert Floor.KIND not in KINDS  # the scene always has a floor; no TOML type


@pytest.mark.parametrize("kind", ALL_KINDS, ids=lambda k: k.__name__)
def test_declarations(kind):
    fields = {f.name: f for f in dataclasses.fields(kind) if f.init}
    names = [p.name for p in kind.PARAMS]
    assert names == list(fields), "PARAMS in the order of the dataclass fields"
    for p in kind.PARAMS:
        assert p.size in VALUE_KINDS[p.kind]
        f = fields[p.name]
        if f.default is not dataclasses.MISSING:
            assert not p.required and p.default == f.default, p.name
        for other in p.excludes:
            assert kind.param(other).excludes == (p.name,)
    assert 0 < len(kind.PACK) <= MAX_PACK and len(set(kind.PACK)) == len(kind.PACK)
    for k in (kind.DISTANCE_KERNEL, kind.NORMAL_KERNEL, kind.CAPSULE_KERNEL):
        assert hasattr(k, "py_func"), "a numba dispatcher"
        assert type(k._cache).__name__ != "NullCache", "compiled with cache=True"


@pytest.mark.parametrize("kind", ALL_KINDS, ids=lambda k: k.__name__)
@given(data=st.data())
@PROPERTY
def test_pack_layout(kind, data):
    obs = data.draw(OBSTACLES[kind])
    prm = obs.pack()
    assert prm.dtype == np.float64 and prm.shape == (len(kind.PACK),)
    # The kernels read their named slots only: a padded parameter record gives the same values.
    padded = np.concatenate([prm, np.full(MAX_PACK - len(prm), np.nan)])
    p = (0.3, -0.2, 0.5)
    assert kind.DISTANCE_KERNEL(padded, *p) == kind.DISTANCE_KERNEL(prm, *p)


# ---------------------------------------------------------------------------------------------
# Kernels against the numpy methods.
@pytest.mark.parametrize("kind", ALL_KINDS, ids=lambda k: k.__name__)
@given(data=st.data())
@PROPERTY
def test_kernel_distance_equals_numpy(kind, data):
    obs, p = data.draw(obstacle_and_point(kind))
    assert _kernel_distance(obs, p) == pytest.approx(obs.distance(p), abs=1e-12)


@pytest.mark.parametrize("kind", ALL_KINDS, ids=lambda k: k.__name__)
@given(data=st.data())
@PROPERTY
def test_kernel_normal_equals_numpy(kind, data):
    obs, p = data.draw(obstacle_and_point(kind))
    got = _kernel_normal(obs, p)
    want = obs.normals(np.asarray(p)[None])[0]
    assert np.linalg.norm(got) == pytest.approx(1.0, abs=1e-12)
    # Rounding may tip a tie (a point on a medial plane) differently: only there may they differ.
    assert np.allclose(got, want, atol=1e-9) or _near_kink(obs, p, 1e-7)


@pytest.mark.parametrize("kind", ALL_KINDS, ids=lambda k: k.__name__)
@given(data=st.data())
@PROPERTY
def test_kernel_normal_is_the_distance_gradient(kind, data):
    obs, p = data.draw(obstacle_and_point(kind))
    h = 1e-6
    if _near_kink(obs, p, 4 * h):
        return
    e = np.eye(3)
    fd = np.array(
        [
            (_kernel_distance(obs, p + h * e[k]) - _kernel_distance(obs, p - h * e[k])) / (2 * h)
            for k in range(3)
        ]
    )
    np.testing.assert_allclose(_kernel_normal(obs, p), fd, atol=2e-5)


@pytest.mark.parametrize(
    "obs",
    [
        Sphere((0.1, 0.2, 0.3), 0.25),
        Gantry((0.1, -0.2, 0.4), (0.3, 1.0, 0.4), 0.4, 0.7, 0.3),
        Box((0.1, 0.2, 0.3), (0.3, 0.5, 0.2), euler_zyx=(0.4, -0.3, 0.2)),
        Cylinder((0.1, 0.2, 0.3), 0.2, 0.4, euler_zyx=(0.4, -0.3, 0.2)),
    ],
    ids=["sphere", "gantry", "box", "cylinder"],
)
def test_gradient_check_covers_most_points(obs):
    """The kink filter of the gradient test leaves most points in (it is not vacuous)."""
    pts = np.asarray(obs.center) + np.random.default_rng(0).uniform(-1.0, 1.0, (400, 3))
    kept = [p for p in pts if not _near_kink(obs, p, 4e-6)]
    assert len(kept) > 0.95 * len(pts)


# ---------------------------------------------------------------------------------------------
# The literal gantry field, compiled (apf_mj/fields/gantry.py).
@given(data=st.data())
@PROPERTY
def test_literal_force_kernel_equals_the_literal_field(data):
    g = data.draw(gantries())
    local = data.draw(st.tuples(*[st.floats(-1.5, 1.5)] * 3))
    # The literal field's regions meet at the faces (axial +-L/2) and the two walls, and its
    # component-wise terms pick a side on the symmetry planes (a local coordinate 0); a point on
    # such a boundary falls on either side with the last bit of rounding (hypothesis found one
    # exactly on the face plane, and one at x = z = 0), so those points are not a property of
    # the two codes.
    radial = float(np.hypot(local[0], local[1])) * g.outer_radius
    hypothesis.assume(abs(abs(local[2]) - 0.5) > 1e-9)
    hypothesis.assume(min(abs(c) for c in local) > 1e-9)
    hypothesis.assume(min(abs(radial - g.bore_radius), abs(radial - g.outer_radius)) > 1e-9)
    p = g.from_local(np.asarray(local) * [g.outer_radius, g.outer_radius, g.length])
    radius = data.draw(st.floats(0.0, 0.06))
    k_rep = data.draw(st.floats(1e-4, 1e-2))
    clear = np.array([g.distance(p) - radius])
    want = LiteralGantryField(g).force(p[None], clear, np.array([radius]), k_rep)[0]
    got = np.full(3, np.nan)
    literal_force(g.pack(), *map(float, p), radius, k_rep, got)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# The exact capsule clearance to the MuJoCo geometry (CAPSULE_KERNEL) against mj_geomDistance.
@st.composite
def mujoco_obstacles(draw, kind):
    """An obstacle of ``kind``; a gantry with any number of sector prisms and a tilted axis."""
    if kind is Gantry:
        g = draw(gantries())
        return dataclasses.replace(g, segments=draw(st.sampled_from([3, 4, 7, 32, 101, 256])))
    return draw(OBSTACLES[kind])


def _one_capsule_scene(obs, a, b, radius):
    """A model of one static capsule (axis a-b) and ``obs``'s MuJoCo geometry; (model, the
    capsule geom, the obstacle's geoms)."""
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(
        name="capsule",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[*map(float, a), *map(float, b)],
        size=[radius, 0.0, 0.0],
    )
    if isinstance(obs, Floor):
        spec.worldbody.add_geom(
            name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1], pos=[0, 0, obs.height]
        )
    else:
        obs.add_to_spec(spec, "obstacle")
    m = spec.compile()
    cap = m.geom("capsule").id
    return m, cap, [g for g in range(m.ngeom) if g != cap]


@pytest.mark.parametrize("kind", ALL_KINDS, ids=lambda k: k.__name__)
@given(data=st.data())
@PROPERTY
def test_capsule_kernel_equals_mujoco_geom_distance(kind, data):
    """One capsule near one obstacle: the kernel is MuJoCo's distance to 1e-6 m where they are
    apart (MuJoCo's mesh vertices are float32), <= 0 where MuJoCo finds them overlapping; with
    a finite cull it decides clearance >= cull as the exact value does."""
    obs = data.draw(mujoco_obstacles(kind))
    centre = np.asarray(getattr(obs, "center", (0.0, 0.0, obs.height if kind is Floor else 0)))
    mid = centre + np.asarray(data.draw(st.tuples(*[st.floats(-1.2, 1.2)] * 3)))
    axis = np.asarray(data.draw(vec3.filter(lambda v: max(abs(x) for x in v) > 0.05)))
    half = data.draw(st.floats(0.005, 0.4))
    radius = data.draw(st.floats(0.005, 0.1))
    a = mid - half * axis / np.linalg.norm(axis)
    b = mid + half * axis / np.linalg.norm(axis)
    m, cap, geoms = _one_capsule_scene(obs, a, b, radius)
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    distmax = 3.0
    mj = min(mujoco.mj_geomDistance(m, d, cap, g, distmax, None) for g in geoms)
    prm = obs.pack()
    ours = kind.CAPSULE_KERNEL(prm, *map(float, a), *map(float, b), radius, math.inf)
    if mj < 0.0:
        assert ours < 1e-6
    elif mj < distmax:
        assert ours == pytest.approx(mj, abs=1e-6)
    for cull in (ours - 1e-3, ours + 1e-3, 0.02):
        v = kind.CAPSULE_KERNEL(prm, *map(float, a), *map(float, b), radius, cull)
        assert (v >= cull) == (ours >= cull)
        assert (cull <= v <= ours) if ours >= cull else (ours <= v < cull)
