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

from .errors import ApfMjError, ScenarioError, check_writable, writing

if TYPE_CHECKING:  # the heavy modules load when a function runs (a fast `apf-mj --help`)
    from .episode import EpisodeResult, Trajectory
    from .render import RenderStats, VideoSettings
    from .scenario import Scenario
    from .sweep import Sweep

__all__ = [
    "PAPER_SCENARIOS",
    "EpisodeRun",
    "demo",
    "render_scenario",
    "run_scenario",
    "scene_summary",
    "sweep_failure_videos",
]

#: The scenarios of ``apf-mj demo``: the paper's Tables 2 and 3.
PAPER_SCENARIOS = ("paper_sphere", "paper_gantry")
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


def _numbered(path: Path, index: int, many: bool) -> Path:
    return path.with_name(f"{path.stem}_start{index}{path.suffix}") if many else path


def _load(scenario_or_path, overrides) -> tuple[Scenario, Any]:
    """The scenario, and how its errors name it (the path as given, else its file)."""
    from .scenario import Scenario, load_scenario

    if isinstance(scenario_or_path, Scenario):
        if overrides:
            raise ApfMjError("overrides apply to a scenario file, not to a Scenario")
        return scenario_or_path, scenario_or_path.path
    return load_scenario(scenario_or_path, overrides), scenario_or_path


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
    )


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
) -> list[EpisodeRun]:
    from .episode import run_episode
    from .scene import build_scene

    starts = scenario.start_configurations()
    indices = range(len(starts)) if start is None else [start]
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
        )
        run = EpisodeRun(scenario, i, result, traj)
        runs.append(run)
        if trajectory:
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
            from .plots import plot_episode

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
    """Run a scenario's episodes and render them: to ``video``, else ``OUT/NAME.mp4`` (NAME the
    scenario's name), with the plots beside it. Otherwise as :func:`run_scenario`."""
    scenario, label = _load(scenario_or_path, overrides)
    if not video:
        video = _child(Path(out), f"{scenario.name}.mp4")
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
    """The main job: the paper's two scenarios (:data:`PAPER_SCENARIOS`), each summarised
    (``on_summary`` gets :func:`scene_summary`'s text), run and rendered to ``OUT/NAME.mp4`` with
    its plots. True when every episode reached its goal."""
    from .scenario import SCENARIO_DIR

    ok = True
    for name in PAPER_SCENARIOS:
        path = str(SCENARIO_DIR / f"{name}.toml")
        text = scene_summary(path)
        if on_summary is not None:
            on_summary(text)
        runs = run_scenario(
            path,
            video=Path(out) / f"{name}.mp4",
            video_settings=video_settings,
            on_result=on_result,
            on_output=on_output,
        )
        ok &= all(r.success for r in runs)
    return ok


def scene_summary(scenario_or_path) -> str:
    """A scenario's scene in a few lines: the model's size, the obstacles, each start's flange
    pose, clearance and contacts, the goal."""
    import mujoco
    import numpy as np

    from .clearance import min_clearance
    from .kinematics import Kinematics
    from .rotations import matrix_to_euler_zyx
    from .scene import build_scene

    scenario, _ = _load(scenario_or_path, None)
    scene = build_scene(scenario)
    m = scene.model
    kin = Kinematics(m)
    lines = [f"scenario {scenario.name}: {scenario.description}".rstrip(": ")]
    lines.append(
        f"  model: {m.nbody} bodies, {m.njnt} joints, {m.ngeom} geoms, {m.nmesh} meshes, "
        f"{m.nu} actuators, {m.nsensor} sensors, timestep {m.opt.timestep} s"
    )
    for i, o in enumerate(scenario.obstacles):
        lines.append(f"  obstacle_{i}: {o!r}")
    starts = scenario.start_configurations()
    data = mujoco.MjData(m)
    for k, q in enumerate(starts):
        kin.update(q)
        pos, eul = kin.flange_pos(), matrix_to_euler_zyx(kin.flange_mat())
        clear, cap, _ = min_clearance(kin, scenario.obstacles)
        data.qpos[kin.joint_qpos_adr] = q
        mujoco.mj_forward(m, data)
        lines.append(
            f"  start[{k}] q = {np.round(q, 4).tolist()} -> flange {np.round(pos, 4).tolist()} m, "
            f"ZYX {np.round(eul, 3).tolist()} rad; clearance {clear:.3f} m ({cap}); "
            f"contacts {scene.obstacle_contacts(data)}"
        )
    goal = scenario.goal
    lines.append(
        f"  goal flange {np.round(goal.position, 4).tolist()} m, "
        f"ZYX {np.round(goal.euler_zyx(), 3).tolist()} rad"
    )
    if scenario.goal_q is not None:
        kin.update(scenario.goal_q)
        clear, cap, _ = min_clearance(kin, scenario.obstacles)
        lines.append(
            f"  goal q = {np.round(scenario.goal_q, 4).tolist()}: clearance {clear:.3f} m ({cap})"
        )
    return "\n".join(lines)


def sweep_failure_videos(
    out: str | Path,
    sweep: Sweep | str | Path,
    k: int,
    *,
    video_settings: VideoSettings | None = None,
    on_output: OnOutput | None = None,
) -> list[EpisodeRun]:
    """Replay the first ``k`` failed episodes (by episode, variant, start) of the sweep whose
    results folder is ``out`` and render each to ``OUT/videos/episodeE_variantV_startK.mp4``.

    A failure is an outcome other than reached, error, or an invalid problem (start or goal in
    collision, unreachable). ``on_output(run, "video")`` follows each video.
    """
    from .render import VideoSettings, write_video
    from .sweep import Sweep, load_sweep, read_rows, replay
    from .sweep.results import CSV_NAME

    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    settings = video_settings or VideoSettings()
    failed = [r for r in read_rows(Path(out) / CSV_NAME) if r["outcome"] not in _NOT_FAILURES]
    failed.sort(key=lambda r: (int(r["episode"]), int(r["variant"]), int(r["start_index"])))
    runs = []
    for r in failed[:k]:
        e, v, s = int(r["episode"]), int(r["variant"]), int(r["start_index"])
        scene, sc, result, traj = replay(sweep.path, e, v, s)
        run = EpisodeRun(sc, s, result, traj)
        run.video = Path(out) / "videos" / f"episode{e}_variant{v}_start{s}.mp4"
        run.video_stats = write_video(
            run.video, scene, traj, settings, result=result, progress=False
        )
        runs.append(run)
        if on_output is not None:
            on_output(run, "video")
    return runs
