"""The shipped moving scenes, each with apf, mink and apf-guided, in physics: the table of
docs/moving.md, "Moving scenes" (outcome, contacts, clearance, the first contact's time, and
the tracking figures where the goal moves).

    .venv/bin/python benchmarks/moving_scenarios.py [--planners apf mink apf-guided]

apf-guided needs OMPL (the [plan] extra); without it its rows say so.
"""

from __future__ import annotations

import argparse

from apf_mj.episode import run_episode
from apf_mj.scenario import load_scenario

SCENES = ("teleop_gantry", "moving_table", "crossing_sphere", "crossing_hold", "crossing_track")


def _mm(x) -> str:
    return "-" if x is None else f"{1000 * x:.1f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--planners", nargs="+", default=["apf", "mink", "apf-guided"])
    ap.add_argument("--scenes", nargs="+", default=list(SCENES))
    args = ap.parse_args()
    print(
        "| scenario | planner | outcome | contacts (obstacle / floor / self) | first contact [s]"
        " | min clearance [m] | tracking error p50 / p95 [mm] | tracking lag [ms] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name in args.scenes:
        for planner in args.planners:
            try:
                sc = load_scenario(name, {"planner.algorithm": planner})
                r, _ = run_episode(sc, mode="physics")
            except ImportError as exc:  # apf-guided without OMPL
                print(f"| `{name}` | {planner} | not run: {exc} | | | | | |")
                continue
            first = "-" if r.first_contact_time is None else f"{r.first_contact_time:.2f}"
            lag = "-" if r.tracking_lag is None else f"{1000 * r.tracking_lag:.0f}"
            print(
                f"| `{name}` | {planner} | {r.outcome} |"
                f" {r.contacts} / {r.floor_contacts} / {r.self_contacts} | {first} |"
                f" {r.min_clearance:.3f} | {_mm(r.tracking_error_p50)} /"
                f" {_mm(r.tracking_error_p95)} | {lag} |"
            )


if __name__ == "__main__":
    main()
