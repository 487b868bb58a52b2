"""The numerical inverse kinematics (:class:`apf_mj.robots.ik_numeric.NumericIK`, default
parameters) against each arm's closed form (:attr:`apf_mj.robots.Robot.ik`: the UR5's
:class:`~apf_mj.robots.ik_ur.URInverseKinematics`, the iiwa7's
:class:`~apf_mj.robots.ik_sew.SEWInverseKinematics` over 16 arm angles), over N random reachable
poses (the flange pose of a uniformly random q within the joint ranges, a fixed seed).

Per arm: the median and p98 time per call [ms] of each solver (after a warm-up call that
compiles the kernels), the mean number of solutions of each, the fraction of the closed form's
solutions the numeric one also returns (within 1e-6 rad in every joint, modulo 2 pi), the
fraction of poses where it returns all of them, and the fraction of the closed form's branches
(the sign triple of q2, q4, q6: shoulder, elbow, wrist) among the numeric solutions. For the
iiwa the exact fraction is near 0 by construction: the closed form samples the self-motion at 16
arm angles, the numeric one at 16 values of q3, so they return different points of the same
manifold; the branch fraction compares them.

    .venv/bin/python benchmarks/ik.py [--poses 200]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from apf_mj.robots import IIWA7, UR5, Robot, get_robot
from apf_mj.robots.ik_numeric import NumericIK


def _found(sols: np.ndarray, q: np.ndarray, tol: float = 1e-6) -> bool:
    if len(sols) == 0:
        return False
    d = np.abs(np.mod(sols - q + np.pi, 2 * np.pi) - np.pi)
    return bool(np.any(np.all(d < tol, axis=1)))


def _branches(sols: np.ndarray) -> set[tuple[bool, ...]]:
    return {tuple(row) for row in (sols[:, [1, 3, 5]] >= 0)}


def measure(robot: Robot, poses: int, seed: int = 0) -> dict[str, float]:
    closed = robot.ik
    assert closed is not None
    numeric = NumericIK.from_robot(robot)
    rng = np.random.default_rng(seed)
    lo, hi = np.array(robot.joint_ranges).T
    numeric(robot.flange_pose(robot.home_q))  # compile (or load) the kernels
    t_num, t_cf, n_num, n_cf = [], [], [], []
    found = total = complete = branch_found = branch_total = 0
    for _ in range(poses):
        pose = robot.flange_pose(rng.uniform(lo, hi))
        sols = numeric(pose)
        t_num.append(numeric.last_time)
        t0 = time.perf_counter()
        ref = np.asarray(closed(pose))
        t_cf.append(time.perf_counter() - t0)
        n_num.append(len(sols))
        n_cf.append(len(ref))
        hits = sum(_found(sols, q) for q in ref)
        found += hits
        total += len(ref)
        complete += hits == len(ref)
        b_ref = _branches(ref)
        branch_found += len(b_ref & _branches(sols))
        branch_total += len(b_ref)
    ms_num, ms_cf = 1e3 * np.array(t_num), 1e3 * np.array(t_cf)
    return {
        "numeric median": float(np.median(ms_num)),
        "numeric p98": float(np.percentile(ms_num, 98)),
        "closed median": float(np.median(ms_cf)),
        "closed p98": float(np.percentile(ms_cf, 98)),
        "numeric solutions": float(np.mean(n_num)),
        "closed solutions": float(np.mean(n_cf)),
        "found": found / max(total, 1),
        "complete": complete / poses,
        "branches": branch_found / max(branch_total, 1),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--poses", type=int, default=200, help="random reachable poses per arm")
    ap.add_argument("--seed", type=int, default=0, help="seed of the random poses")
    args = ap.parse_args()
    print(f"{args.poses} random reachable poses per arm; times per call [ms]")
    print(
        "| arm | numeric median | numeric p98 | closed median | closed p98 | solutions "
        "numeric / closed | closed-form solutions found | poses with all found | branches found |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for robot in (UR5, IIWA7):
        m = measure(robot, args.poses, args.seed)
        print(
            f"| {robot.name} | {m['numeric median']:.2f} | {m['numeric p98']:.2f} "
            f"| {m['closed median']:.3f} | {m['closed p98']:.3f} "
            f"| {m['numeric solutions']:.1f} / {m['closed solutions']:.1f} "
            f"| {100 * m['found']:.1f} % | {100 * m['complete']:.1f} % "
            f"| {100 * m['branches']:.1f} % |"
        )
    print()
    print("Arms read from their files (no closed form): the numerical IK alone")
    print("| arm | median [ms] | p98 [ms] | solutions per pose (median, min-max) | poses solved |")
    print("|---|---|---|---|---|")
    for name in ("panda", "jaco"):
        try:
            robot = get_robot(name)
        except Exception as exc:  # noqa: BLE001 - its package is not installed
            print(f"| {name} | ({exc}) | | | |")
            continue
        m = measure_file_arm(robot, args.poses, args.seed)
        print(
            f"| {name} | {m['median']:.2f} | {m['p98']:.2f} | {m['solutions']:.0f} "
            f"({m['min']:.0f}-{m['max']:.0f}) | {100 * m['solved']:.1f} % |"
        )


def measure_file_arm(robot: Robot, poses: int, seed: int = 0) -> dict[str, float]:
    """Time per call and distinct solutions per pose of a file arm's NumericIK, on the flange
    poses of random configurations within its ranges (each reachable by construction)."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array(robot.joint_ranges).T
    assert robot.ik is not None
    robot.ik(robot.flange_pose(robot.home_q))  # compile
    times, counts = [], []
    for _ in range(poses):
        pose = robot.flange_pose(rng.uniform(lo, hi))
        t0 = time.perf_counter()
        sols = robot.ik(pose)
        times.append(time.perf_counter() - t0)
        counts.append(len(sols))
    c = np.array(counts)
    return {
        "median": 1e3 * float(np.median(times)),
        "p98": 1e3 * float(np.percentile(times, 98)),
        "solutions": float(np.median(c)),
        "min": float(c.min()),
        "max": float(c.max()),
        "solved": float(np.mean(c > 0)),
    }


if __name__ == "__main__":
    main()
