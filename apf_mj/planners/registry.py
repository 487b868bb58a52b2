"""The planner registry: ``planner.algorithm`` names one of these, and every front end (the CLI,
sweeps, :class:`~apf_mj.servo.Servo`, :mod:`apf_mj.dm_env`) builds it through
:func:`apf_mj.planners.make_planner` from an explicit :class:`~apf_mj.planners.problem.Problem`.

Adding a planner means one module with a class whose constructor takes a ``Problem`` (see
:class:`~apf_mj.planners.base.Planner` for the interface) and one line here. The entries are
"module:attribute" strings, imported when the planner is first built, so that naming the
algorithms (settings checks, ``apf-mj list``) imports nothing heavy (no mink, no OMPL).
"""

from __future__ import annotations

__all__ = ["ALGORITHMS", "PLANNERS"]

#: algorithm name -> "module:attribute" of the factory, called as ``factory(problem)``.
PLANNERS: dict[str, str] = {
    "apf": "apf_mj.planners.factories:apf",  # the paper's planner (compiled or numpy reference)
    "apf-khatib": "apf_mj.planners.factories:apf_khatib",  # classic APF on the same code
    "mink": "apf_mj.planners.mink:MinkPlanner",  # mink's differential IK with constraints
    "ompl": "apf_mj.planners.ompl_baseline:OmplPlanner",  # a global path, followed
    "apf-guided": "apf_mj.planners.guided:GuidedAPFPlanner",  # APF guided by that path
}

#: The algorithm names, in the registry's order (``planner.algorithm``'s choices).
ALGORITHMS: tuple[str, ...] = tuple(PLANNERS)
