"""Sweeps: validated files, reproducible problems, identical rows across worker counts and
backends, resume after a real kill, error rows, and the statistics."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from apf_mj.errors import ScenarioError
from apf_mj.report import summarize, wilson_interval, write_report
from apf_mj.report.markdown import report_markdown
from apf_mj.scenario import SCENARIO_DIR
from apf_mj.sweep import ROW_KEY, TIMING_COLUMNS, load_sweep, problem, read_rows, run_sweep
from apf_mj.sweep.results import scan

from ._folders import sphere_sweep_head, write_folder

SWEEP = (
    sphere_sweep_head("t", 6)
    + """
[variants]
escape = [true, false]
max_steps = [250]
"""
)


@pytest.fixture
def sweep_file(tmp_path):
    p = tmp_path / "t.toml"
    p.write_text(SWEEP)
    return p


def _key(r):
    return tuple(int(r[k]) for k in ROW_KEY)


def _stable(rows):
    return {_key(r): {k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows}


SHIPPED_ALGORITHMS = ["apf", "apf", "apf-khatib", "mink", "apf-guided", "ompl"]


def test_shipped_sweeps_load():
    """The four local planners first (their variant numbers 0-3 as before), then the global
    ones; the escape is off in variant 1 only."""
    for name in ("sweep_gantry", "sweep_sphere", "sweep_ik_branches", "sweep_bore"):
        s = load_sweep(name)
        assert s.episodes >= 80 and len(s.variants) == 6
        assert [v.get("algorithm") for v in s.variants] == SHIPPED_ALGORITHMS
        assert [v.get("escape", True) for v in s.variants] == [True, False, *[True] * 4]
    bore = load_sweep("sweep_bore")
    assert bore.episodes == 200 and bore.base.name == "paper_gantry" and bore.reject_collisions


@pytest.mark.parametrize(
    "edit, key",
    [
        (lambda t: t.replace("seed = 3", "seed = -1"), "seed"),
        (
            lambda t: t.replace("radius_high = 0.25", "radius_high = 0.05"),
            "obstacles[0].radius_high",
        ),
        (lambda t: t.replace("max_steps = [250]", "max_stepz = [250]"), "variants.max_stepz"),
        (lambda t: t.replace("index = 0", "index = 3"), "obstacles[0].index"),
        (lambda t: t.replace('mode = "kinematic"', 'mode = "fast"'), "mode"),
        (lambda t: t.replace("q_high", "q_hi"), "start.q_hi"),
        (lambda t: t.replace("[true, false]", "[true, 3]"), "variants (1)"),
        (lambda t: t.replace("episodes = 6", ""), "episodes"),
        (lambda t: t.replace("offset = 0.05", "offset = -0.05"), "obstacles[0].offset"),
        (lambda t: t.replace("offset = 0.05", "offset = 126.0"), "obstacles[0].offset"),
        (
            lambda t: t.replace("between_high = 0.7", "between_high = 1e6"),
            "obstacles[0].between_high",
        ),
        (lambda t: t.replace("radius_low = 0.1", "radius_low = -0.1"), "obstacles[0].radius_low"),
        (lambda t: t.replace("0.6, 0.9, 0.3]", "0.6, 0.9, 9.0]"), "start.q_high[5]"),
        (
            lambda t: t.replace("max_steps = [250]", "max_steps = [1000000]"),
            "variants (0) planner.max_steps",
        ),
        (
            lambda t: t.replace(
                "max_steps = [250]",
                "max_steps = [250]\nk_rep = [" + ", ".join(["0.001"] * 1001) + "]",
            ),
            "variants",
        ),
    ],
)
def test_bad_sweep_files(tmp_path, edit, key):
    p = tmp_path / "bad.toml"
    p.write_text(edit(SWEEP))
    with pytest.raises(ScenarioError) as info:
        load_sweep(p)
    assert f"'{key}'" in str(info.value) and str(p) in str(info.value)


def test_variant_list(tmp_path):
    """[[variant]] tables give an explicit list; mixing them with a [variants] grid is an error."""
    p = tmp_path / "v.toml"
    body = SWEEP[: SWEEP.index("[variants]")]
    p.write_text(body + '[[variant]]\nalgorithm = "apf"\n[[variant]]\nalgorithm = "mink"\n')
    assert [v["algorithm"] for v in load_sweep(p).variants] == ["apf", "mink"]
    p.write_text(SWEEP + '[[variant]]\nalgorithm = "apf"\n')
    with pytest.raises(ScenarioError, match="'variant'"):
        load_sweep(p)
    p.write_text(body + '[[variant]]\nalgoritm = "apf"\n')
    with pytest.raises(ScenarioError, match="'variant\\[0\\].algoritm'"):
        load_sweep(p)


def test_problems_depend_on_seed_and_index_only(sweep_file):
    s = load_sweep(sweep_file)
    a, pa = problem(s, 4)
    b, pb = problem(load_sweep(sweep_file), 4)
    assert pa == pb and a.start == b.start and a.obstacles == b.obstacles
    c, _ = problem(s, 5)
    assert c.obstacles != a.obstacles


@pytest.mark.slow  # a system test: whole sweeps in a process pool
def test_rows_identical_across_worker_counts(tmp_path, sweep_file):
    one = run_sweep(sweep_file, tmp_path / "w1", workers=1, progress=False)
    two = run_sweep(sweep_file, tmp_path / "w2", workers=2, progress=False)
    assert one["new_rows"] == two["new_rows"] == 12
    r1, r2 = (
        read_rows(tmp_path / "w1" / "episodes.csv"),
        read_rows(tmp_path / "w2" / "episodes.csv"),
    )
    assert _stable(r1) == _stable(r2)
    # --episodes: episode i is the same problem whatever the count.
    run_sweep(sweep_file, tmp_path / "w3", workers=1, episodes=3, progress=False)
    r3 = _stable(read_rows(tmp_path / "w3" / "episodes.csv"))
    assert all(r3[k] == _stable(r1)[k] for k in r3) and len(r3) == 6


GUIDED_SWEEP = f"""
name = "tg"
base = "{SCENARIO_DIR / "paper_gantry.toml"}"
episodes = 3
seed = 5
mode = "kinematic"

[start]
q_low = ["4*pi/3 - 0.3", "-pi/2 - 0.3", -0.3, -0.3, "pi - 0.3", -0.5]
q_high = ["4*pi/3 + 0.3", "-pi/2 + 0.3", 0.3, 0.3, "pi + 0.3", 0.5]

[goal]
position_low = [0.55, 0.38, 0.06]
position_high = [0.75, 0.50, 0.20]
euler_zyx_low = [0.79, -0.67, 1.66]
euler_zyx_high = [1.39, -0.07, 2.26]

[[variant]]
algorithm = "apf"
max_steps = 1500

[[variant]]
algorithm = "apf-guided"
max_steps = 1500
"""


@pytest.mark.slow  # a system test: whole sweeps in a process pool
def test_feasibility_labels_and_guided_rows_identical_across_worker_counts(tmp_path):
    """apf and apf-guided on the gantry: the same rows with 1 and 2 workers (timing columns
    aside), the feasibility label included; the label is the problem's, the same for both
    variants."""
    pytest.importorskip("ompl")
    from apf_mj.sweep.rows import FEASIBILITY_COLUMNS

    p = tmp_path / "g.toml"
    p.write_text(GUIDED_SWEEP)
    run_sweep(p, tmp_path / "w1", workers=1, progress=False)
    run_sweep(p, tmp_path / "w2", workers=2, progress=False)
    r1 = read_rows(tmp_path / "w1" / "episodes.csv")
    r2 = read_rows(tmp_path / "w2" / "episodes.csv")
    assert len(r1) == len(r2) == 6 and _stable(r1) == _stable(r2)
    assert "feasible_ms" in TIMING_COLUMNS
    by_key = _stable(r1)
    for i in range(3):
        a, b = by_key[(i, 0, 0)], by_key[(i, 1, 0)]
        assert a["feasible"] in ("feasible", "infeasible", "unknown") and a["feasible_reason"]
        assert all(a[c] == b[c] for c in FEASIBILITY_COLUMNS if c != "feasible_ms")
        assert a["global_queries"] == "0" and int(b["global_queries"]) >= 0
    assert all(float(r["feasible_ms"]) > 0 for r in r1)


@pytest.mark.slow  # a system test: a local Ray
@pytest.mark.xdist_group("ray")  # beside tests/test_ray_cluster.py's cluster it could join it
def test_ray_rows_equal_the_process_pool(tmp_path, sweep_file):
    pytest.importorskip("ray")
    run_sweep(sweep_file, tmp_path / "p", workers=2, episodes=3, progress=False)
    run_sweep(sweep_file, tmp_path / "r", workers=2, episodes=3, backend="ray", progress=False)
    rp = _stable(read_rows(tmp_path / "p" / "episodes.csv"))
    rr = _stable(read_rows(tmp_path / "r" / "episodes.csv"))
    assert rp == rr and len(rp) == 6


@pytest.mark.slow  # a system test: processes killed and resumed
def test_resume_after_kill_loses_and_duplicates_nothing(tmp_path):
    """A real SIGKILL to the sweep's process group mid-run, then the same command again.

    80 tasks: five batches of BATCH_TASKS (16), four in flight on 2 workers. The rows arrive a
    batch at a time, and two batches can land within one poll; with five the kill still comes
    before the last (with two, 32 tasks, both could land at once and the run end unkilled)."""
    from apf_mj.sweep.backends import BATCH_TASKS

    p = tmp_path / "k.toml"
    p.write_text(SWEEP.replace("episodes = 6", "episodes = 40"))
    total = 80  # 40 problems x 2 variants
    assert total == 5 * BATCH_TASKS
    out = tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "apf_mj",
        "sweep",
        str(p),
        "--out",
        str(out),
        "--workers",
        "2",
        "--quiet",
    ]
    proc = subprocess.Popen(
        cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    csv_path = out / "episodes.csv"
    deadline = time.time() + 120
    while time.time() < deadline:
        if len(scan(csv_path).rows) >= 6:  # (scan: the file may not exist yet)
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    before = read_rows(csv_path)
    assert 6 <= len(before) < total, "the kill came too late to test resuming"
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    after = read_rows(csv_path)
    keys = [_key(x) for x in after]
    assert len(keys) == len(set(keys)) == total  # nothing duplicated, nothing missing
    stable_after = _stable(after)
    for k, row in _stable(before).items():  # what was there before the kill is kept as it was
        assert stable_after[k] == row
    assert f"{total - len(before)} episodes" in r.stdout or "tasks" in r.stdout


def test_an_episode_that_raises_is_an_error_row(tmp_path, sweep_file, monkeypatch):
    from apf_mj.episode.engine import Episode

    real = Episode.initialize_episode
    radius = problem(load_sweep(sweep_file), 2)[0].obstacles[0].radius

    def flaky(self, q0):  # every engine path (one by one, lockstep) initialises the episode
        if abs(self.scenario.obstacles[0].radius - radius) < 1e-12:
            raise RuntimeError("boom")
        return real(self, q0)

    monkeypatch.setattr(Episode, "initialize_episode", flaky)
    run_sweep(sweep_file, tmp_path / "e", workers=1, progress=False)
    rows = read_rows(tmp_path / "e" / "episodes.csv")
    errors = [r for r in rows if r["outcome"] == "error"]
    assert len(rows) == 12 and len(errors) == 2
    assert all(r["episode"] == "2" and "boom" in r["reason"] for r in errors)


def test_wilson_interval():
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    lo, hi = wilson_interval(0, 50)
    assert lo == 0.0 and 0 < hi < 0.1


def _reached_row(i: int, **changes) -> dict:
    """A synthetic episodes.csv row of a reached episode (strings, as read back)."""
    row = {
        "episode": str(i),
        "variant": "0",
        "variant_label": "v",
        "start_index": "0",
        "outcome": "reached",
        "contacts": "0",
        "min_clearance": "0.01",
        "steps": "100",
        "path_length": "1.0",
        "escapes": "0",
        "local_minima": "0",
        "planner_step_us_p50": "100",
        "planner_step_us_p98": "200",
    }
    row.update(changes)
    return row


def test_summary_flags_a_success_with_a_contact():
    rows = [_reached_row(i, contacts="1" if i == 3 else "0") for i in range(5)] + [
        {
            "episode": "9",
            "variant": "0",
            "variant_label": "v",
            "start_index": "0",
            "outcome": "start_in_collision",
            "contacts": "0",
        }
    ]
    s = summarize(rows)["v"]
    assert s["valid"] == 5 and s["success"] == 5 and s["collision"] == 1
    assert s["success_with_contact"] == 1 and s["success_with_contact_episodes"] == [(3, 0)]
    assert s["outcomes"]["start_in_collision"] == 1
    assert s["collision_with"] == {"obstacle": 1, "floor": 0, "self": 0}
    rows[0]["floor_contacts"] = "2"  # a floor contact is a contact too
    rows[3]["self_contacts"] = "1"  # the obstacle's episode touched itself too: both kinds
    rows[5]["self_contacts"] = "4"  # an invalid start counts in no kind
    s = summarize(rows)["v"]
    assert s["collision"] == 2 and s["success_with_contact"] == 2
    assert s["collision_with"] == {"obstacle": 1, "floor": 1, "self": 1}
    md = report_markdown({"v": s}, {"name": "t"})
    assert "| collisions with an obstacle / the floor / itself | 1 / 1 / 1 |" in md


def test_report_files(tmp_path, sweep_file):
    run_sweep(sweep_file, tmp_path / "r", workers=1, episodes=2, progress=False)
    summary = write_report(tmp_path / "r")
    assert set(summary) == {"escape=true,max_steps=250", "escape=false,max_steps=250"}
    text = (tmp_path / "r" / "report.md").read_text()
    assert "success rate [95 % CI]" in text and "escape=false" in text
    for name in (
        "summary.json",
        "success_by_variant.png",
        "clearance_histogram.png",
        "outcomes.png",
    ):
        assert (Path(tmp_path / "r") / name).exists()
    assert np.isfinite(summary["escape=true,max_steps=250"]["success_rate"])


@pytest.mark.slow  # a system test: a worker process dies
def test_a_dying_worker_loses_only_its_own_task(tmp_path, sweep_file, monkeypatch):
    """A worker process that dies (os._exit) on problem 2: the pool is rebuilt, the other tasks
    finish, and only problem 2's tasks end as error rows."""
    import apf_mj.sweep.backends as sweep_mod  # where the backends look run_task up

    monkeypatch.setattr(sweep_mod, "run_task", _dying_run_task)
    monkeypatch.setattr(sweep_mod, "run_tasks", _dying_run_tasks)
    run_sweep(sweep_file, tmp_path / "d", workers=2, progress=False)
    rows = read_rows(tmp_path / "d" / "episodes.csv")
    keys = [_key(r) for r in rows]
    assert len(keys) == len(set(keys)) == 12
    dead = [r for r in rows if r["outcome"] == "error"]
    assert {r["episode"] for r in dead} == {"2"} and len(dead) == 2
    assert all("died" in r["reason"] for r in dead)


def _dying_run_task(path, i, v):
    """run_task, except that problem 2 kills its worker process (module level: picklable)."""
    if i == 2:
        os._exit(3)
    return _REAL_RUN_TASK(path, i, v)


def _dying_run_tasks(path, tasks):
    """run_tasks (a worker's batch), except that a batch with problem 2 kills its worker: every
    task of the batch is then a suspect, run again alone (by run_task)."""
    if any(i == 2 for i, _ in tasks):
        os._exit(3)
    return _REAL_RUN_TASKS(path, tasks)


from apf_mj.sweep import run_task as _REAL_RUN_TASK  # noqa: E402
from apf_mj.sweep.backends import run_tasks as _REAL_RUN_TASKS  # noqa: E402


def test_report_plots_at_full_success(tmp_path):
    """A 100 % success rate still plots (for n = 4 the upper bound rounds to 1 - 1e-16)."""
    rows = [
        _reached_row(
            i,
            min_clearance="0.02",
            steps="10",
            path_length="1",
            planner_step_us_p50="9",
            planner_step_us_p98="12",
        )
        for i in range(4)
    ]

    write_folder(tmp_path, rows)
    summary = write_report(tmp_path)
    assert summary["v"]["success_rate"] == 1.0
    assert (tmp_path / "success_by_variant.png").exists()


def test_report_of_a_variant_with_only_error_rows(tmp_path):
    """Every episode an error: no warning, no crash, the rates say 0 of n."""
    import warnings

    rows = [
        {
            "episode": str(i),
            "variant": "0",
            "variant_label": "v",
            "start_index": "0",
            "outcome": "error",
            "reason": "x",
        }
        for i in range(3)
    ]
    write_folder(tmp_path, rows)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        s = write_report(tmp_path)["v"]
    assert s["success_rate"] == 0.0 and s["outcomes"]["error"] == 3
    assert s["local_minima_mean"] is None


def test_summary_over_feasible_episodes(tmp_path):
    """Success over the rows labelled feasible, with the infeasible / unknown / unlabelled counts;
    time to goal and global queries; a report without labels says they are missing."""
    rows = [
        _reached_row(i, feasible="feasible", sim_time="2.0", global_queries="1") for i in range(3)
    ]
    rows += [_reached_row(3, outcome="local_minimum", feasible="feasible", global_queries="3")]
    rows += [_reached_row(4, outcome="local_minimum", feasible="infeasible")]
    rows += [_reached_row(5, outcome="step_budget", feasible="unknown")]
    rows += [_reached_row(6, outcome="step_budget", feasible="")]
    s = summarize(rows)["v"]
    assert (s["feasible"], s["infeasible"], s["unknown"], s["unlabelled"]) == (4, 1, 1, 1)
    assert s["success_feasible"] == 3 and s["success_feasible_rate"] == 0.75
    assert s["success_feasible_ci95"] == list(wilson_interval(3, 4))
    assert s["failed_feasible_outcomes"] == {"local_minimum": 1}
    assert s["time_to_goal_s"]["p50"] == 2.0
    assert s["global_queries_mean"] == 1.5  # over the rows that have the column

    unlabelled = [_reached_row(i) for i in range(2)]
    write_folder(tmp_path, unlabelled)
    s = write_report(tmp_path, plots=False)["v"]
    assert s["labelled"] == 0 and s["success_feasible_rate"] is None
    assert s["global_queries_mean"] is None
    assert "Feasibility labels are missing" in (tmp_path / "report.md").read_text()


def test_labels_without_ompl_or_failing(tmp_path, sweep_file, monkeypatch):
    """Without OMPL the feasibility cells stay empty; a label that raises leaves ``feasible``
    empty with the error as its reason, and the episode's row is kept."""
    import apf_mj.global_planning.oracle as oracle
    import apf_mj.sweep.backends as backends

    monkeypatch.setattr(backends, "_CACHE", {})  # no labels kept from an earlier test
    monkeypatch.setattr(backends, "_ompl_installed", lambda: False)
    run_sweep(sweep_file, tmp_path / "none", workers=1, episodes=1, progress=False)
    rows = read_rows(tmp_path / "none" / "episodes.csv")
    assert rows and all(r["feasible"] == r["feasible_reason"] == "" for r in rows)
    assert all(r["outcome"] != "error" for r in rows)
    monkeypatch.setattr(backends, "_ompl_installed", lambda: True)

    def boom(*a, **kw):
        raise RuntimeError("no oracle today")

    monkeypatch.setattr(oracle, "solve", boom)
    monkeypatch.setattr(backends, "_CACHE", {})
    run_sweep(sweep_file, tmp_path / "fail", workers=1, episodes=1, progress=False)
    rows = read_rows(tmp_path / "fail" / "episodes.csv")
    assert rows and all(r["feasible"] == "" for r in rows)
    assert all(r["feasible_reason"] == "RuntimeError: no oracle today" for r in rows)
    assert all(r["outcome"] != "error" for r in rows)
