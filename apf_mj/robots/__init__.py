"""The robot descriptions (:class:`Robot`) and their registry.

``ROBOTS`` maps a scenario's ``robot = "..."`` to its built-in :class:`Robot`; ``FILE_ROBOTS``
maps the names of arms read from files that installed packages ship (the Panda, the Jaco) to
their :class:`~apf_mj.robots.files.RobotSource`, read on first use. :func:`get_robot` looks up
either. Adding an arm: one module here that builds its :class:`Robot` (or names its file), and
one line in ``ROBOTS`` (or ``FILE_ROBOTS``) (:ref:`adding-an-arm`).
"""

from __future__ import annotations

from collections.abc import Callable

from ..errors import ApfMjError
from .base import MODELS_DIR, Capsule, Robot, Tool
from .iiwa7 import IIWA7
from .jaco import jaco_source
from .panda import panda_source
from .source import RobotFileError, RobotSource
from .ur3 import UR3
from .ur5 import UR5
from .ur10 import UR10

__all__ = [
    "IIWA7",
    "MODELS_DIR",
    "ROBOTS",
    "UR3",
    "UR5",
    "UR10",
    "FILE_ROBOTS",
    "Capsule",
    "Robot",
    "RobotFileError",
    "RobotSource",
    "Tool",
    "UnknownRobotError",
    "get_robot",
    "load_robot",
    "robot_names",
]

#: Every robot by its registry name (a scenario's ``robot`` key).
ROBOTS: dict[str, Robot] = {"ur3": UR3, "ur5": UR5, "ur10": UR10, "iiwa7": IIWA7}


#: Arms read from the files of installed packages, by name: each gives its
#: :class:`~apf_mj.robots.files.RobotSource` (and says which package is missing).
FILE_ROBOTS: dict[str, Callable[[], RobotSource]] = {"panda": panda_source, "jaco": jaco_source}


class UnknownRobotError(ApfMjError, ValueError):
    """A robot name that is not in :data:`ROBOTS` nor :data:`FILE_ROBOTS`."""


def load_robot(source: RobotSource) -> Robot:
    """The Robot of a file (:func:`apf_mj.robots.files.load_robot`: read once per process).
    The loader and what it needs (the capsule fit, the numerical IK, MuJoCo's model of the arm)
    are imported on first use, so a program that never reads a robot file does not pay for
    them (a sweep's report, its resume).

    Raises:
        RobotFileError: the file, or its chain, cannot be used.
    """
    from .files import load_robot as load

    return load(source)


def robot_names() -> list[str]:
    """Every name :func:`get_robot` knows: the built-in arms, then the packaged files'."""
    return [*ROBOTS, *FILE_ROBOTS]


def get_robot(name: str) -> Robot:
    """The registered robot called ``name`` (a packaged file's is read on first use).

    Raises:
        UnknownRobotError: no robot of that name; the message lists the known ones.
        RobotFileError: a packaged arm whose package is not installed.
    """
    try:
        return ROBOTS[name]
    except (KeyError, TypeError):  # TypeError: an unhashable name
        pass
    try:
        source = FILE_ROBOTS[name]
    except (KeyError, TypeError):
        raise UnknownRobotError(
            f"unknown robot {name!r}: expected one of {robot_names()}"
        ) from None
    return load_robot(source())
