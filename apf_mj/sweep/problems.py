"""A sweep's problems: problem ``i`` is drawn from ``numpy.random.default_rng([seed, i])`` alone
(the start, the goal and the ranged obstacle parameters, in a fixed order), re-drawn while its
start or every goal configuration touches an obstacle or the floor (``reject_collisions``), so a
sweep gives the same problems whatever the worker count or the backend."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from ..pose import Pose
from ..scenario import Scenario, Start
from .file import ObstacleRanges, Sweep, _drawn, _with_params
from .variation import query_goal

__all__ = ["problem"]

_MAX_TRIES = 200  # rejection-sampling draws per problem


class _Checker:
    """Collision checks of configurations against obstacles and the floor (analytic), and the
    inverse kinematics, of the base scenario's robot."""

    def __init__(self, sweep: Sweep):
        from ..kinematics import Kinematics
        from ..robots.ik import ik_all
        from ..robots.mjcf import robot_spec

        self.robot = sweep.base.robot_description
        self.kin = Kinematics(robot_spec(self.robot).compile(), self.robot)
        self._ik_all = ik_all
        self.floor_height = sweep.base.planner.floor_height

    def ik(self, pose) -> np.ndarray:
        """Every IK solution of a flange pose (k, njoints)."""
        return self._ik_all(pose, self.robot)

    def free(self, q, obstacles) -> bool:
        from ..clearance import min_clearance

        self.kin.update(q)
        segs = self.kin.capsule_segments()
        radius = self.kin.capsule_radius
        beyond = self.kin.capsule_link > 1  # links beyond the shoulder
        floor = np.min(segs[beyond, :, 2].min(axis=1) - radius[beyond])
        if floor <= self.floor_height:
            return False
        return not obstacles or min_clearance(self.kin, obstacles)[0] > 0.0

    def flange(self, q) -> np.ndarray:
        self.kin.update(q)
        return self.kin.tcp_pos()


def _pose(position, euler) -> Pose:
    from ..rotations import euler_zyx_to_matrix

    t = np.eye(4)
    t[:3, :3] = euler_zyx_to_matrix(*euler)
    t[:3, 3] = position
    return Pose.from_matrix(t)


def problem(sweep: Sweep, i: int, checker: _Checker | None = None) -> tuple[Scenario, dict]:
    """Problem ``i`` of the sweep: its scenario and its drawn parameters (for the CSV)."""
    checker = checker or _Checker(sweep)
    rng = np.random.default_rng([sweep.seed, i])
    base = sweep.base
    tries = 0
    while True:
        tries += 1
        sc = base
        if sweep.goal_position is not None:
            assert sweep.goal_euler is not None  # load_sweep: position and euler ranges together
            goal = _pose(sweep.goal_position.draw(rng), sweep.goal_euler.draw(rng))
            sc = replace(sc, goal=goal, goal_q=None)
        if sweep.start_q is not None:
            sc = replace(sc, start=Start(q=tuple(float(x) for x in sweep.start_q.draw(rng))))
        elif sweep.start_position is not None:
            assert sweep.start_euler is not None  # load_sweep: position and euler ranges together
            pose = _pose(sweep.start_position.draw(rng), sweep.start_euler.draw(rng))
            sc = replace(sc, start=Start(pose=pose, ik="all"))
        obstacles = list(sc.obstacles)
        paths = list(sc.obstacle_paths)
        for o in sweep.obstacles:
            obstacles[o.index] = _draw_obstacle(o, obstacles[o.index], sc, checker, rng)
            base_path = paths[o.index] if paths else None
            if base_path is not None:  # a moving one: its path is drawn too
                drawn = _draw_path(o, base_path, rng)
                paths[o.index] = drawn
                obstacles[o.index] = replace(  # type: ignore[type-var]
                    obstacles[o.index], center=tuple(drawn.positions[0])
                )
        query = None
        if sweep.variation is not None:
            obstacles = sweep.variation.apply(obstacles, rng)
        if sweep.goal_queries:
            goal, query = query_goal(sweep.goal_queries, obstacles, rng)
            sc = replace(sc, goal=goal, goal_q=None)
        sc = replace(sc, obstacles=tuple(obstacles), obstacle_paths=tuple(paths))
        ok, why = _valid(sc, checker, checker.ik)
        if ok or not sweep.reject_collisions or tries >= _MAX_TRIES:
            break
    params = _params(sc)
    if sweep.goal_queries:
        assert query is not None
        params["goal_query"] = sweep.goal_queries[query].name or str(query)
    params["draws"] = tries
    params["problem_note"] = "" if ok else why
    return sc, params


def _draw_obstacle(o: ObstacleRanges, current, sc: Scenario, checker, rng):
    """Draw the ranged parameters of ``current`` in its kind's PARAMS order (the between
    placement in its parameter's place), so problems depend on (seed, i) alone."""
    kind = type(current)
    ranges = dict(o.ranges)
    kw: dict[str, Any] = {}
    for p in kind.PARAMS:
        if p.name == kind.SWEEP_BETWEEN and o.between is not None:
            start = (
                checker.flange(sc.start_configurations()[0])
                if sc.start.pose is None  # joint angles: q or q_list
                else np.asarray(sc.start.pose.position)
            )
            goal = np.asarray(sc.goal.position)
            t = float(o.between.draw(rng)[0])
            c = start + t * (goal - start) + rng.uniform(-o.offset, o.offset, 3)
            kw[p.name] = _drawn(p, c)
        elif p.name in ranges:
            kw[p.name] = _drawn(p, ranges[p.name].draw(rng))
    return _with_params(current, kw)  # load_sweep checked that every draw is a valid obstacle


def _draw_path(o: ObstacleRanges, path, rng):
    """A moving obstacle's path with the drawn shift (every centre), speed (the path retimed to
    this constant speed along its length) and delay (its first waypoint's time), in that
    order; what the sweep does not range stays the base's."""
    from ..paths import Path3

    positions = path.positions
    if o.path_shift is not None:
        positions = positions + np.asarray(o.path_shift.draw(rng))
    times = path.times
    if o.speed is not None:
        v = float(o.speed.draw(rng)[0])
        seg = np.linalg.norm(np.diff(positions, axis=0), axis=1)
        times = times[0] + np.concatenate([[0.0], np.cumsum(seg) / v])
    if o.delay is not None:
        times = times - times[0] + float(o.delay.draw(rng)[0])
    return Path3(np.asarray(times, dtype=float), positions, path.quats, path.oriented)


def _valid(sc: Scenario, checker: _Checker, ik_all) -> tuple[bool, str]:
    starts = (
        sc.start_configurations()  # joint angles: q or q_list
        if sc.start.pose is None
        else ik_all(sc.start.pose.matrix())
    )
    if len(starts) == 0:
        return False, "the start pose has no IK solution"
    if not any(checker.free(q, sc.obstacles) for q in starts):
        return False, "every start configuration touches an obstacle or the floor"
    goals = ik_all(sc.goal.matrix()) if sc.goal_q is None else np.array([sc.goal_q])
    if len(goals) == 0:
        return False, "the goal pose has no IK solution"
    final = sc.obstacles
    if sc.moving:  # the goal among the obstacles where they end
        from ..motion import Motion

        final = Motion(sc).obstacles(sc.motion_duration)
    if not any(checker.free(q, final) for q in goals):
        return False, "every goal configuration touches an obstacle or the floor"
    why = _through_the_base(sc, checker, starts[0])
    if why:
        return False, why
    return True, ""


#: [m] a moving obstacle's path must keep this clear of the arm's first link (sweeps).
BASE_MARGIN = 0.1


def _through_the_base(sc: Scenario, checker: _Checker, q) -> str:
    """Why a moving obstacle's path makes a collision unavoidable, or "": it comes within
    :data:`BASE_MARGIN` of a capsule of link 1 (the base and shoulder, which only turn about
    the vertical axis and cannot make way), sampled every centimetre along the path."""
    paths = sc.obstacle_paths or ()
    if not any(p is not None for p in paths):
        return ""
    from ..motion import obstacle_at

    checker.kin.update(q)
    kin = checker.kin
    segs = kin.capsule_segments()
    first = np.flatnonzero(kin.capsule_link == 1)
    for j, path in enumerate(paths):
        if path is None:
            continue
        length = float(np.linalg.norm(np.diff(path.positions, axis=0), axis=1).sum())
        for t in np.linspace(path.times[0], path.times[-1], max(2, int(length / 0.01) + 1)):
            o = obstacle_at(sc.obstacles[j], path, float(t))
            for c in first:
                d = o.capsule_distance(segs[c, 0], segs[c, 1], kin.capsule_radius[c])
                if d < BASE_MARGIN:
                    return (
                        f"obstacle {j}'s path comes within {BASE_MARGIN:g} m of the arm's "
                        f"{kin.capsule_names[c]} (link 1 cannot make way)"
                    )
    return ""


def _params(sc: Scenario) -> dict:
    p: dict[str, Any] = {}
    if sc.start.pose is not None:
        for k, x in zip(("x", "y", "z"), sc.start.pose.position):
            p[f"start_pose_{k}"] = x
        for k, x in zip(("w", "x", "y", "z"), sc.start.pose.quat):
            p[f"start_pose_q{k}"] = x
    for k, x in zip(("x", "y", "z"), sc.goal.position):
        p[f"goal_{k}"] = x
    for k, x in zip(("w", "x", "y", "z"), sc.goal.quat):
        p[f"goal_q{k}"] = x
    paths = sc.obstacle_paths or (None,) * len(sc.obstacles)
    for j, o in enumerate(sc.obstacles):
        for k, v in _obstacle_fields(o).items():
            p[f"obstacle{j}_{k}"] = v
        path = paths[j]
        if path is not None:  # a moving one: where it starts and ends, how fast, when
            for end, c in (("start", path.positions[0]), ("end", path.positions[-1])):
                for k, x in zip("xyz", c):
                    p[f"obstacle{j}_path_{end}_{k}"] = float(x)
            length = float(np.linalg.norm(np.diff(path.positions, axis=0), axis=1).sum())
            span = float(path.times[-1] - path.times[0])
            p[f"obstacle{j}_speed"] = length / span if span > 0 else 0.0
            p[f"obstacle{j}_delay"] = float(path.times[0])
    return p


def _obstacle_fields(o) -> dict:
    """The CSV cells of an obstacle: its ``type``, then each rangeable parameter of its kind
    (``center_x``, ``center_y``, ``center_z`` for a vector, ``radius`` for a number)."""
    out: dict[str, Any] = {"type": o.KIND or type(o).__name__}
    for p in o.PARAMS:
        if p.rangeable:
            out.update(zip(p.columns, p.flatten(getattr(o, p.name))))
    return out
