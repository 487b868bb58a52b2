"""Sweep files (TOML, :ref:`sweeps`): what varies around a base scenario, read and checked
into a frozen :class:`~apf_mj.sweep.file.Sweep`.

The tables are declared (:mod:`.tables`): :data:`TOP` (the top-level keys), :data:`START` and
:data:`GOAL` (their ranges), an obstacle range table from its kind's ``PARAMS``
(:func:`range_keys`), the variants' keys from ``[planner]``'s (:data:`.planner.PLANNER`, with
its sub-tables: ``ompl = { budget = 2.0 }`` in a ``[[variant]]``). Every bad input raises
:class:`~apf_mj.errors.ScenarioError` naming the file, the key and what was expected. The checks
at load are complete: every combination of an obstacle range's ends is built as an obstacle,
and every variant's planner settings fit the episode budget, so what loads draws and runs.

The sweep's dataclasses live in :mod:`apf_mj.sweep.file`, whose package imports this module
(``load_sweep``); so this module imports them when a file is read (:func:`_data`), not at its
top.
"""

from __future__ import annotations

import copy
import itertools
import math
import re
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..obstacles.base import MAX_COORDINATE
from ..settings import episode_budget_fault, motion_budget_fault
from .documents import kind_error, read_toml, resolve_path
from .planner import PLANNER, algorithm_fault, flat_planner, read_planner
from .scenario import TOP as SCENARIO_TOP
from .scenario import load_scenario, scenario_from_dict
from .tables import REQUIRED, Key, Reader, Table, read_table

if TYPE_CHECKING:
    from types import ModuleType

    from ..scenario import Scenario
    from ..sweep.file import Range, Sweep

__all__ = [
    "BETWEEN",
    "GOAL",
    "MAX_DELAY",
    "MAX_OFFSET",
    "MAX_SPEED",
    "MAX_VARIANTS",
    "PATH_RANGES",
    "START",
    "TOP",
    "load_sweep",
    "range_keys",
]

MAX_VARIANTS = 1000  # a larger [variants] grid is refused (it is a typo more often than a plan)
MAX_OFFSET = 10.0  # [m] largest half-width of a "between" sphere's random offset
BETWEEN = (-1.0, 2.0)  # the "between" fraction: from 1 before the start to 1 beyond the goal
#: The range keys of a moving obstacle (one whose base has a ``path``), without _low / _high.
PATH_RANGES = ("path_shift", "speed", "delay")
#: [m/s] the largest speed a sweep may retime a path to, and [s] the latest start.
MAX_SPEED = 10.0
MAX_DELAY = 600.0

_A_VALUE = "a value (it is missing)"
_BASE = "the path of a scenario file (relative to this file; no NUL byte) or a shipped name"

#: The top level of a sweep file.
TOP = Table(
    "a sweep file's top level",
    (
        Key(
            "name",
            "str",
            REQUIRED,
            expected="a non-empty string",
            missing=_A_VALUE,
            rules=((bool, "a non-empty string"),),
        ),
        Key("description", "str", "", doc="one line for the reader"),
        Key(
            "base",
            "str",
            REQUIRED,
            expected=_BASE,
            missing=_A_VALUE,
            rules=((lambda s: "\0" not in s, _BASE),),
        ),
        Key("episodes", "int", REQUIRED, bounds=(1, None), missing=_A_VALUE, doc="problems"),
        Key("seed", "int", REQUIRED, bounds=(0, None), missing=_A_VALUE),
        Key(
            "mode",
            "str",
            "physics",
            choices=("physics", "kinematic"),
            expected="'physics' or 'kinematic'",
        ),
        Key("reject_collisions", "bool", True, doc="re-draw until the start and a goal are free"),
        Key("oracle", "bool", True, doc="false: no OMPL feasibility labels (faster sweeps)"),
        Key("start", "table", {}, doc="[start]: ranges of the start"),
        Key("goal", "table", {}, doc="[goal]: ranges of the goal pose"),
        Key("obstacles", "array", [], expected="an array of tables ([[obstacles]])"),
        Key("variation", "table", doc="[variation]: the scene's random poses (MotionBenchMaker)"),
        Key(
            "goal_query",
            "tables",
            expected="an array of tables ([[goal_query]]): goals relative to an obstacle",
            doc="[[goal_query]]: goals relative to an obstacle (MotionBenchMaker's queries)",
        ),
        Key("planner", "table", doc="[planner]: settings of every variant, over the base's"),
        Key("variants", "table", {}, doc="[variants]: a grid over planner settings"),
        Key(
            "variant",
            "tables",
            expected="an array of tables ([[variant]]) of planner settings",
            doc="[[variant]]: listed planner settings",
        ),
    ),
)


def _ranges(*names: str, unit: str = "") -> tuple[Key, ...]:
    return tuple(Key(f"{n}_{end}", unit=unit) for n in names for end in ("low", "high"))


#: ``[start]``: joint ranges [rad], or pose ranges whose every IK solution is a start.
START = Table(
    "[start]",
    (
        *_ranges("q", "euler_zyx", unit="rad"),
        *_ranges("position", unit="m"),
        Key("ik", doc='"all" with pose ranges'),
    ),
)
#: ``[goal]``: goal pose ranges.
GOAL = Table("[goal]", (*_ranges("position", unit="m"), *_ranges("euler_zyx", unit="rad")))


def _data() -> ModuleType:
    """:mod:`apf_mj.sweep.file`, the sweep's dataclasses (imported when a file is read)."""
    from ..sweep import file

    return file


def range_keys(kind, moving: bool = False) -> set[str]:
    """The keys of an obstacle range table for obstacles of class ``kind``: ``index``,
    ``<param>_low``/``<param>_high`` of its rangeable parameters, and ``between_low``,
    ``between_high``, ``offset`` if it has a between placement (``SWEEP_BETWEEN``); for a
    ``moving`` one (a path) the :data:`PATH_RANGES` instead of a centre or a between."""
    names = [p.name for p in kind.PARAMS if p.rangeable]
    if moving:
        names = [n for n in names if n != "center"] + list(PATH_RANGES)
        return {"index"} | {f"{k}_{e}" for k in names for e in ("low", "high")}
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

    def end(name: str) -> tuple[float, ...]:
        if n > 1:
            return r.vector(d[name], f"{prefix}{name}", n, angle=angle)
        return (r.number(d[name], f"{prefix}{name}"),)

    low, high = end(lo), end(hi)
    for i, (a, b) in enumerate(zip(low, high)):
        if a > b:
            r.fail(f"{prefix}{hi}", f"values >= {lo} (component {i}: {a} > {b})", list(high))
    return _data().Range(low, high)


def _read_base(r: Reader, p: Path, top: dict) -> tuple[Scenario, dict]:
    """The base scenario (with this file's ``[planner]`` over its own) and its document."""
    base_path = (p.parent / top["base"]) if (p.parent / top["base"]).exists() else top["base"]
    base = load_scenario(base_path)
    base_file = resolve_path(base_path)
    base_document = read_toml(base_file)
    if top["planner"] is not None:  # settings of every variant, over the base scenario's
        read_planner(r, top["planner"])  # named in this file
        doc = copy.deepcopy(base_document)
        own = flat_planner(Reader(base_file), doc.get("planner", {}))
        doc["planner"] = {**own, **flat_planner(r, top["planner"])}
        base = scenario_from_dict(doc, path=base_file)
    return base, base_document


def _read_start(r: Reader, d: dict, base: Scenario) -> tuple:
    """(q range, position range, euler range) of the start."""
    read_table(r, d, START, "start.")
    arm = base.robot_description
    start_q = _range(r, d, "q", "start.", arm.njoints, angle=True)
    if start_q is not None:  # every draw within the joint ranges: both ends are
        for end in ("low", "high"):
            r.joints(d[f"q_{end}"], f"start.q_{end}", arm)
    pos = _range(r, d, "position", "start.", 3)
    eul = _range(r, d, "euler_zyx", "start.", 3, angle=True)
    ik = d.get("ik")
    if start_q is not None and (pos or eul):
        r.fail("start.position_low", "either q ranges or pose ranges, not both")
    if (pos is None) != (eul is None):
        r.fail("start.euler_zyx_low", "position and euler_zyx ranges together")
    if pos is not None and ik != "all":
        r.fail("start.ik", '"all" (pose starts expand into every IK solution)', ik)
    if pos is None and ik is not None:
        r.fail("start.ik", "no ik without pose ranges", ik)
    return start_q, pos, eul


def _read_goal(r: Reader, d: dict, base: Scenario) -> tuple:
    """(position range, euler range) of the goal."""
    read_table(r, d, GOAL, "goal.")
    pos = _range(r, d, "position", "goal.", 3)
    eul = _range(r, d, "euler_zyx", "goal.", 3, angle=True)
    if (pos is None) != (eul is None):
        r.fail("goal.euler_zyx_low", "position and euler_zyx ranges together")
    if pos is not None and base.goal_path is not None:
        r.fail(
            "goal.position_low", "no goal ranges: the base scenario's goal follows its [goal_path]"
        )
    return pos, eul


#: ``[variation]``: the scene's world pose noise and the frame it acts in.
VARIATION = Table(
    "[variation]",
    (
        Key("frame_position", "array", [0.0, 0.0, 0.0], expected="three numbers [m]"),
        Key("frame_quat", "array", [1.0, 0.0, 0.0, 0.0], expected="a quaternion (w, x, y, z)"),
        Key("world_position", "array", expected="three numbers >= 0 [m] (half-widths or sigmas)"),
        Key("world_rpy", "array", [0.0, 0.0, 0.0], expected="three numbers >= 0 [rad]"),
        Key("distribution", "str", "uniform", choices=("uniform", "gaussian")),
        Key("objects", "tables", expected="an array of tables ([[variation.objects]])"),
    ),
)
#: ``[[variation.objects]]``: one pose noise for each listed obstacle.
VARIATION_OBJECTS = Table(
    "[[variation.objects]]",
    (
        Key("indices", "array", REQUIRED, expected="obstacle indices (whole numbers)"),
        Key("position", "array", REQUIRED, expected="three numbers >= 0 [m]"),
        Key("rpy", "array", [0.0, 0.0, 0.0], expected="three numbers >= 0 [rad]"),
        Key("distribution", "str", "uniform", choices=("uniform", "gaussian")),
    ),
)
#: ``[[goal_query]]``: a goal pose in an obstacle's frame.
GOAL_QUERY = Table(
    "[[goal_query]]",
    (
        Key("obstacle", "int", REQUIRED, bounds=(0, None), expected="an obstacle index"),
        Key("position", "array", REQUIRED, expected="three numbers [m] (in the obstacle's frame)"),
        Key("quat", "array", [1.0, 0.0, 0.0, 0.0], expected="a quaternion (w, x, y, z)"),
        Key("name", "str", "", doc="which query (a label)"),
    ),
)


def _numbers(r: Reader, v: Any, key: str, n: int, *, nonneg: bool = False) -> tuple[float, ...]:
    ok = isinstance(v, list) and len(v) == n
    ok = ok and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
    ok = ok and all(math.isfinite(x) and (x >= 0 or not nonneg) for x in v)
    if not ok:
        r.fail(key, f"{n} finite numbers" + (" >= 0" if nonneg else ""), v)
    return tuple(float(x) for x in v)


def _quat(r: Reader, v: Any, key: str) -> tuple[float, float, float, float]:
    q = np.asarray(_numbers(r, v, key, 4))
    if not np.linalg.norm(q) > 1e-9:
        r.fail(key, "a non-zero quaternion (w, x, y, z)", v)
    q = q / np.linalg.norm(q)
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def _read_variation(r: Reader, d: dict | None, top: dict, base: Scenario):
    """The ``[variation]`` and ``[[goal_query]]`` tables (:mod:`apf_mj.sweep.variation`)."""
    from ..sweep.variation import GoalQuery, PoseNoise, SceneVariation

    n = len(base.obstacles)
    variation = None
    if d is not None:
        v = read_table(r, d, VARIATION, "variation.")
        world = None
        if v["world_position"] is not None:
            world = PoseNoise(
                _numbers(r, v["world_position"], "variation.world_position", 3, nonneg=True),  # type: ignore[arg-type]
                _numbers(r, v["world_rpy"], "variation.world_rpy", 3, nonneg=True),  # type: ignore[arg-type]
                v["distribution"],
            )
        objects = []
        for k, od in enumerate(v["objects"] or []):
            key = f"variation.objects[{k}]."
            o = read_table(r, od, VARIATION_OBJECTS, key)
            idx = o["indices"]
            if not idx or not all(
                isinstance(i, int) and not isinstance(i, bool) and 0 <= i < n for i in idx
            ):
                r.fail(key + "indices", f"obstacle indices in [0, {n - 1}]", idx)
            noise = PoseNoise(
                _numbers(r, o["position"], key + "position", 3, nonneg=True),  # type: ignore[arg-type]
                _numbers(r, o["rpy"], key + "rpy", 3, nonneg=True),  # type: ignore[arg-type]
                o["distribution"],
            )
            objects.append((tuple(idx), noise))
        frame = (
            _numbers(r, v["frame_position"], "variation.frame_position", 3),
            _quat(r, v["frame_quat"], "variation.frame_quat"),
        )
        variation = SceneVariation(frame, world, tuple(objects))  # type: ignore[arg-type]
    queries = []
    for k, qd in enumerate(top["goal_query"] or []):
        key = f"goal_query[{k}]."
        q = read_table(r, qd, GOAL_QUERY, key)
        if q["obstacle"] >= n:
            r.fail(key + "obstacle", f"an obstacle index in [0, {n - 1}]", q["obstacle"])
        queries.append(
            GoalQuery(
                q["obstacle"],
                _numbers(r, q["position"], key + "position", 3),  # type: ignore[arg-type]
                _quat(r, q["quat"], key + "quat"),
                q["name"],
            )
        )
    if queries and top["goal"]:
        r.fail("goal_query", "goal queries or [goal] ranges, not both")
    if queries and base.goal_path is not None:
        r.fail("goal_query", "no goal queries: the base scenario's goal follows its [goal_path]")
    return variation, tuple(queries)


def _between(r: Reader, od: dict, key: str, kind, ranges: dict) -> tuple[Range | None, float]:
    """A between placement (``SWEEP_BETWEEN``): its fraction range and cube offset [m]."""
    between = _range(r, od, "between", f"{key}.", 1)
    offset = r.number(od.get("offset", 0.0), f"{key}.offset")
    if not 0 <= offset <= MAX_OFFSET:
        r.fail(f"{key}.offset", f"a half-width in [0, {MAX_OFFSET:g}] m", offset)
    if between is not None and kind.SWEEP_BETWEEN in ranges:
        r.fail(
            f"{key}.between_low", f"either {kind.SWEEP_BETWEEN} ranges or between ranges, not both"
        )
    for end in ("low", "high") if between is not None else ():
        v = getattr(between, end)[0]
        if not BETWEEN[0] <= v <= BETWEEN[1]:
            r.fail(f"{key}.between_{end}", f"a fraction in {list(BETWEEN)}", v)
    return between, offset


def _path_ranges(r: Reader, od: dict, key: str) -> dict:
    """A moving obstacle's ranges: ``path_shift`` [m], ``speed`` [m/s], ``delay`` [s]."""
    kw = {"path_shift": _range(r, od, "path_shift", f"{key}.", 3)}
    for name, hi in (("speed", MAX_SPEED), ("delay", MAX_DELAY)):
        rr = _range(r, od, name, f"{key}.", 1)
        if rr is not None:
            lo = rr.low[0]
            if not (0 < lo if name == "speed" else 0 <= lo) or not rr.high[0] <= hi:
                unit = "m/s" if name == "speed" else "s"
                r.fail(f"{key}.{name}_low", f"a range within (0, {hi:g}] {unit}", lo)
        kw[name] = rr
    return kw


def _read_obstacle(r: Reader, od: Any, key: str, base: Scenario) -> tuple:
    """One obstacle range table: (ObstacleRanges, the latest end of its drawn paths or None)."""
    if not isinstance(od, dict):
        r.fail(key, "a table", od)
    idx = od.get("index")
    if isinstance(idx, bool) or not isinstance(idx, int) or not 0 <= idx < len(base.obstacles):
        r.fail(
            f"{key}.index", f"the index of one of the base's {len(base.obstacles)} obstacles", idx
        )
    obstacle = base.obstacles[idx]
    kind = type(obstacle)  # its PARAMS say which ranges it takes
    path = base.obstacle_paths[idx] if base.obstacle_paths else None
    moving = "moving " if path is not None else ""
    where = f"the range table of a {moving}{kind.KIND} (obstacle {idx})"
    r.check_keys(od, range_keys(kind, path is not None), f"{key}.", where)
    ranges = {}
    for prm in kind.PARAMS:
        if prm.rangeable and not (path is not None and prm.name == "center"):
            rr = _range(r, od, prm.name, f"{key}.", prm.size, angle=prm.kind == "angles")
            if rr is not None:
                ranges[prm.name] = rr
    between, offset = None, 0.0
    if kind.SWEEP_BETWEEN is not None and path is None:
        between, offset = _between(r, od, key, kind, ranges)
    _check_obstacle_ranges(r, key, obstacle, ranges)
    kw = _path_ranges(r, od, key) if path is not None else {}
    end = _latest_end(r, key, path, kw) if path is not None else None
    return _data().ObstacleRanges(idx, tuple(ranges.items()), between, offset, **kw), end


def _listed_variants(r: Reader, data: dict, listed: list) -> tuple[dict, ...]:
    """The ``[[variant]]`` tables, their sub-tables flattened (``ompl.budget``: ``ompl_budget``)."""
    if "variants" in data:
        r.fail("variant", "either [variants] (a grid) or [[variant]] tables, not both")
    if len(listed) > MAX_VARIANTS:
        r.fail("variant", f"at most {MAX_VARIANTS} [[variant]] tables", len(listed))
    out = []
    for i, v in enumerate(listed):
        flat = flat_planner(r, v, f"variant[{i}].")
        r.check_keys(
            flat, PLANNER.names, f"variant[{i}].", "a [[variant]] table (planner settings)"
        )
        out.append(flat)
    return tuple(out)


def _grid(r: Reader, d: dict) -> tuple[dict, ...]:
    """The ``[variants]`` grid: the cartesian product of its lists of values."""
    d = flat_planner(r, d, "variants.")
    r.check_keys(d, PLANNER.names, "variants.", "[variants] (planner settings)")
    axes = []
    for k, values in d.items():
        if not isinstance(values, list) or not values:
            r.fail(f"variants.{k}", "a non-empty list of values", values)
        axes.append([(k, v) for v in values])
    grid = math.prod(len(a) for a in axes)
    if grid > MAX_VARIANTS:
        r.fail("variants", f"a grid of at most {MAX_VARIANTS} variants (this one has {grid})")
    return tuple(dict(c) for c in itertools.product(*axes)) if axes else ({},)


def _read_variants(r: Reader, data: dict, top: dict, base: Scenario, ends: list) -> tuple:
    """The variants (a grid or a list), each label once, each within the episode budget."""
    listed = top["variant"] is not None
    variants = _listed_variants(r, data, top["variant"]) if listed else _grid(r, top["variants"])
    # Every variant's label names its rows (episodes.csv's variant_label, report's sections):
    # two variants with one label would be merged there, so each label once.
    seen: dict[str, int] = {}
    for i, v in enumerate(variants):
        label = _data().variant_label(v)
        if label in seen:
            r.fail(
                f"variant[{i}]" if listed else "variants",
                f"variants that differ (variant {i} repeats variant {seen[label]}: {label})",
            )
        seen[label] = i
    longest = max([base.motion_duration, *ends])  # the slowest, latest drawn paths
    for i, v in enumerate(variants):
        fault = algorithm_fault(v)
        if fault is not None:
            r.fail(f"variants ({i})", f"valid planner settings ({fault})")
        try:
            planner = replace(base.planner, **v)
        except (TypeError, ValueError) as exc:
            r.fail(f"variants ({i})", f"valid planner settings ({exc})")
        fault3 = episode_budget_fault(planner, base.simulation) or motion_budget_fault(
            longest, planner, base.simulation
        )
        if fault3 is not None:
            r.fail(f"variants ({i}) {fault3[0]}", fault3[1], fault3[2])
    return variants


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file (a bare name looks in ``scenarios/``)."""
    p = resolve_path(path, kind="sweep")
    data = read_toml(p)
    if data and "base" not in data and "parts" not in data and set(data) <= set(SCENARIO_TOP.names):
        raise kind_error(path, "scenario", "sweep")  # `apf-mj sweep paper_gantry`
    r = Reader(p)
    top = read_table(r, data, TOP)
    base, base_document = _read_base(r, p, top)
    start_q, start_pos, start_eul = _read_start(r, top["start"], base)
    goal_pos, goal_eul = _read_goal(r, top["goal"], base)
    read = [_read_obstacle(r, od, f"obstacles[{j}]", base) for j, od in enumerate(top["obstacles"])]
    ends = [e for _, e in read if e is not None]  # each moving obstacle's latest path end [s]
    variation, queries = _read_variation(r, top["variation"], top, base)
    return _data().Sweep(
        name=top["name"],
        path=str(p),
        base=base,
        episodes=top["episodes"],
        seed=top["seed"],
        mode=top["mode"],
        start_q=start_q,
        start_position=start_pos,
        start_euler=start_eul,
        start_ik=start_pos is not None,
        goal_position=goal_pos,
        goal_euler=goal_eul,
        obstacles=tuple(o for o, _ in read),
        variants=_read_variants(r, data, top, base, ends),
        description=top["description"],
        reject_collisions=top["reject_collisions"],
        oracle=top["oracle"],
        variation=variation,
        goal_queries=queries,
        document=data,
        base_document=base_document,
    )


def _latest_end(r: Reader, key: str, path, kw: dict) -> float:
    """When the slowest and latest drawn path of a moving obstacle ends [s]; its shifted
    waypoints are checked against MAX_COORDINATE at both ends of the shift range."""
    shift = kw.get("path_shift")
    for end in ("low", "high") if shift is not None else ():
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


def _check_obstacle_ranges(r: Reader, key: str, obstacle, ranges: dict) -> None:
    """Every draw from the ranges must be a valid obstacle: build the extreme ones, every
    combination of the ranges' ends (the other parameters at the base's values), so a bad range
    is refused here, not replaced by the base's value at run time. The kinds' constraints are
    bounds per component and monotone relations between parameters (a bore below the outer
    radius), so the draws are valid when these extremes are."""
    file = _data()
    kind = type(obstacle)
    names = list(ranges)
    for name in names:  # a size <= 0: say so plainly
        p = kind.param(name)
        for end in ("low", "high"):
            value = getattr(ranges[name], end)
            if p.kind == "size" and min(value) <= 0:
                r.fail(f"{key}.{name}_{end}", "a size > 0 [m]", file._drawn(p, value))
    for ends in itertools.product(("low", "high"), repeat=len(names)):
        values = {n: file._drawn(kind.param(n), getattr(ranges[n], e)) for n, e in zip(names, ends)}
        try:
            file._with_params(obstacle, values)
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
