"""The oracle's feasibility labels against an independent check in MuJoCo's own distances
(issue 20: "the oracle's label agrees with an exact MuJoCo-distance check on >= 95 % of
problems").

Reads a sweep's results folder (``apf-mj sweep ... --out DIR``), rebuilds every problem's scene
from the sweep file and seed recorded in ``DIR/sweep.json`` (checking that the rebuilt start and
goal equal the row's cells) and answers each problem again, written from scratch here: no part of
``apf_mj.global_planning`` (its checker, kernels or oracle) is used; only the scene
(:func:`apf_mj.scene.build_scene`), the closed-form IK (:func:`apf_mj.robots.ik.ik_all`), MuJoCo and
OMPL.

**Validity of a configuration q** (``qpos = q``, ``mj_kinematics``): q is inside the model's
joint ranges, and ``mujoco.mj_geomDistance`` (MuJoCo's convex collision geometry: the gantry's
segment meshes, boxes, spheres, the floor plane) is

- >= ``--margin`` (5 mm) between every robot capsule and every obstacle geom (``obstacle_*``);
- >= ``--margin`` between the floor and every robot capsule whose height can change. The rule
  (the project's: "link 1 turns about the vertical axis and cannot approach the floor"): a
  capsule moved only by joints whose axes are vertical (and stay vertical: every joint above them
  is vertical too) keeps a constant height; it is the robot's mount and is not checked. For the
  UR arms that is link 1's capsule (its constant floor distance is printed; 3 cm for the UR5);
- >= ``--self-margin`` (0) between the robot's non-adjacent capsule pairs
  (:attr:`apf_mj.robots.Robot.self_collision_pairs`: links at least 2 frames apart, less the
  robot's ``self_collision_exclude``; MuJoCo's own contype/conaffinity excludes every robot-robot
  pair of the composed scene, so it names none).

Geoms are identified by name and checked exhaustively: every collidable geom of the scene must be
a robot capsule (a name of ``robot.capsules`` on its link's body), an ``obstacle_*`` geom or the
floor plane, otherwise the script stops.

**Goal configurations**: every IK solution of the goal pose (``ik_all(goal 4x4, robot)``, kept
when MuJoCo's ``tcp`` site reproduces the pose to 1e-6), and every copy of it with any joints
shifted by multiples of 2 pi within the joint ranges (all combinations), when valid (validity
does not change under a 2 pi shift, the joint-space goal does).

**Motions** (the straight joint-space segment a -> b): R_jg bounds the distance of any surface
point of capsule g from joint j's axis in every configuration (the triangle inequality along the
model's kinematic chain: |joint anchor| + the child bodies' offsets + |capsule centre| + half
length + radius; 0 when joint j does not move g). Over the segment a pair p moves by at most
D_p = sum_j R_pj |b_j - a_j|: the capsule's R_jg for an obstacle/floor pair, and for a self pair
the R_jg of the one capsule joint j moves, 0 for the joints that move both (in the earlier
link's frame they move nothing). A distance changes no faster than the points move, so a state at
fraction t where every pair keeps x_p >= its margin certifies the segment up to
t + min_p (x_p - margin_p) / D_p. The walk from a checks the next state at
t + max(that, step / D), D = sum_j (max_g R_jg) |b_j - a_j|, until b (checked too): no link
point moves more than ``--step`` (5 mm) between checked states except across a stretch certified
valid everywhere. RRT-Connect's range is ``--range`` (0.2 rad: short edges are cheap to reject;
with OMPL's default, a fifth of the space's extent, 5.8 rad here, one test problem took
1.7 s at the median of 8 seeds instead of 0.35 s and one seed ran out of its 5 s).

**Answer**: "infeasible" when the start is not valid, the goal pose has no IK solution or no goal
configuration is valid; else one OMPL RRT-Connect query (RealVectorStateSpace with the joint
ranges, ``ob.GoalStates`` with every goal configuration, these state and motion checks, OMPL's
RNG seeded with ``--seed``) for at most ``--budget`` seconds: a path is "feasible" (verified
again edge by edge), none is "unknown".

**Agreement**: the project's ``feasible`` cell (feasible vs anything else) equals the independent
answer (feasible vs anything else); over every problem, and over those where neither is unknown
(a project label of "unknown" or "" counts as unknown there).

    .venv/bin/python benchmarks/oracle_agreement.py DIR [--budget 5] [--limit N] [--workers 2]
        [--json]
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import mujoco
import numpy as np

FEASIBLE, INFEASIBLE, UNKNOWN = "feasible", "infeasible", "unknown"
ANSWERS = (FEASIBLE, INFEASIBLE, UNKNOWN)
#: [m] distmax of the clearance queries: farther pairs count as this far (a lower bound, so a
#: certified stretch never exceeds it).
DISTMAX = 0.5
#: tolerance of the IK solutions' check against MuJoCo's tcp site (m, rotation-matrix entries).
POSE_TOL = 1e-6


# ---- the independent checker -------------------------------------------------------------------
class MjChecker:
    """Validity of configurations and motions of ``robot`` in the compiled scene ``model``,
    in MuJoCo's distances (module docstring)."""

    def __init__(self, model, robot, *, margin: float, self_margin: float, step: float):
        self.model = model
        self.data = mujoco.MjData(model)
        self.robot = robot
        self.margin = float(margin)
        self.self_margin = float(self_margin)
        self.step = float(step)
        m = model
        jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, nm) for nm in robot.joint_names]
        if min(jids) < 0:
            raise SystemExit(f"the scene lacks a joint of {robot.joint_names}")
        self.jids = jids
        self.qadr = np.array([m.jnt_qposadr[j] for j in jids])
        self.q_min = np.array([m.jnt_range[j][0] for j in jids], dtype=float)
        self.q_max = np.array([m.jnt_range[j][1] for j in jids], dtype=float)
        for j in jids:
            if not m.jnt_limited[j] or m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                raise SystemExit(f"joint {m.joint(j).name}: expected a limited hinge")

        def gname(g):
            return m.geom(g).name

        def bname(b):
            return m.body(b).name

        caps_by_name = {c.name: c for c in robot.capsules}
        self.capsule_geoms: list[int] = []  # in robot.capsules order
        for c in robot.capsules:
            g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, c.name)
            if g < 0:
                raise SystemExit(f"no geom named {c.name!r} (a robot capsule) in the scene")
            if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_CAPSULE:
                raise SystemExit(f"geom {c.name!r} is not a capsule")
            if bname(m.geom_bodyid[g]) != robot.link_names[c.link - 1]:
                raise SystemExit(f"capsule {c.name!r} is not on link {c.link}'s body")
            self.capsule_geoms.append(g)
        self.obstacle_geoms: list[int] = []
        self.floor = -1
        for g in range(m.ngeom):
            if m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0:
                continue  # visual only
            name = gname(g)
            if name in caps_by_name:
                continue
            if name.startswith("obstacle_"):
                self.obstacle_geoms.append(g)
            elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE and name == "floor":
                self.floor = g
            else:
                raise SystemExit(f"collidable geom {name!r} is neither robot, obstacle nor floor")
        if self.floor < 0:
            raise SystemExit("the scene has no floor plane")

        # Floor rule: capsules moved only by (always) vertical joints keep a constant height.
        d = self.data
        d.qpos[:] = m.qpos0
        mujoco.mj_kinematics(m, d)
        self.floor_exempt: list[int] = []
        self.exempt_floor_distance: dict[str, float] = {}
        for g in self.capsule_geoms:
            chain = self._joints_above(m.geom_bodyid[g])
            if chain and all(abs(d.xaxis[j][2]) > 1 - 1e-9 for j in chain):
                self.floor_exempt.append(g)
                self.exempt_floor_distance[gname(g)] = float(
                    mujoco.mj_geomDistance(m, d, g, self.floor, 10.0, None)
                )
        # every checked pair, obstacle/floor pairs first, with its margin
        obstacle = [(c, o) for c in self.capsule_geoms for o in self.obstacle_geoms]
        obstacle += [(c, self.floor) for c in self.capsule_geoms if c not in self.floor_exempt]
        self_pairs = [
            (self.capsule_geoms[i], self.capsule_geoms[k]) for i, k in robot.self_collision_pairs
        ]
        self.pairs = obstacle + self_pairs
        self.n_obstacle = len(obstacle)
        self.pair_margin = np.array(
            [self.margin] * len(obstacle) + [self.self_margin] * len(self_pairs)
        )
        # R[j, g]: the reach bound of capsule geom g about joint j (0: j does not move g)
        reach = {g: self._reach_bounds(g) for g in self.capsule_geoms}
        self.reach = np.max([reach[g] for g in self.capsule_geoms], axis=0)  # R_j, any capsule
        rows = [reach[c] for c, _ in obstacle]
        for g1, g2 in self_pairs:
            # in the frame of the earlier link, the joints that move both move neither
            both = (reach[g1] > 0) & (reach[g2] > 0)
            rows.append(np.where(both, 0.0, reach[g1] + reach[g2]))
        self.pair_reach = np.array(rows)  # (pairs, n)
        self.states = 0  # configurations evaluated

    def _joints_above(self, body: int) -> list[int]:
        m = self.model
        out = []
        b = body
        while b > 0:
            out += [j for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b])]
            b = m.body_parentid[b]
        return out

    def _reach_bounds(self, g: int) -> np.ndarray:
        """R_j [m] of capsule geom g: a bound, in every configuration, on the distance of any of
        its surface points from joint j's axis (from its anchor, by the triangle inequality
        along the chain); 0 where joint j does not move it."""
        m = self.model
        out = np.zeros(len(self.jids))
        for k, j in enumerate(self.jids):
            bj = m.jnt_bodyid[j]
            b = m.geom_bodyid[g]
            chain = 0.0
            while b != bj and b > 0:
                chain += float(np.linalg.norm(m.body_pos[b]))
                b = m.body_parentid[b]
            if b != bj:
                continue  # joint j does not move this capsule
            out[k] = (
                float(np.linalg.norm(m.jnt_pos[j]))
                + chain
                + float(np.linalg.norm(m.geom_pos[g]))
                + float(m.geom_size[g][1])  # half length
                + float(m.geom_size[g][0])  # radius
            )
        return out

    def _set(self, q) -> None:
        self.data.qpos[self.qadr] = q
        mujoco.mj_kinematics(self.model, self.data)
        self.states += 1

    def in_range(self, q) -> bool:
        return bool(np.all(q >= self.q_min) and np.all(q <= self.q_max))

    def distances(self, q) -> np.ndarray | None:
        """Every pair's distance [m] at q (at most DISTMAX: a lower bound beyond it); None
        outside the joint ranges."""
        q = np.asarray(q, dtype=float)
        if not self.in_range(q):
            return None
        self._set(q)
        m, d, dist = self.model, self.data, mujoco.mj_geomDistance
        return np.array([dist(m, d, g1, g2, DISTMAX, None) for g1, g2 in self.pairs])

    def valid_distances(self, dist: np.ndarray | None) -> bool:
        return dist is not None and bool(np.all(dist >= self.pair_margin))

    def is_valid(self, q) -> bool:
        return self.valid_distances(self.distances(q))

    def nearest(self, q) -> tuple[float, str, float, str]:
        """(obstacle/floor distance, its pair, self distance, its pair) at q, for the report."""
        self._set(q)
        m, d = self.model, self.data
        x = np.array([mujoco.mj_geomDistance(m, d, g1, g2, 10.0, None) for g1, g2 in self.pairs])

        def name(k):
            g1, g2 = self.pairs[k]
            return f"{m.geom(g1).name}-{m.geom(g2).name}"

        no = self.n_obstacle
        i = int(np.argmin(x[:no]))
        if no == len(x):
            return float(x[i]), name(i), math.inf, ""
        k = no + int(np.argmin(x[no:]))
        return float(x[i]), name(i), float(x[k]), name(k)

    def displacement(self, a, b) -> float:
        """D = sum_j R_j |b_j - a_j| [m]: no capsule point moves farther along a -> b."""
        return float(np.dot(self.reach, np.abs(np.asarray(b) - np.asarray(a))))

    def motion_valid(self, a, b, dist_a: np.ndarray | None = None, distances=None):
        """Whether the segment a -> b is valid (module docstring), and the states checked.

        A pair at distance x at the fraction t of the segment keeps x - (t' - t) D_p >= its
        margin up to t', D_p = sum_j R_pj |b_j - a_j| its relative link motion over the whole
        segment; the next state checked is at t + max(min_p (x_p - margin_p) / D_p,
        step / D)."""
        distances = distances or self.distances
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        dq = np.abs(b - a)
        total = float(np.dot(self.reach, dq))
        per_pair = self.pair_reach @ dq
        moving = per_pair > 0
        t_min = 1.0 if total <= 0 else self.step / total
        x = distances(a) if dist_a is None else dist_a
        checked = 0 if dist_a is not None else 1
        t = 0.0
        while True:
            if not self.valid_distances(x):
                return False, checked
            if t >= 1.0:
                return True, checked
            assert x is not None
            free = (x[moving] - self.pair_margin[moving]) / per_pair[moving]
            t = min(1.0, t + max(float(free.min()) if len(free) else 1.0, t_min))
            x = distances(b if t >= 1.0 else a + t * (b - a))
            checked += 1


# ---- one problem -------------------------------------------------------------------------------
def _goal_candidates(chk: MjChecker, goal, robot) -> tuple[np.ndarray, int]:
    """The goal pose's IK solutions that MuJoCo's tcp site reproduces, and how many it did not."""
    from apf_mj.robots.ik import ik_all

    pose = goal.matrix()
    sols = np.asarray(ik_all(pose, robot), dtype=float).reshape(-1, robot.njoints)
    m, d = chk.model, chk.data
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tcp")
    if site < 0:
        raise SystemExit("the scene has no tcp site")
    good, bad = [], 0
    for q in sols:
        chk._set(q)
        ok = np.allclose(d.site_xpos[site], pose[:3, 3], atol=POSE_TOL) and np.allclose(
            d.site_xmat[site].reshape(3, 3), pose[:3, :3], atol=POSE_TOL
        )
        if ok:
            good.append(q)
        else:
            bad += 1
    return np.array(good, dtype=float).reshape(-1, robot.njoints), bad


def _copies(chk: MjChecker, q) -> list[np.ndarray]:
    """Every copy of q with joints shifted by multiples of 2 pi within the joint ranges."""
    per_joint = []
    for v, lo, hi in zip(q, chk.q_min, chk.q_max):
        ks = range(math.floor((lo - v) / (2 * math.pi)), math.ceil((hi - v) / (2 * math.pi)) + 1)
        per_joint.append([v + 2 * math.pi * k for k in ks if lo <= v + 2 * math.pi * k <= hi])
    return [np.array(c) for c in itertools.product(*per_joint)]


def _plan(chk: MjChecker, q0, goals, budget: float, seed: int, extent: float) -> np.ndarray | None:
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    ou.RNG.setSeed(int(seed))
    n = len(q0)
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for j in range(n):
        bounds.setLow(j, float(chk.q_min[j]))
        bounds.setHigh(j, float(chk.q_max[j]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    si = ss.getSpaceInformation()
    cache: dict[bytes, np.ndarray | None] = {}

    def distances(q: np.ndarray) -> np.ndarray | None:
        key = q.tobytes()
        if key not in cache:
            if len(cache) > 100_000:
                cache.clear()
            cache[key] = chk.distances(q)
        return cache[key]

    def state_valid(state) -> bool:
        return chk.valid_distances(distances(np.array(state[0:n], dtype=float)))

    base_validator = ob.MotionValidator

    class Motion(base_validator):  # type: ignore[misc, valid-type]
        def checkMotion(self, a, b) -> bool:  # noqa: N802 (OMPL's name)
            qa = np.array(a[0:n], dtype=float)
            qb = np.array(b[0:n], dtype=float)
            ok, _ = chk.motion_valid(qa, qb, distances(qa))
            return ok

    ss.setStateValidityChecker(state_valid)
    si.setMotionValidator(Motion(si))
    start = space.allocState()
    start[0:n] = [float(x) for x in q0]
    ss.setStartState(start)
    goal = ob.GoalStates(si)
    for g in goals:
        st = space.allocState()
        st[0:n] = [float(x) for x in g]
        goal.addState(st)
    ss.setGoal(goal)
    planner = og.RRTConnect(si)
    planner.setRange(float(extent))
    ss.setPlanner(planner)
    ss.solve(float(budget))
    if not ss.haveExactSolutionPath():
        return None
    p = ss.getSolutionPath()
    return np.array([list(p.getState(i)[0:n]) for i in range(p.getStateCount())], dtype=float)


def answer(sc, q0, *, margin, self_margin, step, budget, seed, extent) -> dict:
    """The independent answer for scenario ``sc`` from ``q0``: a dict (answer, reason, ...)."""
    from apf_mj.scene import build_scene

    t0 = time.perf_counter()
    robot = sc.robot_description
    model = build_scene(sc).model
    chk = MjChecker(model, robot, margin=margin, self_margin=self_margin, step=step)
    out: dict = {"exempt_floor_distance": chk.exempt_floor_distance}
    q0 = np.asarray(q0, dtype=float)

    def done(ans: str, reason: str, **kw) -> dict:
        out.update(answer=ans, reason=reason, states=chk.states, **kw)
        out["time_s"] = time.perf_counter() - t0
        return out

    c, pair, s, spair = chk.nearest(q0)
    out["start_distance"], out["start_pair"] = c, pair
    if not chk.is_valid(q0):
        where = (
            "outside the joint ranges"
            if not chk.in_range(q0)
            else (f"obstacle/floor {c * 1000:.1f} mm ({pair}), self {s * 1000:.1f} mm ({spair})")
        )
        return done(INFEASIBLE, f"start not valid: {where}")
    sols, bad = _goal_candidates(chk, sc.goal, robot)
    out["ik_solutions"], out["ik_rejected"] = len(sols), bad
    if len(sols) == 0:
        return done(INFEASIBLE, f"the goal pose has no IK solution ({bad} rejected by MuJoCo)")
    per = []
    for q in sols:
        c, pair, s, spair = chk.nearest(q)
        per.append(
            {
                "q": [float(x) for x in q],
                "distance": c,
                "pair": pair,
                "self_distance": s,
                "self_pair": spair,
                "valid": chk.is_valid(q),
            }
        )
    best = max(per, key=lambda e: min(e["distance"] - margin, e["self_distance"] - self_margin))
    out["best_goal"] = best
    valid = [q for q, e in zip(sols, per) if e["valid"]]
    out["valid_ik"] = len(valid)
    goals = [g for q in valid for g in _copies(chk, q)]
    out["goal_states"] = len(goals)
    if not goals:
        return done(
            INFEASIBLE,
            f"no valid goal configuration of {len(sols)}: the best is {best['distance'] * 1000:.1f}"
            f" mm from obstacle/floor ({best['pair']}), self {best['self_distance'] * 1000:.1f} mm",
        )
    t1 = time.perf_counter()
    path = _plan(chk, q0, goals, budget, seed, extent)
    out["plan_s"] = time.perf_counter() - t1
    if path is None:
        return done(UNKNOWN, f"no path within {budget:g} s to {len(goals)} goal states")
    ok = all(chk.is_valid(q) for q in path) and all(
        chk.motion_valid(a, b)[0] for a, b in zip(path[:-1], path[1:])
    )
    if not ok:  # cannot happen: every motion was validated; said rather than hidden
        return done(UNKNOWN, "a path that does not verify (a bug)")
    return done(
        FEASIBLE,
        f"a path of {len(path)} states to one of {len(goals)} goal states "
        f"({len(valid)} valid IK solutions of {len(sols)})",
        path_states=len(path),
    )


# ---- rows and problems -------------------------------------------------------------------------
_WORKER: dict = {}


def _init(sweep_path: str, seed: int | None) -> None:
    from apf_mj.sweep import load_sweep

    sweep = load_sweep(sweep_path)
    if seed is not None and int(seed) != sweep.seed:
        sweep = sweep.with_seed(int(seed))
    _WORKER["sweep"] = sweep


def _cells_match(row: dict, sc, q0) -> str:
    """'' when the rebuilt problem's start and goal equal the row's cells, else what differs."""
    n = len(q0)
    start = np.array([float(row[f"start_q{j + 1}"]) for j in range(n)])
    if not np.allclose(start, q0, atol=1e-9, rtol=0):
        return f"start {start} != rebuilt {q0}"
    cells = [float(row[k]) for k in ("goal_x", "goal_y", "goal_z")]
    cells += [float(row[k]) for k in ("goal_qw", "goal_qx", "goal_qy", "goal_qz")]
    mine = list(sc.goal.position) + list(sc.goal.quat)
    if not np.allclose(cells, mine, atol=1e-9, rtol=0):
        return f"goal {cells} != rebuilt {mine}"
    return ""


def _run_one(task: tuple) -> dict:
    from apf_mj.robots.ik import ik_all
    from apf_mj.sweep import problem

    row, opts = task
    i, k = int(row["episode"]), int(row["start_index"])
    sweep = _WORKER["sweep"]
    sc, _ = problem(sweep, i)
    if sc.start.pose is None:
        starts = sc.start_configurations()
    else:
        starts = ik_all(sc.start.pose.matrix(), sc.robot_description)
    if k >= len(starts):
        return {"episode": i, "start_index": k, "error": f"no start {k} in the rebuilt problem"}
    mismatch = _cells_match(row, sc, np.asarray(starts[k], dtype=float))
    if mismatch:
        return {"episode": i, "start_index": k, "error": f"rebuilt problem differs: {mismatch}"}
    res = answer(sc, starts[k], **opts)
    res.update(episode=i, start_index=k)
    return res


def _project_label(row: dict) -> str:
    v = row.get("feasible", "")
    return v if v in ANSWERS else "''"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dir", help="a sweep's results folder (episodes.csv, sweep.json)")
    ap.add_argument("--budget", type=float, default=5.0, help="[s] RRT-Connect search per query")
    ap.add_argument("--limit", type=int, default=None, help="the first N problems only")
    ap.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    ap.add_argument("--margin", type=float, default=0.005, help="[m] obstacle/floor clearance")
    ap.add_argument("--self-margin", type=float, default=0.0, help="[m] self-pair clearance")
    ap.add_argument("--step", type=float, default=0.005, help="[m] link motion between checks")
    ap.add_argument("--seed", type=int, default=1, help="OMPL's RNG seed")
    ap.add_argument(
        "--range", type=float, default=0.2, help="[rad] RRT-Connect's extension (joint norm)"
    )
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    a = ap.parse_args(argv)
    for name in ("budget", "margin", "step", "range"):
        v = getattr(a, name)
        if not (math.isfinite(v) and v > 0 or (name == "margin" and v == 0)):
            ap.error(f"--{name}: expected a positive finite number, got {v}")
    if not (math.isfinite(a.self_margin) and a.self_margin >= 0):
        ap.error("--self-margin: expected a finite number >= 0")
    if a.limit is not None and a.limit < 1:
        ap.error("--limit: expected N >= 1")
    if a.workers < 1:
        ap.error("--workers: expected >= 1")

    from apf_mj.sweep import read_rows
    from apf_mj.sweep.results import read_meta

    folder = Path(a.dir)
    meta = read_meta(folder)
    if meta is None or "sweep" not in meta:
        print(f"{folder}: no sweep.json naming the sweep file", file=sys.stderr)
        return 2
    sweep_path = meta["sweep"]
    if not Path(sweep_path).is_file():
        print(f"{folder}/sweep.json names {sweep_path}, which is not a file", file=sys.stderr)
        return 2
    rows = read_rows(folder)
    by_key: dict[tuple[int, int], dict] = {}
    for r in rows:
        try:
            key = (int(r["episode"]), int(r["start_index"]))
        except (KeyError, ValueError):
            continue  # an error row without a problem
        by_key.setdefault(key, r)
    keys = sorted(by_key)
    if a.limit is not None:
        keys = keys[: a.limit]
    if not keys:
        print(f"{folder}: no rows", file=sys.stderr)
        return 2
    opts = dict(
        margin=a.margin,
        self_margin=a.self_margin,
        step=a.step,
        budget=a.budget,
        seed=a.seed,
        extent=a.range,
    )
    tasks = [(by_key[k], opts) for k in keys]
    t0 = time.perf_counter()
    init = (sweep_path, meta.get("seed"))
    if a.workers == 1:
        _init(*init)
        results = [_run_one(t) for t in tasks]
    else:
        with ProcessPoolExecutor(
            max_workers=a.workers, mp_context=get_context("spawn"), initializer=_init, initargs=init
        ) as pool:
            results = list(pool.map(_run_one, tasks))
    wall = time.perf_counter() - t0

    table: Counter = Counter()
    agree_all = agree_dec = decided = 0
    disagreements, errors = [], []
    for k, res in zip(keys, results):
        row = by_key[k]
        if "error" in res:
            errors.append(res)
            continue
        proj = _project_label(row)
        mine = res["answer"]
        table[(proj, mine)] += 1
        same = (proj == FEASIBLE) == (mine == FEASIBLE)
        agree_all += same
        if proj in (FEASIBLE, INFEASIBLE) and mine != UNKNOWN:
            decided += 1
            agree_dec += same
        res["project"] = {
            "feasible": row.get("feasible", ""),
            "margin": row.get("feasible_margin", ""),
            "reason": row.get("feasible_reason", ""),
            "ms": row.get("feasible_ms", ""),
        }
        if not same:
            disagreements.append(res)
    n_ok = len(results) - len(errors)
    times = np.array([r["time_s"] for r in results if "time_s" in r]) if n_ok else np.zeros(1)
    summary = {
        "dir": str(folder),
        "sweep": sweep_path,
        "seed": meta.get("seed"),
        "problems": len(keys),
        "compared": n_ok,
        "errors": errors,
        "options": {**opts, "workers": a.workers, "distmax": DISTMAX},
        "table": {f"{p} x {m}": c for (p, m), c in sorted(table.items())},
        "agreement_all": agree_all / n_ok if n_ok else None,
        "agreement_decided": agree_dec / decided if decided else None,
        "decided": decided,
        "disagreements": disagreements,
        "wall_s": wall,
        "problem_s_p50": float(np.median(times)),
        "problem_s_max": float(times.max()),
        "results": results if a.json else None,
    }
    if a.json:
        print(json.dumps(summary, indent=1, default=float))
        return 0 if not errors else 1
    _print(summary, table, results)
    return 0 if not errors else 1


def _print(s: dict, table: Counter, results: list[dict]) -> None:
    o = s["options"]
    print(f"{s['dir']}: sweep {s['sweep']}, seed {s['seed']}")
    print(
        f"independent check: margin {o['margin'] * 1000:g} mm (obstacles, floor), self pairs "
        f">= {o['self_margin'] * 1000:g} mm, motion step {o['step'] * 1000:g} mm, "
        f"RRT-Connect {o['budget']:g} s per query, seed {o['seed']}"
    )
    exempt = next((r["exempt_floor_distance"] for r in results if "exempt_floor_distance" in r), {})
    if exempt:
        print(
            "not checked against the floor (moved by vertical joints only; constant distance): "
            + ", ".join(f"{k} {v * 1000:.1f} mm" for k, v in exempt.items())
        )
    print(f"problems: {s['problems']} ({s['compared']} compared, {len(s['errors'])} errors)")
    projs = [p for p in (FEASIBLE, INFEASIBLE, UNKNOWN, "''") if any(k[0] == p for k in table)]
    print(f"{'project label':>16} | " + " | ".join(f"{m:>10}" for m in ANSWERS) + " (independent)")
    for p in projs:
        print(f"{p:>16} | " + " | ".join(f"{table[(p, m)]:>10}" for m in ANSWERS))
    not_f = [p for p in projs if p != FEASIBLE]
    if len(not_f) > 1:
        print(
            f"{'not feasible':>16} | "
            + " | ".join(f"{sum(table[(p, m)] for p in not_f):>10}" for m in ANSWERS)
        )
    if s["agreement_decided"] is not None:
        print(
            f"agreement (feasible vs not), neither unknown: {s['agreement_decided']:.1%} of "
            f"{s['decided']}"
        )
    if s["agreement_all"] is not None:
        print(f"agreement (feasible vs not), all: {s['agreement_all']:.1%} of {s['compared']}")
    for e in s["errors"]:
        print(f"  error: episode {e['episode']} start {e['start_index']}: {e['error']}")
    if s["disagreements"]:
        print("disagreements:")
    for r in s["disagreements"]:
        p = r["project"]
        print(f"  episode {r['episode']} start {r['start_index']}:")
        print(
            f"    project: {p['feasible'] or '(empty)'} (margin {p['margin'] or '-'}): "
            f"{p['reason']}"
        )
        print(f"    independent: {r['answer']}: {r['reason']}")
        b = r.get("best_goal")
        if b:
            print(
                f"    best goal configuration: {b['distance'] * 1000:.1f} mm ({b['pair']}), self "
                f"{b['self_distance'] * 1000:.1f} mm ({b['self_pair']}); valid IK "
                f"{r.get('valid_ik', 0)}/{r.get('ik_solutions', 0)}, goal states "
                f"{r.get('goal_states', 0)}; q = {np.round(b['q'], 4).tolist()}"
            )
        print(f"    start: {r['start_distance'] * 1000:.1f} mm ({r['start_pair']})")
    print(
        f"time: {s['wall_s']:.1f} s wall on {o['workers']} workers; per problem p50 "
        f"{s['problem_s_p50']:.2f} s, max {s['problem_s_max']:.2f} s"
    )


if __name__ == "__main__":
    raise SystemExit(main())
