"""Teleoperation: the goal is a marker in the scene that someone moves, the arm follows it.

``apf-mj view SCENARIO --teleop`` opens MuJoCo's viewer on a scene with a mocap body ``goal``
(:func:`apf_mj.scene.build_scene` with ``goal_marker=True``). MuJoCo's viewer moves mocap
bodies with its perturbation drag: double-click the marker, then Ctrl + right drag moves it and
Ctrl + left drag turns it. Before every control tick the episode asks :class:`MarkerGoal` for
the goal: the marker's pose once it has moved, which the planner then tracks while it avoids
the obstacles (:func:`apf_mj.episode.run_episode`'s ``goal_source``). Nothing here needs a
display: the suite moves the marker itself and checks that the arm follows.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .pose import Pose
from .settings import MAX_SIM_TIME

__all__ = ["MarkerGoal", "teleop_scenario"]


class MarkerGoal:
    """A ``goal_source`` for :func:`~apf_mj.episode.run_episode`: the goal marker's pose.

    Args:
        scene: a :class:`~apf_mj.scene.Scene` with a goal marker.
        tolerance: a marker that moved less than this [m, rad of quaternion components] since
            the goal last changed leaves the goal as it is (no replanning on sensor noise).
    """

    def __init__(self, scene, tolerance: float = 1e-6):
        if scene.goal_mocap < 0:
            raise ValueError("the scene has no goal marker: build_scene(..., goal_marker=True)")
        self.scene = scene
        self.tolerance = tolerance
        self._last: tuple[np.ndarray, np.ndarray] | None = None
        self.updates = 0  # how often the goal changed

    def __call__(self, model, data) -> Pose | None:
        """The marker's pose if it moved since the goal last changed, else None."""
        mid = self.scene.goal_mocap
        p, q = data.mocap_pos[mid], data.mocap_quat[mid]
        if self._last is not None:
            lp, lq = self._last
            if np.abs(p - lp).max() <= self.tolerance and np.abs(q - lq).max() <= self.tolerance:
                return None
        self._last = (p.copy(), q.copy())
        self.updates += 1
        return self.scene.goal_marker_pose(data)


def teleop_scenario(scenario):
    """``scenario`` for a teleoperated run: as many control ticks as an episode may have (an hour
    of simulated time, :data:`~apf_mj.settings.MAX_SIM_TIME`), no settling; the goal is the
    marker's, so a ``[goal_path]`` gives way to it: the marker starts at the path's first pose
    (else at the scenario's goal). Moving obstacles keep their paths."""
    period = scenario.simulation.control_period
    steps = int(MAX_SIM_TIME / period) - 1
    goal = scenario.goal if scenario.goal_path is None else scenario.goal_path.pose(0.0)
    return replace(
        scenario,
        goal=goal,
        goal_q=None if scenario.goal_path is not None else scenario.goal_q,
        goal_path=None,
        planner=replace(scenario.planner, max_steps=steps),
        simulation=replace(scenario.simulation, settle_time=0.0),
    )
