"""Reproduce the paper's experiments and print their tables (Markdown; docs/benchmarks.md).

1. Table 2 (sphere) and Table 3 (gantry): one physics episode each.
2. Table 4: the seven start configurations, escape off and on, with our default settings and
   with the paper's repulsion profile ("paper": k/|dX| as printed, smaller goal fade).
3. Every IK solution of the Table 3 start pose (Experiment 1) and of a start pose in front of
   the gantry (Experiment 3), escape off and on.
4. The gantry field variants (radial, literal) on Table 3 and Table 4.

    .venv/bin/python benchmarks/paper_experiments.py [--kinematic]
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

from apf_mj.episode import run_episode
from apf_mj.scenario import load_scenario
from apf_mj.scene import build_scene

PAPER_PROFILE = {
    "planner.repulsion_profile": "paper",
    "planner.repulsion_fade_distance": 0.1,
    "planner.k_rep": 0.001,
}
TABLE4_PAPER = ["successful"] * 5 + ["unsuccessful (local minimum)"] * 2


def episodes(name, overrides, mode):
    sc = load_scenario(name, overrides)
    scene = build_scene(sc)
    return [
        run_episode(sc, q, start_index=i, mode=mode, scene=scene)[0]
        for i, q in enumerate(sc.start_configurations())
    ]


def cell(r):
    return f"{r.outcome} ({r.steps})" if r.outcome != "reached" else f"reached ({r.steps})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinematic", action="store_true", help="planner only (faster)")
    mode = "kinematic" if ap.parse_args().kinematic else "physics"
    t0 = time.perf_counter()
    print(f"mode: {mode}\n")

    print("### The paper's two experiments\n")
    print(
        "| scenario | outcome | steps | simulated [s] | final error [mm / rad] | contacts "
        "| min clearance [m] (link) | planner step p50 / p98 [us] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name in ("paper_sphere", "paper_gantry"):
        (r,) = episodes(name, {}, mode)
        t = r.planner_step_us
        print(
            f"| {name} | {r.outcome} | {r.steps} | {r.sim_time:.2f} | "
            f"{1000 * r.final_position_error:.1f} / {r.final_orientation_error:.4f} | "
            f"{r.contacts} | {r.min_clearance:.3f} ({r.min_clearance_link}) | "
            f"{t['p50']:.0f} / {t['p98']:.0f} |"
        )

    print("\n### Table 4: seven start configurations of the Table 3 pose\n")
    runs = {
        ("default", False): episodes("paper_table4", {"planner.escape": False}, mode),
        ("default", True): episodes("paper_table4", {}, mode),
        ("paper", False): episodes(
            "paper_table4", {**PAPER_PROFILE, "planner.escape": False}, mode
        ),
        ("paper", True): episodes("paper_table4", PAPER_PROFILE, mode),
    }
    try:  # apf-guided needs OMPL (the [plan] extra)
        runs[("apf-guided", True)] = episodes(
            "paper_table4", {"planner.algorithm": "apf-guided"}, mode
        )
        guided_head = " | apf-guided"
    except ImportError:
        guided_head = ""
    print(
        "| test | paper | default, no escape | default, escape | paper profile, no escape "
        f"| paper profile, escape{guided_head} | min clearance [m] (default, escape) |"
    )
    print("|---|---|---|---|---|---|---|" + ("---|" if guided_head else ""))
    for i in range(7):
        cols = [cell(runs[k][i]) for k in runs]
        print(
            f"| {i + 1} | {TABLE4_PAPER[i]} | "
            + " | ".join(cols)
            + f" | {runs[('default', True)][i].min_clearance:.3f} |"
        )
    print()
    for k, rs in runs.items():
        ok = sum(r.outcome == "reached" for r in rs)
        contacts = sum(r.contacts + r.floor_contacts + r.self_contacts for r in rs)
        what = "apf-guided" if k[0] == "apf-guided" else (
            f"{k[0]} settings, escape {'on' if k[1] else 'off'}"
        )  # fmt: skip
        print(f"- {what}: {ok}/7 reached, {contacts} contacts (obstacle, floor or self)")
    print()

    print("### All IK solutions of a start pose (Experiments 1 and 3)\n")
    print(
        "| scenario | IK solutions | escape off | escape on | escape on, self term on "
        "| contacts with an obstacle |"
    )
    print("|---|---|---|---|---|---|")
    for name in ("paper_table3_ik", "paper_experiment3"):
        off = episodes(name, {"planner.escape": False}, mode)
        on = episodes(name, {}, mode)
        own = episodes(name, {"planner.self_collision": True}, mode)

        def summary(rs):
            return ", ".join(f"{v} {k}" for k, v in sorted(Counter(r.outcome for r in rs).items()))

        print(
            f"| {name} | {len(on)} | {summary(off)} | {summary(on)} | {summary(own)} | "
            f"{sum(r.contacts for r in off + on + own)} |"
        )

    print("\n### Gantry field variants\n")
    print("| variant | k_rep | Table 3 | Table 4 reached | Table 4 min clearance [m] |")
    print("|---|---|---|---|---|")
    for variant, k in (("radial", 0.002), ("literal", 0.002), ("literal", 0.0002)):
        ov = {"planner.gantry_field": variant, "planner.k_rep": k}
        (r3,) = episodes("paper_gantry", ov, mode)
        r4 = episodes("paper_table4", ov, mode)
        print(
            f"| {variant} | {k} | {r3.outcome} ({r3.steps}), clearance "
            f"{r3.min_clearance:.3f} | {sum(r.success for r in r4)}/7 | "
            f"{min(r.min_clearance for r in r4):.3f} |"
        )
    print(f"\n(wall time {time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
