"""A scenario: one planning problem, a frozen :class:`Scenario`, as a scenario file gives it.

The file (TOML) is read and validated by :mod:`apf_mj.readers.scenario`
(:func:`~apf_mj.readers.scenario.load_scenario`, importable from here as before); this module
holds the data only.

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

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import ScenarioError
from .obstacles import Obstacle
from .paths import Path3
from .pose import Pose
from .resources import SCENARIO_DIR  # the shipped scenarios and sweeps
from .robots import Robot, RobotSource, Tool, get_robot, load_robot
from .settings import PlannerSettings, SimulationSettings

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
        IK_CHOICES,  # noqa: F401
        MAX_EULER,  # noqa: F401
        MAX_OBSTACLES,
        MAX_STARTS,
        NAME_PATTERN,
        load_scenario,
        scenario_from_dict,
    )
    from .readers.tables import Reader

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
    **dict.fromkeys(
        (
            "IK_CHOICES",
            "MAX_EULER",
            "MAX_OBSTACLES",
            "MAX_STARTS",
            "NAME_PATTERN",
            "load_scenario",
            "scenario_from_dict",
        ),
        "scenario",
    ),
    "Reader": "tables",
}


def __getattr__(name: str) -> Any:
    module = _READERS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(f".readers.{module}", __package__), name)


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
