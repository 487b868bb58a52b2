"""``apf-mj bench``: the speed figures, measured side by side in one process and one run.

1. One planner step, p50 and p98 [us], for every planner (apf with the compiled and with the
   numpy step, apf-khatib, mink) on the Table 2 and Table 3 scenes, from the scenario's start
   until it stops, and each planner's ratio to mink.
   Then the compiled apf step on every arm's shipped scenes with this release's terms on
   (self-collision, joint limits, the null space of the 7-axis arm, a tool).
   Then, in the moving scenes (teleop_gantry, moving_table, crossing_sphere), the compiled apf
   step p50 / p98 / p99 and that of the whole tick's planner update (set_goal, set_obstacle
   with the velocity, then the step), open loop as :class:`apf_mj.servo.Servo` runs it.
2. Physics-verified episodes: control ticks per second (planner step + physics steps + contact
   read + recording) at the default 125 Hz control (4 physics steps per tick) and with one
   physics step per tick.
3. Sweep throughput: episodes per second of a short gantry sweep with 1 and 2 workers.
4. Global queries (with OMPL installed, ``pip install 'apf-mj[plan]'``): validity checks per
   second (one configuration per call, and the states inside motion checks), and the feasibility
   oracle's query time p50 / p98 over the paper_table4 starts and the first sweep_gantry problems
   (goals inside the bore), several seeds each.
"""

from __future__ import annotations

import json
import os
import platform
import tempfile
import time
from dataclasses import replace

import numpy as np

from .episode import run_episode
from .planners import Problem, make_planner
from .scenario import SCENARIO_DIR, load_scenario
from .scene import build_scene

__all__ = ["run_bench", "main"]

PLANNERS = (
    ("apf", {"algorithm": "apf", "implementation": "fast"}),
    ("apf (numpy reference)", {"algorithm": "apf", "implementation": "reference"}),
    ("apf-khatib", {"algorithm": "apf-khatib", "implementation": "fast"}),
    ("mink", {"algorithm": "mink"}),
)
SCENES = ("paper_sphere", "paper_gantry")
#: (scene, overrides) of the per-robot step figures: the compiled apf with self-collision on.
ROBOT_SCENES: tuple[tuple[str, dict], ...] = (
    ("ur3_sphere", {"self_collision": True}),
    ("paper_sphere", {"self_collision": True}),
    ("paper_gantry", {"self_collision": True}),
    ("paper_gantry_tool", {}),
    ("ur10_gantry", {"self_collision": True}),
    ("iiwa7_sphere", {}),
    ("iiwa7_gantry", {}),
    ("panda_sphere", {}),
    ("panda_gantry", {}),
    ("jaco_sphere", {}),
)


def _planner_steps(scene_name: str, overrides: dict, repeats: int) -> np.ndarray:
    sc = load_scenario(scene_name)
    settings = replace(sc.planner, **overrides)
    scene = build_scene(sc)
    planner = make_planner(Problem.from_scenario(replace(sc, planner=settings), scene))
    q0 = sc.start_configurations()[0]
    samples = []
    for rep in range(repeats + 1):  # the first run warms up (and compiles)
        planner.reset(q0)
        local = []
        for _ in range(settings.max_steps):
            t0 = time.perf_counter_ns()
            info = planner.step()
            local.append(time.perf_counter_ns() - t0)
            if info.reached or info.trapped:
                break
        if rep:
            samples += local
    return np.asarray(samples) / 1000.0


#: The moving scenes of the moving-scene figures (issue 13).
MOVING_SCENES = ("teleop_gantry", "moving_table", "crossing_sphere")


def _moving_steps(scene_name: str, repeats: int) -> dict:
    """The apf step [us] and the tick's whole update (goal, obstacles, step) in a moving scene,
    each tick at its time on the paths (open loop, as the servo)."""
    from .motion import Motion

    sc = load_scenario(scene_name, {"planner.algorithm": "apf", "planner.implementation": "fast"})
    motion = Motion(sc)
    scene = build_scene(sc)
    planner = make_planner(Problem.from_scenario(sc, scene))
    q0 = sc.start_configurations()[0]
    period = sc.simulation.control_period
    step_us: list[float] = []
    tick_us: list[float] = []
    for rep in range(repeats + 1):  # the first run warms up
        planner.reset(q0)
        for k in range(sc.planner.max_steps):
            t = k * period
            t0 = time.perf_counter_ns()
            if motion.goal_path is not None:
                planner.set_goal(motion.goal(t))
            for i in motion.moving:
                planner.set_obstacle(i, motion.obstacle(i, t), motion.velocity(i, t))
            t1 = time.perf_counter_ns()
            info = planner.step()
            t2 = time.perf_counter_ns()
            if rep:
                step_us.append((t2 - t1) / 1000.0)
                tick_us.append((t2 - t0) / 1000.0)
            if (info.reached and t >= motion.duration) or info.trapped:
                break
    s, u = np.asarray(step_us), np.asarray(tick_us)
    return {
        "scene": scene_name,
        "robot": sc.robot,
        "steps": len(s),
        "step_p50": float(np.percentile(s, 50)),
        "step_p98": float(np.percentile(s, 98)),
        "step_p99": float(np.percentile(s, 99)),
        "tick_p50": float(np.percentile(u, 50)),
        "tick_p98": float(np.percentile(u, 98)),
        "tick_p99": float(np.percentile(u, 99)),
    }


def _ticks(overrides: dict, repeats: int) -> dict:
    sc = load_scenario("paper_gantry", overrides)
    scene = build_scene(sc)
    run_episode(sc, scene=scene)  # warm up
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r, _ = run_episode(sc, scene=scene, record=True)
        dt = time.perf_counter() - t0
        ticks = r.steps + round(sc.simulation.settle_time / sc.simulation.control_period)
        rates.append((ticks / dt, r.sim_time / sc.simulation.timestep / dt))
    best = max(rates)
    return {
        "control_period_s": sc.simulation.control_period,
        "physics_steps_per_tick": sc.simulation.substeps,
        "ticks_per_s": best[0],
        "physics_steps_per_s": best[1],
        "outcome": r.outcome,
    }


def _sweep_rate(workers: int, episodes: int) -> dict:
    from .sweep import run_sweep

    with tempfile.TemporaryDirectory() as tmp:
        info = run_sweep(
            SCENARIO_DIR / "sweep_gantry.toml",
            tmp,
            workers=workers,
            episodes=episodes,
            progress=False,
        )
    return {
        "workers": workers,
        "episodes": info["new_rows"],
        "wall_s": info["wall_time"],
        "episodes_per_s": info["new_rows"] / info["wall_time"],
    }


#: Sweep problems (goals inside the gantry bore) and seeds of the global-query figures.
GLOBAL_SWEEP_PROBLEMS = 10
GLOBAL_SEEDS = (1, 2, 3)


def _global_queries() -> dict | None:
    """Validity checks per second and oracle query times (None without OMPL)."""
    try:
        import ompl  # noqa: F401
    except ImportError:
        return None
    from .global_planning.oracle import check_feasibility
    from .global_planning.validity import ValidityChecker
    from .sweep import load_sweep
    from .sweep.problems import problem

    table4 = load_scenario("paper_table4")
    checker = ValidityChecker.for_robot(
        table4.robot_description, table4.obstacles, margin=table4.planner.ompl_margin
    )
    rng = np.random.default_rng(0)
    qs = rng.uniform(checker.q_min, checker.q_max, (20000, len(checker.q_min)))
    t0 = time.perf_counter()
    valid = sum(checker.is_valid(q) for q in qs)
    single = len(qs) / (time.perf_counter() - t0)
    pairs = rng.uniform(checker.q_min, checker.q_max, (2000, 2, len(checker.q_min)))
    pairs[:, 1] = pairs[:, 0] + 0.1 * (pairs[:, 1] - pairs[:, 0])  # RRT-sized edges
    n0 = checker.states_checked
    t0 = time.perf_counter()
    for a, b in pairs:
        checker.motion_valid(a, b)
    in_motion = (checker.states_checked - n0) / (time.perf_counter() - t0)
    problems = [
        (f"paper_table4 start {i}", table4, q) for i, q in enumerate(table4.start_configurations())
    ]
    sweep = load_sweep("sweep_gantry")
    for i in range(GLOBAL_SWEEP_PROBLEMS):
        sc, _ = problem(sweep, i)
        problems.append((f"sweep_gantry problem {i}", sc, sc.start_configurations()[0]))
    times: list[float] = []
    search: list[float] = []
    simplify: list[float] = []
    answers: dict[str, int] = {}
    for _, sc, q in problems:  # every problem here has the gantry of Table 3
        for seed in GLOBAL_SEEDS:
            r = check_feasibility(sc, q, seed=seed, checker=checker)
            times.append(r.time_ms)
            if r.feasible:
                search.append(r.search_ms)
                simplify.append(r.simplify_ms)
            answers[r.answer] = answers.get(r.answer, 0) + 1
    t = np.asarray(times)
    return {
        "margin_m": checker.margin,
        "checks_per_s": single,
        "valid_fraction": valid / len(qs),
        "motion_states_per_s": in_motion,
        "queries": len(times),
        "problems": len(problems),
        "seeds": list(GLOBAL_SEEDS),
        "answers": answers,
        "query_ms_p50": float(np.percentile(t, 50)),
        "query_ms_p98": float(np.percentile(t, 98)),
        "query_ms_max": float(t.max()),
        "feasible_search_ms_p50": float(np.percentile(search, 50)) if search else None,
        "feasible_simplify_ms_p50": float(np.percentile(simplify, 50)) if simplify else None,
    }


# complexity 14: one figure after another, each optional (OMPL, the sweeps); a list of the
# figures' own functions, it reads best in one place.
def run_bench(*, repeats: int = 3, sweep_episodes: int = 20, sweeps: bool = True) -> dict:
    """Every figure of ``apf-mj bench`` as one dict (repeats and sweep_episodes >= 1)."""
    for name, v in (("repeats", repeats), ("sweep_episodes", sweep_episodes)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{name}: expected a whole number >= 1, got {v!r}")
    out: dict = {
        "machine": {
            "cpu_count": os.cpu_count(),
            "machine": platform.machine(),
            "python": platform.python_version(),
        },
        "planner_step_us": [],
    }
    for scene_name in SCENES:
        rows = {}
        for label, ov in PLANNERS:
            us = _planner_steps(scene_name, ov, repeats)
            rows[label] = {
                "p50": float(np.percentile(us, 50)),
                "p98": float(np.percentile(us, 98)),
                "steps": len(us),
            }
        mink = rows["mink"]["p50"]
        for label, row in rows.items():
            row["mink_over_this_p50"] = mink / row["p50"]
            out["planner_step_us"].append({"scene": scene_name, "planner": label, **row})
    out["robot_step_us"] = []
    for scene_name, ov in ROBOT_SCENES:
        try:
            load_scenario(scene_name)
        except Exception:  # noqa: BLE001 - a scene this checkout does not ship
            continue
        us = _planner_steps(
            scene_name, {"algorithm": "apf", "implementation": "fast", **ov}, repeats
        )
        out["robot_step_us"].append(
            {
                "scene": scene_name,
                "robot": load_scenario(scene_name).robot,
                "overrides": ov,
                "p50": float(np.percentile(us, 50)),
                "p98": float(np.percentile(us, 98)),
                "p99": float(np.percentile(us, 99)),
                "steps": len(us),
            }
        )
    out["moving_step_us"] = []
    for scene_name in MOVING_SCENES:
        try:
            load_scenario(scene_name)
        except Exception:  # noqa: BLE001 - a scene this checkout does not ship
            continue
        out["moving_step_us"].append(_moving_steps(scene_name, repeats))
    out["episode_ticks"] = [
        _ticks({}, repeats),
        _ticks({"simulation.control_period": 0.002, "planner.step_size": 0.0025}, repeats),
    ]
    if sweeps:
        one = _sweep_rate(1, sweep_episodes)
        two = _sweep_rate(2, sweep_episodes)
        out["sweep"] = {
            "one_worker": one,
            "two_workers": two,
            "speedup": two["episodes_per_s"] / one["episodes_per_s"],
        }
    glob = _global_queries()
    if glob is not None:
        out["global_query"] = glob
    return out


def format_bench(b: dict) -> str:
    m = b["machine"]
    lines = [
        f"machine: {m['machine']}, {m['cpu_count']} cores, Python {m['python']}",
        "",
        "planner step [us]          scene          p50      p98   mink/this (p50)",
    ]
    for r in b["planner_step_us"]:
        lines.append(
            f"  {r['planner']:<24} {r['scene']:<13} {r['p50']:>7.1f}  {r['p98']:>7.1f}"
            f"   {r['mink_over_this_p50']:>8.1f}x"
        )
    if b.get("robot_step_us"):
        lines += ["", "apf step per robot [us] (self-collision on)  p50      p98      p99  steps"]
        for r in b["robot_step_us"]:
            lines.append(
                f"  {r['robot']:<6} {r['scene']:<20} {r['p50']:>12.1f}  {r['p98']:>7.1f}"
                f"  {r['p99']:>7.1f}  {r['steps']:>5}"
            )
    if b.get("moving_step_us"):
        lines += [
            "",
            "moving scenes [us]: apf step p50 / p98 / p99, and the whole tick's planner update",
            "(set_goal + set_obstacle + step) p50 / p98 / p99",
        ]
        for r in b["moving_step_us"]:
            lines.append(
                f"  {r['scene']:<16} step {r['step_p50']:>5.1f} / {r['step_p98']:>5.1f} / "
                f"{r['step_p99']:>5.1f}   tick {r['tick_p50']:>5.1f} / {r['tick_p98']:>5.1f} / "
                f"{r['tick_p99']:>5.1f}   ({r['steps']} steps)"
            )
    lines += ["", "physics-verified episode (paper_gantry, contacts checked, recorded)"]
    for t in b["episode_ticks"]:
        lines.append(
            f"  control every {1000 * t['control_period_s']:.0f} ms "
            f"({t['physics_steps_per_tick']} physics steps/tick): "
            f"{t['ticks_per_s']:,.0f} control ticks/s, "
            f"{t['physics_steps_per_s']:,.0f} physics steps/s ({t['outcome']})"
        )
    if "sweep" in b:
        s = b["sweep"]
        lines += ["", "sweep_gantry throughput (physics)"]
        for key in ("one_worker", "two_workers"):
            r = s[key]
            lines.append(
                f"  {r['workers']} worker(s): {r['episodes']} episodes in "
                f"{r['wall_s']:.1f} s = {r['episodes_per_s']:.2f} episodes/s"
            )
        lines.append(f"  speed-up with 2 workers: {s['speedup']:.2f}x")
    if "global_query" in b:
        g = b["global_query"]
        answers = ", ".join(f"{v} {k}" for k, v in sorted(g["answers"].items()))
        lines += [
            "",
            f"global query (OMPL RRT-Connect, margin {g['margin_m']:g} m)",
            f"  validity checks: {g['checks_per_s']:,.0f} configurations/s one per call "
            f"({100 * g['valid_fraction']:.0f} % valid), {g['motion_states_per_s']:,.0f} "
            "states/s inside motion checks",
            f"  query time over {g['queries']} queries ({g['problems']} problems x "
            f"{len(g['seeds'])} seeds; {answers}): p50 {g['query_ms_p50']:.1f} ms, "
            f"p98 {g['query_ms_p98']:.1f} ms, max {g['query_ms_max']:.1f} ms",
        ]
        if g["feasible_search_ms_p50"] is not None:
            lines.append(
                f"  feasible queries, p50: search {g['feasible_search_ms_p50']:.1f} ms, "
                f"simplification {g['feasible_simplify_ms_p50']:.1f} ms"
            )
    return "\n".join(lines)


def _positive(text: str) -> int:
    """An argparse type: a whole number >= 1."""
    import argparse

    try:
        v = int(text)
    except ValueError:
        v = 0
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return v


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="apf-mj bench", description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="one JSON object")
    ap.add_argument("--repeats", type=_positive, default=3)
    ap.add_argument(
        "--sweep-episodes",
        type=_positive,
        default=20,
        help="problems of the sweep-throughput run (x2 variants)",
    )
    ap.add_argument("--no-sweep", action="store_true", help="skip the sweep-throughput runs")
    args = ap.parse_args(argv)
    b = run_bench(
        repeats=args.repeats, sweep_episodes=args.sweep_episodes, sweeps=not args.no_sweep
    )
    print(json.dumps(b) if args.json else format_bench(b))
    return 0
