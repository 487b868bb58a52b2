"""A robot description: everything apf-mj knows about one arm, in one frozen object.

A :class:`Robot` holds the arm's modified-DH table (its kinematics, exactly), its names, joint
ranges and speed limits, its collision capsules, masses, servo gains and, optionally, a
closed-form inverse kinematics. :mod:`apf_mj.robot` writes its MJCF from it; the kinematics,
clearance, planners, scenes and scenarios take their data from it. Every per-joint tuple has
:attr:`Robot.njoints` entries (links and joints are numbered 1..n, as the DH frames are).

Adding an arm is one module in :mod:`apf_mj.robots` that builds a :class:`Robot`, and one line in
the registry :data:`apf_mj.robots.ROBOTS` (README, "Robots").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..dh import DHTable

__all__ = ["MODELS_DIR", "Capsule", "Robot"]

#: Folder of the generated MJCF files, ``models/<name>.xml``.
MODELS_DIR = Path(__file__).resolve().parents[2] / "models"


@dataclass(frozen=True)
class Capsule:
    """A collision capsule on link ``link`` (1..n), from p0 to p1 [m] in that link's DH frame."""

    name: str
    link: int
    p0: tuple[float, float, float]
    p1: tuple[float, float, float]
    radius: float  # [m]


@dataclass(frozen=True)
class Robot:
    """One arm (see the module docstring). Units: m, rad, kg, s, N m.

    Attributes:
        name: registry name, also the model's name and file (``models/<name>.xml``).
        dh: the modified-DH table; its row i is joint i + 1 (:mod:`apf_mj.dh`).
        joint_names: hinge joint (and actuator) names, joints 1..n.
        link_names: body names of DH frames 1..n.
        joint_ranges: (low, high) [rad] per joint: the model's joint and servo ranges.
        velocity_limits: the manufacturer's joint speed limit [rad/s] per joint.
        capsules: the collision capsules (at least one per link), in a fixed order.
        masses: [kg] of links 1..n.
        base_mass: [kg] of the fixed base.
        kp: position-servo stiffness [N m / rad] per joint.
        kv: position-servo damping [N m s / rad] per joint.
        force_limits: servo torque limit [N m] per joint (gravity compensation included).
        armature: rotor inertia added to every joint [kg m^2].
        home_q: the ``home`` keyframe [rad].
        ik: ``ik(pose 4x4) -> array (k, n)`` of every joint solution of a flange pose (k may
            be 0), or None when the arm has no closed form.
        base_size: (radius, half height) [m] of the base's visual cylinder.
        base_inertia: (COM height [m], Ixx, Iyy, Izz [kg m^2]) of the base, or None: a solid
            cylinder of ``base_size``. The base is welded to the world, so this only rounds.
    """

    name: str
    dh: DHTable
    joint_names: tuple[str, ...]
    link_names: tuple[str, ...]
    joint_ranges: tuple[tuple[float, float], ...]
    velocity_limits: tuple[float, ...]
    capsules: tuple[Capsule, ...]
    masses: tuple[float, ...]
    base_mass: float
    kp: tuple[float, ...]
    kv: tuple[float, ...]
    force_limits: tuple[float, ...]
    armature: float
    home_q: tuple[float, ...]
    ik: Callable[[np.ndarray], np.ndarray] | None = None
    base_size: tuple[float, float] = (0.075, 0.043)
    base_inertia: tuple[float, float, float, float] | None = None

    def __post_init__(self):
        n = self.dh.njoints
        for key in (
            "joint_names",
            "link_names",
            "joint_ranges",
            "velocity_limits",
            "masses",
            "kp",
            "kv",
            "force_limits",
            "home_q",
        ):
            if len(getattr(self, key)) != n:
                raise ValueError(
                    f"robot {self.name!r}: {key} has {len(getattr(self, key))} entries, "
                    f"its DH table {n} joints"
                )
        for i, (lo, hi) in enumerate(self.joint_ranges):
            if not lo < hi:
                raise ValueError(f"robot {self.name!r}: joint {i + 1} range ({lo}, {hi}) is empty")
            if not lo <= self.home_q[i] <= hi:
                raise ValueError(f"robot {self.name!r}: home_q[{i}] is outside its joint range")
        names = [c.name for c in self.capsules]
        if len(set(names)) != len(names):
            raise ValueError(f"robot {self.name!r}: capsule names must be unique")
        for c in self.capsules:
            if not 1 <= c.link <= n:
                raise ValueError(f"robot {self.name!r}: capsule {c.name!r} on link {c.link}")
            if not c.radius > 0:
                raise ValueError(f"robot {self.name!r}: capsule {c.name!r} radius must be > 0")
        missing = sorted(set(range(1, n + 1)) - {c.link for c in self.capsules})
        if missing:
            raise ValueError(f"robot {self.name!r}: links {missing} have no capsule")

    @property
    def njoints(self) -> int:
        """The number of joints (and links, and DH frames)."""
        return self.dh.njoints

    @property
    def model_path(self) -> Path:
        """The generated MJCF file, ``models/<name>.xml``."""
        return MODELS_DIR / f"{self.name}.xml"
