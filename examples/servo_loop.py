"""The planner in a 500 Hz control loop (apf_mj.Servo): a UR5 holds the Table 2 goal while a
sphere crosses in front of it; each period the loop reads the "measured" joints, tells the servo
where the goal and the sphere are, sends the target, and sleeps until the next deadline.

Here the arm is ideal (the measured joints are the last target); on a real arm read them from
its driver and send ``q_target`` to its position interface. The step is per call: at 500 Hz use
``step_size = 0.0025`` rad for the 1.25 rad/s that 0.01 rad gives at 125 Hz. It prints the
calls that missed their deadline and what a call cost (paced by sleeping, a call costs about
twice what it does back to back: the core wakes cold; docs/moving.md, "A servo API").

    .venv/bin/python examples/servo_loop.py [--seconds 5] [--rate 500]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

import apf_mj
from apf_mj.obstacles import Sphere


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="how long the loop runs")
    ap.add_argument("--rate", type=float, default=500.0, help="control rate [Hz]")
    args = ap.parse_args()
    period = 1.0 / args.rate

    sc = apf_mj.load_scenario("paper_sphere")
    settings = replace(sc.planner, step_size=0.01 * period / 0.008, self_collision=True)
    ball = Sphere(center=(0.4, -0.6, 0.45), radius=0.08)
    velocity = np.array([0.0, 0.4, 0.0])  # [m/s]: it crosses at 0.4 m/s
    goal_q = np.array(sc.goal_q)
    servo = apf_mj.Servo(sc.robot, (*sc.obstacles, ball), settings, goal=sc.goal, period=period)
    servo.step(goal_q)  # the first call compiles the step (or loads it from numba's cache)
    servo.reset(goal_q)  # holding the Table 2 goal
    q = goal_q.copy()  # the "measured" joints (an ideal arm)

    costs, missed, moved = [], 0, 0.0
    start = time.perf_counter()
    deadline = start + period
    for k in range(int(args.seconds * args.rate)):
        t = k * period
        centre = np.asarray(ball.center) + velocity * t
        t0 = time.perf_counter()
        servo.set_goal(sc.goal)  # a teleoperated goal would change here
        servo.set_obstacle(1, ball.moved(centre), velocity=velocity)
        q = servo.step(q)  # -> the arm's position interface
        costs.append(time.perf_counter() - t0)
        moved = max(moved, float(np.abs(q - goal_q).max()))
        now = time.perf_counter()
        if now > deadline:
            missed += 1
            deadline = now + period
        else:
            time.sleep(deadline - now)
            deadline += period

    us = np.asarray(costs) * 1e6
    print(
        f"{len(us)} calls at {args.rate:g} Hz in {time.perf_counter() - start:.2f} s: "
        f"{missed} missed their deadline; a call took p50 {np.percentile(us, 50):.0f} us, "
        f"p99 {np.percentile(us, 99):.0f} us, max {us.max():.0f} us"
    )
    last = servo.last
    print(
        f"the arm made way by up to {moved:.3f} rad (a joint) and ended "
        f"{1000 * last.position_error:.1f} mm / {last.orientation_error:.3f} rad from its pose"
    )


if __name__ == "__main__":
    main()
