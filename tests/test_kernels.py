"""The compiled kernels against independent references: the numpy DH chain, finite differences,
the numpy obstacle geometry and a brute-force local-minimum test."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from apf_mj.kernels import geometry, kinematics
from apf_mj.kernels.layout import JOINT
from apf_mj.local_minimum import LocalMinimumDetector
from apf_mj.obstacles import ALL_KINDS, Box, Cylinder, Floor, Gantry, Sphere
from apf_mj.robots import ROBOTS
from apf_mj.robots.chain import Chain
from apf_mj.robots.dh import DHTable, fk_frames

RNG = np.random.default_rng(11)
SEVEN = DHTable(  # a 7-axis chain (the iiwa's shape): the kernels take any joint count
    a=(0.0,) * 7,
    alpha=(0.0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, np.pi / 2),
    d=(0.34, 0.0, 0.4, 0.0, 0.4, 0.0, 0.126),
    offset=(0.0, 0.1, 0.0, -0.2, 0.0, 0.0, 0.3),
)


def _joints(table: DHTable) -> np.ndarray:
    j = np.zeros(table.njoints, JOINT)
    j["origin"] = Chain.from_dh(table).matrices()[:, :3, :]
    j["q_min"], j["q_max"] = -2 * np.pi, 2 * np.pi
    return j


TABLES = {name: r.dh for name, r in ROBOTS.items()} | {"seven": SEVEN}


@pytest.mark.parametrize("name", sorted(TABLES))
def test_fk_equals_the_numpy_dh_chain(name):
    table = TABLES[name]
    n = table.njoints
    rot, org = np.empty((n, 3, 3)), np.empty((n, 3))
    for _ in range(50):
        q = RNG.uniform(-np.pi, np.pi, n)
        kinematics.fk(_joints(table), q, rot, org)
        ref = fk_frames(q, table)
        assert np.abs(rot - ref[:, :3, :3]).max() < 1e-12
        assert np.abs(org - ref[:, :3, 3]).max() < 1e-12


@pytest.mark.parametrize("name", sorted(TABLES))
def test_flange_jacobian_equals_finite_differences(name):
    table = TABLES[name]
    n = table.njoints
    joints = _joints(table)
    rot, org = np.empty((n, 3, 3)), np.empty((n, 3))
    jac = np.empty((6, n))
    h = 1e-6
    for _ in range(10):
        q = RNG.uniform(-np.pi, np.pi, n)
        kinematics.fk(joints, q, rot, org)
        kinematics.flange_jacobian(rot, org, jac)
        for j in range(n):
            dq = np.zeros(n)
            dq[j] = h
            plus, minus = fk_frames(q + dq, table)[-1], fk_frames(q - dq, table)[-1]
            dp = (plus[:3, 3] - minus[:3, 3]) / (2 * h)
            drot = (plus[:3, :3] - minus[:3, :3]) / (2 * h) @ fk_frames(q, table)[-1][:3, :3].T
            omega = np.array([drot[2, 1], drot[0, 2], drot[1, 0]])
            assert np.abs(jac[:3, j] - dp).max() < 1e-7
            assert np.abs(jac[3:, j] - omega).max() < 1e-7


def test_mat2quat_round_trips():
    import mujoco

    out = np.empty(4)
    for _ in range(100):
        q = RNG.normal(size=4)
        q /= np.linalg.norm(q)
        m = np.empty(9)
        mujoco.mju_quat2Mat(m, q)
        kinematics.mat2quat(m.reshape(3, 3), out)
        assert np.allclose(out, q * np.sign(q[0]), atol=1e-12)


# ---------------------------------------------------------------------------------------------
def _obstacles():
    return [
        Sphere(center=(0.4, 0.1, 0.3), radius=0.2),
        Gantry(
            center=(0.65, 0.6, 0.2), axis=(0, 1, 0.2), bore_radius=0.5, outer_radius=0.9, length=0.5
        ),
        Box(center=(0.5, -0.3, 0.2), size=(0.6, 0.4, 0.3), euler_zyx=(0.4, 0.2, -0.1)),
        Cylinder(center=(0.3, 0.4, 0.5), radius=0.08, length=0.3, euler_zyx=(0.2, 0.9, 0.1)),
        Floor(),
    ]


def test_every_registered_kind_is_dispatched():
    kinds = {type(o) for o in _obstacles()}
    assert kinds == set(ALL_KINDS)
    for o in _obstacles():
        k = geometry.KIND_INDEX[type(o)]
        prm = o.pack()
        for p in RNG.uniform(-1, 1.5, (50, 3)):
            assert geometry.distance(k, prm, *p) == type(o).DISTANCE_KERNEL(prm, *p)
            assert geometry.distance(k, prm, *p) == pytest.approx(float(o.distance(p)), abs=1e-12)


@settings(max_examples=60, derandomize=True, deadline=None)
@given(
    st.integers(0, 3),
    st.lists(st.floats(-1.2, 1.6), min_size=6, max_size=6),
    st.floats(0.01, 0.1),
)
def test_compiled_capsule_distance_equals_the_exact_one(i, ends, radius):
    """The clearance monitor's compiled capsule distance against each kind's exact numpy
    capsule_distance, over random capsules."""
    o = _obstacles()[i]
    a, b = np.array(ends[:3]), np.array(ends[3:])
    k = geometry.KIND_INDEX[type(o)]
    got = geometry.capsule_distance(k, o.pack(), a, b, radius)
    assert got == pytest.approx(o.capsule_distance(a, b, radius), abs=1e-8)


# ---------------------------------------------------------------------------------------------
def _brute_trapped(history, horizon, threshold):
    """The Section 3 test computed directly from the configurations since the last clear."""
    if len(history) < horizon:
        return False
    w = np.array(history[-horizon:])
    steps = np.linalg.norm(np.diff(w, axis=0), axis=1)
    mean_step = steps.mean()
    if mean_step < 1e-12:
        return True
    spread = float(np.linalg.norm(w.std(axis=0)))
    return spread < threshold * mean_step * horizon / math.sqrt(12.0)


@pytest.mark.parametrize("njoints", [6, 7])
def test_local_minimum_detector_equals_brute_force(njoints):
    rng = np.random.default_rng(njoints)
    horizon, threshold = 12, 0.3
    det = LocalMinimumDetector(horizon, njoints, threshold)
    history = []
    q = np.zeros(njoints)
    agreed = {True: 0, False: 0}
    for t in range(600):
        if t % 150 == 149:
            det.clear()
            history = []
        # alternate straight runs (not trapped) and dithering about a point (trapped)
        if (t // 40) % 2 == 0:
            anchor = q = q + 0.01
        else:
            q = anchor + rng.normal(scale=0.01, size=njoints)
        det.push(q)
        history.append(q.copy())
        want = _brute_trapped(history, horizon, threshold)
        assert det.trapped() == want
        agreed[want] += 1
    assert agreed[True] > 50 and agreed[False] > 50  # both answers were exercised
