"""The ``apf-mj`` command line. Exit codes: 0 success, 1 a run that failed, 2 bad input."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import ApfMjError

__all__ = ["main"]

PAPER_SCENARIOS = ("paper_sphere", "paper_gantry")


def _scene_summary(path: str) -> str:
    import mujoco
    import numpy as np

    from .clearance import min_clearance
    from .kinematics import Kinematics
    from .rotations import matrix_to_euler_zyx
    from .scenario import load_scenario
    from .scene import build_scene

    scenario = load_scenario(path)
    scene = build_scene(scenario)
    m = scene.model
    kin = Kinematics(m)
    lines = [f"scenario {scenario.name}: {scenario.description}".rstrip(": ")]
    lines.append(
        f"  model: {m.nbody} bodies, {m.njnt} joints, {m.ngeom} geoms, {m.nmesh} meshes, "
        f"{m.nu} actuators, {m.nsensor} sensors, timestep {m.opt.timestep} s"
    )
    for i, o in enumerate(scenario.obstacles):
        lines.append(f"  obstacle_{i}: {o!r}")
    starts = scenario.start_configurations()
    data = mujoco.MjData(m)
    for k, q in enumerate(starts):
        kin.update(q)
        pos, eul = kin.flange_pos(), matrix_to_euler_zyx(kin.flange_mat())
        clear, cap, _ = min_clearance(kin, scenario.obstacles)
        data.qpos[kin.joint_qpos_adr] = q
        mujoco.mj_forward(m, data)
        lines.append(
            f"  start[{k}] q = {np.round(q, 4).tolist()} -> flange {np.round(pos, 4).tolist()} m, "
            f"ZYX {np.round(eul, 3).tolist()} rad; clearance {clear:.3f} m ({cap}); "
            f"contacts {scene.obstacle_contacts(data)}"
        )
    goal = scenario.goal
    lines.append(
        f"  goal flange {np.round(goal.position, 4).tolist()} m, "
        f"ZYX {np.round(goal.euler_zyx(), 3).tolist()} rad"
    )
    if scenario.goal_q is not None:
        kin.update(scenario.goal_q)
        clear, cap, _ = min_clearance(kin, scenario.obstacles)
        lines.append(
            f"  goal q = {np.round(scenario.goal_q, 4).tolist()}: clearance {clear:.3f} m ({cap})"
        )
    return "\n".join(lines)


def _cmd_scene(args) -> int:
    print(_scene_summary(args.scenario))
    if args.xml:
        from .scenario import load_scenario
        from .scene import build_scene

        out = Path(args.xml)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(build_scene(load_scenario(args.scenario)).to_xml())
        print(f"wrote {out}")
    return 0


def _cmd_check(args) -> int:
    from .scenario import load_scenario

    for path in args.scenarios:
        s = load_scenario(path)
        print(f"{path}: ok ({s.name}, {len(s.obstacles)} obstacles)")
    return 0


def _cmd_demo(args) -> int:
    from .scenario import SCENARIO_DIR

    for name in PAPER_SCENARIOS:
        print(_scene_summary(str(SCENARIO_DIR / f"{name}.toml")))
    return 0


def _cmd_model(args) -> int:
    from .robot import write_model

    print(f"wrote {write_model(args.out) if args.out else write_model()}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="apf-mj",
        description="Artificial-potential-field path planning of a UR5 in MuJoCo.",
    )
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("scene", help="compose a scenario's scene, print a summary, write MJCF")
    s.add_argument("scenario", help="scenario file (or the name of one in scenarios/)")
    s.add_argument("--xml", metavar="OUT.xml", help="write the composed scene as MJCF")
    s.set_defaults(func=_cmd_scene)

    s = sub.add_parser("check", help="validate scenario files")
    s.add_argument("scenarios", nargs="+")
    s.set_defaults(func=_cmd_check)

    s = sub.add_parser("demo", help="the main job: the paper's two scenarios")
    s.set_defaults(func=_cmd_demo)

    s = sub.add_parser("model", help="rewrite models/ur5.xml from the DH table")
    s.add_argument("--out", help="write somewhere else")
    s.set_defaults(func=_cmd_model)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ApfMjError as exc:
        print(f"apf-mj: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
