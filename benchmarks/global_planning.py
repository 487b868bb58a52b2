"""The ompl baseline in physics: the figures of docs/benchmarks.md, "Global planning".

1. Table 3 and Table 4 with ``algorithm = "ompl"``: outcome, contacts, clearance, tracking error
   and the servo lag *off* the planned path (the largest distance of a measured link point from
   the same point at the nearest planned configuration: what the margin has to cover).
2. The first sweep_gantry problems (goals inside the bore) at several margins: the oracle's
   answers and the episodes' outcomes and contacts.

    .venv/bin/python benchmarks/global_planning.py [--problems 20]
"""

from __future__ import annotations

import argparse
from collections import Counter
from dataclasses import replace

import numpy as np

from apf_mj.clearance import CapsuleSamples
from apf_mj.episode import run_episode
from apf_mj.kinematics import Kinematics
from apf_mj.scenario import load_scenario
from apf_mj.scene import build_scene
from apf_mj.sweep import load_sweep
from apf_mj.sweep.problems import problem


def _off_path_lag(kin: Kinematics, traj, window: int = 150) -> float:
    """Largest distance [m] of a measured link point from the same point at the nearest planned
    target among the last ``window`` ticks (an upper estimate: targets are 8 ms apart)."""
    samples = CapsuleSamples(kin, 0.01)
    a = traj.arrays()
    planned = []
    for q in a["target"]:
        kin.update(q)
        planned.append(samples.points())
    planned = np.array(planned)
    worst = 0.0
    for k, q in enumerate(a["q"]):
        kin.update(q)
        p = samples.points()
        near = planned[max(0, k - window) : k + 1]
        worst = max(worst, float(np.linalg.norm(near - p[None], axis=2).max(axis=1).min()))
    return worst


def tables() -> None:
    print(
        "| scenario | start | outcome | steps | contacts | min clearance [m] | max tracking error "
        "[rad] | off-path lag [m] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name in ("paper_gantry", "paper_table4"):
        sc = load_scenario(name, {"planner.algorithm": "ompl"})
        scene = build_scene(sc)
        kin = Kinematics(scene.model, sc.robot_description)
        for i in range(len(sc.start_configurations())):
            r, traj = run_episode(sc, start_index=i, scene=scene, record=True)
            print(
                f"| {name} | {i} | {r.outcome} | {r.steps} | {r.contacts + r.floor_contacts} | "
                f"{r.min_clearance:.3f} ({r.min_clearance_link}) | {r.max_tracking_error:.3f} | "
                f"{_off_path_lag(kin, traj):.4f} |"
            )


def sweep_problems(n: int, margins=(0.01, 0.02, 0.03)) -> None:
    sweep = load_sweep("sweep_gantry")
    scene = None
    print()
    print("| margin [m] | episodes | outcomes | with contacts |")
    print("|---|---|---|---|")
    for margin in margins:
        outcomes, touched = Counter(), 0
        for i in range(n):
            sc, _ = problem(sweep, i)
            sc = replace(sc, planner=replace(sc.planner, algorithm="ompl", ompl_margin=margin))
            scene = scene or build_scene(sc)  # the same gantry in every problem
            r, _ = run_episode(sc, scene=scene)
            outcomes[r.outcome] += 1
            touched += (r.contacts + r.floor_contacts) > 0
        shown = ", ".join(f"{v} {k}" for k, v in sorted(outcomes.items()))
        print(f"| {margin:g} | {n} | {shown} | {touched} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", type=int, default=20, help="sweep_gantry problems")
    args = ap.parse_args()
    tables()
    sweep_problems(args.problems)


if __name__ == "__main__":
    main()
