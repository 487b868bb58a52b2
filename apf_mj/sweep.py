"""Scenario sweeps: randomised problems x a grid of planner variants, resumable, on a process pool
or on Ray.

A sweep file (TOML, see README "Sweeps") names a base scenario and what varies. Problem ``i`` is
drawn from ``numpy.random.default_rng([seed, i])`` alone, so a sweep gives the same problems,
and the same rows, whatever the worker count or the backend. Every problem runs once per planner
variant (the cartesian product of ``[variants]``, or the ``[[variant]]`` list), so variants
compare row by row on the same problems.

Rows go to ``OUT/episodes.csv`` as tasks complete, one write per task; the results folder and
the rules that keep it exact under kills, torn writes, a full disk, a second writer or a
mismatched resume are :mod:`apf_mj.results`. Tasks are generated lazily (memory does not grow
with ``episodes``). An episode that raises becomes an ``error`` row; a worker that dies loses
only the task it was running, recorded as an error row that the next resume runs again.
"""

from __future__ import annotations

import itertools
import logging
import math
import os
import re
import signal
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from . import results
from .errors import ApfMjError
from .scenario import (
    Pose,
    Reader,
    Scenario,
    Start,
    load_scenario,
    read_toml,
    resolve_path,
)
from .settings import PlannerSettings, episode_budget_fault

__all__ = [
    "ROW_KEY",
    "TIMING_COLUMNS",
    "Sweep",
    "SweepTerminated",
    "load_sweep",
    "read_rows",
    "run_sweep",
]

read_rows = results.read_rows
log = logging.getLogger("apf_mj")

ROW_KEY = ("episode", "variant", "start_index")
MAX_VARIANTS = 1000  # a larger [variants] grid is refused (it is a typo more often than a plan)
MAX_OFFSET = 10.0  # [m] largest half-width of a "between" sphere's random offset
BETWEEN = (-1.0, 2.0)  # the "between" fraction: from 1 before the start to 1 beyond the goal
# The reason of an error row whose worker died; the next resume runs such tasks again.
WORKER_DIED = "the worker process died"
# Columns that measure the machine, not the episode: they differ between runs of the same row.
TIMING_COLUMNS = (
    "planner_step_us_p50",
    "planner_step_us_p98",
    "planner_step_us_mean",
    "planner_step_us_max",
    "wall_time",
)
_MAX_TRIES = 200  # rejection-sampling draws per problem


# ---------------------------------------------------------------------------------------------
# The sweep file
@dataclass(frozen=True)
class Range:
    """Uniform ranges [low, high] for a vector; low == high fixes the value."""

    low: tuple[float, ...]
    high: tuple[float, ...]

    def draw(self, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(self.low, self.high)


@dataclass(frozen=True)
class ObstacleRanges:
    """What a sweep draws for the base's obstacle ``index``: ranges of its kind's rangeable
    parameters (``Param.rangeable``), as (name, range) pairs in the kind's PARAMS order, and, for
    a kind with ``SWEEP_BETWEEN``, that position at a fraction ``between`` of the way from the
    start flange to the goal plus a uniform offset in a cube of half-width ``offset`` [m]."""

    index: int
    ranges: tuple[tuple[str, Range], ...] = ()
    between: Range | None = None
    offset: float = 0.0

    def range(self, name: str) -> Range | None:
        """The range of parameter ``name``, or None."""
        return dict(self.ranges).get(name)


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file."""

    name: str
    path: str | None
    base: Scenario
    episodes: int
    seed: int
    mode: str
    start_q: Range | None
    start_position: Range | None
    start_euler: Range | None
    start_ik: bool
    goal_position: Range | None
    goal_euler: Range | None
    obstacles: tuple[ObstacleRanges, ...]
    variants: tuple[dict, ...]
    description: str = ""
    reject_collisions: bool = True
    document: dict = field(default_factory=dict, compare=False, repr=False)  # the parsed file
    base_document: dict = field(default_factory=dict, compare=False, repr=False)

    def variant_label(self, v: int) -> str:
        return ",".join(f"{k}={_fmt(x)}" for k, x in self.variants[v].items()) or "default"

    def labels(self) -> list[str]:
        return [self.variant_label(v) for v in range(len(self.variants))]

    def definition(self) -> dict:
        """Everything that defines this sweep's rows, for the results folder's fingerprint.

        The sweep file's content but for ``episodes`` (a resume may run more or fewer problems),
        ``description`` and ``base`` (its path: the base scenario's *content* counts instead),
        the variants, and the package version (a new release may change results).
        """
        from . import __version__

        doc = {k: v for k, v in self.document.items() if k not in ("episodes", "description")}
        doc.pop("base", None)
        return {
            "apf_mj": __version__,
            "sweep": doc,
            "base_scenario": self.base_document,
            "variants": self.labels(),
        }

    @property
    def fingerprint(self) -> str:
        return results.fingerprint(self.definition())


def _fmt(x) -> str:
    return str(x).lower() if isinstance(x, bool) else str(x)


def _range_keys(kind) -> set[str]:
    """The keys of an obstacle range table for obstacles of class ``kind``: ``index``,
    ``<param>_low``/``<param>_high`` of its rangeable parameters, and ``between_low``,
    ``between_high``, ``offset`` if it has a between placement (``SWEEP_BETWEEN``)."""
    names = [p.name for p in kind.PARAMS if p.rangeable]
    if kind.SWEEP_BETWEEN is not None:
        names.append("between")
    keys = {"index"} | {f"{k}_{e}" for k in names for e in ("low", "high")}
    return keys | ({"offset"} if kind.SWEEP_BETWEEN is not None else set())


def _range(r: Reader, d: dict, key: str, prefix: str, n: int, *, angle=False) -> Range | None:
    lo, hi = f"{key}_low", f"{key}_high"
    if lo not in d and hi not in d:
        return None
    if lo not in d or hi not in d:
        r.fail(f"{prefix}{lo if lo not in d else hi}", f"both {lo} and {hi}")
    low = (
        r.vector(d[lo], f"{prefix}{lo}", n, angle=angle)
        if n > 1
        else (r.number(d[lo], f"{prefix}{lo}"),)
    )
    high = (
        r.vector(d[hi], f"{prefix}{hi}", n, angle=angle)
        if n > 1
        else (r.number(d[hi], f"{prefix}{hi}"),)
    )
    for i, (a, b) in enumerate(zip(low, high)):
        if a > b:
            r.fail(f"{prefix}{hi}", f"values >= {lo} (component {i}: {a} > {b})", list(high))
    return Range(low, high)


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file (a bare name looks in ``scenarios/``)."""
    p = resolve_path(path)
    data = read_toml(p)
    r = Reader(p)
    top = {
        "name",
        "description",
        "base",
        "episodes",
        "seed",
        "mode",
        "start",
        "goal",
        "obstacles",
        "variants",
        "variant",
        "reject_collisions",
    }
    r.check_keys(data, top, "", "a sweep file's top level")
    for key in ("name", "base", "episodes", "seed"):
        if key not in data:
            r.fail(key, "a value (it is missing)")
    if not isinstance(data["name"], str) or not data["name"]:
        r.fail("name", "a non-empty string", data["name"])
    if not isinstance(data["base"], str):
        r.fail("base", "the path of a scenario file (relative to this file) or a shipped name")
    base_path = (p.parent / data["base"]) if (p.parent / data["base"]).exists() else data["base"]
    base = load_scenario(base_path)
    base_document = read_toml(resolve_path(base_path))
    for key in ("episodes", "seed"):
        v = data[key]
        if isinstance(v, bool) or not isinstance(v, int) or v < (1 if key == "episodes" else 0):
            r.fail(key, "a whole number >= " + ("1" if key == "episodes" else "0"), v)
    mode = data.get("mode", "physics")
    if mode not in ("physics", "kinematic"):
        r.fail("mode", "'physics' or 'kinematic'", mode)
    reject = data.get("reject_collisions", True)
    if not isinstance(reject, bool):
        r.fail("reject_collisions", "true or false", reject)

    start = r.table(data, "start", "", required=False) or {}
    r.check_keys(
        start,
        {
            "q_low",
            "q_high",
            "position_low",
            "position_high",
            "euler_zyx_low",
            "euler_zyx_high",
            "ik",
        },
        "start.",
        "[start]",
    )
    arm = base.robot_description
    start_q = _range(r, start, "q", "start.", arm.njoints, angle=True)
    if start_q is not None:  # every draw within the joint ranges: both ends are
        for end in ("low", "high"):
            r.joints(start[f"q_{end}"], f"start.q_{end}", arm)
    start_pos = _range(r, start, "position", "start.", 3)
    start_eul = _range(r, start, "euler_zyx", "start.", 3, angle=True)
    ik = start.get("ik")
    if start_q is not None and (start_pos or start_eul):
        r.fail("start.position_low", "either q ranges or pose ranges, not both")
    if (start_pos is None) != (start_eul is None):
        r.fail("start.euler_zyx_low", "position and euler_zyx ranges together")
    if start_pos is not None and ik != "all":
        r.fail("start.ik", '"all" (pose starts expand into every IK solution)', ik)
    if start_pos is None and ik is not None:
        r.fail("start.ik", "no ik without pose ranges", ik)

    goal = r.table(data, "goal", "", required=False) or {}
    r.check_keys(
        goal,
        {"position_low", "position_high", "euler_zyx_low", "euler_zyx_high"},
        "goal.",
        "[goal]",
    )
    goal_pos = _range(r, goal, "position", "goal.", 3)
    goal_eul = _range(r, goal, "euler_zyx", "goal.", 3, angle=True)
    if (goal_pos is None) != (goal_eul is None):
        r.fail("goal.euler_zyx_low", "position and euler_zyx ranges together")

    obstacles = []
    obs_list = data.get("obstacles", [])
    if not isinstance(obs_list, list):
        r.fail("obstacles", "an array of tables ([[obstacles]])", obs_list)
    for j, od in enumerate(obs_list):
        key = f"obstacles[{j}]"
        if not isinstance(od, dict):
            r.fail(key, "a table", od)
        idx = od.get("index")
        if isinstance(idx, bool) or not isinstance(idx, int) or not 0 <= idx < len(base.obstacles):
            r.fail(
                f"{key}.index",
                f"the index of one of the base's {len(base.obstacles)} obstacles",
                idx,
            )
        obstacle = base.obstacles[idx]
        kind = type(obstacle)  # its PARAMS say which ranges it takes
        r.check_keys(
            od, _range_keys(kind), f"{key}.", f"the range table of a {kind.KIND} (obstacle {idx})"
        )
        ranges = {}
        for prm in kind.PARAMS:
            if prm.rangeable:
                rr = _range(r, od, prm.name, f"{key}.", prm.size, angle=prm.kind == "angles")
                if rr is not None:
                    ranges[prm.name] = rr
        between = offset = None
        if kind.SWEEP_BETWEEN is not None:
            between = _range(r, od, "between", f"{key}.", 1)
            offset = r.number(od.get("offset", 0.0), f"{key}.offset")
            if not 0 <= offset <= MAX_OFFSET:
                r.fail(f"{key}.offset", f"a half-width in [0, {MAX_OFFSET:g}] m", offset)
            if between is not None and kind.SWEEP_BETWEEN in ranges:
                r.fail(
                    f"{key}.between_low",
                    f"either {kind.SWEEP_BETWEEN} ranges or between ranges, not both",
                )
            if between is not None:
                for end, v in (("low", between.low[0]), ("high", between.high[0])):
                    if not BETWEEN[0] <= v <= BETWEEN[1]:
                        r.fail(f"{key}.between_{end}", f"a fraction in {list(BETWEEN)}", v)
        _check_obstacle_ranges(r, key, obstacle, ranges)
        obstacles.append(
            ObstacleRanges(
                index=idx, ranges=tuple(ranges.items()), between=between, offset=offset or 0.0
            )
        )

    variants_d = r.table(data, "variants", "", required=False) or {}
    names = {f.name for f in PlannerSettings.__dataclass_fields__.values()}
    r.check_keys(variants_d, names, "variants.", "[variants] (planner settings)")
    axes = []
    for k, values in variants_d.items():
        if not isinstance(values, list) or not values:
            r.fail(f"variants.{k}", "a non-empty list of values", values)
        axes.append([(k, v) for v in values])
    grid = math.prod(len(a) for a in axes)
    if grid > MAX_VARIANTS:
        r.fail("variants", f"a grid of at most {MAX_VARIANTS} variants (this one has {grid})")
    variants = tuple(dict(c) for c in itertools.product(*axes)) if axes else ({},)
    if "variant" in data:  # an explicit list of variants instead of (or besides) a grid
        if "variants" in data:
            r.fail("variant", "either [variants] (a grid) or [[variant]] tables, not both")
        listed = data["variant"]
        if (
            not isinstance(listed, list)
            or not listed
            or not all(isinstance(v, dict) for v in listed)
        ):
            r.fail("variant", "an array of tables ([[variant]]) of planner settings", listed)
        if len(listed) > MAX_VARIANTS:
            r.fail("variant", f"at most {MAX_VARIANTS} [[variant]] tables", len(listed))
        for i, v in enumerate(listed):
            r.check_keys(v, names, f"variant[{i}].", "a [[variant]] table (planner settings)")
        variants = tuple(dict(v) for v in listed)
    for i, v in enumerate(variants):
        try:
            planner = replace(base.planner, **v)
        except (TypeError, ValueError) as exc:
            r.fail(f"variants ({i})", f"valid planner settings ({exc})")
        fault = episode_budget_fault(planner, base.simulation)
        if fault is not None:
            r.fail(f"variants ({i}) {fault[0]}", fault[1], fault[2])
    return Sweep(
        name=data["name"],
        path=str(p),
        base=base,
        episodes=data["episodes"],
        seed=data["seed"],
        mode=mode,
        start_q=start_q,
        start_position=start_pos,
        start_euler=start_eul,
        start_ik=start_pos is not None,
        goal_position=goal_pos,
        goal_euler=goal_eul,
        obstacles=tuple(obstacles),
        variants=variants,
        description=str(data.get("description", "")),
        reject_collisions=reject,
        document=data,
        base_document=base_document,
    )


def _drawn(param, value):
    """A drawn (or range-end) value as the parameter takes it: a float, or a tuple of floats."""
    v = np.atleast_1d(np.asarray(value, dtype=float))
    return float(v[0]) if param.size == 1 else tuple(float(x) for x in v)


def _with_params(obstacle, values: dict):
    """``obstacle`` with the parameters ``values`` replaced (a parameter's ``excludes`` reset to
    their defaults: a drawn ``euler_zyx`` drops a base ``quat``)."""
    kind = type(obstacle)
    kw = dict(values)
    for name in values:
        for other in kind.param(name).excludes:
            kw.setdefault(other, kind.param(other).default)
    return replace(obstacle, **kw)


def _check_obstacle_ranges(r: Reader, key: str, obstacle, ranges: dict) -> None:
    """Every draw from the ranges must be a valid obstacle: build the extreme ones, every
    combination of the ranges' ends (the other parameters at the base's values), so a bad range
    is refused here, not replaced by the base's value at run time. The kinds' constraints are
    bounds per component and monotone relations between parameters (a bore below the outer
    radius), so the draws are valid when these extremes are."""
    kind = type(obstacle)
    names = list(ranges)
    for name in names:  # a size <= 0: say so plainly
        p = kind.param(name)
        for end in ("low", "high"):
            value = getattr(ranges[name], end)
            if p.kind == "size" and min(value) <= 0:
                r.fail(f"{key}.{name}_{end}", "a size > 0 [m]", _drawn(p, value))
    for ends in itertools.product(("low", "high"), repeat=len(names)):
        values = {n: _drawn(kind.param(n), getattr(ranges[n], e)) for n, e in zip(names, ends)}
        try:
            _with_params(obstacle, values)
        except ValueError as exc:
            m = re.match(rf"{kind.__name__}\.(\w+) ", str(exc))
            name = m.group(1) if m and m.group(1) in ranges else names[0]
            end = ends[names.index(name)]
            if len(names) == 1:
                r.fail(f"{key}.{name}_{end}", f"a valid {name} ({exc})", values[name])
            combo = ", ".join(f"{n}_{e}" for n, e in zip(names, ends))
            r.fail(
                f"{key}.{name}_{end}",
                f"ranges whose every combination is a valid {kind.KIND} (at {combo}: {exc})",
                values[name],
            )


# ---------------------------------------------------------------------------------------------
# Problems
class _Checker:
    """Collision checks of configurations against obstacles and the floor (analytic), and the
    inverse kinematics, of the base scenario's robot."""

    def __init__(self, sweep: Sweep):
        from .ik import ik_all
        from .kinematics import Kinematics
        from .robot import robot_spec

        self.robot = sweep.base.robot_description
        self.kin = Kinematics(robot_spec(self.robot).compile(), self.robot)
        self._ik_all = ik_all

    def ik(self, pose) -> np.ndarray:
        """Every IK solution of a flange pose (k, njoints)."""
        return self._ik_all(pose, self.robot)

    def free(self, q, obstacles) -> bool:
        from .clearance import min_clearance

        self.kin.update(q)
        segs = self.kin.capsule_segments()
        radius = self.kin.capsule_radius
        beyond = self.kin.capsule_link > 1  # links beyond the shoulder
        floor = np.min(segs[beyond, :, 2].min(axis=1) - radius[beyond])
        if floor <= 0.0:
            return False
        return not obstacles or min_clearance(self.kin, obstacles)[0] > 0.0

    def flange(self, q) -> np.ndarray:
        self.kin.update(q)
        return self.kin.flange_pos()


def _pose(position, euler) -> Pose:
    from .rotations import euler_zyx_to_matrix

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
            goal = _pose(sweep.goal_position.draw(rng), sweep.goal_euler.draw(rng))
            sc = replace(sc, goal=goal, goal_q=None)
        if sweep.start_q is not None:
            sc = replace(sc, start=Start(q=tuple(float(x) for x in sweep.start_q.draw(rng))))
        elif sweep.start_position is not None:
            pose = _pose(sweep.start_position.draw(rng), sweep.start_euler.draw(rng))
            sc = replace(sc, start=Start(pose=pose, ik="all"))
        obstacles = list(sc.obstacles)
        for o in sweep.obstacles:
            obstacles[o.index] = _draw_obstacle(o, obstacles[o.index], sc, checker, rng)
        sc = replace(sc, obstacles=tuple(obstacles))
        ok, why = _valid(sc, checker, checker.ik)
        if ok or not sweep.reject_collisions or tries >= _MAX_TRIES:
            break
    params = _params(sc)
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
                if sc.start.q
                else np.asarray(sc.start.pose.position)
            )
            goal = np.asarray(sc.goal.position)
            t = float(o.between.draw(rng)[0])
            c = start + t * (goal - start) + rng.uniform(-o.offset, o.offset, 3)
            kw[p.name] = _drawn(p, c)
        elif p.name in ranges:
            kw[p.name] = _drawn(p, ranges[p.name].draw(rng))
    return _with_params(current, kw)  # load_sweep checked that every draw is a valid obstacle


def _valid(sc: Scenario, checker: _Checker, ik_all) -> tuple[bool, str]:
    starts = sc.start_configurations() if sc.start.q is not None else ik_all(sc.start.pose.matrix())
    if len(starts) == 0:
        return False, "the start pose has no IK solution"
    if not any(checker.free(q, sc.obstacles) for q in starts):
        return False, "every start configuration touches an obstacle or the floor"
    goals = ik_all(sc.goal.matrix()) if sc.goal_q is None else np.array([sc.goal_q])
    if len(goals) == 0:
        return False, "the goal pose has no IK solution"
    if not any(checker.free(q, sc.obstacles) for q in goals):
        return False, "every goal configuration touches an obstacle or the floor"
    return True, ""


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
    for j, o in enumerate(sc.obstacles):
        for k, v in _obstacle_fields(o).items():
            p[f"obstacle{j}_{k}"] = v
    return p


def _obstacle_fields(o) -> dict:
    """The CSV cells of an obstacle: its ``type``, then each rangeable parameter of its kind
    (``center_x``, ``center_y``, ``center_z`` for a vector, ``radius`` for a number)."""
    out: dict[str, Any] = {"type": o.KIND or type(o).__name__}
    for p in o.PARAMS:
        if p.rangeable:
            out.update(zip(p.columns, p.flatten(getattr(o, p.name))))
    return out


# ---------------------------------------------------------------------------------------------
# Running one task (problem i, variant v): the same code in every backend. A worker holds the
# sweep itself (handed over once, not re-read from a path that may have changed), keyed by its
# fingerprint.
_CACHE: dict[str, Any] = {}


def _install(sweep: Sweep) -> str:
    """Make ``sweep`` this process's current sweep; returns its fingerprint (the task key)."""
    key = sweep.fingerprint
    if _CACHE.get("key") != key:
        _CACHE.clear()
        _CACHE.update(key=key, sweep=sweep, checker=_Checker(sweep), scenes={})
    return key


def _scene_for(sc: Scenario):
    """Compile a scene once per distinct set of obstacles in this process."""
    from .scene import build_scene

    key = repr((sc.obstacles, sc.simulation))
    scenes = _CACHE.setdefault("scenes", {})
    if key not in scenes:
        if len(scenes) > 64:
            scenes.clear()
        scenes[key] = build_scene(sc)
    return scenes[key]


def error_rows(sweep: Sweep, i: int, v: int, reason: str, **params) -> list[dict]:
    """The one row of a task that produced no episode (every row has its variant's label)."""
    return [
        {
            "episode": i,
            "variant": v,
            "variant_label": sweep.variant_label(v),
            "start_index": 0,
            "task_rows": 1,
            **params,
            "outcome": "error",
            "reason": reason,
        }
    ]


def run_task(key: str, i: int, v: int) -> list[dict]:
    """All rows of problem ``i`` under variant ``v`` (one per start configuration) of the sweep
    installed under ``key`` in this process."""
    from .episode import run_episode

    if _CACHE.get("key") != key:
        raise ApfMjError("this worker holds another sweep than the task's (a bug)")
    sweep, checker = _CACHE["sweep"], _CACHE["checker"]
    try:
        sc, params = problem(sweep, i, checker)
        sc = replace(sc, planner=replace(sc.planner, **sweep.variants[v]))
        starts = sc.start_configurations() if sc.start.q is not None else None
        if starts is None:
            starts = checker.ik(sc.start.pose.matrix())
        scene = _scene_for(sc)
    except Exception as exc:  # noqa: BLE001 - a failed problem is a row, never a crash
        return error_rows(sweep, i, v, f"{type(exc).__name__}: {exc}")
    if len(starts) == 0:
        rows = error_rows(sweep, i, v, "the start pose has no IK solution", **params)
        rows[0]["outcome"] = "unreachable"
        return rows
    rows = []
    for k, q0 in enumerate(starts):
        row = {
            "episode": i,
            "variant": v,
            "variant_label": sweep.variant_label(v),
            "start_index": k,
            "task_rows": len(starts),
            **params,
            **{f"start_q{j + 1}": float(x) for j, x in enumerate(q0)},
        }
        try:
            result, _ = run_episode(sc, q0, start_index=k, mode=sweep.mode, scene=scene)
            row.update(_flatten(result.to_dict()))
        except Exception as exc:  # noqa: BLE001
            row.update(outcome="error", reason=f"{type(exc).__name__}: {exc}")
        rows.append(row)
    return rows


def _flatten(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        if k in ("start_q", "scenario", "start_index", "mode"):
            continue
        if k == "final_q":
            out.update({f"final_q{j + 1}": x for j, x in enumerate(v)})
        elif isinstance(v, dict):
            out.update({f"{k}_{kk}": vv for kk, vv in v.items()})
        else:
            out[k] = v
    return out


def columns(sweep: Sweep) -> list[str]:
    """The CSV header: keys, parameters, metrics (fixed by the sweep, whatever the rows)."""
    sc, params = problem(sweep, 0)
    n = sc.robot_description.njoints
    cols = ["episode", "variant", "variant_label", "start_index", "task_rows"]
    cols += list(params) + [f"start_q{j}" for j in range(1, n + 1)]
    cols += [
        "outcome",
        "reason",
        "steps",
        "sim_time",
        "final_position_error",
        "final_orientation_error",
        "contacts",
        "contact_steps",
        "first_contact_time",
        "floor_contacts",
        "min_clearance",
        "min_clearance_link",
        "max_tracking_error",
        "local_minima",
        "escapes",
        "path_length",
        "planner_step_us_p50",
        "planner_step_us_p98",
        "planner_step_us_mean",
        "planner_step_us_max",
        "wall_time",
    ]
    cols += [f"final_q{j}" for j in range(1, n + 1)]
    return cols


# ---------------------------------------------------------------------------------------------
# Backends: each yields (task, rows) as tasks complete, from a lazy iterator of tasks.
class SweepTerminated(BaseException):
    """The sweep was stopped by SIGTERM (like KeyboardInterrupt for SIGINT): the finished rows
    are kept and the same command resumes."""


def _init_worker(sweep: Sweep) -> None:
    """A pool worker: it ends with its parent (Linux: PR_SET_PDEATHSIG), leaves SIGINT to the
    parent (which stops the pool) and holds the sweep."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None).prctl(1, signal.SIGTERM)  # 1 = PR_SET_PDEATHSIG
        except (AttributeError, OSError):  # pragma: no cover - not glibc
            pass
        if os.getppid() == 1:  # the parent died before prctl took effect
            os._exit(1)
    _install(sweep)


def _stop_pool(pool) -> None:
    """End a process pool now: terminate its workers (they may be mid-episode)."""
    procs = list(getattr(pool, "_processes", {}).values())
    for p in procs:
        if p.is_alive():
            p.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        p.join(timeout=5)


def _process_backend(sweep: Sweep, tasks, workers: int):
    """Yield (task, rows) as they complete, on a local process pool.

    When a worker dies the pool breaks and every task in flight fails with it. Those suspects
    are then run one by one, each in a process of its own, so only the task that kills its
    worker is lost (as an error row); the rest go on in a new pool. On any exit other than the
    end (an error, SIGINT, SIGTERM, the consumer closing the generator) the workers are
    terminated, never left running.
    """
    import concurrent.futures as cf
    import multiprocessing as mp

    ctx = mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")
    key = sweep.fingerprint
    tasks = iter(tasks)
    suspects: list = []
    exhausted = False

    def pool_of(n):
        return cf.ProcessPoolExecutor(
            max_workers=n, mp_context=ctx, initializer=_init_worker, initargs=(sweep,)
        )

    while not exhausted or suspects:
        pool = pool_of(workers)
        try:
            futures: dict = {}
            while True:
                while not exhausted and not suspects and len(futures) < 2 * workers:
                    t = next(tasks, None)
                    if t is None:
                        exhausted = True
                        break
                    futures[pool.submit(run_task, key, *t)] = t
                if not futures:
                    break
                done, _ = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
                for f in done:
                    t = futures.pop(f)
                    try:
                        rows = f.result()
                    except cf.process.BrokenProcessPool:
                        suspects.append(t)
                        continue
                    yield t, rows
            pool.shutdown(wait=True)
        except BaseException:
            _stop_pool(pool)
            raise
        while suspects:
            t = suspects.pop(0)
            alone = pool_of(1)
            try:
                rows = alone.submit(run_task, key, *t).result()
            except cf.process.BrokenProcessPool:
                rows = error_rows(sweep, *t, WORKER_DIED)
            except BaseException:
                _stop_pool(alone)
                raise
            alone.shutdown(wait=True)
            yield t, rows


def _ray_task(sweep: Sweep, i: int, v: int) -> list[dict]:
    return run_task(_install(sweep), i, v)


def _check_address(address: str, timeout: float = 10.0) -> None:
    """Fail fast on a Ray address that does not answer (ray.init would wait for minutes)."""
    import socket

    if address in ("auto", "local"):
        return
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise ApfMjError(f"--address: expected HOST:PORT (or ray://HOST:PORT), got {address!r}")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        raise ApfMjError(
            f"--address {address}: no Ray cluster answers there within {timeout:.0f} s ({exc}); "
            "start one with `ray start --head` or check the address"
        ) from None


def _ray_backend(sweep: Sweep, tasks, workers: int, address: str | None):
    try:
        import ray
    except ImportError:
        raise ApfMjError("the Ray backend needs Ray: pip install 'apf-mj[ray]'") from None
    started = False
    if not ray.is_initialized():
        if address:
            _check_address(address)
        try:
            if address:
                ray.init(address=address, log_to_driver=False)
            else:
                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise ApfMjError(f"Ray could not start or connect ({exc})") from None
        started = True
    try:
        remote = ray.remote(max_retries=1)(_ray_task)
        ref = ray.put(sweep)  # the sweep travels with the tasks, not as a path
        in_flight = {}
        queue = iter(tasks)
        for t in itertools.islice(queue, 4 * workers):
            in_flight[remote.remote(ref, *t)] = t
        while in_flight:
            done, _ = ray.wait(list(in_flight), num_returns=1)
            for r in done:
                t = in_flight.pop(r)
                try:
                    rows = ray.get(r)
                except Exception as exc:  # noqa: BLE001 - a lost task is an error row
                    rows = error_rows(sweep, *t, f"{WORKER_DIED} (Ray: {type(exc).__name__})")
                yield t, rows
                nxt = next(queue, None)
                if nxt is not None:
                    in_flight[remote.remote(ref, *nxt)] = nxt
    finally:
        if started:
            ray.shutdown()


def _terminate(signum, frame):
    raise SweepTerminated(f"stopped by signal {signum}")


def run_sweep(
    path: str | Path,
    out: str | Path,
    *,
    workers: int | None = None,
    episodes: int | None = None,
    backend: str = "process",
    address: str | None = None,
    progress: bool = True,
    retry_errors: bool = False,
) -> dict:
    """Run (or resume) a sweep into the results folder ``out``.

    ``retry_errors``: run every task that ended as an ``error`` row again (tasks whose worker
    died are always run again). Returns {"tasks", "new_rows", "skipped", "wall_time", "csv",
    "workers", "notes"}. Raises ApfMjError on bad options and on a folder that holds another
    sweep, is locked by another sweep, or cannot be written; SweepTerminated on SIGTERM.
    """
    sweep = load_sweep(path)
    spath = str(Path(sweep.path).resolve())
    n = sweep.episodes if episodes is None else episodes
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ApfMjError(f"--episodes: expected a whole number >= 1, got {n!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)):
        raise ApfMjError(f"--workers: expected a whole number >= 1, got {workers!r}")
    if workers is not None and workers < 1:
        raise ApfMjError(f"--workers: expected a whole number >= 1, got {workers}")
    if backend not in ("process", "ray"):
        raise ApfMjError(f"--backend: expected 'process' or 'ray', got {backend!r}")
    try:
        cols = columns(sweep)
    except (ValueError, ApfMjError) as exc:  # a sweep file that passed load_sweep but cannot draw
        raise ApfMjError(f"{sweep.path}: its problem 0 cannot be drawn ({exc})") from None
    labels = sweep.labels()
    nv = len(labels)
    definition = {"format": results.FORMAT, **sweep.definition(), "columns": cols}
    from .report import ALL_OUTCOMES

    retry = frozenset({""} if retry_errors else {WORKER_DIED})
    main_thread = hasattr(signal, "SIGTERM") and _is_main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate) if main_thread else None
    t0 = time.perf_counter()
    bar = None
    ok = total = 0
    try:
        with results.ResultsFolder(out, cols, definition, labels, ALL_OUTCOMES, retry=retry) as rf:
            for note in rf.notes:
                log.warning(note)
            rf.write_meta(
                n,
                {
                    "name": sweep.name,
                    "sweep": spath,
                    "seed": sweep.seed,
                    "mode": sweep.mode,
                    "apf_mj": definition["apf_mj"],
                },
            )
            done = rf.done
            skipped = sum(1 for (i, _v) in done if i < n)
            todo = n * nv - skipped
            tasks = ((i, v) for i in range(n) for v in range(nv) if (i, v) not in done)
            cap = min(workers or os.cpu_count() or 1, max(todo, 1))
            if backend == "process":
                cap = min(cap, os.cpu_count() or 1)
            if workers is not None and cap < workers and todo > 0:
                log.warning(
                    f"--workers {workers}: using {cap} ({todo} task(s) to run, "
                    f"{os.cpu_count()} cores)"
                )
            workers = cap
            bar = _bar(todo, progress)
            if backend == "ray":
                stream = _ray_backend(sweep, tasks, workers, address)
            elif workers > 1:
                stream = _process_backend(sweep, tasks, workers)
            else:
                key = _install(sweep)
                stream = ((t, run_task(key, *t)) for t in tasks)
            try:
                for _t, rows in stream:
                    rf.append(rows)
                    total += len(rows)
                    ok += sum(r.get("outcome") == "reached" for r in rows)
                    if bar is not None:
                        bar.update(1)
                        bar.set_postfix(success=f"{ok / max(total, 1):.1%}")
            finally:
                close = getattr(stream, "close", None)
                if close is not None:
                    close()  # a generator backend stops its workers here
            notes = rf.notes
    finally:
        if bar is not None:
            bar.close()
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
    return {
        "tasks": todo,
        "new_rows": total,
        "skipped": skipped,
        "wall_time": time.perf_counter() - t0,
        "csv": str(Path(out) / results.CSV_NAME),
        "workers": workers,
        "notes": notes,
    }


def _is_main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _bar(total: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(
        total=total, desc="episodes", unit="ep", file=sys.stderr, smoothing=0.05, disable=None
    )  # None: no bar when stderr is not a terminal (logs, CI)


def replay(path: str | Path, episode: int, variant: int, start_index: int = 0):
    """Run one row of a sweep again, recorded: (scene, scenario, result, trajectory)."""
    from .episode import run_episode
    from .ik import ik_all
    from .scene import build_scene

    sweep = load_sweep(path)
    sc, _ = problem(sweep, episode)
    sc = replace(sc, planner=replace(sc.planner, **sweep.variants[variant]))
    starts = (
        sc.start_configurations()
        if sc.start.q is not None
        else ik_all(sc.start.pose.matrix(), sc.robot_description)
    )
    scene = build_scene(sc)
    result, traj = run_episode(
        sc, starts[start_index], start_index=start_index, mode=sweep.mode, scene=scene, record=True
    )
    return scene, sc, result, traj
