"""The planners, behind one interface (:class:`Planner`), chosen by ``planner.algorithm`` in the
registry (:mod:`.registry`) and built by :func:`make_planner` from an explicit :class:`Problem`:

* ``"apf"``: the paper's planner; ``planner.implementation`` picks :mod:`.compiled` ("fast",
  numba, the default) or :mod:`.apf` ("reference", numpy: the readable one);
* ``"apf-khatib"``: classic APF (Khatib 1985) on the same code, with FIRAS repulsion;
* ``"mink"``: mink's differential IK with collision-avoidance constraints (:mod:`.mink`);
* ``"ompl"``: a global RRT-Connect path, time-parameterised and followed (:mod:`.ompl_baseline`);
* ``"apf-guided"``: the paper's APF guided by that global path where it is trapped
  (:mod:`.guided`).

All share :class:`StepInfo` and the local-minimum detector (:mod:`apf_mj.local_minimum`).
"""

from __future__ import annotations

import importlib
from typing import Any

from ..errors import ApfMjValueError
from ..settings import SimulationSettings
from .base import Planner, PlannerField, StepInfo, field_table
from .problem import Problem
from .registry import ALGORITHMS, PLANNERS

__all__ = [
    "ALGORITHMS",
    "PLANNERS",
    "Planner",
    "PlannerField",
    "Problem",
    "StepInfo",
    "field_table",
    "make_planner",
]


def make_planner(problem: Problem | Any, *legacy: Any, **legacy_kw: Any) -> Planner:
    """The planner ``problem.settings.algorithm`` names in the registry
    (:data:`~apf_mj.planners.registry.PLANNERS`: "module:attribute", imported now), built from
    ``problem``.

    Raises:
        ApfMjValueError: the algorithm is not in the registry.
    """
    if not isinstance(problem, Problem):
        problem = _legacy_problem(problem, *legacy, **legacy_kw)
    elif legacy or legacy_kw:
        raise TypeError("make_planner(problem) takes the Problem only")
    algorithm = problem.settings.algorithm
    entry = PLANNERS.get(algorithm)
    if entry is None:
        raise ApfMjValueError(
            f"planner.algorithm: expected one of {list(PLANNERS)}, got {algorithm!r}"
        )
    module, _, attr = entry.partition(":")
    factory = getattr(importlib.import_module(module), attr)
    return factory(problem)


# legacy form: removed when the engine switches (issue 21)
def _legacy_problem(
    model,
    obstacles,
    goal,
    settings,
    control_period: float = SimulationSettings.control_period,
) -> Problem:
    """``make_planner(model, obstacles, goal, settings, control_period)``: the robot the model
    names (:func:`apf_mj.robots.mjcf.robot_of_model`)."""
    from ..robots.mjcf import robot_of_model

    return Problem(
        robot=robot_of_model(model),
        obstacles=tuple(obstacles),
        goal=goal,
        settings=settings,
        control_period=control_period,
        model=model,
    )
