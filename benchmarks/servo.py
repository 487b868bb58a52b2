"""What one servo call costs (apf_mj.servo.Servo): set_goal + step(q_measured), and the same with
set_obstacle too (the scene's first obstacle moving up and down, moved with ``Obstacle.moved``
and given its velocity, as a tracker would), p50 / p99 / max [us] over 20,000 calls per scene.

    .venv/bin/python benchmarks/servo.py
"""

from __future__ import annotations

import time

import numpy as np

from apf_mj.pose import Pose
from apf_mj.scenario import load_scenario
from apf_mj.servo import Servo

CALLS = 20_000


def measure(name: str, move_obstacle: bool) -> np.ndarray:
    sc = load_scenario(name)
    servo = Servo(sc.robot, sc.obstacles, sc.planner, goal=sc.goal, tool=sc.tool)
    q = np.array(sc.start_configurations()[0])
    servo.reset(q)
    g = np.array(sc.goal.position)
    out = np.empty(CALLS)
    for k in range(CALLS + 200):  # 200 warm-up calls
        t0 = time.perf_counter_ns()
        servo.set_goal(Pose(position=tuple(g + 0.01 * np.sin(k / 500)), quat=sc.goal.quat))
        if move_obstacle and sc.obstacles:
            c = np.asarray(sc.obstacles[0].center) + [0.0, 0.0, 0.01 * np.cos(k / 500)]
            v = (0.0, 0.0, -0.01 * np.sin(k / 500) / 500 / 0.008)  # [m/s] at 125 Hz
            servo.set_obstacle(0, sc.obstacles[0].moved(c), velocity=v)
        q = servo.step(q)  # closed loop on "measured" = the last target
        if k >= 200:
            out[k - 200] = (time.perf_counter_ns() - t0) / 1000
    return out


def main() -> None:
    print("| scene | per call | p50 [us] | p99 [us] | max [us] |")
    print("|---|---|---|---|---|")
    for name in ("paper_sphere", "paper_gantry", "iiwa7_sphere"):
        for move in (False, True):
            us = measure(name, move)
            what = "set_goal + set_obstacle + step" if move else "set_goal + step"
            print(
                f"| {name} | {what} | {np.percentile(us, 50):.1f} | {np.percentile(us, 99):.1f} "
                f"| {us.max():.0f} |"
            )


if __name__ == "__main__":
    main()
