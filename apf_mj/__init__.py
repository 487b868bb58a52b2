"""apf-mj: artificial-potential-field path planning of robot arms (UR3, UR5, UR10) in MuJoCo."""

import os as _os
import sys as _sys

# Offscreen rendering on a headless Linux machine: MuJoCo picks its GL backend when it is first
# imported, so the default has to be set before that.
if _sys.platform.startswith("linux") and "MUJOCO_GL" not in _os.environ:
    _os.environ["MUJOCO_GL"] = "egl"

__version__ = "0.1.0"
