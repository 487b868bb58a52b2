"""Obstacle geometry: exact analytic distances versus independent references and MuJoCo."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from apf_mj.obstacles import Gantry, Obstacle, Sphere, capsule_points

PAPER_GANTRY = Gantry(
    center=(0.65, 0.6, 0.2), axis=(0, 1, 0), bore_radius=0.5, outer_radius=0.9, length=0.5
)
TILTED_GANTRY = Gantry(
    center=(0.1, -0.2, 0.5),
    axis=(0.3, 1.0, 0.4),
    bore_radius=0.4,
    outer_radius=0.7,
    length=0.3,
    segments=24,
)
GANTRIES = [PAPER_GANTRY, TILTED_GANTRY]
GANTRY_IDS = ["paper", "tilted"]
SPHERE = Sphere(center=(0.4, -0.1, 0.6), radius=0.15)

# Capsules of the test scenes: (radius, half-length) [m], one free body each.
CAPSULES = [(0.05, 0.15), (0.03, 0.08), (0.06, 0.25)]
FAR = np.array([100.0, 100.0, 100.0])


# --------------------------------------------------------------------------------------------
# Test scene: the obstacle (via add_to_spec) plus robot-like capsules on free bodies.
# (Not mocap bodies: those are welded to the world, and MuJoCo skips world-world contacts.)
# --------------------------------------------------------------------------------------------


class Scene:
    def __init__(self, obstacle: Obstacle, name: str = "obs"):
        spec = mujoco.MjSpec()
        obstacle.add_to_spec(spec, name)
        for i, (rad, half) in enumerate(CAPSULES):
            body = spec.worldbody.add_body(name=f"cap{i}")
            body.add_freejoint()
            body.add_geom(
                name=f"cap{i}",
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                size=[rad, half, 0],
                contype=1,
                conaffinity=2,
            )
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.cap_geoms = [
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"cap{i}") for i in range(len(CAPSULES))
        ]
        obs_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        self.obs_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == obs_body]
        self.reset()

    def reset(self):
        for i in range(len(CAPSULES)):
            self.data.qpos[7 * i : 7 * i + 7] = [*(FAR + 3 * i), 1, 0, 0, 0]

    def place(self, i: int, p0, p1):
        """Put capsule i on the segment p0-p1 (its length must be the capsule's)."""
        p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
        v = p1 - p0
        assert abs(np.linalg.norm(v) - 2 * CAPSULES[i][1]) < 1e-9
        q = np.empty(4)
        mujoco.mju_quatZ2Vec(q, v / np.linalg.norm(v))
        self.data.qpos[7 * i : 7 * i + 3] = 0.5 * (p0 + p1)
        self.data.qpos[7 * i + 3 : 7 * i + 7] = q
        mujoco.mj_forward(self.model, self.data)

    def contacts(self, i: int) -> list[float]:
        """Contact distances between capsule i and the obstacle."""
        out = []
        for c in self.data.contact[: self.data.ncon]:
            pair = {int(c.geom1), int(c.geom2)}
            if self.cap_geoms[i] in pair and pair & set(self.obs_geoms):
                out.append(float(c.dist))
        return out

    def mj_distance(self, i: int, distmax: float = 10.0) -> float:
        ft = np.zeros(6)
        return min(
            mujoco.mj_geomDistance(self.model, self.data, self.cap_geoms[i], g, distmax, ft)
            for g in self.obs_geoms
        )


@pytest.fixture(scope="module", params=range(len(GANTRIES)), ids=GANTRY_IDS)
def gantry_scene(request):
    g = GANTRIES[request.param]
    return g, Scene(g)


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _segment(g: Gantry, a_local, b_local, i: int):
    """World end points of a capsule-i segment starting at local a, pointing toward local b."""
    a = np.asarray(a_local, float)
    b = a + 2 * CAPSULES[i][1] * _unit(np.asarray(b_local, float) - a)
    return g.from_local(a), g.from_local(b)


def _random_unit(rng, n=None):
    v = rng.normal(size=(3,) if n is None else (n, 3))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# --------------------------------------------------------------------------------------------
# Independent references.
# --------------------------------------------------------------------------------------------


def _seg_dist_2d(p, a, b):
    ab = b - a
    t = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def _rect_reference(g: Gantry, points):
    """Signed distance from the 2-D rectangle's four edges (as segments), sign by containment."""
    q = (np.asarray(points) - np.asarray(g.center)) @ g.rotation
    rz = np.column_stack([np.hypot(q[:, 0], q[:, 1]), q[:, 2]])
    r0, r1, h = g.bore_radius, g.outer_radius, g.length / 2
    corners = [np.array(c, float) for c in [(r0, -h), (r1, -h), (r1, h), (r0, h)]]
    d = np.min([_seg_dist_2d(rz, corners[k], corners[(k + 1) % 4]) for k in range(4)], axis=0)
    inside = (rz[:, 0] > r0) & (rz[:, 0] < r1) & (np.abs(rz[:, 1]) < h)
    return np.where(inside, -d, d)


def _gantry_surface_samples(g: Gantry, n_ang=720, dz=0.004, dr=0.004):
    """World points densely covering the gantry's four surfaces."""
    ang = np.linspace(0, 2 * np.pi, n_ang, endpoint=False)
    h = g.length / 2
    zs = np.linspace(-h, h, int(g.length / dz) + 1)
    rs = np.linspace(g.bore_radius, g.outer_radius, int((g.outer_radius - g.bore_radius) / dr) + 1)
    rings = [
        (np.full_like(zs, g.bore_radius), zs),
        (np.full_like(zs, g.outer_radius), zs),
        (rs, np.full_like(rs, -h)),
        (rs, np.full_like(rs, h)),
    ]
    pts = []
    for r, z in rings:
        rr, aa = np.meshgrid(r, ang)
        zz, _ = np.meshgrid(z, ang)
        pts.append(
            np.column_stack([(rr * np.cos(aa)).ravel(), (rr * np.sin(aa)).ravel(), zz.ravel()])
        )
    return g.from_local(np.concatenate(pts))


def _gantry_query_points(g: Gantry, rng, n):
    """Points around the gantry in local cylindrical coordinates, incl. axis and corner cases."""
    r = rng.uniform(0, 1.5 * g.outer_radius, n)
    r[: n // 10] = 0.0  # on the axis
    z = rng.uniform(-1.5 * g.length, 1.5 * g.length, n)
    a = rng.uniform(0, 2 * np.pi, n)
    local = np.column_stack([r * np.cos(a), r * np.sin(a), z])
    h = g.length / 2
    special = np.array(
        [
            [g.bore_radius, 0, -h],
            [0, g.outer_radius, h],
            [0, 0, 0],
            [0.5 * (g.bore_radius + g.outer_radius), 0, 0],
            [0, 0, 2 * h],
        ]
    )
    return g.from_local(np.concatenate([local, special]))


# --------------------------------------------------------------------------------------------
# API, frames and validation.
# --------------------------------------------------------------------------------------------


def test_capsule_points():
    p = capsule_points([0, 0, 0], [1, 2, 3], 5)
    assert p.shape == (5, 3)
    np.testing.assert_allclose(p[0], [0, 0, 0])
    np.testing.assert_allclose(p[-1], [1, 2, 3])
    np.testing.assert_allclose(np.diff(p, axis=0), np.tile([0.25, 0.5, 0.75], (4, 1)))


@pytest.mark.parametrize("g", GANTRIES, ids=GANTRY_IDS)
def test_gantry_frame(g):
    rot = g.rotation
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0)
    np.testing.assert_allclose(rot[:, 2], g.axis)
    assert np.linalg.norm(g.axis) == pytest.approx(1.0)
    np.testing.assert_allclose(g.to_local(g.center), 0.0, atol=1e-15)
    np.testing.assert_allclose(g.to_local(np.add(g.center, g.axis)), [0, 0, 1], atol=1e-12)
    pts = np.random.default_rng(0).normal(size=(7, 3))
    np.testing.assert_allclose(g.from_local(g.to_local(pts)), pts, atol=1e-12)
    # The body quaternion is the same rotation.
    m = np.empty(9)
    mujoco.mju_quat2Mat(m, g.quat)
    np.testing.assert_allclose(m.reshape(3, 3), rot, atol=1e-12)


def test_gantry_axis_normalised_and_paper_frame():
    g = Gantry((0.65, 0.6, 0.2), (0, 2.0, 0), 0.5, 0.9, 0.5)
    assert g.axis == (0.0, 1.0, 0.0)
    assert g == PAPER_GANTRY and hash(g) == hash(PAPER_GANTRY)
    np.testing.assert_allclose(g.rotation, [[1, 0, 0], [0, 0, 1], [0, -1, 0]], atol=1e-15)
    assert g.chord_error_inner == pytest.approx(0.5 * (1 - math.cos(math.pi / 32)))
    assert g.chord_error_outer == pytest.approx(0.9 * (1 / math.cos(math.pi / 32) - 1))
    assert 0.0024 < g.chord_error_inner < 0.0025


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: Sphere((0, 0, 0), -0.1), "Sphere.radius"),
        (lambda: Sphere((0, 0, 0), 0.0), "Sphere.radius"),
        (lambda: Sphere((0, 0, 0), float("nan")), "Sphere.radius"),
        (lambda: Sphere((0, float("nan"), 0), 0.1), "Sphere.center"),
        (lambda: Sphere((0, 0), 0.1), "Sphere.center"),
        (lambda: Gantry((0, 0, 0), (0, 1, 0), 0.9, 0.5, 0.5), "bore_radius"),
        (lambda: Gantry((0, 0, 0), (0, 1, 0), 0.5, 0.5, 0.5), "bore_radius"),
        (lambda: Gantry((0, 0, 0), (0, 1, 0), -0.5, 0.9, 0.5), "Gantry.bore_radius"),
        (lambda: Gantry((0, 0, 0), (0, 0, 0), 0.5, 0.9, 0.5), "Gantry.axis"),
        (lambda: Gantry((0, 0, 0), (0, float("inf"), 0), 0.5, 0.9, 0.5), "Gantry.axis"),
        (lambda: Gantry((float("nan"), 0, 0), (0, 1, 0), 0.5, 0.9, 0.5), "Gantry.center"),
        (lambda: Gantry((0, 0, 0), (0, 1, 0), 0.5, float("nan"), 0.5), "Gantry.outer_radius"),
        (lambda: Gantry((0, 0, 0), (0, 1, 0), 0.5, 0.9, 0.0), "Gantry.length"),
        (lambda: Gantry((0, 0, 0), (0, 1, 0), 0.5, 0.9, 0.5, segments=2), "Gantry.segments"),
        (lambda: Gantry((0, 0, 0), (0, 1, 0), 0.5, 0.9, 0.5, segments=8.0), "Gantry.segments"),
    ],
)
def test_validation_names_field(make, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        make()


def test_point_shapes():
    for obs in (SPHERE, PAPER_GANTRY):
        d1 = obs.distance([0.1, 0.2, 0.3])
        assert isinstance(d1, float)
        dn = obs.distance(np.zeros((4, 3)))
        assert dn.shape == (4,)
        assert obs.closest_points(np.zeros((4, 3))).shape == (4, 3)
        assert obs.closest_points([0.1, 0.2, 0.3]).shape == (3,)
        assert obs.distance(np.zeros((0, 3))).shape == (0,)
        with pytest.raises(ValueError, match="shape"):
            obs.distance(np.zeros((4, 2)))


# --------------------------------------------------------------------------------------------
# Analytic distances against independent references.
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("g", GANTRIES, ids=GANTRY_IDS)
def test_gantry_distance_matches_rectangle_reference(g):
    pts = _gantry_query_points(g, np.random.default_rng(1), 4000)
    np.testing.assert_allclose(g.distance(pts), _rect_reference(g, pts), atol=1e-12)


@pytest.mark.parametrize("g", GANTRIES, ids=GANTRY_IDS)
def test_gantry_distance_matches_surface_sampling(g):
    """|distance| equals the distance to a dense 3-D sampling of the surface (to its spacing)."""
    surf = _gantry_surface_samples(g)
    pts = _gantry_query_points(g, np.random.default_rng(2), 25)
    brute = np.array([np.min(np.linalg.norm(surf - p, axis=1)) for p in pts])
    d = np.abs(g.distance(pts))
    assert np.all(d <= brute + 1e-9)
    assert np.all(brute - d < 0.004)


@pytest.mark.parametrize("g", GANTRIES, ids=GANTRY_IDS)
def test_gantry_point_signs(g):
    r0, r1, h = g.bore_radius, g.outer_radius, g.length / 2
    rm = 0.5 * (r0 + r1)
    local = {
        "axis": ([0, 0, 0], r0),
        "bore": ([0.3 * r0, 0.2 * r0, 0.5 * h], None),
        "material": ([rm, 0, 0], -min(rm - r0, h)),
        "material near face": ([0, -rm, 0.9 * h], -0.1 * h),
        "outside radially": ([0, r1 + 0.1, 0], 0.1),
        "in front of face": ([rm, 0, -h - 0.07], 0.07),
        "beyond corner": ([r1 + 0.03, 0, h + 0.04], 0.05),
    }
    for key, (p, expected) in local.items():
        d = g.distance(g.from_local(p))
        if key.startswith("material"):
            assert d < 0, key
        else:
            assert d > 0, key
        if expected is not None:
            assert d == pytest.approx(expected, abs=1e-12), key


@pytest.mark.parametrize("obs", [SPHERE, *GANTRIES], ids=["sphere", *GANTRY_IDS])
def test_closest_points_on_surface(obs):
    rng = np.random.default_rng(3)
    if isinstance(obs, Gantry):
        pts = _gantry_query_points(obs, rng, 2000)
    else:
        pts = np.asarray(obs.center) + rng.uniform(-0.4, 0.4, size=(2000, 3))
        pts = np.concatenate([pts, [obs.center]])
    c = obs.closest_points(pts)
    np.testing.assert_allclose(obs.distance(c), 0.0, atol=1e-12)
    np.testing.assert_allclose(
        np.linalg.norm(pts - c, axis=1), np.abs(obs.distance(pts)), atol=1e-12
    )


def test_sphere_distance_matches_surface_sampling():
    n = 40000
    k = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * k / n)
    th = np.pi * (1 + 5**0.5) * k
    surf = np.asarray(SPHERE.center) + SPHERE.radius * np.column_stack(
        [np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)]
    )
    pts = np.asarray(SPHERE.center) + np.random.default_rng(4).uniform(-0.4, 0.4, size=(30, 3))
    brute = np.array([np.min(np.linalg.norm(surf - p, axis=1)) for p in pts])
    d = np.abs(SPHERE.distance(pts))
    assert np.all(d <= brute + 1e-12)
    assert np.all(brute - d < 0.003)


@pytest.mark.parametrize("obs", [SPHERE, *GANTRIES], ids=["sphere", *GANTRY_IDS])
def test_capsule_distance_matches_dense_sampling(obs):
    """capsule_distance == min over 20001 segment samples of distance - radius (to the spacing)."""
    rng = np.random.default_rng(5)
    c0 = np.asarray(obs.center)
    for _ in range(40):
        a = c0 + rng.uniform(-1.0, 1.0, 3)
        b = a + rng.uniform(0.05, 0.6) * _random_unit(rng)
        rad = rng.uniform(0.0, 0.06)
        brute = float(np.min(obs.distance(capsule_points(a, b, 20001)))) - rad
        got = obs.capsule_distance(a, b, rad)
        assert brute - 2e-5 <= got <= brute + 1e-9
    # Degenerate capsule (a sphere).
    p = c0 + np.array([0.0, 0.0, 1.3])
    assert obs.capsule_distance(p, p, 0.01) == pytest.approx(obs.distance(p) - 0.01, abs=1e-15)


@pytest.mark.parametrize("g", GANTRIES, ids=GANTRY_IDS)
def test_gantry_capsule_distance_exact_cases(g):
    """Known exact minima: smooth minimum at a corner, plateau inside, end point inside."""
    r0, r1, h = g.bore_radius, g.outer_radius, g.length / 2
    phi = 0.7

    def world(r, z):
        return g.from_local([r * math.cos(phi), r * math.sin(phi), z])

    # Line perpendicular to the corner diagonal, nearest point 0.03*sqrt(2) from the corner.
    s = 0.3 / math.sqrt(2)
    a = world(r0 - 0.03 - s, -h - 0.03 + s)
    b = world(r0 - 0.03 + 0.8 * s, -h - 0.03 - 0.8 * s)
    assert g.capsule_distance(a, b, 0.0) == pytest.approx(0.03 * math.sqrt(2), abs=1e-9)
    assert g.capsule_distance(a, b, 0.02) == pytest.approx(0.03 * math.sqrt(2) - 0.02, abs=1e-9)
    # Radial line through the material at z = h - 0.05: plateau of depth 0.05.
    a, b = world(0.2 * r0, h - 0.05), world(r1 + 0.3, h - 0.05)
    assert g.capsule_distance(a, b, 0.01) == pytest.approx(-0.06, abs=1e-12)
    # Radial line ending inside the wall: minimum at the end point.
    a, b = world(0.2 * r0, 0.0), world(r0 + 0.04, 0.0)
    assert g.capsule_distance(a, b, 0.0) == pytest.approx(-0.04, abs=1e-12)
    # Parallel to the axis in the bore.
    a, b = world(0.3 * r0, -0.5 * h), world(0.3 * r0, 0.5 * h)
    assert g.capsule_distance(a, b, 0.05) == pytest.approx(0.7 * r0 - 0.05, abs=1e-12)


def test_capsule_distance_validation():
    with pytest.raises(ValueError, match="radius"):
        PAPER_GANTRY.capsule_distance([0, 0, 0], [1, 0, 0], -0.1)
    with pytest.raises(ValueError, match="p1"):
        SPHERE.capsule_distance([0, 0, 0], [1, float("nan"), 0], 0.1)


# --------------------------------------------------------------------------------------------
# MuJoCo geometry.
# --------------------------------------------------------------------------------------------


def test_gantry_spec_structure(gantry_scene):
    g, sc = gantry_scene
    m, d = sc.model, sc.data
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "obs")
    assert m.body_jntnum[body] == 0 and m.body_parentid[body] == 0
    assert len(sc.obs_geoms) == g.segments
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, gid) for gid in sc.obs_geoms]
    assert names == [f"obs_seg{k:02d}" for k in range(g.segments)]
    for gid in sc.obs_geoms:
        assert m.geom_type[gid] == mujoco.mjtGeom.mjGEOM_MESH
        assert (m.geom_contype[gid], m.geom_conaffinity[gid], m.geom_group[gid]) == (2, 5, 1)
        assert 0.2 < m.geom_rgba[gid, 3] < 0.5
    # Every mesh vertex, in world, is a vertex of the documented sector prisms.
    mujoco.mj_forward(m, d)
    sv = g.sector_vertices()
    for k, gid in enumerate(sc.obs_geoms):
        mesh = m.geom_dataid[gid]
        adr, num = m.mesh_vertadr[mesh], m.mesh_vertnum[mesh]
        v = m.mesh_vert[adr : adr + num].astype(float)
        world = v @ d.geom_xmat[gid].reshape(3, 3).T + d.geom_xpos[gid]
        ang = 2 * math.pi * k / g.segments
        rz = np.array(
            [[math.cos(ang), -math.sin(ang), 0], [math.sin(ang), math.cos(ang), 0], [0, 0, 1]]
        )
        expected = g.from_local(sv @ rz.T)
        gap = np.linalg.norm(world[:, None, :] - expected[None, :, :], axis=2)
        assert np.all(gap.min(axis=1) < 1e-6) and np.all(gap.min(axis=0) < 1e-6)


def test_sphere_spec_structure():
    sc = Scene(SPHERE, "ball")
    m = sc.model
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ball")
    assert sc.obs_geoms == [gid]
    assert m.geom_type[gid] == mujoco.mjtGeom.mjGEOM_SPHERE
    assert (m.geom_contype[gid], m.geom_conaffinity[gid], m.geom_group[gid]) == (2, 5, 1)
    assert m.geom_rgba[gid, 3] == 1.0
    assert m.geom_size[gid, 0] == pytest.approx(SPHERE.radius)
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "ball")
    assert m.body_jntnum[body] == 0
    np.testing.assert_allclose(m.body_pos[body], SPHERE.center)


def test_gantry_contacts(gantry_scene):
    """No contact in the bore; contact at the inner wall, both faces and the outer wall."""
    g, sc = gantry_scene
    r0, r1, h = g.bore_radius, g.outer_radius, g.length / 2
    rad = CAPSULES[0][0]
    pen = 0.003  # penetration of the true surface [m]
    # On the axis, and across the bore: clear.
    for a, b in [([0, 0, -0.1], [0, 0, 1]), ([-0.15, 0, 0], [1, 0, 0]), ([0, -0.1, h], [0, 1, h])]:
        sc.reset()
        p0, p1 = _segment(g, a, b, 0)
        assert g.capsule_distance(p0, p1, rad) > g.chord_error
        sc.place(0, p0, p1)
        assert sc.contacts(0) == []
    # Angles on a seam, mid-sector and arbitrary.
    for phi in [0.0, math.pi / g.segments, 1.234]:
        u = np.array([math.cos(phi), math.sin(phi), 0.0])
        ez = np.array([0.0, 0.0, 1.0])
        rm = 0.5 * (r0 + r1)
        cases = {
            # Radial capsule whose outer end penetrates the bore wall.
            "inner wall": ((r0 + pen - rad) * u, 0.1 * u),
            # Axial capsule at mid-radius poking into each face.
            "front face": (rm * u - (h + rad - pen) * ez, rm * u - 2 * h * ez),
            "back face": (rm * u + (h + rad - pen) * ez, rm * u + 2 * h * ez),
            # Radial capsule from outside touching the outer wall.
            "outer wall": ((r1 - pen + rad) * u, 2 * r1 * u),
            # Parallel to the axis, lying on the bore wall.
            "bore wall, axial": ((r0 + pen - rad) * u - 0.1 * ez, (r0 + pen - rad) * u + ez),
        }
        for key, (a, b) in cases.items():
            sc.reset()
            p0, p1 = _segment(g, a, b, 0)
            assert g.capsule_distance(p0, p1, rad) == pytest.approx(-pen, abs=1e-9), key
            sc.place(0, p0, p1)
            dists = sc.contacts(0)
            assert dists and min(dists) < 0, (key, phi)


def test_gantry_mj_distance_agrees(gantry_scene):
    """mj_geomDistance (min over the prisms) is in [exact - chord_error - 1e-4, exact + 1e-6]."""
    g, sc = gantry_scene
    rng = np.random.default_rng(6)
    r1, h = g.outer_radius, g.length / 2
    n_pos = n_neg = 0
    tries = 0
    while n_pos < 60 or n_neg < 15:
        tries += 1
        assert tries < 20000
        i = int(rng.integers(len(CAPSULES)))
        rad, half = CAPSULES[i]
        # A point near the surfaces, in local cylindrical coordinates.
        r, z, a = rng.uniform(0, 1.2 * r1), rng.uniform(-1.6 * h, 1.6 * h), rng.uniform(0, 6.3)
        c = g.from_local([r * math.cos(a), r * math.sin(a), z])
        u = _random_unit(rng)
        p0, p1 = c - half * u, c + half * u
        d = g.capsule_distance(p0, p1, rad)
        if 0.0 < d < 0.15 and n_pos < 60:
            n_pos += 1
            sc.reset()
            sc.place(i, p0, p1)
            dm = sc.mj_distance(i)
            assert d - g.chord_error - 1e-4 <= dm <= d + 1e-6, (d, dm)
            # Contact iff the mesh overlaps, never when clear of the chord error.
            if d > g.chord_error:
                assert sc.contacts(i) == []
        elif -0.03 < d < -1e-4 and n_neg < 15:
            n_neg += 1
            sc.reset()
            sc.place(i, p0, p1)
            assert sc.contacts(i), d


def test_sphere_mj_distance_agrees():
    sc = Scene(SPHERE, "ball")
    rng = np.random.default_rng(7)
    c0 = np.asarray(SPHERE.center)
    n = 0
    while n < 80:
        i = int(rng.integers(len(CAPSULES)))
        rad, half = CAPSULES[i]
        c = c0 + rng.uniform(-0.45, 0.45, 3)
        u = _random_unit(rng)
        p0, p1 = c - half * u, c + half * u
        d = SPHERE.capsule_distance(p0, p1, rad)
        if not (-0.1 < d < 0.2) or abs(d) < 1e-4:
            continue
        n += 1
        sc.reset()
        sc.place(i, p0, p1)
        assert sc.mj_distance(i) == pytest.approx(d, abs=1e-6)
        assert bool(sc.contacts(i)) == (d < 0)
