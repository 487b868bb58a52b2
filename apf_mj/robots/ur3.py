"""The UR3 (Universal Robots), in the UR5's modified-DH form (:ref:`robots`).

Sources: DH parameters from Universal Robots' "DH parameters for calculations of forward and
inverse kinematics" (d1 0.1519, a2 -0.24365, a3 -0.21325, d4 0.11235, d5 0.08535, d6 0.0819 m);
masses from ROS-Industrial's ``ur_description`` (physical_parameters.yaml: base 2.0, shoulder
2.0, upper arm 3.42, forearm 1.26, wrists 0.8, 0.8, 0.35 kg); joint speeds from the UR3
technical specifications (180 deg/s on joints 1-3, 360 deg/s on the wrists). Offsets along the
joint axes: shoulder 0.1198 m, elbow 0.0925 m, the wrist the rest of d4 (0.08505 m); radii from
the UR3's collision description. Servo gains scaled from the UR5's (tests/test_robots.py).
"""

from __future__ import annotations

import numpy as np

from ._ur import URRadii, ur_capsules, ur_robot
from .dh import DHTable

__all__ = ["UR3", "UR3_DH"]

UR3_DH = DHTable(
    a=(0.0, 0.0, -0.24365, -0.21325, 0.0, 0.0),
    alpha=(0.0, np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2),
    d=(0.1519, 0.0, 0.0, 0.11235, 0.08535, 0.0819),
    offset=(0.0,) * 6,
)

UR3 = ur_robot(
    "ur3",
    UR3_DH,
    capsules=ur_capsules(
        UR3_DH,
        shoulder_offset=0.1198,
        elbow_offset=0.0925,
        radii=URRadii(
            shoulder=0.06,
            upper_arm=0.054,
            elbow=0.06,
            forearm=0.04,
            wrist_1=0.035,
            wrist_2=0.035,
            flange=0.032,
        ),
        flange_length=0.0221,
    ),
    masses=(2.0, 3.42, 1.26, 0.8, 0.8, 0.35),
    base_mass=2.0,
    kp=(2200.0, 2200.0, 1100.0, 300.0, 300.0, 300.0),
    kv=(170.0, 170.0, 40.0, 12.0, 12.0, 12.0),
    force_limits=(56.0, 56.0, 28.0, 12.0, 12.0, 12.0),
    velocity_limits=(np.pi, np.pi, np.pi, 2 * np.pi, 2 * np.pi, 2 * np.pi),  # 180, 360 deg/s
    base_size=(0.064, 0.043),  # the 128 mm footprint
)
