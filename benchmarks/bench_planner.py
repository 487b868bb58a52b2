"""Planner step time on the paper's two scenes (Table 2 sphere, Table 3 gantry).

Runs the planner from each scenario's start to its goal several times (kinematic mode: only the
planner is timed) and prints the median and 98th percentile of one step, beside the paper's
figures (about 1 ms with the sphere, 1.3 ms with the gantry, MATLAB R2020b).

    .venv/bin/python benchmarks/bench_planner.py [--repeats 5] [--json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

from apf_mj.planner import APFPlanner
from apf_mj.scenario import load_scenario
from apf_mj.scene import build_scene

PAPER_MS = {"paper_sphere": 1.0, "paper_gantry": 1.3}


def bench(name: str, repeats: int) -> dict:
    sc = load_scenario(name)
    scene = build_scene(sc)
    planner = APFPlanner(scene.model, sc.obstacles, sc.goal, sc.planner)
    q0 = sc.start_configurations()[0]
    samples = []
    steps = 0
    for rep in range(repeats + 1):
        planner.reset(q0)
        local = []
        for _ in range(sc.planner.max_steps):
            t0 = time.perf_counter_ns()
            info = planner.step()
            local.append(time.perf_counter_ns() - t0)
            if info.reached or info.trapped:
                break
        if rep:  # the first run warms caches up
            samples += local
            steps = len(local)
    us = np.asarray(samples) / 1000.0
    return {
        "scenario": name,
        "steps_per_episode": steps,
        "samples": len(us),
        "p50_us": float(np.percentile(us, 50)),
        "p98_us": float(np.percentile(us, 98)),
        "mean_us": float(us.mean()),
        "paper_ms": PAPER_MS[name],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = [bench(n, args.repeats) for n in PAPER_MS]
    if args.json:
        print(json.dumps({"machine": platform.processor() or platform.machine(), "rows": rows}))
        return
    print(f"planner step, {platform.machine()}, {args.repeats} episodes per scene")
    print(
        f"{'scene':<14}{'steps':>7}{'p50 [us]':>10}{'p98 [us]':>10}{'mean [us]':>11}"
        f"{'paper [us]':>12}"
    )
    for r in rows:
        print(
            f"{r['scenario']:<14}{r['steps_per_episode']:>7}{r['p50_us']:>10.1f}"
            f"{r['p98_us']:>10.1f}{r['mean_us']:>11.1f}{1000 * r['paper_ms']:>12.0f}"
        )


if __name__ == "__main__":
    main()
