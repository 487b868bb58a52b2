"""The baselines: mink's collision bound in the right units, Khatib's FIRAS law, and every
algorithm selectable from a scenario."""

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from apf_mj.episode import run_episode
from apf_mj.planners import Problem, make_planner
from apf_mj.planners.apf import APFPlanner
from apf_mj.scenario import load_scenario

from .conftest import TABLE2_START

mink = pytest.importorskip("mink")


def _robot_sphere_distance(model, data, geoms, sphere):
    return min(mujoco.mj_geomDistance(model, data, g, sphere, 1.0, None) for g in geoms)


@pytest.mark.parametrize("dt", [0.002, 0.008, 0.05, 0.2])
def test_mink_collision_bound_is_per_step_whatever_dt(sphere_scene, dt):
    """J_n v <= gain (d - d_min) / dt: in one step of dt the distance closes by at most
    gain (d - d_min), the same fraction for every dt (no hidden 1/dt scaling)."""
    m = sphere_scene.model
    cfg = mink.Configuration(m)
    q = np.array(TABLE2_START)
    q[1] += 0.55  # shoulder down, 2-3 cm over the sphere
    cfg.update(q)
    robot = [i for i in range(m.ngeom) if m.geom_contype[i] == 1]
    sphere = m.geom("obstacle_0").id
    d0 = _robot_sphere_distance(m, cfg.data, robot, sphere)
    assert 0.005 < d0 < 0.05
    task = mink.FrameTask("flange", "site", position_cost=1.0, orientation_cost=0.0)
    target = cfg.get_transform_frame_to_world("flange", "site")
    down = mink.SE3.from_translation(np.array([0.0, 0.0, -0.1]))
    task.set_target(down @ target)  # pull the flange into the sphere
    gain, d_min = 0.85, 0.0
    limit = mink.CollisionAvoidanceLimit(
        m,
        [([m.geom(i).name for i in robot], ["obstacle_0"])],
        gain=gain,
        minimum_distance_from_collisions=d_min,
        collision_detection_distance=0.2,
    )
    v = mink.solve_ik(cfg, [task], dt, "daqp", damping=1e-6, limits=[limit])
    cfg.integrate_inplace(v, dt)
    d1 = _robot_sphere_distance(m, cfg.data, robot, sphere)
    closed = d0 - d1
    assert closed > 0.2 * gain * (d0 - d_min)  # the task does push toward the sphere ...
    assert closed <= gain * (d0 - d_min) + 2e-3  # ... by at most the bound (+ 2nd order)


def test_firas_force_law(sphere_scene):
    """apf-khatib: |F| = eta (1/rho - 1/rho_0) / rho^2 along the sphere's normal."""
    sc = load_scenario(
        "paper_sphere", {"planner.algorithm": "apf-khatib", "planner.implementation": "reference"}
    )
    p = make_planner(Problem.from_scenario(sc, sphere_scene))
    assert isinstance(p, APFPlanner) and p.settings.repulsion_profile == "firas"
    c = np.array(sc.obstacles[0].center)
    u = np.array([0.0, 0.6, 0.8])
    for rho in (0.01, 0.05, 0.09):
        pt = c + (sc.obstacles[0].radius + rho) * u
        f = p.repulsive_forces(pt[None], np.array([rho]), np.zeros(1), np.zeros(1, dtype=int))[0]
        eta, rho0 = p.settings.k_firas, p.settings.influence_distance
        assert np.allclose(f, eta * (1 / rho - 1 / rho0) / rho**2 * u, rtol=1e-12)
    assert not p.settings.escape and not p.settings.paper_weights


@pytest.mark.parametrize("algorithm", ["apf", "apf-khatib", "mink"])
def test_every_algorithm_runs_from_a_scenario(algorithm):
    sc = load_scenario("paper_sphere", {"planner.algorithm": algorithm})
    a, _ = run_episode(sc, mode="kinematic")
    b, _ = run_episode(sc, mode="kinematic")
    assert a.outcome == "reached" and a.contacts == 0
    assert (a.steps, a.final_q) == (b.steps, b.final_q)  # deterministic


def test_fast_and_reference_khatib_agree(sphere_scene):
    sc = load_scenario("paper_sphere", {"planner.algorithm": "apf-khatib"})
    problem = Problem.from_scenario(sc, sphere_scene)
    fast = make_planner(problem)
    ref = make_planner(replace(problem, settings=replace(sc.planner, implementation="reference")))
    assert type(fast).__name__ == "FastAPFPlanner"
    for p in (fast, ref):
        p.reset(sc.start_configurations()[0])
    for _ in range(300):
        a, b = fast.step(), ref.step()
        assert np.abs(a.q - b.q).max() < 1e-9
        if a.reached:
            break
