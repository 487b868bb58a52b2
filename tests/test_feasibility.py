"""Global planning (apf_mj.global_planning): the validity checker against MuJoCo, the motion
resolution bound, the feasibility oracle's answers and reproducibility, the `apf-mj feasible`
command, ruckig's time parameterisation and the `ompl` baseline in physics."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from apf_mj.clearance import CapsuleSamples, ClearanceMonitor, capsule_clearances
from apf_mj.errors import ApfMjError
from apf_mj.global_planning.validity import ValidityChecker, reach_bounds
from apf_mj.kinematics import Kinematics
from apf_mj.pose import Pose
from apf_mj.scenario import load_scenario
from apf_mj.scene import build_scene
from apf_mj.settings import PlannerSettings

from .conftest import without_compile_note


def _needs_plan():
    pytest.importorskip("ompl")
    pytest.importorskip("ruckig")


# ---------------------------------------------------------------------------------------------
# The validity checker
def test_reach_bounds_bound_every_link_point_motion():
    """A joint step dq moves no capsule sample by more than sum_j R_j |dq_j|."""
    sc = load_scenario("paper_gantry")
    kin = Kinematics(build_scene(sc).model, sc.robot_description)
    reach = reach_bounds(sc.robot_description)
    samples = CapsuleSamples(kin, 0.01)
    radius = samples.radius
    rng = np.random.default_rng(0)
    for _ in range(300):
        q = rng.uniform(-np.pi, np.pi, 6)
        dq = rng.normal(0.0, 0.05, 6) * (rng.random(6) < 0.5)
        kin.update(q)
        p0 = samples.points()
        kin.update(q + dq)
        p1 = samples.points()
        # a surface point is at most the radius farther from an axis than its axis sample
        moved = np.linalg.norm(p1 - p0, axis=1) + radius * np.abs(dq).sum()
        assert moved.max() <= reach @ np.abs(dq) + 1e-12


def _robot_obstacle_pairs(model, robot):
    caps = [(model.geom(c.name).id, c.link) for c in robot.capsules]
    others = [i for i in range(model.ngeom) if model.geom_contype[i] == 2]
    floor = model.geom("floor").id
    return [(g, o) for g, link in caps for o in others if not (o == floor and link == 1)]


def _mujoco_clearance(model, data, pairs) -> float:
    return min(mujoco.mj_geomDistance(model, data, g, o, 1.0, None) for g, o in pairs)


@pytest.mark.parametrize("name", ["paper_gantry", "paper_sphere"])
def test_the_checker_never_calls_free_what_mujoco_finds_within_the_margin(name):
    """At a few hundred random configurations near the obstacles that the checker calls free,
    MuJoCo's own distance between every robot capsule and every obstacle geom (and the floor,
    links 2..n) is at least the margin; the checker's clearance is MuJoCo's (to 1e-6 m: the
    checker is exact in MuJoCo's geometry, tests/test_validity_exact.py) and never exceeds the
    exact analytic clearance (MuJoCo's geometry contains the analytic solid)."""
    sc = load_scenario(name)
    scene = build_scene(sc)
    model = scene.model
    data = mujoco.MjData(model)
    kin = Kinematics(model, sc.robot_description)
    margin = 0.02
    checker = ValidityChecker(kin, sc.obstacles, margin=margin)
    monitor = ClearanceMonitor(kin, sc.obstacles)  # sampled clearances to the obstacles alone
    pairs = _robot_obstacle_pairs(model, sc.robot_description)
    adr = kin.joint_qpos_adr
    centres = [sc.start_configurations()[0], np.asarray(sc.goal_q)]
    rng = np.random.default_rng(7)
    free = near = 0
    for _ in range(20000):
        if free >= 400:
            break
        c = centres[rng.integers(2)]
        q = np.clip(c + rng.normal(0.0, 0.4, 6), checker.q_min, checker.q_max)
        if not -0.02 < monitor.per_capsule(q).min() < margin + 0.03:  # near the obstacle
            continue
        bound = checker.clearance(q)
        data.qpos[adr] = q
        mujoco.mj_forward(model, data)
        mj = _mujoco_clearance(model, data, pairs)
        kin.update(q)
        exact = capsule_clearances(kin, sc.obstacles).min()
        assert abs(bound - mj) <= 1e-6 and bound <= exact + 1e-6
        if checker.is_valid(q):
            free += 1
            near += bound < margin + 0.01
            assert mj >= margin, (q, mj)
        else:  # near an obstacle, or folded onto itself
            assert bound < margin or checker.self_clearance(q) < checker.self_margin
    assert free >= 400 and near >= 100  # many of them close to the margin


def test_the_checker_rejects_joint_ranges_and_counts_checks():
    sc = load_scenario("paper_gantry")
    checker = ValidityChecker.for_robot(sc.robot_description, sc.obstacles, margin=0.02)
    q = np.asarray(sc.start_configurations()[0])
    assert checker.is_valid(q)
    out = q.copy()
    out[2] = 3.5  # the elbow's range is +-pi
    assert not checker.is_valid(out) and checker.clearance(out) == -np.inf
    n = checker.states_checked
    checker.motion_valid(q, q + 0.1)
    assert checker.states_checked > n
    with pytest.raises(ValueError):
        ValidityChecker.for_robot(sc.robot_description, sc.obstacles, margin=-1.0)


def test_motion_steps_keep_every_link_point_within_the_motion_step():
    sc = load_scenario("paper_gantry")
    checker = ValidityChecker.for_robot(sc.robot_description, sc.obstacles, margin=0.02)
    rng = np.random.default_rng(3)
    for _ in range(50):
        a, b = rng.uniform(-3, 3, (2, 6))
        n = checker.motion_steps(a, b)
        assert checker.reach @ np.abs(b - a) / n <= checker.motion_step + 1e-12
    # OMPL's resolution: a Euclidean step of resolution * extent moves no point more than that
    extent = 20.0
    step = checker.resolution(extent) * extent
    assert np.linalg.norm(checker.reach) * step == pytest.approx(checker.motion_step)


# ---------------------------------------------------------------------------------------------
# The oracle
def _dense_clearance(scenario, path, step=0.001) -> float:
    """The exact analytic clearance (obstacles) along a path at a fine resolution (no link point
    moves more than ``step`` between evaluations)."""
    kin = Kinematics(build_scene(scenario).model, scenario.robot_description)
    reach = reach_bounds(scenario.robot_description)
    best = np.inf
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(reach @ np.abs(b - a) / step)))
        for t in np.linspace(0.0, 1.0, n + 1):
            kin.update(a + t * (b - a))
            best = min(best, capsule_clearances(kin, scenario.obstacles).min())
    return best


def test_the_table3_problem_is_feasible_and_its_path_valid_at_a_fine_resolution():
    _needs_plan()
    from apf_mj.global_planning.oracle import check_feasibility

    sc = load_scenario("paper_gantry")
    r = check_feasibility(sc)
    assert r.feasible, r.reason
    assert r.path.shape[1] == 6 and len(r.path) >= 2
    np.testing.assert_allclose(r.path[0], sc.start_configurations()[0])
    assert 0 < r.time_ms < 3000 and r.states_checked > 0 and r.ik_solutions == 8
    # the path ends on an IK solution of the goal
    from apf_mj.robots.dh import fk_flange

    np.testing.assert_allclose(fk_flange(r.path[-1]), sc.goal.matrix(), atol=1e-6)
    # at a resolution ten times finer: every state valid with the margin less the bound's half
    fine = ValidityChecker.for_robot(
        sc.robot_description, sc.obstacles, margin=r.margin - 0.005, motion_step=0.001
    )
    assert fine.path_valid(r.path)
    assert _dense_clearance(sc, r.path) >= r.margin - 0.005
    d = r.to_dict()
    assert d["answer"] == "feasible" and len(d["path"]) == len(r.path)
    json.dumps(d)


def _gantry_with_goal(position, euler=(1.09, -0.37, 1.96)):
    from apf_mj.rotations import euler_zyx_to_matrix

    t = np.eye(4)
    t[:3, :3] = euler_zyx_to_matrix(*euler)
    t[:3, 3] = position
    return replace(load_scenario("paper_gantry"), goal=Pose.from_matrix(t), goal_q=None)


def test_a_goal_inside_the_gantry_wall_is_infeasible():
    _needs_plan()
    from apf_mj.global_planning.oracle import NO_FREE_GOAL, check_feasibility

    # in the wall: 0.6 m from the bore axis (bore 0.5, outer 0.9), 0.1 m behind the front face
    sc = _gantry_with_goal((0.05, 0.45, 0.2))
    g = sc.obstacles[0]
    assert g.distance(np.array([0.05, 0.45, 0.2])) < -0.05
    r = check_feasibility(sc)
    assert r.answer == "infeasible" and r.reason.startswith(NO_FREE_GOAL), r.reason
    assert r.ik_solutions > 0 and r.goal_configurations == 0 and r.path is None


def test_unreachable_goals_and_starts_in_collision_are_infeasible():
    _needs_plan()
    from apf_mj.global_planning.oracle import NO_IK, START_IN_COLLISION, check_feasibility

    r = check_feasibility(_gantry_with_goal((3.0, 0.0, 0.5)))
    assert r.answer == "infeasible" and r.reason == NO_IK
    sc = load_scenario("paper_gantry")
    r = check_feasibility(sc, margin=0.05)  # the upper arm is 3.9 cm above the floor
    assert r.answer == "infeasible" and r.reason.startswith(START_IN_COLLISION)
    assert "upper_arm" in r.reason and "floor" in r.reason


def test_an_impossible_budget_gives_unknown():
    _needs_plan()
    from apf_mj.global_planning.oracle import check_feasibility

    r = check_feasibility(load_scenario("paper_gantry"), budget=1e-6)
    assert r.answer == "unknown" and "budget" in r.reason and r.path is None


def test_the_budget_is_work_so_a_slow_machine_gets_the_same_answer(monkeypatch):
    """A query stops after budget * STATES_PER_SECOND configuration checks, not after a time:
    with every check made slower than the whole budget allows in wall time, the answers (and
    the paths, the checks counted) are the same as at full speed, feasible or unknown."""
    _needs_plan()
    import time

    from apf_mj.global_planning import oracle

    sc = load_scenario("paper_gantry")

    def answers():
        # Table 3's search needs more than one check (1e-5 s of work) and fewer than 3,000
        return [oracle.check_feasibility(sc, budget=b) for b in (1e-5, 0.02)]

    quick = answers()
    assert [a.answer for a in quick] == ["unknown", "feasible"]
    assert "configuration checks" in quick[0].reason

    monkeypatch.setattr(oracle, "WALL_FACTOR", 1000.0)  # the backstop out of the way
    is_valid, motion_valid = ValidityChecker.is_valid, ValidityChecker.motion_valid

    def slow_state(self, q):
        time.sleep(5e-3)
        return is_valid(self, q)

    def slow_motion(self, q0, q1, **kw):
        time.sleep(5e-3)
        return motion_valid(self, q0, q1, **kw)

    monkeypatch.setattr(ValidityChecker, "is_valid", slow_state)
    monkeypatch.setattr(ValidityChecker, "motion_valid", slow_motion)
    slow = answers()
    assert slow[1].search_ms > 1000 * 0.02  # a wall-clock budget would have stopped it
    for a, b in zip(quick, slow):
        assert (a.answer, a.states_checked) == (b.answer, b.states_checked)
    assert np.array_equal(quick[1].path, slow[1].path)


def test_goal_configurations_are_shifted_next_to_the_start():
    from apf_mj.global_planning.oracle import goal_configurations

    sc = load_scenario("paper_gantry")
    robot = sc.robot_description
    lo = np.array([a for a, _ in robot.joint_ranges])
    hi = np.array([b for _, b in robot.joint_ranges])
    q0 = np.asarray(sc.start_configurations()[0])  # q1 = 4 pi / 3
    goals = goal_configurations(robot, sc.goal.matrix(), q0, lo, hi)
    assert len(goals) == 8
    assert np.all(goals >= lo) and np.all(goals <= hi)
    for k in (-2, -1, 1, 2):  # no other multiple of 2 pi within the range is nearer the start
        other = goals + 2 * np.pi * k
        inside = (other >= lo) & (other <= hi)
        assert np.all(np.abs(other - q0)[inside] >= np.abs(goals - q0)[inside] - 1e-9)
    # the scenario's goal joint angles are one of them
    assert np.min(np.abs(goals - np.asarray(sc.goal_q)).max(axis=1)) < 1e-6


_PATH_SCRIPT = (
    "import json; from apf_mj.scenario import load_scenario; "
    "from apf_mj.global_planning.oracle import check_feasibility; "
    "r = check_feasibility(load_scenario('paper_table4'), start_index=5, seed=11); "
    "print(json.dumps(r.path.tolist()))"
)


def test_the_same_seed_gives_the_same_path_in_process_and_in_another_process():
    _needs_plan()
    from apf_mj.global_planning.oracle import check_feasibility

    sc = load_scenario("paper_table4")
    a = check_feasibility(sc, start_index=5, seed=11)
    b = check_feasibility(sc, start_index=5, seed=11)
    other = check_feasibility(sc, start_index=5, seed=12)
    assert a.feasible and b.feasible and other.feasible
    assert np.array_equal(a.path, b.path)
    out = subprocess.run(
        [sys.executable, "-c", _PATH_SCRIPT], capture_output=True, text=True, check=True
    )
    assert np.array_equal(np.array(json.loads(out.stdout)), a.path)
    assert "leaked" not in out.stderr


def test_the_feasible_command_prints_json_and_no_leaks():
    _needs_plan()
    out = subprocess.run(
        [sys.executable, "-m", "apf_mj", "feasible", "paper_gantry", "--json", "--seed", "3"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    assert "leaked" not in out.stderr and without_compile_note(out.stderr) == ""
    lines = out.stdout.strip().splitlines()
    assert len(lines) == 1
    d = json.loads(lines[0])
    assert d["scenario"] == "paper_gantry" and d["start_index"] == 0
    assert d["answer"] == "feasible" and d["seed"] == 3 and len(d["path"]) == d["waypoints"]


def test_the_feasible_command_exit_codes(capsys):
    _needs_plan()
    from apf_mj.cli import main

    assert main(["feasible", "paper_table4", "--start", "6"]) == 0
    assert "feasible" in capsys.readouterr().out
    assert main(["feasible", "paper_gantry", "--set", "planner.ompl_margin=0.05"]) == 1
    assert "start in collision" in capsys.readouterr().out
    assert main(["feasible", "paper_gantry", "--start", "1"]) == 2
    assert "--start" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["feasible", "paper_gantry", "--seed", "0"])
    assert exc.value.code == 2


def test_missing_packages_name_the_extra(monkeypatch, capsys):
    from apf_mj.cli import main
    from apf_mj.global_planning.oracle import require_ompl
    from apf_mj.global_planning.trajectory import require_ruckig

    monkeypatch.setitem(sys.modules, "ompl", None)
    monkeypatch.setitem(sys.modules, "ruckig", None)
    for need in (require_ompl, require_ruckig):
        with pytest.raises(ApfMjError, match=r"apf-mj\[plan\]"):
            need()
    assert main(["feasible", "paper_gantry"]) == 2
    assert "apf-mj[plan]" in capsys.readouterr().err
    sc = load_scenario("paper_gantry", {"planner.algorithm": "ompl"})
    from apf_mj.episode import run_episode

    with pytest.raises(ApfMjError, match=r"\[plan\]"):
        run_episode(sc)


# ---------------------------------------------------------------------------------------------
# Time parameterisation
def test_ruckig_keeps_the_path_and_the_limits():
    pytest.importorskip("ruckig")
    from apf_mj.global_planning.trajectory import time_parameterise

    rng = np.random.default_rng(5)
    path = np.cumsum(rng.normal(0.0, 0.6, (5, 6)), axis=0)
    v = np.array([3.0, 3.0, 3.0, 2.0, 2.0, 1.0]) * 0.3
    tp = time_parameterise(path, v, 2.0, 20.0, 0.008)
    np.testing.assert_array_equal(tp.q[-1], path[-1])
    assert abs(tp.duration - sum(tp.segment_durations)) < 1e-12
    assert len(tp.q) == int(np.ceil(tp.duration / 0.008 - 1e-9))
    speeds = np.abs(tp.velocities(path[0]))
    assert np.all(speeds <= v + 1e-9)
    acc = np.abs(np.diff(tp.velocities(path[0]), axis=0)) / 0.008
    assert acc.max() <= 2.0 + 1e-6
    # every sample lies on its segment of the polyline (the motion that was checked)
    for q in tp.q:
        dist = []
        for a, b in zip(path[:-1], path[1:]):
            s = np.clip(np.dot(q - a, b - a) / np.dot(b - a, b - a), 0, 1)
            dist.append(np.abs(a + s * (b - a) - q).max())
        assert min(dist) < 1e-9


# ---------------------------------------------------------------------------------------------
# The ompl baseline
def test_the_ompl_settings_are_bounded():
    for bad in (
        {"ompl_budget": 0.0},
        {"ompl_margin": 2.0},
        {"ompl_seed": 0},
        {"ompl_velocity_scale": 1.5},
        {"ompl_acceleration": 0.0},
        {"ompl_jerk": 0.0},
    ):
        with pytest.raises(ValueError, match=next(iter(bad))):
            PlannerSettings(**bad)
    PlannerSettings(algorithm="ompl")


def test_the_ompl_baseline_reaches_table3_in_physics_within_the_speed_limits():
    _needs_plan()
    from apf_mj.episode import run_episode
    from apf_mj.planners import Planner, Problem, make_planner

    sc = load_scenario("paper_gantry", {"planner.algorithm": "ompl"})
    scene = build_scene(sc)
    p = make_planner(Problem.from_scenario(sc, scene))
    assert isinstance(p, Planner)
    r, traj = run_episode(sc, scene=scene, record=True)
    assert r.outcome == "reached", r.reason
    assert r.contacts == 0 and r.floor_contacts == 0
    assert r.final_position_error < sc.planner.position_tolerance
    a = traj.arrays()
    t = a["time"]
    ticks = len(t) - round(sc.simulation.settle_time / sc.simulation.control_period) - 1
    limits = np.asarray(sc.robot_description.velocity_limits)
    planned = np.abs(np.diff(a["target"][: ticks + 1], axis=0)) / np.diff(t[: ticks + 1])[:, None]
    assert np.all(planned <= sc.planner.ompl_velocity_scale * limits + 1e-9)
    measured = np.abs(np.diff(a["q"], axis=0)) / np.diff(t)[:, None]
    assert np.all(measured <= limits)


def test_the_ompl_baseline_on_table4(capsys):
    """Table 4 with the ompl baseline: every start reaches the goal with 0 contacts."""
    _needs_plan()
    from apf_mj.episode import run_episode

    sc = load_scenario("paper_table4", {"planner.algorithm": "ompl"})
    scene = build_scene(sc)
    results = [run_episode(sc, start_index=i, scene=scene)[0] for i in range(7)]
    ok = [r.outcome == "reached" and r.contacts == 0 and r.floor_contacts == 0 for r in results]
    assert sum(ok) == 7, [(r.outcome, r.reason, r.contacts) for r in results]


def test_an_ompl_episode_without_a_path_says_why(monkeypatch):
    _needs_plan()
    import apf_mj.global_planning.oracle as oracle
    from apf_mj.episode import run_episode

    # the 5 cm margin alone (down the ladder, 2 cm already has a path)
    monkeypatch.setattr(oracle, "LADDER", ())
    sc = load_scenario("paper_gantry", {"planner.algorithm": "ompl", "planner.ompl_margin": 0.05})
    r, _ = run_episode(sc, mode="kinematic")
    assert r.outcome == "local_minimum"
    assert r.reason.startswith("no path: infeasible, start in collision"), r.reason
    assert r.steps == 1 and r.contacts == 0
