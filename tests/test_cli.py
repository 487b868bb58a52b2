"""The package's public face: the command line's help, ``--version``, ``list`` and ``--set``, the
names of its outputs; the Python API of ``apf_mj`` itself; the MUJOCO_GL default."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import apf_mj
from apf_mj.cli import _parse_overrides, build_parser, main
from apf_mj.errors import ApfMjError
from apf_mj.resources import checkout_root, model_output_dir, scenario_dir, shipped
from apf_mj.runs import failure_video_name, output_stem
from apf_mj.scenario import load_scenario

from ._folders import write_folder
from ._gl import gl_or_skip
from .conftest import without_compile_note

ROOT = Path(__file__).resolve().parents[1]


# ---- the command line --------------------------------------------------------------------------
def _actions(parser: argparse.ArgumentParser, path: tuple[str, ...] = ("apf-mj",)):
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                yield from _actions(sub, (*path, name))
        else:
            yield path, a


def test_every_argument_has_help():
    missing = [
        f"{' '.join(path)} {a.option_strings or a.dest}"
        for path, a in _actions(build_parser())
        if not a.help
    ]
    assert not missing, missing


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"apf-mj {apf_mj.__version__}"


def test_version_is_the_packages():
    from importlib.metadata import version

    assert version("apf-mj") == apf_mj.__version__


def test_list_prints_the_shipped_scenarios_and_sweeps(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    scenarios, sweeps = out.split("sweeps (")
    assert scenarios.startswith("scenarios (")
    items = shipped()
    assert {s.kind for s in items} == {"scenario", "sweep"}
    for s in items:
        part = scenarios if s.kind == "scenario" else sweeps
        line = next(x for x in part.splitlines() if x.split()[:1] == [s.name])
        assert s.description in line and s.description
    assert out.rstrip().endswith(f"in {scenario_dir()}")
    assert main(["list", "--json"]) == 0
    rows = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [r["name"] for r in rows] == [s.name for s in items]
    assert {"paper_gantry", "sweep_gantry"} <= {r["name"] for r in rows}


def test_set_values():
    got = _parse_overrides(
        [
            "planner.escape=False",
            "planner.avoid_floor=True",
            "a.b=false",
            "a.c=0.01",
            "a.d=5",
            "planner.algorithm=mink",
            'a.e="apf-guided"',
            "a.f=[1, 2]",
        ]
    )
    assert got == {
        "planner.escape": False,
        "planner.avoid_floor": True,
        "a.b": False,
        "a.c": 0.01,
        "a.d": 5,
        "planner.algorithm": "mink",
        "a.e": "apf-guided",
        "a.f": [1, 2],
    }
    assert got["planner.escape"] is False and got["a.d"] == 5 and isinstance(got["a.d"], int)


def test_set_python_false_runs(capsys):
    code = main(
        ["run", "paper_sphere", "--kinematic", "--json"]
        + ["--set", "planner.escape=False", "--set", "planner.max_steps=5"]
    )
    captured = capsys.readouterr()
    assert code == 1 and without_compile_note(captured.err) == ""  # the step budget, not bad input
    assert json.loads(captured.out.splitlines()[0])["steps"] == 5


def test_output_stem_says_what_the_video_shows():
    sc = load_scenario("paper_gantry")
    assert output_stem(sc) == "paper_gantry"
    assert output_stem(sc, camera="three_quarter") == "paper_gantry"
    assert output_stem(sc, camera="gantry_axis") == "paper_gantry_gantry_axis"
    assert output_stem(sc, mode="kinematic") == "paper_gantry_kinematic"
    mink = load_scenario("paper_gantry", {"planner.algorithm": "mink"})
    assert output_stem(mink, mode="kinematic", camera="top") == "paper_gantry_mink_kinematic_top"


def test_render_does_not_overwrite_the_demos_video(tmp_path, monkeypatch):
    """render's default file name: another camera, mode or planner is another file."""
    import apf_mj.runs as runs

    seen = []
    monkeypatch.setattr(runs, "_run", lambda sc, label, *, video, **kw: seen.append(video) or [])
    from apf_mj.render import VideoSettings

    out = tmp_path / "videos"
    runs.render_scenario("paper_gantry", out=out)
    runs.render_scenario("paper_gantry", out=out, video_settings=VideoSettings(camera="top"))
    runs.render_scenario(
        "paper_gantry",
        out=out,
        mode="kinematic",
        overrides={"planner.algorithm": "apf-khatib"},
        video_settings=VideoSettings(camera="gantry_axis"),
    )
    assert [Path(v).name for v in seen] == [
        "paper_gantry.mp4",
        "paper_gantry_top.mp4",
        "paper_gantry_apf-khatib_kinematic_gantry_axis.mp4",
    ]


@pytest.mark.slow  # a system test: the render command in a subprocess (GL, a video)
def test_cli_render_names_and_describes_its_video(tmp_path):
    gl_or_skip()
    done = subprocess.run(  # a subprocess: no GL context in this one (see tests/_gl.py)
        [sys.executable, "-m", "apf_mj.cli", "render", "paper_sphere", "--out", str(tmp_path)]
        + ["--kinematic", "--camera", "top", "--set", "planner.max_steps=5"]
        + ["--width", "64", "--height", "48", "--fps", "5"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 1, done.stderr  # the step budget
    video = tmp_path / "paper_sphere_kinematic_top.mp4"
    assert video.is_file() and (tmp_path / "paper_sphere_kinematic_top_joints.png").is_file()
    assert f"video {video} (top camera, kinematic, apf):" in done.stdout


def test_failure_video_names_carry_the_variant():
    assert (
        failure_video_name(3, 1, "algorithm=apf,escape=false", 0)
        == "episode3_variant1_algorithm-apf_escape-false_start0.mp4"
    )
    assert failure_video_name(0, 0, "default", 2) == "episode0_variant0_default_start2.mp4"
    name = failure_video_name(0, 4, "k_rep=0.01,gantry_field=literal/x y", 0)
    assert "/" not in name and " " not in name and name.endswith("_start0.mp4")
    assert len(failure_video_name(0, 0, "x=" + "a" * 500, 0)) < 120


def test_sweep_failure_videos_are_named_by_variant(tmp_path, monkeypatch):
    import apf_mj.render as render
    import apf_mj.sweep as sweep_mod
    from apf_mj.render import RenderStats
    from apf_mj.runs import sweep_failure_videos

    rows = [
        {"episode": "0", "variant": "1", "start_index": "0", "outcome": "local_minimum"},
        {"episode": "0", "variant": "0", "start_index": "0", "outcome": "reached"},
        {"episode": "2", "variant": "3", "start_index": "0", "outcome": "collision"},
    ]
    write_folder(tmp_path, rows)
    sc = load_scenario("paper_gantry")
    monkeypatch.setattr(sweep_mod, "replay", lambda path, e, v, s: (None, sc, None, None))
    monkeypatch.setattr(
        render, "write_video", lambda path, *a, **kw: RenderStats(1, 0.0, str(path))
    )
    runs = sweep_failure_videos(tmp_path, "sweep_gantry", 5)
    assert [r.video.name for r in runs] == [
        "episode0_variant1_algorithm-apf_escape-false_start0.mp4",
        "episode2_variant3_algorithm-mink_start0.mp4",
    ]
    assert all(r.video.parent == tmp_path / "videos" for r in runs)
    # the first failure of each variant, not the first k overall
    more = rows + [
        {"episode": "1", "variant": "1", "start_index": "0", "outcome": "local_minimum"},
        {"episode": "3", "variant": "3", "start_index": "0", "outcome": "collision"},
    ]
    write_folder(tmp_path / "more", more)
    runs = sweep_failure_videos(tmp_path / "more", "sweep_gantry", 1, per_variant=True)
    assert [r.video.name.split("_")[:2] for r in runs] == [
        ["episode0", "variant1"],
        ["episode2", "variant3"],
    ]
    assert len(sweep_failure_videos(tmp_path / "more", "sweep_gantry", 1)) == 1
    # a videos folder that is a link is refused: the videos would land where it points
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "videos").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(ApfMjError, match="symbolic link"):
        sweep_failure_videos(tmp_path, "sweep_gantry", 5)


def test_model_writes_the_checkouts_models_from_a_checkout():
    assert checkout_root() == ROOT
    assert model_output_dir() == ROOT / "models" and scenario_dir() == ROOT / "scenarios"


def test_model_dir_and_out(tmp_path, capsys):
    assert main(["model", "--robot", "ur3", "--dir", str(tmp_path / "m")]) == 0
    assert (tmp_path / "m" / "ur3.xml").read_text() == (ROOT / "models" / "ur3.xml").read_text()
    with pytest.raises(SystemExit):  # one or the other
        main(["model", "--dir", str(tmp_path), "--out", str(tmp_path / "x.xml")])


# ---- the Python API ----------------------------------------------------------------------------
def test_public_api_names():
    assert set(apf_mj.__all__) == set(apf_mj._EXPORTS) | {"__version__", "with_settings"}
    for name in apf_mj.__all__:
        obj = getattr(apf_mj, name)
        if name not in ("__version__", "ROBOTS"):
            assert obj.__doc__ and obj.__doc__.strip(), f"apf_mj.{name} has no docstring"
    assert apf_mj.load_scenario is load_scenario
    assert set(apf_mj.__all__) <= set(dir(apf_mj))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        apf_mj.nope  # noqa: B018


def test_import_is_light():
    """``import apf_mj`` loads no planner module (MuJoCo, numba): the names load on use."""
    code = (
        "import sys, apf_mj; heavy = [m for m in ('mujoco', 'numba', 'numpy', 'apf_mj.scenario') "
        "if m in sys.modules]; print(heavy); apf_mj.load_scenario; "
        "print('apf_mj.scenario' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.split("\n")[:2] == ["[]", "True"]


def test_api_round_trip(tmp_path):
    sc = apf_mj.load_scenario("paper_sphere", {"planner.max_steps": 30})
    sc2 = apf_mj.with_settings(sc, {"planner.escape": False, "simulation.settle_time": 0.0})
    assert sc2.planner.escape is False and sc.planner.escape is True
    result, traj = apf_mj.run_episode(sc2, mode="kinematic", record=True)
    assert isinstance(result, apf_mj.EpisodeResult) and isinstance(traj, apf_mj.Trajectory)
    assert result.steps <= 30 and len(traj.arrays()["clearance"]) == len(traj.time)
    (run,) = apf_mj.run_scenario(sc2, mode="kinematic", trajectory=tmp_path / "t.csv")
    assert isinstance(run, apf_mj.EpisodeRun) and (tmp_path / "t.csv").is_file()


@pytest.mark.parametrize(
    "overrides, key",
    [
        ({"planner.nope": 1}, "planner.nope"),
        ({"planner.escape": "no"}, "planner.escape"),
        ({"planner.k_rep": -1.0}, "planner.k_rep"),
        ({"goal.position": [0, 0, 0]}, "goal.position"),
        ({"planner.max_steps": 1_000_000, "simulation.control_period": 1.0}, "planner.max_steps"),
    ],
)
def test_with_settings_checks(overrides, key):
    sc = apf_mj.load_scenario("paper_sphere")
    with pytest.raises(apf_mj.ScenarioError) as info:
        apf_mj.with_settings(sc, overrides)
    assert info.value.key == key


# ---- MUJOCO_GL ---------------------------------------------------------------------------------
def _gl_after_import(**env) -> str:
    base = {
        k: v
        for k, v in os.environ.items()
        if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY", "PYOPENGL_PLATFORM")
    }
    base.update(env)
    code = "import os, apf_mj; print(os.environ.get('MUJOCO_GL', '<unset>'))"
    return subprocess.run(
        [sys.executable, "-c", code], env=base, capture_output=True, text=True, check=True
    ).stdout.strip()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the EGL default is Linux's")
def test_mujoco_gl_is_egl_only_without_a_display():
    assert _gl_after_import() == "egl"  # headless: offscreen rendering needs EGL
    assert _gl_after_import(DISPLAY="") == "egl"  # an empty DISPLAY is no display
    assert _gl_after_import(DISPLAY=":0") == "<unset>"  # a desktop: MuJoCo's default (GLFW)
    assert _gl_after_import(WAYLAND_DISPLAY="wayland-0") == "<unset>"
    assert _gl_after_import(MUJOCO_GL="osmesa") == "osmesa"  # the user's choice stays
    assert _gl_after_import(MUJOCO_GL="glfw", DISPLAY=":0") == "glfw"


def test_ctrl_c_in_a_sweep_says_interrupted(monkeypatch, capsys):
    import apf_mj.sweep as sweep_mod

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_mod, "run_sweep", interrupted)
    assert main(["sweep", "sweep_gantry", "--out", "/tmp/apf_mj_never_written", "--quiet"]) == 130
    err = capsys.readouterr().err
    assert "sweep stopped (interrupted by Ctrl-C)" in err and "()" not in err


def test_the_distance_plot_names_the_tcp_with_a_tool(tmp_path, monkeypatch):
    """With a tool the goal is the tool tip's: the plot shows the TCP's distance (which levels
    off at the goal) and the flange's beside it."""
    pytest.importorskip("matplotlib")
    import apf_mj.report.plots as plots
    from apf_mj.episode import run_episode

    sc = load_scenario("paper_gantry_tool", {"planner.max_steps": 40})
    result, traj = run_episode(sc, mode="kinematic", record=True)
    legends: list[list[str]] = []

    def keep(fig, path):
        legends.append([t.get_text() for ax in fig.axes for t in ax.get_legend().get_texts()])
        return path

    monkeypatch.setattr(plots, "save_figure", keep)
    plots.plot_episode(traj, result, sc, tmp_path, "x")
    assert "TCP distance to goal" in legends[1] and "flange distance to goal" in legends[1]
