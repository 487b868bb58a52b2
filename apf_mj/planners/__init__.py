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

from ..errors import ApfMjTypeError, ApfMjValueError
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


def make_planner(problem: Problem) -> Planner:
    """The planner ``problem.settings.algorithm`` names in the registry
    (:data:`~apf_mj.planners.registry.PLANNERS`: "module:attribute", imported now), built from
    ``problem``.

    Raises:
        ApfMjValueError: the algorithm is not in the registry.
    """
    if not isinstance(problem, Problem):
        raise ApfMjTypeError(
            f"make_planner: expected a Problem (apf_mj.planners.Problem), got "
            f"{type(problem).__name__}"
        )
    algorithm = problem.settings.algorithm
    entry = PLANNERS.get(algorithm)
    if entry is None:
        raise ApfMjValueError(
            f"planner.algorithm: expected one of {list(PLANNERS)}, got {algorithm!r}"
        )
    module, _, attr = entry.partition(":")
    factory = getattr(importlib.import_module(module), attr)
    return factory(problem)
