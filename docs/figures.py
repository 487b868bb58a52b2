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
import shutil
import subprocess
import sys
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
#: ``apf-mj bench``'s options for ``--measure`` (its defaults; ``--bench-args`` changes them).
BENCH_ARGS = ("--repeats", "3", "--sweep-episodes", "20")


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
    print(f"stored {BENCH_JSON.relative_to(ROOT)} ({seconds:.0f} s)", file=sys.stderr)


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
    print(f"stored {PAPER_JSON.relative_to(ROOT)} ({seconds:.0f} s)", file=sys.stderr)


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
    print(f"stored {ENGINE_JSON.relative_to(ROOT)}", file=sys.stderr)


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
        metas = {}
        for part in sweep_set.get("parts", []):
            part_name = part["name"] if isinstance(part, dict) else str(part)
            part_summary = folder / part_name / "summary.json"
            if part_summary.is_file():
                metas[part_name] = _compact_meta(json.loads(part_summary.read_text())["meta"])
        out.update(name=name, kind="set", parts_meta=metas, variants=doc["parts"])
    else:
        name = str(doc["meta"].get("name") or folder.name)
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
    print(f"stored {path.relative_to(ROOT)}", file=sys.stderr)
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
        f"wrote {PICTURE.relative_to(ROOT)}: paper_gantry {result.outcome} in {result.steps}"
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
                f"`{label}`",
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


def sweep_markdown(doc: dict) -> str:
    """One stored results folder as a Markdown section."""
    name = doc["name"]
    lines = [f"### `{name}`", ""]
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
        rows = []
        for part, variants in parts.items():
            meta = doc.get("parts_meta", {}).get(part, {})
            first = [
                f"`{part}` ({meta.get('episodes', '?')} problems, seed {meta.get('seed', '?')})"
            ]
            rows += _variant_rows(variants, first)
        lines += _table(["part", *_SWEEP_HEAD], rows)
    else:
        m = doc["meta"]
        lines.append(
            f"Problems: {m.get('episodes')}, seed {m.get('seed')}, mode {m.get('mode')},"
            f" sweep fingerprint `{m.get('fingerprint', '?')}`, written by apf-mj"
            f" {m.get('apf_mj', '?')}."
        )
        lines.append("")
        lines += _table(_SWEEP_HEAD, _variant_rows(doc["variants"]))
    if doc.get("by_speed"):
        lines += ["", "By the obstacle's speed:", ""]
        rows = [
            [
                f"`{r['variant']}`",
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
                f"`{p['a']}` vs `{p['b']}`",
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


def sweeps_markdown() -> str:
    docs = [json.loads(p.read_text()) for p in sorted(SWEEPS.glob("*.json"))]
    if not docs:
        return _missing(
            "any results folder", "make docs-figures RESULTS='results/gantry results/robots'"
        )
    intro = (
        "Success over the problems the feasibility oracle labels feasible, and over valid"
        " episodes, with 95 % Wilson intervals; collisions: episodes with any MuJoCo"
        " robot-obstacle, floor or self contact; path length and time to goal over each"
        " variant's own successes; step p50: the median of the episodes' own planner-step"
        " medians.\n"
    )
    return intro + "\n" + "\n".join(sweep_markdown(d) for d in docs)


def write_generated() -> list[Path]:
    GENERATED.mkdir(parents=True, exist_ok=True)
    bench = json.loads(BENCH_JSON.read_text()) if BENCH_JSON.is_file() else None
    files = {f"bench_{k}.md": v for k, v in bench_markdown(bench).items()}
    paper = json.loads(PAPER_JSON.read_text()) if PAPER_JSON.is_file() else None
    files["paper_experiments.md"] = paper_markdown(paper)
    files["sweeps.md"] = sweeps_markdown()
    engine = json.loads(ENGINE_JSON.read_text()) if ENGINE_JSON.is_file() else None
    files["engine.md"] = engine_markdown(engine)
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
    ap.add_argument("--picture", action="store_true", help="render docs/_static/paper_gantry.png")
    ap.add_argument(
        "--engine",
        metavar="OLD_CHECKOUT",
        help="run benchmarks/engine.py here and on this older checkout, back to back",
    )
    ap.add_argument(
        "--engine-args", default="--episodes 200", help="benchmarks/engine.py's options"
    )
    args = ap.parse_args(argv)
    if args.engine:
        measure_engine(args.engine, args.engine_args.split())
    if args.measure:
        measure_bench(args.bench_args.split())
        measure_paper()
    for folder in args.results:
        store_results(Path(folder))
    if args.picture:
        render_picture()
    written = write_generated()
    print(f"wrote {len(written)} tables in {GENERATED.relative_to(ROOT)}/", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
