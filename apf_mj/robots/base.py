"""A robot description: everything apf-mj knows about one arm, in one frozen object.

A :class:`Robot` holds the arm's modified-DH table (its kinematics, exactly), its names, joint
ranges and speed limits, its collision capsules, masses, servo gains and, optionally, a
closed-form inverse kinematics. :mod:`apf_mj.robots.mjcf` writes its MJCF from it; the kinematics,
clearance, planners, scenes and scenarios take their data from it. Every per-joint tuple has
:attr:`Robot.njoints` entries (links and joints are numbered 1..n, as the DH frames are).

Adding an arm is one module in :mod:`apf_mj.robots` that builds a :class:`Robot`, and one line in
the registry :data:`apf_mj.robots.ROBOTS` (README, "Robots").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .dh import DHTable

__all__ = ["MODELS_DIR", "TOOL_SIZE", "Capsule", "Robot", "Tool", "ToolIK"]

#: Folder of the generated MJCF files, ``models/<name>.xml``: a checkout's models/, or the
#: installed package's copy (:mod:`apf_mj.resources`; ``apf-mj model`` writes elsewhere there).
from ..resources import MODELS_DIR


@dataclass(frozen=True)
class Capsule:
    """A collision capsule on link ``link`` (1..n), from p0 to p1 [m] in that link's DH frame."""

    name: str
    link: int
    p0: tuple[float, float, float]
    p1: tuple[float, float, float]
    radius: float  # [m]


#: [m] the bounds of a tool's length and radius. Below 0.1 mm (the obstacles' MIN_SIZE too)
#: MuJoCo cannot compile the capsule: a length of 1e-7 m is "fromto points too close", a radius
#: of 1e-7 m gives the flange link an inertia without positive eigenvalues; 0.1 mm compiles.
TOOL_SIZE = (1e-4, 2.0)


@dataclass(frozen=True)
class Tool:
    """A tool fixed to the flange: a capsule along the flange frame's z axis from the flange
    (0, 0, 0) to its tip (0, 0, ``length``), which is the tool centre point (TCP).

    With a tool mounted the goal (and every pose a scenario gives: start poses, ``goal.q``'s
    pose) applies to the TCP, and the capsule is one more link-n capsule: a critical-point
    candidate, in the clearance, in MuJoCo's contacts and in the videos.
    """

    length: float  # [m], along the flange's z axis
    radius: float  # [m]

    def __post_init__(self):
        for key in ("length", "radius"):
            v = getattr(self, key)
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, float))
                or not TOOL_SIZE[0] <= v <= TOOL_SIZE[1]
            ):
                raise ValueError(
                    f"tool.{key}: expected a number in [{TOOL_SIZE[0]:g}, {TOOL_SIZE[1]:g}] [m], "
                    f"got {v!r}"
                )

    def matrix(self) -> np.ndarray:
        """^nT_tcp: the TCP in the flange frame, a 4x4 transform (a translation along z)."""
        t = np.eye(4)
        t[2, 3] = self.length
        return t


class ToolIK:
    """The inverse kinematics of an arm with a tool: TCP pose -> flange pose -> ``inner``."""

    def __init__(self, inner: Callable[[np.ndarray], np.ndarray], tool: Tool):
        self.inner = inner
        self.tool = tool
        self._inverse = np.linalg.inv(tool.matrix())

    def __call__(self, pose: np.ndarray) -> np.ndarray:
        return self.inner(np.asarray(pose, dtype=float) @ self._inverse)

    def __repr__(self) -> str:
        return f"ToolIK({self.inner!r}, {self.tool})"

    def __eq__(self, other) -> bool:
        return isinstance(other, ToolIK) and (self.inner, self.tool) == (other.inner, other.tool)

    def __hash__(self) -> int:
        return hash((ToolIK, self.inner, self.tool))


#: Pairs of capsules whose links are this many DH frames apart, or more, may collide with each
#: other (the self-collision pairs); nearer ones are one rigid neighbourhood.
SELF_COLLISION_LINK_GAP = 2


@dataclass(frozen=True)
class Robot:
    """One arm (see the module docstring). Units: m, rad, kg, s, N m.

    Attributes:
        name: registry name, also the model's name and file (``models/<name>.xml``).
        dh: the modified-DH table; its row i is joint i + 1 (:mod:`apf_mj.robots.dh`).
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
        self_collision_exclude: capsule-name pairs on links at least
            :data:`SELF_COLLISION_LINK_GAP` apart that are nevertheless *not* self-collision
            pairs: neighbours by construction that can never touch but always lie within a
            few centimetres (their repulsion would act in every pose).
        tool: the tool on the flange, or None (a bare flange). Set it with :meth:`with_tool`.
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
    self_collision_exclude: tuple[tuple[str, str], ...] = ()
    tool: Tool | None = None

    # complexity 13: one check per field of the description, each with its own message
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
        for pair in self.self_collision_exclude:
            if not set(pair) <= set(names):
                raise ValueError(
                    f"robot {self.name!r}: self_collision_exclude {pair} names no capsule"
                )

    def with_tool(self, tool: Tool | None) -> Robot:
        """This arm with ``tool`` on its flange (None: this arm as it is): one more capsule,
        ``"tool"`` on link n, and an IK of TCP poses (:class:`ToolIK`)."""
        if tool is None:
            return self
        if self.tool is not None:
            raise ValueError(f"robot {self.name!r} already carries a tool")
        cap = Capsule("tool", self.njoints, (0.0, 0.0, 0.0), (0.0, 0.0, tool.length), tool.radius)
        return replace(
            self,
            capsules=self.capsules + (cap,),
            ik=None if self.ik is None else ToolIK(self.ik, tool),
            tool=tool,
        )

    @property
    def tcp_offset(self) -> tuple[float, float, float]:
        """The tool centre point in the flange frame [m]: (0, 0, tool length), or the origin."""
        return (0.0, 0.0, 0.0) if self.tool is None else (0.0, 0.0, float(self.tool.length))

    def tcp_pose(self, q) -> np.ndarray:
        """^0T_tcp at joint angles q [rad]: Eq. (1)'s flange pose times the tool's transform."""
        from .dh import fk_flange

        t = fk_flange(q, self.dh)
        return t if self.tool is None else t @ self.tool.matrix()

    @property
    def self_collision_pairs(self) -> tuple[tuple[int, int], ...]:
        """Index pairs (i < j) into :attr:`capsules` that may collide with each other: on links
        at least :data:`SELF_COLLISION_LINK_GAP` apart, less :attr:`self_collision_exclude`."""
        caps = self.capsules
        excluded = {frozenset(p) for p in self.self_collision_exclude}
        return tuple(
            (i, j)
            for i in range(len(caps))
            for j in range(i + 1, len(caps))
            if abs(caps[i].link - caps[j].link) >= SELF_COLLISION_LINK_GAP
            and frozenset((caps[i].name, caps[j].name)) not in excluded
        )

    @property
    def njoints(self) -> int:
        """The number of joints (and links, and DH frames)."""
        return self.dh.njoints

    @property
    def model_path(self) -> Path:
        """The generated MJCF file, ``models/<name>.xml``."""
        return MODELS_DIR / f"{self.name}.xml"
