"""The MotionBenchMaker table (docs/benchmarks.md, "MotionBenchMaker"): per imported set and
variant, success over the feasible problems (95 % Wilson interval), episodes with any contact,
path length and time to goal (medians over the reached episodes), planning time (the planner's
summed step time per episode, median); per set, how many draws each accepted problem took, the
ompl variant's query time (p50 / p98; its planning time: RRT-Connect, smoothing and timing) and
the oracle's labelling time (its ladder of margins, 20, 10, 5 mm).

Run the shipped sweeps first (each into its own folder), then this:

    apf-mj sweep mbm_box_ur5_sweep --out results/mbm/box_ur5 --workers 2
    ...
    .venv/bin/python benchmarks/mbm.py results/mbm/box_ur5 results/mbm/box_panda ...
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from apf_mj.report.statistics import wilson_interval


def _rows(folder: Path) -> list[dict]:
    with open(folder / "episodes.csv", newline="") as f:
        return list(csv.DictReader(f))


def _f(r: dict, key: str) -> float:
    try:
        return float(r[key])
    except (KeyError, ValueError):
        return float("nan")


def _num(x: float, digits: int) -> str:
    return "-" if x != x else f"{x:.{digits}f}"  # (NaN: no episode to take it over)


def summarize(folder: Path) -> tuple[list[str], str]:
    rows = _rows(folder)
    lines = []
    problems = {r["episode"]: r for r in rows}
    draws = np.array([_f(r, "draws") for r in problems.values()])
    feasible_ms = np.array(
        [_f(r, "feasible_ms") for r in problems.values() if r["feasible"] == "feasible"]
    )
    for label in sorted({r["variant_label"] for r in rows}, key=lambda s: s):
        mine = [r for r in rows if r["variant_label"] == label]
        feas = [r for r in mine if r["feasible"] == "feasible"]
        ok = [r for r in feas if r["outcome"] == "reached"]
        lo, hi = wilson_interval(len(ok), len(feas))
        contact = sum(
            1
            for r in mine
            if _f(r, "contacts") > 0 or _f(r, "floor_contacts") > 0 or _f(r, "self_contacts") > 0
        )
        reached = [r for r in mine if r["outcome"] == "reached"]
        path = np.median([_f(r, "path_length") for r in reached]) if reached else float("nan")
        ttg = np.median([_f(r, "sim_time") for r in reached]) if reached else float("nan")
        plan = np.median(
            [
                _f(r, "planner_step_us_mean") * _f(r, "steps") / 1e6
                for r in mine
                if _f(r, "steps") > 0
            ]
        )
        rate = f"{100 * len(ok) / len(feas):.1f} %" if feas else "-"
        lines.append(
            f"| {folder.name} | {label.removeprefix('algorithm=')} | {len(mine)} | {len(feas)} | "
            f"{rate} [{100 * lo:.1f}, {100 * hi:.1f}] | {contact} | {_num(path, 2)} | "
            f"{_num(ttg, 2)} | {_num(plan, 3)} |"
        )
    ompl = np.array(
        [
            _f(r, "planner_step_us_mean") * _f(r, "steps") / 1e3
            for r in rows
            if r["variant_label"] == "algorithm=ompl" and _f(r, "steps") > 0
        ]
    )
    o50, o98 = (np.percentile(ompl, p) if ompl.size else float("nan") for p in (50, 98))
    accepted = 100.0 * len(draws) / draws.sum() if draws.size else float("nan")
    q50, q98 = (
        np.percentile(feasible_ms, p) if feasible_ms.size else float("nan") for p in (50, 98)
    )
    labels = [r["feasible"] or "unlabelled" for r in problems.values()]
    counts = ", ".join(f"{labels.count(k)} {k}" for k in sorted(set(labels)))
    note = (
        f"- {folder.name}: {len(problems)} problems ({counts}) from {int(draws.sum())} draws "
        f"({accepted:.0f} % of draws valid); the ompl variant's planning p50 {o50:.0f} ms, "
        f"p98 {o98:.0f} ms; the oracle's labelling (its ladder of margins) p50 {q50:.0f} ms, "
        f"p98 {q98:.0f} ms"
    )
    return lines, note


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path, help="results folders of the mbm sweeps")
    args = ap.parse_args(argv)
    print(
        "| set | planner | episodes | feasible | success over feasible [95 % CI] | "
        "with a contact | path length p50 [m] | time to goal p50 [s] | planning time p50 [s] |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    notes = []
    for folder in args.folders:
        lines, note = summarize(folder)
        print("\n".join(lines))
        notes.append(note)
    print()
    print("\n".join(notes))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
