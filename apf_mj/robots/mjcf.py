"""Any :class:`~apf_mj.robots.Robot` as an MJCF model, written from its modified-DH table.

Each DH frame R_i becomes a body that carries hinge joint i about its local z axis; the body's
fixed placement in its parent is RotX(alpha_{i-1}) TransX(a_{i-1}) TransZ(d_i), which is the matrix
printed before Eq. (1) at theta_i = 0. The ``flange`` site sits at the origin of the last frame,
so the site pose is ^0T_n of Eq. (1); the ``tcp`` site is the tool centre point (the flange
itself when the robot carries no tool, else the tool's tip: :class:`~apf_mj.robots.Tool`).

Self-collision: the robot's geoms have contype 1 / conaffinity 2, so MuJoCo never collides two
of them by the bitmasks; each of the robot's self-collision pairs
(:attr:`~apf_mj.robots.Robot.self_collision_pairs`: capsules on links at least two frames apart,
less the excluded neighbours) is an explicit ``<pair>``, so MuJoCo checks exactly those.

Collision geometry (the paper's "poly-articulated cylinders") is the robot's capsules (group 3);
masses, joint ranges and servo gains are the robot's (:mod:`apf_mj.robots`, :ref:`robots`).
What a frame shows are the visual geoms (group 2: no contacts, no mass) of the robot's family
style, :mod:`apf_mj.robots.visuals` (joint housings, tubes, base, tool). The model
names its robot (and its tool) in custom text elements (:data:`ROBOT_TEXT`, :data:`TOOL_TEXT`),
for whoever reads the file; nothing reads the robot back from them: the planners and
:class:`~apf_mj.kinematics.Kinematics` are handed their :class:`~apf_mj.robots.Robot`.

``apf-mj model`` (or ``python -m apf_mj.robots.mjcf``) rewrites ``models/<robot>.xml`` for every
robot; a test keeps those files in sync.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from ..outputs import write_atomic
from .base import Capsule, Robot
from .ur5 import UR5
from .visuals import visual_style

__all__ = [
    "JOINT_NAMES",
    "JOINT_RANGES",
    "LINK_NAMES",
    "HOME_Q",
    "ROBOT_TEXT",
    "TOOL_TEXT",
    "UR5_CAPSULES",
    "Capsule",
    "model_xml",
    "robot_spec",
    "ur5_spec",
    "write_model",
    "MODEL_PATH",
]

#: Name of the model's custom text element that holds the robot's registry name.
ROBOT_TEXT = "apf_mj_robot"
#: ... and of the one that holds its tool, "length radius" [m] (absent: no tool).
TOOL_TEXT = "apf_mj_tool"

# The UR5's values under their old names, for callers that predate apf_mj.robots.
JOINT_NAMES = UR5.joint_names
LINK_NAMES = UR5.link_names
HOME_Q = UR5.home_q
JOINT_RANGES: tuple[tuple[float, float], ...] = UR5.joint_ranges
UR5_CAPSULES = UR5.capsules
MODEL_PATH = UR5.model_path

_SHAPES = {
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
}


def _text(model: mujoco.MjModel, name: str) -> str | None:
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXT, name)
    if i < 0:
        return None
    adr, size = int(model.text_adr[i]), int(model.text_size[i])
    return bytes(model.text_data[adr : adr + size]).split(b"\0")[0].decode()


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


# complexity 14: one branch per optional part of a description (file geoms, inertials, sphere
# capsules, visuals), each a few lines in the order MuJoCo's spec is built
def robot_spec(robot: Robot = UR5) -> mujoco.MjSpec:
    """A fresh MjSpec of ``robot`` (no floor, no obstacles): bodies, joints, capsules,
    actuators, the ``flange`` site, the ``home`` keyframe."""
    n = robot.njoints
    spec = mujoco.MjSpec()
    spec.modelname = robot.name
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.option.timestep = 0.002
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST

    main = spec.default
    main.joint.armature = robot.armature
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
    # A robot from a file: its own geoms are the collision geometry (MuJoCo's verdict) and the
    # planner's capsules are there for their frames only (group 4: no contacts, no mass).
    planner = collision
    if robot.collision_geoms:
        planner = spec.add_default("planner", main)
        planner.geom.group = 4
        planner.geom.contype = 0
        planner.geom.conaffinity = 0
        planner.geom.density = 0.0
        planner.geom.rgba = [0.3, 0.5, 0.9, 0.3]

    base_radius, base_half = robot.base_size
    body = spec.worldbody.add_body(name="base", pos=[0, 0, 0])
    body.mass = robot.base_mass
    # The base is welded to the world: its inertia only enters the rounding of the dynamics.
    if robot.base_inertia is not None:
        com_z, ixx, iyy, izz = robot.base_inertia
        body.ipos = [0, 0, com_z]
        body.fullinertia = [ixx, iyy, izz, 0, 0, 0]
    else:  # a solid cylinder
        body.ipos = [0, 0, base_half]
        body.fullinertia = _cylinder_inertia(
            robot.base_mass, (0, 0, 0), (0, 0, 2 * base_half), base_radius
        )[1]
    bodies = [body]
    for i in range(n):
        pos, quat = _placement(robot, i)
        body = body.add_body(name=robot.link_names[i], pos=pos, quat=quat)
        bodies.append(body)
        lo, hi = robot.joint_ranges[i]
        body.add_joint(
            name=robot.joint_names[i],
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0, 0, 1],
            range=[lo, hi],
            actgravcomp=1,
        )
        caps = [c for c in robot.capsules if c.link == i + 1]
        if robot.inertials is not None:
            inertial = robot.inertials[i]
            body.ipos, body.iquat = list(inertial.pos), list(inertial.quat)
            body.inertia = list(inertial.diaginertia)
            body.mass = inertial.mass
        else:
            main_cap = max(caps, key=lambda c: np.linalg.norm(np.subtract(c.p1, c.p0)))
            body.ipos, body.fullinertia = _cylinder_inertia(
                robot.masses[i], main_cap.p0, main_cap.p1, main_cap.radius
            )
            body.mass = robot.masses[i]
        # The UR controller compensates gravity; so do we, through the actuators (so the force
        # limits still hold): steady tracking error ~1e-5 rad instead of 4e-3 rad.
        body.gravcomp = 1.0
        for c in caps:
            if c.p0 == c.p1:  # a sphere (a file's sphere geom): MuJoCo wants two ends apart
                body.add_geom(
                    name=c.name,
                    default=planner,
                    type=mujoco.mjtGeom.mjGEOM_SPHERE,
                    pos=[float(x) for x in c.p0],
                    size=[c.radius, 0, 0],
                )
                continue
            body.add_geom(
                name=c.name,
                default=planner,
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=[float(x) for x in (*c.p0, *c.p1)],
                size=[c.radius, 0, 0],
            )
    if robot.collision_geoms:
        _add_file_geoms(spec, robot, bodies, collision, robot.collision_geoms, True)
    if robot.visual_geoms:
        _add_file_geoms(spec, robot, bodies, visual, robot.visual_geoms, False)
    else:
        _add_visuals(spec, robot, bodies, visual)
    _add_site(body, "flange", robot.flange_matrix, 0.01, [1, 0.6, 0, 1])
    _add_site(body, "tcp", robot.tcp_matrix, 0.008, [1, 0.9, 0, 1])
    for i, j in robot.self_collision_pairs:
        if robot.collision_geoms:
            break
        g1, g2 = robot.capsules[i].name, robot.capsules[j].name
        spec.add_pair(name=f"self_{g1}_{g2}", geomname1=g1, geomname2=g2)
    for g1, g2 in file_self_pairs(robot):
        spec.add_pair(name=f"self_{g1}_{g2}", geomname1=g1, geomname2=g2)

    for i, name in enumerate(robot.joint_names):
        act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=robot.kp[i], kv=robot.kv[i])
        act.ctrlrange = list(robot.joint_ranges[i])
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-robot.force_limits[i], robot.force_limits[i]]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE

    spec.add_key(name="home", qpos=list(robot.home_q), ctrl=list(robot.home_q))
    spec.add_text(name=ROBOT_TEXT, data=robot.name)
    if robot.tool is not None:
        spec.add_text(name=TOOL_TEXT, data=f"{robot.tool.length!r} {robot.tool.radius!r}")
    return spec


def _placement(robot: Robot, i: int) -> tuple[list[float], list[float]]:
    """Body i + 1's position and orientation in its parent: the chain's O_{i+1}. A DH arm's are
    written from its row as before (RotX(alpha) TransX(a) TransZ(d), column 4 of the matrix
    before Eq. (1)), so its models stay digit for digit."""
    table = robot.dh
    if table is not None and table.offset[i] == 0.0:
        a, alpha, d = table.a[i], table.alpha[i], table.d[i]
        pos = [a, -d * np.sin(alpha), d * np.cos(alpha)]
        return [float(x) for x in pos], _rotx_quat(alpha)
    assert robot.chain is not None
    o = robot.chain.matrices()[i]
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, o[:3, :3].ravel())
    return [float(x) for x in o[:3, 3]], [float(x) for x in quat]


def _add_site(body, name: str, t: np.ndarray, size: float, rgba) -> None:
    """A site at the 4x4 placement ``t`` in ``body``'s frame."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(t[:3, :3]).ravel())
    kw = {} if np.allclose(t[:3, :3], np.eye(3)) else {"quat": [float(x) for x in quat]}
    body.add_site(name=name, pos=[float(x) for x in t[:3, 3]], size=[size, 0, 0], rgba=rgba, **kw)


def file_geom_names(robot: Robot) -> list[str]:
    """The names the MJCF gives a file robot's collision geoms, in their order."""
    return [g.name or f"collision_{k}" for k, g in enumerate(robot.collision_geoms)]


def file_self_pairs(robot: Robot) -> list[tuple[str, str]]:
    """The self-collision pairs among a file robot's collision geoms: geoms on links that are not
    neighbours in the chain (links at least :data:`~apf_mj.robots.base.SELF_COLLISION_LINK_GAP`
    apart, the base being link 0) and whose link pair is not in
    :attr:`~apf_mj.robots.Robot.disabled_pairs`, nor their file links' pair in
    :attr:`~apf_mj.robots.Robot.disabled_links`."""
    from .base import SELF_COLLISION_LINK_GAP

    geoms, names = robot.collision_geoms, file_geom_names(robot)
    disabled = {frozenset(p) for p in robot.disabled_pairs}
    links = {frozenset(p) for p in robot.disabled_links}
    return [
        (names[a], names[b])
        for a in range(len(geoms))
        for b in range(a + 1, len(geoms))
        if abs(geoms[a].link - geoms[b].link) >= SELF_COLLISION_LINK_GAP
        and frozenset((geoms[a].link, geoms[b].link)) not in disabled
        and frozenset((geoms[a].body, geoms[b].body)) not in links
    ]


_FILE_SHAPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "mesh": mujoco.mjtGeom.mjGEOM_MESH,
}


def _add_file_geoms(spec: mujoco.MjSpec, robot: Robot, bodies, default, geoms, collision: bool):
    """A file robot's geoms (:class:`~apf_mj.robots.base.LinkGeom`) on their links' bodies, with
    ``default``'s class: collision or visual. Mesh files are referenced where they are (the
    user's or the installed package's), never copied. The base's collision geoms (link 0) take
    part in the self-collision pairs only: they stand on the floor."""
    names = (
        file_geom_names(robot)
        if collision
        else [g.name or f"visual_{k}" for k, g in enumerate(geoms)]
    )
    for k, g in enumerate(geoms):
        kw: dict = {}
        if g.shape == "mesh":
            kw["meshname"] = _mesh_asset(spec, g)
        else:
            kw["size"] = list(g.size) + [0.0] * (3 - len(g.size))
        if not collision:
            kw["rgba"] = list(g.rgba)
        geom = bodies[g.link].add_geom(
            name=names[k],
            default=default,
            type=_FILE_SHAPES[g.shape],
            pos=list(g.pos),
            quat=list(g.quat),
            **kw,
        )
        if collision:
            geom.density = 0.0  # the masses are the file's inertials
            if g.link == 0:
                geom.contype = geom.conaffinity = 0
            elif g.link == 1:
                # Link 1 turns on the base, which stands on the floor: a file's link-1 shapes
                # often reach below the base's top (the Panda's sphere at joint 1's foot), so
                # they meet obstacles (contype bit 4) but not the floor.
                geom.contype, geom.conaffinity = 4, 0


def _mesh_asset(spec: mujoco.MjSpec, g) -> str:
    """The name of the mesh asset of ``g``'s file and scale, added to ``spec`` once."""
    for m in spec.meshes:
        if m.file == g.mesh and tuple(m.scale) == tuple(g.scale):
            return m.name
    name = f"mesh_{len(spec.meshes)}"
    mesh = spec.add_mesh(name=name, file=str(g.mesh))
    mesh.scale = list(g.scale)
    return name


def _add_visuals(spec: mujoco.MjSpec, robot: Robot, bodies, visual) -> None:
    """The robot's visual geoms (:func:`apf_mj.robots.visuals.visual_style`): group 2, no
    contacts, no mass (the ``visual`` default), each on its link's body (0: the base)."""
    style = visual_style(robot)
    for name, m in style.materials.items():
        spec.add_material(name=name, rgba=list(m.rgba), specular=m.specular, shininess=m.shininess)
    for g in style.geoms:
        if g.p1 is None:  # a sphere
            placement = dict(pos=list(g.p0))
        else:
            placement = dict(fromto=[*g.p0, *g.p1])
        bodies[g.link].add_geom(
            name=g.name,
            default=visual,
            type=_SHAPES[g.shape],
            size=[g.radius, 0, 0],
            material=g.material,
            **placement,
        )


def ur5_spec() -> mujoco.MjSpec:
    """:func:`robot_spec` of the UR5 (the paper's robot)."""
    return robot_spec(UR5)


def model_xml(robot: Robot = UR5) -> str:
    """The MJCF text of :func:`robot_spec`, with a header saying where it comes from."""
    xml = robot_spec(robot).to_xml()
    where = f"the file {robot.source}" if robot.source else f"the {robot.name.upper()}'s DH table"
    header = f"<!-- Generated by `apf-mj model` from {where} (apf_mj/robots). Do not edit. -->\n"
    return header + xml


def write_model(robot: Robot = UR5, path: str | Path | None = None) -> Path:
    """Write ``robot``'s MJCF to ``path`` (default ``<name>.xml`` in
    :func:`apf_mj.resources.model_output_dir`: a checkout's ``models/``, else ``./models``; an
    installed package is never written to); return the path."""
    from ..resources import model_output_dir

    path = Path(model_output_dir() / f"{robot.name}.xml" if path is None else path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, model_xml(robot))  # never through a link, never onto a device
    return path
