"""The UR5 as an MJCF model, written from the paper's modified-DH table (Table 1).

Each DH frame R_i becomes a body that carries hinge joint i about its local z axis; the body's
fixed placement in its parent is RotX(alpha_{i-1}) TransX(a_{i-1}) TransZ(d_i), which is the matrix
printed before Eq. (1) at theta_i = 0. The flange site sits at the origin of frame 6, so the site
pose is ^0T_6 of Eq. (1).

Collision geometry (the paper's "poly-articulated cylinders"): capsules along each link, at the
real UR5's offsets along the joint axes (shoulder 0.13585, elbow -0.1197, wrist 0.093: their sum
is Table 1's d_4 = 0.10915), so thick links keep their true place and the kinematics stays exactly
Table 1's. Radii, masses, joint ranges and servo gains are the public UR5 data in REFERENCE.md.

Run ``python -m apf_mj.robot`` to rewrite ``models/ur5.xml``; a test keeps that file in sync.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from .dh import UR5_DH, DHTable

__all__ = [
    "JOINT_NAMES",
    "JOINT_RANGES",
    "LINK_NAMES",
    "HOME_Q",
    "UR5_CAPSULES",
    "Capsule",
    "ur5_spec",
    "write_model",
    "MODEL_PATH",
]

JOINT_NAMES = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
LINK_NAMES = (
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)
# UR's upright "home": arm straight up, wrist folded. Clear of the floor.
HOME_Q = (0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0)

MODEL_PATH = Path(__file__).resolve().parents[1] / "models" / "ur5.xml"

# Public UR5 data (REFERENCE.md).
_MASSES = (3.7, 8.393, 2.33, 1.219, 1.219, 0.1879)  # [kg], links 1..6
_BASE_MASS = 4.0
_RANGES = ((-2 * np.pi, 2 * np.pi),) * 2 + ((-np.pi, np.pi),) + ((-2 * np.pi, 2 * np.pi),) * 3
#: (low, high) [rad] of each joint, in JOINT_NAMES order: the model's joint and servo ranges.
JOINT_RANGES: tuple[tuple[float, float], ...] = tuple((float(lo), float(hi)) for lo, hi in _RANGES)
_KP = (11000.0, 11000.0, 3500.0, 560.0, 560.0, 560.0)  # [N m / rad]
_KV = (840.0, 840.0, 110.0, 17.0, 17.0, 17.0)  # [N m s / rad]
_FORCE = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)  # [N m]
_ARMATURE = 0.1  # [kg m^2]

# Offsets of the real links along the joint axes [m] (see module docstring).
_SHOULDER_OFFSET = 0.13585
_FOREARM_OFFSET = _SHOULDER_OFFSET - 0.1197  # 0.01625


@dataclass(frozen=True)
class Capsule:
    """A collision capsule on link ``link`` (1..6), from p0 to p1 [m] in that link's DH frame."""

    name: str
    link: int
    p0: tuple[float, float, float]
    p1: tuple[float, float, float]
    radius: float  # [m]


def _capsules(t: DHTable) -> tuple[Capsule, ...]:
    a2, a3 = t.a[2], t.a[3]
    d4, d5, d6 = t.d[3], t.d[4], t.d[5]
    wrist3_len = 0.0223  # flange cylinder length [m]
    return (
        # Frame 1: joint 2's axis is -y_1; the upper arm lies 0.13585 along it.
        Capsule("shoulder", 1, (0, 0, 0), (0, -_SHOULDER_OFFSET, 0), 0.0595),
        Capsule("upper_arm", 2, (0, 0, _SHOULDER_OFFSET), (a2, 0, _SHOULDER_OFFSET), 0.050),
        # Elbow housing on joint 3's axis (z_3), from the upper arm's line to the forearm's.
        Capsule("elbow", 3, (0, 0, _SHOULDER_OFFSET), (0, 0, _FOREARM_OFFSET), 0.0595),
        Capsule("forearm", 3, (0, 0, _FOREARM_OFFSET), (a3, 0, _FOREARM_OFFSET), 0.0375),
        # Wrist 1 housing on joint 4's axis, from the forearm's line up to frame 4 (d_4).
        Capsule("wrist_1", 4, (0, 0, _FOREARM_OFFSET - d4), (0, 0, 0), 0.0389),
        # Frame 4 -> frame 5 lies along joint 5's axis (z_5): d_5.
        Capsule("wrist_2_housing", 5, (0, 0, -d5), (0, 0, 0), 0.039),
        # Frame 5 -> frame 6 lies along joint 6's axis, +y_5: d_6, the flange cylinder at its end.
        Capsule("wrist_2", 5, (0, 0, 0), (0, d6 - wrist3_len, 0), 0.039),
        Capsule("wrist_3", 6, (0, 0, -wrist3_len), (0, 0, 0), 0.043),
    )


UR5_CAPSULES = _capsules(UR5_DH)


def _rotx_quat(alpha: float) -> list[float]:
    return [float(np.cos(alpha / 2)), float(np.sin(alpha / 2)), 0.0, 0.0]


def _cylinder_inertia(mass: float, p0, p1, radius: float) -> tuple[list[float], list[float]]:
    """COM and full inertia (xx, yy, zz, xy, xz, yz) of a solid cylinder from p0 to p1 [m]."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    u = axis / length
    i_ax = 0.5 * mass * radius**2
    i_perp = mass * (3 * radius**2 + length**2) / 12.0
    inertia = i_ax * np.outer(u, u) + i_perp * (np.eye(3) - np.outer(u, u))
    full = [
        inertia[0, 0],
        inertia[1, 1],
        inertia[2, 2],
        inertia[0, 1],
        inertia[0, 2],
        inertia[1, 2],
    ]
    return ((p0 + p1) / 2).tolist(), [float(x) for x in full]


def ur5_spec(table: DHTable = UR5_DH) -> mujoco.MjSpec:
    """A fresh MjSpec of the UR5 (no floor, no obstacles): bodies, joints, capsules, actuators."""
    if table.njoints != 6:
        raise ValueError(f"the UR5 model needs a 6-joint DH table, got {table.njoints} joints")
    spec = mujoco.MjSpec()
    spec.modelname = "ur5"
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.option.timestep = 0.002
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST

    main = spec.default
    main.joint.armature = _ARMATURE
    main.geom.contype = 0
    main.geom.conaffinity = 0
    visual = spec.add_default("visual", main)
    visual.geom.group = 2
    visual.geom.contype = 0
    visual.geom.conaffinity = 0
    visual.geom.density = 0.0
    collision = spec.add_default("collision", main)
    collision.geom.group = 3
    # Robot contype 1 / conaffinity 2, obstacles 2 / 1: robot-vs-obstacle pairs only.
    collision.geom.contype = 1
    collision.geom.conaffinity = 2
    collision.geom.rgba = [0.8, 0.3, 0.3, 0.5]

    body = spec.worldbody.add_body(name="base", pos=[0, 0, 0])
    body.mass = _BASE_MASS
    body.ipos = [0, 0, 0.04]
    body.fullinertia = [0.0072, 0.0072, 0.0113, 0, 0, 0]
    body.add_geom(
        name="base_visual",
        default=visual,
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.075, 0.043, 0],
        pos=[0, 0, 0.043],
        rgba=[0.2, 0.2, 0.25, 1],
    )

    link_colors = ([0.25, 0.45, 0.75, 1], [0.75, 0.78, 0.82, 1])
    for i in range(6):
        a, alpha, d = table.a[i], table.alpha[i], table.d[i]
        pos = [a, -d * np.sin(alpha), d * np.cos(alpha)]  # column 4 of the matrix before Eq. (1)
        body = body.add_body(
            name=LINK_NAMES[i], pos=[float(x) for x in pos], quat=_rotx_quat(alpha)
        )
        lo, hi = _RANGES[i]
        body.add_joint(
            name=JOINT_NAMES[i],
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0, 0, 1],
            range=[lo, hi],
            actgravcomp=1,
        )
        caps = [c for c in UR5_CAPSULES if c.link == i + 1]
        main_cap = max(caps, key=lambda c: np.linalg.norm(np.subtract(c.p1, c.p0)))
        body.ipos, body.fullinertia = _cylinder_inertia(
            _MASSES[i], main_cap.p0, main_cap.p1, main_cap.radius
        )
        body.mass = _MASSES[i]
        # The UR controller compensates gravity; so do we, through the actuators (so the force
        # limits still hold): steady tracking error ~1e-5 rad instead of 4e-3 rad.
        body.gravcomp = 1.0
        for k, c in enumerate(caps):
            fromto = [float(x) for x in (*c.p0, *c.p1)]
            body.add_geom(
                name=c.name,
                default=collision,
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=fromto,
                size=[c.radius, 0, 0],
            )
            body.add_geom(
                name=f"{c.name}_visual",
                default=visual,
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=fromto,
                size=[c.radius, 0, 0],
                rgba=link_colors[k % 2 if len(caps) > 1 else 1],
            )
    body.add_site(name="flange", pos=[0, 0, 0], size=[0.01, 0, 0], rgba=[1, 0.6, 0, 1])

    for i, name in enumerate(JOINT_NAMES):
        act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=_KP[i], kv=_KV[i])
        act.ctrlrange = list(_RANGES[i])
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-_FORCE[i], _FORCE[i]]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE

    spec.add_key(name="home", qpos=list(HOME_Q), ctrl=list(HOME_Q))
    return spec


def write_model(path: str | Path = MODEL_PATH) -> Path:
    """Write the UR5 MJCF to ``path`` (``models/ur5.xml`` by default) and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(model_xml())
    return path


def model_xml() -> str:
    """The MJCF text of :func:`ur5_spec`, with a header saying where it comes from."""
    xml = ur5_spec().to_xml()
    header = (
        "<!-- Generated by `python -m apf_mj.robot` from the paper's Table 1. Do not edit. -->\n"
    )
    return header + xml


if __name__ == "__main__":
    print(write_model())
