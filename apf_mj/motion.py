"""What moves in a scenario: the goal along its ``[goal_path]``, obstacles along their ``path``.

A :class:`Motion` answers, for a time t [s] of an episode, where the goal is (:meth:`Motion.goal`),
where each obstacle is (:meth:`Motion.obstacle`) and how fast it moves (:meth:`Motion.velocity`).
The episode (:mod:`apf_mj.episode`) asks it at every control tick and hands the answers to the
planner (``set_goal``, ``set_obstacle``); the scene (:mod:`apf_mj.scene`) moves the obstacles'
mocap bodies at every physics step, so MuJoCo's contacts judge the real moving geometry.

An obstacle at time t is the scenario's obstacle with its ``center`` (and, when its path gives
orientations, its ``quat``) replaced by the path's (:func:`obstacle_at`); every other parameter
(a radius, a box's size) stays. Paths hold their first waypoint before it and their last after it
(:mod:`apf_mj.paths`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .obstacles import Obstacle
from .paths import Path3
from .pose import Pose

if TYPE_CHECKING:
    from .scenario import Scenario

__all__ = ["Motion", "body_quat", "obstacle_at"]


def obstacle_at(obstacle: Obstacle, path: Path3, t: float) -> Obstacle:
    """``obstacle`` moved to where ``path`` has it at time t [s] (its centre; its orientation
    too when the path gives orientations): :meth:`~apf_mj.obstacles.Obstacle.moved`."""
    return obstacle.moved(path.position(t), path.quat(t) if path.oriented else None)


def body_quat(obstacle: Obstacle) -> np.ndarray:
    """The orientation (w, x, y, z) of ``obstacle``'s MuJoCo body (the identity for a sphere)."""
    for name in ("body_quat", "quat"):
        v = getattr(obstacle, name, None)
        if callable(v):
            v = v()
        if v is not None:
            return np.asarray(v, dtype=float)
    return np.array([1.0, 0.0, 0.0, 0.0])


class Motion:
    """The moving parts of ``scenario`` (see the module docstring).

    Attributes:
        moving: indices of the obstacles that have a path.
        duration: when the last path ends [s] (0: nothing moves).
    """

    def __init__(self, scenario: Scenario) -> None:
        self.base_goal: Pose = scenario.goal
        self.goal_path: Path3 | None = scenario.goal_path
        self.base = tuple(scenario.obstacles)
        paths = tuple(scenario.obstacle_paths) or (None,) * len(self.base)
        self.paths: tuple[Path3 | None, ...] = paths
        self.moving = tuple(i for i, p in enumerate(paths) if p is not None)
        self.duration = float(scenario.motion_duration)

    @property
    def active(self) -> bool:
        """Whether anything moves."""
        return self.goal_path is not None or bool(self.moving)

    def goal(self, t: float) -> Pose:
        """The goal pose at time t (the scenario's fixed goal without a goal path)."""
        return self.base_goal if self.goal_path is None else self.goal_path.pose(t)

    def goal_position(self, t: float) -> np.ndarray:
        """The goal position at time t [m], shape (3,)."""
        if self.goal_path is None:
            return np.asarray(self.base_goal.position, dtype=float)
        return self.goal_path.position(t)

    def goal_quat(self, t: float) -> np.ndarray:
        """The goal orientation at time t, a unit quaternion (w, x, y, z)."""
        if self.goal_path is None:
            return np.asarray(self.base_goal.quat, dtype=float)
        return self.goal_path.quat(t)

    def obstacle(self, i: int, t: float) -> Obstacle:
        """Obstacle i at time t."""
        path = self.paths[i]
        return self.base[i] if path is None else obstacle_at(self.base[i], path, t)

    def obstacles(self, t: float) -> tuple[Obstacle, ...]:
        """Every obstacle at time t."""
        return tuple(self.obstacle(i, t) for i in range(len(self.base)))

    def velocity(self, i: int, t: float) -> np.ndarray:
        """Obstacle i's linear velocity at time t [m/s], shape (3,) (zero when it stands)."""
        path = self.paths[i]
        return np.zeros(3) if path is None else path.velocity(t)

    def centers(self, t: float) -> np.ndarray:
        """Every obstacle's centre at time t [m], shape (k, 3) (the trajectory's columns)."""
        out = np.empty((len(self.base), 3))
        for i, o in enumerate(self.base):
            path = self.paths[i]
            out[i] = getattr(o, "center", (np.nan,) * 3) if path is None else path.position(t)
        return out
