"""Crash consistency of a sweep's results folder: whatever happens to the machine, the rows of
episodes.csv are exactly the episodes of the sweep that was run.

Each case damages a folder the way a kill, a full disk, a stray writer or a user would, resumes,
and compares the rows with an uninterrupted run's (timing columns aside): same keys, same values,
no duplicates, one record per line.
"""

import hashlib
import os
import random
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from apf_mj.errors import ApfMjError
from apf_mj.report import summarize, write_report
from apf_mj.sweep import TIMING_COLUMNS, load_sweep, run_sweep
from apf_mj.sweep.results import CSV_NAME, ResultsFolder, clean_cell, format_rows, scan

from .test_sweep import SWEEP

ROW = ("episode", "variant", "start_index")


def _stable(rows):
    return {
        tuple(int(r[k]) for k in ROW): {k: v for k, v in r.items() if k not in TIMING_COLUMNS}
        for r in rows
    }


def _lines_ok(csv_path: Path) -> None:
    """One record per line, every line as wide as the header, no torn tail, no duplicate."""
    s = scan(csv_path)
    assert s.bad == [] and s.torn == b"" and all(s.tasks.values())
    assert csv_path.read_bytes().count(b"\r") == 0


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    """An uninterrupted run of the 6-problem, 2-variant kinematic sweep (12 rows)."""
    d = tmp_path_factory.mktemp("ref")
    (d / "t.toml").write_text(SWEEP)
    run_sweep(d / "t.toml", d / "out", workers=1, progress=False)
    rows = scan(d / "out" / CSV_NAME).rows
    assert len(rows) == 12
    return d, _stable(rows)


def _copy(ref, tmp_path) -> tuple[Path, Path]:
    d, _ = ref
    shutil.copy(d / "t.toml", tmp_path / "t.toml")
    shutil.copytree(d / "out", tmp_path / "out")
    return tmp_path / "t.toml", tmp_path / "out"


def _resume_equals_ref(ref, sweep, out, **kw):
    info = run_sweep(sweep, out, workers=1, progress=False, **kw)
    _lines_ok(out / CSV_NAME)
    assert _stable(scan(out / CSV_NAME).rows) == ref[1]
    return info


@pytest.mark.slow  # a system test: about 20 resumes of a cut results file
def test_truncation_at_many_offsets_resumes_to_the_same_rows(ref, tmp_path):
    """The torn-last-line case: cut the file at byte offsets all through its last three rows
    (and inside the header), resume, and get the uninterrupted run's rows."""
    data = (ref[0] / "out" / CSV_NAME).read_bytes()
    ends = [i + 1 for i, b in enumerate(data) if b == ord("\n")]
    start = ends[-4]
    offsets = sorted(set(range(start, len(data), max(1, (len(data) - start) // 14))))
    offsets += [ends[-1] - 1, ends[-2], ends[-2] + 1, ends[0] - 1, 5]
    for k, off in enumerate(offsets):
        case = tmp_path / str(k)
        case.mkdir()
        sweep, out = _copy(ref, case)
        with open(out / CSV_NAME, "r+b") as fh:
            fh.truncate(off)
        _resume_equals_ref(ref, sweep, out)


def test_garbage_short_binary_and_duplicate_lines(ref, tmp_path):
    """Report and resume name the bad lines, never count a (problem, variant) twice and never
    treat a short row as done."""
    sweep, out = _copy(ref, tmp_path)
    csv_path = out / CSV_NAME
    lines = csv_path.read_bytes().splitlines(keepends=True)
    damaged = (
        lines[:5]  # line 5's task loses its row to a short one ...
        + [b"1,2,3\n", b"garbage\n", b"\x00\xff\xfe binary\n"]
        + lines[6:]
        + [lines[3], lines[3].replace(b"escape=", b"ESCAPE=")]  # a duplicate; a wrong label
    )
    csv_path.write_bytes(b"".join(damaged))
    s = scan(csv_path, labels=load_sweep(sweep).labels())
    assert [n for n, *_ in s.bad] == [6, 7, 8, 16, 17]
    assert len(s.rows) == 11  # the short row is not a row; the duplicate is counted once

    summary = write_report(out)  # the report warns and counts each task once
    assert sum(v["episodes"] for v in summary.values()) == 11
    assert "Data problems" in (out / "report.md").read_text()

    info = _resume_equals_ref(ref, sweep, out)
    assert info["tasks"] == 1  # only the task whose row was replaced runs again
    rejected = (out / "rejected.txt").read_bytes()
    assert b"garbage" in rejected and b"1,2,3" in rejected


def test_a_task_cut_short_runs_again(tmp_path):
    """A task with several rows (an IK-expanded start) that lost its last row is not done."""
    sw = tmp_path / "ik.toml"
    sw.write_text(
        'name = "ik"\nbase = "paper_table3_ik"\nepisodes = 2\nseed = 1\nmode = "kinematic"\n'
        "[variants]\nmax_steps = [30]\n"
    )
    run_sweep(sw, tmp_path / "a", workers=1, progress=False)
    full = _stable(scan(tmp_path / "a" / CSV_NAME).rows)
    assert len(full) >= 4  # several start configurations per problem
    csv_path = tmp_path / "a" / CSV_NAME
    lines = csv_path.read_bytes().splitlines(keepends=True)
    csv_path.write_bytes(b"".join(lines[:-1]))  # the last task loses one of its rows
    s = scan(csv_path)
    assert sum(not ok for ok in s.tasks.values()) == 1
    info = run_sweep(sw, tmp_path / "a", workers=1, progress=False)
    assert info["tasks"] == 1
    assert _stable(scan(csv_path).rows) == full
    _lines_ok(csv_path)


def test_a_mismatched_resume_is_refused_and_touches_nothing(ref, tmp_path):
    sweep, out = _copy(ref, tmp_path)
    with open(out / CSV_NAME, "r+b") as fh:  # even a torn file must stay as it is
        fh.truncate(fh.seek(0, 2) - 7)

    def digest():
        return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in out.iterdir()}

    before = digest()
    text = sweep.read_text()
    cases = {
        "seed": text.replace("seed = 3", "seed = 4"),
        "variants": text.replace("escape = [true, false]", "escape = [false, true]"),
        "mode": text.replace('mode = "kinematic"', 'mode = "physics"'),
    }
    for what, edited in cases.items():
        other = tmp_path / f"{what}.toml"
        other.write_text(edited)
        with pytest.raises(ApfMjError, match=f"another sweep.*{what}"):
            run_sweep(other, out, workers=1, progress=False)
        assert digest() == before, what
    # An edited base scenario (the sweep file's text unchanged) is another sweep too.
    from apf_mj.scenario import SCENARIO_DIR

    own = tmp_path / "own"
    own.mkdir()
    (own / "base.toml").write_text((SCENARIO_DIR / "paper_sphere.toml").read_text())
    base_line = next(line for line in text.splitlines() if line.startswith("base ="))
    (own / "t.toml").write_text(text.replace(base_line, 'base = "base.toml"'))
    run_sweep(own / "t.toml", own / "out", workers=1, episodes=1, progress=False)
    with open(own / "base.toml", "a") as fh:  # the file ends in its [planner] table
        fh.write("\nk_rep = 0.01\n")
    with pytest.raises(ApfMjError, match="base_scenario.planner"):
        run_sweep(own / "t.toml", own / "out", workers=1, episodes=1, progress=False)
    # The same sweep with another --episodes is allowed, and sweep.json says so.
    run_sweep(sweep, out, workers=1, episodes=8, progress=False)
    import json

    meta = json.loads((out / "sweep.json").read_text())
    assert meta["episodes"] == 8
    assert len(scan(out / CSV_NAME).rows) == 16
    run_sweep(sweep, out, workers=1, episodes=3, progress=False)  # fewer: nothing to do
    assert json.loads((out / "sweep.json").read_text())["episodes"] == 8


def test_a_folder_without_sweep_json_or_of_the_old_format_is_refused(ref, tmp_path):
    sweep, out = _copy(ref, tmp_path)
    (out / "sweep.json").unlink()
    with pytest.raises(ApfMjError, match="no sweep.json"):
        run_sweep(sweep, out, workers=1, progress=False)
    (out / "sweep.json").write_text("{not json")
    with pytest.raises(ApfMjError, match="not readable JSON"):
        run_sweep(sweep, out, workers=1, progress=False)
    (tmp_path / "file").write_text("x")
    with pytest.raises(ApfMjError, match="it is a file"):
        run_sweep(sweep, tmp_path / "file", workers=1, progress=False)


def test_a_second_sweep_on_the_same_folder_is_refused(ref, tmp_path):
    sweep, out = _copy(ref, tmp_path)
    s = load_sweep(sweep)
    from apf_mj.sweep import columns

    cols = columns(s)
    definition = {"format": 2, **s.definition(), "columns": cols}
    with ResultsFolder(out, cols, definition, s.labels(), ("reached",)):
        with pytest.raises(ApfMjError, match="another sweep is writing"):
            run_sweep(sweep, out, workers=1, progress=False)
    _resume_equals_ref(ref, sweep, out)  # the lock is gone with its holder


def test_worker_death_rows_have_their_label_and_are_run_again(ref, tmp_path, monkeypatch):
    import apf_mj.sweep.backends as sweep_mod  # where the backends look run_task up

    from .test_sweep import _dying_run_task, _dying_run_tasks

    d = tmp_path / "d"
    d.mkdir()
    sweep, out = d / "t.toml", d / "out"
    sweep.write_text(SWEEP)
    monkeypatch.setattr(sweep_mod, "run_task", _dying_run_task)
    monkeypatch.setattr(sweep_mod, "run_tasks", _dying_run_tasks)
    run_sweep(sweep, out, workers=2, progress=False)
    dead = [r for r in scan(out / CSV_NAME).rows if r["outcome"] == "error"]
    assert len(dead) == 2 and all(r["variant_label"] for r in dead)
    assert summarize(scan(out / CSV_NAME).rows).keys() == set(load_sweep(sweep).labels())
    monkeypatch.undo()
    info = _resume_equals_ref(ref, sweep, out)
    assert info["tasks"] == 2


def test_retry_errors_runs_error_rows_again(ref, tmp_path):
    sweep, out = _copy(ref, tmp_path)
    csv_path = out / CSV_NAME
    lines = csv_path.read_bytes().splitlines(keepends=True)
    s = scan(csv_path)
    cols = s.header
    row = dict(s.rows[0], outcome="error", reason="RuntimeError: boom")
    csv_path.write_bytes(lines[0] + format_rows([row], cols) + b"".join(lines[2:]))
    assert run_sweep(sweep, out, workers=1, progress=False)["tasks"] == 0  # kept by default
    info = _resume_equals_ref(ref, sweep, out, retry_errors=True)
    assert info["tasks"] == 1


def test_cells_never_hold_a_line_break():
    data = format_rows([{"a": "x\ny\r\nz", "b": "tab\there", "c": 1.5, "d": True}], list("abcd"))
    assert data == b"x y z,tab here,1.5,true\n"
    assert clean_cell(float("nan")) == "" and clean_cell(None) == ""


def test_an_old_file_with_a_multiline_cell_is_read_without_a_crash(tmp_path):
    """apf-mj 0.1 wrote \\r\\n headers and quoted multi-line reasons; cut inside one, the
    fragment is a bad line, not a crash."""
    p = tmp_path / CSV_NAME
    p.write_bytes(
        b"episode,variant,start_index,outcome,reason\r\n"
        b'0,0,0,error,"XML Error:\nline 2"\n1,0,0,reached,ok\n1,0,0,reached,ok\n2,0,0,rea'
    )
    s = scan(p)
    assert [r["episode"] for r in s.rows] == ["1"]
    assert [n for n, *_ in s.bad] == [2, 3, 5] and s.torn == b"2,0,0,rea"


@pytest.mark.slow  # a system test: a subprocess under a file-size limit
def test_disk_full_mid_write_keeps_every_whole_row(tmp_path):
    """RLIMIT_FSIZE makes the append fail part-way (EFBIG, as ENOSPC would): the command exits
    2 with one line, the file ends on a whole task, and the same command finishes the sweep."""
    sweep = tmp_path / "t.toml"
    sweep.write_text(SWEEP.replace("episodes = 6", "episodes = 12"))
    run_sweep(sweep, tmp_path / "ref", workers=1, progress=False)
    reference = _stable(scan(tmp_path / "ref" / CSV_NAME).rows)
    out = tmp_path / "out"
    limit = 9000  # sweep.json fits; the CSV (about 18 kB) does not

    def cap():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    cmd = [sys.executable, "-m", "apf_mj", "sweep", str(sweep), "--out", str(out), "--quiet"]
    cmd += ["--workers", "1"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, preexec_fn=cap)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and "cannot write" in r.stderr
    size = (out / CSV_NAME).stat().st_size
    assert 0 < size <= limit
    _lines_ok(out / CSV_NAME)
    kept = _stable(scan(out / CSV_NAME).rows)
    assert kept and all(reference[k] == v for k, v in kept.items())
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    _lines_ok(out / CSV_NAME)
    assert _stable(scan(out / CSV_NAME).rows) == reference


def _children(pid: int) -> set[int]:
    kids = set()
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                fields = (p / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                kids.add(int(p.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _wait_rows(csv_path: Path, n: int, proc, timeout: float = 120) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        if len(scan(csv_path).rows) >= n:
            return
        time.sleep(0.02)


@pytest.mark.slow  # a system test: processes killed and resumed
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_sigterm_ends_the_workers_with_the_sweep(tmp_path):
    sweep = tmp_path / "t.toml"
    sweep.write_text(SWEEP.replace("episodes = 6", "episodes = 400"))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "apf_mj", "sweep", str(sweep), "--out", str(out)]
    proc = subprocess.Popen(
        cmd + ["--workers", "2", "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    _wait_rows(out / CSV_NAME, 4, proc)
    workers = _children(proc.pid)
    assert proc.poll() is None and workers, "the sweep ended before it could be stopped"
    # A second sweep on the same folder meanwhile is refused, and changes nothing.
    r = subprocess.run(cmd + ["--workers", "1", "--quiet"], capture_output=True, text=True)
    assert r.returncode == 2 and "another sweep is writing" in r.stderr
    proc.send_signal(signal.SIGTERM)  # the parent only, not its process group
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143 and b"resume" in err and b"Traceback" not in err
    deadline = time.time() + 15
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers), "pool workers outlived the sweep"
    _lines_ok(out / CSV_NAME)


@pytest.mark.slow  # a system test: processes killed and resumed
def test_kills_at_random_moments_then_resume(tmp_path):
    """SIGKILL of the whole sweep (its process group) at seeded random moments, three times,
    then a final resume: the rows equal an uninterrupted run's."""
    sweep = tmp_path / "t.toml"
    sweep.write_text(SWEEP.replace("episodes = 6", "episodes = 40"))
    run_sweep(sweep, tmp_path / "ref", workers=1, progress=False)
    reference = _stable(scan(tmp_path / "ref" / CSV_NAME).rows)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "apf_mj", "sweep", str(sweep), "--out", str(out)]
    cmd += ["--workers", "2", "--quiet"]
    rng = random.Random(9)
    for _ in range(3):
        have = len(scan(out / CSV_NAME).rows)
        proc = subprocess.Popen(
            cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        _wait_rows(out / CSV_NAME, have + 1, proc)
        time.sleep(rng.uniform(0.0, 0.3))
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        kept = _stable(scan(out / CSV_NAME).rows)
        assert all(reference[k] == v for k, v in kept.items())
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    _lines_ok(out / CSV_NAME)
    assert _stable(scan(out / CSV_NAME).rows) == reference


def test_tasks_are_generated_lazily(tmp_path, monkeypatch):
    """--episodes 1e9 starts at once and in little memory: stop it after a few tasks."""
    import tracemalloc

    from apf_mj.sweep import SweepTerminated, results

    sweep = tmp_path / "t.toml"
    sweep.write_text(SWEEP)
    real = results.ResultsFolder.append
    count = {"n": 0}

    def append(self, rows):
        real(self, rows)
        count["n"] += 1
        if count["n"] >= 4:
            raise SweepTerminated("enough")

    monkeypatch.setattr(results.ResultsFolder, "append", append)
    tracemalloc.start()
    with pytest.raises(SweepTerminated):
        run_sweep(sweep, tmp_path / "out", workers=1, episodes=10**9, progress=False)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 50e6
    assert len(scan(tmp_path / "out" / CSV_NAME).rows) == 4


def test_worker_counts_are_checked_and_capped(ref, tmp_path):
    sweep, out = _copy(ref, tmp_path)
    for bad in (0, -1):
        with pytest.raises(ApfMjError, match="--workers"):
            run_sweep(sweep, out, workers=bad, progress=False)
    info = run_sweep(sweep, tmp_path / "new", workers=1000, episodes=2, progress=False)
    assert info["workers"] <= min(4, os.cpu_count() or 1)
    from apf_mj.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["sweep", str(sweep), "--out", str(out), "--workers", "0"])
    assert exc.value.code == 2


def test_a_bogus_ray_address_fails_fast():
    from apf_mj.sweep import _check_address

    t0 = time.perf_counter()
    with pytest.raises(ApfMjError, match="no Ray cluster answers"):
        _check_address("127.0.0.1:1", timeout=3)
    with pytest.raises(ApfMjError, match="HOST:PORT"):
        _check_address("nonsense")
    assert time.perf_counter() - t0 < 10
