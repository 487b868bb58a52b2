"""The KUKA LBR iiwa 7 R800: a 7-axis arm (spherical shoulder, elbow, spherical wrist).

Kinematics (modified DH, :mod:`apf_mj.robots.dh`): every link offset a = 0, alpha = (0, -pi/2, pi/2,
pi/2, -pi/2, -pi/2, pi/2), d = (0.34, 0, 0.40, 0, 0.40, 0, 0.126) m, no joint offsets: base to
shoulder axes 0.34 m, shoulder to elbow 0.40 m, elbow to wrist 0.40 m, wrist to flange 0.126 m
(KUKA's dimensions of the LBR iiwa 7 R800). At q = 0 the arm stands straight up, flange at
(0, 0, 1.266) m, flange frame = base frame. Sign convention: the twists are chosen so that the
joint axes at q = 0 are +z, +y, +z, -y, +z, +y, +z in the base frame, which are the axis
directions (and so the positive senses) of KUKA's axes A1-A7 as both public iiwa descriptions
give them, with the same zero pose (RobotLocomotion/drake ``manipulation/models/
iiwa_description/iiwa7/iiwa7_with_box_collision.sdf`` and IFL-CAMP/iiwa_stack
``iiwa_description/urdf/iiwa7.xacro``, https://github.com/IFL-CAMP/iiwa_stack); frames 1 and 2,
3 and 4, 5 and 6 share their origins (the shoulder, elbow and wrist points).

Sources (:ref:`robots`):

* joint ranges +-170, +-120, +-170, +-120, +-170, +-120, +-175 deg, speed limits 98, 98, 100,
  130, 140, 180, 180 deg/s and maximum joint torques 176, 176, 110, 110, 110, 40, 40 N m (the
  servo force limits): KUKA's specification of the LBR iiwa 7 R800 (the ranges are also those
  of both descriptions above).
* link masses 2.7025, 2.7258, 3.175, 2.73, 1.69, 1.8, 0.4 kg and base mass 3.863 kg (base COM
  height 0.07 m, inertia 0.0141, 0.0171, 0.0178 kg m^2): Drake's iiwa7 model
  (``iiwa7_with_box_collision.sdf`` above, https://github.com/RobotLocomotion/drake). They add
  up to 19.09 kg; KUKA gives about 23.9 kg for the whole arm, so the model is about 4.8 kg
  lighter than the real one (the public descriptions disagree: iiwa_stack's current values add
  up to 27.1 kg, 5 kg of it the base). Only the link masses matter here (the base is welded),
  and the servos hold the arm either way.
* capsule radii: the width of Drake's collision boxes across the link (0.136 m on links 1-5:
  0.068 m; 0.132 m on link 6: 0.066 m); the link boundaries along the arm are the link frames
  of the same file: base 0..0.1575 m, link 1 up to the shoulder (0.34 m), link 2 up to
  0.5245 m, link 3 up to the elbow (0.74 m), link 4 up to 0.924 m, link 5 up to the wrist
  (1.14 m), link 6 up to 1.22 m, link 7 (the flange, 0.104 m across) up to 1.266 m. The joint
  2, 4 and 6 housings (Drake's boxes are 0.18 m deep along those axes) are one short capsule
  each along the axis, on the link that joint turns. Link 6's capsule runs along axis 7 and also
  covers the flange disk (a body of revolution about axis 7); link 7 keeps a small capsule
  (radius 0.03 m) on the flange face, which clears the forearm over joint 6's whole range (the
  capsules of links 5 and 7 are only 0.08 m apart along the arm). No meshes are used. Capsules
  two frames apart that are neighbours by construction are no self-collision pairs
  (``_SELF_COLLISION_EXCLUDE`` below).

Servo gains: position servos tuned so a 0.5 rad step on any joint settles without overshoot and
the arm holds a pose under gravity (tests/test_iiwa7.py, tests/test_robots.py); armature as the
UR models'. The home pose (0, 0.1, 0, -1.2, 0, 1.6, 0) rad is slightly bent upright, the
flange pointing down at about 0.72 m, well clear of the floor.

Inverse kinematics: :class:`~apf_mj.robots.ik_sew.SEWInverseKinematics`, the analytic
shoulder-elbow-wrist solution over 16 sampled arm angles (``ik(pose) -> (k, 7)``).
"""

from __future__ import annotations

import numpy as np

from .base import Capsule, Robot
from .dh import DHTable
from .ik_sew import SEW_ALPHA, SEWInverseKinematics

__all__ = ["IIWA7", "IIWA7_DH"]


IIWA7_DH = DHTable(
    a=(0.0,) * 7,
    alpha=SEW_ALPHA,
    d=(0.34, 0.0, 0.40, 0.0, 0.40, 0.0, 0.126),
    offset=(0.0,) * 7,
)

_RANGES_DEG = (170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0)
IIWA7_JOINT_RANGES: tuple[tuple[float, float], ...] = tuple(
    (-float(np.radians(r)), float(np.radians(r))) for r in _RANGES_DEG
)
_SPEEDS_DEG = (98.0, 98.0, 100.0, 130.0, 140.0, 180.0, 180.0)  # [deg/s]

# Link boundaries along the arm [m] from the joint points (Drake's link frames, see above).
_L1 = 0.34 - 0.1575  # base top to shoulder
_L2 = 0.5245 - 0.34  # shoulder to the joint-3 housing
_L3 = 0.74 - 0.5245  # ... to the elbow
_L4 = 0.924 - 0.74  # elbow to the joint-5 housing
_L5 = 1.14 - 0.924  # ... to the wrist
_L6 = 1.22 - 1.14  # wrist to the joint-7 housing
_R = 0.068  # links 1-5 [m]
_R6 = 0.066
_R7 = 0.03  # the flange face's capsule
_FACE = 0.01  # its length below the flange plane [m]
_HOUSING = 0.045  # half length of the joint 2, 4, 6 housings along their axes [m]
#: Capsules two frames apart that are neighbours by construction, since frames 1-2, 3-4 and 5-6
#: share their origins: over 3000 random configurations within the joint ranges their clearance
#: stays in a narrow band a few centimetres wide (link1-link3 2.4-4.9 cm, link2-elbow 8.0 cm,
#: link2-link4 5.1-8.0 cm, link3-link5 2.3-4.8 cm, link4-wrist 8.2 cm, link4-link6 5.5-8.2 cm,
#: link5-link7 0.2-1.8 cm, 0.25 cm at joint 6's limits) and they never touch. As self-collision
#: pairs they would be repelled in every pose.
_SELF_COLLISION_EXCLUDE = (
    ("link1", "link3"),
    ("link2", "elbow"),
    ("link2", "link4"),
    ("link3", "link5"),
    ("wrist", "link4"),
    ("link4", "link6"),
    ("link5", "link7"),
)


def _capsules() -> tuple[Capsule, ...]:
    """Each in its link's DH frame. At q = 0 frames 1, 3, 5, 7 have the base frame's axes and
    the arm runs along -y of frame 2, +y of frame 4, -y of frame 6, whose z axes are joints 2,
    4, 6: the housings lie along those z axes (a housing is round about its own joint, so it
    rides on the link that joint turns)."""
    return (
        # link 1: from the top of the base (hemisphere bottom at 0.1575 m) up to the shoulder
        Capsule("link1", 1, (0.0, 0.0, -(_L1 - _R)), (0.0, 0.0, 0.0), _R),
        Capsule("shoulder", 2, (0.0, 0.0, -_HOUSING), (0.0, 0.0, _HOUSING), _R),
        Capsule("link2", 2, (0.0, 0.0, 0.0), (0.0, -_L2, 0.0), _R),
        Capsule("link3", 3, (0.0, 0.0, -_L3), (0.0, 0.0, 0.0), _R),
        Capsule("elbow", 4, (0.0, 0.0, -_HOUSING), (0.0, 0.0, _HOUSING), _R),
        Capsule("link4", 4, (0.0, 0.0, 0.0), (0.0, _L4, 0.0), _R),
        Capsule("link5", 5, (0.0, 0.0, -_L5), (0.0, 0.0, 0.0), _R),
        Capsule("wrist", 6, (0.0, 0.0, -_HOUSING), (0.0, 0.0, _HOUSING), _R6),
        Capsule("link6", 6, (0.0, 0.0, 0.0), (0.0, -_L6, 0.0), _R6),
        # link 6's capsule runs along axis 7 to 2 cm past the flange, so it also covers the
        # flange disk (0.104 m across, 0.046 m thick: a body of revolution about axis 7, so it
        # does not matter that it turns with q7); link 7 keeps a small capsule on the flange
        # face, small enough to clear the forearm (link 5) over joint 6's whole range.
        Capsule("link7", 7, (0.0, 0.0, -_FACE), (0.0, 0.0, 0.0), _R7),
    )


IIWA7 = Robot(
    name="iiwa7",
    dh=IIWA7_DH,
    joint_names=tuple(f"joint_{i}" for i in range(1, 8)),
    link_names=tuple(f"link_{i}" for i in range(1, 8)),
    joint_ranges=IIWA7_JOINT_RANGES,
    velocity_limits=tuple(float(np.radians(v)) for v in _SPEEDS_DEG),
    capsules=_capsules(),
    masses=(2.7025, 2.7258, 3.175, 2.73, 1.69, 1.8, 0.4),
    base_mass=3.863,
    kp=(6000.0, 6000.0, 2500.0, 2500.0, 900.0, 900.0, 300.0),
    kv=(500.0, 500.0, 200.0, 200.0, 60.0, 60.0, 20.0),
    force_limits=(176.0, 176.0, 110.0, 110.0, 110.0, 40.0, 40.0),
    armature=0.1,
    home_q=(0.0, 0.1, 0.0, -1.2, 0.0, 1.6, 0.0),
    ik=SEWInverseKinematics(IIWA7_DH, IIWA7_JOINT_RANGES, name="iiwa7"),
    base_size=(0.105, 0.07875),  # Drake's link_0 collision box: 0.21 m across, 0.1575 m tall
    base_inertia=(0.07, 0.0141, 0.0171, 0.0178),
    self_collision_exclude=_SELF_COLLISION_EXCLUDE,
)
