"""The Kinova Jaco (6 joints), read from dm_control's own ``third_party/kinova/jaco_arm.xml``
(``pip install "apf-mj[dm]"``; nothing is fetched, nothing copied into this repository).

Its collision geoms are meshes (STL, MuJoCo collides their convex hulls) and a ring cylinder per
joint; the planner's capsules are fitted to them (:mod:`apf_mj.robots.capsule_fit`), one per
geom, and the scene summary gives each one's excess volume. The file has no SRDF, so the
self-collision matrix is sampled (:mod:`apf_mj.robots.collision_matrix`), and no speed or
effort limits (:mod:`apf_mj.robots.files` says what it assumes). Joints 1, 4, 5 and 6 are
unlimited in the file: two turns each way here. The chain runs from ``b_base`` to ``b_6``, whose
frame is the flange (the hand would hang there).
"""

from __future__ import annotations

from pathlib import Path

from .source import RobotFileError, RobotSource

__all__ = ["jaco_source"]


def jaco_source() -> RobotSource:
    """The Jaco's :class:`~apf_mj.robots.files.RobotSource` in the installed dm_control.

    Raises:
        RobotFileError: dm_control is not installed.
    """
    try:
        import dm_control
    except ImportError:
        raise RobotFileError(
            "robot 'jaco'", "the dm_control package", 'it installed: pip install "apf-mj[dm]"'
        ) from None
    path = Path(dm_control.__file__).parent / "third_party" / "kinova" / "jaco_arm.xml"
    return RobotSource(kind="mjcf", path=str(path), base="b_base", tip="b_6", name="jaco")
