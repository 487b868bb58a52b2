"""The self-collision matrix of a robot from a file: which pairs of its links are never checked.

Two sources, in the manner of MoveIt:

* an SRDF's ``<disable_collisions link1 link2>`` (:func:`read_srdf`, which also takes the
  arm's home from a ``<group_state>`` naming every chain joint: "home", "default" or "ready"
  first);
* otherwise :func:`sampled_disabled_links`, MoveIt Setup Assistant's rule: links adjacent in the
  file (a joint between them), links in contact at the home pose ("default"), and links in
  contact in every sampled configuration ("always") or in none ("never") of
  :data:`SAMPLES` uniform draws within the joint ranges. Contacts are MuJoCo's, between the
  file's own collision geoms.

A disabled pair is not checked by MuJoCo's verdict nor repelled by the planner.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .source import ChainFile, RobotFileError

if TYPE_CHECKING:
    from .base import Robot

__all__ = ["SAMPLES", "read_srdf", "sampled_disabled_links"]

#: Configurations drawn by :func:`sampled_disabled_links` (MoveIt's default density is 10000;
#: a pair that touches in fewer than one draw in this many is called "never").
SAMPLES = 2000
_HOME_NAMES = ("home", "default", "ready")


# complexity 13: each malformed element of the SRDF gets its own one-line error
def read_srdf(path: str | Path, found: ChainFile) -> None:
    """Set ``found.disabled`` from the SRDF's ``disable_collisions`` and ``found.home`` from its
    group state (module docstring).

    Raises:
        RobotFileError: not an SRDF, or a ``disable_collisions`` without its two links.
    """
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotFileError(path, "the document", f"well-formed XML ({exc})") from None
    except OSError as exc:
        raise RobotFileError(path, "the file", f"a readable SRDF ({exc.strerror})") from None
    if root.tag != "robot":
        raise RobotFileError(path, f"<{root.tag}>", "an SRDF (a <robot> root element)")
    disabled: set[frozenset[str]] = set()
    for k, el in enumerate(root.findall("disable_collisions")):
        a, b = el.get("link1"), el.get("link2")
        if not a or not b:
            raise RobotFileError(path, f"<disable_collisions> {k + 1}", "link1 and link2")
        disabled.add(frozenset((a, b)))
    found.disabled = disabled
    states = {}
    for el in root.findall("group_state"):
        values = {}
        for j in el.findall("joint"):
            try:
                values[j.get("name")] = float(j.get("value", "nan"))
            except ValueError:
                continue
        if all(n in values and np.isfinite(values[n]) for n in found.joint_names):
            states[el.get("name", "")] = [values[n] for n in found.joint_names]
    name = next((n for n in _HOME_NAMES if n in states), next(iter(states), None))
    if name is not None:
        found.home = states[name]
        found.notes.append(f"home: the SRDF's group state {name!r}")


def sampled_disabled_links(
    robot: Robot, adjacent: set[frozenset[str]], samples: int = SAMPLES, seed: int = 0
) -> set[frozenset[str]]:
    """The link pairs to disable by MoveIt's rule (module docstring), among the pairs the MJCF
    would check (file links on chain links at least two joints apart)."""
    from dataclasses import replace

    import mujoco

    from .mjcf import file_geom_names, file_self_pairs, robot_spec

    bare = replace(robot, disabled_links=(), disabled_pairs=())
    pairs = file_self_pairs(bare)
    disabled = set(adjacent)
    if not pairs:
        return disabled
    model = robot_spec(bare).compile()
    data = mujoco.MjData(model)
    body_of = {}
    for name, g in zip(file_geom_names(bare), bare.collision_geoms):
        body_of[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)] = g.body
    candidates = {frozenset((body_of_name(bare, a), body_of_name(bare, b))) for a, b in pairs}
    candidates = {p for p in candidates if len(p) == 2}
    n = robot.njoints
    lo, hi = np.array(robot.joint_ranges).T
    rng = np.random.default_rng(seed)

    def touching(q) -> set[frozenset[str]]:
        data.qpos[:n] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        out = set()
        for c in data.contact[: data.ncon]:
            a, b = body_of.get(int(c.geom1)), body_of.get(int(c.geom2))
            if a is not None and b is not None and a != b:
                out.add(frozenset((a, b)))
        return out

    disabled |= touching(np.array(robot.home_q)) & candidates  # "default"
    counts: dict[frozenset[str], int] = {}
    for q in rng.uniform(lo, hi, size=(samples, n)):
        for p in touching(q):
            counts[p] = counts.get(p, 0) + 1
    for p in candidates:
        c = counts.get(p, 0)
        if c == 0 or c == samples:  # "never", "always"
            disabled.add(p)
    return disabled


def body_of_name(robot: Robot, geom_name: str) -> str:
    """The file link of the collision geom the MJCF names ``geom_name``."""
    from .mjcf import file_geom_names

    names = file_geom_names(robot)
    return robot.collision_geoms[names.index(geom_name)].body
