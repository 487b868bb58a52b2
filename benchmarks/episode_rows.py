"""Every field of a fixed set of episodes, as JSON lines, to compare two versions of apf-mj.

    .venv/bin/python benchmarks/episode_rows.py > new.jsonl
    PYTHONPATH=/path/to/older/checkout .venv/bin/python benchmarks/episode_rows.py > old.jsonl
    diff old.jsonl new.jsonl          # no output: the same results, to the bit

Ten shipped scenarios (standing and moving scenes, a tool, the iiwa7, collisions and local minima)
in physics and kinematic mode with the apf and apf-khatib planners: 40 episodes, each line its
result (timing fields left out: ``wall_time``, ``planner_step_us``) with the recorded
trajectory's length and the sum of its joints (a checksum of every tick). The episode engine's
rewrite (issue 21) was checked this way against the code before it: no line differs.
"""

from __future__ import annotations

import json
import sys

from apf_mj import load_scenario
from apf_mj.episode import run_episode

NAMES = (
    "paper_sphere",
    "paper_gantry",
    "paper_gantry_tool",
    "paper_box",
    "crossing_sphere",
    "crossing_track",
    "moving_table",
    "iiwa7_gantry",
    "ur3_sphere",
    "paper_table4",
)


def main() -> None:
    for name in NAMES:
        for mode in ("physics", "kinematic"):
            for algorithm in ("apf", "apf-khatib"):
                sc = load_scenario(name, {"planner.algorithm": algorithm})
                r, traj = run_episode(sc, mode=mode, record=True)
                d = r.to_dict()
                d.pop("wall_time")
                d.pop("planner_step_us")
                d["ticks"] = len(traj.time)
                d["joint_sum"] = float(sum(sum(q) for q in traj.q))
                print(json.dumps({"key": f"{name}/{mode}/{algorithm}", **d}, sort_keys=True))
                sys.stdout.flush()


if __name__ == "__main__":
    main()
