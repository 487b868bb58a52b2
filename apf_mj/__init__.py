"""apf-mj: artificial-potential-field path planning of robot arms (UR3, UR5, UR10) in MuJoCo.

The public API: every name below is importable from ``apf_mj`` itself. Each loads its module on
first use (PEP 562), so ``import apf_mj`` stays fast (a few ms; the planner's modules take about
half a second, numba included).

Scenarios
    :func:`load_scenario` (a file or a shipped name, with ``{"dotted.key": value}`` overrides),
    :class:`Scenario`, :func:`with_settings` (a loaded scenario with other planner or simulation
    settings), :class:`PlannerSettings`, :class:`SimulationSettings`, :func:`shipped` (the
    shipped scenarios and sweeps with their descriptions).
Episodes
    :func:`run_episode` (one episode: ``(EpisodeResult, Trajectory | None)``),
    :class:`EpisodeResult`, :class:`Trajectory`, :func:`build_scene`, :class:`Scene`;
    :func:`run_scenario` and :func:`render_scenario` (every start, with the trajectory CSV,
    video and plots written; :class:`EpisodeRun` each).
Control
    :class:`Servo` (the planner as a controller for a real control loop: ``set_goal``,
    ``set_obstacle``, ``step(q_measured)``), :class:`Pose`, :class:`Tool`.
Videos
    :class:`VideoSettings`, :func:`render_frames` (frames as arrays, e.g. for
    ``mediapy.show_video``), :func:`write_video` (an H.264 MP4).
Sweeps and reports
    :func:`load_sweep`, :class:`Sweep`, :func:`run_sweep` (resumable), :func:`read_rows` (the
    rows of ``episodes.csv``), :func:`replay` (one row again, recorded),
    :func:`sweep_failure_videos`, :func:`write_report` and :func:`summarize` (statistics per
    variant).
Robots and errors
    :data:`ROBOTS`, :func:`get_robot`, :class:`Robot`; :class:`ApfMjError` (every error raised on
    purpose), :class:`ScenarioError` (a file, a key, what was expected); a bad value given in
    code raises :class:`ApfMjValueError` (a ValueError), :class:`ApfMjTypeError` (a TypeError)
    or :class:`ApfMjIndexError` (a ValueError and an IndexError).

Example::

    import apf_mj

    sc = apf_mj.load_scenario("paper_gantry", {"planner.escape": False})
    result, traj = apf_mj.run_episode(sc, mode="kinematic", record=True)
    print(result.outcome, result.min_clearance, traj.arrays()["clearance"].min())

MuJoCo's GL backend: MuJoCo picks it when it is first imported, from ``MUJOCO_GL``. When
``MUJOCO_GL`` is unset, on Linux, and no display is set (neither ``DISPLAY`` nor
``WAYLAND_DISPLAY``: a headless machine, where only offscreen rendering is possible), importing
apf_mj sets ``MUJOCO_GL=egl``, so videos render without a window system. Anywhere else it leaves
``MUJOCO_GL`` alone: on a desktop MuJoCo's default (GLFW) keeps its viewer, and dm_control's,
working, and offscreen rendering works there too. Set ``MUJOCO_GL`` yourself (``egl``,
``osmesa``, ``glfw``) to choose.
"""

from __future__ import annotations

import os as _os
import sys as _sys
from typing import TYPE_CHECKING as _TYPE_CHECKING
from typing import Any as _Any

__version__ = "0.1.0"


def _default_gl() -> None:
    """``MUJOCO_GL=egl`` on a headless Linux machine when it is unset (see the module
    docstring)."""
    env = _os.environ
    if (
        _sys.platform.startswith("linux")
        and "MUJOCO_GL" not in env
        and not env.get("DISPLAY")
        and not env.get("WAYLAND_DISPLAY")
    ):
        env["MUJOCO_GL"] = "egl"


_default_gl()

#: Exported name -> the module (under apf_mj) that defines it.
_EXPORTS = {
    "load_scenario": "scenario",
    "Scenario": "scenario",
    "PlannerSettings": "settings",
    "SimulationSettings": "settings",
    "shipped": "resources",
    "run_episode": "episode",
    "EpisodeResult": "episode",
    "Trajectory": "episode",
    "build_scene": "scene",
    "Scene": "scene",
    "run_scenario": "runs",
    "render_scenario": "runs",
    "EpisodeRun": "runs",
    "sweep_failure_videos": "runs",
    "VideoSettings": "render",
    "render_frames": "render",
    "write_video": "render",
    "load_sweep": "sweep",
    "Sweep": "sweep",
    "run_sweep": "sweep",
    "read_rows": "sweep",
    "replay": "sweep",
    "write_report": "report",
    "summarize": "report",
    "ROBOTS": "robots",
    "get_robot": "robots",
    "Robot": "robots",
    "ApfMjError": "errors",
    "ApfMjIndexError": "errors",
    "ApfMjTypeError": "errors",
    "ApfMjValueError": "errors",
    "ScenarioError": "errors",
    "Servo": "servo",
    "Problem": "planners",
    "Pose": "pose",
    "Tool": "robots",
    "Motion": "motion",
    "Path3": "paths",
}

# (spelled out for linters and editors; tests/test_cli.py checks it against _EXPORTS)
__all__ = [
    "ApfMjError",
    "ApfMjIndexError",
    "ApfMjTypeError",
    "ApfMjValueError",
    "EpisodeResult",
    "EpisodeRun",
    "Motion",
    "Path3",
    "PlannerSettings",
    "Pose",
    "Problem",
    "ROBOTS",
    "Robot",
    "Scenario",
    "ScenarioError",
    "Scene",
    "Servo",
    "SimulationSettings",
    "Sweep",
    "Tool",
    "Trajectory",
    "VideoSettings",
    "__version__",
    "build_scene",
    "get_robot",
    "load_scenario",
    "load_sweep",
    "read_rows",
    "render_frames",
    "render_scenario",
    "replay",
    "run_episode",
    "run_scenario",
    "run_sweep",
    "shipped",
    "summarize",
    "sweep_failure_videos",
    "with_settings",
    "write_report",
    "write_video",
]

if _TYPE_CHECKING:  # what type checkers and editors see; at run time __getattr__ loads them
    from .episode import EpisodeResult, Trajectory, run_episode
    from .errors import ApfMjError, ApfMjIndexError, ApfMjTypeError, ApfMjValueError, ScenarioError
    from .motion import Motion
    from .paths import Path3
    from .planners import Problem
    from .pose import Pose
    from .render import VideoSettings, render_frames, write_video
    from .report import summarize, write_report
    from .resources import shipped
    from .robots import ROBOTS, Robot, Tool, get_robot
    from .runs import EpisodeRun, render_scenario, run_scenario, sweep_failure_videos
    from .scenario import Scenario, load_scenario
    from .scene import Scene, build_scene
    from .servo import Servo
    from .settings import PlannerSettings, SimulationSettings
    from .sweep import Sweep, load_sweep, read_rows, replay, run_sweep


def __getattr__(name: str) -> _Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'apf_mj' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # once loaded, a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


def with_settings(scenario: Scenario, overrides: dict[str, _Any]) -> Scenario:
    """A copy of ``scenario`` with planner and simulation settings changed, checked as a
    scenario file's would be.

    ``overrides`` maps dotted keys to values, as :func:`load_scenario`'s do:
    ``with_settings(sc, {"planner.escape": False, "simulation.timestep": 0.001})``. Only
    ``planner.*`` and ``simulation.*`` keys (fields of :class:`PlannerSettings` and
    :class:`SimulationSettings`); anything else (obstacles, start, goal) is a change of the file:
    ``load_scenario(path, overrides)``.

    ``scenario`` may also be a scenario file or shipped name (loaded first); numpy scalars are
    taken as Python's numbers (``np.int64(500)`` for ``planner.max_steps``).

    Raises:
        ScenarioError: an unknown key, a bad value, or an episode over its budget.
        ApfMjTypeError: ``scenario`` is not a Scenario (nor a file), ``overrides`` not a dict.
    """
    from dataclasses import fields, replace

    from .checks import overrides as check_overrides
    from .errors import ScenarioError
    from .readers.scenario import as_scenario
    from .settings import episode_budget_fault, motion_budget_fault

    scenario = as_scenario(scenario)
    changes: dict[str, dict[str, _Any]] = {"planner": {}, "simulation": {}}
    for key, value in check_overrides(overrides).items():
        table, _, name = key.partition(".")
        if table not in changes or not name:
            raise ScenarioError(
                scenario.path, key, "planner.KEY or simulation.KEY (else use load_scenario)"
            )
        known = {f.name for f in fields(getattr(scenario, table))}
        if name not in known:
            raise ScenarioError(scenario.path, key, f"a key of [{table}]: {sorted(known)}")
        changes[table][name] = value
    from .readers.planner import algorithm_fault

    why = algorithm_fault(changes["planner"])  # the registry's names (settings cannot see it)
    if why is not None:
        raise ScenarioError(scenario.path, "planner.algorithm", why.split(": ", 1)[1][9:])
    new = {}
    for table, values in changes.items():
        try:
            new[table] = replace(getattr(scenario, table), **values)
        except (TypeError, ValueError) as exc:  # the settings' messages: "NAME: expected ..."
            msg = str(exc)
            name, sep, rest = msg.partition(": ")
            key = f"{table}.{name}" if sep and name in values else table
            expected = rest if key != table else msg
            raise ScenarioError(scenario.path, key, expected.removeprefix("expected ")) from None
    fault = episode_budget_fault(new["planner"], new["simulation"]) or motion_budget_fault(
        scenario.motion_duration, new["planner"], new["simulation"]
    )
    if fault is not None:
        raise ScenarioError(scenario.path, *fault)
    return replace(scenario, planner=new["planner"], simulation=new["simulation"])
