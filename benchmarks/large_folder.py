"""Peak memory of ``report``, ``export`` and a resume on a large results folder.

A results folder of a million rows (a cluster sweep: 500,000 problems x 2 variants, about
0.8 GB of CSV) is generated from a real 2-problem kinematic sweep: its rows are repeated with
new episode numbers, so every line is a valid row of that sweep with its provenance. Then each
command runs in a fresh process and its peak resident memory (``ru_maxrss``) is printed::

    python benchmarks/large_folder.py --rows 1000000      # ~3 min, ~2.5 GB of disk in /tmp
    python benchmarks/large_folder.py --rows 120000 --keep /tmp/big

The resume is ``apf-mj sweep`` on the same sweep with ``--episodes`` equal to the folder's
problems (nothing to run: it checks every line and repairs the 3 bad lines planted at the
end, rewriting the whole file). ``tests/test_results_memory.py`` runs this at a million rows
(marked ``slow``) and asserts the issue's bound: <= 500 MB for each command.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SWEEP = """
name = "large"
base = "{base}"
episodes = 2
seed = 3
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


def make_folder(where: Path, rows: int) -> tuple[Path, Path, int]:
    """A sweep file and its results folder with ``rows`` rows (an even number): (sweep file,
    folder, problems)."""
    from apf_mj.scenario import SCENARIO_DIR
    from apf_mj.sweep import run_sweep

    where.mkdir(parents=True, exist_ok=True)
    sweep = where / "large.toml"
    sweep.write_text(SWEEP.format(base=SCENARIO_DIR / "paper_sphere.toml"))
    out = where / "out"
    run_sweep(sweep, out, workers=1, progress=False)
    lines = (out / "episodes.csv").read_bytes().splitlines(keepends=True)
    header, body = lines[0], lines[1:]
    tails = {}
    for line in body:  # "episode,variant,rest": one template per variant
        e, v, rest = line.split(b",", 2)
        tails.setdefault(int(v), rest)
    problems = rows // len(tails)
    with open(out / "episodes.csv", "wb") as fh:
        fh.write(header)
        chunk = []
        for e in range(problems):
            for v, rest in sorted(tails.items()):
                chunk.append(b"%d,%d," % (e, v) + rest)
            if len(chunk) >= 20000:
                fh.write(b"".join(chunk))
                chunk = []
        fh.write(b"".join(chunk))
        fh.write(b"garbage\n" + b"1,2,3\n" + body[0])  # 3 bad lines: a resume repairs them
    meta = json.loads((out / "sweep.json").read_text())
    meta["episodes"] = problems
    (out / "sweep.json").write_text(json.dumps(meta, indent=2))
    return sweep, out, problems


# A small launcher: a child forked from *this* process would count its copy of this process's
# memory (before exec) in its peak, so a bare interpreter forks and execs the command instead
# and prints the command's peak resident memory [KB] and exit code.
_LAUNCH = """
import os, sys
pid = os.fork()
if pid == 0:
    os.execv(sys.argv[1], sys.argv[1:])
_, status, usage = os.wait4(pid, 0)
print(usage.ru_maxrss, os.waitstatus_to_exitcode(status))
"""


def _start(argv: list[str]) -> tuple[subprocess.Popen, float]:
    """Start ``argv`` under the launcher; (the launcher, its start time)."""
    proc = subprocess.Popen(
        [sys.executable, "-S", "-c", _LAUNCH, *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    return proc, time.perf_counter()


def _finish(proc: subprocess.Popen, t0: float) -> tuple[float, float, int]:
    """Wait for a launcher; (the command's peak resident memory [MB], wall time [s], exit code)."""
    out, _ = proc.communicate()
    if proc.returncode != 0:
        raise subprocess.CalledProcessError(proc.returncode, proc.args, out)
    kb, code = out.split()[-2:]
    return int(kb) / 1024, time.perf_counter() - t0, int(code)


def peak_mb(argv: list[str]) -> tuple[float, float, int]:
    """Run ``argv``; (its peak resident memory [MB], its wall time [s], its exit code)."""
    return _finish(*_start(argv))


def measure(rows: int, where: Path, parallel: bool = False) -> dict:
    """Generate the folder, then run each command in a fresh process. ``parallel``: ``report``
    and ``export`` (which only read the folder) at the same time, then the resume (which
    rewrites it); each peak is still its own process's, the wall times overlap."""
    t0 = time.perf_counter()
    sweep, out, problems = make_folder(where, rows)
    size = (out / "episodes.csv").stat().st_size
    made = time.perf_counter() - t0
    cli = [sys.executable, "-m", "apf_mj"]
    runs = {
        "report": cli + ["report", str(out), "--no-plots"],
        "export": cli + ["export", str(out)],
        "resume": cli
        + ["sweep", str(sweep), "--out", str(out), "--workers", "1", "--quiet"]
        + ["--episodes", str(problems)],
    }
    result = {"rows": rows, "csv_mb": size / 1e6, "generate_s": made, "commands": {}}
    steps = [["report", "export"], ["resume"]] if parallel else [[name] for name in runs]
    for step in steps:
        started = {name: _start(runs[name]) for name in step}
        for name, launched in started.items():
            mb, wall, code = _finish(*launched)
            result["commands"][name] = {"peak_mb": mb, "wall_s": wall, "exit": code}
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--keep", type=Path, help="build the folder here and keep it")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    where = args.keep or Path(tempfile.mkdtemp(prefix="apf_mj_large_"))
    try:
        result = measure(args.rows, where)
    finally:
        if args.keep is None:
            shutil.rmtree(where, ignore_errors=True)
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(
        f"{result['rows']} rows, {result['csv_mb']:.0f} MB of CSV "
        f"(generated in {result['generate_s']:.0f} s)"
    )
    for name, r in result["commands"].items():
        print(f"  {name:7s} peak {r['peak_mb']:6.0f} MB  {r['wall_s']:6.1f} s  exit {r['exit']}")


if __name__ == "__main__":
    main()
