"""The joint-limit term and the iiwa's null-space term, measured: the figures of docs/planner.md in
"Redundancy" and "Joint limits".

1. Starts near a limit: each of the two iiwa scenarios with one joint 0.1 rad from a limit (every
   joint and side, the start otherwise the scenario's), kinematic mode, with the default terms
   and with the clamp alone (k_joint_limit = 0, null_space_gain = 0): how many reach the goal,
   how many ride a limit (a planned joint within 1e-6 rad of it), the closest approach.
2. The null-space gain on iiwa7_sphere: steps to the goal and the final distance to a limit.

    .venv/bin/python benchmarks/joint_limits.py
"""

from __future__ import annotations

import numpy as np

from apf_mj.episode import run_episode
from apf_mj.scenario import load_scenario

SETTINGS = {
    "default terms": {},
    "clamp alone": {"planner.k_joint_limit": 0.0, "planner.null_space_gain": 0.0},
    "no null space": {"planner.null_space_gain": 0.0},
}


def near_limit_starts(overrides: dict) -> dict:
    reached = valid = riding = 0
    closest = np.inf
    for name in ("iiwa7_sphere", "iiwa7_gantry"):
        sc0 = load_scenario(name)
        lo, hi = np.array(sc0.robot_description.joint_ranges).T
        start0 = np.array(sc0.start_configurations()[0])
        for j in range(len(start0)):
            for side in (-1, 1):
                q = start0.copy()
                q[j] = (hi[j] if side > 0 else lo[j]) - side * 0.1
                sc = load_scenario(name, {"start.q": q.tolist(), **overrides})
                r, traj = run_episode(sc, mode="kinematic", record=True)
                if r.outcome == "start_in_collision":
                    continue
                valid += 1
                reached += r.outcome == "reached"
                t = traj.arrays()["target"]
                gap = min((t - lo).min(), (hi - t).min())
                riding += gap < 1e-6
                closest = min(closest, gap)
    return {"valid": valid, "reached": reached, "riding": riding, "closest": closest}


def main() -> None:
    print("1. iiwa starts 0.1 rad from a limit (kinematic)")
    print("| settings | starts | reached | ride a limit | closest to a limit [rad] |")
    print("|---|---|---|---|---|")
    for label, ov in SETTINGS.items():
        f = near_limit_starts(ov)
        print(f"| {label} | {f['valid']} | {f['reached']} | {f['riding']} | {f['closest']:.3f} |")
    print("\n2. null_space_gain on iiwa7_sphere (kinematic)")
    print("| k_N | outcome | steps | final distance to a limit [rad] |")
    print("|---|---|---|---|")
    sc0 = load_scenario("iiwa7_sphere")
    lo, hi = np.array(sc0.robot_description.joint_ranges).T
    for gain in (0.0, 1.0, 5.0, 20.0):
        r, _ = run_episode(
            load_scenario("iiwa7_sphere", {"planner.null_space_gain": gain}), mode="kinematic"
        )
        q = np.array(r.final_q)
        print(f"| {gain:g} | {r.outcome} | {r.steps} | {min((q - lo).min(), (hi - q).min()):.3f} |")


if __name__ == "__main__":
    main()
