"""What the Universal Robots arms share: joint names, ranges, the capsule layout, the IK.

The UR3, UR5 and UR10 have the same kinematic structure (modified DH a = (0, 0, a2, a3, 0, 0),
alpha = (0, pi/2, 0, 0, pi/2, -pi/2), d = (d1, 0, 0, d4, d5, d6)) and the same link layout; only
the lengths, radii, masses and gains differ. :func:`ur_robot` builds a :class:`Robot` from those.

Capsule layout (the paper's "poly-articulated cylinders"): the real arms' upper arm lies
``shoulder_offset`` along joint 2's axis from the base axis, the forearm ``elbow_offset`` back
along joint 3's axis, and the wrist 1 housing the rest of d4 further out, so the thick links sit
where the real ones do while the kinematics stays exactly the DH table's
(``shoulder_offset - elbow_offset + wrist = d4``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import Capsule, Robot
from .dh import DHTable
from .ik_ur import URInverseKinematics

__all__ = [
    "UR_JOINT_NAMES",
    "UR_LINK_NAMES",
    "UR_JOINT_RANGES",
    "URRadii",
    "ur_capsules",
    "ur_robot",
]

UR_JOINT_NAMES = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
UR_LINK_NAMES = (
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)
# +-2 pi on every joint, the elbow +-pi (as the paper's UR5 model).
_RANGES = ((-2 * np.pi, 2 * np.pi),) * 2 + ((-np.pi, np.pi),) + ((-2 * np.pi, 2 * np.pi),) * 3
UR_JOINT_RANGES: tuple[tuple[float, float], ...] = tuple(
    (float(lo), float(hi)) for lo, hi in _RANGES
)
# UR's upright "home": arm straight up, wrist folded. Clear of the floor.
UR_HOME_Q = (0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0)
_ARMATURE = 0.1  # [kg m^2]
#: Capsules on links two apart that cannot touch but always lie within a few centimetres: the
#: forearm and the wrist 2 housing (which sits on the forearm's line at every q), and the wrist 1
#: and wrist 3 housings (d5 apart along joint 5's axis). On the UR5 their clearance stays in
#: 1.6-1.7 cm and 1.3-3.0 cm over 3000 random configurations; as self-collision pairs they would
#: be repelled in every pose (docs/planner.md, "Self-collision").
UR_SELF_COLLISION_EXCLUDE = (("forearm", "wrist_2_housing"), ("wrist_1", "wrist_3"))


@dataclass(frozen=True)
class URRadii:
    """Capsule radii [m] of a UR arm, from its collision description."""

    shoulder: float
    upper_arm: float
    elbow: float  # the elbow housing on joint 3's axis
    forearm: float
    wrist_1: float
    wrist_2: float  # the wrist 2 housing and the link on to the flange
    flange: float


def ur_capsules(
    t: DHTable, shoulder_offset: float, elbow_offset: float, radii: URRadii, flange_length: float
) -> tuple[Capsule, ...]:
    """The eight capsules of a UR arm with DH table ``t`` (see the module docstring).

    Args:
        shoulder_offset: [m] of the upper arm along joint 2's axis from the base axis.
        elbow_offset: [m] of the forearm back along joint 3's axis from the upper arm.
        radii: the capsule radii.
        flange_length: [m] of the flange cylinder (wrist 3) along joint 6's axis.
    """
    a2, a3 = t.a[2], t.a[3]
    d4, d5, d6 = t.d[3], t.d[4], t.d[5]
    s = shoulder_offset
    f = shoulder_offset - elbow_offset  # the forearm's offset along the joint axes
    if not 0 < flange_length < d6:
        raise ValueError(f"flange length {flange_length} must be in (0, d6 = {d6})")
    return (
        # Frame 1: joint 2's axis is -y_1; the upper arm lies shoulder_offset along it.
        Capsule("shoulder", 1, (0, 0, 0), (0, -s, 0), radii.shoulder),
        Capsule("upper_arm", 2, (0, 0, s), (a2, 0, s), radii.upper_arm),
        # Elbow housing on joint 3's axis (z_3), from the upper arm's line to the forearm's.
        Capsule("elbow", 3, (0, 0, s), (0, 0, f), radii.elbow),
        Capsule("forearm", 3, (0, 0, f), (a3, 0, f), radii.forearm),
        # Wrist 1 housing on joint 4's axis, from the forearm's line up to frame 4 (d_4).
        Capsule("wrist_1", 4, (0, 0, f - d4), (0, 0, 0), radii.wrist_1),
        # Frame 4 -> frame 5 lies along joint 5's axis (z_5): d_5.
        Capsule("wrist_2_housing", 5, (0, 0, -d5), (0, 0, 0), radii.wrist_2),
        # Frame 5 -> frame 6 lies along joint 6's axis, +y_5: d_6, the flange cylinder at its end.
        Capsule("wrist_2", 5, (0, 0, 0), (0, d6 - flange_length, 0), radii.wrist_2),
        Capsule("wrist_3", 6, (0, 0, -flange_length), (0, 0, 0), radii.flange),
    )


def ur_robot(
    name: str,
    dh: DHTable,
    *,
    capsules: tuple[Capsule, ...],
    masses: tuple[float, ...],
    base_mass: float,
    kp: tuple[float, ...],
    kv: tuple[float, ...],
    force_limits: tuple[float, ...],
    velocity_limits: tuple[float, ...],
    base_size: tuple[float, float],
    base_inertia: tuple[float, float, float, float] | None = None,
) -> Robot:
    """A UR arm: the family's names, ranges, home pose, armature and closed-form IK."""
    return Robot(
        name=name,
        dh=dh,
        joint_names=UR_JOINT_NAMES,
        link_names=UR_LINK_NAMES,
        joint_ranges=UR_JOINT_RANGES,
        velocity_limits=tuple(float(v) for v in velocity_limits),
        capsules=capsules,
        masses=tuple(float(m) for m in masses),
        base_mass=float(base_mass),
        kp=tuple(float(x) for x in kp),
        kv=tuple(float(x) for x in kv),
        force_limits=tuple(float(x) for x in force_limits),
        armature=_ARMATURE,
        home_q=tuple(float(x) for x in UR_HOME_Q),
        ik=URInverseKinematics(dh, name=name),
        base_size=base_size,
        base_inertia=base_inertia,
        self_collision_exclude=UR_SELF_COLLISION_EXCLUDE,
    )
