"""The MJCF reader: the serial chain between a base body and a tip body (or site) of a MuJoCo
model (a MuJoCo Menagerie arm, dm_control's Jaco), as a :class:`~apf_mj.robots.files.ChainFile`.

MuJoCo itself reads the file (includes, defaults, compiler options all apply), and the frames
are MuJoCo's own at the reference configuration ``qpos0``: a chain joint's angle is its
``qpos - qpos0``. What it does with each element:

* bodies from ``base_body`` down to ``tip_body``: each has no joint (it is rigid with its parent)
  or one ``hinge`` (a chain joint: its ``pos`` and ``axis``, ``range`` where ``limited``, else
  :data:`~apf_mj.robots.files.CONTINUOUS_RANGE`; the effort limit of an actuator on it). A slide,
  ball or free joint, or two joints in one body, is refused.
* every other body below ``base_body`` rides on the chain body it hangs from, its joints held at
  ``qpos0`` (a note names each); bodies outside ``base_body``'s subtree (a floor, a table) are
  left out.
* geoms that collide (``contype`` or ``conaffinity`` set) are the collision geometry; the others
  the visuals (without any, the collision geoms are drawn). Box, sphere, capsule, cylinder and
  mesh geoms are kept (a mesh by its file, where MuJoCo read it: never copied); an ellipsoid
  becomes its bounding box; planes, height fields and SDFs are left out, with a note.
* ``<contact><exclude>`` pairs are never checked (with the bodies a joint connects).
* the ``home`` keyframe, where there is one, is the home pose.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from .base import LinkGeom
from .chain import rotation_to_z
from .source import (
    CONTINUOUS_RANGE,
    ChainFile,
    RobotFileError,
    RobotSource,
    combine_inertia,
    matrix_quat,
)

__all__ = ["read_mjcf"]

_SHAPES = {"box": "box", "sphere": "sphere", "capsule": "capsule", "cylinder": "cylinder"}


def _pose(pos, mat) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = np.asarray(mat, dtype=float).reshape(3, 3)
    t[:3, 3] = pos
    return t


# complexity 13: the chain's two ends, each a named body or site, each with its own error
def read_mjcf(source: RobotSource) -> ChainFile:
    """Read the chain ``source.base`` -> ``source.tip`` (or ``source.tip_site``) of an MJCF
    (module docstring).

    Raises:
        RobotFileError: the file does not compile, or its chain cannot be used.
    """
    import mujoco

    path = Path(source.path)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        model = spec.compile()
    except Exception as exc:  # MuJoCo's own error says what is wrong, and where
        msg = " ".join(str(exc).split())
        raise RobotFileError(path, "the model", f"an MJCF MuJoCo compiles ({msg})") from None
    obj = mujoco.mjtObj
    base = mujoco.mj_name2id(model, obj.mjOBJ_BODY, source.base)
    bodies = [model.body(i).name for i in range(model.nbody)]
    if base < 0:
        raise RobotFileError(path, f"base_body {source.base!r}", f"one of {bodies[1:13]}")
    if source.tip_site:
        site = mujoco.mj_name2id(model, obj.mjOBJ_SITE, source.tip_site)
        if site < 0:
            names = [model.site(i).name for i in range(model.nsite)]
            raise RobotFileError(path, f"tip_site {source.tip_site!r}", f"one of {names[:12]}")
        tip = int(model.site_bodyid[site])
    else:
        tip = mujoco.mj_name2id(model, obj.mjOBJ_BODY, source.tip)
        if tip < 0:
            raise RobotFileError(path, f"tip_body {source.tip!r}", f"one of {bodies[1:13]}")
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0
    mujoco.mj_kinematics(model, data)
    world = [_pose(data.xpos[b], data.xmat[b]) for b in range(model.nbody)]

    chain_bodies, frames, joints = _chain(model, path, source, base, tip, world)
    base_inv = np.linalg.inv(frames[0])
    flange_world = (
        _pose(data.site_xpos[site], data.site_xmat[site]) if source.tip_site else world[tip]
    )
    found = ChainFile(
        path=str(path),
        name=source.name or spec.modelname or path.stem,
        joint_names=[model.joint(j).name or f"joint{k + 1}" for k, j in enumerate(joints)],
        links=[bodies[b] for b in chain_bodies],
        frames=np.array([base_inv @ f for f in frames]),
        flange=np.linalg.inv(frames[-1]) @ flange_world,
        ranges=[],
        speeds=[None] * len(joints),
        efforts=[],
        collision=[],
        visual=[],
        inertia=[],
        groups=[[] for _ in chain_bodies],
    )
    for j in joints:
        _limits(model, found, j)
    group = _groups(model, base, chain_bodies, found)
    _geoms(model, data, spec, path, world, frames, group, found)
    for k in range(len(chain_bodies)):
        inv = np.linalg.inv(frames[k])
        parts = []
        for b in (b for b, kb in group.items() if kb == k):
            t = inv @ _pose(data.xipos[b], data.ximat[b])
            inertia = t[:3, :3] @ np.diag(model.body_inertia[b]) @ t[:3, :3].T
            parts.append((float(model.body_mass[b]), t[:3, 3], inertia))
        found.inertia.append(combine_inertia(parts))
    found.adjacent = {
        frozenset((bodies[b], bodies[int(model.body_parentid[b])]))
        for b in group
        if b != base and b != 0
    }
    for sig in model.exclude_signature:
        b1, b2 = int(sig) >> 16, int(sig) & 0xFFFF
        if b1 in group and b2 in group:
            found.adjacent.add(frozenset((bodies[b1], bodies[b2])))
    key = mujoco.mj_name2id(model, obj.mjOBJ_KEY, "home")
    if key >= 0:
        qpos = model.key_qpos[key]
        found.home = [
            float(qpos[model.jnt_qposadr[j]] - model.qpos0[model.jnt_qposadr[j]]) for j in joints
        ]
    return found


def _chain(model, path: Path, source: RobotSource, base: int, tip: int, world):
    """The chain's bodies (the base, then each hinge's), their joint frames F_i (z along the
    hinge axis through its anchor) and the hinges, from the base down to the tip."""
    import mujoco

    bodies = [model.body(i).name for i in range(model.nbody)]
    down = []  # the bodies from below the base to the tip
    b = tip
    while b != base:
        if b == 0:
            raise RobotFileError(
                path, f"tip {source.tip_site or source.tip!r}", f"a body below {source.base!r}"
            )
        down.append(b)
        b = int(model.body_parentid[b])
    down.reverse()
    chain_bodies, frames, joints = [base], [world[base]], []
    for b in down:
        nj = int(model.body_jntnum[b])
        if nj == 0:
            continue
        j = int(model.body_jntadr[b])
        where = f"body {bodies[b]!r}"
        if nj > 1 or model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            raise RobotFileError(path, f"{where} (on the chain) joints", "one hinge joint, or none")
        f = world[b] @ _pose(model.jnt_pos[j], rotation_to_z(model.jnt_axis[j]))
        frames.append(f)
        chain_bodies.append(b)
        joints.append(j)
    if not joints:
        raise RobotFileError(path, f"the chain {source.base!r} -> tip", "at least one hinge")
    return chain_bodies, frames, joints


def _limits(model, found: ChainFile, j: int) -> None:
    name = found.joint_names[len(found.ranges)]
    ref = float(model.qpos0[model.jnt_qposadr[j]])
    if model.jnt_limited[j]:
        lo, hi = (float(x) - ref for x in model.jnt_range[j])
        found.ranges.append((lo, hi))
    else:
        found.ranges.append(CONTINUOUS_RANGE)
        found.notes.append(
            f"joint {name!r}: unlimited, range {CONTINUOUS_RANGE[1]:.4g} rad each way"
        )
    effort = None
    for a in range(model.nu):
        if model.actuator_trnid[a, 0] == j and model.actuator_forcelimited[a]:
            effort = float(np.max(np.abs(model.actuator_forcerange[a])))
    found.efforts.append(effort)


def _groups(model, base: int, chain_bodies: list[int], found: ChainFile) -> dict[int, int]:
    """The chain link (index) of every body in the base's subtree."""
    index = {b: k for k, b in enumerate(chain_bodies)}
    out: dict[int, int] = {}
    frozen = set()
    for b in range(1, model.nbody):
        cur, held = b, []
        while cur not in index and cur != 0:
            held += [int(model.body_jntadr[cur]) + i for i in range(int(model.body_jntnum[cur]))]
            cur = int(model.body_parentid[cur])
        if cur == 0:
            continue  # outside the base's subtree
        out[b] = index[cur]
        found.groups[index[cur]].append(model.body(b).name)
        frozen.update(held)
    for j in sorted(frozen):
        found.notes.append(f"joint {model.joint(j).name!r} (off the chain) held at qpos0")
    return out


def _mesh_file(spec, model, mesh_id: int, path: Path) -> tuple[str, tuple[float, float, float]]:
    name = model.mesh(mesh_id).name
    mesh = next((m for m in spec.meshes if m.name == name), None)
    if mesh is None or not mesh.file:
        raise RobotFileError(path, f"mesh {name!r}", "a mesh read from a file (STL, OBJ)")
    folder = path.parent / (spec.meshdir or spec.compiler.assetdir or "")
    file = Path(mesh.file)
    full = file if file.is_absolute() else folder / file
    if not full.is_file():
        full = path.parent / file
    return str(full.resolve()), tuple(float(x) for x in mesh.scale)  # type: ignore[return-value]


def _geoms(model, data, spec, path: Path, world, frames, group, found: ChainFile) -> None:
    import mujoco

    collide: list[LinkGeom] = []
    draw: list[LinkGeom] = []
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        if b not in group:
            continue
        k = group[b]
        t = np.linalg.inv(frames[k]) @ _pose(data.geom_xpos[g], data.geom_xmat[g])
        kind = mujoco.mjtGeom(model.geom_type[g]).name[len("mjGEOM_") :].lower()
        body = model.body(b).name
        name = f"{body}_{model.geom(g).name or g}"
        kw: dict = {}
        if kind == "mesh":
            m = int(model.geom_dataid[g])
            # MuJoCo moved the mesh to its centre of mass; the geom's frame as declared is the
            # compiled one times that move undone (so MuJoCo, reading the file again, agrees).
            move = _pose(model.mesh_pos[m], _quat_mat(model.mesh_quat[m]))
            t = t @ np.linalg.inv(move)
            kw["mesh"], kw["scale"] = _mesh_file(spec, model, m, path)
        elif kind == "ellipsoid":
            found.notes.append(f"geom {name!r}: an ellipsoid, kept as its bounding box")
            kind = "box"
        elif kind not in _SHAPES:
            found.notes.append(f"geom {name!r}: a {kind}, left out")
            continue
        if kind != "mesh":
            kw["size"] = tuple(
                float(x) for x in model.geom_size[g][: {"box": 3, "sphere": 1}.get(kind, 2)]
            )
        matid = int(model.geom_matid[g])
        rgba = model.mat_rgba[matid] if matid >= 0 else model.geom_rgba[g]
        geom = LinkGeom(
            link=k,
            shape=kind,
            pos=(float(t[0, 3]), float(t[1, 3]), float(t[2, 3])),
            quat=matrix_quat(t[:3, :3]),
            name=name,
            rgba=tuple(float(x) for x in rgba),  # type: ignore[arg-type]
            body=body,
            **kw,
        )
        (collide if model.geom_contype[g] or model.geom_conaffinity[g] else draw).append(geom)
    found.collision = collide
    found.visual = draw or [replace(g, name=f"{g.name}_visual") for g in collide]


def _quat_mat(q) -> np.ndarray:
    import mujoco

    r = np.empty(9)
    mujoco.mju_quat2Mat(r, np.asarray(q, dtype=float))
    return r.reshape(3, 3)
