"""One planning episode in MuJoCo: the planner drives the position servos, contacts are sensed.

An episode composes the scenario's scene (or reuses one), puts the arm at a start configuration
and, at every control tick (``simulation.control_period``), takes one planner step and writes the
new joint target to the position actuators, then steps the physics. The planner integrates its
own joint target (Eqs. 16-17, as the paper plans in configuration space); the simulated arm
tracks it and MuJoCo's contact sensors judge whether the motion touched an obstacle.

In a moving scene (a ``[goal_path]``, an obstacle ``path``: :mod:`apf_mj.motion`) every tick
first hands the planner the goal and the obstacles where they are at the tick's time, with the
obstacles' velocities; the mocap bodies move with their paths at every physics step. The goal
counts as reached only once every path has ended (before, the planner holds it or tracks it),
and the result has the tracking figures (:func:`tracking_figures`).

``realtime``: the loop is paced to the wall clock (one tick per ``control_period / realtime``
seconds), and a tick that ends after its deadline is counted in ``missed_ticks``.

``mode="kinematic"`` skips the physics: the arm is put at each planned configuration and MuJoCo
only runs collision detection (``mj_forward``) there. Both modes record the same metrics.

Faults are outcomes, never exceptions: see :data:`OUTCOMES`. The simulation has ``diverged`` when
MuJoCo warns (NaN or runaway state), or, checked after every control tick and before the contact
verdict (a blown-up arm flails into everything), when the state is non-finite, a joint moves
faster than :data:`MAX_JOINT_SPEED` (100 rad/s; a UR5 joint manages about 3) or the measured arm
is more than :data:`MAX_TRACKING_ERROR` (1 rad) from the planner's target.

The engine (:mod:`.engine`: the lifecycle, :mod:`.observers`: one job each, :mod:`.batch`: many
episodes in lockstep) and its products (:mod:`.result`) are this package's modules.
"""

from __future__ import annotations

from ..checks import check_index, check_joints, check_number, fail
from ..errors import ApfMjTypeError, ApfMjValueError
from ..motion import Motion
from ..readers.scenario import as_scenario
from ..scenario import Scenario
from ..scene import Scene
from .engine import Contacts, Episode
from .observers import MAX_JOINT_SPEED, MAX_TRACKING_ERROR
from .result import (
    MODES,
    OUTCOMES,
    STEP_TIME_KEYS,
    TRACKING_WARMUP,
    EpisodeResult,
    Mode,
    Outcome,
    Trajectory,
    tracking_figures,
)

__all__ = [
    "MAX_JOINT_SPEED",
    "MAX_TRACKING_ERROR",
    "MODES",
    "OUTCOMES",
    "STEP_TIME_KEYS",
    "TRACKING_WARMUP",
    "Contacts",
    "Episode",
    "EpisodeResult",
    "Mode",
    "Outcome",
    "Trajectory",
    "run_episode",
    "tracking_figures",
]


def run_episode(
    scenario: Scenario,
    q0=None,
    *,
    start_index: int = 0,
    mode: Mode = "physics",
    scene: Scene | None = None,
    record: bool = False,
    on_tick=None,
    realtime: float | None = None,
    goal_source=None,
) -> tuple[EpisodeResult, Trajectory | None]:
    """Run one episode of ``scenario`` (the engine: :class:`~apf_mj.episode.engine.Episode`).

    Args:
        scenario: the scenario (or a scenario file or shipped name, loaded), checked as its file
            would be (:meth:`~apf_mj.scenario.Scenario.validate`: one made or changed in code).
        q0: start configuration [rad], shape (njoints,), finite and within the joint ranges (as
            a scenario file's ``q``); default: the scenario's start ``start_index``.
        start_index: which of the scenario's start configurations (also reported; with a
            ``q0``, only reported: a whole number >= 0).
        mode: a :data:`Mode`, "physics" (MuJoCo dynamics) or "kinematic" (planner only,
            contacts checked).
        scene: a compiled scene of this scenario to reuse (sweep workers compile once).
        record: also return the :class:`Trajectory`.
        on_tick: called as ``on_tick(model, data)`` after every control tick (the live viewer
            syncs there); returning False stops the episode (outcome ``step_budget``).
        realtime: pace the ticks to the wall clock at this speed (1: real time) and count the
            ticks that missed their deadline (``missed_ticks``); None: as fast as it goes.
        goal_source: called as ``goal_source(model, data)`` before every tick; a Pose it
            returns is the goal from then on (teleoperation: :mod:`apf_mj.teleop`), None keeps
            the goal. The episode then never counts as reached: it runs until ``on_tick``
            stops it or the steps run out.

    Returns:
        (result, trajectory or None).

    Raises:
        ApfMjValueError: a bad ``q0``, ``mode`` or ``realtime``, a scene of another scenario, a
            scenario that no file could give (``Scenario.start.q: expected 6 joint angles ...``).
        ApfMjIndexError: a ``start_index`` that is not one of the scenario's starts.
        ApfMjTypeError: an argument of the wrong type.
    """
    scenario = as_scenario(scenario).validate()  # one made or changed in code: as a file's
    if not isinstance(mode, str) or mode not in MODES:
        fail("mode", f"one of {list(MODES)}", mode)
    if realtime is not None:
        realtime = check_number(realtime, "realtime", lo=0.0, open_lo=True, unit=" or None")
    check_scene(scenario, scene)
    for name, fn in (("on_tick", on_tick), ("goal_source", goal_source)):
        if fn is not None and not callable(fn):
            fail(name, "a function or None", fn, ApfMjTypeError)
    if q0 is None:
        starts = scenario.start_configurations()
        start_index = check_index(start_index, len(starts), "start_index", "start configurations")
        q0 = starts[start_index]
    else:
        start_index = check_index(start_index, None, "start_index", "start configurations")
        q0 = check_joints(scenario.robot_description, q0, "q0")
    episode = Episode(
        scenario,
        start_index=start_index,
        mode=mode,
        scene=scene,
        record=record,
        on_tick=on_tick,
        realtime=realtime,
        goal_source=goal_source,
    )
    return episode.run(q0)


def check_scene(scenario: Scenario, scene) -> None:
    """``scene`` is None or a :class:`~apf_mj.scene.Scene` whose moving obstacles are the
    scenario's (ApfMjTypeError, ApfMjValueError otherwise)."""
    if scene is None:
        return
    if not isinstance(scene, Scene):
        fail(
            "scene",
            "a Scene of this scenario (apf_mj.scene.build_scene) or None",
            scene,
            ApfMjTypeError,
        )
    if Motion(scenario).moving != scene.motion.moving:
        raise ApfMjValueError(
            "scene: its moving obstacles (mocap bodies) are not the scenario's: build the scene "
            "of this scenario (apf_mj.scene.build_scene)"
        )
