"""Moving goals and moving obstacles (issue 13): scenario files, the mocap scene, the planners'
response to a moving obstacle, the episode's verdict and tracking figures, the servo API."""

from __future__ import annotations

import csv
import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from apf_mj.clearance import min_clearance
from apf_mj.episode import run_episode, tracking_figures
from apf_mj.errors import ApfMjError, ScenarioError
from apf_mj.kinematics import Kinematics
from apf_mj.motion import Motion, obstacle_at
from apf_mj.obstacles import Box, Sphere
from apf_mj.paths import slerp
from apf_mj.planners import Problem
from apf_mj.planners.apf import APFPlanner
from apf_mj.planners.compiled import FastAPFPlanner
from apf_mj.scenario import load_scenario, scenario_from_dict
from apf_mj.scene import build_scene
from apf_mj.servo import Servo

START = ["-pi/1.7", "-pi/3", "pi/4", "pi/6", "pi/4", "pi/20"]  # Table 2


def _doc(**extra) -> dict:
    doc = {
        "name": "t",
        "start": {"q": START},
        "goal": {"q": ["-pi/0.9", "-pi/6", "pi/4", "pi/3", "-pi/4", "pi/20"]},
    }
    doc.update(extra)
    return doc


# ---- scenario files ---------------------------------------------------------------------------
def test_a_goal_path_is_read_interpolated_and_slerped():
    q0 = [1.0, 0.0, 0.0, 0.0]
    q1 = [math.cos(0.5), 0.0, 0.0, math.sin(0.5)]  # 1 rad about z
    doc = _doc(
        goal_path={
            "waypoints": [
                {"t": 1.0, "position": [0.4, 0.0, 0.3], "quat": q0},
                {"t": 3.0, "position": [0.4, 0.4, 0.5], "quat": q1},
            ]
        }
    )
    del doc["goal"]
    sc = scenario_from_dict(doc)
    gp = sc.goal_path
    assert sc.moving and sc.motion_duration == 3.0
    # the goal is the path's last pose; before the first waypoint it holds the first
    assert sc.goal.position == pytest.approx((0.4, 0.4, 0.5))
    assert gp.position(0.0) == pytest.approx([0.4, 0.0, 0.3])
    assert gp.position(2.5) == pytest.approx([0.4, 0.3, 0.45])  # 3/4 of the way, linearly
    # halfway in time, half the angle (slerp), independently of the chord
    half = gp.quat(2.0)
    assert half == pytest.approx([math.cos(0.25), 0.0, 0.0, math.sin(0.25)], abs=1e-12)
    assert slerp(np.array(q0), np.array(q1), 0.5) == pytest.approx(half, abs=1e-12)
    assert gp.position(10.0) == pytest.approx([0.4, 0.4, 0.5])  # held after the last


def test_a_goal_path_from_csv_relative_to_the_scenario(tmp_path):
    (tmp_path / "hand.csv").write_text(
        "t,x,y,z,yaw,pitch,roll\n0,0.4,0,0.3,0,3.14159,0\n2,0.5,0.1,0.3,0,3.14159,0\n"
    )
    f = tmp_path / "s.toml"
    f.write_text(
        'name = "s"\n[start]\nq = ["-pi/1.7", "-pi/3", "pi/4", "pi/6", "pi/4", "pi/20"]\n'
        '[goal_path]\ncsv = "hand.csv"\n'
    )
    sc = load_scenario(f)
    assert sc.goal_path.position(1.0) == pytest.approx([0.45, 0.05, 0.3])


@pytest.mark.parametrize(
    "extra, key",
    [
        ({"goal_path": {"waypoints": [{"t": 0, "position": [0.4, 0, 0.3]}]}}, "key 'goal'"),
        ({"goal_path": {}}, "goal_path.waypoints"),
        ({"goal_path": {"waypoints": [{"t": 0, "position": [0.4, 0]}]}}, "position"),
    ],
)
def test_bad_goal_paths_name_the_key(extra, key):
    with pytest.raises(ScenarioError) as e:
        scenario_from_dict(_doc(**extra))
    assert key in str(e.value)


def test_obstacle_paths_move_centres_and_orientations():
    doc = _doc(
        obstacles=[
            {
                "type": "box",
                "size": [0.2, 0.2, 0.2],
                "path": [
                    {"t": 0, "center": [0.5, -0.5, 0.3], "euler_zyx": [0, 0, 0]},
                    {"t": 2, "center": [0.5, 0.5, 0.3], "euler_zyx": [1.0, 0, 0]},
                ],
            },
            {"type": "sphere", "center": [0.0, 0.6, 0.3], "radius": 0.1},
        ]
    )
    sc = scenario_from_dict(doc)
    motion = Motion(sc)
    assert motion.moving == (0,) and motion.duration == 2.0
    box = motion.obstacle(0, 1.0)
    assert isinstance(box, Box) and box.center == pytest.approx((0.5, 0.0, 0.3))
    yaw = np.arctan2(box.rotation[1, 0], box.rotation[0, 0])
    assert yaw == pytest.approx(0.5)  # halfway, by slerp
    assert motion.velocity(0, 1.0) == pytest.approx([0.0, 0.5, 0.0])
    assert motion.velocity(0, 5.0) == pytest.approx([0.0, 0.0, 0.0])  # it has stopped
    assert motion.obstacle(1, 1.0) is sc.obstacles[1]  # standing
    # a sphere has no orientation: its path takes t and center only
    bad = _doc(
        obstacles=[
            {
                "type": "sphere",
                "radius": 0.1,
                "path": [{"t": 0, "center": [0.5, 0, 0.3], "quat": [1, 0, 0, 0]}],
            }
        ]
    )  # noqa: E501
    with pytest.raises(ScenarioError, match=r"obstacles\[0\].path\[0\].quat"):
        scenario_from_dict(bad)


def test_paths_must_fit_the_episode():
    doc = _doc(
        obstacles=[
            {
                "type": "sphere",
                "radius": 0.1,
                "path": [{"t": 0, "center": [2.0, 0, 0.3]}, {"t": 100, "center": [3.0, 0, 0.3]}],
            }
        ],  # noqa: E501
        planner={"max_steps": 1000},  # 8 s at 125 Hz
    )
    with pytest.raises(ScenarioError, match="planner.max_steps"):
        scenario_from_dict(doc)


# ---- the scene ------------------------------------------------------------------------------
def _held(center_path, *, k_rep=None, algorithm="apf"):
    """A UR5 holding the Table 2 start (start = goal) while a 0.1 m sphere follows a path."""
    doc = _doc(
        obstacles=[{"type": "sphere", "radius": 0.1, "path": center_path}],
        planner={"algorithm": algorithm, "max_steps": 1500},
    )
    doc["goal"] = {"q": START}
    if k_rep is not None:
        doc["planner"]["k_rep"] = k_rep
    return scenario_from_dict(doc)


def _through_the_flange(speed=0.3):
    """A path that runs straight through the Table 2 start's flange, along x, at ``speed``."""
    sc = load_scenario("paper_sphere")
    flange = sc.robot_description.tcp_pose(np.array(sc.start_configurations()[0]))[:3, 3]
    a, b = flange + [-0.6, 0, 0], flange + [0.6, 0, 0]
    return flange, [
        {"t": 0.5, "center": a.tolist()},
        {"t": 0.5 + 1.2 / speed, "center": b.tolist()},
    ]


def test_a_moving_obstacle_is_a_mocap_body_whose_contacts_are_counted():
    _, path = _through_the_flange()
    sc = _held(path)
    scene = build_scene(sc)
    m = scene.model
    body = m.body("obstacle_0")
    assert m.nmocap == 1 and body.mocapid[0] == 0
    data = mujoco.MjData(m)
    adr = [m.joint(j).qposadr[0] for j in sc.robot_description.joint_names]
    data.qpos[adr] = sc.start_configurations()[0]
    kin = Kinematics(m, sc.robot_description)
    kin.update(sc.start_configurations()[0])
    counts = []
    for t in np.linspace(0.0, 5.0, 51):  # the sphere sweeps through the flange's capsules
        scene.move(data, t)
        mujoco.mj_forward(m, data)
        counts.append(scene.obstacle_contacts(data))
        assert data.xpos[body.id] == pytest.approx(sc.obstacle_paths[0].position(t))
        # MuJoCo's contacts agree with the analytic clearance of the sphere where it is
        ball = obstacle_at(sc.obstacles[0], sc.obstacle_paths[0], t)
        clear = min_clearance(kin, (ball,))[0]
        if abs(clear) > 1e-3:
            assert (counts[-1] > 0) == (clear < 0), (t, clear, counts[-1])
    assert counts[0] == 0 and max(counts) > 0 and counts[-1] == 0


def test_an_arm_that_does_not_dodge_is_hit_and_the_episode_says_when():
    """With (almost) no repulsion the held arm is hit where the sphere crosses the flange: the
    episode's verdict is a collision at about that time (sphere radius 0.1 m, 0.3 m/s)."""
    flange, path = _through_the_flange(0.3)
    sc = _held(path, k_rep=1e-9)
    r, _ = run_episode(sc)
    assert r.outcome == "collision" and r.contacts > 0
    # the sphere's surface reaches the flange's capsules 0.1 m + their radius before its centre
    t_centre = 0.5 + 0.6 / 0.3
    assert t_centre - 0.1 / 0.3 - 0.4 < r.first_contact_time < t_centre


@pytest.mark.parametrize("speed", [0.2, 0.5])
def test_the_apf_arm_dodges_a_sphere_through_its_flange_and_returns(speed):
    flange, path = _through_the_flange(speed)
    sc = _held(path)
    r, traj = run_episode(sc, record=True)
    a = traj.arrays()
    moved = np.linalg.norm(a["tcp"] - flange, axis=1).max()
    assert r.outcome == "reached", r.reason
    assert r.contacts == 0 and r.min_clearance > 0
    assert moved > 0.05  # it made way ...
    assert r.final_position_error <= sc.planner.position_tolerance  # ... and came back
    assert r.sim_time >= sc.motion_duration  # not reached before the sphere had passed


def test_without_velocity_the_held_arm_does_not_dodge():
    """The same sphere, seen standing at each tick (velocity zero): its repulsion is faded at
    the goal like a standing obstacle's and the held arm does not move at all, while with the
    velocity it makes way. The velocity is what makes the difference (the lookahead and the
    unfaded repulsion)."""
    sc = _held(_through_the_flange(0.5)[1])
    scene = build_scene(sc)
    planner = FastAPFPlanner(
        Problem(sc.robot_description, sc.obstacles, sc.goal, sc.planner, model=scene.model)
    )
    motion = Motion(sc)
    q = np.array(sc.start_configurations()[0])
    planner.reset(q)
    moved = {}
    for still in (True, False):
        planner.reset(q)
        worst = 0.0
        for k in range(600):
            t = k * sc.simulation.control_period
            v = None if still else motion.velocity(0, t)
            planner.set_obstacle(0, motion.obstacle(0, t), v)
            info = planner.step()
            worst = max(worst, float(np.abs(info.q - q).max()))
        moved[still] = worst
    assert moved[True] < 1e-9 < 0.05 < moved[False]


def test_lookahead_makes_an_approaching_obstacle_critical_earlier():
    sc = load_scenario("paper_sphere")
    q = np.array(sc.start_configurations()[0])
    flange = sc.robot_description.tcp_pose(q)[:3, 3]
    scene = build_scene(sc)
    ball = Sphere(center=tuple(flange + [0.0, 0.0, 0.32]), radius=0.1)  # ~15 cm above, out of rho_0
    counts = {}
    for v in (0.0, -0.5, 0.5):  # standing, coming down at 0.5 m/s, going away
        for impl in (FastAPFPlanner, APFPlanner):
            p = impl(Problem(sc.robot_description, (ball,), sc.goal, sc.planner, model=scene.model))
            p.reset(q)
            p.set_obstacle(0, ball, (0.0, 0.0, v))
            counts[v, impl.__name__] = p.step().n_critical
    for impl in ("FastAPFPlanner", "APFPlanner"):
        assert counts[-0.5, impl] > counts[0.0, impl] == counts[0.5, impl]


# ---- the compiled step and the reference agree in moving scenes -------------------------------
@pytest.mark.parametrize("name", ["crossing_sphere", "moving_table", "teleop_gantry"])
def test_every_moving_step_equals_the_reference(name):
    sc = load_scenario(name)
    motion = Motion(sc)
    scene = build_scene(sc)
    problem = Problem(
        sc.robot_description,
        tuple(motion.obstacles(0.0)),
        motion.goal(0.0),
        sc.planner,
        model=scene.model,
    )
    ref = APFPlanner(problem)
    fast = FastAPFPlanner(problem)
    q0 = sc.start_configurations()[0]
    ref.reset(q0)
    fast.reset(q0)
    mov = at_goal = 0
    for k in range(1200):
        t = k * sc.simulation.control_period
        for p in (ref, fast):
            p.set_goal(motion.goal(t))
            for i in motion.moving:
                p.set_obstacle(i, motion.obstacle(i, t), motion.velocity(i, t))
        a, b = ref.step(), fast.step()
        assert np.abs(a.q - b.q).max() < 1e-12, k
        assert (
            a.reached,
            a.local_minimum,
            a.escape_started,
            a.trapped,
            a.n_critical,
            a.n_moving,
        ) == (
            b.reached,
            b.local_minimum,
            b.escape_started,
            b.trapped,
            b.n_critical,
            b.n_moving,
        )
        mov += int(a.n_moving > 0)
        tol = sc.planner.position_tolerance
        at_goal += int(a.n_moving > 0 and a.position_error <= tol)
        fast.q = ref.q.copy()
    if motion.moving:  # the moving obstacles' branches ran
        assert mov > 100
    if name == "moving_table":  # ... the one at the goal too: the held arm makes way
        assert at_goal > 0


# ---- the episode ----------------------------------------------------------------------------
def test_tracking_figures_find_a_known_lag():
    """A TCP that follows the goal 0.2 s late: lag 0.2 s, and the error of that delay."""
    t = np.arange(0.0, 6.0, 0.008)

    def goal(x):
        return np.array([0.1 * x, 0.0, 0.0])

    tcp = np.array([goal(x - 0.2) for x in t])
    f = tracking_figures(t, tcp, goal)
    assert f["lag"] == pytest.approx(0.2, abs=0.008)
    assert f["p50"] == pytest.approx(0.02, abs=1e-9) and f["p95"] == pytest.approx(0.02, abs=1e-9)
    assert tracking_figures([0.0, 0.5], [[0, 0, 0]] * 2, goal) == {
        "p50": None,
        "p95": None,
        "lag": None,
    }


def test_teleop_gantry_tracks_the_goal_and_records_it(tmp_path):
    sc = load_scenario("teleop_gantry")
    r, traj = run_episode(sc, record=True)
    assert r.outcome == "reached" and r.contacts == 0 and r.self_contacts == 0
    assert r.sim_time >= sc.motion_duration
    assert 0 < r.tracking_error_p50 < r.tracking_error_p95 < 0.3
    assert 0 < r.tracking_lag < 1.0
    assert r.planner_step_us["p99"] >= r.planner_step_us["p50"] > 0
    out = tmp_path / "t.csv"
    traj.write_csv(out)
    rows = list(csv.DictReader(open(out)))
    assert {"goal_x", "goal_y", "goal_z", "obstacle0_x", "obstacle0_y", "obstacle0_z"} <= set(
        rows[0]
    )
    last = rows[-1]
    assert float(last["goal_y"]) == pytest.approx(0.1, abs=1e-6)  # the path's last waypoint
    # the recorded goal is the path's at each tick
    for row in rows[:: len(rows) // 7]:
        want = sc.goal_path.position(float(row["time"]))
        got = [float(row[f"goal_{c}"]) for c in "xyz"]
        assert got == pytest.approx(want, abs=1e-5)


def test_a_moving_obstacle_is_in_the_trajectory():
    sc = load_scenario("crossing_sphere")
    r, traj = run_episode(sc, mode="kinematic", record=True)
    a = traj.arrays()
    assert a["obstacles"].shape == (len(a["time"]), 2, 3)
    assert np.ptp(a["obstacles"][:, 0], axis=0).max() == 0.0  # the Table 2 sphere stands
    for k in (0, len(a["time"]) // 2, len(a["time"]) - 1):
        want = sc.obstacle_paths[1].position(a["time"][k])
        assert a["obstacles"][k, 1] == pytest.approx(want)


@pytest.mark.parametrize("name", ["crossing_sphere", "moving_table"])
def test_the_shipped_moving_scenes_are_collision_free(name):
    sc = load_scenario(name)
    r, _ = run_episode(sc)
    assert r.outcome == "reached", r.reason
    assert r.contacts == r.self_contacts == r.floor_contacts == 0
    assert r.sim_time >= sc.motion_duration


def test_a_realtime_run_is_paced_and_counts_its_missed_ticks():
    import time

    sc = load_scenario("paper_sphere", {"planner.max_steps": 60})
    t0 = time.perf_counter()
    r, _ = run_episode(sc, realtime=2.0)  # twice real time: 4 ms a tick
    wall = time.perf_counter() - t0
    assert wall >= 0.9 * r.sim_time / 2.0  # paced: it took its simulated time (halved)
    assert isinstance(r.missed_ticks, int) and 0 <= r.missed_ticks <= r.steps

    def slow(model, data):  # every tick takes longer than its 4 ms
        time.sleep(0.006)

    r, _ = run_episode(sc, realtime=2.0, on_tick=slow)
    assert r.missed_ticks >= r.steps - 1
    assert run_episode(sc)[0].missed_ticks is None
    with pytest.raises(ValueError, match="realtime"):
        run_episode(sc, realtime=0.0)


# ---- the servo ------------------------------------------------------------------------------
def test_the_servo_gives_the_episode_loops_targets_in_a_moving_scene():
    """set_goal and set_obstacle (with the obstacles' velocities) at every tick, then step():
    the targets of a kinematic episode of the moving scene, to 1e-12 rad."""
    for name in ("crossing_sphere", "teleop_gantry"):
        sc = load_scenario(name)
        _, traj = run_episode(sc, mode="kinematic", record=True)
        a = traj.arrays()
        motion = Motion(sc)
        servo = Servo(sc.robot, motion.obstacles(0.0), sc.planner, goal=motion.goal(0.0))
        servo.reset(sc.start_configurations()[0])
        for k, want in enumerate(a["target"][1:]):
            t = a["time"][k]
            servo.set_goal(motion.goal(t))
            for i in motion.moving:
                servo.set_obstacle(i, motion.obstacle(i, t), motion.velocity(i, t))
            assert np.abs(servo.step() - want).max() < 1e-12


def test_the_servo_estimates_a_velocity_from_consecutive_steps_calls():
    """(c_k - c_{k-1}) / period from the last call of the previous step (a second call in the
    same step keeps that reference); none after a skipped step or across a reset."""
    sc = load_scenario("paper_sphere")
    ball = sc.obstacles[0]
    servo = Servo(sc.robot, (ball,), sc.planner, goal=sc.goal, period=0.01)
    servo.reset(sc.start_configurations()[0])
    servo.set_obstacle(0, ball)
    servo.step()
    servo.set_obstacle(0, replace(ball, center=(0.45, 0.41, 0.1)))
    f = servo.planner._fields[0]
    assert f["moving"] == 1 and f["vel"] == pytest.approx([0.0, 1.0, 0.0])
    servo.set_obstacle(0, ball.moved((0.45, 0.42, 0.1)))  # again in the same step
    assert servo.planner._fields[0]["vel"] == pytest.approx([0.0, 2.0, 0.0])
    servo.step()
    servo.step()  # a call skipped a step: no estimate
    servo.set_obstacle(0, replace(ball, center=(0.45, 0.5, 0.1)))
    assert servo.planner._fields[0]["moving"] == 0
    servo.step()
    servo.reset(sc.start_configurations()[0])
    servo.set_obstacle(0, ball.moved((0.45, 0.6, 0.1)))  # no reference across a reset
    assert servo.planner._fields[0]["moving"] == 0


def test_mink_sees_a_moving_obstacle_where_it_is():
    pytest.importorskip("mink")
    from apf_mj.planners.mink import MinkPlanner

    sc = load_scenario("crossing_sphere", {"planner.algorithm": "mink"})
    scene = build_scene(sc)
    p = MinkPlanner(
        Problem(sc.robot_description, sc.obstacles, sc.goal, sc.planner, model=scene.model)
    )
    p.reset(sc.start_configurations()[0])
    moved = replace(sc.obstacles[1], center=(0.3, 0.2, 0.55))
    p.set_obstacle(1, moved)
    body = scene.model.body("obstacle_1").id
    assert p.configuration.data.xpos[body] == pytest.approx(moved.center)
    with pytest.raises(ValueError, match="mocap"):
        p.set_obstacle(0, sc.obstacles[0])  # the Table 2 sphere stands: it is no mocap body


def test_the_planner_kinematics_use_the_robots_own_model():
    """The servo plans on the robot's own model (no scene): the same as on the scene's."""
    sc = load_scenario("crossing_sphere")
    problem = Problem(sc.robot_description, sc.obstacles, sc.goal, sc.planner)
    a = FastAPFPlanner(problem)  # (no model: the robot's own)
    b = FastAPFPlanner(replace(problem, model=build_scene(sc).model))
    q = sc.start_configurations()[0]
    a.reset(q)
    b.reset(q)
    assert np.abs(a.step().q - b.step().q).max() == 0.0


# ---- teleoperation (the logic the viewer calls; the suite has no display) ----------------------
def test_the_arm_follows_a_dragged_goal_marker():
    """The viewer's drag moves the goal marker (a mocap body); MarkerGoal hands its pose to the
    planner each tick. Here the test drags it 10 cm up over 4 s: the arm follows without contact
    and the episode runs until the caller stops it."""
    from apf_mj.teleop import MarkerGoal, teleop_scenario

    sc = teleop_scenario(load_scenario("paper_gantry"))
    assert sc.simulation.settle_time == 0 and sc.planner.max_steps * 0.008 > 3000
    scene = build_scene(sc, goal_marker=True)
    source = MarkerGoal(scene)
    g0 = np.array(sc.goal.position)
    ticks = {"n": 0}

    def drag(model, data):
        ticks["n"] += 1
        if 2.0 < data.time < 6.0:
            data.mocap_pos[scene.goal_mocap] = g0 + [0.0, 0.0, 0.1 * (data.time - 2.0) / 4.0]
        return ticks["n"] < 1100

    r, traj = run_episode(sc, scene=scene, on_tick=drag, goal_source=source, record=True)
    assert r.outcome == "step_budget" and r.reason == "stopped by the caller"
    assert r.contacts == r.self_contacts == r.floor_contacts == 0
    tcp = traj.arrays()["tcp"][-1]
    assert np.linalg.norm(tcp - (g0 + [0.0, 0.0, 0.1])) < 0.01
    assert 100 < source.updates < 1100  # the goal changed while dragged, not every tick
    assert traj.arrays()["goal"][-1] == pytest.approx(g0 + [0.0, 0.0, 0.1])


def test_view_teleop_needs_a_display(monkeypatch, capsys):
    from apf_mj.cli import main

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    assert main(["view", "paper_gantry", "--teleop"]) == 2
    assert "display" in capsys.readouterr().err


# ---- obstacles move fast, and validated -------------------------------------------------------
@pytest.mark.parametrize("name", ["crossing_sphere", "moving_table", "paper_gantry"])
def test_moved_equals_a_rebuilt_obstacle(name):
    """Obstacle.moved (the fast copy of a moving obstacle) gives the obstacle that the kind's
    constructor builds at that centre: the same packed parameters and distances."""
    sc = load_scenario(name)
    rng = np.random.default_rng(3)
    pts = rng.uniform(-1.0, 1.0, (50, 3))
    for o in sc.obstacles:
        c = tuple(np.asarray(o.center) + [0.1, -0.2, 0.05])
        fast, slow = o.moved(c), replace(o, center=c)
        assert type(fast) is type(o) and fast.center == slow.center
        assert np.array_equal(fast.pack(), slow.pack())
        assert np.allclose(fast.distance(pts), slow.distance(pts), atol=1e-12)
        assert o.center != fast.center  # the original stands where it was
        with pytest.raises(ValueError, match="center"):
            o.moved((np.nan, 0.0, 0.0))
        with pytest.raises(ValueError, match="center"):
            o.moved((1e3, 0.0, 0.0))
    box = Box(center=(0.5, 0.0, 0.2), size=(0.2, 0.3, 0.1))
    turned = box.moved((0.4, 0.1, 0.2), (math.cos(0.3), 0.0, 0.0, math.sin(0.3)))
    assert np.array_equal(
        turned.pack(), replace(box, center=(0.4, 0.1, 0.2), quat=turned.quat).pack()
    )


# ---- sweeps of moving obstacles ---------------------------------------------------------------
def test_a_sweep_draws_the_crossings_and_rejects_unavoidable_ones():
    from apf_mj.sweep import load_sweep
    from apf_mj.sweep.problems import _Checker, _through_the_base, problem

    sweep = load_sweep("sweep_moving_track")
    checker = _Checker(sweep)
    base_path = sweep.base.obstacle_paths[0]
    speeds = []
    for i in range(12):
        sc, params = problem(sweep, i, checker)
        path = sc.obstacle_paths[0]
        shift = path.positions[0] - base_path.positions[0]
        assert np.allclose(path.positions - base_path.positions, shift)  # one shift for all
        assert -0.15 <= shift[0] <= 0.15 and shift[1] == 0 and -0.3 <= shift[2] <= 0.35
        length = np.linalg.norm(np.diff(path.positions, axis=0), axis=1).sum()
        speed = length / (path.times[-1] - path.times[0])
        assert 0.1 <= speed <= 0.5 and 0.0 <= path.times[0] <= 5.0
        assert params["obstacle0_speed"] == pytest.approx(speed)
        assert params["obstacle0_delay"] == pytest.approx(path.times[0])
        assert sc.obstacles[0].center == pytest.approx(path.positions[0])
        assert 0.06 <= sc.obstacles[0].radius <= 0.15
        assert _through_the_base(sc, checker, sc.start_configurations()[0]) == ""
        speeds.append(speed)
    assert np.ptp(speeds) > 0.1  # drawn, not fixed
    # a path straight through the shoulder is refused as unavoidable
    sc, _ = problem(sweep, 0, checker)
    through = replace(
        base_path,
        positions=np.array([[-0.8, 0.0, 0.1], [0.8, 0.0, 0.1]]),
        times=np.array([0.0, 4.0]),
    )
    sc = replace(sc, obstacle_paths=(through,))
    assert "link 1" in _through_the_base(sc, checker, sc.start_configurations()[0])


def test_a_moving_sweep_checks_its_ranges(tmp_path):
    from apf_mj.sweep import load_sweep

    def sweep(extra: str) -> str:
        f = tmp_path / "s.toml"
        f.write_text(
            'name = "s"\nbase = "crossing_hold"\nepisodes = 2\nseed = 1\n[[obstacles]]\n'
            "index = 0\n" + extra
        )
        return str(f)

    with pytest.raises(ScenarioError, match="speed_low"):
        load_sweep(sweep("speed_low = 0.0\nspeed_high = 0.5\n"))
    with pytest.raises(ScenarioError, match="max_steps"):  # 1.8 m at 0.01 m/s: past the episode
        load_sweep(sweep("speed_low = 0.01\nspeed_high = 0.5\n"))
    with pytest.raises(ScenarioError, match="center_low"):  # a moving one's centre is its path's
        load_sweep(sweep("center_low = [0, 0, 0]\ncenter_high = [0, 0, 0]\n"))
    assert load_sweep(sweep("delay_low = 0.0\ndelay_high = 2.0\n")).obstacles[0].delay is not None


@pytest.mark.slow  # a system test: a whole sweep (12 episodes), then its report
def test_the_report_tabulates_collisions_against_speed(tmp_path):
    from apf_mj.report import by_speed, write_report
    from apf_mj.sweep import run_sweep

    out = tmp_path / "r"
    run_sweep("sweep_moving_hold", out, episodes=4, workers=1, progress=False)
    table = by_speed(list(csv.DictReader(open(out / "episodes.csv"))))
    assert table and {t["variant"] for t in table} == {
        "algorithm=apf",
        "algorithm=mink",
        "algorithm=apf-guided",
    }
    assert sum(t["valid"] for t in table) == 12
    for t in table:
        assert 0.1 <= t["speed_low"] < t["speed_high"] <= 0.6
        assert t["collision"] <= t["valid"] and 0 <= t["collision_rate"] <= 1
    write_report(out, plots=False)
    assert "Against the moving obstacle's speed" in (out / "report.md").read_text()
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    assert all(r["feasible"] == "" for r in rows)  # no oracle label for a moving scene
    try:
        import ompl  # noqa: F401
    except ImportError:
        return
    assert all("moving scene" in r["feasible_reason"] for r in rows)


# ---- dm_control -------------------------------------------------------------------------------
def test_the_dm_control_environment_moves_its_obstacles():
    pytest.importorskip("dm_control")
    from apf_mj.dm_env import APFPolicy, load

    env = load("crossing_sphere")
    policy = APFPolicy(env)
    ts = env.reset()
    body = env.physics.model.body("obstacle_1").id
    path = env.task.scenario.obstacle_paths[1]
    steps = 0
    while not ts.last():
        ts = env.step(policy(ts))
        steps += 1
        if steps == 200:  # the mocap sphere where its path has it at the last physics step's
            # start (the engine's: moved before every physics step)
            t = env.physics.data.time - env.task.scenario.simulation.timestep
            assert env.physics.data.xpos[body] == pytest.approx(path.position(t))
    assert env.task.outcome == "reached" and env.physics.data.time >= path.duration


def test_bad_paths_on_the_command_line_are_one_line_and_exit_2(tmp_path, capsys):
    from apf_mj.cli import main

    f = tmp_path / "s.toml"
    f.write_text(
        'name = "s"\n[start]\nq = ["-pi/1.7", "-pi/3", "pi/4", "pi/6", "pi/4", "pi/20"]\n'
        '[goal_path]\ncsv = "missing.csv"\n'
    )
    assert main(["check", str(f)]) == 2
    err = capsys.readouterr().err
    assert "missing.csv" in err and "goal_path.csv" in err and "Traceback" not in err
    f.write_text(
        'name = "s"\n[start]\nq = ["-pi/1.7", "-pi/3", "pi/4", "pi/6", "pi/4", "pi/20"]\n'
        '[goal]\nq = ["-pi/0.9", "-pi/6", "pi/4", "pi/3", "-pi/4", "pi/20"]\n'
        '[[obstacles]]\ntype = "sphere"\nradius = 0.1\n'
        "path = [{ t = 1.0, center = [0.5, 0, 0.3] }, { t = 0.5, center = [0.6, 0, 0.3] }]\n"
    )
    assert main(["check", str(f)]) == 2
    err = capsys.readouterr().err
    assert "obstacles[0].path[1].t" in err and "increasing" in err


def test_settings_that_end_an_episode_before_its_paths_are_refused(tmp_path):
    import apf_mj
    from apf_mj.sweep import load_sweep

    sc = load_scenario("teleop_gantry")  # its goal path ends at 16 s
    with pytest.raises(ScenarioError, match="planner.max_steps"):
        apf_mj.with_settings(sc, {"planner.max_steps": 1000})  # 8 s at 125 Hz
    assert apf_mj.with_settings(sc, {"planner.max_steps": 2500}).planner.max_steps == 2500
    f = tmp_path / "s.toml"
    f.write_text(
        'name = "s"\nbase = "teleop_gantry"\nepisodes = 2\nseed = 1\n'
        "[[variant]]\nmax_steps = 1000\n"
    )
    with pytest.raises(ScenarioError, match="planner.max_steps"):
        load_sweep(f)


def test_teleop_on_a_goal_path_scene_follows_the_marker_not_the_path():
    """The marker takes the goal path's place (it starts at the path's first pose): a dragged
    marker stays where it was dragged."""
    from apf_mj.teleop import MarkerGoal, teleop_scenario

    base = load_scenario("teleop_gantry")
    sc = teleop_scenario(base)
    assert sc.goal_path is None and sc.goal.position == base.goal_path.pose(0.0).position
    scene = build_scene(sc, goal_marker=True)
    source = MarkerGoal(scene)
    target = np.array([0.3, 0.1, 0.6])
    ticks = {"n": 0}

    def drag(model, data):
        ticks["n"] += 1
        if data.time > 0.5:
            data.mocap_pos[scene.goal_mocap] = target
        return ticks["n"] < 900

    r, traj = run_episode(sc, scene=scene, on_tick=drag, goal_source=source, record=True)
    assert r.contacts == 0 and np.linalg.norm(traj.arrays()["tcp"][-1] - target) < 0.02
    assert traj.arrays()["goal"][-1] == pytest.approx(target)


def test_the_episode_checks_a_planners_reached_against_the_moving_goal():
    """The ompl baseline plans once, to the goal where it was at the start: when it arrives
    there the goal has moved on, and the episode does not count it as reached."""
    pytest.importorskip("ompl")
    sc = load_scenario("teleop_gantry", {"planner.algorithm": "ompl"})
    r, _ = run_episode(sc, mode="kinematic")
    assert r.outcome != "reached" and r.final_position_error > 0.1


def test_a_path_ending_on_the_last_tick_boundary():
    """The goal counts as reached at a tick that starts once the paths have ended: with
    max_steps ticks the last starts at (max_steps - 1) * period, which must reach the end."""
    path = [{"t": 0.0, "center": [2.0, 0.0, 0.3]}, {"t": 8.0, "center": [2.5, 0.0, 0.3]}]
    doc = _doc(obstacles=[{"type": "sphere", "radius": 0.1, "path": path}])
    doc["goal"] = {"q": START}
    doc["planner"] = {"max_steps": 1000}  # the last tick starts at 7.992 s < 8 s
    with pytest.raises(ScenarioError, match="max_steps"):
        scenario_from_dict(doc)
    doc["planner"] = {"max_steps": 1001}  # ... at 8.0 s
    r, _ = run_episode(scenario_from_dict(doc), mode="kinematic")
    assert r.outcome == "reached", r.reason


def test_more_bad_moving_input_is_refused(tmp_path):
    from apf_mj.sweep import load_sweep

    path = [{"t": 0, "center": [0.5, 0, 0.3]}]
    both = _doc(obstacles=[{"type": "sphere", "radius": 0.1, "center": [5, 5, 5], "path": path}])
    with pytest.raises(ScenarioError, match=r"obstacles\[0\].center"):
        scenario_from_dict(both)
    for header, row, what in (
        ("t,x,y,z,qw", "0,0.4,0,0.3,1", "qx, qy, qz"),  # a partial orientation
        ("t,x,y,z,yaw,pitch,roll", "0,0.4,0,0.3,50,0,0", "4 pi"),  # angles, not metres
    ):
        (tmp_path / "p.csv").write_text(f"{header}\n{row}\n")
        from apf_mj.paths import Path3

        with pytest.raises(ScenarioError, match=what):
            Path3.from_csv(tmp_path / "p.csv")
    (tmp_path / "bom.csv").write_bytes(b"\xef\xbb\xbft,x,y,z\n0,0.4,0,0.3\n")  # Excel's CSV
    assert Path3.from_csv(tmp_path / "bom.csv").position(0.0) == pytest.approx([0.4, 0, 0.3])

    def sweep(text: str) -> str:
        f = tmp_path / "s.toml"
        f.write_text('name = "s"\nepisodes = 2\nseed = 1\n' + text)
        return str(f)

    hold = 'base = "crossing_hold"\n[[obstacles]]\nindex = 0\n'
    with pytest.raises(ScenarioError, match="path_shift_high"):
        load_sweep(sweep(hold + "path_shift_low = [0, 0, 0]\npath_shift_high = [150, 0, 0]\n"))
    slow = "speed_low = 0.1\nspeed_high = 0.5\n[[variant]]\nmax_steps = 1000\n"
    with pytest.raises(ScenarioError, match="max_steps"):  # the drawn paths, every variant
        load_sweep(sweep(hold + slow))
    goal = (
        "[goal]\nposition_low = [0.4, 0, 0.3]\nposition_high = [0.5, 0.1, 0.4]\n"
        "euler_zyx_low = [0, 0, 0]\neuler_zyx_high = [0, 0, 0]\n"
    )
    with pytest.raises(ScenarioError, match="goal_path"):
        load_sweep(sweep('base = "crossing_track"\n' + goal))


def test_a_sweeps_fingerprint_follows_its_goal_paths_csv(tmp_path):
    from apf_mj.sweep import load_sweep

    (tmp_path / "hand.csv").write_text("t,x,y,z\n0,0.4,0,0.3\n2,0.45,0.1,0.3\n")
    (tmp_path / "base.toml").write_text(
        'name = "b"\n[start]\nq = ["-pi/1.7", "-pi/3", "pi/4", "pi/6", "pi/4", "pi/20"]\n'
        '[goal_path]\ncsv = "hand.csv"\n'
    )
    (tmp_path / "s.toml").write_text('name = "s"\nbase = "base.toml"\nepisodes = 2\nseed = 1\n')
    before = load_sweep(tmp_path / "s.toml").fingerprint
    (tmp_path / "hand.csv").write_text("t,x,y,z\n0,0.4,0,0.3\n2,0.45,0.2,0.3\n")
    assert load_sweep(tmp_path / "s.toml").fingerprint != before


def test_a_dm_control_time_limit_shorter_than_the_paths_is_refused():
    pytest.importorskip("dm_control")
    from apf_mj.dm_env import load

    with pytest.raises(ApfMjError, match="time_limit"):
        load("crossing_sphere", time_limit=2.0)
