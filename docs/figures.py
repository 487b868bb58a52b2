#!/usr/bin/env python3
"""The documentation's figures, generated, never typed by hand (``make docs-figures``).

Three sources, each stored as JSON under ``docs/data/`` (committed, small), so the tables can be
written again without measuring again:

* ``docs/data/bench.json``: what ``apf-mj bench --json`` printed, and
  ``docs/data/paper_experiments.json``: what ``benchmarks/paper_experiments.py`` printed (the
  paper's Tables 2-4 and its experiments, Markdown); ``--measure`` runs both again;
* ``docs/data/engine.json``: what ``benchmarks/engine.py --json`` printed, on this code and on
  an older checkout run back to back (``--engine BASELINE_DIR``: that checkout's ``PYTHONPATH``);
* ``docs/data/sweeps/NAME.json``: the summary of a sweep's results folder, as ``apf-mj report
  DIR`` writes it in ``DIR/summary.json`` (``--results DIR ...`` stores one per folder; a sweep
  set's folder is stored with its parts);
* ``docs/_static/paper_gantry.png``: one frame of the Table 3 episode, rendered by apf-mj's own
  renderer (``--picture``; needs a GL backend, ``MUJOCO_GL=egl`` on a headless machine).

Each JSON file carries a stamp: the date, the machine (CPU model, cores, load average), the
Python, apf-mj's version and the commit it ran at (``+dirty`` when apf_mj/ had uncommitted
changes). Every run writes the Markdown tables of the stored data into ``docs/_generated/``
(ignored by git), which the pages include with MyST's ``{include}`` directive.

Usage (from the repository root, with the project's virtualenv)::

    python docs/figures.py                        # the tables, from docs/data/ (a second)
    python docs/figures.py --measure              # apf-mj bench and the paper's experiments again
    python docs/figures.py --results results/g results/robots   # store these folders' summaries
    python docs/figures.py --picture              # docs/_static/paper_gantry.png again
    python docs/figures.py --engine /tmp/old      # the engine's ratios, now and on /tmp/old

Only the standard library is needed to write the tables; ``--measure`` runs ``apf-mj`` (the one
beside this Python, else on PATH), ``--picture`` imports apf_mj.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import re
import shlex
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
DATA = DOCS / "data"
SWEEPS = DATA / "sweeps"
GENERATED = DOCS / "_generated"
PICTURE = DOCS / "_static" / "paper_gantry.png"
BENCH_JSON = DATA / "bench.json"
PAPER_JSON = DATA / "paper_experiments.json"
ENGINE_JSON = DATA / "engine.json"
SCRIPTS_DIR = DATA / "scripts"
SUITE_JSON = DATA / "suite.json"
#: ``apf-mj bench``'s options for ``--measure`` (its defaults; ``--bench-args`` changes them).
BENCH_ARGS = ("--repeats", "3", "--sweep-episodes", "20")
#: The shipped MotionBenchMaker sets (scenarios/mbm_SET_sweep.toml), in the tables' order.
MBM_SETS = (
    "box_ur5",
    "bookshelf_small_ur5",
    "table_pick_ur5",
    "box_panda",
    "bookshelf_small_panda",
)
#: The scripts whose printed tables the pages include (``--script NAME [ARGS ...]`` runs one and
#: stores what it printed in docs/data/scripts/NAME.json; the page includes
#: docs/_generated/script_NAME.md): NAME -> (the script, from the repository root; "markdown"
#: when it prints Markdown tables, "text" when its output is shown as printed; its arguments
#: when ``--script NAME`` gives none).
SCRIPTS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "mbm": ("benchmarks/mbm.py", "markdown", tuple(f"results/mbm/{s}" for s in MBM_SETS)),
    "servo": ("benchmarks/servo.py", "markdown", ()),
    "servo_loop_500hz": ("examples/servo_loop.py", "text", ("--rate", "500")),
    "servo_loop_1khz": ("examples/servo_loop.py", "text", ("--rate", "1000")),
    "joint_limits": ("benchmarks/joint_limits.py", "markdown", ()),
    "bench_render": ("benchmarks/bench_render.py", "markdown", ()),
    "moving_scenarios": ("benchmarks/moving_scenarios.py", "markdown", ()),
    "global_planning": ("benchmarks/global_planning.py", "markdown", ()),
    "oracle_agreement": ("benchmarks/oracle_agreement.py", "text", ("results/near_2002",)),
    "mbm_seed2": (
        "benchmarks/mbm.py",
        "markdown",
        tuple(f"results/mbm_seed2/{s}" for s in MBM_SETS),
    ),
}
#: The stored sweeps the pages include one by one (docs/_generated/sweep_NAME.md): a note
#: saying how to measure one until its summary is stored.
PAGE_SWEEPS: dict[str, str] = {
    "self_influence": "apf-mj sweep benchmarks/self_influence.toml --out results/self_influence",
    "moving_lookahead": "apf-mj sweep benchmarks/moving_lookahead.toml --out results/lookahead",
    "sweep_bore_near_seed2002": "apf-mj sweep sweep_bore_near --seed 2002 --out results/near_2002",
    "sweep_moving": "apf-mj sweep sweep_moving --out results/moving",
    "moving_fast": "apf-mj sweep benchmarks/moving_fast.toml --out results/moving_fast",
    "sweep_robots": "apf-mj sweep sweep_robots --out results/robots",
    "sweep_gantry": "apf-mj sweep sweep_gantry --out results/gantry",
    "sweep_sphere": "apf-mj sweep sweep_sphere --out results/sphere",
    "sweep_ik_branches": "apf-mj sweep sweep_ik_branches --out results/ik_branches",
    "sweep_bore": "apf-mj sweep sweep_bore --out results/bore",
    "sweep_gantry_seed99": "apf-mj sweep sweep_gantry --seed 99 --out results/gantry_seed99",
    "sweep_sphere_seed99": "apf-mj sweep sweep_sphere --seed 99 --out results/sphere_seed99",
    "sweep_ik_branches_seed99": (
        "apf-mj sweep sweep_ik_branches --seed 99 --out results/ik_branches_seed99"
    ),
    "sweep_bore_seed99": "apf-mj sweep sweep_bore --seed 99 --out results/bore_seed99",
    "sweep_robots_seed99": "apf-mj sweep sweep_robots --seed 99 --out results/robots_seed99",
}


# ----------------------------------------------------------------------------- the stamp


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def _git(*args: str) -> str:
    try:
        done = subprocess.run(
            ["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=30, check=True
        )
    except (OSError, subprocess.SubprocessError):
        return ""
    return done.stdout.strip()


def _version() -> str:
    text = (ROOT / "apf_mj" / "__init__.py").read_text()
    found = re.search(r'^__version__ = "([^"]+)"', text, re.M)
    return found.group(1) if found else "unknown"


def stamp() -> dict:
    """Where and when a figure was measured (or stored)."""
    commit = _git("rev-parse", "--short", "HEAD") or "unknown"
    if _git("status", "--porcelain", "--", "apf_mj"):
        commit += "+dirty"
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    return {
        "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "machine": platform.machine(),
        "load_average": load,
        "python": platform.python_version(),
        "apf_mj": _version(),
        "commit": commit,
    }


def stamp_line(s: dict, what: str = "Measured") -> str:
    load = s.get("load_average")
    load_text = f", load average {load[0]:g} at the start" if load else ""
    return (
        f"*{what} on {s['date']} on {s['cpu']} ({s['cores']} cores, {s['machine']}{load_text}),"
        f" Python {s['python']}, apf-mj {s['apf_mj']} at commit `{s['commit']}`.*"
    )


# ----------------------------------------------------------------------------- storing data


def _shown(path: Path) -> str:
    """``path`` from the repository root where it is inside it."""
    try:
        return str(path.relative_to(ROOT))
    except ValueError:
        return str(path)


def _write_json(path: Path, doc: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(doc, indent=1, sort_keys=False) + "\n")
    tmp.replace(path)


def _apf_mj() -> str:
    beside = Path(sys.executable).with_name("apf-mj")
    return str(beside) if beside.exists() else (shutil.which("apf-mj") or "apf-mj")


def measure_bench(args: list[str]) -> None:
    """Run ``apf-mj bench --json ARGS`` and store what it printed in docs/data/bench.json."""
    cmd = [_apf_mj(), "bench", "--json", *args]
    print("running:", " ".join(["apf-mj", *cmd[1:]]), file=sys.stderr)
    s = stamp()
    started = _dt.datetime.now()
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        sys.stderr.write(done.stderr)
        raise SystemExit(f"apf-mj bench failed (exit {done.returncode})")
    bench = json.loads(done.stdout.strip().splitlines()[-1])
    seconds = (_dt.datetime.now() - started).total_seconds()
    doc = {
        "stamp": s,
        "command": " ".join(["apf-mj", "bench", "--json", *args]),
        "wall_s": round(seconds, 1),
        "bench": bench,
    }
    _write_json(BENCH_JSON, doc)
    print(f"stored {_shown(BENCH_JSON)} ({seconds:.0f} s)", file=sys.stderr)


def measure_paper() -> None:
    """Run ``benchmarks/paper_experiments.py`` (physics) and store what it printed in
    docs/data/paper_experiments.json."""
    script = ROOT / "benchmarks" / "paper_experiments.py"
    print("running: python benchmarks/paper_experiments.py", file=sys.stderr)
    s = stamp()
    started = _dt.datetime.now()
    done = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        sys.stderr.write(done.stderr)
        raise SystemExit(f"benchmarks/paper_experiments.py failed (exit {done.returncode})")
    seconds = (_dt.datetime.now() - started).total_seconds()
    doc = {
        "stamp": s,
        "command": "python benchmarks/paper_experiments.py",
        "wall_s": round(seconds, 1),
        "output": done.stdout,
    }
    _write_json(PAPER_JSON, doc)
    print(f"stored {_shown(PAPER_JSON)} ({seconds:.0f} s)", file=sys.stderr)


def measure_script(name: str, args: list[str]) -> None:
    """Run the script ``name`` of :data:`SCRIPTS` with ``args`` and store what it printed in
    docs/data/scripts/NAME.json."""
    if name not in SCRIPTS:
        raise SystemExit(f"--script {name}: expected one of {sorted(SCRIPTS)}")
    script, _, defaults = SCRIPTS[name]
    args = list(args or defaults)
    command = " ".join(["python", script, *args])
    print(f"running: {command}", file=sys.stderr)
    s = stamp()
    started = _dt.datetime.now()
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    done = subprocess.run(
        [sys.executable, str(ROOT / script), *args], cwd=ROOT, capture_output=True, text=True,
        env=env,
    )  # fmt: skip
    if done.returncode != 0:
        sys.stderr.write(done.stderr)
        raise SystemExit(f"{script} failed (exit {done.returncode})")
    seconds = (_dt.datetime.now() - started).total_seconds()
    doc = {"stamp": s, "command": command, "wall_s": round(seconds, 1), "output": done.stdout}
    path = SCRIPTS_DIR / f"{name}.json"
    _write_json(path, doc)
    print(f"stored {_shown(path)} ({seconds:.0f} s)", file=sys.stderr)


def store_suite(reports: list[str]) -> None:
    """Store the test counts and wall times of ``make test``'s JUnit reports (one per tier:
    ``build/junit-fast.xml``, ``build/junit-slow.xml``) in docs/data/suite.json."""
    import xml.etree.ElementTree as ET

    tiers = []
    for report in reports:
        path = Path(report)
        if not path.is_file():
            raise SystemExit(f"--suite {report}: no such file (make test writes it)")
        root = ET.parse(path).getroot()
        suite = root if root.tag == "testsuite" else root.find("testsuite")
        if suite is None:
            raise SystemExit(f"--suite {report}: expected a JUnit XML report (<testsuite>)")
        a = suite.attrib
        tiers.append(
            {
                "report": path.name,
                "tests": int(a.get("tests", 0)),
                "failures": int(a.get("failures", 0)),
                "errors": int(a.get("errors", 0)),
                "skipped": int(a.get("skipped", 0)),
                "wall_s": round(float(a.get("time", 0.0)), 1),
                "finished": _dt.datetime.fromtimestamp(
                    path.stat().st_mtime, _dt.timezone.utc
                ).strftime("%Y-%m-%d %H:%M UTC"),
            }
        )
    _write_json(SUITE_JSON, {"stamp": stamp(), "command": "make test", "tiers": tiers})
    print(f"stored {_shown(SUITE_JSON)}", file=sys.stderr)


def _engine_run(pythonpath: str | None, extra: list[str]) -> dict:
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    cmd = [sys.executable, str(ROOT / "benchmarks" / "engine.py"), "--json", *extra]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=env)
    if done.returncode != 0:
        sys.stderr.write(done.stderr)
        raise SystemExit(f"benchmarks/engine.py failed (exit {done.returncode})")
    return json.loads(done.stdout[done.stdout.index("{") :])


def measure_engine(baseline: str, extra: list[str]) -> None:
    """Run ``benchmarks/engine.py --json`` on this code, then on the checkout ``baseline``
    (its folder first on PYTHONPATH), back to back; store both in docs/data/engine.json."""
    base_commit = ""
    try:
        base_commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=baseline, capture_output=True,
            text=True, check=True,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        pass
    s = stamp()
    print("running: python benchmarks/engine.py --json", *extra, file=sys.stderr)
    now = _engine_run(None, extra)
    print(f"running: the same on {baseline} ({base_commit})", file=sys.stderr)
    before = _engine_run(baseline, extra)
    doc = {
        "stamp": s,
        "command": " ".join(["python benchmarks/engine.py --json", *extra]),
        "baseline_commit": base_commit,
        "now": now,
        "before": before,
    }
    _write_json(ENGINE_JSON, doc)
    print(f"stored {_shown(ENGINE_JSON)}", file=sys.stderr)


def engine_markdown(doc: dict | None) -> str:
    """The engine's ratios to MuJoCo's floor, this code against the baseline."""
    if doc is None:
        return _missing("the engine's figures", "python docs/figures.py --engine OLD_CHECKOUT")
    now, before = doc["now"], doc["before"]

    def tick(d: dict) -> str:
        t = d["tick"]
        ratio, floor = t["tick_over_floor"], t["floor_tick_us"]
        return f"{t['tick_us']:.0f} us, {ratio:.2f}x (floor {floor:.0f} us)"

    def lock(d: dict) -> str:
        t = d["tick"]
        if "lockstep_over_floor" not in t:
            return "-"
        return f"{t['lockstep_tick_us']:.0f} us, {t['lockstep_over_floor']:.2f}x"

    def sweep(d: dict, key: str) -> str:
        if key not in d:
            return "-"
        x = d[key]
        ratio, floor = x["wall_over_summed_floor"], x["summed_floor_s"]
        return f"{x['wall_s']:.1f} s, {ratio:.2f}x (floor {floor:.1f} s)"

    def step(d: dict) -> str:
        p = d["step"]
        apf, mink = p["apf_step_p50_us"], p["mink_step_p50_us"]
        return f"apf {apf:.1f} us, mink {mink:.0f} us ({p['mink_over_apf_p50']:.0f}x)"

    n = now["sweep"]["episodes"]
    rows = [
        ["physics control tick, one paper_gantry episode", tick(before), tick(now)],
        ["the same tick in lockstep (16 sweep_gantry episodes)", lock(before), lock(now)],
        [f"a 2-worker sweep, {n} sweep_gantry episodes (apf, no labels)",
         sweep(before, "sweep"), sweep(now, "sweep")],
    ]  # fmt: skip
    if "big" in now:
        rows.append(
            [f"a 2-worker sweep, {now['big']['episodes']} sweep_gantry episodes",
             sweep(before, "big"), sweep(now, "big")]
        )  # fmt: skip
    rows.append(["APF step p50 (Table 3 scene) and mink's", step(before), step(now)])
    head = ["figure", f"before (commit `{doc.get('baseline_commit') or '?'}`)", "now"]
    return "\n".join(
        [stamp_line(doc["stamp"]), "", f"`{doc['command']}`, then the same with the older"
         " checkout first on `PYTHONPATH`, back to back.", "", *_table(head, rows), ""]
    )  # fmt: skip


def _compact_meta(meta: dict) -> dict:
    """The parts of a summary's ``meta`` that the tables cite (not the whole definition)."""
    keep = ("name", "seed", "mode", "episodes", "variants", "apf_mj", "provenance")
    out = {k: meta[k] for k in keep if k in meta}
    if meta.get("fingerprint"):
        out["fingerprint"] = str(meta["fingerprint"])[:12]
    return out


def _held_out(meta: dict) -> bool:
    """Whether a sweep's results were drawn with another seed than its file's (``apf-mj sweep
    --seed K``): the file named in the summary (or the shipped one of its name) says."""
    try:
        import tomllib
    except ImportError:  # Python 3.10: the backport apf-mj depends on there
        import tomli as tomllib  # type: ignore[no-redef]

    candidates = [Path(str(meta.get("sweep") or ""))]
    candidates.append(ROOT / "scenarios" / f"{meta.get('name')}.toml")
    for path in candidates:
        if path.is_file():
            try:
                seed = tomllib.loads(path.read_text()).get("seed")
            except (OSError, tomllib.TOMLDecodeError):
                continue
            return seed is not None and seed != meta.get("seed")
    return False


def store_results(folder: Path) -> Path:
    """Store the summary of one results folder (or a sweep set's folder) under
    docs/data/sweeps/NAME.json; ``apf-mj report DIR`` writes the summary first if it is
    missing."""
    summary = folder / "summary.json"
    if not summary.is_file():
        subprocess.run([_apf_mj(), "report", str(folder)], cwd=ROOT, check=True)
    doc = json.loads(summary.read_text())
    csvs = [folder / "episodes.csv"] + sorted(folder.glob("*/episodes.csv"))
    mtimes = [p.stat().st_mtime for p in csvs if p.is_file()]
    finished = (
        _dt.datetime.fromtimestamp(max(mtimes), _dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        if mtimes
        else None
    )
    out: dict = {"stamp": stamp(), "results_finished": finished, "folder": folder.name}
    if "parts" in doc:  # a sweep set's folder
        sweep_set = json.loads((folder / "sweep_set.json").read_text())
        name = str(sweep_set.get("name") or folder.name)
        metas, held_out = {}, set()
        for part in sweep_set.get("parts", []):
            part_name = part["name"] if isinstance(part, dict) else str(part)
            part_summary = folder / part_name / "summary.json"
            if part_summary.is_file():
                meta = json.loads(part_summary.read_text())["meta"]
                metas[part_name] = _compact_meta(meta)
                if _held_out(meta):
                    held_out.add(meta["seed"])
        if len(held_out) == 1:  # every part drawn with --seed K (a set passes K to each part)
            name += f"_seed{held_out.pop()}"
        out.update(name=name, kind="set", set=sweep_set.get("name") or folder.name)
        out.update(parts_meta=metas, variants=doc["parts"])
    else:
        name = str(doc["meta"].get("name") or folder.name)
        if _held_out(doc["meta"]):  # drawn with --seed K: stored beside the file's own seed
            name += f"_seed{doc['meta']['seed']}"
        out.update(
            name=name,
            kind="sweep",
            meta=_compact_meta(doc["meta"]),
            variants=doc["variants"],
            paired=doc.get("paired", []),
        )
    if doc.get("by_speed"):
        out["by_speed"] = doc["by_speed"]
    out["command"] = f"apf-mj report {folder.name}"
    path = SWEEPS / f"{name}.json"
    _write_json(path, out)
    print(f"stored {_shown(path)}", file=sys.stderr)
    return path


def render_picture() -> None:
    """docs/_static/paper_gantry.png: the last frame of the Table 3 episode (physics), filmed
    by the scene's three-quarter camera with the quality preset."""
    from PIL import Image

    import apf_mj

    sc = apf_mj.load_scenario("paper_gantry")
    result, traj = apf_mj.run_episode(sc, record=True)
    scene = apf_mj.build_scene(sc)
    # only the last frame (the whole path drawn) is kept: a clip of three frames whose last is
    # the last recorded tick (frames at the start, halfway and the end: speed = duration / 2)
    times = traj.arrays()["time"]
    duration = float(times[-1] - times[0])
    speed = min(100.0, max(0.01, duration / 2))
    settings = apf_mj.VideoSettings(width=800, height=450, fps=1, speed=speed, preset="quality")
    last = None
    for frame in apf_mj.render_frames(scene, traj, settings, result=result):
        last = frame
    if last is None:
        raise SystemExit("the episode recorded no frame")
    PICTURE.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(last).save(PICTURE, optimize=True)
    print(
        f"wrote {_shown(PICTURE)}: paper_gantry {result.outcome} in {result.steps}"
        f" steps, min clearance {result.min_clearance:.3f} m",
        file=sys.stderr,
    )


# ----------------------------------------------------------------------------- Markdown


def _f(x, digits: int = 1, suffix: str = "") -> str:
    if x is None:
        return "-"
    return f"{x:.{digits}f}{suffix}"


def _pct(rate, ci) -> str:
    if rate is None:
        return "-"
    lo, hi = ci
    return f"{100 * rate:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"


def _table(head: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def _missing(what: str, how: str) -> str:
    return (
        ":::{note}\n"
        f"No stored data for {what} yet: `{how}` measures it (then `make docs`).\n"
        ":::\n"
    )


def bench_markdown(doc: dict | None) -> dict[str, str]:
    """The bench tables, one Markdown file each (docs/_generated/bench_*.md)."""
    names = ("planner", "robots", "moving", "episodes", "sweep", "global")
    if doc is None:
        how = "make docs-figures MEASURE=1"
        return {n: _missing("`apf-mj bench`", how) for n in names}
    b, head = doc["bench"], stamp_line(doc["stamp"]) + f" Command: `{doc['command']}`."
    files = {}
    rows = [
        [
            r["planner"],
            r["scene"],
            _f(r["p50"]),
            _f(r["p98"]),
            f"{r['mink_over_this_p50']:.1f}x",
            str(r["steps"]),
        ]
        for r in b["planner_step_us"]
    ]
    files["planner"] = _table(
        ["planner", "scene", "step p50 [us]", "step p98 [us]", "mink p50 / this p50", "steps"],
        rows,
    )
    rows = [
        [
            r["robot"],
            r["scene"] + (" (self-collision on)" if r.get("overrides") else ""),
            _f(r["p50"]),
            _f(r["p98"]),
            _f(r["p99"]),
            str(r["steps"]),
        ]
        for r in b.get("robot_step_us", [])
    ]
    files["robots"] = _table(["robot", "scene", "step p50 [us]", "p98", "p99", "steps"], rows)
    rows = [
        [
            r["scene"],
            f"{_f(r['step_p50'])} / {_f(r['step_p98'])} / {_f(r['step_p99'])}",
            f"{_f(r['tick_p50'])} / {_f(r['tick_p98'])} / {_f(r['tick_p99'])}",
            str(r["steps"]),
        ]
        for r in b.get("moving_step_us", [])
    ]
    files["moving"] = _table(
        ["moving scene", "step p50 / p98 / p99 [us]", "tick p50 / p98 / p99 [us]", "steps"], rows
    )
    rows = [
        [
            f"{1000 * t['control_period_s']:.0f} ms",
            str(t["physics_steps_per_tick"]),
            f"{t['ticks_per_s']:,.0f}",
            f"{t['physics_steps_per_s']:,.0f}",
            t["outcome"],
        ]
        for t in b.get("episode_ticks", [])
    ]
    files["episodes"] = _table(
        [
            "control period",
            "physics steps / tick",
            "control ticks / s",
            "physics steps / s",
            "outcome",
        ],
        rows,
    )
    if "sweep" in b:
        s = b["sweep"]
        rows = [
            [
                str(s[k]["workers"]),
                str(s[k]["episodes"]),
                _f(s[k]["wall_s"]),
                _f(s[k]["episodes_per_s"], 2),
            ]
            for k in ("one_worker", "two_workers")
        ]
        files["sweep"] = _table(["workers", "episodes", "wall [s]", "episodes / s"], rows) + [
            "",
            f"Speed-up with 2 workers: {s['speedup']:.2f}x.",
        ]
    else:
        files["sweep"] = ["(the stored run skipped the sweep figures: `--no-sweep`)"]
    g = b.get("global_query")
    if g:
        answers = ", ".join(f"{v} {k}" for k, v in sorted(g["answers"].items()))
        rows = [
            ["margin", f"{g['margin_m']:g} m"],
            [
                "validity checks, one configuration per call",
                f"{g['checks_per_s']:,.0f} / s ({100 * g['valid_fraction']:.0f} % valid)",
            ],
            ["states inside motion checks", f"{g['motion_states_per_s']:,.0f} / s"],
            [
                "queries",
                f"{g['queries']} ({g['problems']} problems x {len(g['seeds'])} seeds; {answers})",
            ],
            [
                "query time p50 / p98 / max",
                f"{_f(g['query_ms_p50'])} / {_f(g['query_ms_p98'])} / {_f(g['query_ms_max'])} ms",
            ],
        ]
        if g.get("feasible_search_ms_p50") is not None:
            rows.append(
                [
                    "feasible queries p50: search / simplification",
                    f"{_f(g['feasible_search_ms_p50'])} / {_f(g['feasible_simplify_ms_p50'])} ms",
                ]
            )
        files["global"] = _table(["global query (OMPL RRT-Connect)", "figure"], rows)
    else:
        files["global"] = ["(the stored run had no OMPL: no global-query figures)"]
    return {k: head + "\n\n" + "\n".join(v) + "\n" for k, v in files.items()}


def paper_markdown(doc: dict | None) -> str:
    """The paper's experiments as the script printed them, its headings made bold (the page
    has its own), its first and last lines (the mode, the wall time) in the stamp."""
    if doc is None:
        return _missing("the paper's experiments", "make docs-figures MEASURE=1")
    lines = []
    for line in doc["output"].splitlines():
        if line.startswith("mode:") or line.startswith("(wall time"):
            continue
        lines.append(f"**{line[4:].strip()}**" if line.startswith("### ") else line)
    head = (
        stamp_line(doc["stamp"]) + f" Command: `{doc['command']}` (physics, {doc['wall_s']:.0f} s)."
    )
    return head + "\n" + "\n".join(lines).rstrip() + "\n"


def script_markdown(name: str, doc: dict | None) -> str:
    """A stored script's output under its stamp: its Markdown as printed (numbered or ``###``
    headings made bold, the page has its own), or its text in a literal block."""
    script, kind, _ = SCRIPTS[name]
    if doc is None:
        return _missing(f"`{script}`", f"python docs/figures.py --script {name}")
    head = stamp_line(doc["stamp"]) + f" Command: `{doc['command']}` ({doc['wall_s']:.0f} s)."
    out = doc["output"].rstrip()
    if kind == "text":
        return head + "\n\n```text\n" + out + "\n```\n"
    lines: list[str] = []
    for line in out.splitlines():
        heading = line.startswith("### ") or re.match(r"^\d+\. ", line)
        if line.startswith("### "):
            line = f"**{line[4:].strip()}**"
        elif heading:  # "1. what follows": a heading, not a list
            line = f"**{line.strip()}**"
        if heading and lines and lines[-1]:
            lines.append("")
        lines.append(line)
        if heading:
            lines.append("")  # (a table must not follow a paragraph's line)
    return head + "\n\n" + "\n".join(lines) + "\n"


def suite_markdown(doc: dict | None) -> str:
    """The suite's tiers: tests, outcomes, wall time."""
    if doc is None:
        return _missing(
            "the test suite", "make test, then python docs/figures.py --suite build/junit-*.xml"
        )
    rows = []
    total = 0
    for t in doc["tiers"]:
        tier = {"junit-fast.xml": "fast (`-m 'not slow'`)", "junit-slow.xml": "slow"}.get(
            t["report"], t["report"]
        )
        passed = t["tests"] - t["failures"] - t["errors"] - t["skipped"]
        total += t["tests"]
        rows.append(
            [tier, str(t["tests"]), str(passed), str(t["failures"] + t["errors"]),
             str(t["skipped"]), f"{t['wall_s']:.0f} s", t["finished"]]
        )  # fmt: skip
    head = stamp_line(doc["stamp"], "Stored") + f" Command: `{doc['command']}` (2 workers a tier)."
    return "\n".join(
        [head, "", *_table(
            ["tier", "tests", "passed", "failed", "skipped", "wall", "finished"], rows
        ), "", f"{total} tests in all.", ""]
    )  # fmt: skip


def _label(label: str) -> str:
    """A variant's label as the tables show it: ``algorithm=X`` as ``X``, the other
    ``key=value`` parts kept, as ``apf_mj.report.plots.short_label`` labels the report's figures
    (not imported: writing the tables needs only the standard library)."""
    return ", ".join(p.removeprefix("algorithm=") for p in str(label).split(","))


def _variant_rows(variants: dict, first: list[str] | None = None) -> list[list[str]]:
    rows = []
    for label, s in variants.items():
        clearance = (s.get("min_clearance_m") or {}).get("p5")
        path = (s.get("path_length_m") or {}).get("p50")
        time = (s.get("time_to_goal_s") or {}).get("p50")
        coll = s.get("collision", 0)
        coll_text = f"{coll} ({100 * s['collision_rate']:.1f} %)" if coll else "0"
        step = (s.get("planner_step_us") or {}).get("p50")
        rows.append(
            [
                *(first or []),
                f"`{_label(label)}`",
                str(s.get("valid", "-")),
                str(s.get("feasible", "-")),
                _pct(s.get("success_feasible_rate"), s.get("success_feasible_ci95", [0, 0])),
                _pct(s.get("success_rate"), s.get("success_ci95", [0, 0])),
                coll_text,
                _f(clearance, 3),
                _f(path, 2),
                _f(time, 2),
                _f(s.get("global_queries_mean"), 2),
                _f(step),
            ]
        )
    return rows


_SWEEP_HEAD = [
    "variant",
    "valid",
    "feasible",
    "success over feasible [95 % CI]",
    "success over valid [95 % CI]",
    "collisions",
    "min clearance p5 [m]",
    "path length p50 [m]",
    "time to goal p50 [s]",
    "global queries / episode",
    "step p50 [us]",
]


def _outcome_kinds(variants: list[dict]) -> list[str]:
    """The outcomes some variant has, in the summaries' order."""
    seen = dict.fromkeys(o for s in variants for o in (s.get("outcomes") or {}))
    return [k for k in seen if any((s.get("outcomes") or {}).get(k) for s in variants)]


_CONTACTS = ("obstacle", "floor", "self")
_OUTCOMES_TAIL = [
    "in contact: obstacle / floor / self",
    "with an escape",
    "reached after an escape",
]


def _outcome_rows(variants: dict, kinds: list[str], first: list[str] | None = None):
    """Each variant's episodes by outcome, its contacts by kind and its escapes (the outcomes
    table's rows, under ``[*first, "variant", *kinds, *_OUTCOMES_TAIL]``)."""
    rows = []
    for label, s in variants.items():
        touched = s.get("collision_with")
        rows.append(
            [
                *(first or []),
                f"`{_label(label)}`",
                *(str((s.get("outcomes") or {}).get(k, 0)) for k in kinds),
                " / ".join(str(touched.get(k, 0)) for k in _CONTACTS) if touched else "-",
                str(s.get("episodes_with_escapes", "-")),
                str(s.get("successes_after_escape", "-")),
            ]
        )
    return rows


_OUTCOMES_INTRO = (
    'Episodes by outcome; "in contact": the valid episodes with a MuJoCo contact with an'
    " obstacle, with the floor and between two of the arm's own links (one episode may count in"
    ' several); "with an escape": episodes in which the local-minimum escape force acted,'
    ' "reached after an escape": their successes:'
)


def sweep_markdown(doc: dict, heading: bool = True) -> str:
    """One stored results folder as a Markdown section (``heading``: under a ``###`` heading
    of its name; without one a page can include it anywhere, in a list item too)."""
    name = doc["name"]
    lines = [f"### `{name}`", ""] if heading else []
    s = doc["stamp"]
    finished = doc.get("results_finished") or "an unknown date"
    lines.append(
        f"*Results folder `{doc['folder']}` finished on {finished}; stored on {s['date']} on"
        f" {s['cpu']} ({s['cores']} cores), apf-mj {s['apf_mj']} at commit `{s['commit']}`"
        f" (`{doc['command']}`).*"
    )
    lines.append("")
    if doc["kind"] == "set":
        parts: dict[str, dict] = {}
        for label, v in doc["variants"].items():
            part, _, variant = label.partition(": ")
            parts.setdefault(part, {})[variant] = v
        prefix = f"{doc.get('set', name)}_"  # parts shown as ur3_sphere, not sweep_robots_...
        rows, outcome_rows = [], []
        kinds = _outcome_kinds(list(doc["variants"].values()))
        for part, variants in parts.items():
            meta = doc.get("parts_meta", {}).get(part, {})
            shown = f"`{part.removeprefix(prefix)}`"
            problems = f"({meta.get('episodes', '?')} problems, seed {meta.get('seed', '?')})"
            rows += _variant_rows(variants, [f"{shown} {problems}"])
            outcome_rows += _outcome_rows(variants, kinds, [shown])
        lines += _table(["part", *_SWEEP_HEAD], rows)
        head = ["part", "variant", *kinds, *_OUTCOMES_TAIL]
        lines += ["", _OUTCOMES_INTRO, "", *_table(head, outcome_rows)]
    else:
        m = doc["meta"]
        lines.append(
            f"Problems: {m.get('episodes')}, seed {m.get('seed')}, mode {m.get('mode')},"
            f" sweep fingerprint `{m.get('fingerprint', '?')}`, written by apf-mj"
            f" {m.get('apf_mj', '?')}."
        )
        lines.append("")
        lines += _table(_SWEEP_HEAD, _variant_rows(doc["variants"]))
        kinds = _outcome_kinds(list(doc["variants"].values()))
        head = ["variant", *kinds, *_OUTCOMES_TAIL]
        rows = _outcome_rows(doc["variants"], kinds)
        lines += ["", _OUTCOMES_INTRO, "", *_table(head, rows)]
    if doc.get("by_speed"):
        lines += ["", "By the obstacle's speed:", ""]
        rows = [
            [
                f"`{_label(r['variant'])}`",
                f"{r['speed_low']:g}-{r['speed_high']:g}",
                str(r["valid"]),
                f"{r['collision']} of {r['valid']}: "
                + _pct(r["collision_rate"], r["collision_ci95"]),
                f"{r['success']} of {r['valid']}: " + _pct(r["success_rate"], r["success_ci95"]),
            ]
            for r in doc["by_speed"]
        ]
        lines += _table(
            ["variant", "speed [m/s]", "valid", "collisions [95 % CI]", "success [95 % CI]"], rows
        )
    if doc.get("paired"):
        lines += ["", "Paired on the same problems (McNemar's exact test, Holm-adjusted):", ""]
        rows = [
            [
                f"`{_label(p['a'])}` vs `{_label(p['b'])}`",
                str(p["pairs"]),
                str(p["only_a"]),
                str(p["only_b"]),
                f"{p['p_value']:.2g}",
                f"{p['p_holm']:.2g}",
            ]
            for p in doc["paired"]
        ]
        lines += _table(
            ["A vs B", "pairs", "only A reaches", "only B reaches", "p", "p (Holm)"], rows
        )
    return "\n".join(lines) + "\n"


def _included_sweeps() -> dict[str, str]:
    """The stored sweeps a page includes on its own (``_generated/sweep_NAME.md``): name ->
    the page's name."""
    found: dict[str, str] = {}
    for page in sorted(DOCS.glob("*.md")):
        for name in re.findall(r"\{include\} _generated/sweep_([\w.-]+)\.md", page.read_text()):
            found.setdefault(name, page.stem)
    return found


def sweeps_markdown() -> str:
    """Every stored sweep that no page shows in its own section, in full; the others by name."""
    docs = [json.loads(p.read_text()) for p in sorted(SWEEPS.glob("*.json"))]
    if not docs:
        return _missing(
            "any results folder", "make docs-figures RESULTS='results/gantry results/robots'"
        )
    shown = _included_sweeps()
    pages: dict[str, list[str]] = {}
    for d in docs:
        if d["name"] in shown:
            pages.setdefault(shown[d["name"]], []).append(f"`{d['name']}`")
    rest = [d for d in docs if d["name"] not in shown]
    intro = (
        "Success over the problems the feasibility oracle labels feasible, and over valid"
        " episodes, with 95 % Wilson intervals; collisions: episodes with any MuJoCo"
        " robot-obstacle, floor or self contact; path length and time to goal over each"
        " variant's own successes; step p50: the median of the episodes' own planner-step"
        " medians.\n"
    )
    if pages:
        where = "; ".join(
            f"in {{doc}}`{page}`: {', '.join(names)}" for page, names in pages.items()
        )
        intro += f"\nShown in their own sections, not again here: {where}.\n"
    if not rest:
        return intro
    return intro + "\n" + "\n".join(sweep_markdown(d) for d in rest)


README = ROOT / "README.md"
README_BEGIN = (
    "<!-- docs/figures.py writes this table from docs/data/scripts/mbm.json: do not edit -->"
)
README_END = "<!-- end of the generated table -->"


def readme_block(doc: dict | None) -> str:
    """The README's benchmark table: the first table ``benchmarks/mbm.py`` printed (every
    variant on every shipped MotionBenchMaker set), under its stamp."""
    if doc is None:
        return "(not measured yet: `make docs-figures SCRIPTS=mbm` after the runs)"
    table = []
    for line in doc["output"].splitlines():
        if line.startswith("|"):
            table.append(line)
        elif table:
            break
    s = doc["stamp"]
    return "\n".join(
        [*table, "", f"*Measured on {s['date']} on {s['cpu']} ({s['cores']} cores), apf-mj"
         f" {s['apf_mj']} at commit `{s['commit']}`: `{doc['command']}`.*"]
    )  # fmt: skip


README_SAFETY_BEGIN = (
    "<!-- docs/figures.py writes this item from docs/data/sweeps/: do not edit -->"
)
README_SAFETY_END = "<!-- end of the generated item -->"
SAFETY_SWEEPS = ("sweep_gantry", "sweep_sphere", "sweep_ik_branches", "sweep_bore")


def _safety_sums(docs: list[dict]) -> dict:
    """The four safety sweeps' stored results summed: valid episodes per planner, feasible
    problems, apf-guided's successes over them and its contacts, the paper's APF's rates and
    contacts, mink's collisions."""

    def of(algorithm: str) -> list[dict]:
        return [d["variants"][f"algorithm={algorithm}"] for d in docs]

    apf, guided, mink = of("apf"), of("apf-guided"), of("mink")
    return {
        "valid": sum(v["valid"] for v in apf),
        "feasible": sum(v["feasible"] for v in guided),
        "reached": sum(v["success_feasible"] for v in guided),
        "guided_contacts": sum(v["collision"] for v in guided),
        "apf_rates": [100 * v["success_feasible_rate"] for v in apf],
        "apf_contacts": sum(v["collision"] for v in apf),
        "mink_contacts": sum(v["collision"] for v in mink),
    }


def readme_safety(sweeps: dict[str, dict]) -> str:
    """The README's safety item: the four shipped gantry and sphere sweeps' stored results
    summed (:func:`_safety_sums`), on the files' seeds and, where all four are stored with
    one other seed K (``NAME_seedK``, the lowest such K), on that held-out seed too."""
    docs = [sweeps.get(name) for name in SAFETY_SWEEPS]
    if any(d is None for d in docs):
        return (
            "- The four shipped gantry and sphere sweeps: not stored yet"
            " (`make docs-figures RESULTS=DIR`, see docs/benchmarks.md)."
        )
    s = _safety_sums(docs)
    dates = sorted(str(d["results_finished"] or d["stamp"]["date"])[:10] for d in docs)
    text = (
        f"- On the four shipped gantry and sphere sweeps ({s['valid']:,} valid episodes per"
        f" planner), `apf-guided` reached {s['reached']:,} of the {s['feasible']:,} feasible"
        f" problems with {s['guided_contacts']} episodes in contact, the paper's APF"
        f" {min(s['apf_rates']):.0f}-{max(s['apf_rates']):.0f} % of them with"
        f" {s['apf_contacts']}, and mink collided in {s['mink_contacts']} episodes"
    )
    seeds = sorted(
        {
            int(m.group(1))
            for name in sweeps
            if (m := re.fullmatch(rf"{SAFETY_SWEEPS[0]}_seed(\d+)", name))
        }
    )
    for k in seeds:
        held = [sweeps.get(f"{name}_seed{k}") for name in SAFETY_SWEEPS]
        if all(d is not None for d in held):
            h = _safety_sums(held)
            text += (
                f"; on problems not tuned on (seed {k}) `apf-guided` reached {h['reached']:,}"
                f" of the {h['feasible']:,} feasible ones with {h['guided_contacts']} in contact"
            )
            dates += sorted(str(d["results_finished"] or d["stamp"]["date"])[:10] for d in held)
            break
    text += (
        f' ([benchmarks](docs/benchmarks.md), "Safety against the baselines"; run {max(dates)}).'
    )
    nbsp = "\u00a0"  # keeps "90 %" on one line; a plain space again once wrapped
    text = text.replace(" %", nbsp + "%")
    wrapped = textwrap.fill(text, width=96, subsequent_indent="  ", break_on_hyphens=False)
    return wrapped.replace(nbsp, " ")


def _between(text: str, begin: str, end: str, block: str) -> str:
    """``text`` with what stands between the markers ``begin`` and ``end`` replaced by
    ``block``; unchanged when it lacks them."""
    if begin not in text or end not in text:
        return text
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return head + begin + "\n" + block + "\n" + end + tail


def readme_text(text: str, doc: dict | None, sweeps: dict[str, dict] | None = None) -> str:
    """``text`` (the README) with its generated blocks written: the benchmark table from
    ``doc``, the safety item from the stored ``sweeps`` (by name); unchanged without markers."""
    text = _between(text, README_BEGIN, README_END, readme_block(doc))
    if sweeps is not None:
        text = _between(text, README_SAFETY_BEGIN, README_SAFETY_END, readme_safety(sweeps))
    return text


def write_generated() -> list[Path]:
    GENERATED.mkdir(parents=True, exist_ok=True)
    bench = json.loads(BENCH_JSON.read_text()) if BENCH_JSON.is_file() else None
    files = {f"bench_{k}.md": v for k, v in bench_markdown(bench).items()}
    paper = json.loads(PAPER_JSON.read_text()) if PAPER_JSON.is_file() else None
    files["paper_experiments.md"] = paper_markdown(paper)
    files["sweeps.md"] = sweeps_markdown()
    for name, how in PAGE_SWEEPS.items():  # until stored: how to measure it
        files[f"sweep_{name}.md"] = _missing(
            f"`{name}`", f"{how} --workers 2; make docs-figures RESULTS=DIR"
        )
    for path in sorted(SWEEPS.glob("*.json")):  # each stored sweep alone, for the pages' includes
        files[f"sweep_{path.stem}.md"] = sweep_markdown(json.loads(path.read_text()), False)
    engine = json.loads(ENGINE_JSON.read_text()) if ENGINE_JSON.is_file() else None
    files["engine.md"] = engine_markdown(engine)
    for name in SCRIPTS:
        path = SCRIPTS_DIR / f"{name}.json"
        files[f"script_{name}.md"] = script_markdown(
            name, json.loads(path.read_text()) if path.is_file() else None
        )
    suite = json.loads(SUITE_JSON.read_text()) if SUITE_JSON.is_file() else None
    files["suite.md"] = suite_markdown(suite)
    mbm_path = SCRIPTS_DIR / "mbm.json"
    mbm = json.loads(mbm_path.read_text()) if mbm_path.is_file() else None
    if README.is_file():
        current = README.read_text()
        stored = {p.stem: json.loads(p.read_text()) for p in SWEEPS.glob("*.json")}
        updated = readme_text(current, mbm, stored)
        if updated != current:
            README.write_text(updated)
            print("wrote the generated blocks of README.md", file=sys.stderr)
    written = []
    for name, text in files.items():
        path = GENERATED / name
        if not path.is_file() or path.read_text() != text:
            path.write_text(text)
        written.append(path)
    return written


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--measure",
        action="store_true",
        help="run apf-mj bench --json and benchmarks/paper_experiments.py again",
    )
    ap.add_argument(
        "--bench-args",
        default=" ".join(BENCH_ARGS),
        help=f"apf-mj bench's options for --measure (default: {' '.join(BENCH_ARGS)!r})",
    )
    ap.add_argument(
        "--results", nargs="*", default=[], metavar="DIR", help="results folders to store"
    )
    ap.add_argument(
        "--paper", action="store_true", help="run benchmarks/paper_experiments.py alone again"
    )
    ap.add_argument("--picture", action="store_true", help="render docs/_static/paper_gantry.png")
    ap.add_argument(
        "--engine",
        metavar="OLD_CHECKOUT",
        help="run benchmarks/engine.py here and on this older checkout, back to back",
    )
    ap.add_argument(
        "--engine-args", default="--episodes 200", help="benchmarks/engine.py's options"
    )
    ap.add_argument(
        "--script",
        nargs="+",
        action="append",
        default=[],
        metavar=("NAME", "ARGS"),
        help=f"run a script and store its tables (NAME: one of {', '.join(SCRIPTS)}; "
        "ARGS: its own arguments, e.g. --script mbm results/mbm/box_ur5 ...; quote the whole"
        " to pass options: --script 'global_planning --problems 20')",
    )
    ap.add_argument(
        "--suite", nargs="+", metavar="JUNIT_XML", help="store make test's JUnit reports"
    )
    args = ap.parse_args(argv)
    for items in args.script:  # "NAME ARG ..." in one quoted word, or NAME ARG ... as words
        name, *script_args = shlex.split(items[0]) + items[1:]
        measure_script(name, script_args)
    if args.suite:
        store_suite(args.suite)
    if args.engine:
        measure_engine(args.engine, args.engine_args.split())
    if args.measure:
        measure_bench(args.bench_args.split())
    if args.measure or args.paper:
        measure_paper()
    for folder in args.results:
        store_results(Path(folder))
    if args.picture:
        render_picture()
    written = write_generated()
    print(f"wrote {len(written)} tables in {_shown(GENERATED)}/", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
