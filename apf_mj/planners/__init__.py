"""The planners, behind one interface (:class:`Planner`), chosen by ``planner.algorithm``:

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

from dataclasses import replace

import mujoco

from ..settings import PlannerSettings, SimulationSettings
from .base import Planner, PlannerField, StepInfo, field_table

__all__ = ["ALGORITHMS", "Planner", "PlannerField", "StepInfo", "field_table", "make_planner"]

ALGORITHMS = ("apf", "apf-khatib", "mink", "ompl", "apf-guided")


def make_planner(
    model: mujoco.MjModel,
    obstacles,
    goal,
    settings: PlannerSettings,
    control_period: float = SimulationSettings.control_period,
) -> Planner:
    """The planner ``settings`` asks for, on the compiled scene ``model`` (whose robot it
    plans for), toward the flange pose ``goal`` among ``obstacles``. ``control_period`` [s] is
    the time one step stands for (only the ompl baseline, which follows a timed path, needs it)."""
    algorithm = settings.algorithm
    if algorithm == "apf-guided":
        from .guided import GuidedAPFPlanner

        return GuidedAPFPlanner(model, obstacles, goal, settings)
    if algorithm == "ompl":
        from .ompl_baseline import OmplPlanner

        return OmplPlanner(model, obstacles, goal, settings, control_period)
    if algorithm == "mink":
        from .mink import MinkPlanner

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
    from .. import kernels

    if settings.implementation == "fast" and kernels.available():
        from .compiled import FastAPFPlanner

        return FastAPFPlanner(model, obstacles, goal, settings)
    from .apf import APFPlanner

    return APFPlanner(model, obstacles, goal, settings)
