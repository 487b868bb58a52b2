"""Every shipped scene compiles, holds its start for 0.1 s without warnings or contacts; the
contact sensors see a robot pushed into an obstacle."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from apf_mj.cli import main
from apf_mj.kinematics import Kinematics
from apf_mj.scenario import SCENARIO_DIR, load_scenario, read_toml
from apf_mj.scene import CAMERAS, build_scene


def _is_sweep(p) -> bool:
    """A sweep file (a base scenario or parts), whatever its name (mbm_*_sweep.toml too)."""
    top = read_toml(p)
    return "base" in top or "parts" in top


SCENARIOS = sorted(p for p in SCENARIO_DIR.glob("*.toml") if not _is_sweep(p))


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_scene_holds_start_without_warning_or_contact(path):
    scenario = load_scenario(path)
    scene = build_scene(scenario)
    m = scene.model
    kin = Kinematics(m, scenario.robot_description)
    starts = scenario.start_configurations()
    if scenario.start.pose is not None:
        # IK expansions may include branches through the floor (reported as
        # start_in_collision by an episode); the rest must hold like any start.
        free = []
        for q in starts:
            d = mujoco.MjData(m)
            d.qpos[kin.joint_qpos_adr] = q
            mujoco.mj_forward(m, d)
            if scene.obstacle_contacts(d) + scene.floor_contacts(d) + scene.self_contacts(d) == 0:
                free.append(q)
        assert free, "no IK start is free of contact"
        starts = free
    for q in starts:
        d = mujoco.MjData(m)
        d.qpos[kin.joint_qpos_adr] = q
        d.ctrl[:] = q
        steps = int(round(0.1 / m.opt.timestep))
        contacts = 0
        for _ in range(steps):
            mujoco.mj_step(m, d)
            contacts += scene.obstacle_contacts(d) + scene.floor_contacts(d)
            contacts += scene.self_contacts(d)
        assert contacts == 0
        assert all(int(w.number) == 0 for w in d.warning), "MuJoCo warned"
        assert np.abs(d.qpos[kin.joint_qpos_adr] - q).max() < 5e-3
    for cam in CAMERAS:
        m.camera(cam)  # every scene has the three named cameras


def _contacts_at(scene, q):
    kin = Kinematics(scene.model, scene.scenario.robot_description)
    d = mujoco.MjData(scene.model)
    d.qpos[kin.joint_qpos_adr] = q
    mujoco.mj_forward(scene.model, d)
    return scene.obstacle_contacts(d), d


def _first_contact(scene, q0, joint, direction):
    """Move one joint from q0 until MuJoCo reports a contact; (q before, q at contact, data)."""
    prev = np.array(q0, dtype=float)
    for dq in np.linspace(0, 1.5, 301)[1:]:
        q = np.array(q0, dtype=float)
        q[joint] += direction * dq
        n, d = _contacts_at(scene, q)
        if n:
            return prev, q, d
        prev = q
    return None


@pytest.mark.parametrize(
    "scene_name, q_name, joint, direction",
    [
        ("gantry_scene", "TABLE3_GOAL", 1, 1),
        ("gantry_scene", "TABLE3_GOAL", 0, 1),
        ("sphere_scene", "TABLE2_START", 1, 1),
        ("sphere_scene", "TABLE2_GOAL", 0, 1),
    ],
)
def test_contact_sensor_agrees_with_analytic_clearance(
    request, scene_name, q_name, joint, direction
):
    """Sweep a joint toward the obstacle: MuJoCo's first contact comes where the exact analytic
    clearance crosses zero (within the gantry mesh's chord error and the sweep's resolution)."""
    from apf_mj.clearance import min_clearance

    from . import conftest

    scene = request.getfixturevalue(scene_name)
    q0 = getattr(conftest, q_name)
    n0, _ = _contacts_at(scene, q0)
    assert n0 == 0
    found = _first_contact(scene, q0, joint, direction)
    assert found is not None, "the sweep never touched the obstacle"
    before, at, d = found
    kin = Kinematics(scene.model, scene.scenario.robot_description)
    obstacle = scene.scenario.obstacles[0]
    tol = getattr(obstacle, "chord_error", 0.0)
    tol = max(tol) if isinstance(tol, tuple) else tol
    kin.update(at)
    c_at = min_clearance(kin, scene.scenario.obstacles)[0]
    kin.update(before)
    c_before = min_clearance(kin, scene.scenario.obstacles)[0]
    step = 0.005 * 1.0  # 5 mrad per sweep step on a ~1 m arm
    assert c_at < tol + 1e-6
    assert c_before > -step
    # Every contact is robot vs obstacle or floor (never robot-robot), and one is the obstacle.
    m = scene.model
    names = [{m.geom(c.geom1).name, m.geom(c.geom2).name} for c in d.contact[: d.ncon]]
    assert any(nm.startswith("obstacle_0") for pair in names for nm in pair)
    for c in d.contact[: d.ncon]:
        assert sorted(m.geom_contype[[c.geom1, c.geom2]]) == [1, 2]


def test_robot_robot_contacts_are_the_self_pairs_only(gantry_scene):
    """Robot-robot contacts come only from the explicit self-collision pairs (never from the
    bitmasks, which filter robot-robot): a folded arm's contacts with itself are all pairs, and
    contact_self counts exactly them."""
    m = gantry_scene.model
    d = mujoco.MjData(m)
    d.qpos[:6] = [0, -np.pi / 2, 2.8, 0, 0, 0]
    mujoco.mj_forward(m, d)
    pairs = {(m.pair_geom1[i], m.pair_geom2[i]) for i in range(m.npair)}
    pairs |= {(b, a) for a, b in pairs}
    own = 0
    for c in d.contact[: d.ncon]:
        if m.geom_contype[c.geom1] == 1 and m.geom_contype[c.geom2] == 1:
            own += 1
            assert (c.geom1, c.geom2) in pairs
    assert own > 0 and gantry_scene.self_contacts(d) == own


def test_scene_xml_reloads(tmp_path, capsys):
    """`apf-mj scene --xml` writes MJCF that MuJoCo loads with the same bodies and geoms."""
    out = Path(tmp_path) / "gantry.xml"
    assert main(["scene", "paper_gantry", "--xml", str(out)]) == 0
    m = mujoco.MjModel.from_xml_path(str(out))
    ref = build_scene(load_scenario("paper_gantry")).model
    assert (m.nbody, m.ngeom, m.nsensor, m.nu) == (ref.nbody, ref.ngeom, ref.nsensor, ref.nu)
    assert "clearance" in capsys.readouterr().out
