"""A scenario: one planning problem, a frozen :class:`Scenario`, as a scenario file gives it.

The file (TOML) is read and validated by :mod:`apf_mj.readers.scenario`
(:func:`~apf_mj.readers.scenario.load_scenario`, importable from here as before); this module
holds the data only.

A scenario names the robot, the start (joint angles, or a flange pose with ``ik``), the goal (a
flange pose, or joint angles turned into one), the obstacles and the planner settings. Angles may
be numbers or short expressions of ``pi`` (``"-pi/1.7"``, ``"4*pi/3"``), as the paper writes them.
See :ref:`scenario-files` for every key.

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

A Scenario built or changed in code (``dataclasses.replace(sc, start=Start(q=...))``) follows the
same rules: :meth:`Scenario.validate` checks it, with the files' expectations, and
:func:`apf_mj.episode.run_episode`, :func:`apf_mj.dm_env.load` call it before they run anything.
Its errors are :class:`~apf_mj.errors.ApfMjValueError` (a ValueError) or
:class:`~apf_mj.errors.ApfMjTypeError` (a TypeError), one line naming the field:
``Scenario.start.q: expected 6 joint angles [rad] for ur5, got 5``. The checks of one part that
both paths make live here, once (:data:`NAME_RULES`, :func:`ik_fault`, :func:`check_obstacles`,
:func:`check_planner`, the bounds :data:`MAX_STARTS`, :data:`MAX_OBSTACLES`), beside the shared
rules of :mod:`apf_mj.checks` (the joint ranges) and :mod:`apf_mj.settings` (the settings'
bounds, the episode budget).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np

from .checks import check_number, fail, joint_range_fault
from .errors import ApfMjTypeError, ApfMjValueError, ScenarioError
from .obstacles import KINDS, Floor, Obstacle
from .paths import Path3
from .pose import Pose
from .resources import SCENARIO_DIR  # the shipped scenarios and sweeps
from .robots import Robot, RobotSource, Tool, get_robot, load_robot, robot_names
from .settings import (
    PlannerSettings,
    SimulationSettings,
    episode_budget_fault,
    motion_budget_fault,
)

if TYPE_CHECKING:
    from .readers.angles import MAX_EXPRESSION_DEPTH, MAX_EXPRESSION_LENGTH, parse_angle
    from .readers.documents import (
        MAX_FILE_SIZE,
        MAX_NESTING,
        REPLACED_TABLES,  # noqa: F401
        apply_overrides,
        deep_key_fault,  # noqa: F401
        nesting_depth,
        read_toml,
        resolve_path,
        tomllib,  # noqa: F401
    )
    from .readers.scenario import (
        MAX_EULER,  # noqa: F401
        load_scenario,
        scenario_from_dict,
    )
    from .readers.tables import Reader

__all__ = [
    "IK_CHOICES",
    "MAX_EXPRESSION_DEPTH",
    "MAX_EXPRESSION_LENGTH",
    "MAX_FILE_SIZE",
    "MAX_NESTING",
    "MAX_OBSTACLES",
    "MAX_STARTS",
    "NAME_PATTERN",
    "NAME_RULES",
    "PLAIN_NAME",
    "SCENARIO_DIR",
    "Pose",
    "Reader",
    "Scenario",
    "Start",
    "apply_overrides",
    "check_obstacles",
    "check_planner",
    "ik_fault",
    "load_scenario",
    "nesting_depth",
    "parse_angle",
    "read_toml",
    "resolve_path",
    "scenario_from_dict",
    "validate",
]

#: The names that the readers (:mod:`apf_mj.readers`) define, importable from here as before:
#: name -> its module. They load on first use (PEP 562), so this data module imports no reader.
_READERS = {
    **dict.fromkeys(("MAX_EXPRESSION_DEPTH", "MAX_EXPRESSION_LENGTH", "parse_angle"), "angles"),
    **dict.fromkeys(
        (
            "MAX_FILE_SIZE",
            "MAX_NESTING",
            "REPLACED_TABLES",
            "apply_overrides",
            "deep_key_fault",
            "nesting_depth",
            "read_toml",
            "resolve_path",
            "tomllib",
        ),
        "documents",
    ),
    **dict.fromkeys(("MAX_EULER", "load_scenario", "scenario_from_dict"), "scenario"),
    "Reader": "tables",
}


def __getattr__(name: str) -> Any:
    module = _READERS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(f".readers.{module}", __package__), name)


#: Most obstacles in a scenario, and most start configurations in a ``q_list`` (a file's and a
#: Scenario's made in code alike).
MAX_OBSTACLES = 100
MAX_STARTS = 1000
#: A start pose's ``ik``: one of these, or the index of one IK solution.
IK_CHOICES = ("all",)
#: A scenario name is used as a file name (``videos/NAME.mp4``): a plain one, no folders.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}")
PLAIN_NAME = (
    "a plain file name (it names output files): letters, digits, '_', '.', '-', at most "
    "100 characters, starting with a letter or digit, no '..'"
)
#: The rules of a scenario's name (a string), (test, what is expected), checked in turn: a
#: file's ``name`` key and :attr:`Scenario.name` alike.
NAME_RULES: tuple[tuple[Callable[[str], bool], str], ...] = (
    (lambda s: bool(s.strip()), "a non-empty string"),
    (lambda s: bool(NAME_PATTERN.fullmatch(s)) and ".." not in s, PLAIN_NAME),
)


def ik_fault(ik: Any) -> str | None:
    """What a start pose's ``ik`` should be when it is not "all" nor a solution index >= 0 (the
    rule of a file's ``start.ik`` and of :attr:`Start.ik`), or None."""
    if ik is None:
        return f'"all" or a solution index (the start is a pose); one of {IK_CHOICES}'
    if isinstance(ik, bool) or not (ik in IK_CHOICES or (isinstance(ik, int) and ik >= 0)):
        return '"all" or a solution index >= 0'
    return None


_OBSTACLE_CLASSES = tuple(KINDS.values())
_KIND_NAMES = ", ".join(c.__name__ for c in _OBSTACLE_CLASSES)


def check_obstacles(obstacles: Any, what: str = "obstacles") -> tuple[Obstacle, ...]:
    """``obstacles`` as a tuple of obstacles of the registered kinds
    (:data:`apf_mj.obstacles.KINDS`), at most :data:`MAX_OBSTACLES` of them: a scenario's and a
    :class:`~apf_mj.servo.Servo`'s (each obstacle checked its own values when it was made).

    Raises:
        ApfMjTypeError: not a collection of obstacles, or an item of another type (the floor is
            ``planner.avoid_floor`` and ``planner.floor_height``, no obstacle).
        ApfMjValueError: more than :data:`MAX_OBSTACLES`.
    """
    expected = f"a tuple of obstacles ({_KIND_NAMES} of apf_mj.obstacles)"
    if isinstance(obstacles, (str, bytes, dict, Obstacle)):
        fail(what, expected, obstacles, ApfMjTypeError)
    try:
        items = tuple(obstacles)
    except TypeError:
        fail(what, expected, obstacles, ApfMjTypeError)
    if len(items) > MAX_OBSTACLES:
        fail(what, f"at most {MAX_OBSTACLES} obstacles", f"{len(items)} of them")
    for i, o in enumerate(items):
        if type(o) not in _OBSTACLE_CLASSES:  # the compiled kernels know these types only
            kind = f"an obstacle of a registered kind ({_KIND_NAMES} of apf_mj.obstacles)"
            if isinstance(o, Floor):
                kind += "; the floor is planner.avoid_floor and planner.floor_height"
            fail(f"{what}[{i}]", kind, o, ApfMjTypeError)
    return items


def check_planner(settings: Any, what: str = "planner") -> PlannerSettings:
    """``settings`` if it is a :class:`~apf_mj.settings.PlannerSettings` whose ``algorithm`` is
    one of the planner registry's (its other fields were checked when it was made), as a file's
    ``[planner]`` table is.

    Raises:
        ApfMjTypeError: not a PlannerSettings.
        ApfMjValueError: ``WHAT.algorithm: expected one of [...], got ...``.
    """
    if not isinstance(settings, PlannerSettings):
        fail(what, "a PlannerSettings (apf_mj.PlannerSettings)", settings, ApfMjTypeError)
    from .readers.planner import algorithm_fault  # the registry's names, as files are checked

    why = algorithm_fault({"algorithm": settings.algorithm})
    if why is not None:
        raise ApfMjValueError(f"{what}.{why}")
    return settings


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
    #: Where an arm read from a file comes from (``robot = { urdf = ... }``), or None: ``robot``
    #: names a registered arm.
    robot_source: RobotSource | None = None
    goal_q: tuple[float, ...] | None = None  # when the goal was given as joint angles
    path: str | None = None
    tool: Tool | None = None  # a tool on the flange ([tool]); the goal then applies to its tip
    #: The goal as a path in time (``[goal_path]``); :attr:`goal` is then its last pose.
    goal_path: Path3 | None = field(default=None, compare=False)
    #: Per obstacle, its path in time (an obstacle's ``path``) or None (it stands still).
    obstacle_paths: tuple[Path3 | None, ...] = field(default=(), compare=False)

    def validate(self) -> Scenario:
        """Check this scenario as its file would be checked, and return it (see
        :func:`validate`): made or changed in code, it may hold what no file could. A scenario
        that passed is not checked again (it is frozen; ``dataclasses.replace`` makes a new
        one, which is)."""
        if not self.__dict__.get("_valid", False):
            validate(self)
            object.__setattr__(self, "_valid", True)  # not a field: no eq, repr or asdict
        return self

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
        arm = load_robot(self.robot_source) if self.robot_source else get_robot(self.robot)
        return arm.with_tool(self.tool)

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


# ---- a Scenario made in code, checked as a file is ------------------------------------------


def _fail(key: str, expected: str, got: Any, cls: type = ApfMjValueError) -> NoReturn:
    fail(f"Scenario.{key}", expected, got, cls)


def validate(scenario: Scenario) -> None:
    """Check ``scenario`` (made or changed in code) by the rules a scenario file follows (the
    module docstring), each part's check the one its file's table has where they can share
    one: its name; the robot (a registered name, or a robot file's source) and the tool; the
    start (``q``: one finite angle per joint within its range, ``q_list``, or a pose with its
    ``ik``); the goal (a :class:`~apf_mj.pose.Pose`, which checked its position and quaternion
    when it was made) and ``goal_q`` (joint angles whose TCP pose is the goal); the obstacles
    (:func:`check_obstacles`) and their paths; the planner (:func:`check_planner`) and
    simulation settings (bounded when they were made) and the episode's budget
    (:func:`~apf_mj.settings.episode_budget_fault`, :func:`~apf_mj.settings.motion_budget_fault`).

    An IK solution of a start pose is not searched for here (an ``ik`` index beyond them is
    refused when the starts are computed, :meth:`Scenario.start_configurations`).

    Raises:
        ApfMjTypeError: a field of the wrong type (``Scenario.goal: expected a Pose ...``).
        ApfMjValueError: a bad value, ``Scenario.KEY: expected ..., got ...`` (the expectation
            a file's error says for that key).
    """
    if not isinstance(scenario, Scenario):
        fail("scenario", "a Scenario (apf_mj.load_scenario)", scenario, ApfMjTypeError)
    _check_name(scenario.name)
    arm = _check_robot(scenario)
    _check_start(scenario.start, arm)
    _check_goal(scenario, arm)
    if not isinstance(scenario.obstacles, tuple):
        _fail("obstacles", "a tuple of obstacles", scenario.obstacles, ApfMjTypeError)
    check_obstacles(scenario.obstacles, "Scenario.obstacles")
    _check_paths(scenario)
    check_planner(scenario.planner, "Scenario.planner")
    sim = scenario.simulation
    if not isinstance(sim, SimulationSettings):
        _fail("simulation", "a SimulationSettings", sim, ApfMjTypeError)
    fault = episode_budget_fault(scenario.planner, sim) or motion_budget_fault(
        scenario.motion_duration, scenario.planner, sim
    )
    if fault is not None:
        _fail(*fault)


def _check_name(name: Any) -> None:
    if not isinstance(name, str):
        _fail("name", "a non-empty string", name, ApfMjTypeError)
    for test, expected in NAME_RULES:
        if not test(name):
            _fail("name", expected, name)


def _check_robot(sc: Scenario) -> Robot:
    """The scenario's arm (without its tool: the joints are the same, and mounting the tool
    costs 0.1 ms), once its robot and tool are checked."""
    if sc.robot_source is not None:
        if not isinstance(sc.robot_source, RobotSource):
            _fail("robot_source", "a RobotSource or None", sc.robot_source, ApfMjTypeError)
    elif not isinstance(sc.robot, str) or sc.robot not in robot_names():
        _fail("robot", f"one of {robot_names()} (a robot of apf_mj.robots)", sc.robot)
    if sc.tool is not None and not isinstance(sc.tool, Tool):
        _fail("tool", "a Tool or None", sc.tool, ApfMjTypeError)
    return load_robot(sc.robot_source) if sc.robot_source else get_robot(sc.robot)


def _check_joints(arm: Robot, q: Any, key: str) -> None:
    """One finite angle [rad] per joint of ``arm``, each within its range (the rule of a file's
    joint angles, :func:`apf_mj.checks.joint_range_fault`)."""
    n = arm.njoints
    if isinstance(q, (str, bytes)) or not hasattr(q, "__len__"):
        _fail(key, f"{n} joint angles [rad] for {arm.name} (a tuple of numbers)", q, ApfMjTypeError)
    if len(q) != n:
        raise ApfMjValueError(
            f"Scenario.{key}: expected {n} joint angles [rad] for {arm.name}, got {len(q)}"
        )
    for i, v in enumerate(q):
        if type(v) is not float or not -math.inf < v < math.inf:  # (floats: the common case)
            check_number(v, f"Scenario.{key}[{i}]", unit=" [rad]")
    fault = joint_range_fault(arm, q)
    if fault is not None:
        _fail(f"{key}[{fault[0]}]", fault[1], float(q[fault[0]]))


def _check_start(start: Any, arm: Robot) -> None:
    if not isinstance(start, Start):
        _fail("start", "a Start (q, q_list, or pose and ik)", start, ApfMjTypeError)
    given = [k for k in ("q", "q_list", "pose") if getattr(start, k) is not None]
    if len(given) != 1:
        raise ApfMjValueError(
            "Scenario.start: expected exactly one of q, q_list or pose, got "
            + (" and ".join(given) or "none")
        )
    if start.q is not None:
        _check_joints(arm, start.q, "start.q")
    elif start.q_list is not None:
        qs = start.q_list
        if isinstance(qs, (str, bytes)) or not hasattr(qs, "__len__") or len(qs) == 0:
            _fail("start.q_list", "a non-empty list of joint configurations", qs)
        if len(qs) > MAX_STARTS:
            _fail(
                "start.q_list", f"at most {MAX_STARTS} joint configurations", f"{len(qs)} of them"
            )
        for i, q in enumerate(qs):
            _check_joints(arm, q, f"start.q_list[{i}]")
    else:
        if not isinstance(start.pose, Pose):
            _fail("start.pose", "a Pose", start.pose, ApfMjTypeError)
        why = ik_fault(start.ik)
        if why is not None:
            _fail("start.ik", why, start.ik)
    if start.pose is None and start.ik is not None:
        _fail("start.ik", "None (ik picks among a start pose's IK solutions)", start.ik)


#: [m], [rad] how far goal_q's TCP pose may be from the goal (the reader makes the goal of it).
_GOAL_Q_TOLERANCE = 1e-6


def _check_goal(sc: Scenario, arm: Robot) -> None:
    if not isinstance(sc.goal, Pose):
        _fail(
            "goal",
            "a Pose (apf_mj.Pose(position, quat) or apf_mj.Pose.from_euler_zyx(position, "
            "euler_zyx))",
            sc.goal,
            ApfMjTypeError,
        )
    if sc.goal_q is None:
        return
    _check_joints(arm, sc.goal_q, "goal_q")
    t = sc.robot_description.tcp_pose(np.asarray(sc.goal_q, dtype=float))  # the TCP's, tool on
    error = np.abs(t - sc.goal.matrix()).max()  # [m] of the position, ~[rad] of the rotation
    if not error <= _GOAL_Q_TOLERANCE:
        _fail(
            "goal_q",
            "the joint angles of the goal (their TCP pose is Scenario.goal; with another goal, "
            "set goal_q=None)",
            sc.goal_q,
        )


def _check_paths(sc: Scenario) -> None:
    if sc.goal_path is not None and not isinstance(sc.goal_path, Path3):
        _fail("goal_path", "a Path3 or None", sc.goal_path, ApfMjTypeError)
    paths = sc.obstacle_paths
    if not isinstance(paths, tuple) or len(paths) not in (0, len(sc.obstacles)):
        _fail(
            "obstacle_paths",
            f"() or a tuple of {len(sc.obstacles)} (one per obstacle), each a Path3 or None",
            paths,
        )
    for i, p in enumerate(paths):
        if p is not None and not isinstance(p, Path3):
            _fail(f"obstacle_paths[{i}]", "a Path3 or None", p, ApfMjTypeError)
