"""Choosing a planner: ``planner.algorithm`` ("apf", "apf-khatib", "mink") and, for the APF
planners, ``planner.implementation`` ("fast": compiled with numba; "reference": numpy)."""

from __future__ import annotations

from dataclasses import replace

import mujoco

from .settings import PlannerSettings

__all__ = ["ALGORITHMS", "fast_kernels_support", "make_planner"]

ALGORITHMS = ("apf", "apf-khatib", "mink")


def fast_kernels_support(robot) -> bool:
    """Whether the compiled kernels (:mod:`apf_mj.fast_planner`) can run ``robot``.

    They still carry the UR5's DH table, so other robots get the numpy reference planner and
    the numpy clearance monitor (the same results, slower) until the kernels take the table from
    the :class:`~apf_mj.robots.Robot`.
    """
    from .dh import UR5_DH

    return robot.dh == UR5_DH


def make_planner(model: mujoco.MjModel, obstacles, goal, settings: PlannerSettings):
    """The planner ``settings`` asks for, on ``model``: an object with ``reset(q0)``,
    ``step() -> StepInfo``, ``q``, ``local_minima`` and ``escapes``."""
    algorithm = settings.algorithm
    if algorithm == "mink":
        from .mink_planner import MinkPlanner

        return MinkPlanner(model, obstacles, goal, settings)
    if algorithm == "apf-khatib":
        # Classic APF (Khatib 1985): FIRAS repulsion on the same critical points, no Eq. (15)
        # weights, no escape, no goal fade; the same attraction and normalised step.
        settings = replace(
            settings,
            repulsion_profile="firas",
            paper_weights=False,
            escape=False,
            repulsion_fade_distance=0.0,
            gantry_field="radial",
        )
    elif algorithm != "apf":
        raise ValueError(f"algorithm: expected one of {list(ALGORITHMS)}, got {algorithm!r}")
    if settings.implementation == "fast":
        from .fast_planner import FastAPFPlanner, numba_available
        from .robot import robot_of_model

        if numba_available() and fast_kernels_support(robot_of_model(model)):
            return FastAPFPlanner(model, obstacles, goal, settings)
    from .planner import APFPlanner

    return APFPlanner(model, obstacles, goal, settings)
