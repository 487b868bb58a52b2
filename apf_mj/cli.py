"""The ``apf-mj`` command line. Exit codes: 0 success, 1 a run that failed, 2 bad input."""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

from .errors import ApfMjError

__all__ = ["main"]


def _cmd_scene(args) -> int:
    from .errors import check_writable, writing

    out = Path(args.xml) if args.xml else None
    if out is not None:
        check_writable(out)  # before the work
    from .runs import scene_summary

    print(scene_summary(args.scenario))
    if out is not None:
        from .outputs import write_atomic
        from .scenario import load_scenario
        from .scene import build_scene

        xml = build_scene(load_scenario(args.scenario)).to_xml()
        with writing(out):
            write_atomic(out, xml)
        print(f"wrote {out}")
    return 0


def _cmd_check(args) -> int:
    """Load each file as ``run`` and ``sweep`` would, and compile its scene (MuJoCo's compiler
    refuses what no bound caught: check accepts only what run can build)."""
    from .scenario import load_scenario, read_toml, resolve_path
    from .scene import build_scene
    from .sweep import load_sweep

    for path in args.scenarios:
        doc = read_toml(resolve_path(path))
        if "parts" in doc:  # a sweep set names its parts (apf_mj.sweep.sets)
            from .sweep.sets import load_sweep_set

            st = load_sweep_set(path)
            for part in st.parts:
                build_scene(load_sweep(part).base)
            print(f"{path}: ok (sweep set {st.name}, {len(st.parts)} sweeps)")
        elif "base" in doc:  # a sweep file names its base scenario
            sw = load_sweep(path)
            build_scene(sw.base)
            print(
                f"{path}: ok (sweep {sw.name}, {sw.episodes} problems, {len(sw.variants)} variants)"
            )
        else:
            s = load_scenario(path)
            build_scene(s)
            print(f"{path}: ok ({s.name}, {len(s.obstacles)} obstacles)")
    return 0


#: Python's spelling of the booleans, accepted by ``--set`` beside TOML's ``true``/``false``.
_PYTHON_BOOLS = {"True": True, "False": False}

SET_HELP = (
    "override a scenario key (repeatable); VALUE is TOML: true/false (Python's True/False "
    'work too), numbers, "strings" (a bare word is a string), [lists], e.g. '
    "--set planner.escape=false --set planner.algorithm=mink"
)


def _parse_overrides(items) -> dict:
    """``KEY=VALUE`` strings -> {KEY: value}. VALUE is read as a TOML value (``true``, ``0.01``,
    ``"mink"``, ``[1, 2]``); Python's ``True``/``False`` are the booleans too; anything else that
    is not TOML is the string itself (``planner.algorithm=mink``)."""
    import sys

    from .errors import ScenarioError
    from .scenario import MAX_NESTING, deep_key_fault

    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib

    out = {}
    for item in items or ():
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ScenarioError(None, item, "KEY=VALUE, e.g. planner.escape=false")
        if raw.strip() in _PYTHON_BOOLS:
            out[key.strip()] = _PYTHON_BOOLS[raw.strip()]
            continue
        if deep_key_fault(raw):  # before the parser, which builds every level (1.7 GB)
            raise ApfMjError(
                f"--set {key.strip()[:100]}: expected a TOML value nested at most "
                f"{MAX_NESTING} deep"
            )
        try:
            out[key.strip()] = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            out[key.strip()] = raw
        except (ValueError, RecursionError) as exc:  # over 4300 digits; [[[[... too deep
            if isinstance(exc, RecursionError):
                why = "nested too deeply"
            elif "digits" in str(exc):  # sys.get_int_max_str_digits(): 4300 by default
                digits = getattr(sys, "get_int_max_str_digits", lambda: 4300)()
                why = f"integers of at most {digits} digits"
            else:
                why = " ".join(str(exc).split())[:120]
            raise ApfMjError(
                f"--set {key.strip()[:100]}: expected a TOML value that can be read ({why})"
            ) from None
    return out


def format_result(r) -> str:
    """A short human-readable summary of an :class:`~apf_mj.episode.EpisodeResult`."""
    t = r.planner_step_us
    lines = [
        f"{r.scenario} [start {r.start_index}] {r.mode}: {r.outcome} ({r.reason})",
        f"  steps {r.steps}, simulated {r.sim_time:.2f} s, final error "
        f"{1000 * r.final_position_error:.1f} mm / {r.final_orientation_error:.4f} rad, "
        f"TCP path {r.path_length:.3f} m",
        f"  robot-obstacle contacts {r.contacts} (floor {r.floor_contacts}, self "
        f"{r.self_contacts}), min clearance "
        f"{r.min_clearance:.4f} m ({r.min_clearance_link or '-'}), max tracking error "
        f"{r.max_tracking_error:.4f} rad",
    ]
    if t["p50"] is not None:
        lines.append(
            f"  local minima {r.local_minima}, escapes {r.escapes}; planner step p50 "
            f"{t['p50']:.0f} us, p99 {t['p99']:.0f} us; wall {r.wall_time:.2f} s"
        )
    if r.tracking_error_p50 is not None:
        lines.append(
            f"  tracking the moving goal (after the first second): error p50 "
            f"{1000 * r.tracking_error_p50:.1f} mm, p95 {1000 * r.tracking_error_p95:.1f} mm, "
            f"lag {1000 * r.tracking_lag:.0f} ms"
        )
    if r.missed_ticks is not None:
        lines.append(f"  paced to the wall clock: {r.missed_ticks} ticks missed their period")
    return "\n".join(lines)


def _video_settings(args):
    from .render import VideoSettings

    try:
        return VideoSettings(
            camera=args.camera,
            width=args.width,
            height=args.height,
            fps=args.fps,
            speed=args.speed,
            preset=args.preset,
        )
    except ValueError as exc:
        from .errors import ApfMjError

        raise ApfMjError(f"video options: {exc}") from None


def _printer(args, settings=None):
    """The callbacks of :func:`apf_mj.runs.run_scenario` that print what the command prints: a
    summary (or a JSON line) per episode, then its video and plots lines."""
    import json

    def on_result(run) -> None:
        r = run.result
        print(json.dumps(r.to_dict()) if args.json else format_result(r), flush=True)

    def on_output(run, what: str) -> None:
        if args.json:
            return
        if what == "video":
            stats = run.video_stats
            print(
                f"  video {run.video} ({settings.camera} camera, {run.result.mode}, "
                f"{run.scenario.planner.algorithm}): {stats.frames} frames "
                f"{settings.width}x{settings.height} in {stats.seconds:.1f} s "
                f"({stats.fps:.1f} frames/s rendered)"
            )
        else:
            print("  plots " + ", ".join(str(p) for p in run.plots))

    return {"on_result": on_result, "on_output": on_output}


def _mode(args) -> str:
    return "kinematic" if args.kinematic else "physics"


def _cmd_run(args) -> int:
    from .runs import run_scenario

    overrides = _parse_overrides(args.set)
    settings = _video_settings(args) if args.video else None
    runs = run_scenario(
        args.scenario,
        overrides=overrides,
        start=args.start,
        mode=_mode(args),
        trajectory=args.trajectory,
        video=args.video,
        plots=args.plots,
        video_settings=settings,
        progress=not args.json,
        realtime=args.realtime,
        **_printer(args, settings),
    )
    if args.trajectory and not args.json:
        print(f"wrote {args.trajectory}")
    return 0 if all(r.success for r in runs) else 1


def _cmd_render(args) -> int:
    from .runs import render_scenario

    overrides = _parse_overrides(args.set)
    args.json = False
    settings = _video_settings(args)
    runs = render_scenario(
        args.scenario,
        out=args.out,
        video=args.video,
        overrides=overrides,
        start=args.start,
        mode=_mode(args),
        video_settings=settings,
        **_printer(args, settings),
    )
    return 0 if all(r.success for r in runs) else 1


def _cmd_view(args) -> int:
    from .scenario import load_scenario
    from .viewer import view_episode

    scenario = load_scenario(args.scenario, _parse_overrides(args.set))
    start = args.start or 0
    n_starts = len(scenario.start_configurations())
    if not 0 <= start < n_starts:
        from .errors import ScenarioError

        raise ScenarioError(args.scenario, "--start", f"an index below {n_starts}", start)
    result = view_episode(
        scenario,
        start,
        mode="kinematic" if args.kinematic else "physics",
        realtime=args.realtime,
        teleop=args.teleop,
    )
    print(format_result(result))
    return 0 if result.success else 1


def _log_to_stderr() -> None:
    """Notes and warnings of the library (logger ``apf_mj``) as ``apf-mj: note: ...`` lines."""
    import logging

    class CliHandler(logging.StreamHandler):
        _apf_mj_cli = True  # one such handler, however often the commands run in a process

        def emit(self, record) -> None:
            self.stream = sys.stderr  # the stderr of now (a caller may have replaced it)
            super().emit(record)

    logger = logging.getLogger("apf_mj")
    if not any(getattr(h, "_apf_mj_cli", False) for h in logger.handlers):
        h = CliHandler(sys.stderr)
        h.setFormatter(logging.Formatter("apf-mj: note: %(message)s"))
        logger.addHandler(h)
        logger.setLevel(logging.INFO)


def _cmd_sweep(args) -> int:
    from .report import write_report
    from .sweep import SweepTerminated, run_sweep

    _log_to_stderr()
    try:
        info = run_sweep(
            args.sweep,
            args.out,
            workers=args.workers,
            episodes=args.episodes,
            backend=args.backend,
            address=args.address,
            progress=not args.quiet,
            retry_errors=args.retry_errors,
            ray_ship_package=args.ray_ship_package,
            seed=args.seed,
        )
    except (SweepTerminated, KeyboardInterrupt) as exc:
        print(stopped_message(exc, args.out), file=sys.stderr)
        return 143 if isinstance(exc, SweepTerminated) else 130
    rate = info.tasks / info.wall_time if info.wall_time > 0 else float("nan")
    print(
        f"{info.tasks} tasks ({info.rows_written} episodes) in {info.wall_time:.1f} s "
        f"({rate:.2f} tasks/s, {info.workers} workers); {info.skipped} already done; "
        f"rows in {info.csv}"
    )
    summary = write_report(args.out)
    _print_summary(summary)
    print(f"report: {Path(args.out) / 'report.md'}")
    if args.video_failures:
        from .runs import sweep_failure_videos

        def on_output(run, what: str) -> None:
            print(
                f"  {run.video}: {run.result.outcome} ({run.scenario.planner.algorithm}), "
                f"{run.video_stats.frames} frames"
            )

        from .sweep.sets import is_sweep_set, set_parts

        if is_sweep_set(args.sweep):  # each part's failures, in the part's folder
            for part in set_parts(args.out) or []:
                out = Path(args.out) / part["name"]
                sweep_failure_videos(
                    out,
                    part["path"],
                    args.video_failures,
                    on_output=on_output,
                    per_variant=args.per_variant,
                )
        else:
            sweep_failure_videos(
                args.out,
                args.sweep,
                args.video_failures,
                on_output=on_output,
                per_variant=args.per_variant,
            )
        write_report(args.out)  # again: report.md and report.html list the videos
        print(f"report (with the videos): {Path(args.out) / 'report.html'}")
    return 0


def stopped_message(exc: BaseException, out) -> str:
    """The line a stopped sweep prints: why (Ctrl-C, a signal) and where its rows are kept."""
    if isinstance(exc, KeyboardInterrupt):
        why = "interrupted by Ctrl-C"  # str(KeyboardInterrupt()) is empty
    else:
        why = " ".join(str(exc).split()) or type(exc).__name__
    return (
        f"apf-mj: sweep stopped ({why}); the finished episodes are kept in "
        f"{Path(out) / 'episodes.csv'}: run the same command to resume"
    )


def _print_summary(summary: dict) -> None:
    for label, s in summary.items():
        if s["success_rate"] is None:
            print(f"  {label}: no valid episode")
            continue
        lo, hi = s["success_ci95"]
        p5 = s["min_clearance_m"]["p5"]
        if s.get("success_feasible_rate") is not None:
            flo, fhi = s["success_feasible_ci95"]
            feasible = (
                f"{s['success_feasible_rate']:.1%} [{flo:.1%}, {fhi:.1%}] of {s['feasible']} "
                "feasible"
            )
        elif s.get("labelled"):
            feasible = "no feasible episode"
        else:
            feasible = "no feasibility labels"
        print(
            f"  {label}: success {s['success_rate']:.1%} [{lo:.1%}, {hi:.1%}] of {s['valid']} "
            f"valid episodes, {feasible}, collisions {s['collision']}, min clearance p5 "
            f"{'-' if p5 is None else f'{p5:.4f} m'}"
        )


def _cmd_report(args) -> int:
    from .report import write_report

    _log_to_stderr()

    summary = write_report(args.dir, plots=not args.no_plots)
    _print_summary(summary)
    print(f"report: {Path(args.dir) / 'report.md'}")
    return 0


def _cmd_export(args) -> int:
    from .sweep.export import export_sorted

    info = export_sorted(args.dir, args.out)
    parts = info["parts"].items() if "parts" in info else [("", info)]
    for name, one in parts:
        for line in one["problems"]:
            print(f"apf-mj: note: {line}", file=sys.stderr)
        left = one["incomplete_rows"] + one["bad_lines"]
        left_out = (
            f"; left out: {one['incomplete_rows']} row(s) of incomplete tasks, "
            f"{one['bad_lines']} bad line(s){', a torn last line' if one['torn_bytes'] else ''}"
            if left or one["torn_bytes"]
            else ""
        )
        print(
            f"{name + ': ' if name else ''}wrote {one['csv']} ({one['rows']} rows of "
            f"{one['tasks']} tasks, sorted by episode, variant, start_index){left_out}"
        )
    return 0


def _cmd_bench(args) -> int:
    from .bench import main as bench_main

    argv = ["--repeats", str(args.repeats), "--sweep-episodes", str(args.sweep_episodes)]
    argv += ["--json"] if args.json else []
    argv += ["--no-sweep"] if args.no_sweep else []
    return bench_main(argv)


def _cmd_feasible(args) -> int:
    import json

    from .global_planning.oracle import check_feasibility
    from .global_planning.validity import ValidityChecker
    from .scenario import load_scenario

    scenario = load_scenario(args.scenario, _parse_overrides(args.set))
    starts = scenario.start_configurations()
    if args.start is not None:
        if not 0 <= args.start < len(starts):
            from .errors import ScenarioError

            raise ScenarioError(
                args.scenario, "--start", f"an index below {len(starts)}", args.start
            )
        indices = [args.start]
    else:
        indices = list(range(len(starts)))
    from .global_planning.oracle import require_ompl

    require_ompl()  # a clear error before any work when OMPL is missing
    checker = ValidityChecker.for_robot(
        scenario.robot_description,
        scenario.obstacles,
        margin=scenario.planner.ompl_margin,
        floor_height=scenario.planner.floor_height,
    )
    ok = True
    for i in indices:
        r = check_feasibility(
            scenario, starts[i], budget=args.budget, seed=args.seed, checker=checker
        )
        ok = ok and r.feasible
        if args.json:
            print(json.dumps({"scenario": scenario.name, "start_index": i, **r.to_dict()}))
        else:
            print(
                f"{scenario.name} [start {i}]: {r.answer} ({r.reason}) in {r.time_ms:.1f} ms, "
                f"{r.states_checked} states checked, margin {r.margin:g} m, seed {r.seed}",
                flush=True,
            )
    return 0 if ok else 1


def _cmd_demo(args) -> int:
    from .runs import demo

    args.json = False
    settings = _video_settings(args)
    ok = demo(args.out, settings, on_summary=print, **_printer(args, settings))
    return 0 if ok else 1


def _int_option(low: int, high: int | None = None):
    """An argparse type: a whole number in [low, high] (no upper bound when high is None)."""
    what = f"a whole number >= {low}" if high is None else f"a whole number in [{low}, {high}]"

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if v < low or (high is not None and v > high):
            raise argparse.ArgumentTypeError(f"expected {what}, got {v}")
        return v

    parse.__name__ = what
    return parse


def _float_option(low: float, high: float):
    """An argparse type: a finite number in [low, high]."""
    what = f"a number in [{low:g}, {high:g}]"

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not low <= v <= high:  # also NaN
            raise argparse.ArgumentTypeError(f"expected {what}, got {text}")
        return v

    parse.__name__ = what
    return parse


def _add_video_options(s) -> None:
    from .render import FPS_RANGE, HEIGHT_RANGE, PRESETS, SPEED_RANGE, WIDTH_RANGE
    from .scene import CAMERAS, OFFSCREEN_SIZE

    width = (WIDTH_RANGE[0], min(WIDTH_RANGE[1], OFFSCREEN_SIZE[0]))
    height = (HEIGHT_RANGE[0], min(HEIGHT_RANGE[1], OFFSCREEN_SIZE[1]))
    g = s.add_argument_group("video")
    g.add_argument(
        "--camera",
        default=CAMERAS[0],
        choices=CAMERAS,
        help=f"the scene camera that films it (default {CAMERAS[0]}; another one is in the file "
        "name: NAME_CAMERA.mp4)",
    )
    g.add_argument(
        "--width",
        type=_int_option(*width),
        default=640,
        help="frame width [px], %(type)s (default 640)",
    )
    g.add_argument(
        "--height",
        type=_int_option(*height),
        default=480,
        help="frame height [px], %(type)s (default 480)",
    )
    g.add_argument(
        "--fps",
        type=_int_option(*FPS_RANGE),
        default=30,
        help="frames per second of the file, %(type)s (default 30)",
    )
    g.add_argument(
        "--speed",
        type=_float_option(*SPEED_RANGE),
        default=1.0,
        help="playback speed (2 = twice as fast), %(type)s",
    )
    g.add_argument(
        "--preset",
        default="fast",
        choices=PRESETS,
        help="fast: no shadows or multisampling; quality: both",
    )


def _cmd_model(args) -> int:
    from .errors import writing
    from .resources import model_output_dir
    from .robots import ROBOTS, UR5, get_robot
    from .robots.mjcf import write_model

    if args.out:  # one file: --robot's model (the UR5's by default)
        targets = [(get_robot(args.robot) if args.robot else UR5, Path(args.out))]
    else:  # FOLDER/<name>.xml of --robot, or of every built-in robot
        folder = Path(args.dir) if args.dir else model_output_dir()
        robots = [get_robot(args.robot)] if args.robot else list(ROBOTS.values())
        targets = [(robot, folder / f"{robot.name}.xml") for robot in robots]
    for robot, out in targets:
        with writing(out):
            print(f"wrote {write_model(robot, out)}")
    return 0


def _cmd_list(args) -> int:
    import json

    from .resources import scenario_dir, shipped

    items = shipped()
    if args.json:
        for s in items:
            d = {"name": s.name, "kind": s.kind, "description": s.description, "path": str(s.path)}
            print(json.dumps(d))
        return 0
    width = max((len(s.name) for s in items), default=0)
    for kind, title in (
        ("scenario", "scenarios (apf-mj run NAME, render, view, check, feasible, scene):"),
        ("sweep", "sweeps (apf-mj sweep NAME --out DIR):"),
    ):
        print(title)
        for s in items:
            if s.kind == kind:
                print(f"  {s.name:<{width}}  {s.description}".rstrip())
    print(f"in {scenario_dir()}")
    return 0


SCENARIO_HELP = "scenario file, or the name of a shipped one (apf-mj list)"
START_HELP = "run only this start configuration (an index; default: every start)"
KINEMATIC_HELP = "planner only, no physics: the planned joints are the measured ones"


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    p = argparse.ArgumentParser(
        prog="apf-mj",
        description="Artificial-potential-field path planning of robot arms in MuJoCo. Exit "
        "codes: 0 success, 1 a run that failed, 2 bad input.",
    )
    p.add_argument(
        "--version", action="version", version=f"apf-mj {__version__}", help="print the version"
    )
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("list", help="the shipped scenarios and sweeps, with their descriptions")
    s.add_argument("--json", action="store_true", help="one JSON object per file (a line each)")
    s.set_defaults(func=_cmd_list)

    s = sub.add_parser("scene", help="compose a scenario's scene, print a summary, write MJCF")
    s.add_argument("scenario", help=SCENARIO_HELP)
    s.add_argument("--xml", metavar="OUT.xml", help="write the composed scene as MJCF")
    s.set_defaults(func=_cmd_scene)

    s = sub.add_parser("check", help="validate scenario and sweep files (exit 2 on the first bad)")
    s.add_argument(
        "scenarios",
        nargs="+",
        metavar="FILE",
        help="scenario or sweep files, or names of shipped ones",
    )
    s.set_defaults(func=_cmd_check)

    s = sub.add_parser("run", help="plan and simulate a scenario's episodes")
    s.add_argument("scenario", help=SCENARIO_HELP)
    s.add_argument("--json", action="store_true", help="one JSON object per episode (a line each)")
    s.add_argument("--trajectory", metavar="FILE.csv", help="write the time series as CSV")
    s.add_argument("--kinematic", action="store_true", help=KINEMATIC_HELP)
    s.add_argument("--start", type=_int_option(0), help=START_HELP)
    s.add_argument("--set", action="append", metavar="KEY=VALUE", help=SET_HELP)
    s.add_argument("--video", metavar="FILE.mp4", help="render the episode to an H.264 video")
    s.add_argument("--plots", metavar="DIR", help="write joint and distance plots (PNG) here")
    s.add_argument(
        "--realtime",
        type=_float_option(1e-3, 1e3),
        nargs="?",
        const=1.0,
        default=None,
        metavar="SPEED",
        help="pace the episode to the wall clock (SPEED times real time, default 1) and report "
        "the ticks that missed their period",
    )
    _add_video_options(s)
    s.set_defaults(func=_cmd_run)

    s = sub.add_parser(
        "render",
        help="run a scenario's episodes and render them as videos",
        description="Run a scenario's episodes and render each to OUT/STEM.mp4 (its plots "
        "beside it), STEM saying what it shows: NAME, then _ALGORITHM for a planner other than "
        "apf, _kinematic, _CAMERA for a camera other than three_quarter (e.g. "
        "videos/paper_gantry_gantry_axis.mp4); _startI per start when several run.",
    )
    s.add_argument("scenario", help=SCENARIO_HELP)
    s.add_argument(
        "--out", default="videos", help="folder for OUT/STEM.mp4 (default videos/; see above)"
    )
    s.add_argument("--video", metavar="FILE.mp4", help="this file instead of OUT/STEM.mp4")
    s.add_argument("--kinematic", action="store_true", help=KINEMATIC_HELP)
    s.add_argument("--start", type=_int_option(0), help=START_HELP)
    s.add_argument("--set", action="append", metavar="KEY=VALUE", help=SET_HELP)
    _add_video_options(s)
    s.set_defaults(func=_cmd_render)

    s = sub.add_parser("view", help="run an episode live in MuJoCo's viewer (needs a display)")
    s.add_argument("scenario", help=SCENARIO_HELP)
    s.add_argument(
        "--start", type=_int_option(0), help="the start configuration to run (index, default 0)"
    )
    s.add_argument("--kinematic", action="store_true", help=KINEMATIC_HELP)
    s.add_argument(
        "--realtime",
        type=_float_option(1e-3, 1e3),
        default=1.0,
        help="speed relative to real time, %(type)s",
    )
    s.add_argument(
        "--teleop",
        action="store_true",
        help="teleoperate: the goal is a marker you drag (double-click it, then Ctrl + right "
        "drag to move, Ctrl + left drag to turn); the arm follows it until you close the window",
    )
    s.add_argument("--set", action="append", metavar="KEY=VALUE", help=SET_HELP)
    s.set_defaults(func=_cmd_view)

    s = sub.add_parser("sweep", help="run (or resume) a scenario sweep")
    s.add_argument("sweep", help="sweep file, or the name of a shipped one (apf-mj list)")
    s.add_argument("--out", required=True, help="results folder (episodes.csv, report.md)")
    s.add_argument(
        "--workers",
        type=_int_option(1),
        help="worker processes (default and cap: the core count; never more than the tasks); "
        "with --address: tasks at once on the cluster (default: its CPUs)",
    )
    s.add_argument(
        "--episodes", type=_int_option(1), help="override the file's number of problems (resumable)"
    )
    s.add_argument(
        "--backend",
        default="process",
        choices=("process", "ray"),
        help="where tasks run: a process pool (default) or Ray ([ray] extra)",
    )
    s.add_argument(
        "--address",
        help="Ray cluster address HOST:PORT (default: a local Ray); its nodes need the same "
        "apf-mj installed, checked in every task (docs/sweeps.md, 'Sweeps on a cluster')",
    )
    s.add_argument(
        "--ray-ship-package",
        action="store_true",
        help="send this apf_mj package to the Ray workers (a runtime_env with py_modules) "
        "instead of using the nodes' installed apf-mj; its dependencies must be there",
    )
    s.add_argument(
        "--retry-errors",
        action="store_true",
        help="run tasks that ended as error rows again (those of a dead worker always are)",
    )
    s.add_argument(
        "--video-failures",
        type=_int_option(0),
        default=0,
        metavar="K",
        help="render the first K failed episodes to "
        "OUT/videos/episodeE_variantV_LABEL_startS.mp4 (LABEL: the variant's, e.g. "
        "algorithm-apf_escape-false)",
    )
    s.add_argument(
        "--per-variant",
        action="store_true",
        help="with --video-failures K: the first K failures of each variant",
    )
    s.add_argument(
        "--seed",
        type=int,
        default=None,
        metavar="K",
        help="draw the problems with seed K instead of the file's: a held-out set of the same "
        "distribution (its own results folder)",
    )
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_cmd_sweep)

    s = sub.add_parser("report", help="statistics of a sweep's results folder")
    s.add_argument(
        "dir",
        metavar="DIR",
        help="a sweep's results folder (apf-mj sweep --out DIR); writes DIR/report.md, "
        "DIR/summary.json and plots",
    )
    s.add_argument(
        "--no-plots",
        action="store_true",
        help="report.md, report.html and summary.json without figures",
    )
    s.set_defaults(func=_cmd_report)

    s = sub.add_parser(
        "export",
        help="a sweep's rows sorted by (episode, variant, start_index) as a new CSV",
        description="Write the header and the valid rows of the complete tasks of "
        "DIR/episodes.csv, sorted by (episode, variant, start_index), to a new file (written "
        "atomically; each row's line as in episodes.csv). episodes.csv itself is never "
        "modified: it keeps the order in which tasks finished. Rows of incomplete tasks, bad "
        "lines and a torn last line are left out and counted. Safe beside a running sweep "
        "(it exports the tasks finished so far).",
    )
    s.add_argument(
        "dir",
        metavar="DIR",
        help="a sweep's results folder (apf-mj sweep --out DIR), or a sweep set's (each part "
        "is exported in its own folder)",
    )
    s.add_argument(
        "--out",
        metavar="FILE.csv",
        help="the file to write (default DIR/episodes_sorted.csv; not with a sweep set's folder)",
    )
    s.set_defaults(func=_cmd_export)

    s = sub.add_parser("bench", help="speed figures: planner steps, episodes, sweeps")
    s.add_argument(
        "--json", action="store_true", help="print every figure as one JSON object, not a table"
    )
    s.add_argument(
        "--repeats",
        type=_int_option(1),
        default=3,
        help="timed runs of each figure, after a warm-up run (default 3)",
    )
    s.add_argument(
        "--sweep-episodes",
        type=_int_option(1),
        default=20,
        help="problems of the sweep-throughput runs (x2 variants; default 20)",
    )
    s.add_argument("--no-sweep", action="store_true", help="skip the sweep-throughput runs")
    s.set_defaults(func=_cmd_bench)

    s = sub.add_parser(
        "feasible",
        help="is the goal reachable? a global RRT-Connect query (OMPL) per start",
        description="For each start: feasible (a collision-free path with the margin "
        "planner.ompl_margin to some IK solution of the goal), infeasible (start in collision, "
        "no collision-free goal configuration, no IK solution) or unknown (no path within the "
        "budget). Exit 0 when every start is feasible, 1 otherwise, 2 on bad input.",
    )
    s.add_argument("scenario", help=SCENARIO_HELP)
    s.add_argument("--json", action="store_true", help="one JSON object per start (a line each)")
    s.add_argument(
        "--budget",
        type=_float_option(1e-3, 600.0),
        help="search time per start [s], %(type)s (default planner.ompl_budget)",
    )
    s.add_argument(
        "--seed",
        type=_int_option(1, 2**31 - 1),
        help="OMPL's seed (default planner.ompl_seed): the same seed, the same path",
    )
    s.add_argument("--start", type=_int_option(0), help="only this start configuration")
    s.add_argument("--set", action="append", metavar="KEY=VALUE", help=SET_HELP)
    s.set_defaults(func=_cmd_feasible)

    s = sub.add_parser("demo", help="the main job: the paper's two scenarios, with videos")
    s.add_argument(
        "--out",
        default="videos",
        help="folder for the videos and plots: OUT/NAME.mp4 (OUT/NAME_CAMERA.mp4 for another "
        "camera; default videos/)",
    )
    _add_video_options(s)
    s.set_defaults(func=_cmd_demo)

    from .robots import robot_names

    s = sub.add_parser(
        "model",
        help="write the robots' MJCF models (<robot>.xml) from their DH tables",
        description="Write <robot>.xml for every robot (or --robot's). Without --out or --dir: "
        "into the checkout's models/ when apf-mj runs from a source checkout (keeping the "
        "shipped models in sync), else into models/ in the current folder (an installed "
        "package is never written to).",
    )
    s.add_argument(
        "--robot",
        choices=robot_names(),
        help="only this robot (the packaged arms, panda and jaco, only by name)",
    )
    where = s.add_mutually_exclusive_group()
    where.add_argument(
        "--out",
        metavar="FILE.xml",
        help="write one model (--robot's, default ur5) to this file",
    )
    where.add_argument("--dir", metavar="DIR", help="write DIR/<robot>.xml")
    s.set_defaults(func=_cmd_model)

    s = sub.add_parser(
        "mbm",
        help="import a MotionBenchMaker problem set: DIR/NAME.toml and DIR/NAME_sweep.toml",
        description="Read a MotionBenchMaker problem spec (configs/problems/<set>_<robot>.yaml "
        "of a motion_bench_maker checkout; its package:// paths resolve against that "
        "checkout) and write its nominal scene as a scenario, DIR/NAME.toml, and a sweep "
        "whose problems are drawn as MotionBenchMaker draws them, DIR/NAME_sweep.toml "
        '(docs/benchmarks.md, "MotionBenchMaker").',
    )
    s.add_argument("problem", metavar="PROBLEM_YAML", help="the problem spec")
    s.add_argument("--out", required=True, metavar="DIR", help="the folder to write")
    s.add_argument(
        "--samples",
        type=_int_option(1),
        default=None,
        help="problems (default: the spec's samples)",
    )
    s.add_argument("--seed", type=_int_option(0), default=1, help="the sweep's seed (default 1)")
    s.add_argument("--name", default=None, help="NAME of the files (default: the spec's name)")
    s.set_defaults(func=_cmd_mbm)
    return p


def _cmd_mbm(args) -> int:
    from .readers.mbm import import_problem

    written = import_problem(
        args.problem, args.out, samples=args.samples, seed=args.seed, name=args.name
    )
    for path in written:
        print(f"wrote {path}")
    return 0


def _error(msg: str) -> int:
    """Print ``apf-mj: error: MSG`` as one line on stderr; exit code 2."""
    print("apf-mj: error: " + " ".join(str(msg).split()), file=sys.stderr)
    return 2


#: MUJOCO_GL's values that MuJoCo's import accepts (mujoco/rendering/classic/gl_context.py,
#: lower-cased and stripped): anywhere, and per platform.
_GL_ANY = ("", "disable", "disabled", "off", "false", "0", "enable", "enabled", "on", "true", "1")
_GL_PLATFORM = {"linux": ("glfw", "egl", "osmesa", "glx"), "win32": ("glfw", "wgl")}
_GL_PLATFORM_OTHER = ("glfw", "cgl")  # macOS


def _invalid_mujoco_gl() -> str | None:
    """``MUJOCO_GL``'s value when MuJoCo's import would refuse it (a RuntimeError), else None.

    Then, unless MuJoCo is imported already, ``MUJOCO_GL`` is set to ``disable`` for this
    process: the commands that do not render (``--version``, ``list``, ``check``, ``run``
    without ``--video``, ...) work, and :func:`_renders` says which commands must refuse."""
    import os

    value = os.environ.get("MUJOCO_GL")
    if value is None:
        return None
    platform = "linux" if sys.platform.startswith("linux") else sys.platform
    valid = _GL_ANY + _GL_PLATFORM.get(platform, _GL_PLATFORM_OTHER)
    if value.lower().strip() in valid:
        return None
    if "mujoco" not in sys.modules:
        os.environ["MUJOCO_GL"] = "disable"
    return value


def _renders(args) -> bool:
    """Whether the command ``args`` names draws frames (a video, a window)."""
    command = getattr(args, "command", None)
    if command in ("render", "demo", "view"):
        return True
    if command == "run":
        return bool(getattr(args, "video", None))
    if command == "sweep":
        return bool(getattr(args, "video_failures", 0))
    return False


def _gl_message(value: str) -> str:
    """``MUJOCO_GL='bogus': expected one of egl, osmesa (...), glfw, glx (...), or unset, to
    render``: MuJoCo's choices on this platform."""
    shown = value if len(value) <= 40 else value[:37] + "..."
    platform = "linux" if sys.platform.startswith("linux") else sys.platform
    if platform == "linux":
        choices = "egl, osmesa (no display needed), glfw, glx (they need one)"
    else:
        choices = ", ".join(_GL_PLATFORM.get(platform, _GL_PLATFORM_OTHER))
    return f"MUJOCO_GL={shown!r}: expected one of {choices}, or unset, to render"


#: The commands that run the compiled planner (numba): the first run compiles it.
_COMPILING = frozenset({"run", "render", "view", "sweep", "feasible", "bench", "demo"})


def _announce_compilation(args) -> None:
    """``apf-mj: compiling the planner kernels ...`` on stderr when this process compiles them
    (numba's cache is cold): :func:`apf_mj.kernels.announce_compilation`."""
    if getattr(args, "command", None) not in _COMPILING:
        return
    try:
        from .kernels import announce_compilation
    except ImportError:  # pragma: no cover - the kernels import nothing optional
        return
    announce_compilation()


def _message(exc: ApfMjError) -> str:
    """An error's line on the command line: an override is the option that gave it (``--set
    planner.k_rpe: ...``)."""
    from .errors import OverrideError

    return exc.message("--set") if isinstance(exc, OverrideError) else str(exc)


def main(argv: list[str] | None = None) -> int:
    bad_gl = _invalid_mujoco_gl()  # before anything imports MuJoCo (build_parser does)
    args = build_parser().parse_args(argv)
    if bad_gl is not None and _renders(args):
        return _error(_gl_message(bad_gl))
    try:
        _announce_compilation(args)
        code = args.func(args)
        sys.stdout.flush()  # a closed pipe shows here, not at exit
        return code
    except BrokenPipeError as exc:
        if exc.filename is not None:  # a file, not stdout
            return _error(f"cannot write {exc.filename}: {exc.strerror}")
        # The reader of stdout hung up (`apf-mj ... | head -1`): stop quietly. Python's docs:
        # point stdout at devnull, so that the flush at exit does not fail again.
        import os

        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError, AttributeError, io.UnsupportedOperation):
            pass
        return 1
    except ApfMjError as exc:
        return _error(_message(exc))
    except OSError as exc:  # a write the commands did not wrap (their messages name the path)
        where = f"{exc.filename}: " if exc.filename is not None else ""
        return _error(f"{where}{exc.strerror or exc}")
    except KeyboardInterrupt:
        print("apf-mj: interrupted by Ctrl-C", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
