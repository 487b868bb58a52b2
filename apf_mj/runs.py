"""Running scenarios from Python: episodes with their outputs (trajectory CSV, video, plots), the
paper's demo, a scene's summary and the videos of a sweep's failures.

The command line (:mod:`apf_mj.cli`) parses its options, calls these and prints what they pass to
its callbacks. Every output is checked to be writable (folders made) before any episode runs;
a write that fails raises :class:`~apf_mj.errors.ApfMjError` ``cannot write PATH: REASON``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .checks import fail
from .errors import ApfMjError, ApfMjTypeError, ScenarioError, check_writable, writing

if TYPE_CHECKING:  # the heavy modules load when a function runs (a fast `apf-mj --help`)
    from .episode import EpisodeResult, Trajectory
    from .render import RenderStats, VideoSettings
    from .scenario import Scenario
    from .sweep import Sweep

__all__ = [
    "MOVING_SCENARIOS",
    "PAPER_SCENARIOS",
    "EpisodeRun",
    "demo",
    "failure_video_name",
    "output_stem",
    "render_scenario",
    "run_scenario",
    "scene_summary",
    "sweep_failure_videos",
]

#: The scenarios of ``apf-mj demo``: the paper's Tables 2 and 3.
PAPER_SCENARIOS = ("paper_sphere", "paper_gantry")
#: The moving scenes of the main job: what a reactive planner is for (:ref:`moving`).
MOVING_SCENARIOS = ("teleop_gantry", "moving_table", "crossing_sphere")
#: Outcomes that are no failure of the planner (``sweep_failure_videos`` skips them).
_NOT_FAILURES = ("reached", "start_in_collision", "goal_in_collision", "unreachable", "error")


@dataclass
class EpisodeRun:
    """One episode that :func:`run_scenario` ran: its result, its time series (None unless it was
    recorded) and the files written for it."""

    scenario: Scenario
    start_index: int
    result: EpisodeResult
    trajectory: Trajectory | None = field(default=None, repr=False)
    trajectory_csv: Path | None = None  # the CSV its rows were written to (one for all starts)
    video: Path | None = None
    video_stats: RenderStats | None = None
    plots: list[Path] = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.result.success


OnResult = Callable[[EpisodeRun], Any]
OnOutput = Callable[[EpisodeRun, str], Any]


def _child(folder: Path, filename: str) -> Path:
    """``folder / filename``, checked to stay in ``folder`` (filename comes from a scenario)."""
    out = folder / filename
    if Path(filename).name != filename or filename in ("", ".", "..") or out.parent != folder:
        raise ApfMjError(f"{filename!r} is not a plain file name: it would leave {folder}")
    return out


def output_stem(scenario: Scenario, *, mode: str = "physics", camera: str | None = None) -> str:
    """The file name (without suffix) of a scenario's rendered outputs, saying what they show:
    ``NAME``, then ``_ALGORITHM`` when the planner is not the paper's ("apf"), ``_kinematic`` in
    kinematic mode and ``_CAMERA`` for a camera other than the default ("three_quarter"), e.g.
    ``paper_gantry``, ``paper_gantry_gantry_axis``, ``paper_gantry_mink_kinematic_top``. So
    ``apf-mj render`` with another camera, mode or planner does not overwrite the demo's video.
    Other overrides (``--set planner.escape=false``) do not change it: name the file
    (``--video``) to keep both."""
    from .render import VideoSettings

    parts = [scenario.name]
    if scenario.planner.algorithm != "apf":
        parts.append(scenario.planner.algorithm)
    if mode != "physics":
        parts.append(mode)
    if camera is not None and camera != VideoSettings.camera:
        parts.append(camera)
    return "_".join(parts)


def failure_video_name(episode: int, variant: int, label: str, start: int) -> str:
    """``episodeE_variantV_LABEL_startK.mp4``: a sweep's failure video, named after its row and
    its variant's label (``algorithm=apf,escape=false`` -> ``algorithm-apf_escape-false``; other
    characters than letters, digits, ``.`` and ``-`` become ``-``, at most 80 of them)."""
    import re

    tag = label.replace("=", "-").replace(",", "_")
    tag = re.sub(r"[^A-Za-z0-9._-]", "-", tag).strip("._-")[:80] or "default"
    return f"episode{episode}_variant{variant}_{tag}_start{start}.mp4"


def _numbered(path: Path, index: int, many: bool) -> Path:
    return path.with_name(f"{path.stem}_start{index}{path.suffix}") if many else path


def _load(scenario_or_path, overrides) -> tuple[Scenario, Any]:
    """The scenario, and how its errors name it (the path as given, else its file)."""
    from .readers.scenario import as_scenario
    from .scenario import Scenario

    scenario = as_scenario(scenario_or_path, "scenario_or_path", overrides)
    return scenario, (scenario.path if isinstance(scenario_or_path, Scenario) else scenario_or_path)


def run_scenario(
    scenario_or_path,
    *,
    overrides: dict[str, Any] | None = None,
    start: int | None = None,
    mode: str = "physics",
    trajectory: str | Path | None = None,
    video: str | Path | None = None,
    plots: str | Path | None = None,
    video_settings: VideoSettings | None = None,
    record: bool = False,
    progress: bool = True,
    on_result: OnResult | None = None,
    on_output: OnOutput | None = None,
    realtime: float | None = None,
) -> list[EpisodeRun]:
    """Run a scenario's episodes (every start, or only ``start``) and write their outputs.

    Args:
        scenario_or_path: a :class:`~apf_mj.scenario.Scenario`, or a scenario file (a bare name
            looks in ``scenarios/``) read with ``overrides`` ({dotted key: value}).
        start: the index of the one start configuration to run (default: all of them).
        mode: "physics" or "kinematic".
        trajectory: a CSV file for the time series of every episode (``episode`` column).
        video: an MP4 file (``NAME_startI.mp4`` for each start when several run), rendered with
            ``video_settings``; its plots go beside it.
        plots: a folder for ``NAME_joints.png`` and ``NAME_distances.png``.
        record: keep each episode's time series (always when an output needs it).
        progress: a progress bar on stderr while rendering.
        on_result: called with each :class:`EpisodeRun` once its episode ran (and its trajectory
            rows were written).
        on_output: called with the run and "video" or "plots" once that output is written.
        realtime: pace each episode to the wall clock at this speed and count its missed ticks
            (:func:`apf_mj.episode.run_episode`); None: as fast as it goes.

    Raises:
        ScenarioError: a bad scenario, or a ``start`` that is not a start index.
        ApfMjError: an output that cannot be written (checked before any episode runs).
    """
    scenario, label = _load(scenario_or_path, overrides)
    return _run(
        scenario,
        label,
        start=start,
        mode=mode,
        trajectory=trajectory,
        video=video,
        plots=plots,
        video_settings=video_settings,
        record=record,
        progress=progress,
        on_result=on_result,
        on_output=on_output,
        realtime=realtime,
    )


# complexity 14: the start check, then a branch per optional output (trajectory, video, plots)
def _run(
    scenario,
    label,
    *,
    start,
    mode,
    trajectory,
    video,
    plots,
    video_settings,
    record,
    progress,
    on_result,
    on_output,
    realtime=None,
) -> list[EpisodeRun]:
    from .episode import run_episode
    from .scene import build_scene

    starts = scenario.start_configurations()
    if start is not None and (isinstance(start, bool) or not isinstance(start, (int, np.integer))):
        fail("start", "a start index (a whole number) or None", start, ApfMjTypeError)
    indices = range(len(starts)) if start is None else [int(start)]
    if start is not None and not 0 <= start < len(starts):
        raise ScenarioError(label, "--start", f"an index below {len(starts)}", start)
    if video and video_settings is None:
        from .render import VideoSettings

        video_settings = VideoSettings()
    many = len(indices) > 1
    # Every output can be written (folders made) before any episode runs.
    if trajectory:
        check_writable(trajectory)
    if video:
        check_writable(_numbered(Path(video), indices[0], many))
    if plots:
        check_writable(_child(Path(plots), f"{scenario.name}_joints.png"))
    scene = build_scene(scenario)
    runs = []
    for n, i in enumerate(indices):
        result, traj = run_episode(
            scenario,
            starts[i],
            start_index=i,
            mode=mode,
            scene=scene,
            record=bool(record or trajectory or video or plots),
            realtime=realtime,
        )
        run = EpisodeRun(scenario, i, result, traj)
        runs.append(run)
        if trajectory:
            assert traj is not None  # recorded: an output needs it
            with writing(trajectory):
                traj.write_csv(trajectory, episode=i, append=n > 0)
            run.trajectory_csv = Path(trajectory)
        if on_result is not None:
            on_result(run)
        if video:
            from .render import write_video

            run.video = _numbered(Path(video), i, many)
            run.video_stats = write_video(
                run.video, scene, traj, video_settings, result=result, progress=progress
            )
            if on_output is not None:
                on_output(run, "video")
        if plots or video:
            from .report.plots import plot_episode

            out_dir = Path(plots) if plots else Path(video).parent
            stem = _numbered(
                Path(video).with_suffix("") if video else _child(out_dir, scenario.name), i, many
            ).name
            with writing(out_dir):
                run.plots = plot_episode(traj, result, scenario, out_dir, stem)
            if on_output is not None:
                on_output(run, "plots")
    return runs


def render_scenario(
    scenario_or_path,
    *,
    out: str | Path = "videos",
    video: str | Path | None = None,
    overrides: dict[str, Any] | None = None,
    start: int | None = None,
    mode: str = "physics",
    video_settings: VideoSettings | None = None,
    progress: bool = True,
    on_result: OnResult | None = None,
    on_output: OnOutput | None = None,
) -> list[EpisodeRun]:
    """Run a scenario's episodes and render them: to ``video``, else ``OUT/STEM.mp4`` with STEM
    :func:`output_stem` (``paper_gantry.mp4``; ``paper_gantry_gantry_axis.mp4`` with another
    camera, ...), with the plots beside it. Otherwise as :func:`run_scenario`."""
    scenario, label = _load(scenario_or_path, overrides)
    if not video:
        camera = video_settings.camera if video_settings is not None else None
        video = _child(Path(out), f"{output_stem(scenario, mode=mode, camera=camera)}.mp4")
    return _run(
        scenario,
        label,
        start=start,
        mode=mode,
        trajectory=None,
        video=video,
        plots=None,
        video_settings=video_settings,
        record=False,
        progress=progress,
        on_result=on_result,
        on_output=on_output,
    )


def demo(
    out: str | Path = "videos",
    video_settings: VideoSettings | None = None,
    *,
    on_summary: Callable[[str], Any] | None = None,
    on_result: OnResult | None = None,
    on_output: OnOutput | None = None,
) -> bool:
    """The main job: the paper's two scenarios (:data:`PAPER_SCENARIOS`), then the moving scenes
    (:data:`MOVING_SCENARIOS`), each summarised (``on_summary`` gets :func:`scene_summary`'s
    text), run and rendered to ``OUT/NAME.mp4`` with its plots (``OUT/NAME_CAMERA.mp4`` for
    another camera: :func:`output_stem`). True when every episode reached its goal."""
    from .scenario import SCENARIO_DIR, load_scenario

    camera = video_settings.camera if video_settings is not None else None
    ok = True
    for name in (*PAPER_SCENARIOS, *MOVING_SCENARIOS):
        path = str(SCENARIO_DIR / f"{name}.toml")
        text = scene_summary(path)
        if on_summary is not None:
            on_summary(text)
        stem = output_stem(load_scenario(path), camera=camera)
        runs = run_scenario(
            path,
            video=Path(out) / f"{stem}.mp4",
            video_settings=video_settings,
            on_result=on_result,
            on_output=on_output,
        )
        ok &= all(r.success for r in runs)
    return ok


def scene_summary(scenario_or_path) -> str:
    """A scenario's scene in a few lines: the model's size, the obstacles, each start's flange
    (or TCP) pose, clearance and contacts, the goal."""
    import mujoco

    from .clearance import min_clearance
    from .kinematics import Kinematics
    from .rotations import matrix_to_euler_zyx
    from .scene import build_scene

    scenario, _ = _load(scenario_or_path, None)
    scene = build_scene(scenario)
    m = scene.model
    kin = Kinematics(m, scenario.robot_description)
    lines = [f"scenario {scenario.name}: {scenario.description}".rstrip(": ")]
    lines.append(
        f"  model: {m.nbody} bodies, {m.njnt} joints, {m.ngeom} geoms, {m.nmesh} meshes, "
        f"{m.nu} actuators, {m.nsensor} sensors, timestep {m.opt.timestep} s"
    )
    lines += _robot_lines(scenario.robot_description)
    paths = scenario.obstacle_paths or (None,) * len(scenario.obstacles)
    for i, o in enumerate(scenario.obstacles):
        moving = paths[i]
        lines.append(
            f"  obstacle_{i}: {o!r}"
            + (
                ""
                if moving is None
                else f", moving along {len(moving)} waypoints from t = {moving.times[0]:g} s to "
                f"{moving.duration:g} s"
            )
        )
    if scenario.goal_path is not None:
        gp = scenario.goal_path
        lines.append(
            f"  the goal moves along {len(gp)} waypoints from t = {gp.times[0]:g} s to "
            f"{gp.duration:g} s; below, where it ends"
        )
    starts = scenario.start_configurations()
    data = mujoco.MjData(m)
    point = "flange" if scenario.tool is None else "TCP"
    for k, q in enumerate(starts):
        kin.update(q)
        pos, eul = kin.tcp_pos(), matrix_to_euler_zyx(kin.tcp_mat())
        clear, cap, _ = min_clearance(kin, scenario.obstacles)
        data.qpos[kin.joint_qpos_adr] = q
        mujoco.mj_forward(m, data)
        lines.append(
            f"  start[{k}] q = {np.round(q, 4).tolist()} -> {point} {np.round(pos, 4).tolist()} m, "
            f"ZYX {np.round(eul, 3).tolist()} rad; clearance {clear:.3f} m ({cap}); "
            f"contacts {scene.obstacle_contacts(data)} (self {scene.self_contacts(data)})"
        )
    goal = scenario.goal
    lines.append(
        f"  goal {point} {np.round(goal.position, 4).tolist()} m, "
        f"ZYX {np.round(goal.euler_zyx(), 3).tolist()} rad"
    )
    if scenario.goal_q is not None:
        kin.update(scenario.goal_q)
        clear, cap, _ = min_clearance(kin, scenario.obstacles)
        lines.append(
            f"  goal q = {np.round(scenario.goal_q, 4).tolist()}: clearance {clear:.3f} m ({cap})"
        )
    return "\n".join(lines)


def _robot_lines(robot) -> list[str]:
    """A robot read from a file: where from, its capsules' fit to the file's collision
    geometry (excess volume: the capsule over the shape it encloses), what the loader noted."""
    if not robot.source:
        return []
    lines = [
        f"  robot {robot.name}: {robot.njoints} joints from {robot.source}; MuJoCo checks its "
        f"{len(robot.collision_geoms)} collision geoms, the planner {len(robot.capsules)} capsules"
    ]
    if robot.capsule_excess:
        excess = [f"{c.name} +{100 * e:.0f}%" for c, e in zip(robot.capsules, robot.capsule_excess)]
        lines.append("  capsule excess volume: " + ", ".join(excess))
    lines += [f"  note: {n}" for n in robot.notes]
    return lines


def sweep_failure_videos(
    out: str | Path,
    sweep: Sweep | str | Path,
    k: int,
    *,
    video_settings: VideoSettings | None = None,
    on_output: OnOutput | None = None,
    per_variant: bool = False,
) -> list[EpisodeRun]:
    """Replay the first ``k`` failed episodes (by episode, variant, start; with
    ``per_variant``, the first ``k`` of each variant) of the sweep whose
    results folder is ``out`` and render each to ``OUT/videos/episodeE_variantV_LABEL_startK.mp4``
    (:func:`failure_video_name`: LABEL is the variant's, e.g. ``algorithm-apf_escape-false``).

    A failure is an outcome other than reached, error, or an invalid problem (start or goal in
    collision, unreachable). ``on_output(run, "video")`` follows each video.
    """
    from .render import VideoSettings, write_video
    from .sweep import Sweep, load_sweep, replay
    from .sweep.results import read_folder

    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    if sweep.path is None:
        raise ApfMjError("the failures of a sweep are replayed from its file: this one has none")
    settings = video_settings or VideoSettings()
    videos = Path(out) / "videos"
    if videos.is_symlink():
        raise ApfMjError(
            f"cannot write {videos}: it is a symbolic link (apf-mj never follows links inside "
            "a results folder)"
        )
    seen: list[dict | None] = []  # the failed rows alone are held (a folder may have millions)

    def collector(header: list[str]):
        at = header.index("outcome")
        return lambda cells: seen.append(
            dict(zip(header, cells)) if cells[at] not in _NOT_FAILURES else None
        )

    ix, meta = read_folder(out, collector=collector)
    if isinstance(meta.get("seed"), int) and meta["seed"] != sweep.seed:
        sweep = sweep.with_seed(meta["seed"])  # the folder was run with --seed
    failed = [r for r, kept in zip(seen, ix.kept) if kept and r is not None]
    failed.sort(key=lambda r: (int(r["episode"]), int(r["variant"]), int(r["start_index"])))
    if per_variant:
        count: dict[str, int] = {}
        chosen = []
        for r in failed:
            count[r["variant"]] = count.get(r["variant"], 0) + 1
            if count[r["variant"]] <= k:
                chosen.append(r)
    else:
        chosen = failed[:k]
    runs = []
    for r in chosen:
        e, v, s = int(r["episode"]), int(r["variant"]), int(r["start_index"])
        scene, sc, result, traj = replay(sweep, e, v, s)
        run = EpisodeRun(sc, s, result, traj)
        name = failure_video_name(e, v, sweep.variant_label(v), s)
        run.video = Path(out) / "videos" / name
        run.video_stats = write_video(
            run.video, scene, traj, settings, result=result, progress=False
        )
        runs.append(run)
        if on_output is not None:
            on_output(run, "video")
    return runs
