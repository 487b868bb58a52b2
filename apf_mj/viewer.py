"""``apf-mj view``: an episode live in MuJoCo's passive viewer (needs a display)."""

from __future__ import annotations

import os
import sys
import time
import warnings
from typing import TYPE_CHECKING, Any

from .errors import ApfMjError

if TYPE_CHECKING:
    from .episode.result import Mode

__all__ = ["has_display", "view_episode", "window_fault"]


def has_display() -> bool:
    """Whether a window can be opened: a display on Linux; macOS and Windows always have one."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


_HEADLESS = "on a headless machine render a video instead: apf-mj render SCENARIO"


def window_fault() -> str | None:
    """Why MuJoCo's viewer cannot open a window here, in a few words, or None (it can).

    No display set (``DISPLAY``, ``WAYLAND_DISPLAY``), or one that GLFW (the viewer's window
    library) cannot open: ``DISPLAY=:99`` with no X server there. GLFW is initialized once to
    find out and terminated again (the viewer initializes it in its own thread), so a failure
    is this one-line reason, not a viewer thread that dies and leaves the command waiting."""
    if not has_display():
        return "no display is set (DISPLAY or WAYLAND_DISPLAY)"
    try:
        import glfw
    except Exception as exc:  # noqa: BLE001 - no GLFW library (the viewer's window system)
        return f"GLFW cannot be loaded ({' '.join(str(exc).split())[:200]})"
    with warnings.catch_warnings():  # glfw reports its errors as warnings by default
        warnings.simplefilter("ignore")
        if glfw.init():
            glfw.terminate()
            return None
        code, description = glfw.get_error()
    if isinstance(description, bytes):
        description = description.decode("utf-8", "replace")
    display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or ""
    why = " ".join(str(description or f"GLFW error {code}").split())[:200]
    return f"the display {display!r} cannot be opened ({why})"


def view_episode(
    scenario,
    start_index: int = 0,
    *,
    mode: Mode = "physics",
    realtime: float = 1.0,
    teleop: bool = False,
):
    """Run one episode while MuJoCo's passive viewer shows it; returns the EpisodeResult.

    ``realtime``: playback speed relative to real time, a finite number > 0 (the episode is
    paced to the wall clock and counts the ticks that missed their period). ``teleop``: the
    goal is a marker the user drags (:mod:`apf_mj.teleop`); the episode runs until the window
    is closed.
    """
    if not (isinstance(realtime, (int, float)) and 0 < realtime < float("inf")):
        raise ApfMjError(f"realtime: expected a finite number > 0, got {realtime!r}")
    fault = window_fault()
    if fault is not None:
        raise ApfMjError(f"apf-mj view needs a window: {fault}; {_HEADLESS}")
    import mujoco.viewer

    from .episode import run_episode
    from .scene import build_scene
    from .teleop import MarkerGoal, teleop_scenario

    if teleop:
        scenario = teleop_scenario(scenario)
    scene = build_scene(scenario, goal_marker=True if teleop else None)
    goal_source = MarkerGoal(scene) if teleop else None
    state: dict[str, Any] = {"viewer": None}

    def on_tick(model, data):
        if state["viewer"] is None:
            state["viewer"] = mujoco.viewer.launch_passive(model, data)
        v = state["viewer"]
        if not v.is_running():
            return False
        v.sync()  # the viewer's drag moves the goal marker (a mocap body) here
        return True

    result, _ = run_episode(
        scenario,
        start_index=start_index,
        mode=mode,
        scene=scene,
        on_tick=on_tick,
        realtime=realtime,
        goal_source=goal_source,
    )
    v = state["viewer"]
    while v is not None and v.is_running():  # keep the last frame until the window is closed
        time.sleep(0.05)
    return result
