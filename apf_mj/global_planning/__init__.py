"""Global planning: a collision-free joint-space path to any arm configuration at the goal pose.

One concept per module:

* :mod:`.validity`: the validity checker (clearance margin to the obstacles and the floor, exact
  in MuJoCo's own geometry, with a goal zone of smaller margin near the goal configurations;
  joint ranges; straight motions at a resolution that bounds every link point's displacement),
  on the compiled kernels of :mod:`apf_mj.kernels.validity`;
* :mod:`.oracle`: the feasibility oracle (``feasible`` with a path, ``infeasible`` with a reason,
  or ``unknown``), one RRT-Connect query of OMPL to every collision-free IK solution, and down
  the clearance ladder (:data:`~.oracle.LADDER`: 2 cm, 1 cm, 5 mm) for the sweeps' labels;
* :mod:`.trajectory`: following a path in time within joint speed, acceleration and jerk limits
  (ruckig).

The ``ompl`` planner (:mod:`apf_mj.planners.ompl_baseline`) and ``apf-mj feasible`` use them.
OMPL and ruckig are the optional extra ``[plan]`` (``pip install 'apf-mj[plan]'``); the checker
needs neither.
"""

from .oracle import ANSWERS, Feasibility, check_feasibility, goal_configurations, solve
from .trajectory import TimedPath, time_parameterise
from .validity import ValidityChecker, reach_bounds

__all__ = [
    "ANSWERS",
    "Feasibility",
    "TimedPath",
    "ValidityChecker",
    "check_feasibility",
    "goal_configurations",
    "reach_bounds",
    "solve",
    "time_parameterise",
]
