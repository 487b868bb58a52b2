"""The UR5: the paper's robot (its Table 1 is Universal Robots' published UR5 DH table).

Sources (:ref:`robots`): DH parameters from Universal Robots' "DH parameters for calculations
of forward and inverse kinematics"; masses from ROS-Industrial's ``ur_description``
(physical_parameters.yaml); joint speeds from the UR5 technical specifications (180 deg/s on
every joint). Offsets along the joint axes (shoulder 0.13585 m, elbow 0.1197 m, wrist 0.093 m;
0.13585 - 0.1197 + 0.093 = d4 = 0.10915 m) and capsule radii from the UR5's collision
description. Servo gains: position servos tuned so a 0.5 rad step settles without overshoot and
the arm holds a pose under gravity (tests/test_robots.py).
"""

from __future__ import annotations

import numpy as np

from ._ur import URRadii, ur_capsules, ur_robot
from .dh import UR5_DH

__all__ = ["UR5"]

UR5 = ur_robot(
    "ur5",
    UR5_DH,
    capsules=ur_capsules(
        UR5_DH,
        shoulder_offset=0.13585,
        elbow_offset=0.1197,
        radii=URRadii(
            shoulder=0.0595,
            upper_arm=0.050,
            elbow=0.0595,
            forearm=0.0375,
            wrist_1=0.0389,
            wrist_2=0.039,
            flange=0.043,
        ),
        flange_length=0.0223,
    ),
    masses=(3.7, 8.393, 2.33, 1.219, 1.219, 0.1879),
    base_mass=4.0,
    kp=(11000.0, 11000.0, 3500.0, 560.0, 560.0, 560.0),
    kv=(840.0, 840.0, 110.0, 17.0, 17.0, 17.0),
    force_limits=(150.0, 150.0, 150.0, 28.0, 28.0, 28.0),
    velocity_limits=(np.pi,) * 6,  # 180 deg/s
    base_size=(0.075, 0.043),  # the 149 mm footprint
    base_inertia=(0.04, 0.0072, 0.0072, 0.0113),  # the model's values since its first version
)
