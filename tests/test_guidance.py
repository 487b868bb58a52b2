"""What a user sees when an input is wrong or a command is slow: "did you mean" for shipped
names, ``--set`` keys and file keys; a sweep given to ``run`` (and a scenario to ``sweep``) told
which command takes it; the note of a cold numba cache; an invalid ``MUJOCO_GL`` or an
unreachable display as one line; a sweep stopped by Ctrl-C; a Ray ``ray.init`` that hangs."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from apf_mj.cli import main, stopped_message
from apf_mj.errors import (
    InputFileError,
    OverrideError,
    ScenarioError,
    UnknownKeyError,
    close_matches,
    did_you_mean,
)
from apf_mj.scenario import SCENARIO_DIR, load_scenario
from apf_mj.sweep import load_sweep

ROOT = Path(__file__).resolve().parent.parent


def _cli(argv, capsys) -> tuple[int, str]:
    code = main(argv)
    out = capsys.readouterr()
    return code, out.err


def _one_error_line(err: str) -> str:
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("apf-mj: error: "), err
    return lines[0].removeprefix("apf-mj: error: ")


def _env(**changes) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in changes}
    env.update({k: v for k, v in changes.items() if v is not None})
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


def _apf_mj(*argv: str, cwd: Path, timeout: float = 300, **env) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "apf_mj", *argv],
        capture_output=True,
        text=True,
        env=_env(**env),
        cwd=cwd,
        timeout=timeout,
    )


# ---- 1. did you mean: shipped names -----------------------------------------------------------
def test_close_matches_and_did_you_mean():
    assert close_matches("paper_gantyr", ["paper_sphere", "paper_gantry", "sweep_box"]) == [
        "paper_gantry"
    ]
    assert close_matches("K_RPE", ["k_rep", "k_firas"]) == ["k_rep"]  # case is ignored
    assert close_matches("zzzz", ["k_rep", "step_size"]) == []
    assert did_you_mean([]) == ""
    assert did_you_mean(["a"]) == "did you mean 'a'?"
    assert did_you_mean(["a", "b"]) == "did you mean 'a' or 'b'?"
    assert did_you_mean(["a", "b", "c"]) == "did you mean 'a', 'b' or 'c'?"


def test_a_misspelt_scenario_gets_the_nearest_names_then_the_lists_by_kind(capsys):
    code, err = _cli(["run", "paper_gantyr"], capsys)
    assert code == 2
    line = _one_error_line(err)
    assert line.startswith("paper_gantyr: no such file, nor a shipped scenario;"), line
    hint = line.index("did you mean 'paper_gantry'")
    scenarios = line.index("shipped scenarios (apf-mj run NAME): ")
    sweeps = line.index("shipped sweeps (apf-mj sweep NAME --out DIR): ")
    assert hint < scenarios < sweeps  # the suggestion first, then the scenarios, then the sweeps
    scenario_list = line[scenarios:sweeps]
    assert "paper_sphere" in scenario_list and "sweep_gantry" not in scenario_list
    assert "sweep_gantry" in line[sweeps:] and "paper_sphere," not in line[sweeps:]


def test_a_misspelt_sweep_lists_the_sweeps_first(capsys, tmp_path):
    code, err = _cli(["sweep", "sweep_gantr", "--out", str(tmp_path / "o")], capsys)
    assert code == 2
    line = _one_error_line(err)
    assert line.startswith("sweep_gantr: no such file, nor a shipped sweep;")
    assert "did you mean 'sweep_gantry'" in line
    assert line.index("shipped sweeps") < line.index("shipped scenarios")
    assert not (tmp_path / "o").exists()


def test_the_nearest_name_of_the_other_kind_comes_with_its_command(capsys, tmp_path):
    _, err = _cli(["run", "sweep_gantr"], capsys)
    assert (
        "did you mean the sweep 'sweep_gantry' (apf-mj sweep sweep_gantry --out DIR)?"
        in _one_error_line(err)
    )
    _, err = _cli(["sweep", "paper_gantr", "--out", str(tmp_path / "o")], capsys)
    assert "did you mean the scenario 'paper_gantry' (apf-mj run paper_gantry)?" in err


def test_a_sweep_given_to_run_is_told_which_command_takes_it(capsys, tmp_path):
    code, err = _cli(["run", "sweep_gantry"], capsys)
    assert code == 2
    assert _one_error_line(err) == (
        "sweep_gantry: a sweep file, not a scenario (it names a base scenario); run it with: "
        "apf-mj sweep sweep_gantry --out DIR"
    )
    code, err = _cli(["sweep", "paper_gantry", "--out", str(tmp_path / "o")], capsys)
    assert code == 2
    assert _one_error_line(err) == (
        "paper_gantry: a scenario file, not a sweep (it names no base scenario); run it with: "
        "apf-mj run paper_gantry"
    )
    assert not (tmp_path / "o").exists()


def test_the_api_says_the_same(tmp_path):
    with pytest.raises(InputFileError) as info:
        load_scenario("paper_gantyr")
    assert info.value.matches[0] == "paper_gantry" and info.value.key == "(file)"
    with pytest.raises(InputFileError, match="a sweep file, not a scenario"):
        load_scenario(SCENARIO_DIR / "sweep_gantry.toml")
    with pytest.raises(InputFileError, match="a scenario file, not a sweep"):
        load_sweep("paper_sphere")
    # a sweep file without its base is not mistaken for a scenario: its own error stays
    bad = tmp_path / "s.toml"
    bad.write_text('name = "s"\nepisodes = 2\n')
    with pytest.raises(ScenarioError, match="'base'"):
        load_sweep(bad)


# ---- 2. --set and file keys -------------------------------------------------------------------
def test_an_unknown_set_key_blames_the_option_and_suggests_the_key(capsys):
    code, err = _cli(["run", "paper_gantry", "--set", "planner.k_rpe=0.1"], capsys)
    assert code == 2
    assert _one_error_line(err) == (
        "--set planner.k_rpe: unknown key in [planner]; did you mean 'k_rep'?"
    )
    assert ".toml" not in err and "site-packages" not in err


@pytest.mark.parametrize(
    "setting, expected",
    [
        ("plannr.k_rep=0.1", "--set plannr.k_rep: key 'plannr': unknown key in the top level; "
         "did you mean 'planner'?"),
        ("planner.k_rep=-1", "--set planner.k_rep: expected a finite number >= 0, got -1.0"),
        ("planner={k_rpe=1}", "--set planner: key 'planner.k_rpe': unknown key in [planner]; "
         "did you mean 'k_rep'?"),
        ("planner.ompl.budgt=1", "--set planner.ompl.budgt: key 'planner.ompl_budgt': unknown "
         "key in [planner]; did you mean 'ompl_budget' or 'ompl_seed'?"),
        ("name.x=1", "--set name.x: key 'name': expected a table to set keys in, got "
         "'paper_sphere'"),
    ],
)  # fmt: skip
def test_any_error_an_override_causes_names_the_override(capsys, setting, expected):
    code, err = _cli(["run", "paper_sphere", "--kinematic", "--set", setting], capsys)
    assert code == 2
    assert _one_error_line(err) == expected


def test_an_unknown_set_key_without_a_near_one_lists_the_keys(capsys):
    code, err = _cli(["run", "paper_sphere", "--set", "planner.zzzqqq=1"], capsys)
    line = _one_error_line(err)
    assert code == 2 and line.startswith("--set planner.zzzqqq: expected one of ['algorithm',")
    assert "did you mean" not in line


def test_the_api_names_the_override():
    with pytest.raises(OverrideError) as info:
        load_scenario("paper_gantry", {"planner.k_rpe": 0.1})
    exc = info.value
    assert str(exc) == "override 'planner.k_rpe': unknown key in [planner]; did you mean 'k_rep'?"
    assert exc.option == "planner.k_rpe" and exc.key == "planner.k_rpe"
    assert isinstance(exc.cause, UnknownKeyError) and exc.cause.matches == ["k_rep"]
    assert exc.path is not None and exc.path.endswith("paper_gantry.toml")


def _scenario_with(tmp_path, edit) -> Path:
    text = (SCENARIO_DIR / "paper_sphere.toml").read_text()
    path = tmp_path / "s.toml"
    path.write_text(edit(text))
    return path


def test_an_unknown_file_key_names_the_file_the_key_and_the_near_one(tmp_path):
    path = _scenario_with(tmp_path, lambda t: t.replace("[planner]", "[planner]\nstepsize = 0.1"))
    with pytest.raises(UnknownKeyError) as info:
        load_scenario(path)
    assert str(info.value) == (
        f"{path}: key 'planner.stepsize': unknown key in [planner]; did you mean 'step_size'?"
    )
    # the file's own fault is still the file's, whatever is set beside it
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, {"planner.k_rep": 0.01})
    assert not isinstance(info.value, OverrideError)
    assert str(info.value).startswith(f"{path}: key 'planner.stepsize'")


def test_an_unknown_key_of_an_obstacle_suggests_its_parameter(capsys):
    setting = 'obstacles=[{type="sphere", center=[0.5, 0.4, 0.3], radus=0.1}]'
    code, err = _cli(["run", "paper_sphere", "--set", setting], capsys)
    assert code == 2
    line = _one_error_line(err)
    assert line.startswith("--set obstacles: key 'obstacles[0].radus': unknown key in ")
    assert line.endswith("did you mean 'radius'?")


# ---- 3. the note of a cold numba cache --------------------------------------------------------
def test_the_compile_note_prints_once_and_only_for_apf_mj_kernels(monkeypatch, capsys):
    numba = pytest.importorskip("numba")
    from apf_mj import kernels

    monkeypatch.setitem(kernels._NOTE, "printed", False)
    monkeypatch.setitem(kernels._NOTE, "pid", None)
    kernels.announce_compilation()

    def elsewhere(x):
        return x + 1

    numba.njit(elsewhere)(1)  # not one of apf_mj's: no note
    assert capsys.readouterr().err == ""

    def probe(x):
        return x * 2

    def probe2(x):
        return x * 3

    probe.__module__ = probe2.__module__ = "apf_mj.kernels._probe"
    assert numba.njit(probe)(2) == 4  # compiled now (no cache): the note
    assert numba.njit(probe2)(2) == 6  # compiled too, but the note is printed once
    captured = capsys.readouterr()
    assert captured.err == kernels.COMPILE_NOTE + "\n" and captured.out == ""
    # a forked worker (another pid) stays quiet
    monkeypatch.setitem(kernels._NOTE, "printed", False)
    monkeypatch.setitem(kernels._NOTE, "pid", -1)
    assert kernels._note_compile(numba.njit(probe)) is False


@pytest.mark.slow  # compiles the planner's kernels from nothing (about 30 s)
def test_a_cold_numba_cache_says_why_the_first_run_is_slow_and_a_warm_one_does_not(tmp_path):
    argv = ("run", "paper_sphere", "--kinematic", "--json", "--set", "planner.max_steps=5")
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    for cold in (True, False):
        done = _apf_mj(*argv, cwd=tmp_path, **env)
        assert done.returncode in (0, 1), done.stderr
        json.loads(done.stdout.splitlines()[0])  # stdout: the JSON lines only
        from apf_mj.kernels import COMPILE_NOTE

        assert done.stderr.count(COMPILE_NOTE) == (1 if cold else 0), done.stderr


# ---- 4. an invalid MUJOCO_GL ------------------------------------------------------------------
_GL_MODULES = ("mujoco.egl", "mujoco.osmesa", "mujoco.glfw", "mujoco.cgl")


def test_an_invalid_mujoco_gl_loads_no_gl_for_the_commands_that_do_not_render(tmp_path):
    code = (
        "import sys\n"
        "from apf_mj.cli import main\n"
        "codes = [main(a) for a in (['list'], ['check', 'paper_sphere'], ['scene', "
        "'paper_sphere'], ['run', 'paper_sphere', '--kinematic', '--set', "
        "'planner.max_steps=3'])]\n"
        f"gl = [m for m in {_GL_MODULES!r} if m in sys.modules]\n"
        "print('RESULT', codes, gl)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env=_env(MUJOCO_GL="bogus"),
        cwd=tmp_path,
        timeout=300,
    )
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    # list, check and scene succeed; the 3-step episode runs and falls short of the goal (1)
    assert done.stdout.strip().splitlines()[-1] == "RESULT [0, 0, 0, 1] []", done.stdout


@pytest.mark.parametrize(
    "argv",
    [
        ["render", "paper_sphere", "--out", "v"],
        ["run", "paper_sphere", "--kinematic", "--video", "v.mp4"],
        ["view", "paper_sphere"],
    ],
)
def test_an_invalid_mujoco_gl_is_one_line_for_the_commands_that_render(tmp_path, argv):
    done = _apf_mj(*argv, cwd=tmp_path, MUJOCO_GL="bogus", DISPLAY=":0")
    assert done.returncode == 2, done.stderr
    assert _one_error_line(done.stderr).startswith("MUJOCO_GL='bogus': expected one of egl, ")
    assert "glfw" in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "v").exists() and not (tmp_path / "v.mp4").exists()


def test_version_works_with_an_invalid_mujoco_gl(tmp_path):
    done = _apf_mj("--version", cwd=tmp_path, MUJOCO_GL="bogus")
    assert done.returncode == 0 and done.stdout.startswith("apf-mj "), done.stderr


# ---- 5. view without a reachable display ------------------------------------------------------
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="an X display is Linux's")
@pytest.mark.parametrize("gl", [None, "glfw"])
def test_view_on_an_unreachable_display_is_one_line(tmp_path, gl):
    if Path("/tmp/.X11-unix/X99").exists():
        pytest.skip("an X server answers on :99 here")
    done = _apf_mj(
        "view",
        "paper_sphere",
        "--kinematic",
        cwd=tmp_path,
        timeout=120,
        DISPLAY=":99",
        WAYLAND_DISPLAY=None,
        MUJOCO_GL=gl,
    )
    assert done.returncode == 2, done.stderr
    line = _one_error_line(done.stderr)
    assert line.startswith("apf-mj view needs a window: the display ':99' cannot be opened"), line
    assert "apf-mj render SCENARIO" in line


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="a display is Linux's")
def test_view_without_a_display_is_one_line(monkeypatch):
    from apf_mj import viewer
    from apf_mj.errors import ApfMjError

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert viewer.window_fault() == "no display is set (DISPLAY or WAYLAND_DISPLAY)"
    with pytest.raises(ApfMjError, match="apf-mj view needs a window: no display is set"):
        viewer.view_episode(load_scenario("paper_sphere"), mode="kinematic")


# ---- 6. Ctrl-C in a sweep ---------------------------------------------------------------------
def test_the_stopped_message_says_why():
    from apf_mj.sweep import SweepTerminated

    line = stopped_message(KeyboardInterrupt(), "out")
    assert line.startswith("apf-mj: sweep stopped (interrupted by Ctrl-C); ")
    assert "()" not in line and str(Path("out") / "episodes.csv") in line
    assert "(stopped by signal 15)" in stopped_message(SweepTerminated("stopped by signal 15"), "o")


def _tiny_sweep(tmp_path) -> Path:
    """sweep_sphere, kinematic, one variant: its tasks take a fraction of a second each."""
    base = json.dumps(str(SCENARIO_DIR / "paper_sphere.toml"))
    path = tmp_path / "tiny.toml"
    path.write_text(
        f'name = "tiny"\nbase = {base}\nepisodes = 5000\nseed = 7\nmode = "kinematic"\n'
        "[[obstacles]]\nindex = 0\nbetween_low = 0.3\nbetween_high = 0.7\noffset = 0.15\n"
        "radius_low = 0.08\nradius_high = 0.3\n"
        '[[variant]]\nalgorithm = "apf"\n'
    )
    return path


@pytest.mark.slow  # a sweep in a subprocess, stopped with SIGINT
@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a child is POSIX's")
def test_ctrl_c_stops_a_sweep_with_its_reason(tmp_path):
    sweep = _tiny_sweep(tmp_path)
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "apf_mj", "sweep", str(sweep), "--out", str(out)]
    argv += ["--episodes", "5000", "--workers", "1", "--quiet"]
    p = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(), cwd=tmp_path
    )
    try:
        deadline = time.monotonic() + 240
        while not (out / "sweep.json").exists() and p.poll() is None:
            assert time.monotonic() < deadline, "the sweep did not start"
            time.sleep(0.2)
        time.sleep(1.0)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, err
    assert "apf-mj: sweep stopped (interrupted by Ctrl-C); the finished episodes" in err
    assert "()" not in err and "Traceback" not in err


# ---- 7. a ray.init that hangs -----------------------------------------------------------------
class _FakeRay:
    """Enough of ``ray`` for :func:`_ray_start`: an ``init`` that hangs."""

    def __init__(self, hang: float):
        self.hang = hang
        self.calls: list[dict] = []

    def is_initialized(self) -> bool:
        return False

    def init(self, **kwargs) -> None:
        self.calls.append(kwargs)
        time.sleep(self.hang)


def _listening():
    import socket

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    return srv


def test_a_hanging_ray_init_gives_up_within_its_bound(monkeypatch):
    from apf_mj.errors import ApfMjError
    from apf_mj.sweep import backends

    monkeypatch.setenv("APF_MJ_RAY_TIMEOUT", "1.5")
    fake = _FakeRay(hang=30)
    srv = _listening()  # answers the reachability check, as a hung head node does
    address = f"127.0.0.1:{srv.getsockname()[1]}"
    t0 = time.perf_counter()
    try:
        with pytest.raises(ApfMjError) as info:
            backends._ray_start(fake, None, address, False)
    finally:
        srv.close()
    took = time.perf_counter() - t0
    assert 1.4 < took < 5, took
    msg = str(info.value)
    assert msg.startswith(f"--address {address}: Ray did not connect within 1.5 s")
    assert "APF_MJ_RAY_TIMEOUT" in msg and "\n" not in msg
    assert fake.calls and fake.calls[0]["address"] == address


def test_the_ray_bounds_and_their_setting(monkeypatch):
    from apf_mj.errors import ApfMjError
    from apf_mj.sweep import backends

    monkeypatch.delenv("APF_MJ_RAY_TIMEOUT", raising=False)
    assert backends.ray_init_timeout("h:1") == backends.RAY_CONNECT_TIMEOUT == 60.0
    assert backends.ray_init_timeout(None) == backends.RAY_START_TIMEOUT
    monkeypatch.setenv("APF_MJ_RAY_TIMEOUT", "5")
    assert backends.ray_init_timeout(None) == 5.0
    for bad in ("0", "-1", "nan", "soon"):
        monkeypatch.setenv("APF_MJ_RAY_TIMEOUT", bad)
        with pytest.raises(ApfMjError, match="APF_MJ_RAY_TIMEOUT: expected seconds"):
            backends.ray_init_timeout(None)


def test_a_ray_init_that_fails_fast_still_says_why(monkeypatch):
    from apf_mj.errors import ApfMjError
    from apf_mj.sweep import backends

    class Refusing(_FakeRay):
        def init(self, **kwargs) -> None:
            raise ConnectionError("no GCS")

    with pytest.raises(ApfMjError, match=r"Ray could not start or connect \(no GCS\)"):
        backends._ray_start(Refusing(0), 1, None, False)


def test_ctrl_c_acts_at_once_while_ray_init_hangs(monkeypatch):
    """SIGINT (KeyboardInterrupt) reaches the main thread while ray.init hangs in its thread."""
    import threading

    from apf_mj.sweep import backends

    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals reach the main thread only")
    monkeypatch.setenv("APF_MJ_RAY_TIMEOUT", "60")
    # Python's own SIGINT handler, as a user's process has it: in `make test` some earlier test
    # of the same xdist worker left another one (it swallowed the signal: not yet found)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.5, lambda: signal.raise_signal(signal.SIGINT))
    t0 = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            backends._ray_start(_FakeRay(hang=30), 1, None, False)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    assert time.perf_counter() - t0 < 5


def test_the_thread_that_ran_ray_init_lives_until_ray_is_shut_down():
    """A local Ray's processes die with the thread that started them (PR_SET_PDEATHSIG)."""
    import threading

    from apf_mj.sweep import backends

    def init_threads():
        return [t for t in threading.enumerate() if t.name == "apf-mj ray.init"]

    before = set(init_threads())  # (another test's hung thread may end meanwhile)
    fake = _FakeRay(hang=0)
    assert backends._ray_start(fake, 1, None, False) is True
    assert fake.calls == [{"num_cpus": 1, "include_dashboard": False, "log_to_driver": False}]
    (mine,) = set(init_threads()) - before  # still alive after ray.init returned
    backends._release_ray_init()
    mine.join(timeout=5)
    assert not mine.is_alive()
