"""What the arms look like: the visual geoms :func:`apf_mj.robots.mjcf.robot_spec` adds to each
link.

The collision capsules (group 3) are what the planner and MuJoCo's contacts see; the visual geoms
(group 2: no contacts, no mass) are what a frame shows. Both come from the robot description
(:class:`~apf_mj.robots.Robot`): a family's style reads the proportions from its capsules and its
DH table, so the UR3, UR5 and UR10 share one style, and a new arm of a family needs nothing here.
No meshes: every visual is a cylinder, capsule or sphere.

* UR arms (:func:`ur_style`): the dark base; the light-grey joint housings, cylinders along each
  joint axis at the collision capsules' radii (joint 1 vertical on the base, joint 2 across the
  shoulder, the elbow, the three wrist joints), each with a "UR blue" cap on its free end; the
  slimmer silver tubes of the upper arm and forearm between them; a steel tool flange.
* KUKA LBR iiwa (:func:`iiwa_style`): light-grey odd links (the roll segments, joined flat at the
  roll joints 1, 3, 5, 7 by thin dark seams), KUKA-orange even links (the pitch joints' housing
  cylinders 2, 4, 6 and the segments they carry), a dark base, a steel flange.
* Any other arm (:func:`capsule_style`): each capsule drawn as itself, alternating two colours.

A tool (:meth:`~apf_mj.robots.Robot.with_tool`: the capsule the robot's layout does not know,
appended last) is drawn as its capsule, in amber, whatever the style.

A style is a :class:`VisualStyle`: named :class:`Material` entries and :class:`VisualGeom`
entries, each on a link (0 the base, 1..n the DH frames) in that link's DH frame. Housings are
bodies of revolution about their joint axes, so either link a joint connects can carry one; they
ride on the link whose capsule covers them, so a link in contact turns red as one piece in a video
(:mod:`apf_mj.render`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .base import Capsule, Robot
from .iiwa7 import IIWA7
from .ur5 import UR5

__all__ = [
    "Material",
    "VisualGeom",
    "VisualStyle",
    "capsule_style",
    "iiwa_style",
    "style_of",
    "ur_style",
    "visual_style",
]

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Material:
    """An MJCF material: colour and shading."""

    rgba: tuple[float, float, float, float]
    specular: float = 0.3
    shininess: float = 0.3


@dataclass(frozen=True)
class VisualGeom:
    """One visual geom on link ``link`` (0: the base), in that link's DH frame [m].

    ``shape`` is "cylinder" or "capsule" (from ``p0`` to ``p1``) or "sphere" (centre ``p0``).
    """

    name: str
    link: int
    shape: str
    p0: Vec3
    p1: Vec3 | None
    radius: float
    material: str

    def __post_init__(self):
        if self.shape not in ("cylinder", "capsule", "sphere"):
            raise ValueError(f"visual {self.name!r}: unknown shape {self.shape!r}")
        if (self.p1 is None) != (self.shape == "sphere"):
            raise ValueError(f"visual {self.name!r}: a {self.shape} needs p1 iff not a sphere")
        if not self.radius > 0:
            raise ValueError(f"visual {self.name!r}: radius must be > 0")


@dataclass(frozen=True)
class VisualStyle:
    """The materials (by MJCF name) and visual geoms of one robot."""

    materials: dict[str, Material]
    geoms: tuple[VisualGeom, ...]

    def __post_init__(self):
        names = [g.name for g in self.geoms]
        if len(set(names)) != len(names):
            raise ValueError("visual geom names must be unique")
        for g in self.geoms:
            if g.material not in self.materials:
                raise ValueError(f"visual {g.name!r}: no material {g.material!r}")


# ---- shared pieces ---------------------------------------------------------------------------
#: The tool's colour (amber), in every style.
TOOL_MATERIAL = Material((0.85, 0.65, 0.2, 1.0), specular=0.4, shininess=0.5)
_STEEL = Material((0.62, 0.63, 0.66, 1.0), specular=0.8, shininess=0.8)
_CAP_EPS = 0.0008  # [m] a cap or seam stands this far proud of its housing (no z-fighting)


def _v(x) -> Vec3:
    x = np.asarray(x, dtype=float)
    return (float(x[0]), float(x[1]), float(x[2]))


def _unit(a, b) -> np.ndarray:
    d = np.subtract(b, a).astype(float)
    return d / np.linalg.norm(d)


def _arm_capsules(robot: Robot) -> tuple[Capsule, ...]:
    """The arm's own capsules: without the tool's (:meth:`Robot.with_tool` appends it)."""
    return robot.capsules[:-1] if robot.tool is not None else robot.capsules


def _tool_geoms(robot: Robot) -> tuple[VisualGeom, ...]:
    if robot.tool is None:
        return ()
    c = robot.capsules[-1]
    return (VisualGeom("tool_visual", c.link, "capsule", c.p0, c.p1, c.radius, "robot_tool"),)


class _Builder:
    """Collects visual geoms; :meth:`housing` draws a joint housing with its cap."""

    def __init__(self, housing: str, cap: str, cap_ratio: float):
        self.housing_material, self.cap_material, self.cap_ratio = housing, cap, cap_ratio
        self.geoms: list[VisualGeom] = []

    def add(self, name, link, shape, p0, p1, radius, material) -> None:
        p1 = None if p1 is None else _v(p1)
        self.geoms.append(VisualGeom(f"{name}_visual", link, shape, _v(p0), p1, radius, material))

    def housing(self, name, link, p0, p1, radius, cap=None, material=None) -> None:
        """A cylinder from p0 to p1 (along a joint axis), its end at ``cap`` ("p0", "p1",
        "both" or None) covered by a cap ``cap_ratio`` radii thick."""
        p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
        self.add(name, link, "cylinder", p0, p1, radius, material or self.housing_material)
        u = _unit(p0, p1)
        ends = {"p0": [(p0, u)], "p1": [(p1, -u)], "both": [(p0, u), (p1, -u)], None: []}[cap]
        for k, (end, inward) in enumerate(ends):
            name_k = f"{name}_cap" if len(ends) == 1 else f"{name}_cap{k}"
            self.ring(name_k, link, end, inward, self.cap_ratio * radius, radius)

    def ring(self, name, link, at, direction, width, radius, material=None) -> None:
        """A band ``width`` wide from ``at`` along ``direction`` around a cylinder of
        ``radius``, standing just proud of it (a cap, a seam)."""
        at, u = np.asarray(at, float), np.asarray(direction, float)
        material = material or self.cap_material
        self.add(
            name, link, "cylinder", at - _CAP_EPS * u, at + width * u, radius + _CAP_EPS, material
        )


# ---- Universal Robots --------------------------------------------------------------------------
UR_MATERIALS = {
    "robot_housing": Material((0.86, 0.87, 0.88, 1.0), specular=0.25, shininess=0.3),
    "robot_cap": Material((0.16, 0.36, 0.62, 1.0), specular=0.4, shininess=0.5),  # UR blue
    "robot_tube": Material((0.70, 0.72, 0.75, 1.0), specular=0.7, shininess=0.7),  # silver
    "robot_base": Material((0.15, 0.16, 0.19, 1.0), specular=0.3, shininess=0.4),
    "robot_flange": _STEEL,
    "robot_tool": TOOL_MATERIAL,
}
#: Tube radius of the UR's upper arm and forearm / the least of its capsule's radius and the
#: radii of the housings it joins.
UR_TUBE_RATIO = 0.8
#: The dark base's height / d1 (the rest up to joint 2's axis is joint 1's grey housing).
UR_BASE_HEIGHT_RATIO = 0.45
#: A cap's thickness / its housing's radius.
UR_CAP_RATIO = 0.2


def ur_style(robot: Robot) -> VisualStyle:
    """The UR look (module docstring) of a robot with the UR capsule layout
    (:func:`apf_mj.robots._ur.ur_capsules`): every size from its capsules and DH table."""
    c = {cap.name: cap for cap in _arm_capsules(robot)}
    t = robot.dh
    assert t is not None  # the UR look is drawn from a DH table
    d1, d5 = t.d[0], t.d[4]
    s = -c["shoulder"].p1[1]  # the upper arm's offset along joint 2's axis
    f = c["forearm"].p0[2]  # the forearm's offset
    a2, a3 = c["upper_arm"].p1[0], c["forearm"].p1[0]
    r_sh, r_ua, r_el = c["shoulder"].radius, c["upper_arm"].radius, c["elbow"].radius
    r_fa, r_w1, r_w2, r_fl = (c[k].radius for k in ("forearm", "wrist_1", "wrist_2", "wrist_3"))
    w1_lo = c["wrist_1"].p0[2]  # the forearm's line on joint 4's axis (f - d4)
    j6_end = c["wrist_2"].p1[1]  # the flange cylinder's start on joint 6's axis (d6 - flange)
    flange = -c["wrist_3"].p0[2]
    # the tubes: slimmer than their capsules and than the housings they join
    r_ua_tube = UR_TUBE_RATIO * min(r_ua, r_sh, r_el)
    r_fa_tube = UR_TUBE_RATIO * min(r_fa, r_el, r_w1)

    b = _Builder("robot_housing", "robot_cap", UR_CAP_RATIO)
    base_top = UR_BASE_HEIGHT_RATIO * d1
    b.add("base", 0, "cylinder", (0, 0, 0), (0, 0, base_top), robot.base_size[0], "robot_base")
    # Joint 1: vertical, from the base up to joint 2's axis; its blue ring sits on the base.
    b.housing("joint_1", 1, (0, 0, base_top - d1), (0, 0, 0), r_sh, cap="p0")
    # Joint 2 (axis -y_1): across the shoulder, from the far side of joint 1's housing to just
    # past the upper arm; the cap on its free end, away from the upper arm.
    b.housing("joint_2", 1, (0, r_sh, 0), (0, -(s + r_ua), 0), r_sh, cap="p0")
    b.add("upper_arm", 2, "cylinder", (0, 0, s), (a2, 0, s), r_ua_tube, "robot_tube")
    # Elbow (z_3): from just past the forearm's line to just past the upper arm's, capped
    # beyond the upper arm.
    out = 1.0 if s >= f else -1.0  # along z_3 from the forearm's line to the upper arm's
    b.housing("joint_3", 3, (0, 0, f - out * r_fa), (0, 0, s + out * r_ua), r_el, cap="p1")
    b.add("forearm", 3, "cylinder", (0, 0, f), (a3, 0, f), r_fa_tube, "robot_tube")
    # Wrist 1 (z_4): from just past the forearm to just past wrist 2's housing, capped there.
    out = 1.0 if w1_lo <= 0 else -1.0  # along z_4 from the forearm's line to frame 4
    b.housing("joint_4", 4, (0, 0, w1_lo - out * r_fa), (0, 0, out * r_w2), r_w1, cap="p1")
    # Wrist 2 (z_5): from joint 4's axis to just past joint 6's housing, capped there.
    b.housing("joint_5", 5, (0, 0, -d5), (0, 0, r_w2), r_w2, cap="p1")
    # Wrist 3 (joint 6's axis, +y_5): from joint 5's axis to the flange, a blue ring there.
    b.housing("joint_6", 5, (0, 0, 0), (0, j6_end, 0), r_w2, cap="p1")
    n = robot.njoints
    b.add("flange", n, "cylinder", (0, 0, -flange), (0, 0, 0), 0.75 * r_fl, "robot_flange")
    return VisualStyle(dict(UR_MATERIALS), tuple(b.geoms) + _tool_geoms(robot))


# ---- KUKA LBR iiwa ------------------------------------------------------------------------------
IIWA_MATERIALS = {
    "robot_link": Material((0.88, 0.88, 0.89, 1.0), specular=0.25, shininess=0.3),
    "robot_orange": Material((0.96, 0.42, 0.05, 1.0), specular=0.3, shininess=0.4),  # KUKA
    "robot_seam": Material((0.22, 0.23, 0.25, 1.0), specular=0.2, shininess=0.2),
    "robot_base": Material((0.24, 0.25, 0.28, 1.0), specular=0.3, shininess=0.4),
    "robot_flange": _STEEL,
    "robot_tool": TOOL_MATERIAL,
}
#: A pitch joint's housing reaches this many capsule radii past its capsule's segment.
IIWA_HOUSING_OVERHANG = 0.6
IIWA_SEAM = 0.008  # [m] width of the dark seam at a roll joint
IIWA_FLANGE_RATIO = 0.78  # flange radius / link 6's capsule radius
#: A roll segment's radius / its capsule's: just inside the pitch housings (no z-fighting).
IIWA_ROLL_RATIO = 0.93


def iiwa_style(robot: Robot) -> VisualStyle:
    """The LBR iiwa look (module docstring) of a robot with the iiwa capsule layout
    (:mod:`apf_mj.robots.iiwa7`): every size from its capsules and DH table.

    The roll segments (links 1, 3, 5: along their joint's axis, ending at the next pitch
    joint) are cylinders with a round top inside that joint's housing; the pitch links
    (2, 4, 6) a housing across their joint and a cylinder on to the next roll joint; link 7
    the flange disk, from the end of link 6's segment to the flange plane."""
    c = {cap.name: cap for cap in _arm_capsules(robot)}
    b = _Builder("robot_orange", "robot_seam", 0.0)
    base_radius, base_half = robot.base_size
    b.add("base", 0, "cylinder", (0, 0, 0), (0, 0, 2 * base_half), base_radius, "robot_base")
    # Roll segments, from the previous link's end (link 1: from the base top, 2 * base_half
    # above the base; frame 1 is d1 above it) to a round top inside the next pitch housing.
    for name in ("link1", "link3", "link5"):
        cap = c[name]
        r, u = IIWA_ROLL_RATIO * cap.radius, _unit(cap.p0, cap.p1)
        assert robot.dh is not None  # the iiwa look is drawn from a DH table
        bottom = (0, 0, 2 * base_half - robot.dh.d[0]) if cap.link == 1 else cap.p0
        b.add(name, cap.link, "cylinder", bottom, cap.p1, r, "robot_link")
        b.add(f"{name}_top", cap.link, "sphere", cap.p1, None, r, "robot_link")
        b.ring(f"{name}_seam", cap.link, bottom, u, IIWA_SEAM, r)
    # Pitch links: the housing across the joint, the segment on to the next roll joint.
    for housing, segment in (("shoulder", "link2"), ("elbow", "link4"), ("wrist", "link6")):
        hc, sc = c[housing], c[segment]
        u = _unit(hc.p0, hc.p1)
        over = IIWA_HOUSING_OVERHANG * hc.radius * u
        b.housing(housing, hc.link, np.subtract(hc.p0, over), np.add(hc.p1, over), hc.radius)
        b.add(segment, sc.link, "cylinder", sc.p0, sc.p1, sc.radius, "robot_orange")
    # Link 7: the flange disk, from the end of link 6's segment to the flange plane, a seam at
    # joint 7 and a steel face.
    n, l6 = robot.njoints, c["link6"]
    assert robot.dh is not None
    thick = robot.dh.d[n - 1] - float(np.linalg.norm(np.subtract(l6.p1, l6.p0)))
    rf = IIWA_FLANGE_RATIO * l6.radius
    b.add("link7", n, "cylinder", (0, 0, -thick), (0, 0, -0.35 * thick), rf, "robot_link")
    b.ring("link7_seam", n, (0, 0, -thick), (0, 0, 1), IIWA_SEAM, rf)
    b.add("flange", n, "cylinder", (0, 0, -0.35 * thick), (0, 0, 0), rf, "robot_flange")
    return VisualStyle(dict(IIWA_MATERIALS), tuple(b.geoms) + _tool_geoms(robot))


# ---- any other arm ------------------------------------------------------------------------------
CAPSULE_MATERIALS = {
    "robot_link_a": Material((0.25, 0.45, 0.75, 1.0)),
    "robot_link_b": Material((0.75, 0.78, 0.82, 1.0)),
    "robot_base": Material((0.2, 0.2, 0.25, 1.0)),
    "robot_tool": TOOL_MATERIAL,
}


def capsule_style(robot: Robot) -> VisualStyle:
    """Each capsule drawn as itself (two alternating colours on a link), a dark base cylinder:
    the look of an arm no family style knows."""
    b = _Builder("robot_link_b", "robot_link_a", 0.0)
    base_radius, base_half = robot.base_size
    b.add("base", 0, "cylinder", (0, 0, 0), (0, 0, 2 * base_half), base_radius, "robot_base")
    caps = _arm_capsules(robot)
    for cap in caps:
        on_link = [x for x in caps if x.link == cap.link]
        k = on_link.index(cap)
        material = "robot_link_a" if len(on_link) > 1 and k % 2 == 0 else "robot_link_b"
        b.add(cap.name, cap.link, "capsule", cap.p0, cap.p1, cap.radius, material)
    return VisualStyle(dict(CAPSULE_MATERIALS), tuple(b.geoms) + _tool_geoms(robot))


# ---- which style ------------------------------------------------------------------------------
def _layout(robot: Robot) -> tuple[str, ...]:
    return tuple(c.name for c in _arm_capsules(robot))


#: Style by capsule layout (the arm's capsule names, in order): the families' layouts.
STYLES: dict[tuple[str, ...], Callable[[Robot], VisualStyle]] = {
    _layout(UR5): ur_style,
    _layout(IIWA7): iiwa_style,
}


def style_of(robot: Robot) -> Callable[[Robot], VisualStyle]:
    """The style function of ``robot``'s capsule layout (:data:`STYLES`), or
    :func:`capsule_style`."""
    return STYLES.get(_layout(robot), capsule_style)


def visual_style(robot: Robot) -> VisualStyle:
    """The materials and visual geoms of ``robot`` (module docstring)."""
    return style_of(robot)(robot)
