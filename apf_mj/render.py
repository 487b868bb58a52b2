"""Headless videos of episodes: MuJoCo's offscreen renderer, markers, overlay, H.264 via mediapy.

A frame shows, as the paper's Figures 10 and 12 do, the robot, the obstacles (the gantry
semi-transparent), the start (blue) and goal (red) points, the TCP's path (the flange's without a
tool) drawn as it grows (black), RGB axes at the TCP and at the goal, and a text overlay (time,
step, distance to the goal, minimum clearance, contacts so far). A geom in contact turns red and a
red marker sits at each contact point. The overlay is a small translucent box in one corner of
the frame, the same for the whole clip: the corner where it hides the least of what the clip
shows (:func:`overlay_layout`: never the start or goal marker where a corner allows, then the
fewest points of the path, the arm and the obstacles, projected into the camera).

Rendering is offline: an episode records its measured joints at every control tick, and each
video frame replays the tick nearest its time (``mj_forward`` recomputes the contacts there).
Offscreen GL needs ``MUJOCO_GL``; :mod:`apf_mj` sets it to ``egl`` on a Linux machine without a
display when it is unset.

mediapy encodes and decodes with ffmpeg, which a notebook (``mediapy.show_video``) and a machine
without ffmpeg on its PATH lack: :func:`configure_ffmpeg` points mediapy at imageio-ffmpeg's
binary (a dependency). It runs on the first call of :func:`render_frames`, :func:`write_video`
or :func:`read_video`, and on import of this module when mediapy is already imported (importing
mediapy here would add 0.4 s, matplotlib and IPython, to every import), so
``mediapy.show_video(list(render_frames(...)))`` works with nothing to set up.
"""

from __future__ import annotations

import functools
import math
import os
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np

from .errors import ApfMjError, cannot_write, check_writable
from .kinematics import Kinematics
from .rotations import quat_to_matrix
from .scene import CAMERAS, Scene

__all__ = [
    "PRESETS",
    "RenderError",
    "RenderStats",
    "VideoSettings",
    "OVERLAY_CORNERS",
    "OverlayBox",
    "choose_corner",
    "configure_ffmpeg",
    "overlay_box",
    "overlay_layout",
    "project_points",
    "read_video",
    "render_frames",
    "write_video",
]

PRESETS = ("fast", "quality")
CONTACT_RGBA = (1.0, 0.0, 0.0, 1.0)
#: Bounds of :class:`VideoSettings` (the scene's offscreen buffer, 1920x1080, may be smaller).
WIDTH_RANGE = (16, 7680)  # [px]
HEIGHT_RANGE = (16, 4320)  # [px]
FPS_RANGE = (1, 240)
SPEED_RANGE = (0.01, 100.0)
PATH_POINTS_RANGE = (2, 10_000)
#: Most frames of one clip (about 55 min at 30 frames/s); a longer one is an error (raise speed).
MAX_FRAMES = 100_000


class RenderError(ApfMjError):
    """Offscreen rendering is not possible here (no GL backend, bad size)."""


@dataclass(frozen=True)
class VideoSettings:
    """How an episode becomes a clip.

    Bounds: width in [16, 7680], height in [16, 4320] (and within the scene's offscreen buffer,
    checked when rendering), fps in [1, 240], speed in [0.01, 100], max_path_points in
    [2, 10000]; ValueError naming the field otherwise.
    """

    camera: str = "three_quarter"  # one of apf_mj.scene.CAMERAS
    width: int = 640  # [px]
    height: int = 480  # [px]
    fps: int = 30  # frames per second of the file
    speed: float = 1.0  # playback speed: 2 shows 2 s of simulated time per second
    preset: str = "fast"  # "fast": no shadows, no multisampling; "quality": both
    overlay: bool = True
    max_path_points: int = 200  # the drawn flange path is subsampled to this many points

    def __post_init__(self):
        if self.camera not in CAMERAS:
            raise ValueError(f"camera: expected one of {list(CAMERAS)}, got {self.camera!r}")
        if self.preset not in PRESETS:
            raise ValueError(f"preset: expected one of {list(PRESETS)}, got {self.preset!r}")
        for name, (lo, hi) in (
            ("width", WIDTH_RANGE),
            ("height", HEIGHT_RANGE),
            ("fps", FPS_RANGE),
            ("max_path_points", PATH_POINTS_RANGE),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise ValueError(f"{name}: expected a whole number in [{lo}, {hi}], got {v!r}")
        lo, hi = SPEED_RANGE
        v = self.speed
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
            raise ValueError(f"speed: expected a number in [{lo:g}, {hi:g}], got {v!r}")


@dataclass(frozen=True)
class RenderStats:
    frames: int
    seconds: float  # wall time spent rendering and encoding
    path: str | None = None

    @property
    def fps(self) -> float:
        """Frames rendered per wall-clock second."""
        return self.frames / self.seconds if self.seconds > 0 else float("inf")


def _renderer(model: mujoco.MjModel, settings: VideoSettings) -> mujoco.Renderer:
    quality = settings.preset == "quality"
    model.vis.quality.offsamples = 4 if quality else 0
    model.vis.quality.shadowsize = 4096 if quality else 0
    if settings.width > model.vis.global_.offwidth or settings.height > model.vis.global_.offheight:
        raise RenderError(
            f"a {settings.width}x{settings.height} frame exceeds the scene's offscreen buffer "
            f"({model.vis.global_.offwidth}x{model.vis.global_.offheight}); choose a smaller size"
        )
    try:
        r = mujoco.Renderer(model, settings.height, settings.width, max_geom=20000)
    except Exception as exc:  # the GL backends raise many kinds of errors
        backend = os.environ.get("MUJOCO_GL", "(unset)")
        chosen = getattr(getattr(mujoco, "GLContext", None), "__module__", "")
        if backend == "egl" and chosen and ".egl" not in chosen:
            raise RenderError(
                f"mujoco was imported before MUJOCO_GL=egl was set and picked {chosen}; set "
                "MUJOCO_GL=egl in the environment (or import apf_mj before mujoco)"
            ) from None
        raise RenderError(
            f"cannot create an offscreen OpenGL context (MUJOCO_GL={backend}): {exc}. "
            "Install Mesa's EGL (Debian/Ubuntu: apt-get install -y libegl1 libgl1-mesa-dri) and "
            "set MUJOCO_GL=egl before Python starts, or use MUJOCO_GL=osmesa with libosmesa6"
        ) from None
    r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = quality
    r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = quality
    return r


def _add_geom(scn: mujoco.MjvScene, gtype, size, pos, mat, rgba) -> None:
    if scn.ngeom >= scn.maxgeom:
        return
    mujoco.mjv_initGeom(
        scn.geoms[scn.ngeom],
        gtype,
        np.asarray(size, float),
        np.asarray(pos, float),
        np.asarray(mat, float).reshape(9),
        np.asarray(rgba, np.float32),
    )
    scn.ngeom += 1


def _add_connector(scn, gtype, width, a, b, rgba) -> None:
    if scn.ngeom >= scn.maxgeom:
        return
    g = scn.geoms[scn.ngeom]
    mujoco.mjv_initGeom(
        g, gtype, np.zeros(3), np.zeros(3), np.eye(3).reshape(9), np.asarray(rgba, np.float32)
    )
    mujoco.mjv_connector(g, gtype, width, np.asarray(a, float), np.asarray(b, float))
    scn.ngeom += 1


def _add_frame(scn, pos, rot, length=0.08, width=0.006) -> None:
    for axis, rgba in zip(range(3), ((1, 0, 0, 1), (0, 0.8, 0, 1), (0, 0.3, 1, 1))):
        _add_connector(
            scn, mujoco.mjtGeom.mjGEOM_CAPSULE, width, pos, pos + length * rot[:, axis], rgba
        )


#: Corners the overlay may take, in order of preference (the first free one is taken).
OVERLAY_CORNERS = ("top_left", "top_right", "bottom_left", "bottom_right")
#: Weights of what the overlay must not hide when it picks its corner: the start and goal
#: markers, the TCP's path, the arm (points along its capsules), the obstacles (points on them).
_HIDE_WEIGHTS = {"marker": 1000.0, "path": 3.0, "arm": 1.0, "obstacle": 0.5}


@dataclass(frozen=True)
class OverlayBox:
    """The text overlay's place and size in a ``frame_width`` x ``frame_height`` frame [px]:
    a translucent box in ``corner``, ``width`` x ``height`` (room for every line of the clip)."""

    corner: str
    font_size: int
    width: int
    height: int
    frame_width: int
    frame_height: int

    @property
    def pad(self) -> int:
        return max(2, self.font_size // 2)

    @property
    def line_height(self) -> int:
        return self.font_size + max(2, self.font_size // 5)

    def rect(self, width: int | None = None) -> tuple[int, int, int, int]:
        """(x0, y0, x1, y1) [px] of the box (``width``: of a wider box in the same corner)."""
        w, h = max(self.width, width or 0), self.height
        fw, fh = self.frame_width, self.frame_height
        x0 = 0 if self.corner.endswith("left") else fw - w
        y0 = 0 if self.corner.startswith("top") else fh - h
        return x0, y0, x0 + w, y0 + h


@functools.lru_cache(maxsize=8)
def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def _overlay_font_size(height: int) -> int:
    return max(9, height // 36)


def _text_width(lines: list[str], size: int) -> int:
    """Width [px] of the widest of ``lines`` in the overlay's font of ``size``."""
    font = _font(size)
    return int(math.ceil(max(font.getlength(s) for s in lines)))


def overlay_box(lines: list[str], settings: VideoSettings, corner: str = "top_left") -> OverlayBox:
    """The box that holds ``lines`` (every line a frame of the clip may show) in ``corner``."""
    if corner not in OVERLAY_CORNERS:
        raise ValueError(f"corner: expected one of {list(OVERLAY_CORNERS)}, got {corner!r}")
    size = _overlay_font_size(settings.height)
    box = OverlayBox(corner, size, 0, 0, settings.width, settings.height)
    width = _text_width(lines, size) + 2 * box.pad
    height = box.line_height * len(lines) + box.pad
    return OverlayBox(corner, size, width, height, settings.width, settings.height)


def project_points(
    model: mujoco.MjModel, data: mujoco.MjData, camera: str, width: int, height: int, points
) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (u right, v down) of world points [m] in ``camera``'s
    ``width`` x ``height`` frame (``data`` after a forward pass), shape (k, 2), and whether each
    lies in front of the camera, shape (k,)."""
    cam = model.camera(camera).id
    pos, rot = data.cam_xpos[cam], data.cam_xmat[cam].reshape(3, 3)
    local = (np.atleast_2d(np.asarray(points, dtype=float)) - pos) @ rot  # camera frame
    depth = -local[:, 2]  # the camera looks along its -z
    f = 0.5 * height / math.tan(math.radians(model.cam_fovy[cam]) / 2)
    safe = np.where(depth > 1e-9, depth, 1e-9)
    uv = np.column_stack(
        [0.5 * width + f * local[:, 0] / safe, 0.5 * height - f * local[:, 1] / safe]
    )
    return uv, depth > 1e-9


def choose_corner(
    box: OverlayBox, uv: np.ndarray, weights: np.ndarray, margin: float = 0.0
) -> OverlayBox:
    """``box`` moved to the corner (:data:`OVERLAY_CORNERS`, first preferred) where it hides the
    least weight of the points ``uv`` [px] (each within ``margin`` px of the box counts)."""
    uv, weights = np.atleast_2d(uv), np.asarray(weights, dtype=float)
    best, best_cost = box, math.inf
    for corner in OVERLAY_CORNERS:
        b = replace(box, corner=corner)
        x0, y0, x1, y1 = b.rect()
        inside = (
            (uv[:, 0] >= x0 - margin)
            & (uv[:, 0] <= x1 + margin)
            & (uv[:, 1] >= y0 - margin)
            & (uv[:, 1] <= y1 + margin)
        )
        cost = float(weights[inside].sum())
        if cost < best_cost - 1e-9:
            best, best_cost = b, cost
    return best


_OVERLAY_FILL = (20, 24, 32, 150)  # RGBA of the box: dark, translucent


def _draw_overlay(frame: np.ndarray, lines: list[str], box: OverlayBox) -> np.ndarray:
    """``frame`` with ``lines`` in ``box`` (drawn on the box's pixels only: cheap)."""
    from PIL import Image, ImageDraw

    font = _font(box.font_size)
    width = _text_width(lines, box.font_size) + 2 * box.pad
    x0, y0, x1, y1 = box.rect(min(width, box.frame_width))
    img = Image.fromarray(frame[y0:y1, x0:x1])
    draw = ImageDraw.Draw(img, "RGBA")
    draw.rectangle([0, 0, x1 - x0 - 1, y1 - y0 - 1], fill=_OVERLAY_FILL)
    for i, s in enumerate(lines):
        draw.text(
            (box.pad, box.pad // 2 + i * box.line_height), s, font=font, fill=(255, 255, 255, 255)
        )
    out = frame if frame.flags.writeable else frame.copy()
    out[y0:y1, x0:x1] = np.asarray(img)
    return out


def _overlay_lines(t, step, dist, clear, contacts, event=None, outcome=None) -> list[str]:
    lines = [
        f"t {t:6.2f} s   step {step}   contacts {contacts}",
        f"goal {100 * dist:6.1f} cm   clearance {100 * clear:5.1f} cm",
    ]
    if event is not None:
        lines.append(f"{event[1]} at {event[0]:.2f} s")
    if outcome is not None:
        lines.append(str(outcome))
    return lines


def _arm_points(model, data, kin, q, ticks, adr, n_poses: int = 24) -> np.ndarray:
    """Points along the robot's capsules [m] at up to ``n_poses`` of the clip's ticks."""
    caps = np.array([model.geom(c.name).id for c in kin.robot.capsules])
    half = model.geom_size[caps, 1]
    pts = []
    for k in np.unique(ticks[np.linspace(0, len(ticks) - 1, min(n_poses, len(ticks))).astype(int)]):
        data.qpos[adr] = q[k]
        mujoco.mj_kinematics(model, data)
        centre, axis = data.geom_xpos[caps], data.geom_xmat[caps].reshape(-1, 3, 3)[:, :, 2]
        for s in np.linspace(-1.0, 1.0, 5):
            pts.append(centre + (s * half)[:, None] * axis)
    return np.concatenate(pts)


def frame_ticks(times: np.ndarray, settings: VideoSettings) -> np.ndarray:
    """Index of the recorded tick shown in each video frame, shape (nframes,).

    Raises:
        RenderError: more than :data:`MAX_FRAMES` frames.
    """
    times = np.asarray(times, dtype=float)
    duration = times[-1] - times[0]
    frames = duration / settings.speed * settings.fps
    if not frames < MAX_FRAMES:  # also NaN
        raise RenderError(
            f"a clip of {duration:.1f} s simulated at speed {settings.speed:g} and "
            f"{settings.fps} frames/s has {frames:.3g} frames, more than {MAX_FRAMES}; "
            "raise the speed or lower the fps"
        )
    n = max(1, int(math.floor(frames)) + 1)
    t = times[0] + np.arange(n) * settings.speed / settings.fps
    return np.clip(np.searchsorted(times, t - 1e-9), 0, len(times) - 1)


# complexity 19: per tick the moving goal, the obstacles, the trail and the contact highlight
def render_frames(
    scene: Scene,
    traj,
    settings: VideoSettings = VideoSettings(),
    *,
    result=None,
    progress: bool = False,
):
    """Yield the video frames of a recorded episode, each (height, width, 3) uint8 (for
    ``mediapy.show_video``: mediapy's ffmpeg is set up here, :func:`configure_ffmpeg`)."""
    configure_ffmpeg()
    model = scene.model
    data = mujoco.MjData(model)
    kin = Kinematics(model, scene.scenario.robot_description)
    adr = kin.joint_qpos_adr
    series = traj.arrays()
    q, times = series["q"], series["time"]
    # the path of the TCP (the point the goal applies to: the flange without a tool)
    flange = series["tcp"] if len(series["tcp"]) == len(times) else series["flange"]
    if len(times) == 0:
        return
    motion = scene.motion  # a moving goal and moving obstacles are replayed from their paths
    goals = series["goal"] if len(series["goal"]) == len(times) else None
    gquats = series["goal_quat"] if len(series["goal_quat"]) == len(times) else None
    goal_pos = np.asarray(scene.scenario.goal.position, dtype=float)
    goal_rot = scene.scenario.goal.matrix()[:3, :3]
    ticks = frame_ticks(times, settings)
    robot_geoms = set(np.flatnonzero(model.geom_contype == 1).tolist())
    obstacle_geoms = set(np.flatnonzero(model.geom_contype == 2).tolist())
    option = mujoco.MjvOption()
    option.flags[mujoco.mjtVisFlag.mjVIS_CONTACTPOINT] = True
    option.geomgroup[:] = [1, 1, 1, 0, 0, 0]  # floor, obstacles, visual robot; not collision
    contacts_so_far = 0
    last_tick = -1
    bar = _progress(len(ticks)) if progress else None
    events = list(getattr(traj, "events", []))

    box = overlay_layout(scene, traj, settings, result=result) if settings.overlay else None
    with _renderer(model, settings) as r:
        for n, k in enumerate(ticks):
            data.qpos[adr] = q[k]
            scene.move(data, float(times[k]))
            if goals is not None:  # the goal where it was at this tick
                goal_pos = goals[k]
                if gquats is not None:
                    goal_rot = quat_to_matrix(gquats[k])
            if scene.goal_mocap >= 0 and motion.goal_path is None:  # a teleoperated goal
                data.mocap_pos[scene.goal_mocap] = goal_pos
                if gquats is not None:
                    data.mocap_quat[scene.goal_mocap] = gquats[k]
            mujoco.mj_forward(model, data)
            for j in range(last_tick + 1, k + 1):
                contacts_so_far += int(series["contacts"][j])
            last_tick = max(last_tick, k)
            r.update_scene(data, camera=settings.camera, scene_option=option)
            scn = r.scene
            touching = set()
            for c in data.contact[: data.ncon]:
                pair = {int(c.geom1), int(c.geom2)}
                if pair & robot_geoms and pair & obstacle_geoms:
                    touching |= pair
                    _add_geom(
                        scn,
                        mujoco.mjtGeom.mjGEOM_SPHERE,
                        [0.025, 0, 0],
                        c.pos,
                        np.eye(3),
                        CONTACT_RGBA,
                    )
            if touching:
                body_of = model.geom_bodyid
                bodies = {int(body_of[g]) for g in touching if g in robot_geoms}
                for i in range(scn.ngeom):
                    g = scn.geoms[i]
                    if g.objtype == mujoco.mjtObj.mjOBJ_GEOM and (
                        g.objid in touching
                        or (0 <= g.objid < model.ngeom and int(body_of[g.objid]) in bodies)
                    ):
                        g.rgba[:] = CONTACT_RGBA
            _add_geom(
                scn,
                mujoco.mjtGeom.mjGEOM_SPHERE,
                [0.02, 0, 0],
                flange[0],
                np.eye(3),
                (0.1, 0.3, 1.0, 1),
            )
            _add_geom(
                scn,
                mujoco.mjtGeom.mjGEOM_SPHERE,
                [0.02, 0, 0],
                goal_pos,
                np.eye(3),
                (1.0, 0.1, 0.1, 1),
            )
            _add_frame(scn, goal_pos, goal_rot)
            kin.update(q[k])
            _add_frame(scn, kin.tcp_pos(), kin.tcp_mat())
            path = flange[: k + 1]
            if len(path) > settings.max_path_points:
                path = path[np.linspace(0, len(path) - 1, settings.max_path_points).astype(int)]
            for a, b in zip(path[:-1], path[1:]):
                _add_connector(scn, mujoco.mjtGeom.mjGEOM_LINE, 3.0, a, b, (0, 0, 0, 1))
            frame = r.render()
            if box is not None:
                shown = [e for e in events if e[0] <= times[k]]
                lines = _overlay_lines(
                    times[k],
                    _step_at(scene, times, k, result),
                    float(np.linalg.norm(goal_pos - flange[k])),
                    float(np.min(series["clearance"][: k + 1])),
                    contacts_so_far,
                    shown[-1] if shown else None,
                    result.outcome if result is not None and n == len(ticks) - 1 else None,
                )
                frame = _draw_overlay(frame, lines, box)
                if touching:
                    frame = _contact_banner(frame)
            if bar:
                bar.update(1)
            yield frame
    if bar:
        bar.close()


def _step_at(scene: Scene, times: np.ndarray, k: int, result) -> int:
    """The planner step shown at recorded tick ``k``."""
    period = max(scene.scenario.simulation.control_period, 1e-9)
    step = int(round((times[k] - times[0]) / period))
    return step if result is None else min(step, result.steps)


def overlay_layout(
    scene: Scene, traj, settings: VideoSettings = VideoSettings(), *, result=None
) -> OverlayBox | None:
    """Where the text overlay of a clip goes (None: the episode recorded nothing).

    The box has room for every line the clip shows (fixed for the clip) and sits in the corner
    (:data:`OVERLAY_CORNERS`) where it hides the least over the whole clip: the start and goal
    markers if any corner allows, then the fewest points of the TCP's path, of the arm (along
    its capsules, at up to 24 of the clip's ticks) and of the obstacles.
    """
    model = scene.model
    data = mujoco.MjData(model)
    kin = Kinematics(model, scene.scenario.robot_description)
    adr = kin.joint_qpos_adr
    series = traj.arrays()
    q, times = series["q"], series["time"]
    if len(times) == 0:
        return None
    flange = series["tcp"] if len(series["tcp"]) == len(times) else series["flange"]
    goal_pos = np.asarray(scene.scenario.goal.position, dtype=float)
    ticks = frame_ticks(times, settings)
    events = list(getattr(traj, "events", []))
    outcome = None if result is None else result.outcome
    dists = np.linalg.norm(goal_pos - flange, axis=1)
    total = int(np.sum(series["contacts"]))
    sample = _overlay_lines(
        times[-1], _step_at(scene, times, len(times) - 1, result), float(dists.max()), 0.0, total
    )
    sample += [f"{e[1]} at {e[0]:.2f} s" for e in events]
    sample += [] if outcome is None else [str(outcome)]
    box = overlay_box(sample, settings)
    n_lines = 2 + bool(events) + (outcome is not None)
    box = replace(box, height=box.line_height * n_lines + box.pad)

    path = flange[ticks[np.linspace(0, len(ticks) - 1, min(200, len(ticks))).astype(int)]]
    arm = _arm_points(model, data, kin, q, ticks, adr)
    data.qpos[adr] = q[ticks[0]]
    mujoco.mj_forward(model, data)  # the cameras' and obstacles' poses
    solid = (model.geom_contype == 2) & (model.geom_type != mujoco.mjtGeom.mjGEOM_PLANE)
    centre, extent = data.geom_xpos[solid], 0.7 * model.geom_rbound[solid]
    offsets = np.vstack([np.zeros(3), np.eye(3), -np.eye(3)])
    obstacles = (centre[:, None, :] + extent[:, None, None] * offsets[None]).reshape(-1, 3)
    pts = np.concatenate([[flange[0], goal_pos], path, arm, obstacles])
    w = _HIDE_WEIGHTS
    weights = np.concatenate(
        [
            [w["marker"]] * 2,
            np.full(len(path), w["path"]),
            np.full(len(arm), w["arm"]),
            np.full(len(obstacles), w["obstacle"]),
        ]
    )
    uv, front = project_points(model, data, settings.camera, settings.width, settings.height, pts)
    return choose_corner(box, uv[front], weights[front], margin=0.02 * settings.height)


def _contact_banner(frame: np.ndarray) -> np.ndarray:
    """A red border: a contact is impossible to miss."""
    out = frame.copy()
    b = max(3, frame.shape[0] // 60)
    out[:b], out[-b:], out[:, :b], out[:, -b:] = (255, 0, 0), (255, 0, 0), (255, 0, 0), (255, 0, 0)
    return out


def _progress(total: int):
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(
        total=total, desc="rendering", unit="frame", file=sys.stderr, leave=False, disable=None
    )  # None: no bar when stderr is not a terminal (logs, CI)


def configure_ffmpeg() -> str:
    """Point mediapy at imageio-ffmpeg's ffmpeg binary (the one apf-mj's videos are written and
    read with: no system ffmpeg needed); returns its path. Called by this module's functions;
    call it yourself before ``mediapy.show_video`` when no apf-mj rendering came first."""
    import imageio_ffmpeg
    import mediapy

    path = imageio_ffmpeg.get_ffmpeg_exe()
    mediapy.set_ffmpeg(path)
    return path


_ffmpeg = configure_ffmpeg

if "mediapy" in sys.modules:  # already paid for: configure it now
    configure_ffmpeg()


def read_video(path) -> np.ndarray:
    """Decode a video file to frames, shape (n, height, width, 3), with imageio-ffmpeg's ffmpeg."""
    import mediapy

    _ffmpeg()
    return mediapy.read_video(str(path))


# complexity 13 (mccabe; ruff 12): a try per way ffmpeg can fail, each its own message
def write_video(
    path,
    scene: Scene,
    traj,
    settings: VideoSettings = VideoSettings(),
    *,
    result=None,
    progress: bool = True,
) -> RenderStats:
    """Render a recorded episode to an H.264 MP4 at ``path``; returns frames and timing.

    Raises:
        RenderError: rendering is impossible, or ``path`` cannot be written ("cannot write PATH:
            REASON": a missing or read-only folder, a full disk, ffmpeg failing).
    """
    import mediapy

    _ffmpeg()
    path = Path(path)
    check_writable(path, RenderError)
    times = traj.arrays()["time"]
    if len(times):
        frame_ticks(times, settings)  # too many frames: say so before ffmpeg starts
    t0 = time.perf_counter()
    n = 0
    frames = render_frames(scene, traj, settings, result=result, progress=progress)
    writer = mediapy.VideoWriter(
        path, shape=(settings.height, settings.width), fps=settings.fps, codec="h264"
    )
    try:
        writer.__enter__()
    except (OSError, RuntimeError) as exc:
        raise _cannot_write(path, exc) from None
    try:
        for frame in frames:
            try:
                writer.add_image(frame)
            except (OSError, RuntimeError) as exc:  # ffmpeg died: a full disk, ...
                raise _cannot_write(path, _ffmpeg_error(writer, exc)) from None
            n += 1
    except BaseException:
        frames.close()
        try:
            writer.close()
        except Exception:  # the first error is the one to report
            pass
        raise
    try:
        writer.close()
    except (OSError, RuntimeError) as exc:
        raise _cannot_write(path, exc) from None
    return RenderStats(n, time.perf_counter() - t0, str(path))


def _cannot_write(path, exc: BaseException) -> RenderError:
    return cannot_write(path, exc, RenderError)


def _ffmpeg_error(writer, exc: BaseException) -> BaseException:
    """ffmpeg's own message when its pipe broke (it exited), else ``exc``."""
    if isinstance(exc, BrokenPipeError):
        try:
            writer.close()
        except RuntimeError as err:
            return err
        except Exception:
            pass
    return exc
