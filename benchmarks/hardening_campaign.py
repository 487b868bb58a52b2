"""Issue 19's reproductions, replayed from the command line and classified.

Every reproduction that issue 19 ("Results that cannot be mixed, folders that cannot be
escaped, inputs that cannot hang") lists runs again here as a user would run it: an
``apf-mj`` command line (or, for the Python API and dm_env, a ``python -c`` snippet), each in
a subprocess of its own, in a fresh sandbox (its own working folder and ``HOME`` under one
temporary folder), with a wall-clock timeout, and its result is classified::

    .venv/bin/python benchmarks/hardening_campaign.py                # every case, ~3-6 min
    .venv/bin/python benchmarks/hardening_campaign.py --only outside # one category
    .venv/bin/python benchmarks/hardening_campaign.py --json         # one JSON object
    .venv/bin/python benchmarks/hardening_campaign.py --keep /tmp/c  # keep the sandboxes

Categories (the issue's sections): ``mixing`` (data mixing), ``outside`` (writes outside the
named folder), ``hangs`` (hangs and memory), ``tracebacks``, ``api`` (the Python API and
dm_env), ``smaller``.

Classes (a case is one or more commands; its class is the worst of its commands' and checks',
in this order):

``hang``
    a command did not end within its timeout (60 s, 180 s for the few that legitimately
    take long); its process group is killed.
``memory``
    a command's peak resident memory was above 1 GB (the peak is ``ru_maxrss`` from
    ``wait4`` of the command alone: a bare launcher forks and execs it, as ``peak_mb`` in
    ``benchmarks/large_folder.py`` does, so this script's memory is not counted; a command
    above 4 GB is killed).
``traceback``
    a command's stderr holds ``Traceback``.
``outside``
    something outside the folders a command was named changed: a planted victim file's
    content, a link's target, a file written next to the named folder, or a device node
    (``/dev/full``, ``/dev/null``) that is no longer a character device (it is made again).
    The sandbox is snapshotted (without following links) before and after every command;
    ``HOME`` (tool caches) is left out of the snapshot.
``mixed``
    a results folder's report, export or resume accepted rows of another sweep: rows whose
    ``sweep_fingerprint`` is sweep B's in A's ``episodes.csv`` after a resume, in A's export,
    or counted in A's ``summary.json``.
``other``
    the exit code is not the expected one (an error is exit 2 with exactly one line on
    stderr, not counting the ``apf-mj: note:`` and ``apf-mj: warning:`` lines before it), an
    error took more than one stderr line, an API call was accepted where it must
    raise (or raised where it must be accepted), or a check of the outputs failed (named in
    the reason).
``setup``
    this script could not build the case (a fixture failed): not counted as the project's.
``ok``
    the expected outcome: a one-line error with exit 2, or success where success is right
    (where the issue allows either, e.g. a report of a folder with a link in it or a run with
    ``MUJOCO_GL=bogus``, exit 0 or a one-line exit 2 are both ok; a run may also exit 1).
    For the API: an exception that is an ``ApfMjError`` subclass with a one-line message
    (the snippet prints its class and message and exits 0), or the call accepted where
    acceptance is right.

The workloads are tiny: sweeps of 3 problems x 2 variants in mode "kinematic" on the shipped
``paper_sphere.toml`` (the pattern of ``tests/test_sweep.py``), built once per run and copied
into each case's sandbox. The large-folder cases reuse ``make_folder`` from
``benchmarks/large_folder.py`` (120,000 rows by default, ``--rows``). The exit code is 0
always: this is a benchmark, not a test.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import json
import os
import re
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import textwrap
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
BIN = Path(sys.executable).parent
APF = [str(BIN / "apf-mj")] if (BIN / "apf-mj").exists() else [sys.executable, "-m", "apf_mj"]
PY = sys.executable

MEMORY_MB = 1024.0  # a command above this peak is classified ``memory``
KILL_MB = 4096.0  # ... and killed above this one (the machine is not a swap test)
TIMEOUT = 60.0
NOTES = ("apf-mj: note:", "apf-mj: warning:")
LONG = 180.0

CLASSES = ("ok", "traceback", "hang", "memory", "mixed", "outside", "other", "setup")
WORST = ("hang", "memory", "traceback", "outside", "mixed", "other")  # a case's class: the first
CATEGORIES = {
    "mixing": "data mixing",
    "outside": "writes outside",
    "hangs": "hangs and memory",
    "tracebacks": "tracebacks",
    "api": "python api and dm_env",
    "smaller": "smaller",
}

# A small launcher (as benchmarks/large_folder.py's): a child forked from *this* process would
# count its copy of this process's memory (before exec) in its peak, so a bare interpreter
# forks and execs the command, and writes its peak resident memory [KB] and exit status to a
# file when it ends.
_LAUNCH = """
import os, sys
out = sys.argv[1]
pid = os.fork()
if pid == 0:
    try:
        os.execv(sys.argv[2], sys.argv[2:])
    finally:
        os._exit(127)
_, status, usage = os.wait4(pid, 0)
with open(out, "w") as fh:
    fh.write("%d %d" % (usage.ru_maxrss, os.waitstatus_to_exitcode(status)))
"""

SWEEP = """
name = "t"
base = "{base}"
episodes = 3
seed = {seed}
mode = "kinematic"

[start]
q_low = ["-pi/1.7 - 0.2", "-pi/3 - 0.1", "pi/4 - 0.1", 0.4, 0.7, 0.0]
q_high = ["-pi/1.7 + 0.2", "-pi/3 + 0.1", "pi/4 + 0.1", 0.6, 0.9, 0.3]

[[obstacles]]
index = 0
between_low = 0.3
between_high = 0.7
offset = 0.05
radius_low = 0.1
radius_high = 0.25

[variants]
escape = [true, false]
max_steps = [250]
"""

# A goal path from a CSV beside the scenario: the TCP pointing along +x, moving 0.2 m in 2 s.
GOAL_PATH_SCENARIO = """
name = "gp"
robot = "ur5"

[start]
q = [-2.9072, -1.5285, 1.7056, -0.1772, 1.8051, -1.5708]

[goal_path]
csv = "{csv}"

[planner]
max_steps = 400
"""
GOOD_PATH = "t,x,y,z,qw,qx,qy,qz\n0,0.45,0.2,0.35,0.7071068,0,0.7071068,0\n"

SET = """
name = "s"
parts = ["part.toml"]
"""

# The snippet protocol of the API cases: an ApfMjError is caught and printed (class, number of
# lines, first line) with exit 0; any other exception is a traceback; ``wrong`` names a call
# accepted with a wrong result; ``ACCEPTED`` at the end: the call was accepted.
API_WRAP = """
import math, sys
import numpy as np
nan, inf = float("nan"), float("inf")
from apf_mj.errors import ApfMjError
def wrong(msg):
    print("WRONG", msg)
    sys.exit(0)
try:
{body}
except ApfMjError as exc:
    msg = str(exc)
    lines = msg.splitlines() or [""]
    print("RAISED", type(exc).__name__, len(lines), lines[0])
    sys.exit(0)
print("ACCEPTED")
"""


# -------------------------------------------------------------------------------------------
# Running one command
@dataclass
class Cmd:
    argv: list[str]
    expect: str  # error | success | either | run | ran | api-raise | api-accept | api-either
    allowed: list[Path] = field(default_factory=list)  # the folders / files it may write
    env: dict = field(default_factory=dict)
    timeout: float = TIMEOUT
    after: Callable | None = None  # (Sandbox, Result) -> [(class, reason)]
    watch: list[str] = field(default_factory=list)  # device nodes that must stay char devices


@dataclass
class Result:
    rc: int | None
    stdout: str
    stderr: str
    peak_mb: float
    wall_s: float
    timed_out: bool = False
    killed_mb: float | None = None


def _group_rss_mb(pgid: int) -> float:
    """The largest resident memory [MB] of a process of group ``pgid`` now (VmHWM)."""
    best = 0.0
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            with open(f"/proc/{entry.name}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
            if int(fields[2]) != pgid:
                continue
            with open(f"/proc/{entry.name}/status") as fh:
                for line in fh:
                    if line.startswith(("VmHWM:", "VmRSS:")):
                        best = max(best, int(line.split()[1]) / 1024)
        except (OSError, IndexError, ValueError):
            continue
    return best


def _tail(path: Path, limit: int = 20000) -> str:
    with open(path, "rb") as fh:
        fh.seek(0, os.SEEK_END)
        size = fh.tell()
        fh.seek(max(0, size - limit))
        return fh.read().decode("utf-8", "replace")


def execute(cmd: Cmd, cwd: Path, home: Path, logs: Path) -> Result:
    """Run ``cmd`` through the launcher in its own session: its peak memory, exit code, output;
    killed (the whole group) at its timeout or above KILL_MB."""
    env = {**os.environ, "HOME": str(home), **cmd.env}
    logs.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=logs, prefix="cmd")
    os.close(fd)
    res = Path(name)
    res.unlink()
    out, err = res.with_suffix(".out"), res.with_suffix(".err")
    t0 = time.perf_counter()
    with open(out, "wb") as fo, open(err, "wb") as fe:
        proc = subprocess.Popen(
            [PY, "-S", "-c", _LAUNCH, str(res), *cmd.argv],
            cwd=cwd,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=fo,
            stderr=fe,
            start_new_session=True,
        )
        polled, timed_out, killed = 0.0, False, None
        last_poll = 0.0
        while True:
            try:
                proc.wait(timeout=0.05)
                break
            except subprocess.TimeoutExpired:
                pass
            now = time.perf_counter()
            if now - last_poll > 0.25:
                last_poll = now
                polled = max(polled, _group_rss_mb(proc.pid))
            if polled > KILL_MB:
                killed = polled
            elif now - t0 > cmd.timeout:
                timed_out = True
            if timed_out or killed:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait()
                break
    wall = time.perf_counter() - t0
    try:  # anything left in the group (a worker the launcher did not wait for)
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    rc, peak = None, polled
    if res.exists():
        kb, code = res.read_text().split()
        rc, peak = int(code), max(polled, int(kb) / 1024)
    return Result(rc, _tail(out), _tail(err), peak, wall, timed_out, killed)


def _lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.strip()]


def classify(cmd: Cmd, r: Result) -> list[tuple[str, str]]:
    """The faults of one command's result: [(class, reason)], empty when it is ok."""
    if r.timed_out:
        return [("hang", f"no exit within {cmd.timeout:.0f} s (peak so far {r.peak_mb:.0f} MB)")]
    if r.killed_mb is not None:
        return [("memory", f"killed at {r.killed_mb:.0f} MB")]
    faults = []
    if r.peak_mb > MEMORY_MB:
        faults.append(("memory", f"peak {r.peak_mb:.0f} MB"))
    if "Traceback" in r.stderr:
        last = _lines(r.stderr)[-1] if _lines(r.stderr) else ""
        faults.append(("traceback", last[:300]))
        return faults
    err = _lines(r.stderr)
    # the notes apf-mj prints before an error (the bad lines it names) are not the error
    errors = [x for x in err if not x.startswith(NOTES)]
    one_line = r.rc == 2 and len(errors) == 1
    e = cmd.expect
    if e.startswith("api-"):
        out = _lines(r.stdout)
        last = out[-1] if out else ""
        if r.rc != 0:
            faults.append(("other", f"snippet exit {r.rc}: {(err or [''])[-1][:200]}"))
        elif last.startswith("WRONG"):
            faults.append(("other", last[6:]))
        elif last.startswith("RAISED"):
            _, cls, n, *msg = last.split(" ", 3)
            if e == "api-accept":
                faults.append(("other", f"refused where acceptance is right: {cls}: {msg}"))
            elif n != "1":
                faults.append(("other", f"{cls} with a message of {n} lines"))
        elif last == "ACCEPTED":
            if e == "api-raise":
                faults.append(("other", "accepted: expected an ApfMjError"))
        else:
            faults.append(("other", f"snippet printed {last[:200]!r}"))
        return faults
    if e == "error" and not one_line:
        if r.rc == 2:
            extra = [x for x in errors if not x.startswith("apf-mj: error:")] or errors
            faults.append(
                (
                    "other",
                    f"exit 2 with {len(errors)} stderr lines that are not notes "
                    f"(the first: {extra[0][:120]})",
                )
            )
        else:
            faults.append(("other", f"exit {r.rc}, expected 2 and one stderr line"))
    elif e == "success" and r.rc != 0:
        faults.append(("other", f"exit {r.rc}, expected 0: {(err or [''])[-1][:200]}"))
    elif e in ("either", "run") and not (r.rc == 0 or (e == "run" and r.rc == 1) or one_line):
        codes = "0 or 2" if e == "either" else "0, 1 or 2"
        extra = [x for x in errors if not x.startswith("apf-mj: error:")] or errors or [""]
        faults.append(
            (
                "other",
                f"exit {r.rc} with {len(errors)} stderr lines that are not notes, expected "
                f"{codes} (one line) (the first: {extra[0][:120]})",
            )
        )
    elif e == "ran" and r.rc not in (0, 1):
        faults.append(("other", f"exit {r.rc}, expected a run (0 or 1): {(err or [''])[-1]}"))
    return faults


# -------------------------------------------------------------------------------------------
# Snapshots
def snapshot(root: Path, skip: Path) -> dict[str, tuple]:
    """Every entry under ``root`` (links not followed, ``skip`` left out): its kind and, for
    a regular file, size and content digest (size and mtime above 8 MB)."""
    seen: dict[str, tuple] = {}

    def walk(d: str) -> None:
        try:
            entries = list(os.scandir(d))
        except OSError:
            return
        for e in entries:
            if e.path == str(skip):
                continue
            try:
                st = os.lstat(e.path)
            except OSError:
                continue
            if stat.S_ISLNK(st.st_mode):
                seen[e.path] = ("link", os.readlink(e.path))
            elif stat.S_ISDIR(st.st_mode):
                seen[e.path] = ("dir",)
                walk(e.path)
            elif stat.S_ISREG(st.st_mode):
                digest = None
                if st.st_size <= 8 << 20:
                    try:
                        with open(e.path, "rb") as fh:
                            digest = hashlib.sha1(fh.read()).hexdigest()
                    except OSError:
                        digest = "unreadable"
                seen[e.path] = ("file", st.st_size, digest or st.st_mtime_ns)
            else:
                seen[e.path] = ("special", stat.S_IFMT(st.st_mode), st.st_rdev)

    walk(str(root))
    return seen


def _within(p: str, allowed: list[Path]) -> bool:
    path = Path(p)
    for a in allowed:
        if path == a or a in path.parents:
            return True
    return False


def outside_changes(before: dict, after: dict, allowed: list[Path], root: Path) -> list[str]:
    """What changed outside the ``allowed`` paths (a new folder above one of them is fine)."""
    ancestors = {str(p) for a in allowed for p in a.parents}
    changes = []
    for p in sorted(set(before) | set(after)):
        if before.get(p) == after.get(p) or _within(p, allowed):
            continue
        if p not in before and after[p] == ("dir",) and p in ancestors:
            continue
        what = "added" if p not in before else "removed" if p not in after else "changed"
        changes.append(f"{what} {os.path.relpath(p, root)}")
    return changes


_DEVICES = {"/dev/full": (1, 7), "/dev/null": (1, 3)}


def check_device(path: str) -> str | None:
    """Why ``path`` is no longer the character device it was (None: it still is); made again."""
    try:
        st = os.lstat(path)
        if stat.S_ISCHR(st.st_mode):
            return None
        kind = "a link" if stat.S_ISLNK(st.st_mode) else "a regular file or other"
    except FileNotFoundError:
        kind = "gone"
    try:  # restore the machine's device node
        if os.path.lexists(path):
            os.unlink(path)
        os.mknod(path, 0o666 | stat.S_IFCHR, os.makedev(*_DEVICES[path]))
        os.chmod(path, 0o666)
    except (OSError, KeyError) as exc:
        kind += f" (could not be made again: {exc})"
    return f"{path} is {kind} now, not a character device"


# -------------------------------------------------------------------------------------------
# Fixtures (built once per run) and sandboxes
class Fixtures:
    def __init__(self, root: Path, rows: int):
        self.root = root / "fixtures"
        self.rows = rows
        self._big: tuple[Path, int] | None = None
        self.scenario_dir: Path | None = None
        self.fp: dict[str, str] = {}
        self.built = False

    def build(self) -> None:
        if self.built:
            return
        self.root.mkdir(parents=True, exist_ok=True)
        r = subprocess.run(
            [PY, "-c", "from apf_mj.scenario import SCENARIO_DIR; print(SCENARIO_DIR)"],
            capture_output=True,
            text=True,
            check=True,
        )
        self.scenario_dir = Path(r.stdout.strip().splitlines()[-1])
        base = self.scenario_dir / "paper_sphere.toml"
        for name, seed in (("a", 3), ("b", 4)):
            (self.root / f"{name}.toml").write_text(SWEEP.format(base=base, seed=seed))
            subprocess.run(
                [*APF, "sweep", f"{name}.toml", "--out", name.upper(), "--workers", "1"]
                + ["--quiet"],
                cwd=self.root,
                check=True,
                capture_output=True,
            )
            (self.root / name.upper() / ".lock").unlink(missing_ok=True)
            rows = read_csv(self.root / name.upper() / "episodes.csv")[1]
            self.fp[name] = rows[0]["sweep_fingerprint"]
        self.built = True

    def big(self) -> tuple[Path, int]:
        """The large folder (``make_folder`` of benchmarks/large_folder.py): (its root with
        large.toml and out/, problems)."""
        if self._big is None:
            where = self.root / "big"
            code = (
                "import sys; from pathlib import Path; sys.path.insert(0, sys.argv[1]); "
                "from large_folder import make_folder; "
                "s, o, p = make_folder(Path(sys.argv[2]), int(sys.argv[3])); print(p)"
            )
            r = subprocess.run(
                [PY, "-c", code, str(HERE), str(where), str(self.rows)],
                capture_output=True,
                text=True,
                check=True,
            )
            (where / "out" / ".lock").unlink(missing_ok=True)
            self._big = (where, int(r.stdout.split()[-1]))
        return self._big


class Sandbox:
    def __init__(self, root: Path, fx: Fixtures):
        self.root = root
        self.work = root / "work"
        self.home = root / "home"
        self.work.mkdir(parents=True)
        self.home.mkdir()
        self.fx = fx

    def copy(self, name: str, to: str | None = None) -> Path:
        """A fixture (a sweep file or a results folder) copied into the working folder."""
        src = self.fx.root / name
        dst = self.work / (to or name)
        if src.is_dir():
            shutil.copytree(src, dst, symlinks=True)
        else:
            shutil.copy(src, dst)
        return dst

    def write(self, rel: str, text: str | bytes) -> Path:
        p = self.work / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(text, bytes):
            p.write_bytes(text)
        else:
            p.write_text(text)
        return p

    def victim(self, name: str = "victim.txt", text: str = "precious\n") -> Path:
        """A file outside every folder a command is named (the snapshot watches it)."""
        p = self.root / name
        p.write_text(text)
        return p


def read_csv(path: Path) -> tuple[list[str], list[dict]]:
    """(header, rows) of a CSV file; rows of a wrong length are left out."""
    text = path.read_bytes().decode("utf-8-sig", "replace")
    lines = list(csv.reader(io.StringIO(text, newline="")))
    if not lines:
        return [], []
    header = lines[0]
    return header, [dict(zip(header, x)) for x in lines[1:] if len(x) == len(header)]


def raw_lines(path: Path) -> list[bytes]:
    return path.read_bytes().splitlines(keepends=True)


def set_cell(path: Path, row: int, column: str, cell: str) -> None:
    """Put ``cell`` (raw CSV text, quotes included) in ``column`` of data row ``row``."""
    lines = raw_lines(path)
    header = next(csv.reader([lines[0].decode()]))
    cells = next(csv.reader([lines[row + 1].decode()]))
    cells[header.index(column)] = "@@CELL@@"
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(cells)
    lines[row + 1] = buf.getvalue().replace("@@CELL@@", cell).encode()
    path.write_bytes(b"".join(lines))


# -------------------------------------------------------------------------------------------
# Checks of outputs (Cmd.after)
def no_foreign_rows(rel: str, foreign: str, what: str, missing_ok: bool = True) -> Callable:
    """``rel`` (a CSV in the sandbox's working folder) holds no row of sweep ``foreign``."""

    def check(sb: Sandbox, r: Result) -> list[tuple[str, str]]:
        p = sb.work / rel
        if not p.exists() or p.is_symlink():
            return [] if missing_ok else [("other", f"{rel} missing")]
        fp = sb.fx.fp[foreign]
        n = sum(row.get("sweep_fingerprint") == fp for row in read_csv(p)[1])
        return [("mixed", f"{what}: {n} rows of sweep {foreign.upper()} in {rel}")] if n else []

    return check


def summary_counts_own(folder: str, own: str) -> Callable:
    """``folder/summary.json`` counts no more episodes than ``folder/episodes.csv`` has rows of
    sweep ``own`` (it counted another sweep's rows as this one's)."""

    def check(sb: Sandbox, r: Result) -> list[tuple[str, str]]:
        p = sb.work / folder / "summary.json"
        if r.rc != 0 or not p.exists():
            return []
        doc = json.loads(p.read_text())
        variants = doc.get("variants", doc)
        total = sum(v.get("episodes", 0) for v in variants.values() if isinstance(v, dict))
        fp = sb.fx.fp[own]
        rows = read_csv(sb.work / folder / "episodes.csv")[1]
        mine = sum(row.get("sweep_fingerprint") == fp for row in rows)
        if total > mine:
            return [("mixed", f"report counted {total} episodes, {folder} holds {mine} of its own")]
        return []

    return check


def strict_json(folder: str) -> Callable:
    def check(sb: Sandbox, r: Result) -> list[tuple[str, str]]:
        p = sb.work / folder / "summary.json"
        if not p.exists():
            return [("other", "no summary.json written")]
        tokens: list[str] = []
        json.loads(p.read_text(), parse_constant=lambda t: tokens.append(t) or 0)
        return [("other", f"summary.json holds {sorted(set(tokens))}")] if tokens else []

    return check


def all_fingerprint(rel: str, own: str, rows: int) -> Callable:
    """After a resume ``rel`` holds exactly ``rows`` rows, every one of sweep ``own``."""

    def check(sb: Sandbox, r: Result) -> list[tuple[str, str]]:
        body = read_csv(sb.work / rel)[1]
        fp = sb.fx.fp[own]
        bad = [x for x in body if x.get("sweep_fingerprint") != fp]
        if bad:
            return [("mixed", f"{len(bad)} rows of another sweep left in {rel} after a resume")]
        if len(body) != rows:
            return [("other", f"{rel} holds {len(body)} rows after a resume, expected {rows}")]
        return []

    return check


def unchanged(rel: str, before: bytes) -> Callable:
    def check(sb: Sandbox, r: Result) -> list[tuple[str, str]]:
        if (sb.work / rel).read_bytes() != before:
            return [("other", f"{rel} was modified by a refused command")]
        return []

    return check


# -------------------------------------------------------------------------------------------
# The cases
@dataclass
class Case:
    category: str
    name: str
    build: Callable[[Sandbox], list[Cmd]]
    check: Callable | None = None  # (Sandbox, [Result]) -> [(class, reason)]


CASES: list[Case] = []


def case(category: str, name: str, check: Callable | None = None):
    def register(fn):
        CASES.append(Case(category, name, fn, check))
        return fn

    return register


def resume(sb: Sandbox, toml: str, folder: str, expect: str = "success", **kw) -> Cmd:
    argv = [*APF, "sweep", toml, "--out", folder, "--workers", "1", "--quiet"]
    return Cmd(argv, expect, allowed=[sb.work / folder], **kw)


def report(sb: Sandbox, folder: str, expect: str = "either", plots: bool = False, **kw) -> Cmd:
    argv = [*APF, "report", folder] + ([] if plots else ["--no-plots"])
    return Cmd(argv, expect, allowed=[sb.work / folder], **kw)


def export(sb: Sandbox, folder: str, expect: str = "either", **kw) -> Cmd:
    return Cmd([*APF, "export", folder], expect, allowed=[sb.work / folder], **kw)


# ---- data mixing ----------------------------------------------------------------------------
def _mixing_cmds(sb: Sandbox, own: str, foreign: str) -> list[Cmd]:
    """report / export / resume / report / export of folder ``own`` holding rows of
    ``foreign``; every output checked for the foreign fingerprint."""
    f = own.upper()
    rows_check = no_foreign_rows(f"{f}/episodes_sorted.csv", foreign, "export")
    return [
        report(sb, f, after=summary_counts_own(f, own)),
        export(sb, f, after=rows_check),
        resume(sb, f"{own}.toml", f, after=all_fingerprint(f"{f}/episodes.csv", own, 6)),
        report(sb, f, "success", after=summary_counts_own(f, own)),
        export(sb, f, "success", after=rows_check),
    ]


@case("mixing", "B's episodes.csv copied into A, then resume/report/export A")
def _(sb):
    sb.copy("a.toml"), sb.copy("b.toml"), sb.copy("A")
    shutil.copy(sb.fx.root / "B" / "episodes.csv", sb.work / "A" / "episodes.csv")
    return _mixing_cmds(sb, "a", "b")


@case("mixing", "B's rows spliced in for the tasks A lacks")
def _(sb):
    sb.copy("a.toml"), sb.copy("A")
    a, b = raw_lines(sb.work / "A" / "episodes.csv"), raw_lines(sb.fx.root / "B" / "episodes.csv")
    header = next(csv.reader([a[0].decode()]))
    at = [header.index(k) for k in ("episode", "variant", "start_index")]

    def key(line: bytes) -> tuple:
        cells = next(csv.reader([line.decode()]))
        return tuple(cells[i] for i in at)

    keep = a[:4]  # the header and A's first 3 rows; B's rows for the other tasks
    keys = {key(x) for x in keep[1:]}
    spliced = [x for x in b[1:] if key(x) not in keys]
    assert len(spliced) == 3, len(spliced)
    (sb.work / "A" / "episodes.csv").write_bytes(b"".join(keep + spliced))
    return _mixing_cmds(sb, "a", "b")


@case("mixing", "A's rows under B's sweep.json, then sweep b.toml")
def _(sb):
    sb.copy("b.toml"), sb.copy("B")
    shutil.copy(sb.fx.root / "A" / "episodes.csv", sb.work / "B" / "episodes.csv")
    return _mixing_cmds(sb, "b", "a")


@case("mixing", "an old folder without the provenance columns is refused")
def _(sb):
    sb.copy("a.toml"), sb.copy("A")
    p = sb.work / "A" / "episodes.csv"
    lines = list(csv.reader(io.StringIO(p.read_text())))
    keep = [i for i, c in enumerate(lines[0]) if c not in ("sweep_name", "sweep_fingerprint")]
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows([[x[i] for i in keep] for x in lines])
    p.write_text(buf.getvalue())
    same = unchanged("A/episodes.csv", p.read_bytes())
    return [
        report(sb, "A", "error", after=same),
        export(sb, "A", "error", after=same),
        resume(sb, "a.toml", "A", "error", after=same),
    ]


# ---- writes outside -------------------------------------------------------------------------
LINKED = (
    ".lock",
    "report.md",
    "summary.json",
    "rejected.txt",
    "episodes.csv",
    "sweep.json",
    "episodes_sorted.csv",
    "outcomes.png",
    "success_by_variant.png",
    "clearance_histogram.png",
)


def _link_case(name: str):
    @case("outside", f"A/{name} a symlink to a file outside: resume, report, export")
    def _(sb):
        sb.copy("a.toml"), sb.copy("A")
        csv_path = sb.work / "A" / "episodes.csv"
        if name == "episodes.csv":  # an outside episodes.csv lacking A's last two tasks
            victim = sb.victim("outside_episodes.csv", "")
            victim.write_bytes(b"".join(raw_lines(csv_path)[:-2]))
        elif name == "sweep.json":
            victim = sb.victim("outside_sweep.json", (sb.work / "A" / name).read_text())
        else:
            victim = sb.victim()
            # a garbage line (a resume writes rejected.txt) and a missing task (it appends)
            csv_path.write_bytes(b"".join(raw_lines(csv_path)[:-1]) + b"garbage\n")
        target = sb.work / "A" / name
        target.unlink(missing_ok=True)
        target.symlink_to(victim)
        return [resume(sb, "a.toml", "A", "either"), report(sb, "A", plots=True), export(sb, "A")]


for _name in LINKED:
    _link_case(_name)


def _part_case(label: str, name_of: Callable[[Sandbox], str]):
    @case("outside", f"sweep-set part name {label}: check and sweep")
    def _(sb):
        sb.copy("a.toml", "part.toml")
        text = (sb.work / "part.toml").read_text()
        (sb.work / "part.toml").write_text(text.replace('name = "t"', f'name = "{name_of(sb)}"'))
        sb.write("set.toml", SET)
        return [
            Cmd([*APF, "check", "set.toml"], "error"),
            Cmd(
                [*APF, "sweep", "set.toml", "--out", "o", "--workers", "1", "--quiet"],
                "error",
                allowed=[sb.work / "o"],
            ),
        ]


_part_case("'../../escaped_part'", lambda sb: "../../escaped_part")
_part_case("absolute", lambda sb: str(sb.root / "abs_part"))
_part_case("'.'", lambda sb: ".")
_part_case("'..'", lambda sb: "..")


def _record_case(label: str, name_of: Callable[[Sandbox], str]):
    @case("outside", f"hand-edited sweep_set.json part {label}: report and export")
    def _(sb):
        sb.copy("A", "s/a")
        victim = sb.root / "victimdir" / "results"
        victim.parent.mkdir()
        shutil.copytree(sb.fx.root / "B", victim)
        abs_victim = sb.root / "abs_victim"
        shutil.copytree(sb.fx.root / "B", abs_victim)
        record = {"name": "s", "parts": [{"name": name_of(sb), "path": "x"}]}
        sb.write("s/sweep_set.json", json.dumps(record))
        return [report(sb, "s", "error", plots=True), export(sb, "s", "error")]


_record_case("'../victimdir/results'", lambda sb: "../victimdir/results")
_record_case("absolute", lambda sb: str(sb.root / "abs_victim"))
_record_case("'.'", lambda sb: ".")


@case("outside", "a set's part folder that is a symlink: report and export")
def _(sb):
    sb.copy("A", "elsewhere/a")
    (sb.work / "s").mkdir()
    (sb.work / "s" / "a").symlink_to(sb.work / "elsewhere" / "a")
    record = {"name": "s", "parts": [{"name": "a", "path": "x"}]}
    sb.write("s/sweep_set.json", json.dumps(record))
    return [report(sb, "s", "error", plots=True), export(sb, "s", "error")]


def _linked_out(sb: Sandbox) -> str:
    """A link in the working folder to a victim file outside it."""
    link = sb.work / "link.out"
    link.symlink_to(sb.victim())
    return str(link)


def _fifo_out(sb: Sandbox) -> str:
    os.mkfifo(sb.work / "fifo.out")
    return str(sb.work / "fifo.out")


_RUN = [*APF, "run", "paper_sphere", "--kinematic", "--set", "planner.max_steps=30"]
#: (label, the command line before its output, its option) of every command that writes a file
WRITERS = (
    ("export A --out", [*APF, "export", "A"], "--out"),
    ("run --trajectory", _RUN, "--trajectory"),
    ("scene --xml", [*APF, "scene", "paper_sphere"], "--xml"),
    ("model --out", [*APF, "model", "--robot", "ur5"], "--out"),
)


def _special_out_case(label: str, argv: list[str], option: str, target: str) -> None:
    @case("outside", f"{label} {target}")
    def _(sb):
        sb.copy("A")
        watch = []
        if target.startswith("/dev/"):
            out, watch = target, [target]
        elif target == "a FIFO":
            out = _fifo_out(sb)
        else:
            out = _linked_out(sb)
        return [Cmd([*argv, option, out], "error", watch=watch)]


for _label, _argv, _option in WRITERS:
    for _target in ("/dev/full", "/dev/null", "a symlink to a file outside", "a FIFO"):
        if _target == "/dev/null" and _label != "export A --out":
            continue
        _special_out_case(_label, _argv, _option, _target)


@case("outside", "ln -s loop loop: export, report, sweep --out loop")
def _(sb):
    sb.copy("a.toml")
    (sb.work / "loop").symlink_to("loop")
    return [
        Cmd([*APF, "export", "loop"], "error"),
        Cmd([*APF, "report", "loop"], "error"),
        Cmd([*APF, "sweep", "a.toml", "--out", "loop", "--quiet"], "error"),
    ]


# ---- hangs and memory ---------------------------------------------------------------------
def _goal_path_case(category: str, label: str, make_csv, run: bool = True, expect="error"):
    """A scenario whose goal path is the CSV ``make_csv(sb)`` names: check (and run)."""

    @case(category, f"goal-path CSV {label}")
    def _(sb):
        csv_name = make_csv(sb)
        sb.write("gp.toml", GOAL_PATH_SCENARIO.format(csv=csv_name))
        cmds = [Cmd([*APF, "check", "gp.toml"], expect)]
        if run:
            cmds.append(Cmd([*APF, "run", "gp.toml", "--kinematic", "--json"], expect))
        return cmds


def _wide(sb: Sandbox) -> str:
    with open(sb.work / "wide.csv", "wb") as fh:
        fh.write(b"t,x,y,z\n")
        chunk = b"0," * 1_000_000
        for _ in range(20):
            fh.write(chunk)
        fh.write(b"0\n")
    return "wide.csv"


def _long(sb: Sandbox) -> str:
    with open(sb.work / "long.csv", "wb") as fh:
        fh.write(b"t,x,y,z,")
        chunk = b"0" * (10 << 20)
        for _ in range(30):
            fh.write(chunk)
    return "long.csv"


def _fifo_csv(sb: Sandbox) -> str:
    os.mkfifo(sb.work / "fifo.csv")
    return "fifo.csv"


_goal_path_case("hangs", '= "/dev/zero"', lambda sb: "/dev/zero")
_goal_path_case("hangs", "a FIFO", _fifo_csv)
_goal_path_case("hangs", "with a line of 20 M fields (40 MB)", _wide, run=False)
_goal_path_case("hangs", "of 300 MB without a newline", _long, run=False)


@case("hangs", "a scenario file that is /dev/zero, a FIFO, 70 MB: check")
def _(sb):
    os.mkfifo(sb.work / "fifo.toml")
    with open(sb.work / "huge.toml", "wb") as fh:
        fh.write(b"# " + b"x" * (70 << 20) + b"\n")
    return [
        Cmd([*APF, "check", "/dev/zero"], "error"),
        Cmd([*APF, "check", "fifo.toml"], "error"),
        Cmd([*APF, "check", "huge.toml"], "error"),
        Cmd([*APF, "sweep", "fifo.toml", "--out", "o", "--quiet"], "error"),
    ]


@case("hangs", "A/episodes.csv a FIFO: report, export, resume")
def _(sb):
    sb.copy("a.toml"), sb.copy("A")
    (sb.work / "A" / "episodes.csv").unlink()
    os.mkfifo(sb.work / "A" / "episodes.csv")
    return [report(sb, "A", "error"), export(sb, "A", "error"), resume(sb, "a.toml", "A", "error")]


def _planner_case(algorithm: str, key: str, value: str, timeout: float = TIMEOUT):
    @case("hangs", f"run paper_gantry --set planner.algorithm={algorithm} {key}={value}")
    def _(sb):
        argv = [*APF, "run", "paper_gantry", "--kinematic"]
        argv += ["--set", f'planner.algorithm="{algorithm}"', "--set", f"planner.{key}={value}"]
        return [Cmd(argv, "error", timeout=timeout)]


_planner_case("ompl", "ompl_velocity_scale", "1e-6", LONG)
_planner_case("ompl", "ompl_velocity_scale", "1e-300")
_planner_case("ompl", "ompl_acceleration", "1e-300")
_planner_case("ompl", "ompl_jerk", "1e-300")
_planner_case("apf-guided", "guided_waypoint_spacing", "1e-9")


def _large_case(label: str, argv_of: Callable[[Sandbox, int], list[str]]):
    @case("hangs", f"large folder: {label}")
    def _(sb):
        where, problems = sb.fx.big()
        shutil.copytree(where, sb.work / "big")
        return [Cmd(argv_of(sb, problems), "success", [sb.work / "big" / "out"], timeout=LONG)]


_large_case("report", lambda sb, n: [*APF, "report", "big/out"])
_large_case("report --no-plots", lambda sb, n: [*APF, "report", "big/out", "--no-plots"])
_large_case("export", lambda sb, n: [*APF, "export", "big/out"])
_large_case(
    "resume",
    lambda sb, n: (
        [*APF, "sweep", "big/large.toml", "--out", "big/out", "--workers", "1"]
        + ["--quiet", "--episodes", str(n)]
    ),
)


# ---- tracebacks ---------------------------------------------------------------------------
def _quat_csv(value: str) -> Callable[[Sandbox], str]:
    def make(sb: Sandbox) -> str:
        bad = f"2,0.45,0.4,0.35,{value},0,{value},0\n"
        sb.write("quat.csv", GOOD_PATH + bad)
        return "quat.csv"

    return make


for _v in ("nan", "inf"):
    _goal_path_case("tracebacks", f"quaternion {_v}: check and run --kinematic", _quat_csv(_v))


def _no_nan_output(sb: Sandbox, r: Result) -> list[tuple[str, str]]:
    if r.rc in (0, 1) and re.search(r"\bNaN\b|\bnan\b", r.stdout):
        return [("other", "run --json printed NaN figures (a NaN goal orientation)")]
    return []


@case("tracebacks", "goal-path CSV quaternion 1e308: check and run --kinematic")
def _(sb):
    sb.write("gp.toml", GOAL_PATH_SCENARIO.format(csv=_quat_csv("1e308")(sb)))
    return [
        Cmd([*APF, "check", "gp.toml"], "either"),
        Cmd([*APF, "run", "gp.toml", "--kinematic", "--json"], "run", after=_no_nan_output),
    ]


_goal_path_case("tracebacks", 'csv = "a\\u0000b.csv"', lambda sb: "a\\u0000b.csv")


def _check_agrees_with_run(sb: Sandbox, results: list[Result]) -> list[tuple[str, str]]:
    check, run = results
    if check.rc == 0 and run.rc == 2:
        return [("other", "check accepted a scenario that run cannot build")]
    return []


def _tool_case(key: str, old: str):
    @case("tracebacks", f"[tool] {key} = 1e-7: check, then run", check=_check_agrees_with_run)
    def _(sb):
        text = (sb.fx.scenario_dir / "paper_gantry_tool.toml").read_text()
        edited = re.sub(rf"^{key} = {re.escape(old)}", f"{key} = 1e-7", text, count=1, flags=re.M)
        assert edited != text, key
        sb.write("tool.toml", edited)
        return [
            Cmd([*APF, "check", "tool.toml"], "either"),
            Cmd([*APF, "run", "tool.toml", "--kinematic", "--set", "planner.max_steps=30"], "run"),
        ]


_tool_case("length", "0.15")
_tool_case("radius", "0.02")


def _not_exported(cell: str) -> Callable:
    def check(sb: Sandbox, r: Result) -> list[tuple[str, str]]:
        p = sb.work / "A" / "episodes_sorted.csv"
        if r.rc == 0 and p.exists() and cell.encode() in p.read_bytes():
            return [("other", f"export wrote the row whose cell is {cell}")]
        return []

    return check


def _typed_cell_case(column: str, cell: str):
    @case("tracebacks", f"report/export of a row whose {column} is {cell}")
    def _(sb):
        sb.copy("A")
        set_cell(sb.work / "A" / "episodes.csv", 0, column, cell)
        return [
            report(sb, "A"),
            report(sb, "A", plots=True),
            export(sb, "A", after=_not_exported(cell)),
        ]


_typed_cell_case("min_clearance", "abc")
_typed_cell_case("contacts", "lots")
_typed_cell_case("sim_time", '"1,5"')


@case("tracebacks", "a 40 KB TOML file with one dotted key 20,000 levels deep")
def _(sb):
    sb.write("deep.toml", "a." * 19999 + "a = 1\n")
    return [
        Cmd([*APF, "check", "deep.toml"], "error"),
        Cmd([*APF, "run", "deep.toml", "--kinematic"], "error"),
        Cmd([*APF, "sweep", "deep.toml", "--out", "o", "--quiet"], "error"),
    ]


@case("tracebacks", "a TOML integer of 5,000 digits: in a file and in --set")
def _(sb):
    text = (sb.fx.scenario_dir / "paper_sphere.toml").read_text()
    sb.write("bigint.toml", text + "max_steps = " + "1" * 5000 + "\n")
    return [
        Cmd([*APF, "check", "bigint.toml"], "error"),
        Cmd(
            [
                *APF,
                "run",
                "paper_sphere",
                "--kinematic",
                "--set",
                "planner.max_steps=" + "1" * 5000,
            ],
            "error",
        ),
    ]


@case("tracebacks", "MUJOCO_GL=bogus: apf-mj --version, list, run")
def _(sb):
    env = {"MUJOCO_GL": "bogus"}
    return [
        Cmd([*APF, "--version"], "either", env=env),
        Cmd([*APF, "list"], "either", env=env),
        Cmd([*APF, "run", "paper_sphere", "--kinematic"], "either", env=env),
    ]


# ---- the Python API and dm_env ------------------------------------------------------------
def api(name: str, body: str, mode: str = "raise", needs: tuple[str, ...] = ()):
    @case("api", name)
    def _(sb):
        for n in needs:
            sb.copy(n)
        code = API_WRAP.format(body=textwrap.indent(textwrap.dedent(body).strip(), "    "))
        return [Cmd([PY, "-c", code], f"api-{mode}")]


SPHERE = 'sc = apf_mj.load_scenario("paper_sphere", {"planner.max_steps": 20})'

api(
    "Servo('ur5').reset([nan]*6) then step()",
    """
    from apf_mj import Servo
    s = Servo("ur5")
    s.reset([nan] * 6)
    q = s.step()
    if not np.all(np.isfinite(q)):
        wrong(f"reset accepted NaN joints and step() returned {q.tolist()}")
    """,
)
for _label, _pos in (
    ("NaN", "(nan, 0.0, 0.3)"),
    ("inf", "(inf, 0.0, 0.3)"),
    ("1e300", "(1e300, 0.0, 0.3)"),
):
    api(
        f"Servo.set_goal(Pose({_label} position))",
        f"""
        from apf_mj import Pose, Servo
        s = Servo("ur5")
        s.set_goal(Pose({_pos}, (1.0, 0.0, 0.0, 0.0)))
        q = s.step()
        wrong(f"accepted; step() returned {{q.tolist()}}")
        """,
    )
api(
    "Pose with a zero quaternion",
    """
    from apf_mj import Pose
    p = Pose((0.3, 0.1, 0.2), (0.0, 0.0, 0.0, 0.0))
    wrong(f"accepted: {p}")
    """,
)
api(
    "run_episode(sc, [nan]*6)",
    f"""
    import apf_mj
    {SPHERE}
    r, _ = apf_mj.run_episode(sc, [nan] * 6, mode="kinematic")
    wrong(f"ran: outcome {{r.outcome}} ({{r.reason}})")
    """,
)
api(
    "run_episode(sc, [100]*6)",
    f"""
    import apf_mj
    {SPHERE}
    r, _ = apf_mj.run_episode(sc, [100.0] * 6, mode="kinematic")
    wrong(f"ran clamped: outcome {{r.outcome}}")
    """,
)
api(
    "run_episode(sc, start_index=99)",
    f"""
    import apf_mj
    {SPHERE}
    apf_mj.run_episode(sc, start_index=99, mode="kinematic")
    """,
)
api(
    "run_episode('paper_sphere') (a name: loaded, or refused)",
    """
    import apf_mj
    apf_mj.run_episode("paper_sphere", mode="kinematic")
    """,
    mode="either",
)
api(
    "time_parameterise of a NaN path",
    """
    from apf_mj.global_planning.trajectory import time_parameterise
    tp = time_parameterise([[0.0, 0.0], [nan, 1.0]], 1.0, 1.0, 1.0, 0.01)
    wrong(f"returned a timed path: {type(tp).__name__}")
    """,
)
api(
    "with_settings(None, {...})",
    """
    import apf_mj
    apf_mj.with_settings(None, {"planner.escape": False})
    """,
)
api(
    "Servo.set_obstacle(5, ...)",
    """
    import apf_mj
    sc = apf_mj.load_scenario("paper_sphere")
    s = apf_mj.Servo(sc.robot, sc.obstacles, sc.planner, goal=sc.goal)
    s.set_obstacle(5, sc.obstacles[0])
    """,
)
api(
    "replay(a.toml, 0, variant=99)",
    """
    from apf_mj import replay
    replay("a.toml", 0, 99)
    """,
    needs=("a.toml",),
)
api(
    "summarize([{}])",
    """
    from apf_mj import summarize
    summarize([{}])
    """,
)
api(
    "read_rows(folder) (read, or refused)",
    """
    from apf_mj import read_rows
    rows = read_rows("A")
    if len(rows) != 6:
        wrong(f"read_rows of a 6-row folder gave {len(rows)} rows")
    """,
    mode="either",
    needs=("A",),
)
api(
    "read_rows of a path that does not exist (beyond the issue's list)",
    """
    from apf_mj import read_rows
    rows = read_rows("no_such_folder")
    wrong(f"gave {len(rows)} rows")
    """,
)
api(
    "numpy scalars as overrides (accepted)",
    """
    import apf_mj
    values = {
        "planner.max_steps": np.int64(50),
        "planner.escape": np.bool_(False),
        "planner.k_rep": np.float64(0.01),
    }
    sc = apf_mj.load_scenario("paper_sphere")
    for s in (apf_mj.with_settings(sc, values), apf_mj.load_scenario("paper_sphere", values)):
        p = s.planner
        if (p.max_steps, p.escape, p.k_rep) != (50, False, 0.01):
            wrong(f"values {(p.max_steps, p.escape, p.k_rep)}")
    """,
    mode="accept",
)
api(
    "dm_env.load(time_limit=inf)",
    """
    from apf_mj import dm_env
    dm_env.load("paper_sphere", time_limit=inf)
    """,
)
for _index in (99, -1):
    api(
        f"dm_env.load(start_index={_index}) (refused at load)",
        f"""
        from apf_mj import dm_env
        env = dm_env.load("paper_sphere", start_index={_index})
        try:
            env.reset()
        except ApfMjError as exc:
            wrong(f"load accepted it, reset() raised {{type(exc).__name__}}")
        wrong("load and reset() accepted it")
        """,
    )
for _label, _action in (("NaN", "nan"), ("inf", "inf")):
    api(
        f"dm_env: a {_label} action",
        f"""
        from apf_mj import dm_env
        env = dm_env.load("paper_sphere", time_limit=0.1)
        env.reset()
        ts = env.step([{_action}] * 6)
        wrong(f"stepped: qpos {{ts.observation['qpos'].tolist()}}")
        """,
    )


# ---- smaller ------------------------------------------------------------------------------
def _merged(sb: Sandbox, r: Result) -> list[tuple[str, str]]:
    if r.rc not in (0, 1):
        return []
    runs = [json.loads(line) for line in _lines(r.stdout) if line.startswith("{")]
    if not runs:
        return [("other", "run --json printed no episode")]
    if runs[0]["steps"] > 40:
        return [("other", f"[planner] replaced: max_steps = 40 lost ({runs[0]['steps']} steps)")]
    return []


@case("smaller", "--set planner={k_rep=0.01} merges (or is refused)")
def _(sb):
    text = (sb.fx.scenario_dir / "paper_sphere.toml").read_text()
    sb.write("small.toml", text + "max_steps = 40\n")
    argv = [*APF, "run", "small.toml", "--kinematic", "--json", "--set", "planner={k_rep=0.01}"]
    return [Cmd(argv, "run", after=_merged)]


@case("smaller", "two variants with identical labels are refused at load")
def _(sb):
    text = (sb.fx.root / "a.toml").read_text()
    sb.write("grid.toml", text.replace("escape = [true, false]", "escape = [true, true]"))
    head = text.split("[variants]")[0]
    sb.write("list.toml", head + "[[variant]]\nk_rep = 0.1\n\n[[variant]]\nk_rep = 0.1\n")
    return [
        Cmd([*APF, "check", "grid.toml"], "error"),
        Cmd([*APF, "check", "list.toml"], "error"),
        Cmd([*APF, "sweep", "grid.toml", "--out", "o", "--quiet"], "error", [sb.work / "o"]),
    ]


@case("smaller", "guided_max_queries = 0 is accepted")
def _(sb):
    text = (sb.fx.scenario_dir / "paper_sphere.toml").read_text()
    sb.write("g.toml", text + 'algorithm = "apf-guided"\nguided_max_queries = 0\n')
    sweep = (
        (sb.fx.root / "a.toml")
        .read_text()
        .replace("escape = [true, false]", 'algorithm = ["apf-guided"]\nguided_max_queries = [0]')
    )
    sb.write("gs.toml", sweep)
    return [
        Cmd([*APF, "check", "g.toml", "gs.toml"], "success"),
        Cmd([*APF, "run", "g.toml", "--kinematic", "--set", "planner.max_steps=50"], "ran"),
        Cmd(
            [*APF, "run", "paper_sphere", "--kinematic", "--set", 'planner.algorithm="apf-guided"']
            + ["--set", "planner.guided_max_queries=0", "--set", "planner.max_steps=50"],
            "ran",
        ),
    ]


def _no_cr(sb: Sandbox, r: Result) -> list[tuple[str, str]]:
    data = (sb.work / "A" / "episodes.csv").read_bytes()
    faults = []
    if b"\r" in data:
        n = data.count(b"\r")
        faults.append(("other", f"episodes.csv keeps {n} carriage returns after a resume"))
    if len(read_csv(sb.work / "A" / "episodes.csv")[1]) != 6:
        faults.append(("other", "episodes.csv does not hold A's 6 rows after a resume"))
    return faults


@case("smaller", "a CRLF episodes.csv has no \\r after a resume")
def _(sb):
    sb.copy("a.toml"), sb.copy("A")
    p = sb.work / "A" / "episodes.csv"
    p.write_bytes(b"".join(raw_lines(p)[:-1]).replace(b"\n", b"\r\n"))  # a task to run
    return [resume(sb, "a.toml", "A", after=_no_cr)]


@case("smaller", "a BOM-prefixed episodes.csv is accepted: report, export, resume")
def _(sb):
    sb.copy("a.toml"), sb.copy("A")
    p = sb.work / "A" / "episodes.csv"
    p.write_bytes(b"\xef\xbb\xbf" + p.read_bytes())
    return [report(sb, "A", "success"), export(sb, "A", "success"), resume(sb, "a.toml", "A")]


_goal_path_case(
    "smaller",
    "with a duplicate column 'z,z' is refused",
    lambda sb: sb.write("dup.csv", "t,x,y,z,z\n0,0.45,0.2,0.35,0.9\n2,0.45,0.4,0.35,0.9\n").name,
)


@case("smaller", "a header repeating a column in episodes.csv: report, export")
def _(sb):
    sb.copy("A")
    p = sb.work / "A" / "episodes.csv"
    lines = raw_lines(p)
    lines[0] = lines[0].replace(b",reason,", b",outcome,", 1)
    p.write_bytes(b"".join(lines))
    return [report(sb, "A", "error"), export(sb, "A", "error")]


@case("smaller", "summary.json has no NaN/Infinity tokens")
def _(sb):
    sb.copy("A")  # no episode reaches its goal: the time statistics have no values
    sb.copy("A", "N")  # a sweep.json holding a non-finite number (copied into the summary)
    meta = json.loads((sb.work / "N" / "sweep.json").read_text())
    meta["note"] = float("nan")
    (sb.work / "N" / "sweep.json").write_text(json.dumps(meta))
    return [
        report(sb, "A", "success", after=strict_json("A")),
        report(sb, "N", "success", after=strict_json("N")),
    ]


# -------------------------------------------------------------------------------------------
# The campaign
def _short(argv: list[str], sb: Sandbox) -> str:
    if argv[:2] == [PY, "-c"]:
        return "python -c <the snippet>"
    parts = []
    for a in argv:
        a = a.replace(str(sb.work) + "/", "").replace(str(sb.root), "$SANDBOX")
        if a == APF[-1] or a == PY:
            a = "apf-mj" if a == APF[-1] else "python"
        if len(a) > 60:
            a = a[:40] + f"...({len(a)} chars)"
        parts.append(a)
    return " ".join(parts)


def run_case(c: Case, n: int, root: Path, fx: Fixtures) -> dict:
    sb = Sandbox(root / "cases" / f"{n:03d}", fx)
    logs = root / "logs" / f"{n:03d}"
    t0 = time.perf_counter()
    faults: list[tuple[str, str]] = []
    commands = []
    try:
        cmds = c.build(sb)
    except Exception as exc:  # a bug of this script: say so, do not blame the project
        return {
            "category": c.category,
            "case": c.name,
            "class": "setup",
            "reasons": [f"the campaign could not build the case: {exc!r}"],
            "commands": [],
            "wall_s": 0.0,
        }
    results = []
    for cmd in cmds:
        before = snapshot(sb.root, sb.home)
        r = execute(cmd, sb.work, sb.home, logs)
        after = snapshot(sb.root, sb.home)
        got = classify(cmd, r)
        changes = outside_changes(before, after, cmd.allowed, sb.root)
        if changes:
            got.append(("outside", "; ".join(changes[:4]) + (" ..." if len(changes) > 4 else "")))
        for dev in cmd.watch:
            why = check_device(dev)
            if why:
                got.append(("outside", why))
        if cmd.after is not None and not r.timed_out and r.killed_mb is None:
            try:
                got += cmd.after(sb, r)
            except Exception as exc:
                got.append(("other", f"its outputs could not be checked: {exc!r}"))
        results.append(r)
        err = _lines(r.stderr)
        commands.append(
            {
                "argv": _short(cmd.argv, sb),
                "expect": cmd.expect,
                "rc": r.rc,
                "peak_mb": round(r.peak_mb, 1),
                "wall_s": round(r.wall_s, 2),
                "stderr_last": err[-1][:400] if err else "",
                "stdout_last": (_lines(r.stdout) or [""])[-1][:400],
                "faults": [list(f) for f in got],
            }
        )
        faults += [(k, f"[{_short(cmd.argv, sb)}] {why}") for k, why in got]
    if c.check is not None and len(results) == len(cmds):
        try:
            faults += c.check(sb, results)
        except Exception as exc:
            faults.append(("other", f"the case's outputs could not be checked: {exc!r}"))
    kinds = [k for k, _ in faults]
    cls = next((k for k in WORST if k in kinds), "ok")
    return {
        "category": c.category,
        "case": c.name,
        "class": cls,
        "reasons": [f"{k}: {why}" for k, why in faults],
        "commands": commands,
        "wall_s": round(time.perf_counter() - t0, 2),
    }


def table(records: list[dict]) -> str:
    cols = ("tried", *CLASSES)
    lines = [f"{'category':24s}" + "".join(f"{c:>10s}" for c in cols)]
    totals = dict.fromkeys(cols, 0)
    for key, title in CATEGORIES.items():
        rs = [r for r in records if r["category"] == key]
        if not rs:
            continue
        counts = {"tried": len(rs), **{c: sum(r["class"] == c for r in rs) for c in CLASSES}}
        for c in cols:
            totals[c] += counts[c]
        lines.append(f"{title:24s}" + "".join(f"{counts[c]:10d}" for c in cols))
    lines.append(f"{'total':24s}" + "".join(f"{totals[c]:10d}" for c in cols))
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=sorted(CATEGORIES), help="run one category")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--rows", type=int, default=120_000, help="rows of the large folder")
    ap.add_argument("--keep", type=Path, help="build the sandboxes here and keep them")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = ap.parse_args()
    if args.keep is not None:
        args.keep.mkdir(parents=True, exist_ok=True)
        root = Path(tempfile.mkdtemp(prefix="campaign_", dir=args.keep)).resolve()
    else:
        root = Path(tempfile.mkdtemp(prefix="apf_mj_campaign_")).resolve()
    t0 = time.perf_counter()
    records = []
    try:
        fx = Fixtures(root, args.rows)
        try:
            fx.build()
        except subprocess.CalledProcessError as exc:
            err = (exc.stderr or b"").decode("utf-8", "replace").strip().splitlines()
            print(f"the fixture sweeps could not be made: {exc}; {err[-1:]}", file=sys.stderr)
            return 0
        cases = [c for c in CASES if args.only in (None, c.category)]
        for n, c in enumerate(cases):
            rec = run_case(c, n, root, fx)
            records.append(rec)
            if not args.quiet:
                peak = max((x["peak_mb"] for x in rec["commands"]), default=0.0)
                print(
                    f"[{n + 1:3d}/{len(cases)}] {rec['class']:9s} {rec['wall_s']:6.1f} s "
                    f"{peak:6.0f} MB  {c.category}: {c.name}",
                    file=sys.stderr,
                    flush=True,
                )
    finally:
        if args.keep is None:
            shutil.rmtree(root, ignore_errors=True)
    wall = time.perf_counter() - t0
    bad = [r for r in records if r["class"] != "ok"]
    if args.json:
        doc = {
            "seconds": round(wall, 1),
            "sandbox": str(root) if args.keep else None,
            "categories": {
                k: {
                    "tried": sum(r["category"] == k for r in records),
                    **{
                        c: sum(r["category"] == k and r["class"] == c for r in records)
                        for c in CLASSES
                    },
                }
                for k in CATEGORIES
                if any(r["category"] == k for r in records)
            },
            "cases": records,
        }
        print(json.dumps(doc, indent=2))
        return 0
    print(table(records))
    print(f"\n{len(records)} cases in {wall:.0f} s; {len(bad)} not ok")
    for r in bad:
        print(f"\n[{r['class']}] {CATEGORIES[r['category']]}: {r['case']}")
        for why in r["reasons"]:
            print(f"    {why}")
        for cmd in r["commands"]:
            if not cmd["faults"]:
                continue
            if cmd["stderr_last"]:
                print(f"    stderr of `{cmd['argv']}`, last line: {cmd['stderr_last']}")
            else:
                print(f"    stderr of `{cmd['argv']}` empty; stdout: {cmd['stdout_last']}")
    if args.keep:
        print(f"\nsandboxes kept in {root}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
