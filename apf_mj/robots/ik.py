"""Inverse kinematics of any registered arm: :func:`ik_all` and :func:`ik_solutions` call the
robot's own solver (:attr:`~apf_mj.robots.Robot.ik`): the UR arms' closed form
(:mod:`apf_mj.robots.ik_ur`), the iiwa's SEW one (:mod:`apf_mj.robots.ik_sew`), a file arm's
numerical one (:mod:`apf_mj.robots.ik_numeric`), which also serves any arm whose ``ik`` is None.

The closed form's names are re-exported here (:class:`URInverseKinematics`,
:class:`UnreachablePoseError`, :func:`wrap_angle`, :data:`MAX_WRIST_REACH`). This module sits
above the registry (:mod:`apf_mj.robots`), which the solvers below it never import.
"""

from __future__ import annotations

import functools

import numpy as np

from . import UR5, get_robot
from .ik_ur import (
    MAX_WRIST_REACH,
    UnreachablePoseError,
    URInverseKinematics,
    _check_pose,
    wrap_angle,
)

__all__ = [
    "MAX_WRIST_REACH",
    "URInverseKinematics",
    "UnreachablePoseError",
    "ik_all",
    "ik_solutions",
    "wrap_angle",
]


def _robot(robot):
    """The Robot ``robot`` names (a Robot, a registry name, or None: the UR5)."""
    if robot is None:
        return UR5
    return get_robot(robot) if isinstance(robot, str) else robot


@functools.lru_cache(maxsize=16)
def _numeric(robot):
    """:class:`~apf_mj.robots.ik_numeric.NumericIK` of a robot whose ``ik`` is None (with its
    tool: TCP poses)."""
    from .base import ToolIK
    from .ik_numeric import NumericIK

    bare = NumericIK(robot.chain, robot.joint_ranges, robot.flange_matrix, name=robot.name)
    return bare if robot.tool is None else ToolIK(bare, robot.tool)


def _run(pose, robot=None, **kw) -> tuple[np.ndarray, str]:
    r = _robot(robot)
    solver = r.ik
    if isinstance(solver, URInverseKinematics):
        return solver.solve(pose, **kw)
    if solver is None:  # no closed form: the numerical solver of its chain
        solver = _numeric(r)
    # Another arm's own solver: called with the pose only (the keywords are the closed form's).
    sols = np.asarray(solver(_check_pose(pose)), dtype=float).reshape(-1, r.njoints)
    return sols, "" if len(sols) else f"no inverse-kinematics solution for the {r.name}"


def ik_all(pose: np.ndarray, robot=None, *, q6_free: float = 0.0, tol: float = 1e-9) -> np.ndarray:
    """All joint solutions of a robot (default: the UR5) for one flange pose.

    Args:
        pose: ^0T_n, the 4x4 homogeneous flange transform (rotation block, position [m]).
        robot: a :class:`~apf_mj.robots.Robot` or its registry name ("ur3", "ur5", "ur10");
            None is the UR5. The UR arms use the closed form above with their DH table; a
            robot with another ``ik`` callable gets it called with the pose alone.
        q6_free: q6 [rad] used when the wrist is singular (|sin q5| < tol), where only q4 +- q6
            is determined.
        tol: numerical slack: the wrist is singular when |sin q5| < tol, cos q3 up to tol beyond
            +-1 is clipped, and the reach tests (wrist centre vs. the arm's reach [m], distance to
            the base z axis vs. d4 [m]) are relaxed by tol.

    Returns:
        Array of shape (k, 6), 0 <= k <= 8, joint angles [rad] wrapped to [-pi, pi), no two equal
        within 1e-6 rad (wrap-aware), each reproducing the pose through :func:`fk_flange` to
        < 1e-7 m and < 1e-7 in every rotation-matrix entry; sorted lexicographically after
        rounding to 1e-9 rad. Empty (shape (0, 6)) when the pose is unreachable.

    Raises:
        ValueError: pose is not a finite 4x4 array.
    """
    return _run(pose, robot, q6_free=q6_free, tol=tol)[0]


def ik_solutions(pose: np.ndarray, robot=None, **kw) -> np.ndarray:
    """Like :func:`ik_all` (same arguments), but never empty.

    Returns:
        Array of shape (k, 6), 1 <= k <= 8, joint angles [rad].

    Raises:
        UnreachablePoseError: no solution; the message says why (out of reach, no real q1, ...).
        ValueError: pose is not a finite 4x4 array.
    """
    sols, reason = _run(pose, robot, **kw)
    if len(sols) == 0:
        raise UnreachablePoseError(np.asarray(pose, dtype=float), reason)
    return sols
