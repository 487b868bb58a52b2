"""Collision capsules fitted to real robots' collision geometry (apf_mj.robots.capsule_fit).

1. The Kinova Jaco's collision meshes (dm_control's ``third_party/kinova``, arm and hand), the
   vertices as MuJoCo holds them: vertices, capsules, excess volume over the convex hull [%],
   each vertex enclosed, fit time [ms] (the best of ``--repeat``).
2. The Franka Panda's collision primitives (example-robot-data's ``panda_collision.urdf``, when
   that package is installed): per primitive the capsule, its excess over the primitive's own
   volume [%] and the fit time; cylinders also with ``tight=True``. Mesh collisions are listed
   as skipped (.dae files).

    .venv/bin/python benchmarks/capsule_fit.py [--max-pieces 3] [--split-gain 0.25] [--repeat 3]
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import sysconfig
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable
from functools import partial
from pathlib import Path

import mujoco
import numpy as np

from apf_mj.robots.capsule_fit import Fit, enclosed, fit_points, fit_primitive

PANDA_URDF = (
    "cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda_collision.urdf"
)


def _timed(fit: Callable[[], Fit], repeat: int) -> tuple[Fit, float]:
    """The fit and its best time [ms] over ``repeat`` runs."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fit()
        best = min(best, time.perf_counter() - t0)
    return result, 1e3 * best


def _percent(excess: float) -> str:
    return f"{100 * excess:.1f}" if math.isfinite(excess) else "inf"


def jaco(args: argparse.Namespace) -> None:
    spec = importlib.util.find_spec("dm_control")
    if spec is None or spec.origin is None:
        print("1. Jaco: dm_control is not installed\n")
        return
    kinova = Path(spec.origin).parent / "third_party" / "kinova"
    print("1. Kinova Jaco collision meshes (MuJoCo's vertices)")
    print(
        "| mesh | vertices | capsules | radii [mm] | lengths [mm] | excess [%] | enclosed "
        "| fit [ms] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    total = 0.0
    for xml in ("jaco_arm.xml", "jaco_hand.xml"):
        model = mujoco.MjModel.from_xml_path(str(kinova / xml))
        for i in range(model.nmesh):
            a, n = int(model.mesh_vertadr[i]), int(model.mesh_vertnum[i])
            v = np.asarray(model.mesh_vert[a : a + n], dtype=float)
            options = {"max_pieces": args.max_pieces, "split_gain": args.split_gain}
            fit, ms = _timed(partial(fit_points, v, margin=args.margin, **options), args.repeat)
            total += ms
            radii = ", ".join(f"{1e3 * c.radius:.1f}" for c in fit.capsules)
            lengths = ", ".join(f"{1e3 * c.length:.1f}" for c in fit.capsules)
            print(
                f"| {model.mesh(i).name} | {n} | {fit.pieces} | {radii} | {lengths} "
                f"| {_percent(fit.excess)} | {enclosed(v, fit)} | {ms:.0f} |"
            )
    print(f"\ntotal fit time {total:.0f} ms\n")


def _rpy_quat(rpy: list[float]) -> np.ndarray:
    """URDF's roll-pitch-yaw (fixed x, y, z; R = Rz Ry Rx) as MuJoCo's (w, x, y, z) quat."""
    (cr, sr), (cp, sp), (cy, sy) = ((math.cos(x / 2), math.sin(x / 2)) for x in rpy)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def _urdf_collisions(path: Path) -> list[tuple[str, str, np.ndarray, np.ndarray, np.ndarray]]:
    """(link, shape, MuJoCo size, pos, quat) per collision element; shape "mesh" for a mesh."""
    out = []
    for link in ET.parse(path).getroot().iter("link"):
        for col in link.iter("collision"):
            origin = col.find("origin")
            xyz = [0.0, 0.0, 0.0] if origin is None else origin.get("xyz", "0 0 0").split()
            rpy = [0.0, 0.0, 0.0] if origin is None else origin.get("rpy", "0 0 0").split()
            pos, quat = np.array(xyz, dtype=float), _rpy_quat([float(x) for x in rpy])
            geom = col.find("geometry")
            shape = geom[0] if geom is not None and len(geom) else None
            if shape is None:
                continue
            if shape.tag == "cylinder":
                size = np.array([float(shape.get("radius", 0)), float(shape.get("length", 0)) / 2])
            elif shape.tag == "sphere":
                size = np.array([float(shape.get("radius", 0))])
            elif shape.tag == "box":
                size = np.array(shape.get("size", "0 0 0").split(), dtype=float) / 2
            else:
                size = np.zeros(0)
            out.append((link.get("name", "?"), shape.tag, size, pos, quat))
    return out


def panda(args: argparse.Namespace) -> None:
    path = Path(sysconfig.get_paths()["purelib"]) / PANDA_URDF
    if not path.exists():
        print("2. Panda: example-robot-data is not installed")
        return
    print("2. Franka Panda collision primitives (panda_collision.urdf)")
    print(
        "| link | shape | MuJoCo size [mm] | capsules | radius [mm] | length [mm] | excess [%] "
        "| fit [ms] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    skipped = 0
    excesses: dict[str, list[float]] = {}
    for link, shape, size, pos, quat in _urdf_collisions(path):
        if shape not in ("sphere", "cylinder", "box", "capsule"):
            skipped += 1
            continue
        for tight in (False, True) if shape == "cylinder" else (False,):
            fit, ms = _timed(
                partial(fit_primitive, shape, size, pos, quat, margin=args.margin, tight=tight),
                args.repeat,
            )
            (c,) = fit.capsules
            label = f"{shape} (tight)" if tight else shape
            excesses.setdefault(label, []).append(fit.excess)
            dims = " x ".join(f"{1e3 * x:.0f}" for x in size)
            print(
                f"| {link} | {label} | {dims} | {fit.pieces} | {1e3 * c.radius:.1f} "
                f"| {1e3 * c.length:.1f} | {_percent(fit.excess)} | {ms:.2f} |"
            )
    print()
    for label, xs in excesses.items():
        print(f"{label}: {len(xs)} primitives, excess median {_percent(float(np.median(xs)))} %")
    print(f"mesh collisions skipped: {skipped}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--max-pieces", type=int, default=3, help="most capsules per mesh")
    parser.add_argument("--split-gain", type=float, default=0.25, help="a chain's least saving")
    parser.add_argument("--margin", type=float, default=0.0, help="[m] added to every radius")
    parser.add_argument("--repeat", type=int, default=3, help="fits per shape (best time)")
    args = parser.parse_args()
    jaco(args)
    panda(args)


if __name__ == "__main__":
    main()
