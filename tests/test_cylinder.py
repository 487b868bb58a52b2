"""The cylinder obstacle, end to end: exact geometry against dense surface sampling and MuJoCo's
own cylinder geom, the compiled kernels against the Python methods, contacts, the scenario
reader, sweep ranges and a planned episode around one."""

from __future__ import annotations

import copy
import re

import mujoco
import numpy as np
import pytest
from scipy.spatial import cKDTree

from apf_mj.errors import ScenarioError
from apf_mj.obstacles import KINDS, Cylinder
from apf_mj.obstacles.cylinder import capsule_clearance, distance, normal
from apf_mj.scenario import SCENARIO_DIR, read_toml, scenario_from_dict
from apf_mj.sweep import load_sweep, problem

from .test_obstacles import CAPSULES, Scene, _random_unit

UPRIGHT = Cylinder((0.5, 0.0, 0.2), 0.05, 0.24)
TILTED = Cylinder((0.4, -0.1, 0.3), 0.08, 0.3, euler_zyx=(0.4, -0.7, 0.2))
QUAT = Cylinder((-0.2, 0.3, 0.5), 0.12, 0.06, quat=(0.9, 0.1, -0.3, 0.2))
CYLS = [UPRIGHT, TILTED, QUAT]
IDS = ["upright", "euler", "quat"]


def _query_points(c: Cylinder, rng, n=2000):
    r, h = c.radius, c.half_length
    local = rng.uniform(-2.0, 2.0, (n, 3)) * [r, r, h]
    special = np.array([[0, 0, 0], [r, 0, 0], [r, 0, h], [0, 0, h], [0.5 * r, 0, 0.5 * h]])
    return c.from_local(np.concatenate([local, special, -special]))


def _surface(c: Cylinder, rng, n=200_000) -> np.ndarray:
    r, h = c.radius, c.half_length
    th = rng.uniform(0, 2 * np.pi, n)
    side = np.c_[r * np.cos(th), r * np.sin(th), rng.uniform(-h, h, n)]
    rr = r * np.sqrt(rng.uniform(0, 1, n))
    t2 = rng.uniform(0, 2 * np.pi, n)
    z = np.where(rng.uniform(size=n) < 0.5, h, -h)
    caps = np.c_[rr * np.cos(t2), rr * np.sin(t2), z]
    return c.from_local(np.concatenate([side, caps]))


def test_registered_as_a_kind():
    assert KINDS["cylinder"] is Cylinder


@pytest.mark.parametrize(
    ("kw", "field"),
    [
        ({"radius": 0.0}, "radius"),
        ({"length": -1.0}, "length"),
        ({"center": (0, 0, np.nan)}, "center"),
        ({"euler_zyx": (0, 0, 0), "quat": (1, 0, 0, 0)}, "quat"),
        ({"quat": (0, 0, 0, 0)}, "quat"),
    ],
)
def test_validation_names_the_field(kw, field):
    args = {"center": (0, 0, 0), "radius": 0.1, "length": 0.2} | kw
    with pytest.raises(ValueError, match=f"Cylinder.{field}"):
        Cylinder(**args)


@pytest.mark.parametrize("c", CYLS, ids=IDS)
def test_distance_signs_and_known_values(c):
    r, h = c.radius, c.half_length
    cases = {
        "centre": ([0, 0, 0], -min(r, h)),
        "beyond the side": ([r + 0.07, 0, 0], 0.07),
        "beyond a cap": ([0, 0, h + 0.04], 0.04),
        "beyond the rim": ([(r + 0.03) / np.sqrt(2), (r + 0.03) / np.sqrt(2), h + 0.04], 0.05),
        "inside near the side": ([0, r - 0.005, 0], -min(0.005, h)),
        "on a cap": ([0, 0, -h], 0.0),
    }
    for key, (p, want) in cases.items():
        assert c.distance(c.from_local(p)) == pytest.approx(want, abs=1e-12), key


@pytest.mark.parametrize("c", CYLS, ids=IDS)
def test_distance_matches_dense_surface_sampling(c):
    rng = np.random.default_rng(1)
    tree = cKDTree(_surface(c, rng))
    p = _query_points(c, rng, 300)
    near, _ = tree.query(p)
    # the sampled surface lies on the true one, so it can only overstate |distance|, by at most
    # the sampling's spacing
    assert np.all(near >= np.abs(c.distance(p)) - 1e-12)
    assert np.abs(near - np.abs(c.distance(p))).max() < 2e-3


@pytest.mark.parametrize("c", CYLS, ids=IDS)
def test_closest_points_normals_and_kernels(c):
    rng = np.random.default_rng(2)
    p = _query_points(c, rng, 500)
    d = c.distance(p)
    cp = c.closest_points(p)
    assert np.abs(c.distance(cp)).max() < 1e-12
    np.testing.assert_allclose(np.linalg.norm(p - cp, axis=1), np.abs(d), atol=1e-12)
    n = c.normals(p)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    # outside, the normal is the gradient: finite differences of the distance
    out = d > 1e-3
    eps = 1e-7
    for i in np.flatnonzero(out)[:50]:
        g = [
            (c.distance(p[i] + eps * e) - c.distance(p[i] - eps * e)) / (2 * eps) for e in np.eye(3)
        ]
        np.testing.assert_allclose(n[i], g, atol=1e-6)
    prm = c.pack()
    buf = np.empty(3)
    for i in range(100):
        assert distance(prm, *p[i]) == pytest.approx(d[i], abs=1e-14)
        normal(prm, *p[i], buf)
        np.testing.assert_allclose(buf, n[i], atol=1e-14)


def _ball_scene(c: Cylinder, radius: float):
    spec = mujoco.MjSpec()
    c.add_to_spec(spec, "cyl")
    body = spec.worldbody.add_body(name="ball")
    body.add_freejoint()
    body.add_geom(name="ball", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0])
    m = spec.compile()
    return m, mujoco.MjData(m)


@pytest.mark.parametrize("c", CYLS, ids=IDS)
def test_distance_matches_mujoco_outside(c):
    """mj_geomDistance of a small sphere to MuJoCo's cylinder geom == distance(p) - its radius,
    outside the cylinder (MuJoCo's convex collision, to its tolerance)."""
    rs = 0.01
    m, d = _ball_scene(c, rs)
    ball, cyl = m.geom("ball").id, m.geom("cyl").id
    rng = np.random.default_rng(4)
    checked = 0
    for p in _query_points(c, rng, 400):
        want = c.distance(p) - rs
        if want < 1e-3:
            continue
        d.qpos[:7] = [*p, 1, 0, 0, 0]
        mujoco.mj_forward(m, d)
        got = mujoco.mj_geomDistance(m, d, ball, cyl, 10.0, np.zeros(6))
        assert got == pytest.approx(want, abs=1e-5)
        checked += 1
    assert checked > 200


@pytest.mark.parametrize("c", CYLS, ids=IDS)
def test_capsule_distance_kernel_and_mujoco_contacts(c):
    """Capsules near the cylinder: the kernel equals capsule_distance, MuJoCo's capsule-cylinder
    distance equals it where they are apart, and MuJoCo reports a contact where they overlap."""
    sc = Scene(c, "cyl")
    rng = np.random.default_rng(5)
    prm = c.pack()
    scale = np.array([c.radius, c.radius, c.half_length])
    n_pos = n_neg = 0
    for _ in range(20000):
        if n_pos >= 40 and n_neg >= 15:
            break
        i = int(rng.integers(len(CAPSULES)))
        rad, half = CAPSULES[i]
        mid = c.from_local(rng.uniform(-1.8, 1.8, 3) * scale)
        u = _random_unit(rng)
        p0, p1 = mid - half * u, mid + half * u
        dist = c.capsule_distance(p0, p1, rad)
        assert capsule_clearance(prm, *p0, *p1, rad, np.inf) == pytest.approx(dist, abs=1e-9)
        if 1e-3 < dist < 0.15 and n_pos < 40:
            n_pos += 1
        elif -0.02 < dist < -1e-3 and n_neg < 15:
            n_neg += 1
        else:
            continue
        sc.reset()
        sc.place(i, p0, p1)
        if dist > 0:
            assert sc.mj_distance(i) == pytest.approx(dist, abs=1e-5)
            assert sc.contacts(i) == []
        else:
            assert sc.contacts(i) and min(sc.contacts(i)) < 0, dist
    assert n_pos == 40 and n_neg == 15


def test_capsule_distance_is_the_minimum_along_the_segment():
    c = TILTED
    rng = np.random.default_rng(6)
    for _ in range(30):
        a, b = c.from_local(rng.uniform(-3, 3, (2, 3)) * [c.radius, c.radius, c.half_length])
        s = np.linspace(0, 1, 20001)
        dense = c.distance(a + s[:, None] * (b - a)).min()
        assert c.capsule_distance(a, b, 0.0) == pytest.approx(dense, abs=2e-5)  # the grid
        assert c.capsule_distance(a, b, 0.0) <= dense + 1e-12


# --------------------------------------------------------------------------------- scenarios


def _doc(**cyl) -> dict:
    doc = copy.deepcopy(read_toml(SCENARIO_DIR / "paper_sphere.toml"))
    doc["obstacles"] = [
        {"type": "cylinder", "center": [0.45, 0.4, 0.1], "radius": 0.1, "length": 0.4, **cyl}
    ]
    return doc


def test_reading_a_cylinder():
    sc = scenario_from_dict(_doc(euler_zyx=[0, 0.5, 0]))
    (c,) = sc.obstacles
    assert isinstance(c, Cylinder) and c.length == 0.4 and c.euler_zyx == (0.0, 0.5, 0.0)


@pytest.mark.parametrize(
    ("edit", "key"),
    [({"radius": -1}, "obstacles[0].radius"), ({"length": "x"}, "obstacles[0].length")],
)
def test_bad_cylinder_keys_name_the_key(edit, key):
    with pytest.raises(ScenarioError, match=re.escape(f"key '{key}'")):
        scenario_from_dict(_doc(**edit))


def test_an_episode_around_a_cylinder_has_no_contact():
    from apf_mj.episode import run_episode

    sc = scenario_from_dict(_doc())
    res, _ = run_episode(sc, mode="kinematic")  # MuJoCo's contacts checked at every step
    assert res.contacts == 0 and res.outcome in ("reached", "local_minimum", "step_budget")
    assert res.min_clearance > 0


def test_sweep_ranges_over_a_cylinder(tmp_path):
    base = tmp_path / "base.toml"
    import tomli_w

    base.write_bytes(tomli_w.dumps(_doc()).encode())
    sweep = tmp_path / "sw.toml"
    sweep.write_text(
        'name = "sw"\nbase = "base.toml"\nepisodes = 5\nseed = 3\n'
        "[[obstacles]]\nindex = 0\nradius_low = 0.05\nradius_high = 0.15\n"
        "length_low = 0.1\nlength_high = 0.5\n"
    )
    sw = load_sweep(sweep)
    radii = {problem(sw, k)[0].obstacles[0].radius for k in range(5)}
    assert len(radii) == 5 and all(0.05 <= r <= 0.15 for r in radii)
