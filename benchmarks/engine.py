"""Issue 21's figures: the episode engine against MuJoCo's own floor, as ratios in one process.

    .venv/bin/python benchmarks/engine.py                  # the ratios (about 3 min on 2 cores)
    .venv/bin/python benchmarks/engine.py --big 10000      # ... and the 10,000-episode sweep
    PYTHONPATH=/path/to/older/checkout python benchmarks/engine.py   # the same on older code

* **tick**: one ``paper_gantry`` physics episode, its wall time per control tick (planner
  steps plus settle ticks; the best of 3 runs), against the floor: the same ticks' ``mj_step``
  calls alone (the episode's recorded targets replayed into a bare loop of 4 ``mj_step`` a tick on
  the same model). Where the code has the lockstep engine (:mod:`apf_mj.episode.batch`), also a
  lockstep batch of 16 ``sweep_gantry`` episodes against their summed floor.
* **sweep**: a sweep over ``sweep_gantry``'s problems with the ``apf`` variant only, on 2
  workers, without the OMPL labels (the oracle is another figure: benchmarks/oracle_agreement.py),
  its wall time against the summed floor: every row's physics steps times the floor's cost of
  one physics step.
* **big**: the same sweep with ``--big N`` episodes; its wall time.
* **step**: the APF planner step's p50 [us] on the Table 3 scene and mink's over it.

The sweep file is written to a temporary folder from the shipped ``sweep_gantry.toml`` (its
problems and seed; one variant). Every figure prints with the machine's CPU count.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from apf_mj import load_scenario
from apf_mj.episode import run_episode
from apf_mj.resources import SCENARIO_DIR
from apf_mj.scene import build_scene


def _floor_per_tick(sc, scene, traj) -> tuple[float, int]:
    """The bare ``mj_step`` cost [s] of one tick of ``traj`` (best of 3), and steps a tick."""
    m = scene.model
    d = mujoco.MjData(m)
    jnt = [m.joint(n).id for n in sc.robot_description.joint_names]
    adr = m.jnt_qposadr[jnt]
    targets = np.array(traj.target[1:])
    k = sc.simulation.substeps
    best = np.inf
    for _ in range(3):
        mujoco.mj_resetData(m, d)
        d.qpos[adr] = traj.q[0]
        d.ctrl[:] = traj.q[0]
        mujoco.mj_forward(m, d)
        t0 = time.perf_counter()
        for tg in targets:
            d.ctrl[:] = tg
            for _ in range(k):
                mujoco.mj_step(m, d)
        best = min(best, time.perf_counter() - t0)
    return best / len(targets), k


def tick_figures() -> dict:
    sc = load_scenario("paper_gantry")
    scene = build_scene(sc)
    r, traj = run_episode(sc, scene=scene, record=True)  # warm up (compiles), and the targets
    ticks = len(traj.time) - 1
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        run_episode(sc, scene=scene)
        best = min(best, time.perf_counter() - t0)
    floor, k = _floor_per_tick(sc, scene, traj)
    out = {
        "outcome": r.outcome,
        "ticks": ticks,
        "tick_us": best / ticks * 1e6,
        "floor_tick_us": floor * 1e6,
        "physics_steps_per_tick": k,
        "tick_over_floor": best / ticks / floor,
    }
    try:
        out.update(_lockstep_figures(floor / k))
    except ImportError:  # older code: no lockstep engine
        pass
    return out


def _lockstep_figures(floor_step: float, n: int = 16) -> dict:
    from dataclasses import replace

    from apf_mj.episode import Episode
    from apf_mj.episode.batch import run_lockstep
    from apf_mj.sweep import load_sweep
    from apf_mj.sweep.backends import _CACHE, _install, _scene_for
    from apf_mj.sweep.problems import problem

    sweep = load_sweep(SCENARIO_DIR / "sweep_gantry.toml")
    _install(sweep)
    items = []
    for i in range(n):
        sc, _ = problem(sweep, i, _CACHE["checker"])
        sc = replace(sc, planner=replace(sc.planner, algorithm="apf"))
        items.append((sc, _scene_for(sc), sc.start_configurations()[0]))
    best, results = np.inf, []
    for _ in range(2):
        eps = [Episode(sc, scene=s) for sc, s, _ in items]
        t0 = time.perf_counter()
        results = run_lockstep(eps, [q for *_, q in items])
        best = min(best, time.perf_counter() - t0)
    steps = sum(round(r.sim_time / items[0][0].simulation.timestep) for r in results)
    return {
        "lockstep_episodes": n,
        "lockstep_over_floor": best / (steps * floor_step),
        "lockstep_tick_us": best / (steps / items[0][0].simulation.substeps) * 1e6,
    }


def _sweep_file(folder: Path, episodes: int) -> Path:
    text = (SCENARIO_DIR / "sweep_gantry.toml").read_text()
    text = text[: text.index("[[variant]]")]  # the problems only: one variant below
    text = re.sub(r"(?m)^name = .*$", 'name = "bench_engine"', text)
    text = re.sub(r"(?m)^episodes = .*$", f"episodes = {episodes}", text)
    text = text.replace(
        'base = "paper_gantry.toml"', f'base = "{SCENARIO_DIR / "paper_gantry.toml"}"'
    )
    path = folder / "bench_engine.toml"
    path.write_text(text + '\n[[variant]]\nalgorithm = "apf"\n')
    return path


def sweep_figures(episodes: int, workers: int, floor_step: float) -> dict:
    from apf_mj.sweep import backends, run_sweep
    from apf_mj.sweep.results import read_rows

    backends._ompl_installed = lambda: False  # no labels (workers fork with this)
    with tempfile.TemporaryDirectory() as tmp:
        path = _sweep_file(Path(tmp), episodes)
        t0 = time.perf_counter()
        run_sweep(path, Path(tmp) / "out", workers=workers, progress=False)
        wall = time.perf_counter() - t0
        rows = read_rows(Path(tmp) / "out")
    dt = load_scenario("paper_gantry").simulation.timestep
    steps = sum(round(float(r["sim_time"]) / dt) for r in rows if r.get("sim_time"))
    outcomes: dict[str, int] = {}
    for r in rows:
        outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
    return {
        "episodes": len(rows),
        "workers": workers,
        "wall_s": wall,
        "summed_floor_s": steps * floor_step,
        "wall_over_summed_floor": wall / (steps * floor_step),
        "outcomes": outcomes,
    }


def step_figures() -> dict:
    from dataclasses import replace

    from apf_mj.planners import make_planner

    out = {}
    sc = load_scenario("paper_gantry")
    scene = build_scene(sc)
    for name in ("apf", "mink"):
        settings = replace(sc.planner, algorithm=name)
        try:
            from apf_mj.planners.problem import Problem

            planner = make_planner(Problem.from_scenario(replace(sc, planner=settings), scene))
        except ImportError:  # older code
            planner = make_planner(scene.model, sc.obstacles, sc.goal, settings)
        samples = []
        for rep in range(4):
            planner.reset(sc.start_configurations()[0])
            for _ in range(settings.max_steps):
                t0 = time.perf_counter_ns()
                info = planner.step()
                if rep:
                    samples.append(time.perf_counter_ns() - t0)
                if info.reached or info.trapped:
                    break
        out[f"{name}_step_p50_us"] = float(np.percentile(samples, 50)) / 1000.0
    out["mink_over_apf_p50"] = out["mink_step_p50_us"] / out["apf_step_p50_us"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=200, help="the ratio sweep's episodes")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--big", type=int, default=0, help="also the sweep of this many episodes")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    import apf_mj

    fig: dict = {"apf_mj": apf_mj.__version__, "cpus": os.cpu_count()}
    fig["tick"] = tick_figures()
    floor_step = fig["tick"]["floor_tick_us"] / fig["tick"]["physics_steps_per_tick"] / 1e6
    fig["step"] = step_figures()
    fig["sweep"] = sweep_figures(args.episodes, args.workers, floor_step)
    if args.big:
        fig["big"] = sweep_figures(args.big, args.workers, floor_step)
    if args.json:
        print(json.dumps(fig, indent=1))
        return
    t, s, p = fig["tick"], fig["sweep"], fig["step"]
    print(f"apf-mj {fig['apf_mj']} on {fig['cpus']} CPUs")
    print(
        f"tick      {t['tick_us']:.0f} us against a floor of {t['floor_tick_us']:.0f} us "
        f"({t['physics_steps_per_tick']} mj_step): {t['tick_over_floor']:.2f}x"
    )
    if "lockstep_over_floor" in t:
        print(
            f"lockstep  {t['lockstep_episodes']} episodes: {t['lockstep_tick_us']:.0f} us an "
            f"episode tick, {t['lockstep_over_floor']:.2f}x the floor"
        )
    for key in ("sweep", "big"):
        if key in fig:
            s = fig[key]
            print(
                f"{key:9} {s['episodes']} episodes on {s['workers']} workers: {s['wall_s']:.1f} s, "
                f"summed floor {s['summed_floor_s']:.1f} s: {s['wall_over_summed_floor']:.2f}x "
                f"{s['outcomes']}"
            )
    print(
        f"step      apf p50 {p['apf_step_p50_us']:.1f} us, mink {p['mink_step_p50_us']:.0f} us: "
        f"mink/apf {p['mink_over_apf_p50']:.0f}x"
    )


if __name__ == "__main__":
    main()
