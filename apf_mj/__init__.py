"""apf-mj: artificial-potential-field path planning of robot arms in MuJoCo.

The robots (:func:`get_robot`, a scenario's ``robot``): the Universal Robots UR3, UR5 and UR10
(``ur3``, ``ur5``, ``ur10``), the KUKA LBR iiwa 7 (``iiwa7``), the Franka Emika Panda
(``panda``, read from the ``example-robot-data`` package: ``pip install "apf-mj[robots]"``) and
the Kinova Jaco (``jaco``, read from dm_control: ``pip install "apf-mj[dm]"``); an arm of your
own from its URDF or MJCF file (``robot = { urdf = ... }``).

The public API: every name below is importable from ``apf_mj`` itself. Each loads its module on
first use (PEP 562), so ``import apf_mj`` stays fast (a few ms; the planner's modules take about
half a second, numba included).

Scenarios
    :func:`load_scenario` (a file or a shipped name, with ``{"dotted.key": value}`` overrides),
    :class:`Scenario` (``validate()``: the checks a file gets, for one built or changed in code)
    and its :class:`Start`, :func:`with_settings` (a scenario with other planner or simulation
    settings: ``with_settings(sc, k_rep=0.01)``), :class:`PlannerSettings`,
    :class:`SimulationSettings`, :func:`shipped` (the shipped scenarios and sweeps with their
    descriptions).
Obstacles
    :class:`Sphere`, :class:`Gantry` (a hollow cylinder: a CT or PET gantry), :class:`Box`,
    :class:`Cylinder` (the kinds a scenario file's ``type`` names).
Episodes
    :func:`run_episode` (one episode: ``(EpisodeResult, Trajectory | None)``; its ``mode`` a
    :data:`Mode`, its result's ``outcome`` an :data:`Outcome`), :class:`EpisodeResult`,
    :class:`Trajectory`, :func:`build_scene`, :class:`Scene`; :func:`run_scenario` and
    :func:`render_scenario` (every start, with the trajectory CSV, video and plots written;
    :class:`EpisodeRun` each).
Control
    :class:`Servo` (the planner as a controller for a real control loop: ``set_goal``,
    ``set_obstacle``, ``step(q_measured)``), :class:`Pose` (``Pose(position, quat)``,
    ``Pose.from_euler_zyx(position, (yaw, pitch, roll))``), :class:`Tool`.
Videos
    :class:`VideoSettings`, :func:`render_frames` (frames as arrays, e.g. for
    ``mediapy.show_video``), :func:`write_video` (an H.264 MP4).
Sweeps and reports
    :func:`load_sweep`, :class:`Sweep`, :func:`run_sweep` (resumable; what it did: a
    :class:`SweepRun`), :func:`read_rows` (the rows of ``episodes.csv``), :func:`replay` (one
    row again, recorded), :func:`sweep_failure_videos`, :func:`write_report` and
    :func:`summarize` (statistics per variant).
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

    # a scenario changed in code is checked as a file is (run_episode calls validate())
    from dataclasses import replace

    goal = apf_mj.Pose.from_euler_zyx((0.4, 0.2, 0.3), (0.0, "pi", 0.0))
    ball = apf_mj.Sphere(center=(0.3, 0.1, 0.4), radius=0.05)
    sc2 = replace(apf_mj.with_settings(sc, k_rep=0.01), goal=goal, goal_q=None, obstacles=(ball,))
    sc2.validate()  # e.g. "Scenario.start.q: expected 6 joint angles [rad] for ur5, got 5"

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
    "Start": "scenario",
    "Sphere": "obstacles",
    "Gantry": "obstacles",
    "Box": "obstacles",
    "Cylinder": "obstacles",
    "PlannerSettings": "settings",
    "SimulationSettings": "settings",
    "shipped": "resources",
    "run_episode": "episode",
    "EpisodeResult": "episode",
    "Mode": "episode",
    "Outcome": "episode",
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
    "SweepRun": "sweep.run",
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
    "Box",
    "Cylinder",
    "EpisodeResult",
    "EpisodeRun",
    "Gantry",
    "Mode",
    "Motion",
    "Outcome",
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
    "Sphere",
    "Start",
    "Sweep",
    "SweepRun",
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
    from .episode import EpisodeResult, Mode, Outcome, Trajectory, run_episode
    from .errors import ApfMjError, ApfMjIndexError, ApfMjTypeError, ApfMjValueError, ScenarioError
    from .motion import Motion
    from .obstacles import Box, Cylinder, Gantry, Sphere
    from .paths import Path3
    from .planners import Problem
    from .pose import Pose
    from .render import VideoSettings, render_frames, write_video
    from .report import summarize, write_report
    from .resources import shipped
    from .robots import ROBOTS, Robot, Tool, get_robot
    from .runs import EpisodeRun, render_scenario, run_scenario, sweep_failure_videos
    from .scenario import Scenario, Start, load_scenario
    from .scene import Scene, build_scene
    from .servo import Servo
    from .settings import PlannerSettings, SimulationSettings
    from .sweep import Sweep, load_sweep, read_rows, replay, run_sweep
    from .sweep.run import SweepRun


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


def with_settings(
    scenario: Scenario | str | _os.PathLike[str],
    overrides: dict[str, _Any] | None = None,
    **settings: _Any,
) -> Scenario:
    """A copy of ``scenario`` with planner and simulation settings changed, checked as a
    scenario file's would be.

    The settings are keywords named as the fields of :class:`PlannerSettings` and
    :class:`SimulationSettings` (no two share a name), ``with_settings(sc, k_rep=0.01,
    step_size=0.02, timestep=0.001)``, or ``overrides``, a dict of dotted keys as
    :func:`load_scenario`'s: ``with_settings(sc, {"planner.escape": False,
    "simulation.timestep": 0.001})``; both may be given (not for one setting). Only
    ``planner.*`` and ``simulation.*`` keys; anything else (obstacles, start, goal) is a change
    of the file: ``load_scenario(path, overrides)``, or of the Scenario:
    ``dataclasses.replace`` (then :meth:`Scenario.validate`).

    ``scenario`` may also be a scenario file or shipped name (loaded first); numpy scalars are
    taken as Python's numbers (``np.int64(500)`` for ``max_steps``).

    Raises:
        ScenarioError: an unknown dotted key (naming the nearest one), a bad value, or an
            episode over its budget.
        ApfMjTypeError: ``scenario`` is not a Scenario (nor a file), ``overrides`` not a dict,
            a keyword that names no setting (``with_settings: unknown setting 'k_rpe', did you
            mean 'k_rep'? ...``).
        ApfMjValueError: one setting given both as a keyword and in ``overrides``.
    """
    from dataclasses import replace

    from .checks import overrides as check_overrides
    from .errors import ScenarioError
    from .readers.scenario import as_scenario
    from .settings import episode_budget_fault, motion_budget_fault

    scenario = as_scenario(scenario)
    known = _setting_names(scenario)
    values = {**check_overrides(overrides), **_keyword_overrides(known, overrides, settings)}
    changes: dict[str, dict[str, _Any]] = {"planner": {}, "simulation": {}}
    for key, value in values.items():
        table, _, name = key.partition(".")
        if table not in changes or not name:
            raise ScenarioError(
                scenario.path, key, "planner.KEY or simulation.KEY (else use load_scenario)"
            )
        if name not in known[table]:
            raise ScenarioError(scenario.path, key, _unknown_key(table, name, known[table]))
        changes[table][name] = value
    from .readers.planner import algorithm_fault

    why = algorithm_fault(changes["planner"])  # the registry's names (settings cannot see it)
    if why is not None:
        raise ScenarioError(scenario.path, "planner.algorithm", why.split(": ", 1)[1][9:])
    new = {table: _replaced(scenario, table, v) for table, v in changes.items()}
    fault = episode_budget_fault(new["planner"], new["simulation"]) or motion_budget_fault(
        scenario.motion_duration, new["planner"], new["simulation"]
    )
    if fault is not None:
        raise ScenarioError(scenario.path, *fault)
    return replace(scenario, planner=new["planner"], simulation=new["simulation"])


def _setting_names(scenario: Scenario) -> dict[str, list[str]]:
    """The field names of the scenario's two settings tables: {"planner": [...], ...}."""
    from dataclasses import fields

    return {t: [f.name for f in fields(getattr(scenario, t))] for t in ("planner", "simulation")}


def _nearest(name: str, names) -> str | None:
    import difflib

    close = difflib.get_close_matches(name, list(names), n=1, cutoff=0.6)
    return close[0] if close else None


def _unknown_key(table: str, name: str, names: list[str]) -> str:
    """What an unknown dotted key ``table.name`` should be: the nearest key, else them all."""
    near = _nearest(name, names)
    if near is not None:
        return f"a key of [{table}] (unknown key; did you mean '{table}.{near}'?)"
    return f"a key of [{table}]: {sorted(names)}"


def _keyword_overrides(known: dict[str, list[str]], overrides, settings: dict) -> dict[str, _Any]:
    """:func:`with_settings`' keywords as dotted keys (``k_rep`` -> ``planner.k_rep``)."""
    from .checks import plain
    from .errors import ApfMjTypeError, ApfMjValueError

    table_of = {name: table for table, names in known.items() for name in names}
    out = {}
    for name, value in settings.items():
        table = table_of.get(name)
        if table is None:
            near = _nearest(name, table_of)
            hint = f", did you mean {near!r}?" if near is not None else ""
            raise ApfMjTypeError(
                f"with_settings: unknown setting {name!r}{hint} (a keyword names a field of "
                "PlannerSettings or SimulationSettings)"
            )
        key = f"{table}.{name}"
        if overrides and key in overrides:
            raise ApfMjValueError(
                f"with_settings: {name}: expected one value, given both as a keyword and as "
                f"overrides[{key!r}]"
            )
        out[key] = plain(value)
    return out


def _replaced(scenario: Scenario, table: str, values: dict[str, _Any]):
    """The scenario's settings ``table`` with ``values``, checked by the settings (a
    ScenarioError naming the key)."""
    from dataclasses import replace

    from .errors import ScenarioError

    try:
        return replace(getattr(scenario, table), **values)
    except (TypeError, ValueError) as exc:  # the settings' messages: "NAME: expected ..."
        msg = str(exc)
        name, sep, rest = msg.partition(": ")
        key = f"{table}.{name}" if sep and name in values else table
        expected = rest if key != table else msg
        raise ScenarioError(scenario.path, key, expected.removeprefix("expected ")) from None
