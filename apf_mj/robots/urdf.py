"""The URDF reader: the serial chain between a base link and a tip link, as a
:class:`~apf_mj.robots.files.ChainFile` (read with :mod:`xml.etree`, no ROS needed).

What it does with each element:

* ``<joint>`` on the path from ``base_link`` to ``tip_link``: a ``revolute`` or ``continuous``
  joint is a chain joint (``<origin>``, ``<axis>``, ``<limit lower upper velocity effort>``; a
  continuous joint gets :data:`~apf_mj.robots.files.CONTINUOUS_RANGE`); a ``fixed`` one folds into
  the next joint's origin. The path may climb from the base through fixed joints (the ROS UR
  descriptions' ``base`` hangs below ``base_link``, turned 180 degrees about z). A ``prismatic``,
  ``planar`` or ``floating`` joint on the path is refused.
* Every other link rides on the chain link it hangs from, taken at q = 0 (a gripper's fingers:
  a note names each moving joint so frozen).
* ``<collision>``: ``box``, ``cylinder``, ``sphere``, ``capsule`` and STL / OBJ ``mesh`` (with its
  ``scale``) are MuJoCo's collision geoms; a DAE collision mesh is refused (MuJoCo cannot read
  it). ``<visual>``: the same shapes with their colour; a DAE visual is drawn as its link's
  collision shapes, with a note.
* ``<inertial>``: the links riding on one chain link are summed into one inertial.
* ``<transmission>``, ``<ros2_control>``, ``<gazebo>`` and anything else are ignored; names
  off the chain may hold xacro leftovers (``${prefix}``), as nothing refers to them.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path
from typing import NoReturn

import numpy as np

from .base import LinkGeom
from .chain import rotation_to_z
from .source import (
    CONTINUOUS_RANGE,
    MESH_SUFFIXES,
    ChainFile,
    RobotFileError,
    RobotSource,
    combine_inertia,
    inertia_in,
    matrix_quat,
    package_roots,
    resolve_uri,
)

__all__ = ["read_urdf", "rpy_matrix"]

_MOVING = ("revolute", "continuous")
_KNOWN = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


def rpy_matrix(rpy) -> np.ndarray:
    """URDF's roll-pitch-yaw (fixed axes x, y, z): ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


class _Doc:
    """The parsed file and the typed look-ups that raise RobotFileError."""

    def __init__(self, path: Path):
        self.path = path
        try:
            self.root = ET.parse(path).getroot()
        except ET.ParseError as exc:
            raise RobotFileError(path, "the document", f"well-formed XML ({exc})") from None
        except OSError as exc:
            raise RobotFileError(path, "the file", f"a readable file ({exc.strerror})") from None
        if self.root.tag != "robot":
            raise RobotFileError(path, f"<{self.root.tag}>", "a URDF (a <robot> root element)")

    def fail(self, element: str, expected: str) -> NoReturn:
        raise RobotFileError(self.path, element, expected)

    def numbers(self, el, attr: str, count: int, where: str, default=None) -> np.ndarray:
        text = el.get(attr) if el is not None else None
        if text is None:
            if default is None:
                self.fail(f"{where} <{el.tag if el is not None else '?'} {attr}>", "a value")
            return np.asarray(default, dtype=float)
        try:
            v = np.array([float(x) for x in text.split()])
        except ValueError:
            v = np.array([])
        if v.shape != (count,) or not np.all(np.isfinite(v)):
            what = "a number" if count == 1 else f"{count} numbers"
            self.fail(f"{where} <{el.tag} {attr}={text!r}>", f"{what} (finite)")
        return v

    def origin(self, el, where: str) -> np.ndarray:
        o = el.find("origin")
        t = np.eye(4)
        if o is not None:
            t[:3, 3] = self.numbers(o, "xyz", 3, where, (0, 0, 0))
            t[:3, :3] = rpy_matrix(self.numbers(o, "rpy", 3, where, (0, 0, 0)))
        return t


def _joints(doc: _Doc):
    links = {}
    for el in doc.root.findall("link"):
        name = el.get("name")
        if not name:
            doc.fail("a <link>", "a name attribute")
        links[name] = el
    joints = {}
    for el in doc.root.findall("joint"):
        name = el.get("name") or "?"
        kind = el.get("type")
        where = f"joint {name!r}"
        if kind not in _KNOWN:
            doc.fail(f"{where} type", f"one of {list(_KNOWN)}, got {kind!r}")
        parent, child = el.find("parent"), el.find("child")
        if parent is None or child is None or not parent.get("link") or not child.get("link"):
            doc.fail(where, "a <parent link> and a <child link>")
        joints[str(child.get("link"))] = (name, kind, str(parent.get("link")), el)
    return links, joints


def read_urdf(source: RobotSource) -> ChainFile:
    """Read the chain ``source.base`` -> ``source.tip`` of a URDF (module docstring).

    Raises:
        RobotFileError: the file, an element of it or the chain cannot be used.
    """
    path = Path(source.path)
    doc = _Doc(path)
    links, joints = _joints(doc)  # joints by child link: (name, type, parent, element)
    for end, what in ((source.base, "base_link"), (source.tip, "tip_link")):
        if end not in links:
            doc.fail(f"{what} {end!r}", f"one of the file's links {sorted(links)[:12]}")
    held = dict(source.joint_values)
    world = _world_poses(doc, links, joints, held)
    up, down = _path(doc, source, joints)
    frames = [world[source.base]]
    chain_joints, chain_links = [], [source.base]
    for child in down:
        name, kind, _, el = joints[child]
        if kind == "fixed":
            continue
        if kind not in _MOVING:
            doc.fail(f"joint {name!r} (on the chain) type {kind!r}", "revolute or continuous")
        axis = doc.numbers(el.find("axis"), "xyz", 3, f"joint {name!r}", (1, 0, 0))
        if np.linalg.norm(axis) < 1e-9:
            doc.fail(f"joint {name!r} <axis xyz>", "a non-zero axis")
        f = world[child].copy()
        f[:3, :3] = f[:3, :3] @ rotation_to_z(axis / np.linalg.norm(axis))
        frames.append(f)
        chain_joints.append((name, kind, el))
        chain_links.append(child)
    if not chain_joints:
        doc.fail(f"the chain {source.base!r} -> {source.tip!r}", "at least one revolute joint")
    base_inv = np.linalg.inv(frames[0])
    frames_arr = np.array([base_inv @ f for f in frames])
    groups, notes = _groups(links, joints, chain_links, up, held)
    found = ChainFile(
        path=str(path),
        name=source.name or doc.root.get("name") or path.stem,
        joint_names=[j[0] for j in chain_joints],
        links=chain_links,
        frames=frames_arr,
        flange=np.linalg.inv(frames[-1]) @ world[source.tip],
        ranges=[],
        speeds=[],
        efforts=[],
        collision=[],
        visual=[],
        inertia=[],
        groups=groups,
        notes=notes,
    )
    for name, kind, el in chain_joints:
        _limits(doc, found, name, kind, el)
    roots = package_roots(source.package_path)
    for k, members in enumerate(groups):
        frame = frames[k]
        inv = np.linalg.inv(frame)
        parts = []
        for link in members:
            rel = inv @ world[link]
            _geoms(doc, found, links[link], link, k, rel, roots)
            inertial = links[link].find("inertial")
            if inertial is not None:
                mass, com, inertia = _inertial(doc, inertial, link)
                parts.append(inertia_in(mass, com, inertia, rel))
        found.inertia.append(combine_inertia(parts))
    found.adjacent = {frozenset((j[2], c)) for c, j in joints.items() if j[2] in links}
    return found


def _held(doc: _Doc, name: str, kind: str, el, value: float) -> np.ndarray:
    """The motion of an off-chain joint held at ``value`` [m or rad] (a gripper's fingers)."""
    t = np.eye(4)
    if value == 0.0 or kind not in ("revolute", "continuous", "prismatic"):
        return t
    axis = doc.numbers(el.find("axis"), "xyz", 3, f"joint {name!r}", (1, 0, 0))
    axis = axis / np.linalg.norm(axis)
    if kind == "prismatic":
        t[:3, 3] = value * axis
    else:
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        t[:3, :3] = np.eye(3) + np.sin(value) * k + (1 - np.cos(value)) * (k @ k)
    return t


def _world_poses(doc: _Doc, links, joints, held: dict[str, float]) -> dict[str, np.ndarray]:
    """Every link's pose at q = 0 (the joints in ``held`` at their values) in the root link's
    frame."""
    world: dict[str, np.ndarray] = {}

    def pose(link: str, depth: int = 0) -> np.ndarray:
        if link in world:
            return world[link]
        if depth > len(links):
            doc.fail(f"link {link!r}", "a tree (its joints form a loop)")
        if link not in joints:
            world[link] = np.eye(4)
        else:
            name, _, parent, el = joints[link]
            if parent not in links:
                doc.fail(f"joint {name!r} <parent link={parent!r}>", "a link of the file")
            motion = _held(doc, name, joints[link][1], el, held.get(name, 0.0))
            world[link] = pose(parent, depth + 1) @ doc.origin(el, f"joint {name!r}") @ motion
        return world[link]

    for link in links:
        pose(link)
    return world


def _ancestors(link: str, joints) -> list[str]:
    out = [link]
    while out[-1] in joints:
        out.append(joints[out[-1]][2])
    return out


def _path(doc: _Doc, source: RobotSource, joints) -> tuple[list[str], list[str]]:
    """The links climbed from the base up to the common ancestor (``up``, base excluded,
    ancestor included) and those descended from it to the tip (``down``, the ancestor
    excluded): each of ``down`` is a joint's child."""
    above_base = _ancestors(source.base, joints)
    above_tip = _ancestors(source.tip, joints)
    common = next((x for x in above_tip if x in above_base), None)
    if common is None:
        doc.fail(f"tip_link {source.tip!r}", f"a link connected to base_link {source.base!r}")
    up = above_base[1 : above_base.index(common) + 1]
    for link in above_base[: above_base.index(common)]:
        name, kind, _, _ = joints[link]
        if kind != "fixed":
            doc.fail(
                f"joint {name!r} (between base_link and tip_link, above the base)",
                "a fixed joint: the chain runs from the base down to the tip, choose a "
                "base_link above the moving joints",
            )
    down = list(reversed(above_tip[: above_tip.index(common)]))
    return up, down


def _groups(links, joints, chain_links, up, held):
    """Which chain link each file link rides on (0: the base), and notes on frozen joints."""
    index = {link: k for k, link in enumerate(chain_links)}
    for link in up:
        index.setdefault(link, 0)
    groups: list[list[str]] = [[] for _ in chain_links]
    notes = []
    for link in links:
        cur, frozen = link, []
        while cur not in index and cur in joints:
            name, kind, parent, _ = joints[cur]
            if kind != "fixed":
                frozen.append(name)
            cur = parent
        k = index.get(cur, 0)
        groups[k].append(link)
        for name in frozen:
            value = held.get(name, 0.0)
            notes.append(f"joint {name!r} (off the chain) held at {value:g} with its link {link!r}")
    return groups, sorted(set(notes))


def _limits(doc: _Doc, found: ChainFile, name: str, kind: str, el) -> None:
    limit = el.find("limit")
    where = f"joint {name!r}"
    if kind == "continuous":
        found.ranges.append(CONTINUOUS_RANGE)
        found.notes.append(f"{where}: continuous, range {CONTINUOUS_RANGE[1]:.4g} rad each way")
    else:
        if limit is None:
            doc.fail(f"{where} <limit>", "lower and upper for a revolute joint")
        lo = float(doc.numbers(limit, "lower", 1, where, (0.0,))[0])
        hi = float(doc.numbers(limit, "upper", 1, where, (0.0,))[0])
        if not lo < hi:
            doc.fail(f"{where} <limit lower={lo} upper={hi}>", "lower < upper")
        found.ranges.append((lo, hi))
    speed = effort = None
    if limit is not None:
        if limit.get("velocity") is not None:
            speed = float(doc.numbers(limit, "velocity", 1, where)[0])
        if limit.get("effort") is not None:
            effort = float(doc.numbers(limit, "effort", 1, where)[0])
    found.speeds.append(speed)
    found.efforts.append(effort)


def _inertial(doc: _Doc, el, link: str):
    where = f"link {link!r} <inertial>"
    mass_el = el.find("mass")
    mass = float(doc.numbers(mass_el, "value", 1, where, (0.0,))[0]) if mass_el is not None else 0.0
    if mass < 0:
        doc.fail(f"{where} <mass value>", "a mass >= 0")
    t = doc.origin(el, where)
    i_el = el.find("inertia")
    inertia = np.zeros((3, 3))
    if i_el is not None:
        v = {
            k: float(doc.numbers(i_el, k, 1, where, (0.0,))[0])
            for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        }
        inertia = np.array(
            [
                [v["ixx"], v["ixy"], v["ixz"]],
                [v["ixy"], v["iyy"], v["iyz"]],
                [v["ixz"], v["iyz"], v["izz"]],
            ]
        )
    return mass, t[:3, 3], t[:3, :3] @ inertia @ t[:3, :3].T


def _shape(doc: _Doc, geometry, where: str, roots, collision: bool):
    """(shape, size, mesh path, scale) of a <geometry>, or None for a DAE visual."""
    if geometry is None or len(geometry) == 0:
        doc.fail(f"{where} <geometry>", "one of box, cylinder, sphere, capsule, mesh")
    g = geometry[0]
    if g.tag == "box":
        return "box", tuple(0.5 * doc.numbers(g, "size", 3, where)), None, (1.0, 1.0, 1.0)
    if g.tag == "sphere":
        return "sphere", (float(doc.numbers(g, "radius", 1, where)[0]),), None, (1.0, 1.0, 1.0)
    if g.tag in ("cylinder", "capsule"):
        r = float(doc.numbers(g, "radius", 1, where)[0])
        length = float(doc.numbers(g, "length", 1, where)[0])
        return g.tag, (r, 0.5 * length), None, (1.0, 1.0, 1.0)
    if g.tag == "mesh":
        uri = g.get("filename")
        if not uri:
            doc.fail(f"{where} <mesh>", "a filename")
        scale = tuple(float(x) for x in doc.numbers(g, "scale", 3, where, (1, 1, 1)))
        if Path(uri).suffix.lower() not in MESH_SUFFIXES:
            if not collision:
                return None
            doc.fail(
                f"{where} <mesh filename={uri!r}>",
                f"a mesh MuJoCo reads ({', '.join(MESH_SUFFIXES)}; a DAE collision mesh "
                "cannot be checked: convert it, e.g. with trimesh or meshlab)",
            )
        mesh = resolve_uri(uri, doc.path.parent, roots, doc.path, f"{where} <mesh filename>")
        return "mesh", (), str(mesh), scale
    doc.fail(f"{where} <geometry>", f"box, cylinder, sphere, capsule or mesh, got <{g.tag}>")


def _rgba(doc: _Doc, visual) -> tuple[float, float, float, float]:
    mat = visual.find("material")
    color = None
    if mat is not None:
        color = mat.find("color")
        if color is None and mat.get("name"):
            top = doc.root.find(f"material[@name='{mat.get('name')}']")
            color = top.find("color") if top is not None else None
    if color is None or color.get("rgba") is None:
        return (0.7, 0.7, 0.7, 1.0)
    try:
        v = tuple(float(x) for x in color.get("rgba", "").split())
    except ValueError:
        return (0.7, 0.7, 0.7, 1.0)
    return v if len(v) == 4 else (0.7, 0.7, 0.7, 1.0)


def _geoms(doc: _Doc, found: ChainFile, el, link: str, k: int, rel: np.ndarray, roots) -> None:
    """The link's collision and visual geoms, placed in chain link k's frame (``rel``: the
    link's pose there)."""
    dae = False
    for tag in ("collision", "visual"):
        for j, g in enumerate(el.findall(tag)):
            where = f"link {link!r} <{tag}> {j + 1}"
            shape = _shape(doc, g.find("geometry"), where, roots, tag == "collision")
            if shape is None:
                dae = True
                continue
            kind, size, mesh, scale = shape
            t = rel @ doc.origin(g, where)
            geom = LinkGeom(
                link=k,
                shape=kind,
                pos=(float(t[0, 3]), float(t[1, 3]), float(t[2, 3])),
                quat=matrix_quat(t[:3, :3]),
                size=tuple(float(x) for x in size),
                mesh=mesh,
                scale=scale,
                name=f"{link}_{tag}{j}",
                rgba=_rgba(doc, g) if tag == "visual" else (0.7, 0.7, 0.7, 1.0),
                body=link,
            )
            (found.collision if tag == "collision" else found.visual).append(geom)
    if dae:
        found.notes.append(f"link {link!r}: its DAE visual is drawn as its collision shapes")
        for g in [g for g in found.collision if g.body == link]:
            found.visual.append(replace(g, name=g.name.replace("_collision", "_shape")))
