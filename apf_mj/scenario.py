"""Scenario files: TOML, read with the standard library, validated into a frozen :class:`Scenario`.

A scenario names the robot, the start (joint angles, or a flange pose with ``ik``), the goal (a
flange pose, or joint angles turned into one), the obstacles and the planner settings. Angles may
be numbers or short expressions of ``pi`` (``"-pi/1.7"``, ``"4*pi/3"``), as the paper writes them.
See ``README.md`` ("Scenario files") for every key.

Every bad input raises :class:`~apf_mj.errors.ScenarioError` naming the file, the key and what was
expected; the command line prints that one line and exits with code 2. Values are bounded so that
whatever loads also runs (``apf-mj check`` rejects what ``apf-mj run`` could not use):

* ``name``: a plain file name (it names output files): letters, digits, ``_ . -``, at most
  100 characters, starting with a letter or digit, no ``..``;
* ``robot``: a name in :data:`apf_mj.robots.ROBOTS` ("ur3", "ur5", "ur10", ...; default "ur5");
* ``[tool]``: ``length`` and ``radius`` in [1e-4, 2] m, a capsule on the flange's z axis whose tip
  is the tool centre point: every pose (start, goal, ``goal.q``'s) is then the TCP's;
* joint angles (``start.q``, ``start.q_list``, ``goal.q``): one per joint of that robot, each
  within its range (:attr:`apf_mj.robots.Robot.joint_ranges`); at most :data:`MAX_STARTS` starts;
* positions and obstacle centres within +-100 m per coordinate; radii, lengths, box sizes and the
  gantry wall in [1e-4, 100] m; ``segments`` in [3, 256]; euler angles within +-4 pi; at most
  :data:`MAX_OBSTACLES` obstacles; a start pose must have an IK solution (and ``ik`` index one);
* angle expressions at most :data:`MAX_EXPRESSION_LENGTH` characters, nested at most
  :data:`MAX_EXPRESSION_DEPTH` deep, with a finite real value;
* the planner and simulation settings within :mod:`apf_mj.settings`' bounds, and an episode
  within its budget of physics steps and simulated time
  (:func:`apf_mj.settings.episode_budget_fault`).
"""

from __future__ import annotations

import ast
import math
import operator
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Literal, NoReturn, cast, overload

import numpy as np

from .checks import joint_range_fault
from .checks import overrides as check_overrides
from .errors import ScenarioError
from .obstacles import KINDS, Obstacle, Param
from .obstacles.base import MAX_COORDINATE
from .paths import Path3
from .pose import Pose
from .robots import ROBOTS, UR5, Robot, Tool, get_robot
from .robots.base import TOOL_SIZE
from .rotations import euler_zyx_to_matrix, matrix_to_quat
from .settings import (
    PlannerSettings,
    SimulationSettings,
    episode_budget_fault,
    motion_budget_fault,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "MAX_EXPRESSION_DEPTH",
    "MAX_EXPRESSION_LENGTH",
    "MAX_FILE_SIZE",
    "MAX_NESTING",
    "MAX_OBSTACLES",
    "MAX_STARTS",
    "NAME_PATTERN",
    "SCENARIO_DIR",
    "Pose",
    "Reader",
    "Scenario",
    "Start",
    "apply_overrides",
    "load_scenario",
    "nesting_depth",
    "parse_angle",
    "read_toml",
    "resolve_path",
    "scenario_from_dict",
]

#: The shipped scenarios and sweeps: a checkout's scenarios/, or the installed package's copy.
from .resources import SCENARIO_DIR

IK_CHOICES = ("all",)
#: A scenario name is used as a file name (``videos/NAME.mp4``): a plain one, no folders.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}")
#: Longest angle expression [characters] and deepest nesting of its operators.
MAX_EXPRESSION_LENGTH = 200
MAX_EXPRESSION_DEPTH = 32
#: Most obstacles in a scenario, and most start configurations in a q_list.
MAX_OBSTACLES = 100
MAX_STARTS = 1000
#: Largest |euler angle| [rad] of a pose: two turns either way.
MAX_EULER = 4 * math.pi


@dataclass(frozen=True)
class Start:
    """The start: joint angles q [rad], or a flange pose whose IK solutions are the starts."""

    q: tuple[float, ...] | None = None
    q_list: tuple[tuple[float, ...], ...] | None = None  # several joint-angle starts
    pose: Pose | None = None
    ik: str | int | None = None  # "all": one episode per IK solution; an int: that solution


@dataclass(frozen=True)
class Scenario:
    """One planning problem, as read from a scenario file (see the module docstring)."""

    name: str
    start: Start
    goal: Pose
    obstacles: tuple[Obstacle, ...] = ()
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    simulation: SimulationSettings = field(default_factory=SimulationSettings)
    description: str = ""
    robot: str = "ur5"
    goal_q: tuple[float, ...] | None = None  # when the goal was given as joint angles
    path: str | None = None
    tool: Tool | None = None  # a tool on the flange ([tool]); the goal then applies to its tip
    #: The goal as a path in time (``[goal_path]``); :attr:`goal` is then its last pose.
    goal_path: Path3 | None = field(default=None, compare=False)
    #: Per obstacle, its path in time (an obstacle's ``path``) or None (it stands still).
    obstacle_paths: tuple[Path3 | None, ...] = field(default=(), compare=False)

    @property
    def moving(self) -> bool:
        """Whether the goal or an obstacle moves (a ``[goal_path]`` or an obstacle ``path``)."""
        return self.goal_path is not None or any(p is not None for p in self.obstacle_paths)

    @property
    def motion_duration(self) -> float:
        """When the last path ends [s] (0: nothing moves): an episode is not over before."""
        paths = [self.goal_path, *self.obstacle_paths]
        return max((p.duration for p in paths if p is not None), default=0.0)

    @property
    def robot_description(self) -> Robot:
        """The :class:`~apf_mj.robots.Robot` that :attr:`robot` names, with :attr:`tool`."""
        return get_robot(self.robot).with_tool(self.tool)

    def with_start_q(self, q) -> Scenario:
        """A copy whose start is the joint configuration q [rad]."""
        return replace(self, start=Start(q=tuple(float(x) for x in q)))

    def start_configurations(self) -> np.ndarray:
        """Every start joint configuration of this scenario, shape (k, njoints) [rad].

        One row for a ``q`` start; one per IK solution for a pose start with ``ik = "all"``.
        """
        if self.start.q is not None:
            return np.array([self.start.q])
        if self.start.q_list is not None:
            return np.array(self.start.q_list)
        from .robots.ik import ik_solutions

        assert self.start.pose is not None  # a Start has q, q_list or a pose
        sols = ik_solutions(self.start.pose.matrix(), self.robot_description)
        if isinstance(self.start.ik, int):
            if not 0 <= self.start.ik < len(sols):
                raise ScenarioError(
                    self.path,
                    "start.ik",
                    f"an index below {len(sols)} (IK solutions)",
                    self.start.ik,
                )
            return sols[self.start.ik : self.start.ik + 1]
        return sols


# ---------------------------------------------------------------------------------------------
# Angle expressions
_OPS: dict[type, Callable[..., Any]] = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: operator.pow,
    ast.USub: operator.neg,
    ast.UAdd: operator.pos,
}


def parse_angle(text: str) -> float:
    """Evaluate a number or an arithmetic expression of ``pi`` ("-pi/1.7", "4*pi/3") [rad].

    At most :data:`MAX_EXPRESSION_LENGTH` characters and :data:`MAX_EXPRESSION_DEPTH` nested
    operators; the value (and every intermediate one) must be a finite real number.

    Raises:
        ValueError: anything else, with a one-line message.
    """
    if not isinstance(text, str):
        raise ValueError(f"expected a string, got {type(text).__name__}")
    text = text.strip()
    shown = text if len(text) <= 40 else text[:37] + "..."
    if len(text) > MAX_EXPRESSION_LENGTH:
        raise ValueError(
            f"an expression of at most {MAX_EXPRESSION_LENGTH} characters, got {len(text)}: "
            f"{shown!r}"
        )

    def real(x) -> float:
        if not isinstance(x, float) or not math.isfinite(x):  # (-1)**0.5 is complex
            raise ValueError(shown)
        return x

    def ev(node, depth: int) -> float:
        if depth > MAX_EXPRESSION_DEPTH:
            raise ValueError(shown)
        if isinstance(node, ast.Expression):
            return ev(node.body, depth)
        if isinstance(node, ast.Constant) and type(node.value) in (int, float):
            return real(float(cast("int | float", node.value)))
        if isinstance(node, ast.Name) and node.id == "pi":
            return math.pi
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            a, b = ev(node.left, depth + 1), ev(node.right, depth + 1)
            return real(_OPS[type(node.op)](a, b))
        if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
            return real(_OPS[type(node.op)](ev(node.operand, depth + 1)))
        raise ValueError(shown)

    try:
        return ev(ast.parse(text, mode="eval"), 0)
    except (
        SyntaxError,
        ValueError,
        ZeroDivisionError,
        TypeError,
        OverflowError,
        RecursionError,
        MemoryError,
    ):
        raise ValueError(
            f"cannot read {shown!r} as a finite number or an expression of pi (operators "
            f"+ - * / **, at most {MAX_EXPRESSION_DEPTH} deep)"
        ) from None


# ---------------------------------------------------------------------------------------------
class Reader:
    """Typed look-ups into a TOML table that raise ScenarioError with the full key.

    ``robot`` is the robot whose joints :meth:`joints` checks (set it once the file names one).
    """

    def __init__(self, path: str | Path | None, robot: Robot = UR5):
        self.path = None if path is None else str(path)
        self.robot = robot

    def fail(self, key: str, expected: str, got: Any = None) -> NoReturn:
        raise ScenarioError(self.path, key, expected, got)

    @overload
    def table(self, d: dict, key: str, prefix: str, *, required: Literal[True] = True) -> dict: ...

    @overload
    def table(self, d: dict, key: str, prefix: str, *, required: bool) -> dict | None: ...

    def table(self, d: dict, key: str, prefix: str, *, required: bool = True) -> dict | None:
        full = f"{prefix}{key}"
        if key not in d:
            if required:
                self.fail(full, "a table (it is missing)")
            return None
        if not isinstance(d[key], dict):
            self.fail(full, "a table", d[key])
        return d[key]

    def check_keys(self, d: dict, allowed, prefix: str, where: str):
        for k in d:
            if k not in allowed:
                self.fail(f"{prefix}{k}", f"one of {sorted(allowed)} in {where} (unknown key)")

    def number(
        self,
        value: Any,
        key: str,
        *,
        angle: bool = False,
        positive: bool = False,
        bounds: tuple[float, float] | None = None,
        unit: str = "",
    ) -> float:
        """A finite float; with ``bounds`` (lo, hi), within them (both included)."""
        if isinstance(value, bool):
            self.fail(key, "a number", value)
        if angle and isinstance(value, str):
            try:
                value = parse_angle(value)
            except ValueError as exc:
                self.fail(key, f"a number ({exc})")
        if not isinstance(value, (int, float)):
            self.fail(key, "a number" + (" or an expression of pi" if angle else ""), value)
        try:
            value = float(value)
        except OverflowError:  # a TOML integer cannot overflow, but one built in code can
            self.fail(key, "a finite number", value)
        if not math.isfinite(value):
            self.fail(key, "a finite number", value)
        if positive and value <= 0:
            self.fail(key, "a number > 0", value)
        if bounds is not None and not bounds[0] <= value <= bounds[1]:
            self.fail(key, f"a number in [{bounds[0]:g}, {bounds[1]:g}]{unit}", value)
        return value

    def vector(
        self,
        value: Any,
        key: str,
        n: int,
        *,
        angle: bool = False,
        bounds: tuple[float, float] | None = None,
        unit: str = "",
    ) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != n:
            self.fail(key, f"a list of {n} numbers", value)
        return tuple(
            self.number(v, f"{key}[{i}]", angle=angle, bounds=bounds, unit=unit)
            for i, v in enumerate(value)
        )

    def joints(self, value: Any, key: str, robot: Robot | None = None) -> tuple[float, ...]:
        """One angle [rad] per joint of ``robot`` (default :attr:`robot`), each within its
        joint's range (:attr:`Robot.joint_ranges`)."""
        robot = robot or self.robot
        q = self.vector(value, key, robot.njoints, angle=True)
        fault = joint_range_fault(robot, q)  # the rule of joints given in code too
        if fault is not None:
            self.fail(f"{key}[{fault[0]}]", fault[1], q[fault[0]])
        return q


_POSITION = (-MAX_COORDINATE, MAX_COORDINATE)


def _read_pose(
    r: Reader, d: dict, prefix: str, *, allow_q: bool
) -> tuple[Pose | None, tuple | None]:
    """A pose table: position + (euler_zyx | quat), or q when allowed. Returns (pose, q)."""
    has_q = "q" in d
    has_pos = "position" in d
    rot_keys = [k for k in ("euler_zyx", "quat") if k in d]
    if has_q and (has_pos or rot_keys):
        r.fail(
            f"{prefix}q", "either q or position + orientation, not both (the pose is given twice)"
        )
    if len(rot_keys) == 2:
        r.fail(f"{prefix}quat", "either euler_zyx or quat, not both (orientation given twice)")
    if has_q:
        if not allow_q:
            r.fail(f"{prefix}q", "no joint angles here")
        return None, r.joints(d["q"], f"{prefix}q")
    if not has_pos:
        r.fail(f"{prefix}position", "a list of 3 numbers [m] (or q, joint angles [rad])")
    if not rot_keys:
        r.fail(f"{prefix}euler_zyx", "the orientation: euler_zyx = [yaw, pitch, roll] or quat")
    position = r.vector(d["position"], f"{prefix}position", 3, bounds=_POSITION, unit=" m")
    if rot_keys[0] == "euler_zyx":
        e = r.vector(
            d["euler_zyx"], f"{prefix}euler_zyx", 3, angle=True, bounds=(-MAX_EULER, MAX_EULER)
        )
        quat = matrix_to_quat(euler_zyx_to_matrix(*e))
    else:
        qv = np.array(r.vector(d["quat"], f"{prefix}quat", 4))
        big = float(np.abs(qv).max())  # scale first: |(1e308, 1e308, 0, 0)| overflows
        if not big > 0.0:
            r.fail(f"{prefix}quat", "a non-zero quaternion (w, x, y, z)", d["quat"])
        qv = qv / big
        quat = qv / float(np.linalg.norm(qv))
    return (
        Pose(
            cast("tuple[float, float, float]", position),
            cast("tuple[float, float, float, float]", tuple(float(x) for x in quat)),
        ),
        None,
    )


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


def _read_obstacle(r: Reader, d: Any, key: str) -> tuple[Obstacle, Path3 | None]:
    """One ``[[obstacles]]`` table: its ``type`` names a registered kind
    (:data:`apf_mj.obstacles.KINDS`), whose ``PARAMS`` say every other key, and an optional
    ``path`` (waypoints ``{t, center}``, with ``quat`` or ``euler_zyx`` for a kind that has an
    orientation): the obstacle then moves along it (:mod:`apf_mj.motion`)."""
    if not isinstance(d, dict):
        r.fail(key, "a table (use [[obstacles]])", d)
    kind = d.get("type")
    if not isinstance(kind, str) or kind not in KINDS:
        r.fail(f"{key}.type", f"one of {sorted(KINDS)}", kind)
    cls = KINDS[kind]
    path = None
    if "path" in d:
        if "center" in d:
            r.fail(f"{key}.center", "either center or path, not both (the path places it)")
        d = dict(d)
        oriented = any(p.name == "quat" for p in cls.PARAMS)
        path = Path3.from_waypoints(
            d.pop("path"), f"{key}.path", r.path, orientation=oriented, position_key="center"
        )
        d["center"] = path.positions[0].tolist()  # where the path starts
    allowed = {"type", "name", *(p.name for p in cls.PARAMS)}
    r.check_keys(d, allowed, f"{key}.", f"a {kind} obstacle")
    kwargs: dict[str, Any] = {}
    for p in cls.PARAMS:
        if p.name not in d:
            if p.required:
                r.fail(f"{key}.{p.name}", f"a value for the {kind} (it is missing)")
            kwargs[p.name] = p.default
            continue
        for other in p.excludes:
            if other in d and [q.name for q in cls.PARAMS].index(other) < cls.PARAMS.index(p):
                r.fail(
                    f"{key}.{p.name}",
                    f"either {other} or {p.name}, not both (given twice)",
                )
        kwargs[p.name] = _read_param(r, p, d[p.name], f"{key}.{p.name}")
    try:
        obstacle = cls(**kwargs)
        if path is not None:  # every waypoint must give a valid obstacle of this kind
            from .motion import obstacle_at

            for t in path.times:
                obstacle_at(obstacle, path, float(t))
        return obstacle, path
    except ValueError as exc:
        # The obstacle classes name the field ("Gantry.axis must be ..."): name the key too.
        m = re.match(rf"{cls.__name__}\.(\w+) ", str(exc))
        field_key = f"{key}.{m.group(1)}" if m and m.group(1) in kwargs else key
        r.fail(field_key, f"a valid {kind} ({exc})")


def _read_settings(r: Reader, d: dict | None, cls, key: str):
    if d is None:
        return cls()
    names = {f.name for f in fields(cls)}
    r.check_keys(d, names, f"{key}.", f"[{key}]")
    kwargs = {}
    defaults = cls()
    for k, v in d.items():
        default = getattr(defaults, k)
        # Let TOML integers stand for floats; everything else must match the default's type.
        if isinstance(default, float) and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        if type(v) is not type(default):
            r.fail(f"{key}.{k}", f"a {type(default).__name__} (default {default!r})", v)
        kwargs[k] = v
    try:
        return cls(**kwargs)
    except ValueError as exc:
        name, _, msg = str(exc).partition(":")
        msg = msg.strip().removeprefix("expected ")
        msg = msg.split(", got ")[0]
        r.fail(f"{key}.{name}", msg, kwargs.get(name))


def scenario_from_dict(data: dict, path: str | Path | None = None) -> Scenario:
    """Validate a scenario given as a dict (the parsed TOML) and build it."""
    r = Reader(path)
    top = {
        "name",
        "description",
        "robot",
        "tool",
        "start",
        "goal",
        "obstacles",
        "planner",
        "simulation",
        "goal_path",
    }
    r.check_keys(data, top, "", "the top level")
    if "name" not in data:
        r.fail("name", "a string naming the scenario (it is missing)")
    if not isinstance(data["name"], str) or not data["name"].strip():
        r.fail("name", "a non-empty string", data["name"])
    if not NAME_PATTERN.fullmatch(data["name"]) or ".." in data["name"]:
        r.fail(
            "name",
            "a plain file name (it names output files): letters, digits, '_', '.', '-', at most "
            "100 characters, starting with a letter or digit, no '..'",
            data["name"],
        )
    description = data.get("description", "")
    if not isinstance(description, str):
        r.fail("description", "a string", description)
    robot = data.get("robot", "ur5")
    if not isinstance(robot, str) or robot not in ROBOTS:
        r.fail("robot", f"one of {list(ROBOTS)} (a robot of apf_mj.robots)", robot)
    tool = None
    tool_d = r.table(data, "tool", "", required=False)
    if tool_d is not None:
        r.check_keys(tool_d, {"length", "radius"}, "tool.", "[tool]")
        lo, hi = TOOL_SIZE  # [0.1 mm, 2 m]: MuJoCo compiles the tool's capsule
        for key in ("length", "radius"):
            if key not in tool_d:
                r.fail(f"tool.{key}", f"a number in [{lo:g}, {hi:g}] [m] (it is missing)")
            v = tool_d[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
                r.fail(f"tool.{key}", f"a number in [{lo:g}, {hi:g}] [m]", v)
        tool = Tool(float(tool_d["length"]), float(tool_d["radius"]))
    arm = r.robot = ROBOTS[robot].with_tool(tool)

    start_d = r.table(data, "start", "")
    r.check_keys(
        start_d, {"q", "q_list", "position", "euler_zyx", "quat", "ik"}, "start.", "[start]"
    )
    q_list = None
    if "q_list" in start_d:
        if set(start_d) != {"q_list"}:
            r.fail("start.q_list", "q_list alone (the start is given twice)")
        v = start_d["q_list"]
        if not isinstance(v, list) or not v:
            r.fail("start.q_list", "a non-empty list of joint configurations", v)
        if len(v) > MAX_STARTS:
            r.fail(
                "start.q_list", f"at most {MAX_STARTS} joint configurations", f"{len(v)} of them"
            )
        q_list = tuple(r.joints(x, f"start.q_list[{i}]") for i, x in enumerate(v))
        start_pose, start_q = None, None
    else:
        start_pose, start_q = _read_pose(r, start_d, "start.", allow_q=True)
    ik = start_d.get("ik")
    if start_q is not None and ik is not None:
        # q + ik: the starts are the IK solutions of q's flange pose.
        start_pose, start_q = Pose.from_matrix(arm.tcp_pose(start_q)), None
    if start_pose is not None:
        if ik is None:
            r.fail(
                "start.ik", f'"all" or a solution index (the start is a pose); one of {IK_CHOICES}'
            )
        if isinstance(ik, bool) or not (ik in IK_CHOICES or (isinstance(ik, int) and ik >= 0)):
            r.fail("start.ik", '"all" or a solution index >= 0', ik)
        from .robots.ik import ik_all

        n_sols = len(ik_all(start_pose.matrix(), arm))
        if n_sols == 0:
            r.fail(
                "start.position",
                "a start pose the arm can reach (it has no inverse-kinematics solution)",
                list(start_pose.position),
            )
        if isinstance(ik, int) and ik >= n_sols:
            r.fail("start.ik", f'"all" or an index below {n_sols} (the IK solutions)', ik)
    start = Start(q=start_q, q_list=q_list, pose=start_pose, ik=ik)

    goal_path = _read_goal_path(r, data, path)
    if goal_path is not None:
        if "goal" in data:
            r.fail("goal", "either [goal] or [goal_path], not both (the goal is given twice)")
        goal, goal_q = goal_path.pose(goal_path.duration), None
    else:
        goal_d = r.table(data, "goal", "")
        r.check_keys(goal_d, {"q", "position", "euler_zyx", "quat"}, "goal.", "[goal]")
        goal, goal_q = _read_pose(r, goal_d, "goal.", allow_q=True)
    if goal is None:
        goal = Pose.from_matrix(arm.tcp_pose(goal_q))

    obstacles_d = data.get("obstacles", [])
    if not isinstance(obstacles_d, list):
        r.fail("obstacles", "an array of tables ([[obstacles]])", obstacles_d)
    if len(obstacles_d) > MAX_OBSTACLES:
        r.fail("obstacles", f"at most {MAX_OBSTACLES} obstacles", f"{len(obstacles_d)} of them")
    read = [_read_obstacle(r, o, f"obstacles[{i}]") for i, o in enumerate(obstacles_d)]
    obstacles = tuple(o for o, _ in read)
    obstacle_paths = tuple(p for _, p in read) if any(p is not None for _, p in read) else ()

    planner = _read_settings(
        r, r.table(data, "planner", "", required=False), PlannerSettings, "planner"
    )
    simulation = _read_settings(
        r, r.table(data, "simulation", "", required=False), SimulationSettings, "simulation"
    )
    fault = episode_budget_fault(planner, simulation)
    if fault is not None:
        r.fail(*fault)
    paths = [goal_path, *obstacle_paths]
    duration = max((p.duration for p in paths if p is not None), default=0.0)
    fault = motion_budget_fault(duration, planner, simulation)
    if fault is not None:
        r.fail(*fault)
    return Scenario(
        name=data["name"],
        start=start,
        goal=goal,
        obstacles=obstacles,
        planner=planner,
        simulation=simulation,
        description=description,
        robot=robot,
        goal_q=goal_q,
        path=None if path is None else str(path),
        tool=tool,
        goal_path=goal_path,
        obstacle_paths=obstacle_paths,
    )


def _read_goal_path(r: Reader, data: dict, path) -> Path3 | None:
    """``[goal_path]``: ``waypoints = [{t, position, euler_zyx | quat}, ...]`` or ``csv = "FILE"``
    (columns t, x, y, z and qw, qx, qy, qz or yaw, pitch, roll; relative to the scenario file)."""
    d = r.table(data, "goal_path", "", required=False)
    if d is None:
        return None
    r.check_keys(d, {"waypoints", "csv"}, "goal_path.", "[goal_path]")
    if ("waypoints" in d) == ("csv" in d):
        r.fail("goal_path.waypoints", "either waypoints or csv (exactly one of them)")
    if "waypoints" in d:
        gp = Path3.from_waypoints(d["waypoints"], "goal_path.waypoints", r.path)
    else:
        if not isinstance(d["csv"], str) or not d["csv"] or "\0" in d["csv"]:
            r.fail(
                "goal_path.csv",
                "the path of a CSV file (relative to the scenario file; no NUL byte)",
                d["csv"],
            )
        folder = Path(path).parent if path is not None else Path.cwd()
        gp = Path3.from_csv(folder / d["csv"], "goal_path.csv", owner=r.path)
    return gp


#: Top-level tables that a table override replaces whole instead of merging into (a pose's
#: keys exclude one another): see :func:`apply_overrides`.
REPLACED_TABLES = frozenset({"start", "goal", "goal_path"})


def apply_overrides(data: dict, overrides: dict[str, Any] | None, path=None) -> dict:
    """A copy of ``data`` with dotted keys set (``{"planner.escape": False}``).

    A table given as a value (``{"planner": {"k_rep": 0.01}}``, ``--set planner={k_rep=0.01}``)
    is merged into the table already there, key by key and table by table, as more lines of
    that table in the file would be: the keys it does not name keep their values. The pose
    tables (:data:`REPLACED_TABLES`: ``start``, ``goal``, ``goal_path``) are the exception: their
    keys are alternatives of one another (``q`` or ``position`` + an orientation), so a table
    given for one of them is the new pose, whole (``{"goal": {"q": [...]}}`` replaces a
    ``position`` goal). Any other value replaces what was there. The document and each override
    (its key's parts and its value's nesting together) nest at most :data:`MAX_NESTING` deep.
    """
    import copy

    _nesting_fault(data, path, "(syntax)")
    for key, value in (overrides or {}).items():
        parts = key.split(".")
        if len(parts) > MAX_NESTING or len(parts) + nesting_depth(value) > MAX_NESTING:
            raise ScenarioError(
                path,
                key if len(key) <= 100 else key[:97] + "...",
                f"a key and value nested at most {MAX_NESTING} deep (tables, arrays and the "
                "key's dotted parts together)",
            )
    data = copy.deepcopy(data)
    for key, value in (overrides or {}).items():
        parts = key.split(".")
        node = data
        for i, part in enumerate(parts[:-1]):
            nxt = node.setdefault(part, {})
            if not isinstance(nxt, dict):
                raise ScenarioError(path, ".".join(parts[: i + 1]), "a table to set keys in", nxt)
            node = nxt
        if node is data and parts[-1] in REPLACED_TABLES:
            node[parts[-1]] = copy.deepcopy(value)  # a new pose, whole
        else:
            _merge(node, parts[-1], value)
    return data


def _merge(node: dict, key: str, value: Any) -> None:
    """``node[key] = value``, but a table merged into a table already there (recursively)."""
    import copy

    old = node.get(key)
    if isinstance(value, dict) and isinstance(old, dict):
        for k, v in value.items():
            _merge(old, k, v)
    else:
        node[key] = copy.deepcopy(value)


def resolve_path(path: str | Path, folder: Path = SCENARIO_DIR) -> Path:
    """``path`` itself, or a bare name (``paper_gantry``) looked up in ``folder``."""
    if "\0" in str(path):  # the OS cannot take it (Path.exists would raise ValueError)
        from .inputs import shown_path

        raise ScenarioError(shown_path(path), "(file)", "a file path without a NUL byte")
    p = Path(path)
    if not p.exists() and p.suffix == "" and (folder / f"{p.name}.toml").exists():
        p = folder / f"{p.name}.toml"
    if p.exists() and not p.is_file():  # a folder, a FIFO, /dev/zero: refused before a read
        from .inputs import read_input_bytes

        read_input_bytes(p)  # raises "a regular file, not a FIFO (named pipe)", ...
    if not p.is_file():
        known = sorted(x.stem for x in folder.glob("*.toml")) if folder.is_dir() else []
        raise ScenarioError(p, "(file)", f"an existing file; shipped scenarios and sweeps: {known}")
    return p


#: Largest scenario or sweep file [bytes] (1 MiB: the largest shipped one is a few kB; a
#: 1000-start q_list is about 60 kB).
MAX_FILE_SIZE = 1 << 20
#: Deepest nesting of tables and arrays in a scenario or sweep file, or in a ``--set`` value
#: (and its dotted key). The deepest a file needs is 5 (``obstacles[i].path[k].center[j]``);
#: 32 leaves room, and keeps ``copy.deepcopy`` and every recursive walk of the document far from
#: Python's recursion limit (one dotted key 20,000 levels deep ended in a RecursionError).
MAX_NESTING = 32


def nesting_depth(value: Any, limit: int = MAX_NESTING) -> int:
    """How deeply tables (dicts) and arrays (lists) nest in ``value`` (a scalar: 0), counted
    without recursion; the count stops once it passes ``limit``."""
    deepest = 0
    stack: list[tuple[Any, int]] = [(value, 0)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, dict):
            children: Any = node.values()
        elif isinstance(node, (list, tuple)):
            children = node
        else:
            continue
        depth += 1
        deepest = max(deepest, depth)
        if deepest > limit:
            return deepest
        stack.extend((c, depth) for c in children)
    return deepest


#: A dotted key of more than MAX_NESTING parts (bare or quoted): found in the text *before* the
#: TOML parser runs, since tomllib builds every level of such a key (one 20,000 levels deep, a
#: 40 kB file, took 1.7 GB and 7 s before the nesting check could refuse it).
_DEEP_KEY = re.compile(
    r"""(?:(?:[A-Za-z0-9_-]+|"[^"\n]*"|'[^'\n]*')[ \t]*\.[ \t]*)""" + f"{{{MAX_NESTING + 1}}}"
)


def deep_key_fault(text: str) -> bool:
    """Whether ``text`` (TOML) holds a dotted key nested deeper than :data:`MAX_NESTING`."""
    return "." in text and _DEEP_KEY.search(text) is not None


_TOO_DEEP = f"tables and arrays nested at most {MAX_NESTING} deep (they nest deeper)"


def _nesting_fault(value: Any, where: str | Path | None, key: str) -> None:
    if nesting_depth(value) > MAX_NESTING:
        raise ScenarioError(where, key, _TOO_DEEP)


def read_toml(path: str | Path) -> dict:
    """Parse a TOML file (a regular file of at most :data:`MAX_FILE_SIZE` bytes, read with
    :func:`apf_mj.inputs.read_input_bytes`, nested at most :data:`MAX_NESTING` deep); read,
    syntax and encoding errors become ScenarioError."""
    from .inputs import read_input_bytes

    p = Path(path)
    raw = read_input_bytes(p, limit=MAX_FILE_SIZE)
    try:
        text = raw.decode("utf-8")
        if deep_key_fault(text):
            raise ScenarioError(p, "(syntax)", _TOO_DEEP)
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(p, "(syntax)", f"valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise ScenarioError(p, "(file)", "a UTF-8 text file") from None
    except RecursionError:  # [[[[[[...: nested too deeply for the parser
        raise ScenarioError(p, "(syntax)", "valid TOML (nested too deeply)") from None
    except ValueError as exc:  # an integer of over 4300 digits (sys.get_int_max_str_digits)
        digits = getattr(sys, "get_int_max_str_digits", lambda: 4300)()
        why = f"integers of at most {digits} digits" if "digits" in str(exc) else _first_line(exc)
        raise ScenarioError(p, "(syntax)", f"valid TOML ({why})") from None
    _nesting_fault(data, p, "(syntax)")
    return data


def _first_line(exc: BaseException) -> str:
    lines = [x.strip() for x in str(exc).splitlines() if x.strip()]
    return lines[0] if lines else type(exc).__name__


def load_scenario(path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Read and validate a scenario file. A bare name (``paper_gantry``) looks in ``scenarios/``.

    ``overrides`` sets dotted keys before validation, e.g. ``{"planner.k_rep": 0.01}``; numpy
    scalars and arrays count as Python's numbers and lists (:func:`apf_mj.checks.overrides`).
    """
    overrides = check_overrides(overrides)
    p = resolve_path(path)
    return scenario_from_dict(apply_overrides(read_toml(p), overrides, p), p)
