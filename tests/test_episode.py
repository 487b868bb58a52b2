"""Episode outcomes: faults end an episode with a reason, never an exception."""

import json

import mujoco
import numpy as np
import pytest

from apf_mj import episode as episode_mod
from apf_mj.cli import main
from apf_mj.episode import OUTCOMES, run_episode
from apf_mj.episode import engine as engine_mod
from apf_mj.scenario import load_scenario

from .conftest import TABLE2_START


def test_start_in_collision():
    q = list(TABLE2_START)
    q[1] += 1.0  # shoulder down into the sphere
    sc = load_scenario("paper_sphere", {"start.q": q})
    r, _ = run_episode(sc)
    assert r.outcome == "start_in_collision" and r.steps == 0 and r.min_clearance < 0


def test_goal_in_collision():
    q = list(TABLE2_START)
    q[1] += 1.0
    sc = load_scenario("paper_sphere", {"goal.q": q})
    r, _ = run_episode(sc)
    assert r.outcome == "goal_in_collision" and "touches" in r.reason


def test_unreachable_goal():
    sc = load_scenario(
        "paper_sphere", {"goal": {"position": [2.0, 0, 0.5], "euler_zyx": [0, 0, 0]}}
    )
    r, _ = run_episode(sc, mode="kinematic")
    assert r.outcome == "unreachable"


def test_collision_without_repulsion():
    """With k_rep = 0 the arm runs into the sphere: MuJoCo's contact ends the episode."""
    sc = load_scenario("paper_sphere", {"planner.k_rep": 0.0})
    r, _ = run_episode(sc)
    assert r.outcome == "collision"
    assert r.contacts >= 1 and r.first_contact_time is not None and r.min_clearance < 0.005


def test_step_budget():
    sc = load_scenario("paper_sphere", {"planner.max_steps": 5})
    r, _ = run_episode(sc)
    assert r.outcome == "step_budget" and r.steps == 5


def test_diverged(monkeypatch):
    """A simulation whose state turns NaN ends as 'diverged'."""
    real_step = mujoco.mj_step
    calls = {"n": 0}

    def bad_step(m, d):
        real_step(m, d)
        calls["n"] += 1
        if calls["n"] == 20:
            d.qvel[0] = np.nan

    monkeypatch.setattr(engine_mod.mujoco, "mj_step", bad_step)
    r, _ = run_episode(load_scenario("paper_sphere"))
    assert r.outcome == "diverged"


def test_every_outcome_is_documented():
    readme = episode_mod.__file__.rsplit("/apf_mj/", 1)[0] + "/README.md"
    text = open(readme).read()
    for outcome in OUTCOMES:
        assert f"`{outcome}`" in text


def test_run_json_and_trajectory(tmp_path, capsys):
    csv = tmp_path / "t.csv"
    code = main(["run", "paper_sphere", "--kinematic", "--json", "--trajectory", str(csv)])
    assert code == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in (
        "outcome",
        "contacts",
        "min_clearance",
        "final_position_error",
        "final_orientation_error",
        "steps",
    ):
        assert key in out
    assert out["outcome"] == "reached"
    assert set(out["planner_step_us"]) >= {"p50", "p98"}
    lines = csv.read_text().splitlines()
    assert lines[0].startswith("episode,time,q1")
    assert len(lines) == out["steps"] + 2  # header, the start, one row per step


def test_run_exit_code_1_on_failure(capsys):
    assert main(["run", "paper_sphere", "--kinematic", "--set", "planner.max_steps=3"]) == 1
    assert "step_budget" in capsys.readouterr().out


def test_min_clearance_is_the_exact_minimum_over_the_motion():
    """The lazily evaluated minimum equals a brute-force exact minimum over every recorded
    configuration (analytic capsule distances, reference implementation)."""
    from apf_mj.clearance import min_clearance
    from apf_mj.kinematics import Kinematics
    from apf_mj.scene import build_scene

    sc = load_scenario("paper_gantry", {"planner.max_steps": 300})
    scene = build_scene(sc)
    r, traj = run_episode(sc, scene=scene, record=True, mode="kinematic")
    kin = Kinematics(scene.model, sc.robot_description)
    brute = []
    for q in traj.q:
        kin.update(q)
        brute.append(min_clearance(kin, sc.obstacles))
    best = min(brute, key=lambda x: x[0])
    assert abs(r.min_clearance - best[0]) < 1e-9
    # the reported capsule attains it (adjacent capsules can tie at their shared end)
    from apf_mj.clearance import capsule_clearances

    t = min(range(len(brute)), key=lambda i: brute[i][0])
    kin.update(traj.q[t])
    i = kin.capsule_names.index(r.min_clearance_link)
    assert abs(capsule_clearances(kin, sc.obstacles)[i].min() - r.min_clearance) < 1e-9


def test_mujoco_warnings_do_not_write_a_log_into_the_working_directory(tmp_path, monkeypatch):
    """conftest routes MuJoCo's warnings to logging: a NaN state still counts as a warning in
    MjData (the episode's divergence check reads it) but leaves no MUJOCO_LOG.TXT behind."""
    import mujoco
    import numpy as np

    monkeypatch.chdir(tmp_path)
    m = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><freejoint/><geom size=".1"/></body></worldbody></mujoco>'
    )
    d = mujoco.MjData(m)
    d.qpos[0] = np.nan
    mujoco.mj_step(m, d)
    assert d.warning.number.sum() > 0
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_an_unknown_algorithm_is_a_one_line_error():
    """The registry's names: with_settings refuses another (a ScenarioError naming the key), and
    a PlannerSettings built in Python with one fails when the episode builds its planner."""
    from dataclasses import replace

    import pytest

    import apf_mj
    from apf_mj.errors import ApfMjValueError, ScenarioError

    sc = load_scenario("paper_sphere")
    with pytest.raises(ScenarioError, match=r"'planner.algorithm': expected one of \['apf'"):
        apf_mj.with_settings(sc, {"planner.algorithm": "nope"})
    bad = replace(sc, planner=replace(sc.planner, algorithm="nope"))
    with pytest.raises(ApfMjValueError, match="planner.algorithm: expected one of"):
        run_episode(bad)


@pytest.mark.parametrize("name", ["paper_gantry_tool", "panda_sphere", "jaco_sphere"])
def test_the_observers_measure_what_mujoco_does(name):
    """The engine measures each tick from one compiled forward kinematics
    (ClearanceMonitor.measure_rows): its TCP and capsule axes are MuJoCo's (mj_kinematics) to
    1e-12 m, and its lower bounds are the sampled clearances minus half a spacing, to the bit."""
    from apf_mj.episode import Episode
    from apf_mj.kinematics import Kinematics

    sc = load_scenario(name)
    ep = Episode(sc)
    monitor = ep.clearance.monitor
    assert monitor.compiled
    kin = Kinematics(ep.model, sc.robot_description)
    rng = np.random.default_rng(3)
    lo, hi = np.array(sc.robot_description.joint_ranges).T
    qs = rng.uniform(np.maximum(lo, -3.0), np.minimum(hi, 3.0), size=(20, kin.njoints))
    for q, (bounds, axes, tcp, sampled) in zip(qs, monitor.measure_rows(qs)):
        kin.update(q)
        assert np.abs(tcp - kin.tcp_pos()).max() < 1e-12
        segs = kin.capsule_segments()
        assert np.abs(axes - segs).max() < 1e-12
        per_cap = monitor.per_capsule(q)
        assert np.array_equal(bounds, per_cap - monitor.samples.half_spacing[:, None])
        assert sampled == per_cap.min()


def test_path_length_is_the_tcp_path_in_mujoco():
    """path_length: the TCP's path over the ticks, as MuJoCo places the TCP (to 1e-9 m)."""
    from apf_mj.kinematics import Kinematics
    from apf_mj.scene import build_scene

    sc = load_scenario("paper_gantry_tool", {"planner.max_steps": 400})
    scene = build_scene(sc)
    r, traj = run_episode(sc, scene=scene, record=True)
    kin = Kinematics(scene.model, sc.robot_description)
    tcps = []
    for q in traj.q:
        kin.update(q)
        tcps.append(kin.tcp_pos())
    brute = float(np.linalg.norm(np.diff(np.array(tcps), axis=0), axis=1).sum())
    assert r.path_length > 0.1
    assert abs(r.path_length - brute) < 1e-9
