"""Rendering throughput: frames per second at 640x480 with the fast and quality presets.

Renders the recorded Table 3 (gantry) episode with every marker and the overlay, first frames
only (no encoding), then the whole clip to H.264 with mediapy.

    .venv/bin/python benchmarks/bench_render.py [--width 640 --height 480]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import apf_mj  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from apf_mj.episode import run_episode
from apf_mj.render import VideoSettings, render_frames, write_video
from apf_mj.scenario import load_scenario
from apf_mj.scene import build_scene


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    args = ap.parse_args()
    sc = load_scenario("paper_gantry")
    scene = build_scene(sc)
    result, traj = run_episode(sc, scene=scene, record=True)
    print(
        f"{args.width}x{args.height}, the paper_gantry episode ({result.sim_time:.1f} s simulated)"
    )
    print()
    print("| preset | frames | render only [fps] | render + H.264 [fps] |")
    print("|---|---|---|---|")
    for preset in ("fast", "quality"):
        s = VideoSettings(width=args.width, height=args.height, preset=preset)
        t0 = time.perf_counter()
        n = sum(1 for _ in render_frames(scene, traj, s, result=result))
        render_fps = n / (time.perf_counter() - t0)
        with tempfile.TemporaryDirectory() as tmp:
            stats = write_video(Path(tmp) / "b.mp4", scene, traj, s, result=result, progress=False)
        print(f"| {preset} | {n} | {render_fps:.1f} | {stats.fps:.1f} |")


if __name__ == "__main__":
    main()
