"""The validity checker is exact in MuJoCo's own distances, and its goal zone.

Lockstep with ``mujoco.mj_geomDistance`` on the composed scene (:func:`apf_mj.scene.build_scene`):
for every robot (ur3, ur5, ur10, iiwa7, and the ur5 with a tool) and every obstacle kind (a
sphere, an aligned and a rotated box, gantries of 3, 7, 32 and 256 sector prisms with tilted
axes, the floor for links 2..n), at random configurations biased toward the obstacles, the
checker's clearance of each capsule to each obstacle equals the least MuJoCo distance of that
capsule to the obstacle's geoms to 1e-6 m (with the same sign where they overlap), and
``is_valid`` is MuJoCo's answer (obstacles at the margin, self pairs at the self margin) except
within 1e-6 m of a margin.
"""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from apf_mj.global_planning.validity import ValidityChecker
from apf_mj.kernels.validity import pair_bounds
from apf_mj.kinematics import Kinematics
from apf_mj.obstacles import Box, Gantry, Sphere
from apf_mj.scenario import load_scenario
from apf_mj.scene import build_scene

#: The robots: (name, the scenario they come from).
ROBOTS = {
    "ur3": "ur3_gantry",
    "ur5": "paper_gantry",
    "ur10": "ur10_gantry",
    "iiwa7": "iiwa7_gantry",
    "ur5_tool": "paper_gantry_tool",
}
#: [m] MuJoCo's distances are compared below this (mj_geomDistance's distmax).
DISTMAX = 0.12
TOL = 1e-6
MARGIN = 0.02


def _obstacle_sets(s: float) -> dict[str, tuple]:
    """Obstacles around a robot whose reach is ``s`` times the UR5's, every kind."""

    def p(x, y, z):
        return (s * x, s * y, s * z)

    return {
        "primitives": (
            Sphere(p(0.45, 0.25, 0.35), 0.12 * s),
            Box(p(-0.35, 0.35, 0.25), (0.25 * s, 0.2 * s, 0.3 * s)),
            Box(p(0.15, -0.5, 0.45), (0.3 * s, 0.12 * s, 0.22 * s), euler_zyx=(0.5, -0.4, 0.8)),
        ),
        "rings_32_3": (
            Gantry(p(0.6, 0.15, 0.35), (0.2, 1.0, 0.15), 0.32 * s, 0.5 * s, 0.3 * s, 32),
            Gantry(p(-0.5, -0.3, 0.4), (1.0, 0.3, -0.4), 0.2 * s, 0.34 * s, 0.2 * s, 3),
        ),
        "rings_7_256": (
            Gantry(p(0.55, -0.2, 0.3), (-0.3, 0.8, 0.5), 0.3 * s, 0.48 * s, 0.25 * s, 7),
            Gantry(p(-0.35, 0.45, 0.35), (0.9, -0.2, 0.3), 0.25 * s, 0.4 * s, 0.3 * s, 256),
        ),
    }


def _robot_scale(robot: str) -> float:
    sc = load_scenario(ROBOTS[robot])
    from apf_mj.global_planning.validity import reach_bounds

    return float(reach_bounds(sc.robot_description)[0] / 1.07)


class _Lockstep:
    """A scene, its checker and MuJoCo's distances of its capsules to its geoms."""

    def __init__(self, robot: str, obstacles, *, margin: float = MARGIN):
        sc = replace(load_scenario(ROBOTS[robot]), obstacles=tuple(obstacles), obstacle_paths=())
        self.scenario = sc
        self.model = m = build_scene(sc).model
        self.data = mujoco.MjData(m)
        desc = sc.robot_description
        self.kin = Kinematics(m, desc)
        self.checker = ValidityChecker(self.kin, sc.obstacles, margin=margin)
        self.caps = [m.geom(c.name).id for c in desc.capsules]
        self.links = [c.link for c in desc.capsules]
        self.geoms = [
            [g for g in range(m.ngeom) if m.geom_bodyid[g] == m.body(f"obstacle_{i}").id]
            for i in range(len(sc.obstacles))
        ] + [[m.geom("floor").id]]
        self.self_pairs = [(self.caps[i], self.caps[j]) for i, j in desc.self_collision_pairs]
        self.adr = self.kin.joint_qpos_adr
        self.out = np.empty((len(self.caps), len(self.geoms)))

    def ours(self, q) -> np.ndarray:
        """The checker's clearance of every capsule to every obstacle, then the floor."""
        pair_bounds(*self.checker._args, np.asarray(q, dtype=float), self.out)
        return self.out.copy()

    def mujoco(self, q, distmax: float = DISTMAX) -> tuple[np.ndarray, float]:
        """MuJoCo's (capsule x obstacle) least distances (inf: link 1 and the floor), and the
        least self-pair distance."""
        m, d = self.model, self.data
        d.qpos[self.adr] = q
        mujoco.mj_kinematics(m, d)
        out = np.full((len(self.caps), len(self.geoms)), np.inf)
        for i, g in enumerate(self.caps):
            for j, geoms in enumerate(self.geoms):
                if j == len(self.geoms) - 1 and self.links[i] == 1:
                    continue  # link 1 turns about the vertical: no floor check
                out[i, j] = min(mujoco.mj_geomDistance(m, d, g, h, distmax, None) for h in geoms)
        selfd = min(
            (mujoco.mj_geomDistance(m, d, a, b, distmax, None) for a, b in self.self_pairs),
            default=np.inf,
        )
        return out, selfd

    def near_configurations(self, rng, count: int):
        """``count`` random configurations, most with a capsule within DISTMAX of an
        obstacle (or overlapping it)."""
        ck = self.checker
        got = 0
        while got < count:
            q = rng.uniform(ck.q_min, ck.q_max)
            mine = self.ours(q)[:, :-1]
            if mine.min() < DISTMAX or rng.random() < 0.05:
                got += 1
                yield q


CASES = [(r, s) for r in ROBOTS for s in ("primitives", "rings_32_3", "rings_7_256")]


@pytest.mark.parametrize(("robot", "obstacles"), CASES)
def test_the_checker_equals_mujoco_distance_on_every_robot_and_kind(robot, obstacles):
    """Per capsule and obstacle, the checker's clearance is MuJoCo's to 1e-6 m where MuJoCo's
    is in [0, distmax), <= 0 where MuJoCo's is negative; is_valid is MuJoCo's answer except
    within 1e-6 m of a margin."""
    obs = _obstacle_sets(_robot_scale(robot))[obstacles]
    ls = _Lockstep(robot, obs)
    ck = ls.checker
    rng = np.random.default_rng(sum(map(ord, robot + obstacles)))
    compared = overlaps = near = decided = 0
    for q in ls.near_configurations(rng, 400):
        ours = ls.ours(q)
        mj, selfd = ls.mujoco(q)
        sep = (mj >= 0.0) & (mj < DISTMAX)
        assert np.all(np.abs(ours[sep] - mj[sep]) <= TOL), (q, ours[sep] - mj[sep])
        assert np.all(ours[mj < 0.0] < TOL), q
        compared += int(sep.sum())
        overlaps += int((mj < 0.0).sum())
        near += int((sep & (mj < 2 * MARGIN)).sum())
        # the state: obstacles at the margin, self pairs at the self margin
        low = mj.min()
        if abs(low - MARGIN) < TOL or abs(selfd - ck.self_margin) < TOL:
            continue
        assert ck.is_valid(q) == (low >= MARGIN and selfd >= ck.self_margin), (q, low, selfd)
        if 0.0 <= low < DISTMAX:
            assert abs(ck.clearance(q) - low) <= TOL
        decided += 1
    print(robot, obstacles, compared, overlaps, near, decided)
    assert compared > 300 and overlaps > 20 and near > 30 and decided > 380


def test_states_at_the_margin_are_decided_as_mujoco_decides():
    """States whose MuJoCo clearance is within a few mm of the margin (where the old sampled
    bound was wrong by up to 9 mm on the gantry): is_valid follows MuJoCo's distance."""
    ls = _Lockstep("ur5", load_scenario("paper_gantry").obstacles)
    ck = ls.checker
    rng = np.random.default_rng(11)
    centre = np.asarray(ls.scenario.start_configurations()[0])
    seen = {True: 0, False: 0}
    for _ in range(30000):
        q = np.clip(centre + rng.normal(0.0, 0.5, len(centre)), ck.q_min, ck.q_max)
        ours = ls.ours(q)
        if not MARGIN - 0.005 < ours.min() < MARGIN + 0.005:
            continue
        mj, selfd = ls.mujoco(q)
        low = mj.min()
        if abs(low - MARGIN) < TOL or abs(selfd - ck.self_margin) < TOL:
            continue
        want = low >= MARGIN and selfd >= ck.self_margin
        assert ck.is_valid(q) == want, (q, low, selfd)
        seen[want] += 1
        if min(seen.values()) >= 40:
            break
    assert min(seen.values()) >= 40


# ---------------------------------------------------------------------------------------------
# The goal zone
@pytest.fixture(scope="module")
def zone():
    """The Table 4 checker and a goal configuration whose exact clearance is between the zone's
    margin and the checker's."""
    sc = load_scenario("paper_gantry")
    ck = ValidityChecker.for_robot(sc.robot_description, sc.obstacles, margin=0.02)
    rng = np.random.default_rng(4)
    centre = np.asarray(sc.start_configurations()[0])
    for _ in range(20000):
        g = np.clip(centre + rng.normal(0.0, 0.6, 6), ck.q_min, ck.q_max)
        if 0.009 < ck.clearance(g) < 0.013 and ck.self_clearance(g) > 0.02:
            return ck, g
    raise AssertionError("no goal configuration 9-13 mm from the obstacles")


def test_a_state_just_inside_the_zone_gets_its_margin_and_just_outside_not(zone):
    ck, g = zone
    assert not ck.is_valid(g)
    ck.set_goal_zone(g, radius=0.05, margin=0.005)
    try:
        assert ck.goal_zone is not None and ck.goal_zone[1] == 0.05
        assert ck.is_valid(g) and ck.margin_at(g) == 0.005 and ck.goal_distance(g) == 0.0
        # along joint 6 (R_6 small): d(q) = R_6 |dq_6|, just inside and just outside the radius
        j = 5
        inside, outside = g.copy(), g.copy()
        inside[j] += 0.999 * 0.05 / ck.reach[j]
        outside[j] += 1.001 * 0.05 / ck.reach[j]
        assert ck.goal_distance(inside) < 0.05 < ck.goal_distance(outside)
        assert ck.margin_at(inside) == 0.005 and ck.margin_at(outside) == ck.margin
        assert ck.is_valid(inside) == (ck.clearance(inside) >= 0.005)
        assert ck.is_valid(outside) == (ck.clearance(outside) >= 0.02)
        assert ck.is_valid(inside) and not ck.is_valid(outside)
        # several goals: the nearest counts
        other = np.clip(g + 1.0, ck.q_min, ck.q_max)
        ck.set_goal_zone(np.stack([other, g]), radius=0.05, margin=0.005)
        assert ck.is_valid(g) and ck.goal_distance(g) == 0.0
    finally:
        ck.set_goal_zone(None)
    assert ck.goal_zone is None and not ck.is_valid(g) and ck.margin_at(g) == ck.margin


def test_a_motion_leaving_the_zone_is_held_to_the_margin_outside(zone):
    """Each interpolated state at its own margin: a motion from the goal within the zone is
    valid; the same motion run on until its states leave the zone is not (they are within
    the zone's margin of the obstacle but not the checker's), and so is a path ending there."""
    ck, g = zone
    ck.set_goal_zone(g, radius=0.05, margin=0.005)
    try:
        j = 5
        step = np.zeros(6)
        step[j] = 0.04 / ck.reach[j]  # 4 cm of link motion at most: within the zone
        assert ck.motion_valid(g, g + step) and ck.motion_valid(g + step, g)
        far = np.zeros(6)
        far[j] = 0.2 / ck.reach[j]  # runs out of the zone while still near the obstacle
        states = [g + t * far for t in np.linspace(0.0, 1.0, 41)]
        out = [q for q in states if ck.goal_distance(q) > 0.05]
        assert out and any(ck.clearance(q) < 0.02 for q in out)
        assert not ck.motion_valid(g, g + far)
        assert ck.path_valid(np.stack([g + step, g]))
        assert not ck.path_valid(np.stack([g, g + far]))
    finally:
        ck.set_goal_zone(None)
    assert not ck.motion_valid(g + step, g)  # no zone: the goal itself is too near


def test_the_goal_zone_is_bounded():
    sc = load_scenario("paper_gantry")
    ck = ValidityChecker.for_robot(sc.robot_description, sc.obstacles, margin=0.02)
    g = np.zeros(6)
    for goals, radius, margin in [
        (np.zeros(5), 0.05, 0.01),
        (np.zeros((0, 6)), 0.05, 0.01),
        (np.full(6, np.nan), 0.05, 0.01),
        (g, -0.1, 0.01),
        (g, math.inf, 0.01),
        (g, 0.05, 0.03),
        (g, 0.05, -0.001),
        (g, 0.05, True),
    ]:
        with pytest.raises(ValueError, match="goal zone"):
            ck.set_goal_zone(goals, radius, margin)
    assert ck.goal_zone is None
