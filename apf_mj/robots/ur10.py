"""The UR10 (Universal Robots), in the UR5's modified-DH form (:ref:`robots`).

Sources: DH parameters from Universal Robots' "DH parameters for calculations of forward and
inverse kinematics" (d1 0.1273, a2 -0.612, a3 -0.5723, d4 0.163941, d5 0.1157, d6 0.0922 m);
masses from ROS-Industrial's ``ur_description`` (physical_parameters.yaml: base 4.0, shoulder
7.778, upper arm 12.93, forearm 3.87, wrists 1.96, 1.96, 0.202 kg); joint speeds from the UR10
technical specifications (120 deg/s on joints 1-2, 180 deg/s on joints 3-6). Offsets along the
joint axes: shoulder 0.220941 m, elbow 0.1719 m, the wrist the rest of d4 (0.1149 m); radii
from the UR10's collision description. Servo gains scaled from the UR5's (tests/test_robots.py).
"""

from __future__ import annotations

import numpy as np

from ._ur import URRadii, ur_capsules, ur_robot
from .dh import DHTable

__all__ = ["UR10", "UR10_DH"]

UR10_DH = DHTable(
    a=(0.0, 0.0, -0.612, -0.5723, 0.0, 0.0),
    alpha=(0.0, np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2),
    d=(0.1273, 0.0, 0.0, 0.163941, 0.1157, 0.0922),
    offset=(0.0,) * 6,
)

UR10 = ur_robot(
    "ur10",
    UR10_DH,
    capsules=ur_capsules(
        UR10_DH,
        shoulder_offset=0.220941,
        elbow_offset=0.1719,
        radii=URRadii(
            shoulder=0.075,
            upper_arm=0.075,
            elbow=0.075,
            forearm=0.06,
            wrist_1=0.045,
            wrist_2=0.045,
            flange=0.045,
        ),
        flange_length=0.025,
    ),
    masses=(7.778, 12.93, 3.87, 1.96, 1.96, 0.202),
    base_mass=4.0,
    kp=(35000.0, 35000.0, 11000.0, 1800.0, 1800.0, 1800.0),
    kv=(2700.0, 2700.0, 500.0, 55.0, 55.0, 55.0),
    force_limits=(330.0, 330.0, 150.0, 56.0, 56.0, 56.0),
    velocity_limits=(2 * np.pi / 3, 2 * np.pi / 3, np.pi, np.pi, np.pi, np.pi),  # 120, 180 deg/s
    base_size=(0.095, 0.043),  # the 190 mm footprint
)
