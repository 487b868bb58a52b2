"""The Franka Emika Panda, read from the ``example-robot-data`` package's ``panda_collision.urdf``
(``pip install "apf-mj[robots]"``; nothing is fetched, nothing copied into this repository).

The file's collision shapes are primitives (a cylinder with a sphere at each end per link:
capsules), so the planner's capsules are those shapes exactly; its SRDF (``panda.srdf``) gives
the self-collision matrix and the home pose (its group state "default"). The chain runs from
``panda_link0`` to ``panda_link8``, the flange; the hand (``panda_hand``) rides on link 7, its
fingers held open (:data:`FINGER_OPEN`: a grasp's approach), and the file's DAE visuals are
drawn as the collision shapes. :mod:`apf_mj.robots.files` says what the loader does with the rest.
"""

from __future__ import annotations

from .source import RobotFileError, RobotSource, example_robot_data_share

__all__ = ["FINGER_OPEN", "panda_source"]

#: [m] each finger's opening: the file's upper limit, the hand open 8 cm (MotionBenchMaker's
#: Panda holds them at 0.065 m, beyond the limit; VAMP ships it so too).
FINGER_OPEN = 0.04


def panda_source() -> RobotSource:
    """The Panda's :class:`~apf_mj.robots.files.RobotSource` in the installed package.

    Raises:
        RobotFileError: example-robot-data is not installed.
    """
    share = example_robot_data_share()
    if share is None:
        raise RobotFileError(
            "robot 'panda'",
            "the example-robot-data package",
            'it installed: pip install "apf-mj[robots]"',
        )
    folder = share / "robots" / "panda_description"
    return RobotSource(
        kind="urdf",
        path=str(folder / "urdf" / "panda_collision.urdf"),
        base="panda_link0",
        tip="panda_link8",
        srdf=str(folder / "srdf" / "panda.srdf"),
        name="panda",
        joint_values=(("panda_finger_joint1", FINGER_OPEN), ("panda_finger_joint2", FINGER_OPEN)),
    )
