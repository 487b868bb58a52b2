"""The factories of the registry's APF entries (:mod:`apf_mj.planners.registry`): each takes a
:class:`~apf_mj.planners.problem.Problem` and returns the planner its settings ask for.

* :func:`apf`: the paper's planner, compiled (:class:`~apf_mj.planners.compiled.FastAPFPlanner`)
  when ``settings.implementation == "fast"`` and the kernels are available
  (:func:`apf_mj.kernels.available`), else the numpy reference
  (:class:`~apf_mj.planners.apf.APFPlanner`);
* :func:`apf_khatib`: classic APF (Khatib 1985) on the same code.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .apf import APFPlanner
    from .compiled import FastAPFPlanner
    from .problem import Problem

__all__ = ["KHATIB", "apf", "apf_khatib"]

#: The settings apf-khatib replaces: FIRAS repulsion on the same critical points, no Eq. (15)
#: weights, no escape, no goal fade; the same attraction and normalised step.
KHATIB: dict[str, Any] = {
    "repulsion_profile": "firas",
    "paper_weights": False,
    "escape": False,
    "repulsion_fade_distance": 0.0,
    "gantry_field": "radial",
}


def apf(problem: Problem) -> APFPlanner | FastAPFPlanner:
    """The APF planner of ``problem`` in the implementation its settings ask for (the compiled
    one needs numba: the numpy reference stands in without it)."""
    from .. import kernels

    if problem.settings.implementation == "fast" and kernels.available():
        from .compiled import FastAPFPlanner

        return FastAPFPlanner(problem)
    from .apf import APFPlanner

    return APFPlanner(problem)


def apf_khatib(problem: Problem) -> APFPlanner | FastAPFPlanner:
    """Classic APF (Khatib 1985): :func:`apf` with the settings of :data:`KHATIB`."""
    return apf(replace(problem, settings=replace(problem.settings, **KHATIB)))
