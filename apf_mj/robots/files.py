"""Robots from their own files: the serial chain of a URDF or an MJCF between two named links.

A scenario's ``robot = { urdf = "FILE", base_link = "...", tip_link = "..." }`` (or ``mjcf``,
``base_body``, ``tip_body`` / ``tip_site``) is a :class:`RobotSource`; :func:`load_robot` reads
it, once per process, into a :class:`~apf_mj.robots.Robot` like the built-in ones. The readers
(:mod:`apf_mj.robots.urdf`, :mod:`apf_mj.robots.mjcf_file`) each give a :class:`ChainFile`: the
joint frames at q = 0, the limits and the geometry, link by link. This module turns it into a
Robot (:func:`assemble`):

* **Joint frames.** Frame i has its z axis along joint i's axis (``R_i``, the rotation taking z
  to the axis, :func:`~apf_mj.robots.chain.rotation_to_z`) and its origin on the axis; the chain
  stores ``O_i = F_{i-1}^-1 F_i`` at q = 0 (:class:`~apf_mj.robots.chain.Chain`), the flange the
  tip's frame in frame n. A file link rigidly attached to a chain link (fixed joints; a joint off
  the chain, such as a gripper finger, taken at 0, with a note) rides on that chain link.
* **Collision geometry.** The file's collision geoms are MuJoCo's collision geometry (the
  verdict). The planner's capsules are fitted to them (:mod:`apf_mj.robots.capsule_fit`,
  conservative: they enclose every geom): a primitive gets its enclosing capsule, a mesh one
  capsule or a short chain; a capsule inside another capsule of the same link is dropped. Each
  capsule's excess volume is kept (:attr:`~apf_mj.robots.Robot.capsule_excess`).
* **Self-collision.** Pairs of links at least two joints apart are checked, less the pairs an
  SRDF's ``disable_collisions`` names, or, without one, the pairs
  :mod:`apf_mj.robots.collision_matrix` finds by sampling (MoveIt's Setup Assistant's rule).
* **Servo gains**, where the file has none (:func:`servo_gains`): a critically damped position
  servo of natural frequency :data:`SERVO_OMEGA` on each joint's largest inertia, and a force
  limit of the file's effort or, without one, twice the largest gravity torque plus the servo's
  torque at :data:`FORCE_ERROR`.
* **Inverse kinematics**: :class:`~apf_mj.robots.ik_numeric.NumericIK` (many seeds of a damped
  least squares solve), for any chain.

Errors name the file, the element and what was expected (:class:`RobotFileError`, exit code 2).
Nothing is downloaded: ``package://NAME/...`` resolves against :func:`package_roots`.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from .base import Capsule, Inertial, Robot
from .capsule_fit import FittedCapsule, fit_points, fit_primitive, segment_distance
from .chain import Chain
from .collision_matrix import read_srdf, sampled_disabled_links
from .ik_numeric import NumericIK
from .mjcf import robot_spec
from .mjcf_file import read_mjcf
from .source import ChainFile, RobotSource, matrix_quat, mesh_vertices, quat_matrix
from .urdf import read_urdf

__all__ = [
    "ARMATURE",
    "DEFAULT_SPEED",
    "FORCE_ERROR",
    "SERVO_OMEGA",
    "SERVO_ZETA",
    "assemble",
    "load_robot",
    "servo_gains",
]

#: [rad/s] the natural frequency of a loaded arm's position servos (UR5's built-in gains give
#: 40-60 rad/s on its shoulder joints).
SERVO_OMEGA = 40.0
#: The servos' damping ratio (above 1: no overshoot into an obstacle).
SERVO_ZETA = 1.5
#: [rad] the tracking error a force limit must still correct beyond gravity, where a file gives
#: no effort limit.
FORCE_ERROR = 0.1
#: [kg m^2] rotor inertia added to every joint of a loaded arm (the file rarely gives one; it
#: keeps the light wrist links' servos stable at MuJoCo's 2 ms step).
ARMATURE = 0.05
#: [rad/s] a joint's speed limit where the file gives none (with a note).
DEFAULT_SPEED = float(np.pi / 2)
#: [kg] the least mass of a moving link (MuJoCo refuses a massless body with a joint).
MIN_MASS = 1e-3
#: [m] radius of the stand-in capsule of a link without collision geometry (with a note).
STAND_IN_RADIUS = 1e-3
# -------------------------------------------------------------------------------- loading


@functools.lru_cache(maxsize=32)
def load_robot(source: RobotSource) -> Robot:
    """The Robot of ``source`` (read once per process: workers each read it once).

    Raises:
        RobotFileError: the file, or its chain, cannot be used (the message says where).
    """
    found = read_urdf(source) if source.kind == "urdf" else read_mjcf(source)
    if source.srdf:
        read_srdf(source.srdf, found)
    return assemble(found, source)


def assemble(found: ChainFile, source: RobotSource | None = None) -> Robot:
    """The Robot of what a reader found (module docstring)."""
    n = found.njoints
    frames = found.frames
    chain = Chain.from_matrices([np.linalg.inv(frames[i]) @ frames[i + 1] for i in range(n)])
    ranges = tuple((float(lo), float(hi)) for lo, hi in found.ranges)
    home = _home(found, ranges)
    capsules, excess, owners = _capsules(found)
    inertials, masses, base_mass = _inertials(found)
    speeds = []
    for i, s in enumerate(found.speeds):
        if s is None or not s > 0:
            found.notes.append(
                f"joint {found.joint_names[i]!r}: no speed limit in the file, "
                f"{DEFAULT_SPEED:.4g} rad/s assumed"
            )
            s = DEFAULT_SPEED
        speeds.append(float(s))
    flange = tuple(float(x) for x in found.flange[:3, :4].ravel())
    ik = NumericIK(chain, ranges, found.flange, name=found.name)
    robot = Robot(
        name=source.name if source is not None and source.name else found.name,
        dh=None,
        joint_names=tuple(found.joint_names),
        link_names=tuple(found.links[1:]),
        joint_ranges=ranges,
        velocity_limits=tuple(speeds),
        capsules=capsules,
        masses=masses,
        base_mass=base_mass,
        kp=(1.0,) * n,
        kv=(1.0,) * n,
        force_limits=(1.0,) * n,
        armature=ARMATURE,
        home_q=home,
        ik=ik,
        chain=chain,
        flange=flange,
        collision_geoms=tuple(found.collision),
        # without visuals in the file, the collision shapes are drawn
        visual_geoms=tuple(found.visual)
        or tuple(replace(g, name=f"{g.name}_shape") for g in found.collision),
        inertials=inertials,
        source=found.path,
        capsule_excess=excess,
    )
    kp, kv, force = servo_gains(robot, found.efforts)
    disabled = found.disabled
    if disabled is None:
        disabled = sampled_disabled_links(robot, found.adjacent)
    else:
        disabled = disabled | found.adjacent
    exclude = tuple(
        (a.name, b.name)
        for ia, a in enumerate(capsules)
        for b in capsules[ia + 1 :]
        if frozenset((owners[a.name], owners[b.name])) in disabled
    )
    return replace(
        robot,
        kp=kp,
        kv=kv,
        force_limits=force,
        self_collision_exclude=exclude,
        disabled_links=tuple(sorted(_pair(p) for p in disabled if len(p) == 2)),
        notes=tuple(found.notes),
    )


def _home(found: ChainFile, ranges) -> tuple[float, ...]:
    """The file's home (an SRDF group state, an MJCF ``home`` keyframe) or q = 0, each angle
    moved into its range (to the middle of a range without 0)."""
    q = list(found.home) if found.home is not None else [0.0] * found.njoints
    for i, (lo, hi) in enumerate(ranges):
        if not lo <= q[i] <= hi:
            q[i] = 0.5 * (lo + hi)
    return tuple(float(x) for x in q)


def _capsules(found: ChainFile) -> tuple[tuple[Capsule, ...], tuple[float, ...], dict[str, str]]:
    """The planner's capsules (module docstring), their excess volumes and each one's file
    link."""
    per_link: dict[int, list[tuple[FittedCapsule, float, str]]] = {}
    for g in found.collision:
        if g.link == 0:
            continue  # the base stands still: MuJoCo checks it, the planner needs no capsule
        if g.shape == "mesh":
            assert g.mesh is not None
            v = mesh_vertices(g.mesh, tuple(g.scale)) @ quat_matrix(g.quat).T + g.pos
            fit = fit_points(v)
        else:
            fit = fit_primitive(g.shape, g.size, g.pos, g.quat)
        for c in fit.capsules:
            per_link.setdefault(g.link, []).append((c, fit.excess, g.body))
    caps: list[Capsule] = []
    excess: list[float] = []
    owners: dict[str, str] = {}
    for link in range(1, found.njoints + 1):
        kept = _drop_enclosed(per_link.get(link, []))
        if not kept:
            found.notes.append(
                f"link {found.links[link]!r}: no collision geometry; a {STAND_IN_RADIUS} m "
                "stand-in capsule at its origin"
            )
            kept = [
                (FittedCapsule((0.0,) * 3, (0.0,) * 3, STAND_IN_RADIUS), 0.0, found.links[link])
            ]
        for k, (c, e, body) in enumerate(kept):
            name = f"{found.links[link]}_cap{k}"
            caps.append(Capsule(name, link, _t3(c.p0), _t3(c.p1), float(c.radius)))
            excess.append(float(e))
            owners[name] = body
    return tuple(caps), tuple(excess), owners


def _drop_enclosed(caps):
    """The capsules less each one enclosed by another (the spheres a file puts at the ends of
    a cylinder: the cylinder's capsule already holds them). A capsule lies inside another when
    both its end spheres do (the distance from a segment is convex)."""
    kept = []
    for i, (c, e, body) in enumerate(caps):
        inside = False
        for j, (o, _, _) in enumerate(caps):
            if i == j:
                continue
            d = segment_distance(np.array([c.p0, c.p1]), o.p0, o.p1)
            if np.all(d + c.radius <= o.radius + 1e-12):
                # of two equal capsules keep the first
                same = np.allclose(d + c.radius, o.radius, atol=1e-12) and np.isclose(
                    c.radius, o.radius
                )
                inside = not same or j < i
                if inside:
                    break
        if not inside:
            kept.append((c, e, body))
    return kept


def _inertials(found: ChainFile):
    """Per chain link its :class:`Inertial` (principal axes), the masses and the base mass."""
    out, masses = [], []
    for i in range(1, found.njoints + 1):
        m, com, inertia = found.inertia[i]
        if not m > MIN_MASS:
            found.notes.append(
                f"link {found.links[i]!r}: mass {m:g} kg in the file, {MIN_MASS} kg used"
            )
            m, inertia = MIN_MASS, np.eye(3) * 1e-6
        w, v = np.linalg.eigh(0.5 * (inertia + inertia.T))
        if np.linalg.det(v) < 0:
            v[:, 2] = -v[:, 2]
        w = np.maximum(w, 1e-9)
        out.append(Inertial(float(m), _t3(com), _t3(w), matrix_quat(v)))
        masses.append(float(m))
    base = max(float(found.inertia[0][0]), 1.0)
    return tuple(out), tuple(masses), base


def servo_gains(robot: Robot, efforts: Sequence[float | None]):
    """kp, kv and force limits (module docstring): each joint's largest inertia about its axis
    (the links beyond it, plus the armature) and largest gravity torque, over the home pose and
    64 random ones, from MuJoCo's own model of the arm."""
    import mujoco

    model = robot_spec(robot).compile()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    lo, hi = np.array(robot.joint_ranges).T
    qs = [np.array(robot.home_q)] + list(rng.uniform(lo, hi, size=(64, robot.njoints)))
    n = robot.njoints
    inertia = np.zeros(n)
    gravity = np.zeros(n)
    full = np.zeros((model.nv, model.nv))
    for q in qs:
        data.qpos[:n] = q
        data.qvel[:] = 0
        mujoco.mj_forward(model, data)
        _full_inertia(mujoco, model, data, full)
        inertia = np.maximum(inertia, np.diag(full)[:n])
        gravity = np.maximum(gravity, np.abs(data.qfrc_bias[:n]))
    kp = SERVO_OMEGA**2 * inertia
    kv = 2 * SERVO_ZETA * SERVO_OMEGA * inertia
    force = []
    for i in range(n):
        e = efforts[i] if i < len(efforts) else None
        force.append(
            float(e) if e is not None and e > 0 else float(2 * gravity[i] + kp[i] * FORCE_ERROR)
        )
    return (
        tuple(float(x) for x in kp),
        tuple(float(x) for x in kv),
        tuple(force),
    )


# -------------------------------------------------------------------------------- helpers


def _full_inertia(mujoco, model, data, out: np.ndarray) -> None:
    """The dense joint-space inertia matrix into ``out`` (MuJoCo 3's and 4's signatures)."""
    if hasattr(data, "qM"):
        mujoco.mj_fullM(model, out, data.qM)
    else:
        mujoco.mj_fullM(model, data, out)


def _pair(p: frozenset[str]) -> tuple[str, str]:
    a, b = sorted(p)
    return (a, b)


def _t3(v) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))
