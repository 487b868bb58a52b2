"""The box obstacle, end to end: exact geometry against MuJoCo and dense sampling, contacts, the
scenario reader, sweep ranges, its field, the clearance monitor and the shipped scenario."""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np
import pytest

from apf_mj.clearance import ClearanceMonitor, min_clearance
from apf_mj.errors import ScenarioError
from apf_mj.fields import GradientField, make_field
from apf_mj.kinematics import Kinematics
from apf_mj.obstacles import Box, capsule_points
from apf_mj.rotations import euler_zyx_to_matrix, quat_to_matrix
from apf_mj.scenario import SCENARIO_DIR, load_scenario, read_toml, scenario_from_dict
from apf_mj.scene import build_scene
from apf_mj.sweep import columns, load_sweep, problem

from .test_obstacles import CAPSULES, Scene, _random_unit

ALIGNED = Box((0.5, 0.0, 0.2), (0.3, 0.6, 0.4))
ROTATED = Box((0.4, -0.1, 0.3), (0.3, 0.5, 0.2), euler_zyx=(0.4, -0.3, 0.2))
QUAT = Box((-0.2, 0.3, 0.5), (0.2, 0.2, 0.6), quat=(0.9, 0.1, -0.3, 0.2))
BOXES = [ALIGNED, ROTATED, QUAT]
IDS = ["aligned", "euler", "quat"]
PAPER_BOX = read_toml(SCENARIO_DIR / "paper_box.toml")


# ---------------------------------------------------------------------------------------------
# Construction.
def test_orientation_conventions():
    assert np.array_equal(ALIGNED.rotation, np.eye(3))
    np.testing.assert_allclose(ROTATED.rotation, euler_zyx_to_matrix(0.4, -0.3, 0.2))
    np.testing.assert_allclose(QUAT.rotation, quat_to_matrix((0.9, 0.1, -0.3, 0.2)))
    assert np.linalg.norm(QUAT.quat) == pytest.approx(1.0)
    assert Box((0, 0, 0), (1, 1, 1), quat=(1e308, 0, 1e308, 0)).quat == pytest.approx(
        (math.sqrt(0.5), 0, math.sqrt(0.5), 0)
    )
    for b in BOXES:  # the MuJoCo body quaternion is the same rotation
        m = np.empty(9)
        mujoco.mju_quat2Mat(m, b.body_quat())
        np.testing.assert_allclose(m.reshape(3, 3), b.rotation, atol=1e-12)
    assert Box((1, 2, 3), [0.1, 0.2, 0.3]) == Box((1.0, 2.0, 3.0), (0.1, 0.2, 0.3))


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: Box((0, 0, 0), (0.1, 0.0, 0.1)), "Box.size"),
        (lambda: Box((0, 0, 0), (0.1, -1, 0.1)), "Box.size"),
        (lambda: Box((0, 0, 0), (0.1, 0.1)), "Box.size"),
        (lambda: Box((0, 0, 0), (0.1, 1e3, 0.1)), "Box.size"),
        (lambda: Box((0, 0, 0), (0.1, float("nan"), 0.1)), "Box.size"),
        (lambda: Box((0, 0, 1e3), (0.1, 0.1, 0.1)), "Box.center"),
        (lambda: Box((0, 0, 0), (0.1, 0.1, 0.1), euler_zyx=(0, 0, 20.0)), "Box.euler_zyx"),
        (lambda: Box((0, 0, 0), (0.1, 0.1, 0.1), quat=(0, 0, 0, 0)), "Box.quat"),
        (lambda: Box((0, 0, 0), (0.1, 0.1, 0.1), quat=(1, 0, 0)), "Box.quat"),
        (
            lambda: Box((0, 0, 0), (0.1, 0.1, 0.1), euler_zyx=(0, 0, 0), quat=(1, 0, 0, 0)),
            "Box.quat",
        ),
    ],
)
def test_validation_names_field(make, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        make()


# ---------------------------------------------------------------------------------------------
# Exact geometry.
def _query_points(b: Box, rng, n=3000):
    """Points around the box in its frame: random, on faces, edges, corners, the centre."""
    h = 0.5 * np.asarray(b.size)
    local = rng.uniform(-2.0, 2.0, (n, 3)) * h
    special = np.array([[0, 0, 0], [h[0], 0, 0], [h[0], h[1], 0], list(h), [0.5 * h[0], 0, 0]])
    return b.from_local(np.concatenate([local, special, -special]))


@pytest.mark.parametrize("b", BOXES, ids=IDS)
def test_distance_signs_and_known_values(b):
    h = 0.5 * np.asarray(b.size)
    cases = {
        "centre": ([0, 0, 0], -h.min()),
        "beyond +x face": ([h[0] + 0.07, 0, 0], 0.07),
        "beyond an edge": ([h[0] + 0.03, h[1] + 0.04, 0], 0.05),
        "beyond a corner": (h + [0.01, 0.02, 0.02], 0.03),
        "inside near -z": ([0, 0, -h[2] + 0.01], -0.01),
        "on a face": ([0, h[1], 0], 0.0),
    }
    for key, (p, want) in cases.items():
        assert b.distance(b.from_local(p)) == pytest.approx(want, abs=1e-12), key


@pytest.mark.parametrize("b", BOXES, ids=IDS)
def test_closest_points_on_the_surface(b):
    pts = _query_points(b, np.random.default_rng(1))
    c = b.closest_points(pts)
    np.testing.assert_allclose(b.distance(c), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(pts - c, axis=1), np.abs(b.distance(pts)), atol=1e-12)
    # Outside, the normal points from the closest point to the point.
    d = b.distance(pts)
    out = d > 1e-9
    np.testing.assert_allclose(b.normals(pts[out]), (pts[out] - c[out]) / d[out, None], atol=1e-9)
    n = b.normals(pts)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    assert b.closest_points(pts[0]).shape == (3,) and isinstance(b.distance(pts[0]), float)


@pytest.mark.parametrize("b", BOXES, ids=IDS)
def test_distance_matches_surface_sampling(b):
    """|distance| equals the distance to a dense sampling of the six faces (to its spacing)."""
    h = 0.5 * np.asarray(b.size)
    g = [np.linspace(-h[k], h[k], int(2 * h[k] / 0.005) + 1) for k in range(3)]
    faces = []
    for k in range(3):
        i, j = [a for a in range(3) if a != k]
        u, v = np.meshgrid(g[i], g[j])
        for s in (-1, 1):
            f = np.zeros((u.size, 3))
            f[:, i], f[:, j], f[:, k] = u.ravel(), v.ravel(), s * h[k]
            faces.append(f)
    surf = b.from_local(np.concatenate(faces))
    pts = _query_points(b, np.random.default_rng(2), 30)
    brute = np.array([np.min(np.linalg.norm(surf - p, axis=1)) for p in pts])
    d = np.abs(b.distance(pts))
    assert np.all(d <= brute + 1e-12) and np.all(brute - d < 0.005)


@pytest.mark.parametrize("b", BOXES, ids=IDS)
def test_capsule_distance_matches_dense_sampling(b):
    rng = np.random.default_rng(3)
    c0 = np.asarray(b.center)
    for _ in range(60):
        a = c0 + rng.uniform(-0.6, 0.6, 3)
        e = a + rng.uniform(0.05, 0.8) * _random_unit(rng)
        rad = rng.uniform(0.0, 0.06)
        brute = float(np.min(b.distance(capsule_points(a, e, 20001)))) - rad
        got = b.capsule_distance(a, e, rad)
        assert brute - 2e-5 <= got <= brute + 1e-9
    p = c0 + np.array([0.0, 0.0, 1.3])
    assert b.capsule_distance(p, p, 0.01) == pytest.approx(b.distance(p) - 0.01, abs=1e-15)
    # A segment through the box along its x axis: the minimum is minus the smallest half size.
    h = 0.5 * np.asarray(b.size)
    a, e = b.from_local([-2 * h[0], 0, 0]), b.from_local([2 * h[0], 0, 0])
    assert b.capsule_distance(a, e, 0.0) == pytest.approx(-min(h), abs=1e-9)


# ---------------------------------------------------------------------------------------------
# MuJoCo geometry.
def _ball_scene(b: Box, radius: float):
    spec = mujoco.MjSpec()
    b.add_to_spec(spec, "box")
    body = spec.worldbody.add_body(name="ball")
    body.add_freejoint()
    body.add_geom(
        name="ball",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[radius, 0, 0],
        contype=1,
        conaffinity=2,
    )
    m = spec.compile()
    return m, mujoco.MjData(m)


def test_spec_structure():
    sc = Scene(ROTATED, "crate")
    m = sc.model
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "crate")
    assert sc.obs_geoms == [gid]
    assert m.geom_type[gid] == mujoco.mjtGeom.mjGEOM_BOX
    assert (m.geom_contype[gid], m.geom_conaffinity[gid], m.geom_group[gid]) == (2, 5, 1)
    assert m.geom_rgba[gid, 3] == 1.0
    np.testing.assert_allclose(m.geom_size[gid], 0.5 * np.asarray(ROTATED.size))
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "crate")
    assert m.body_jntnum[body] == 0 and m.body_parentid[body] == 0
    np.testing.assert_allclose(m.body_pos[body], ROTATED.center)


@pytest.mark.parametrize("b", BOXES, ids=IDS)
def test_distance_matches_mujoco_at_random_points(b):
    """mj_geomDistance of a small sphere geom at p to the box geom == distance(p) - its radius
    (MuJoCo's box is exact, inside too)."""
    rs = 0.01
    m, d = _ball_scene(b, rs)
    ball, box = m.geom("ball").id, m.geom("box").id
    rng = np.random.default_rng(4)
    for p in _query_points(b, rng, 400):
        d.qpos[:7] = [*p, 1, 0, 0, 0]
        mujoco.mj_forward(m, d)
        got = mujoco.mj_geomDistance(m, d, ball, box, 10.0, np.zeros(6))
        assert got == pytest.approx(b.distance(p) - rs, abs=1e-9)


@pytest.mark.parametrize("b", BOXES, ids=IDS)
def test_capsule_distance_and_contacts_match_mujoco(b):
    """Capsules near the box: MuJoCo's capsule-box distance equals capsule_distance, and MuJoCo
    reports a contact exactly when the capsule penetrates."""
    sc = Scene(b, "box")
    rng = np.random.default_rng(5)
    h = 0.5 * np.asarray(b.size)
    n_pos = n_neg = 0
    for _ in range(20000):
        if n_pos >= 60 and n_neg >= 20:
            break
        i = int(rng.integers(len(CAPSULES)))
        rad, half = CAPSULES[i]
        c = b.from_local(rng.uniform(-1.6, 1.6, 3) * h)
        u = _random_unit(rng)
        p0, p1 = c - half * u, c + half * u
        dist = b.capsule_distance(p0, p1, rad)
        if 1e-4 < dist < 0.15 and n_pos < 60:
            n_pos += 1
        elif -0.03 < dist < -1e-4 and n_neg < 20:
            n_neg += 1
        else:
            continue
        sc.reset()
        sc.place(i, p0, p1)
        if dist > 0:
            assert sc.mj_distance(i) == pytest.approx(dist, abs=1e-6)
            assert sc.contacts(i) == []
        else:
            assert sc.contacts(i) and min(sc.contacts(i)) < 0, dist
    assert n_pos == 60 and n_neg == 20


def test_capsule_penetrating_each_face_is_a_contact():
    b, sc = ROTATED, Scene(ROTATED, "box")
    h = 0.5 * np.asarray(b.size)
    rad, half = CAPSULES[0]
    pen = 0.003
    for k in range(3):
        for s in (-1.0, 1.0):
            axis = np.zeros(3)
            axis[k] = s
            a = b.from_local(axis * (h[k] + rad - pen))
            e = b.from_local(axis * (h[k] + rad - pen + 2 * half))
            assert b.capsule_distance(a, e, rad) == pytest.approx(-pen, abs=1e-9)
            sc.reset()
            sc.place(0, a, e)
            assert sc.contacts(0) and min(sc.contacts(0)) < 0, (k, s)


# ---------------------------------------------------------------------------------------------
# Its field: the generic gradient field.
def test_box_field_is_the_gradient_field():
    f = make_field(ROTATED)
    assert type(f) is GradientField and type(make_field(ROTATED, "literal")) is GradientField
    pts = _query_points(ROTATED, np.random.default_rng(6), 50)
    clear = ROTATED.distance(pts) - 0.03
    force = f.force(pts, clear, np.full(len(pts), 0.03), 0.002)
    want = (0.002 / np.maximum(clear, 1e-3))[:, None] * ROTATED.normals(pts)
    np.testing.assert_array_equal(force, want)


# ---------------------------------------------------------------------------------------------
# Scenario files.
def _with_box(**box) -> dict:
    doc = copy.deepcopy(PAPER_BOX)
    doc["obstacles"] = [{"type": "box", "center": [0.42, 0.0, 0.2], "size": [0.3, 0.6, 0.4], **box}]
    return doc


def test_reading_a_box():
    b = load_scenario("paper_box").obstacles[0]
    assert b == Box((0.42, 0.0, 0.2), (0.3, 0.6, 0.4))
    e = scenario_from_dict(_with_box(euler_zyx=[0, 0, "pi/4"])).obstacles[0]
    assert e.euler_zyx == pytest.approx((0, 0, math.pi / 4))
    q = scenario_from_dict(_with_box(quat=[2, 0, 0, 0])).obstacles[0]
    assert q.quat == (1.0, 0.0, 0.0, 0.0)


def test_optional_keys_take_the_declared_defaults():
    """A gantry without ``axis`` and ``segments`` gets Param defaults (0, 0, 1) and 32 (before
    the registry, a gantry without ``axis`` raised a TypeError traceback)."""
    doc = read_toml(SCENARIO_DIR / "paper_gantry.toml")
    del doc["obstacles"][0]["axis"], doc["obstacles"][0]["segments"]
    g = scenario_from_dict(doc).obstacles[0]
    assert g.axis == (0.0, 0.0, 1.0) and g.segments == 32
    assert scenario_from_dict(_with_box()).obstacles[0].rotation.tolist() == np.eye(3).tolist()


@pytest.mark.parametrize(
    "box, key, words",
    [
        ({"type": "box", "center": [0, 0, 0.2]}, "obstacles[0].size", "missing"),
        ({"center": "here"}, "obstacles[0].center", "3 numbers"),
        ({"size": [0.3, 0.6]}, "obstacles[0].size", "3 numbers"),
        ({"size": 0.3}, "obstacles[0].size", "3 numbers"),
        ({"size": [0.3, -0.6, 0.4]}, "obstacles[0].size[1]", "> 0"),
        ({"size": [0.3, 0.6, 1e-300]}, "obstacles[0].size[2]", "[0.0001, 100]"),
        ({"size": [0.3, 0.6, 1e3]}, "obstacles[0].size[2]", "[0.0001, 100]"),
        ({"size": [0.3, "big", 0.4]}, "obstacles[0].size[1]", "a number"),
        ({"size": [0.3, float("nan"), 0.4]}, "obstacles[0].size[1]", "finite"),
        ({"center": [0, 101, 0]}, "obstacles[0].center[1]", "[-100, 100]"),
        ({"euler_zyx": [0, 0, 100]}, "obstacles[0].euler_zyx[2]", "[-12.5664, 12.5664]"),
        ({"euler_zyx": [0, 0, "pie"]}, "obstacles[0].euler_zyx[2]", "expression of pi"),
        ({"euler_zyx": [0, 0]}, "obstacles[0].euler_zyx", "3 numbers"),
        ({"quat": [0, 0, 0, 0]}, "obstacles[0].quat", "non-zero"),
        ({"quat": [1, 0, 0]}, "obstacles[0].quat", "4 numbers"),
        ({"euler_zyx": [0, 0, 0], "quat": [1, 0, 0, 0]}, "obstacles[0].quat", "not both"),
        ({"radius": 0.3}, "obstacles[0].radius", "unknown key"),
        ({"yaw": 0.3}, "obstacles[0].yaw", "unknown key"),
    ],
)
def test_bad_box_keys_name_the_key(box, key, words):
    doc = _with_box()
    if "type" in box:
        doc["obstacles"][0] = box
    else:
        doc["obstacles"][0].update(box)
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(doc, "x.toml")
    msg = str(info.value)
    assert f"'{key}'" in msg and words in msg and "\n" not in msg


def test_scene_and_clearance_monitor():
    """The scene holds the box; the clearance monitor (numpy where no compiled kernel takes a
    box) gives the exact minimum over configurations."""
    sc = load_scenario("paper_box")
    scene = build_scene(sc)
    m = scene.model
    assert m.geom_type[m.geom("obstacle_0").id] == mujoco.mjtGeom.mjGEOM_BOX
    kin = Kinematics(m, sc.robot_description)
    mon = ClearanceMonitor(kin, sc.obstacles)
    rng = np.random.default_rng(7)
    q0 = np.asarray(sc.start.q)
    qs = [q0 + rng.uniform(-0.3, 0.3, len(q0)) for _ in range(20)]
    exact = []
    for q in qs:
        mon.update(q)
        kin.update(q)
        exact.append(min_clearance(kin, sc.obstacles)[0])
    assert mon.minimum == pytest.approx(min(exact), abs=1e-9)


def test_paper_box_is_reached_without_contact():
    """The shipped box problem, with the numpy reference planner (physics)."""
    from apf_mj.episode import run_episode

    sc = load_scenario("paper_box", {"planner.implementation": "reference"})
    r, _ = run_episode(sc)
    assert r.outcome == "reached" and r.contacts == 0 and r.floor_contacts == 0
    assert r.min_clearance > 0.02


# ---------------------------------------------------------------------------------------------
# Sweeps.
SWEEP = f"""
name = "b"
base = "{SCENARIO_DIR / "paper_box.toml"}"
episodes = 4
seed = 5
mode = "kinematic"

[[obstacles]]
index = 0
center_low = [0.38, -0.1, 0.15]
center_high = [0.46, 0.1, 0.15]
size_low = [0.2, 0.4, 0.3]
size_high = [0.3, 0.8, 0.5]
"""


def test_sweep_ranges_over_center_and_size(tmp_path):
    p = tmp_path / "b.toml"
    p.write_text(SWEEP)
    s = load_sweep(p)
    (o,) = s.obstacles
    assert [n for n, _ in o.ranges] == ["center", "size"] and o.between is None
    cols = columns(s)
    box_cols = [c for c in cols if c.startswith("obstacle0_")]
    assert box_cols == ["obstacle0_type"] + [
        f"obstacle0_{k}_{c}" for k in ("center", "size") for c in "xyz"
    ]
    for i in range(4):
        sc, params = problem(s, i)
        b = sc.obstacles[0]
        assert isinstance(b, Box) and params["obstacle0_type"] == "box"
        assert np.all(np.array(b.center) >= [0.38, -0.1, 0.15])
        assert np.all(np.array(b.center) <= [0.46, 0.1, 0.15])
        assert np.all(np.array(b.size) >= [0.2, 0.4, 0.3])
        assert np.all(np.array(b.size) <= [0.3, 0.8, 0.5])
        assert params["obstacle0_size_y"] == b.size[1]
    assert load_sweep("sweep_box").base.obstacles[0].KIND == "box"


@pytest.mark.parametrize(
    "edit, key",
    [
        (lambda t: t.replace("size_low = [0.2,", "size_low = [-0.2,"), "obstacles[0].size_low"),
        (lambda t: t.replace("size_high = [0.3,", "size_high = [300.0,"), "obstacles[0].size_high"),
        (lambda t: t.replace("0.46, 0.1, 0.15]", "0.46, 0.1, 150.0]"), "obstacles[0].center_high"),
        (lambda t: t.replace("size_high = [0.3,", "size_high = [0.1,"), "obstacles[0].size_high"),
        (lambda t: t.replace("size_low = [0.2, 0.4, 0.3]\n", ""), "obstacles[0].size_low"),
        (lambda t: t + "between_low = 0.3\nbetween_high = 0.7\n", "obstacles[0].between_low"),
        (lambda t: t + "offset = 0.1\n", "obstacles[0].offset"),
        (lambda t: t + "radius_low = 0.1\nradius_high = 0.2\n", "obstacles[0].radius_low"),
        (lambda t: t + "euler_zyx_low = [0, 0, 0]\n", "obstacles[0].euler_zyx_low"),
    ],
)
def test_bad_box_sweep_ranges(tmp_path, edit, key):
    p = tmp_path / "bad.toml"
    p.write_text(edit(SWEEP))
    with pytest.raises(ScenarioError) as info:
        load_sweep(p)
    assert f"'{key}'" in str(info.value)


def test_ranges_are_checked_in_combination(tmp_path):
    """Every combination of range ends must be a valid obstacle (here the gantry's bore below
    its outer radius); the base's values count only for parameters without a range."""
    base = SCENARIO_DIR / "paper_gantry.toml"
    head = f'name = "g"\nbase = "{base}"\nepisodes = 2\nseed = 1\n\n[[obstacles]]\nindex = 0\n'
    p = tmp_path / "g.toml"
    p.write_text(
        head + "bore_radius_low = 0.4\nbore_radius_high = 0.6\n"
        "outer_radius_low = 0.7\nouter_radius_high = 1.0\n"
    )
    assert [n for n, _ in load_sweep(p).obstacles[0].ranges] == ["bore_radius", "outer_radius"]
    p.write_text(
        head + "bore_radius_low = 0.4\nbore_radius_high = 0.8\n"
        "outer_radius_low = 0.75\nouter_radius_high = 1.0\n"
    )
    with pytest.raises(
        ScenarioError, match=r"'obstacles\[0\]\.bore_radius_high'.*outer_radius_low"
    ):
        load_sweep(p)
    p.write_text(head + "bore_radius_low = 0.4\nbore_radius_high = 0.95\n")  # base outer 0.9
    with pytest.raises(ScenarioError, match=r"'obstacles\[0\]\.bore_radius_high'"):
        load_sweep(p)
