"""Arms read from their own files (docs/robots.md, "Arms from their own files"): what loading costs,
what the planner's step costs on them against mink's, and how their capsules fit.

For each packaged arm (the Panda from example-robot-data's URDF, the Jaco from dm_control's
MJCF) and ROS's UR5 URDF: the time to read it in a fresh process (file, capsule fits, the
sampled self-collision matrix, the servo gains; numba's kernels already compiled), its numbers
of joints, capsules and collision geoms, its capsules' excess volume; then, on each shipped
problem of the arm, the compiled apf step's p50 / p98 and mink's p50 (the same start, run until
it stops, as ``apf-mj bench``), and their ratio.

    .venv/bin/python benchmarks/robot_files.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import subprocess
import sys

import numpy as np

from apf_mj.bench import _planner_steps
from apf_mj.robots import get_robot
from apf_mj.robots.source import example_robot_data_share

SCENES = {"panda": ("panda_sphere", "panda_gantry"), "jaco": ("jaco_sphere",)}

_LOAD = """
import time
from apf_mj.robots import load_robot, RobotSource, FILE_ROBOTS
name = {name!r}
if name in FILE_ROBOTS:
    src = FILE_ROBOTS[name]()
else:
    src = RobotSource("urdf", {path!r}, "base", "tool0", name="ur5_urdf")
t = time.perf_counter(); load_robot(src); print(time.perf_counter() - t)
"""


def load_time(name: str, path: str = "") -> float:
    """[s] to read the arm in a fresh interpreter (its second run: numba's cache is warm)."""
    code = _LOAD.format(name=name, path=path)
    times = []
    for _ in range(2):
        out = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        )
        times.append(float(out.stdout.strip().splitlines()[-1]))
    return times[-1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="timed runs after a warm-up")
    args = ap.parse_args(argv)
    arms = ["panda", "jaco"]
    share = example_robot_data_share()
    ur5 = str(share / "robots/ur_description/urdf/ur5_robot.urdf") if share else ""
    print("arm      load [s]  joints  capsules  file geoms  capsule excess [%] median (range)")
    for name in arms + (["ur5_urdf"] if ur5 else []):
        t = load_time(name, ur5)
        if name == "ur5_urdf":
            from apf_mj.robots import RobotSource, load_robot

            r = load_robot(RobotSource("urdf", ur5, "base", "tool0", name="ur5_urdf"))
        else:
            r = get_robot(name)
        e = 100 * np.array(r.capsule_excess)
        print(
            f"{name:<8} {t:8.2f}  {r.njoints:6d}  {len(r.capsules):8d}"
            f"  {len(r.collision_geoms):10d}  {np.median(e):6.0f} ({e.min():.0f}-{e.max():.0f})"
        )
    print()
    print("scene          apf p50 [us]  apf p98 [us]  mink p50 [us]  mink/apf (p50)")
    for name in arms:
        for scene in SCENES[name]:
            apf = _planner_steps(
                scene, {"algorithm": "apf", "implementation": "fast"}, args.repeats
            )
            mink = _planner_steps(scene, {"algorithm": "mink"}, args.repeats)
            a50, a98, m50 = (
                float(np.percentile(x, p)) for x, p in ((apf, 50), (apf, 98), (mink, 50))
            )
            print(f"{scene:<14} {a50:12.1f}  {a98:12.1f}  {m50:13.1f}  {m50 / a50:12.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
