"""A robot description: everything apf-mj knows about one arm, in one frozen object.

A :class:`Robot` holds the arm's modified-DH table (its kinematics, exactly), its names, joint
ranges and speed limits, its collision capsules, masses, servo gains and, optionally, a
closed-form inverse kinematics. :mod:`apf_mj.robots.mjcf` writes its MJCF from it; the kinematics,
clearance, planners, scenes and scenarios take their data from it. Every per-joint tuple has
:attr:`Robot.njoints` entries (links and joints are numbered 1..n, as the DH frames are).

Adding an arm is one module in :mod:`apf_mj.robots` that builds a :class:`Robot`, and one line in
the registry :data:`apf_mj.robots.ROBOTS` (:ref:`robots`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .chain import Chain
from .dh import DHTable

__all__ = [
    "MODELS_DIR",
    "TOOL_SIZE",
    "Capsule",
    "Inertial",
    "LinkGeom",
    "Robot",
    "Tool",
    "ToolIK",
]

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


#: The shapes a :class:`LinkGeom` may have (MuJoCo's geom types of the same names).
GEOM_SHAPES = ("box", "sphere", "cylinder", "capsule", "mesh")


@dataclass(frozen=True)
class LinkGeom:
    """One geom of a robot loaded from a file (:mod:`apf_mj.robots.files`): a collision or
    visual shape on link ``link`` (0: the base, 1..n: joint frames), in that link's frame.

    ``size`` follows MuJoCo's convention: box half-sizes (3), sphere (radius,), cylinder and
    capsule (radius, half length) along the geom's z; a mesh's is (). ``mesh`` is the absolute
    path of an STL or OBJ file, scaled by ``scale``; ``rgba`` only colours visuals. ``body`` is
    the file's own link (or body) the geom belongs to: several of them may ride on one joint
    frame (a hand fixed to the last link), and the self-collision matrix
    (:attr:`Robot.disabled_links`) is the file's, link by link.
    """

    link: int
    shape: str
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    size: tuple[float, ...] = ()
    mesh: str | None = None
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    name: str = ""
    rgba: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)
    body: str = ""

    def __post_init__(self):
        if self.shape not in GEOM_SHAPES:
            raise ValueError(f"geom {self.name!r}: shape {self.shape!r} not one of {GEOM_SHAPES}")
        if (self.shape == "mesh") != (self.mesh is not None):
            raise ValueError(f"geom {self.name!r}: a mesh file exactly when the shape is a mesh")


@dataclass(frozen=True)
class Inertial:
    """A link's mass [kg], centre of mass [m] and principal inertia [kg m^2] (its axes: ``quat``,
    w x y z), in the link's frame, as a file gives them."""

    mass: float
    pos: tuple[float, float, float]
    diaginertia: tuple[float, float, float]
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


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
    """The inverse kinematics of an arm with a tool: TCP pose -> flange pose -> ``inner`` (which
    solves flange poses)."""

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
        dh: the modified-DH table; its row i is joint i + 1 (:mod:`apf_mj.robots.dh`), or None
            for an arm given by its :attr:`chain` only (one loaded from a file).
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
        chain: the joint transforms (:class:`~apf_mj.robots.chain.Chain`); None: those of
            :attr:`dh` (filled in, so ``robot.chain`` is always set).
        flange: the flange frame in joint frame n, a 3x4 transform (12 floats, row-major), or
            None: frame n itself (every DH arm). A file's tip link or site gives it.
        collision_geoms: the file's own collision geometry, which MuJoCo's verdict uses (the
            capsules are then the planner's approximation of it); empty: the capsules are the
            collision geometry too (the built-in arms).
        visual_geoms: the file's visual geometry (empty: the family style of
            :mod:`apf_mj.robots.visuals`).
        inertials: per link 1..n from the file, or None (a cylinder on the longest capsule).
        disabled_pairs: link pairs (0: the base, 1..n) never checked for self-collision (an
            SRDF's ``disable_collisions``, or sampled): for the capsules and the file's geoms.
        disabled_links: pairs of the file's own links (:attr:`LinkGeom.body`) whose geoms are
            never checked against each other: an SRDF's ``disable_collisions``, or the pairs
            :mod:`apf_mj.robots.collision_matrix` samples as MoveIt's Setup Assistant does.
        source: where the description came from (a file path), for summaries; "" built in.
        capsule_excess: per capsule, its fitted excess volume over the geometry it encloses
            (capsule volume / enclosed volume - 1), or () when the capsules were not fitted.
        notes: what the loader changed or left out of the file (a DAE visual drawn as a plain
            shape, an ignored element), one line each, for the scene summary.
    """

    name: str
    dh: DHTable | None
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
    chain: Chain | None = None
    flange: tuple[float, ...] | None = None
    collision_geoms: tuple[LinkGeom, ...] = ()
    visual_geoms: tuple[LinkGeom, ...] = ()
    inertials: tuple[Inertial, ...] | None = None
    disabled_pairs: tuple[tuple[int, int], ...] = ()
    disabled_links: tuple[tuple[str, str], ...] = ()
    source: str = ""
    capsule_excess: tuple[float, ...] = ()
    notes: tuple[str, ...] = ()

    # complexity 16: one check per field of the description, each with its own message
    def __post_init__(self):
        if self.chain is None:
            if self.dh is None:
                raise ValueError(f"robot {self.name!r}: give a DH table or a chain")
            object.__setattr__(self, "chain", Chain.from_dh(self.dh))
        n = self.njoints
        if self.flange is not None and len(self.flange) != 12:
            raise ValueError(f"robot {self.name!r}: flange must be 12 floats (a 3x4 transform)")
        if self.inertials is not None and len(self.inertials) != n:
            raise ValueError(f"robot {self.name!r}: inertials has {len(self.inertials)} entries")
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
                    f"its chain {n} joints"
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
        f = self.flange_matrix
        p0 = tuple(float(x) for x in f[:3, 3])
        p1 = tuple(float(x) for x in f[:3, 3] + tool.length * f[:3, 2])
        cap = Capsule("tool", self.njoints, p0, p1, tool.radius)  # type: ignore[arg-type]
        return replace(
            self,
            capsules=self.capsules + (cap,),
            ik=None if self.ik is None else ToolIK(self.ik, tool),
            tool=tool,
        )

    @property
    def flange_matrix(self) -> np.ndarray:
        """^nT_flange: the flange frame in joint frame n, 4x4 (the identity for a DH arm)."""
        t = np.eye(4)
        if self.flange is not None:
            t[:3, :] = np.asarray(self.flange, dtype=float).reshape(3, 4)
        return t

    @property
    def tcp_matrix(self) -> np.ndarray:
        """^nT_tcp: the tool centre point in joint frame n, 4x4: the flange's placement times
        the tool's transform (the flange itself without a tool)."""
        t = self.flange_matrix
        return t if self.tool is None else t @ self.tool.matrix()

    @property
    def tcp_offset(self) -> tuple[float, float, float]:
        """The tool centre point in the flange frame [m]: (0, 0, tool length), or the origin."""
        return (0.0, 0.0, 0.0) if self.tool is None else (0.0, 0.0, float(self.tool.length))

    def flange_pose(self, q) -> np.ndarray:
        """^0T_flange at joint angles q [rad]: Eq. (1)'s ^0T_n times the flange's placement."""
        assert self.chain is not None
        t = self.chain.flange(q)
        return t if self.flange is None else t @ self.flange_matrix

    def tcp_pose(self, q) -> np.ndarray:
        """^0T_tcp at joint angles q [rad]: the flange pose times the tool's transform."""
        t = self.flange_pose(q)
        return t if self.tool is None else t @ self.tool.matrix()

    @property
    def self_collision_pairs(self) -> tuple[tuple[int, int], ...]:
        """Index pairs (i < j) into :attr:`capsules` that may collide with each other: on links
        at least :data:`SELF_COLLISION_LINK_GAP` apart, less :attr:`self_collision_exclude` and
        the capsules of :attr:`disabled_pairs`' links."""
        caps = self.capsules
        excluded = {frozenset(p) for p in self.self_collision_exclude}
        disabled = {frozenset(p) for p in self.disabled_pairs}
        return tuple(
            (i, j)
            for i in range(len(caps))
            for j in range(i + 1, len(caps))
            if abs(caps[i].link - caps[j].link) >= SELF_COLLISION_LINK_GAP
            and frozenset((caps[i].name, caps[j].name)) not in excluded
            and frozenset((caps[i].link, caps[j].link)) not in disabled
        )

    @property
    def njoints(self) -> int:
        """The number of joints (and links, and joint frames)."""
        assert self.chain is not None
        return self.chain.njoints

    @property
    def model_path(self) -> Path:
        """The generated MJCF file, ``models/<name>.xml``."""
        return MODELS_DIR / f"{self.name}.xml"
