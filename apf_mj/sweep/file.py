"""A sweep file (TOML, README "Sweeps"): what varies around a base scenario, read and checked
into a frozen :class:`Sweep`.

Every bad input raises :class:`~apf_mj.errors.ScenarioError` naming the file, the key and what was
expected. The checks at load are complete: every combination of an obstacle range's ends is built
as an obstacle, and every variant's planner settings fit the episode budget, so what loads draws
and runs.
"""

from __future__ import annotations

import copy
import itertools
import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import ApfMjValueError
from ..scenario import Reader, Scenario, load_scenario, read_toml, resolve_path
from ..settings import PlannerSettings, episode_budget_fault, motion_budget_fault
from .results import fingerprint as _fingerprint

__all__ = ["MAX_OFFSET", "MAX_VARIANTS", "ObstacleRanges", "Range", "Sweep", "load_sweep"]

MAX_VARIANTS = 1000  # a larger [variants] grid is refused (it is a typo more often than a plan)
MAX_OFFSET = 10.0  # [m] largest half-width of a "between" sphere's random offset
BETWEEN = (-1.0, 2.0)  # the "between" fraction: from 1 before the start to 1 beyond the goal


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
    # a moving obstacle (its base has a path): every waypoint's centre shifted by a drawn
    # vector [m], the path retimed to a drawn constant speed [m/s] from a drawn start time [s]
    path_shift: Range | None = None
    speed: Range | None = None
    delay: Range | None = None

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
        from .. import __version__

        doc = {k: v for k, v in self.document.items() if k not in ("episodes", "description")}
        doc.pop("base", None)
        out = {
            "apf_mj": __version__,
            "sweep": doc,
            "base_scenario": self.base_document,
            "variants": self.labels(),
        }
        gp = self.base.goal_path
        if gp is not None:  # a CSV goal path's content is not in the scenario file
            out["goal_path"] = [gp.times.tolist(), gp.positions.tolist(), gp.quats.tolist()]
        return out

    @property
    def fingerprint(self) -> str:
        return _fingerprint(self.definition())

    def with_seed(self, seed: int) -> Sweep:
        """The same sweep with another ``seed`` (other problems: a held-out set of the same
        distribution; its definition, fingerprint and results folder are its own).

        Raises:
            ApfMjValueError: ``seed`` is not a whole number in [0, 2**63).
        """
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise ApfMjValueError(f"--seed: expected a whole number >= 0, got {seed!r}")
        if not 0 <= int(seed) < 2**63:
            raise ApfMjValueError(f"--seed: expected a whole number in [0, 2**63), got {seed!r}")
        return replace(self, seed=int(seed), document={**self.document, "seed": int(seed)})


def _fmt(x) -> str:
    return str(x).lower() if isinstance(x, bool) else str(x)


#: The range keys of a moving obstacle (one whose base has a ``path``), without _low / _high.
PATH_RANGES = ("path_shift", "speed", "delay")
#: [m/s] the largest speed a sweep may retime a path to, and [s] the latest start.
MAX_SPEED = 10.0
MAX_DELAY = 600.0


def _range_keys(kind, moving: bool = False) -> set[str]:
    """The keys of an obstacle range table for obstacles of class ``kind``: ``index``,
    ``<param>_low``/``<param>_high`` of its rangeable parameters, and ``between_low``,
    ``between_high``, ``offset`` if it has a between placement (``SWEEP_BETWEEN``); for a
    ``moving`` one (a path) the :data:`PATH_RANGES` instead of a centre or a between."""
    names = [p.name for p in kind.PARAMS if p.rangeable]
    if moving:
        names = [n for n in names if n != "center"] + list(PATH_RANGES)
        keys = {"index"} | {f"{k}_{e}" for k in names for e in ("low", "high")}
        return keys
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
        "planner",
    }
    r.check_keys(data, top, "", "a sweep file's top level")
    for key in ("name", "base", "episodes", "seed"):
        if key not in data:
            r.fail(key, "a value (it is missing)")
    if not isinstance(data["name"], str) or not data["name"]:
        r.fail("name", "a non-empty string", data["name"])
    if not isinstance(data["base"], str) or "\0" in data["base"]:
        r.fail(
            "base",
            "the path of a scenario file (relative to this file; no NUL byte) or a shipped name",
            data["base"],
        )
    base_path = (p.parent / data["base"]) if (p.parent / data["base"]).exists() else data["base"]
    base = load_scenario(base_path)
    base_document = read_toml(resolve_path(base_path))
    planner_d = r.table(data, "planner", "", required=False)
    if planner_d is not None:  # settings of every variant, over the base scenario's
        from ..scenario import _read_settings, scenario_from_dict

        _read_settings(r, planner_d, PlannerSettings, "planner")  # named in this file
        doc = copy.deepcopy(base_document)
        doc["planner"] = {**doc.get("planner", {}), **planner_d}
        base = scenario_from_dict(doc, path=resolve_path(base_path))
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
    if goal_pos is not None and base.goal_path is not None:
        r.fail(
            "goal.position_low",
            "no goal ranges: the base scenario's goal follows its [goal_path]",
        )

    obstacles = []
    path_ends: list[float] = []  # the latest end of each moving obstacle's drawn paths [s]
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
        moving = bool(base.obstacle_paths) and base.obstacle_paths[idx] is not None
        r.check_keys(
            od,
            _range_keys(kind, moving),
            f"{key}.",
            f"the range table of a {'moving ' if moving else ''}{kind.KIND} (obstacle {idx})",
        )
        ranges = {}
        for prm in kind.PARAMS:
            if prm.rangeable and not (moving and prm.name == "center"):
                rr = _range(r, od, prm.name, f"{key}.", prm.size, angle=prm.kind == "angles")
                if rr is not None:
                    ranges[prm.name] = rr
        between = offset = None
        if kind.SWEEP_BETWEEN is not None and not moving:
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
        path_kw: dict = {}
        if moving:
            path_kw["path_shift"] = _range(r, od, "path_shift", f"{key}.", 3)
            for name, hi in (("speed", MAX_SPEED), ("delay", MAX_DELAY)):
                rr = _range(r, od, name, f"{key}.", 1)
                if rr is not None:
                    lo = rr.low[0]
                    if not (0 < lo if name == "speed" else 0 <= lo) or not rr.high[0] <= hi:
                        unit = "m/s" if name == "speed" else "s"
                        r.fail(f"{key}.{name}_low", f"a range within (0, {hi:g}] {unit}", lo)
                path_kw[name] = rr
            path_ends.append(_latest_end(r, key, base.obstacle_paths[idx], path_kw))
        obstacles.append(
            ObstacleRanges(
                index=idx,
                ranges=tuple(ranges.items()),
                between=between,
                offset=offset or 0.0,
                **path_kw,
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
    # Every variant's label names its rows (episodes.csv's variant_label, report's sections):
    # two variants with one label would be merged there, so each label once.
    seen: dict[str, int] = {}
    for i, v in enumerate(variants):
        label = ",".join(f"{k}={_fmt(x)}" for k, x in v.items()) or "default"
        if label in seen:
            where = f"variant[{i}]" if "variant" in data else "variants"
            r.fail(
                where,
                f"variants that differ (variant {i} repeats variant {seen[label]}: {label})",
            )
        seen[label] = i
    for i, v in enumerate(variants):
        try:
            planner = replace(base.planner, **v)
        except (TypeError, ValueError) as exc:
            r.fail(f"variants ({i})", f"valid planner settings ({exc})")
        # the drawn paths (the slowest, latest ones) must end within every variant's episode
        longest = max([base.motion_duration, *path_ends])
        fault = episode_budget_fault(planner, base.simulation) or motion_budget_fault(
            longest, planner, base.simulation
        )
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


def _latest_end(r: Reader, key: str, path, kw: dict) -> float:
    """When the slowest and latest drawn path of a moving obstacle ends [s]; its shifted
    waypoints are checked against MAX_COORDINATE at both ends of the shift range."""
    from ..obstacles.base import MAX_COORDINATE

    shift = kw.get("path_shift")
    if shift is not None:
        for end in ("low", "high"):
            moved = path.positions + np.asarray(getattr(shift, end))
            if not np.all(np.abs(moved) <= MAX_COORDINATE):
                r.fail(
                    f"{key}.path_shift_{end}",
                    f"a shift that keeps every waypoint within +-{MAX_COORDINATE:g} m",
                    list(getattr(shift, end)),
                )
    length = float(np.linalg.norm(np.diff(path.positions, axis=0), axis=1).sum())
    span = float(path.times[-1] - path.times[0])
    if kw.get("speed") is not None:
        span = length / kw["speed"].low[0]
    start = float(path.times[0]) if kw.get("delay") is None else kw["delay"].high[0]
    return start + span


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
