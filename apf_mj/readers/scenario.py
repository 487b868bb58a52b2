"""Scenario files: TOML, read with the standard library, validated into a frozen
:class:`~apf_mj.scenario.Scenario` (see :mod:`apf_mj.scenario` for what a scenario holds and
:ref:`scenario-files` for every key).

The tables are declared (:mod:`.tables`): :data:`TOP`, :data:`TOOL`, :data:`START`,
:data:`GOAL`, :data:`GOAL_PATH`; ``[planner]`` and ``[simulation]`` are their dataclasses'
(:mod:`.planner`); an ``[[obstacles]]`` table is its kind's ``PARAMS``
(:attr:`apf_mj.obstacles.Obstacle.PARAMS`).
What relates several keys (a pose or a goal given twice, a start pose that must have an IK
solution, an episode within its budget) is checked here in code. Every bad input raises
:class:`~apf_mj.errors.ScenarioError` naming the file, the key and what was expected; the command
line prints that one line and exits with code 2. This reader also builds the paths in time
(:class:`~apf_mj.paths.Path3`) and checks a moving obstacle at each waypoint
(:func:`apf_mj.motion.obstacle_at`), so that :mod:`apf_mj.scenario` holds data only.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any, cast

import numpy as np

from ..checks import fail, shown
from ..checks import overrides as check_overrides
from ..errors import ApfMjTypeError, ApfMjValueError
from ..motion import obstacle_at
from ..obstacles import KINDS, Obstacle, Param
from ..obstacles.base import MAX_COORDINATE
from ..paths import Path3
from ..pose import MAX_EULER, Pose
from ..robots import Robot, RobotFileError, RobotSource, Tool, get_robot, load_robot, robot_names
from ..robots.base import TOOL_SIZE
from ..scenario import (
    IK_CHOICES,
    MAX_OBSTACLES,
    MAX_STARTS,
    NAME_PATTERN,
    NAME_RULES,
    Scenario,
    Start,
    ik_fault,
)
from ..settings import (
    PlannerSettings,
    SimulationSettings,
    episode_budget_fault,
    motion_budget_fault,
)
from .documents import kind_error, read_with_overrides, resolve_path
from .planner import read_planner, read_simulation
from .tables import REQUIRED, Key, Reader, Table, read_table

__all__ = [
    "GOAL",
    "GOAL_PATH",
    "IK_CHOICES",
    "MAX_EULER",
    "MAX_OBSTACLES",
    "MAX_STARTS",
    "NAME_PATTERN",
    "START",
    "TOOL",
    "TOP",
    "as_scenario",
    "load_scenario",
    "scenario_from_dict",
]

# (IK_CHOICES, NAME_PATTERN, MAX_OBSTACLES, MAX_STARTS: apf_mj.scenario's, which a Scenario
# made in code is checked by too; MAX_EULER: apf_mj.pose's, Pose.from_euler_zyx's bound)
_POSITION = (-MAX_COORDINATE, MAX_COORDINATE)

#: The top level of a scenario file.
TOP = Table(
    "the top level",
    (
        Key(
            "name",
            "str",
            REQUIRED,
            expected="a non-empty string",
            missing="a string naming the scenario (it is missing)",
            rules=NAME_RULES,  # Scenario.name's too
            doc="names the output files (videos/NAME.mp4)",
        ),
        Key("description", "str", "", doc="one line for the reader"),
        Key(
            "robot",
            "any",
            "ur5",
            rules=(
                (
                    lambda v: isinstance(v, dict) or v in robot_names(),
                    f"one of {robot_names()} (a robot of apf_mj.robots), or a table "
                    "{ urdf = FILE, base_link, tip_link } or { mjcf = FILE, base_body, "
                    "tip_body or tip_site }",
                ),
            ),
            doc="a registered arm's name, or an arm read from its URDF or MJCF file",
        ),
        Key("tool", "table", doc="[tool]: a capsule on the flange"),
        Key("start", "table", REQUIRED, missing="a table (it is missing)"),
        Key("goal", "table", doc="[goal]: a pose or joint angles (or [goal_path])"),
        Key("obstacles", "array", [], expected="an array of tables ([[obstacles]])"),
        Key("planner", "table", doc="[planner]: PlannerSettings (and its sub-tables)"),
        Key("simulation", "table", doc="[simulation]: SimulationSettings"),
        Key("goal_path", "table", doc="[goal_path]: the goal as a path in time"),
    ),
)
#: ``[tool]``: a capsule on the flange's z axis whose tip is the tool centre point.
TOOL = Table(
    "[tool]",
    tuple(
        Key(name, "number", REQUIRED, bounds=TOOL_SIZE, unit="[m]")  # MuJoCo compiles it
        for name in ("length", "radius")
    ),
)
_POSE_KEYS = (
    Key("q", doc="joint angles [rad]: numbers or expressions of pi"),
    Key("position", unit="m", doc="[x, y, z] of the flange (or the tool's tip)"),
    Key("euler_zyx", unit="rad", doc="[yaw, pitch, roll]"),
    Key("quat", doc="[w, x, y, z], normalised"),
)
#: ``[start]``: joint angles, several (``q_list``), or a pose whose IK solutions are the starts.
START = Table(
    "[start]",
    (
        *_POSE_KEYS,
        Key("q_list", doc="several joint-angle starts, one episode each"),
        Key("ik", doc='"all" (every IK solution) or a solution index'),
    ),
)
#: ``[goal]``: a pose, or joint angles turned into one.
GOAL = Table("[goal]", _POSE_KEYS)
#: ``[goal_path]``: waypoint tables, or a CSV file beside the scenario.
GOAL_PATH = Table(
    "[goal_path]",
    (
        Key("waypoints", doc="[{t, position, euler_zyx | quat}, ...]"),
        Key(
            "csv",
            "str",
            expected="the path of a CSV file (relative to the scenario file; no NUL byte)",
            rules=(
                (
                    lambda s: bool(s) and "\0" not in s,
                    "the path of a CSV file (relative to the scenario file; no NUL byte)",
                ),
            ),
        ),
    ),
)


def _read_pose(
    r: Reader, d: dict, prefix: str, *, allow_q: bool
) -> tuple[Pose | None, tuple | None]:
    """A pose table: position + (euler_zyx | quat), or q when allowed. Returns (pose, q)."""
    rot_keys = [k for k in ("euler_zyx", "quat") if k in d]
    if "q" in d and ("position" in d or rot_keys):
        r.fail(
            f"{prefix}q", "either q or position + orientation, not both (the pose is given twice)"
        )
    if len(rot_keys) == 2:
        r.fail(f"{prefix}quat", "either euler_zyx or quat, not both (orientation given twice)")
    if "q" in d:
        if not allow_q:
            r.fail(f"{prefix}q", "no joint angles here")
        return None, r.joints(d["q"], f"{prefix}q")
    if "position" not in d:
        r.fail(f"{prefix}position", "a list of 3 numbers [m] (or q, joint angles [rad])")
    if not rot_keys:
        r.fail(f"{prefix}euler_zyx", "the orientation: euler_zyx = [yaw, pitch, roll] or quat")
    position = r.vector(d["position"], f"{prefix}position", 3, bounds=_POSITION, unit=" m")
    if rot_keys[0] == "euler_zyx":
        e = r.vector(
            d["euler_zyx"], f"{prefix}euler_zyx", 3, angle=True, bounds=(-MAX_EULER, MAX_EULER)
        )
        return Pose.from_euler_zyx(position, e), None  # the conversion of poses made in code
    quat = _read_quat(r, d["quat"], f"{prefix}quat")
    return (
        Pose(
            cast("tuple[float, float, float]", position),
            cast("tuple[float, float, float, float]", tuple(float(x) for x in quat)),
        ),
        None,
    )


def _read_quat(r: Reader, value: Any, key: str) -> np.ndarray:
    """A quaternion (w, x, y, z), normalised (scaled first: |(1e308, 1e308, 0, 0)| overflows)."""
    qv = np.array(r.vector(value, key, 4))
    big = float(np.abs(qv).max())
    if not big > 0.0:
        r.fail(key, "a non-zero quaternion (w, x, y, z)", value)
    qv = qv / big
    return qv / float(np.linalg.norm(qv))


def _read_param(r: Reader, p: Param, value: Any, key: str) -> Any:
    """One obstacle parameter's value, read and bounded as its kind of value says (the bounds of
    :mod:`apf_mj.obstacles.base`: MAX_COORDINATE, [MIN_SIZE, MAX_SIZE], MAX_ANGLE)."""
    lim = p.limits
    if p.kind == "int":
        assert lim is not None  # Param requires bounds for an int
        lo, hi = lim
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            r.fail(key, f"a whole number in [{lo:g}, {hi:g}]", value)
        return value
    angle = p.kind == "angles"
    unit = f" {p.unit}" if p.unit else ""
    positive = p.kind == "size"
    if p.size == 1:
        return r.number(value, key, angle=angle, positive=positive, bounds=lim, unit=unit)
    if not isinstance(value, list) or len(value) != p.size:
        r.fail(key, f"a list of {p.size} numbers" + (f" [{p.unit}]" if p.unit else ""), value)
    return tuple(
        r.number(v, f"{key}[{i}]", angle=angle, positive=positive, bounds=lim, unit=unit)
        for i, v in enumerate(value)
    )


def _obstacle_path(r: Reader, d: dict, key: str, cls) -> tuple[dict, Path3 | None]:
    """An obstacle's ``path`` (waypoints ``{t, center}``, with ``quat`` or ``euler_zyx`` for a
    kind that has an orientation), read, and the table with its ``center`` where it starts."""
    if "path" not in d:
        return d, None
    if "center" in d:
        r.fail(f"{key}.center", "either center or path, not both (the path places it)")
    d = dict(d)
    oriented = any(p.name == "quat" for p in cls.PARAMS)
    path = Path3.from_waypoints(
        d.pop("path"), f"{key}.path", r.path, orientation=oriented, position_key="center"
    )
    d["center"] = path.positions[0].tolist()  # where the path starts
    return d, path


def _obstacle_params(r: Reader, d: dict, key: str, cls) -> dict[str, Any]:
    """The kind's parameters (its ``PARAMS``, declared in its file) read from the table ``d``."""
    r.check_keys(
        d, {"type", "name", *(p.name for p in cls.PARAMS)}, f"{key}.", f"a {cls.KIND} obstacle"
    )
    names = [q.name for q in cls.PARAMS]
    kwargs: dict[str, Any] = {}
    for i, p in enumerate(cls.PARAMS):
        if p.name not in d:
            if p.required:
                r.fail(f"{key}.{p.name}", f"a value for the {cls.KIND} (it is missing)")
            kwargs[p.name] = p.default
            continue
        for other in p.excludes:
            if other in d and names.index(other) < i:
                r.fail(f"{key}.{p.name}", f"either {other} or {p.name}, not both (given twice)")
        kwargs[p.name] = _read_param(r, p, d[p.name], f"{key}.{p.name}")
    return kwargs


def _read_obstacle(r: Reader, d: Any, key: str) -> tuple[Obstacle, Path3 | None]:
    """One ``[[obstacles]]`` table: its ``type`` names a registered kind
    (:data:`apf_mj.obstacles.KINDS`), whose ``PARAMS`` say every other key, and an optional
    ``path``: the obstacle then moves along it (:mod:`apf_mj.motion`)."""
    if not isinstance(d, dict):
        r.fail(key, "a table (use [[obstacles]])", d)
    kind = d.get("type")
    if not isinstance(kind, str) or kind not in KINDS:
        r.fail(f"{key}.type", f"one of {sorted(KINDS)}", kind)
    cls = KINDS[kind]
    d, path = _obstacle_path(r, d, key, cls)
    kwargs = _obstacle_params(r, d, key, cls)
    try:
        obstacle = cls(**kwargs)
        if path is not None:  # every waypoint must give a valid obstacle of this kind
            for t in path.times:
                obstacle_at(obstacle, path, float(t))
        return obstacle, path
    except ValueError as exc:
        # The obstacle classes name the field ("Gantry.axis must be ..."): name the key too.
        m = re.match(rf"{cls.__name__}\.(\w+) ", str(exc))
        field_key = f"{key}.{m.group(1)}" if m and m.group(1) in kwargs else key
        r.fail(field_key, f"a valid {kind} ({exc})")


def _read_obstacles(r: Reader, listed: list) -> tuple[tuple, tuple]:
    """Every ``[[obstacles]]`` table: (obstacles, their paths, or () when none moves)."""
    if len(listed) > MAX_OBSTACLES:
        r.fail("obstacles", f"at most {MAX_OBSTACLES} obstacles", f"{len(listed)} of them")
    read = [_read_obstacle(r, o, f"obstacles[{i}]") for i, o in enumerate(listed)]
    paths = tuple(p for _, p in read) if any(p is not None for _, p in read) else ()
    return tuple(o for o, _ in read), paths


#: ``robot = { urdf = ... }``: an arm from its URDF.
ROBOT_URDF = Table(
    "robot (a URDF)",
    (
        Key("urdf", "str", REQUIRED, expected="the URDF file (relative to this file)"),
        Key("base_link", "str", REQUIRED, expected="the name of the chain's base link"),
        Key("tip_link", "str", REQUIRED, expected="the name of the chain's tip link (the flange)"),
        Key("srdf", "str", "", expected="an SRDF file (its disable_collisions, group states)"),
        Key("package_path", "array", [], expected="folders where package:// URIs are found"),
        Key("name", "str", "", expected="the robot's name (default: the file's)"),
    ),
)
#: ``robot = { mjcf = ... }``: an arm from its MJCF.
ROBOT_MJCF = Table(
    "robot (an MJCF)",
    (
        Key("mjcf", "str", REQUIRED, expected="the MJCF file (relative to this file)"),
        Key("base_body", "str", REQUIRED, expected="the name of the chain's base body"),
        Key("tip_body", "str", "", expected="the name of the chain's tip body (the flange)"),
        Key("tip_site", "str", "", expected="a site that is the flange (instead of tip_body)"),
        Key("name", "str", "", expected="the robot's name (default: the model's)"),
    ),
)


def read_robot(r: Reader, value: Any, path: str | Path | None) -> tuple[str, RobotSource | None]:
    """A scenario's ``robot``: (the name, None) for a registered arm; (its name, its
    :class:`~apf_mj.robots.RobotSource`) for one read from a file, which is read here, so a
    bad file is an error of this scenario (the key ``robot``, the file's own message)."""
    if isinstance(value, str):
        return value, None
    folder = Path(path).resolve().parent if path is not None else Path.cwd()

    def file(key: str, name: str) -> str:
        target = Path(os.path.expanduser(name))
        target = target if target.is_absolute() else folder / target
        if not target.is_file():
            r.fail(f"robot.{key}", f"an existing file (there is none at {target})", name)
        return str(target.resolve())

    if "urdf" in value:
        v = read_table(r, value, ROBOT_URDF, "robot.")
        for k, p in enumerate(v["package_path"]):
            if not isinstance(p, str):
                r.fail(f"robot.package_path[{k}]", "a folder name (a string)", p)
        source = RobotSource(
            "urdf",
            file("urdf", v["urdf"]),
            v["base_link"],
            v["tip_link"],
            srdf=file("srdf", v["srdf"]) if v["srdf"] else "",
            package_path=tuple(str(folder / os.path.expanduser(p)) for p in v["package_path"]),
            name=v["name"],
        )
    elif "mjcf" in value:
        v = read_table(r, value, ROBOT_MJCF, "robot.")
        if bool(v["tip_body"]) == bool(v["tip_site"]):
            r.fail("robot.tip_body", "tip_body or tip_site (one of them)")
        source = RobotSource(
            "mjcf",
            file("mjcf", v["mjcf"]),
            v["base_body"],
            v["tip_body"],
            tip_site=v["tip_site"],
            name=v["name"],
        )
    else:
        r.fail("robot", "a table with a urdf or an mjcf key", sorted(value))
    try:
        robot = load_robot(source)
    except RobotFileError as exc:
        r.fail("robot", f"a robot file apf-mj can read ({exc})")
    if robot.name in robot_names():
        r.fail("robot.name", f"a name other than the registered arms' {robot_names()}", robot.name)
    return robot.name, source


def _read_tool(r: Reader, d: dict | None) -> Tool | None:
    if d is None:
        return None
    v = read_table(r, d, TOOL, "tool.")
    return Tool(v["length"], v["radius"])


def _read_q_list(r: Reader, d: dict) -> tuple[tuple[float, ...], ...]:
    if set(d) != {"q_list"}:
        r.fail("start.q_list", "q_list alone (the start is given twice)")
    v = d["q_list"]
    if not isinstance(v, list) or not v:
        r.fail("start.q_list", "a non-empty list of joint configurations", v)
    if len(v) > MAX_STARTS:
        r.fail("start.q_list", f"at most {MAX_STARTS} joint configurations", f"{len(v)} of them")
    return tuple(r.joints(x, f"start.q_list[{i}]") for i, x in enumerate(v))


def _check_ik(r: Reader, pose: Pose, ik: Any, arm: Robot) -> None:
    """A start pose's ``ik``: "all" or an index below its number of IK solutions (>= 1)."""
    why = ik_fault(ik)  # Start.ik's rule too
    if why is not None:
        r.fail("start.ik", why, ik)
    from ..robots.ik import ik_all

    n_sols = len(ik_all(pose.matrix(), arm))
    if n_sols == 0:
        r.fail(
            "start.position",
            "a start pose the arm can reach (it has no inverse-kinematics solution)",
            list(pose.position),
        )
    if isinstance(ik, int) and ik >= n_sols:
        r.fail("start.ik", f'"all" or an index below {n_sols} (the IK solutions)', ik)


def _read_start(r: Reader, d: dict, arm: Robot) -> Start:
    read_table(r, d, START, "start.")
    if "q_list" in d:
        return Start(q_list=_read_q_list(r, d))
    pose, q = _read_pose(r, d, "start.", allow_q=True)
    ik = d.get("ik")
    if q is not None and ik is not None:
        # q + ik: the starts are the IK solutions of q's flange pose.
        pose, q = Pose.from_matrix(arm.tcp_pose(q)), None
    if pose is not None:
        _check_ik(r, pose, ik, arm)
    return Start(q=q, pose=pose, ik=ik)


def _read_goal_path(r: Reader, d: dict | None, path) -> Path3 | None:
    """``[goal_path]``: ``waypoints = [{t, position, euler_zyx | quat}, ...]`` or ``csv = "FILE"``
    (columns t, x, y, z and qw, qx, qy, qz or yaw, pitch, roll; relative to the scenario file)."""
    if d is None:
        return None
    v = read_table(r, d, GOAL_PATH, "goal_path.")
    if ("waypoints" in d) == ("csv" in d):
        r.fail("goal_path.waypoints", "either waypoints or csv (exactly one of them)")
    if "waypoints" in d:
        return Path3.from_waypoints(d["waypoints"], "goal_path.waypoints", r.path)
    folder = Path(path).parent if path is not None else Path.cwd()
    return Path3.from_csv(folder / v["csv"], "goal_path.csv", owner=r.path)


def _read_goal(
    r: Reader, d: dict | None, goal_path: Path3 | None, arm: Robot
) -> tuple[Pose, tuple | None]:
    """The goal pose (and its joint angles when ``[goal]`` gives ``q``), or the goal path's end."""
    if goal_path is not None:
        if d is not None:
            r.fail("goal", "either [goal] or [goal_path], not both (the goal is given twice)")
        return goal_path.pose(goal_path.duration), None
    if d is None:
        r.fail("goal", "a table (it is missing)")
    read_table(r, d, GOAL, "goal.")
    goal, q = _read_pose(r, d, "goal.", allow_q=True)
    return (goal if goal is not None else Pose.from_matrix(arm.tcp_pose(q))), q


def _check_budget(r: Reader, planner: PlannerSettings, simulation: SimulationSettings, paths):
    """An episode within its budget, and long enough for the paths to end."""
    fault = episode_budget_fault(planner, simulation)
    if fault is None:
        duration = max((p.duration for p in paths if p is not None), default=0.0)
        fault = motion_budget_fault(duration, planner, simulation)
    if fault is not None:
        r.fail(*fault)


def scenario_from_dict(data: dict, path: str | Path | None = None) -> Scenario:
    """Validate a scenario given as a dict (the parsed TOML) and build it."""
    r = Reader(path)
    top = read_table(r, data, TOP)
    tool = _read_tool(r, top["tool"])
    robot_name, robot_source = read_robot(r, top["robot"], path)
    try:
        base_arm = load_robot(robot_source) if robot_source else get_robot(robot_name)
    except RobotFileError as exc:  # a packaged arm whose package is missing
        r.fail("robot", f"a robot apf-mj can load ({exc})", robot_name)
    arm = r.robot = base_arm.with_tool(tool)
    start = _read_start(r, top["start"], arm)
    goal_path = _read_goal_path(r, top["goal_path"], path)
    goal, goal_q = _read_goal(r, top["goal"], goal_path, arm)
    obstacles, obstacle_paths = _read_obstacles(r, top["obstacles"])
    planner = read_planner(r, top["planner"])
    simulation = read_simulation(r, top["simulation"])
    _check_budget(r, planner, simulation, [goal_path, *obstacle_paths])
    return Scenario(
        name=top["name"],
        start=start,
        goal=goal,
        obstacles=obstacles,
        planner=planner,
        simulation=simulation,
        description=top["description"],
        robot=robot_name,
        robot_source=robot_source,
        goal_q=goal_q,
        path=None if path is None else str(path),
        tool=tool,
        goal_path=goal_path,
        obstacle_paths=obstacle_paths,
    )


def load_scenario(path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Read and validate a scenario file. A bare name (``paper_gantry``) looks in ``scenarios/``.

    ``overrides`` sets dotted keys before validation, e.g. ``{"planner.k_rep": 0.01}``; numpy
    scalars and arrays count as Python's numbers and lists (:func:`apf_mj.checks.overrides`).
    An error about an override names it, not the file (:class:`~apf_mj.errors.OverrideError`:
    ``override 'planner.k_rpe': unknown key in [planner]; did you mean 'k_rep'?``); a name that is
    not shipped gets the nearest shipped names, a sweep file the command that runs it
    (:class:`~apf_mj.errors.InputFileError`).
    """
    overrides = check_overrides(overrides)
    p = resolve_path(path, kind="scenario")

    def build(data: dict, where: Path) -> Scenario:
        found = "sweep set" if "parts" in data else "sweep" if "base" in data else None
        if found is not None:  # `apf-mj run sweep_gantry`: say which command takes it
            raise kind_error(path, found, "scenario")
        return scenario_from_dict(data, where)

    return read_with_overrides(p, overrides, build)


def as_scenario(value: Any, what: str = "scenario", overrides=None) -> Scenario:
    """``value`` as a Scenario: a Scenario itself, or a scenario file or shipped name
    (:func:`load_scenario`, with ``overrides``).

    Raises:
        ApfMjTypeError: neither a Scenario, nor a path (None, a number, ...).
        ApfMjValueError: overrides given with a Scenario (they apply to a file).
        ScenarioError: a file that cannot be read or used.
    """
    if isinstance(value, Scenario):
        if overrides:
            raise ApfMjValueError(
                "overrides apply to a scenario file, not to a Scenario (apf_mj.with_settings "
                f"changes a Scenario's settings), got {shown(overrides)}"
            )
        return value
    if isinstance(value, (str, os.PathLike)):
        return load_scenario(value if isinstance(value, str) else Path(value), overrides)
    fail(what, "a Scenario, or a scenario file or shipped scenario name", value, ApfMjTypeError)
