"""Planner and simulation settings: frozen dataclasses, validated, with the defaults in one place.

Scenario files set any of these fields in their ``[planner]`` and ``[simulation]`` tables; what a
file leaves out takes the default below. Each field's comment says its unit and where the paper
uses it.

Every field is bounded (:data:`PLANNER_BOUNDS`, :data:`SIMULATION_BOUNDS`), so that no value that
passes validation can exhaust memory, hang or overflow a run: gains and thresholds <= 1e6,
distances <= 100 m, ``sample_spacing`` >= 1 mm, ``step_size`` <= 1 rad, ``max_steps`` <= 1e6,
``minimum_horizon`` <= 1e4, ``escape_steps`` <= 1e5, ``max_escapes`` <= 1e4, ``ompl_budget``
<= 600 s, ``ompl_velocity_scale``, ``ompl_acceleration`` and ``ompl_jerk`` >= 0.01,
``guided_waypoint_spacing`` >= 1 mrad, ``ompl_budget * guided_max_queries`` <= 1 h (each
derived where it is defined); ``timestep`` >= 10 us, ``control_period`` <= 1 s, ``settle_time``
<= 60 s (and <= 1e5 control periods). What bounds a whole episode
(:func:`episode_budget_fault`: <= 1e7 physics steps, <= 1 h simulated) needs both tables and is
checked when a scenario is read (and by :meth:`apf_mj.scenario.Scenario.validate`).

Settings made in code are checked as they are made (``PlannerSettings(k_rep=-1)``,
``dataclasses.replace(settings, step_size=2.0)``): a bad value raises
:class:`~apf_mj.errors.ApfMjValueError` (a ValueError), ``NAME: expected ..., got ...``, the
expectation a file's error says for that key.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from .errors import ApfMjValueError

__all__ = [
    "FIELD_VARIANTS",
    "MAX_PHYSICS_STEPS",
    "MAX_SEARCH_TIME",
    "MAX_SIM_TIME",
    "PLANNER_BOUNDS",
    "PLANNER_CHOICES",
    "REPULSION_PROFILES",
    "SIMULATION_BOUNDS",
    "PlannerSettings",
    "SimulationSettings",
    "episode_budget_fault",
    "motion_budget_fault",
]

FIELD_VARIANTS = ("radial", "literal")
REPULSION_PROFILES = ("continuous", "paper", "firas")
IMPLEMENTATIONS = ("fast", "reference")

_GAIN = 1e6  # upper bound of gains and thresholds: 1e308 overflows the torques
_DIST = 100.0  # [m] upper bound of distances and tolerances
#: (low, high, low_excluded) of each number field of PlannerSettings; ints include both ends.
PLANNER_BOUNDS: dict[str, tuple[float, float, bool]] = {
    "k_att_position": (0.0, _GAIN, False),
    "k_att_orientation": (0.0, _GAIN, False),
    "k_rep": (0.0, _GAIN, False),
    "influence_distance": (0.0, _DIST, True),
    "step_size": (0.0, 1.0, True),  # [rad] per planner step
    "slow_down_distance": (0.0, _DIST, True),  # divides the position error
    "slow_down_angle": (0.0, _DIST, True),  # divides the orientation error
    "repulsion_fade_distance": (0.0, _DIST, False),
    "repulsion_fade_angle": (0.0, _DIST, False),
    # >= 1 mm: the samples per capsule (~ length / spacing) stay below 500 (1e-9 took 24 GB)
    "sample_spacing": (1e-3, 1.0, False),
    "k_firas": (0.0, _GAIN, False),
    "position_tolerance": (0.0, _DIST, True),
    "orientation_tolerance": (0.0, _DIST, True),
    "max_steps": (1, 1_000_000, False),
    "minimum_horizon": (3, 10_000, False),  # the window holds minimum_horizon configurations
    "minimum_threshold": (0.0, _GAIN, True),
    "escape_steps": (1, 100_000, False),
    "escape_gain": (0.0, _GAIN, False),
    "max_escapes": (1, 10_000, False),
    "mink_position_cost": (0.0, _GAIN, False),
    "mink_orientation_cost": (0.0, _GAIN, False),
    "mink_min_distance": (0.0, _DIST, False),
    "mink_detection_distance": (0.0, _DIST, False),
    "floor_influence_distance": (0.0, _DIST, True),  # divides the floor clearance
    "floor_height": (-100.0, 100.0, False),  # [m] in the base frame
    "k_joint_limit": (0.0, _GAIN, False),
    "joint_limit_distance": (0.0, 10.0, True),  # [rad] divides the distance to a limit
    "self_influence_distance": (0.0, _DIST, True),  # divides the self clearance
    "null_space_gain": (0.0, _GAIN, False),
    "moving_lookahead": (0.0, 10.0, False),  # [s]
    # the ompl baseline (apf_mj/global_planning): its search time, margin, seed and motion limits
    "ompl_budget": (0.0, 600.0, True),  # [s] of RRT-Connect search per query
    "ompl_margin": (0.0, 1.0, False),  # [m]
    "ompl_goal_margin": (0.0, 1.0, False),  # [m] (the zone keeps min(this, ompl_margin))
    "ompl_goal_radius": (0.0, 1.0, False),  # [m] of link motion from a goal configuration
    "ompl_seed": (1, 2**31 - 1, False),  # OMPL's RNG seed (> 0)
    # The ompl baseline's motion limits, bounded below so that one rest-to-rest motion across
    # the longest joint travel of any robot (D = 4 pi rad, a UR joint's whole range) at the
    # slowest joint speed of any robot (the iiwa's 98 deg/s = 1.71 rad/s) fits well within an
    # episode's simulated time (MAX_SIM_TIME, 1 h), each limit alone:
    #   velocity: D / (0.01 * 1.71 rad/s) = 735 s;
    #   acceleration (bang-bang, T = 2 sqrt(D / a)): 2 sqrt(4 pi / 0.01) = 71 s;
    #   jerk (T = (32 D / j)^(1/3)): (32 * 4 pi / 0.01)^(1/3) = 34 s;
    # together at most 840 s, under a quarter of the hour. (1e-6 ran for over 120 s at 2.4 GB,
    # 1e-300 raised ruckig's RuckigError.) Whatever the limits, the timed path is sampled for at
    # most max_steps control ticks (those an episode can play; <= 1e6 x 7 joints x 8 bytes =
    # 56 MB): apf_mj/planners/ompl_baseline.py.
    "ompl_velocity_scale": (1e-2, 1.0, False),  # of the robot's joint speed limits
    "ompl_acceleration": (1e-2, 1000.0, False),  # [rad/s^2]
    "ompl_jerk": (1e-2, 1e5, False),  # [rad/s^3]
    "guided_k_att_joint": (0.0, 1e6, True),
    # >= 1 mrad: the oracle's simplified path is a few straight segments, each at most the
    # joint space's diagonal (sqrt(7) * 4 pi = 33 rad); even 1000 rad of path is 1e6 waypoints
    # (~170 MB of numpy rows) at 1 mrad, and apf_mj/planners/guided.py caps a path at
    # MAX_GUIDED_WAYPOINTS whatever its length (1e-9 raised MemoryError at 3.5 GB).
    "guided_waypoint_spacing": (1e-3, 1.0, False),  # [rad]
    "guided_advance": (0.0, 1.0, True),  # [rad]
    "guided_handover": (0.0, 1.0, True),  # [rad]
    # 0: apf-guided never asks the oracle (the paper's APF with its escape)
    "guided_max_queries": (0, 1000, False),
}
#: [s] of OMPL search an apf-guided episode may spend at most: ompl_budget * guided_max_queries
#: (each query searches up to ompl_budget per rung, more after a timeout, the budgets granted
#: summing to at most this product: apf_mj/planners/guided.py). As long as the longest
#: episode's simulated time (MAX_SIM_TIME); the bounds alone allowed 600 s * 1000 queries, a week.
MAX_SEARCH_TIME = 3600.0
#: (low, high, low_excluded) of each field of SimulationSettings [s].
SIMULATION_BOUNDS: dict[str, tuple[float, float, bool]] = {
    "timestep": (1e-5, 1.0, False),
    "control_period": (0.0, 1.0, True),
    "settle_time": (0.0, 60.0, False),
}
#: Settling lasts at most this many control periods.
MAX_SETTLE_TICKS = 100_000
#: An episode may take at most this many physics steps:
#: (max_steps * control_period + settle_time) / timestep.
MAX_PHYSICS_STEPS = 10_000_000
#: ... and simulate at most this long [s]: max_steps * control_period + settle_time.
MAX_SIM_TIME = 3600.0


#: The choices of each string field of PlannerSettings but ``algorithm``, whose names are the
#: planner registry's (:data:`apf_mj.planners.registry.ALGORITHMS`), checked where files are
#: read (:mod:`apf_mj.readers.planner`) and where a planner is built: the settings import no
#: planner.
PLANNER_CHOICES: dict[str, tuple[str, ...]] = {
    "repulsion_profile": REPULSION_PROFILES,
    "implementation": IMPLEMENTATIONS,
    "gantry_field": FIELD_VARIANTS,
}


#: The float settings that may be negative (within their PLANNER_BOUNDS).
SIGNED = frozenset({"floor_height"})


def _number_fault(value) -> str | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return "a number"
    if not math.isfinite(value) or value < 0:
        return "a finite number >= 0"
    return None


#: What a value of each field type of PlannerSettings must be: its type's test, which says
#: what was expected (None: it is one). The ints' ranges are PLANNER_BOUNDS'.
_TYPE_FAULTS = {
    "float": _number_fault,
    "int": lambda v: "a whole number" if isinstance(v, bool) or not isinstance(v, int) else None,
    "bool": lambda v: None if isinstance(v, bool) else "true or false",
    "str": lambda v: None,  # the choices below (and the registry's algorithm names)
}


def _check_bounds(obj, bounds: dict) -> None:
    """ApfMjValueError (a ValueError) ``name: expected ..., got ...`` for the first field outside
    its bounds."""
    for name, (lo, hi, open_lo) in bounds.items():
        value = getattr(obj, name)
        if isinstance(lo, int) and isinstance(hi, int):  # an int field
            if not lo <= value <= hi:
                raise ApfMjValueError(
                    f"{name}: expected a whole number in [{lo}, {hi}], got {value!r}"
                )
        elif not ((lo < value) if open_lo else (lo <= value)) or not value <= hi:
            lo_s = f"> {lo:g}" if open_lo else f">= {lo:g}"
            raise ApfMjValueError(f"{name}: expected a number {lo_s} and <= {hi:g}, got {value!r}")


@dataclass(frozen=True)
class PlannerSettings:
    """Settings of the APF planner (Section 2.2). Units in brackets."""

    algorithm: str = "apf"  # "apf" (the paper's), "apf-khatib" (classic APF), "mink" (diff. IK)
    implementation: str = "fast"  # "fast" (numba-compiled step) or "reference" (numpy)

    k_att_position: float = 1.0  # k_att,p of Eq. (8) [1/m of force per m]
    k_att_orientation: float = 0.5  # k_att,o of Eq. (9)
    k_rep: float = 0.002  # k_rep of Eqs. (12), (20)-(24)
    influence_distance: float = 0.1  # [m] rho_0: a link point nearer than this is critical
    step_size: float = 0.01  # [rad] C of Eq. (16): the largest joint step
    slow_down_distance: float = 0.05  # [m] the step shrinks linearly below this position error
    slow_down_angle: float = 0.2  # [rad] ... and below this orientation error
    # Near the goal the repulsion is faded by min(1, max(e_p / d_f, e_o / a_f))^2 (0 disables):
    repulsion_fade_distance: float = 0.3  # [m] d_f
    repulsion_fade_angle: float = 0.3  # [rad] a_f
    sample_spacing: float = 0.025  # [m] between samples along each capsule axis (>= 2 each)
    # "continuous": the fields' forces times (1 - |dX| / influence_distance), so they vanish at
    # the influence boundary; "paper": k_rep/|dX| as printed, which jumps there; "firas":
    # Khatib's eta (1/|dX| - 1/rho_0) / |dX|^2 with eta = k_firas (the apf-khatib baseline).
    repulsion_profile: str = "continuous"
    paper_weights: bool = True  # alpha_rep of Eq. (15); false: alpha_rep = 1
    k_firas: float = 5e-6  # eta of the FIRAS profile
    gantry_field: str = "radial"  # "radial" (symmetric) or "literal" (Eqs. (20), (24) as printed)
    position_tolerance: float = 0.005  # [m]
    orientation_tolerance: float = 0.02  # [rad]
    max_steps: int = 4000
    escape: bool = True  # add the perpendicular escape force (Section 3)
    minimum_horizon: int = 40  # [steps] window of the joint-spread test for a local minimum
    minimum_threshold: float = 0.1  # trapped when |std q| over the horizon is below this
    # fraction of a straight motion's at the same mean step (see apf_mj/planner.py)
    escape_steps: int = 60  # [steps] how long the escape force acts once triggered
    escape_gain: float = 1.0  # escape force magnitude relative to |F_att|
    max_escapes: int = 10
    # mink baseline: FrameTask gains and the collision-avoidance limit (see apf_mj/planners/mink.py)
    mink_position_cost: float = 1.0
    mink_orientation_cost: float = 0.5
    mink_min_distance: float = 0.01  # [m] minimum_distance_from_collisions
    mink_detection_distance: float = 0.1  # [m] collision_detection_distance
    avoid_floor: bool = True  # repel links 2..n from the floor plane z = 0 too ...
    floor_influence_distance: float = 0.03  # [m] ... within this clearance
    # [m] the floor plane's height in the base frame: MuJoCo's floor, the planner's floor field
    # and the validity checker's floor all sit there (below 0: an arm on a pedestal, as
    # MotionBenchMaker's UR5 at -0.9144 m)
    floor_height: float = 0.0
    # Joint limits (docs/planner.md, "Joint limits"): a joint within rho_q of a limit of its
    # range is pushed back by k_q (1/d - 1/rho_q), Eq. (12) in joint space (k_q = 0: clamp only)
    k_joint_limit: float = 0.01  # k_q
    joint_limit_distance: float = 0.2  # [rad] rho_q
    # Self-collision (docs/planner.md, "Self-collision"): the robot's self-collision pairs repel
    # each other within this clearance, with k_rep and the repulsion profile
    self_collision: bool = True
    self_influence_distance: float = 0.02  # [m] rho_s
    # Redundant arms (more than 6 joints; docs/planner.md, "Redundancy"): the repulsion and
    # joint-limit torques' null-space part, times this gain, is added to Eq. (14)
    null_space_gain: float = 5.0  # k_N
    # Moving obstacles (docs/moving.md): a moving obstacle's critical points have the
    # clearance they will have this long on at its velocity, d_e = d - tau max(0, v . n)
    moving_lookahead: float = 0.3  # [s] tau
    # ompl baseline (docs/global.md, "The ompl baseline"): one RRT-Connect query at reset, the path
    # simplified and time-parameterised (ruckig) within these limits, then followed tick by tick.
    ompl_budget: float = 3.0  # [s] of search work per query and rung (oracle.STATES_PER_SECOND)
    ompl_margin: float = 0.02  # [m] clearance of every checked state to obstacles and the floor
    # The goal zone (the margin's taper): a state whose links are all within ompl_goal_radius
    # of where they are at a goal configuration (the reach bound sum_j R_j |q_j - g_j|,
    # apf_mj/global_planning/validity.py), and the goal configurations themselves, keep
    # min(ompl_goal_margin, ompl_margin) instead: a goal may lie closer to an obstacle than the
    # path to it (a gantry bore's far wall).
    ompl_goal_margin: float = 0.005  # [m]
    ompl_goal_radius: float = 0.05  # [m]
    ompl_seed: int = 1  # OMPL's RNG seed: the same seed, the same path
    ompl_velocity_scale: float = 0.3  # joint speeds <= this fraction of robot.velocity_limits
    ompl_acceleration: float = 2.0  # [rad/s^2] per joint
    ompl_jerk: float = 20.0  # [rad/s^3] per joint
    # apf-guided (apf_mj/planners/guided.py): the oracle's path as joint-space waypoints
    guided_k_att_joint: float = 10.0  # k_j of the waypoint attraction T_att = k_j (q_w - q)
    guided_waypoint_spacing: float = 0.1  # [rad] largest gap between waypoints
    guided_advance: float = 0.05  # [rad] a waypoint this near gives way to the next
    guided_handover: float = 0.1  # [rad] this near the path's end: the path followed directly
    guided_max_queries: int = 5  # oracle queries per episode at most

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            fault = _TYPE_FAULTS[getattr(f.type, "__name__", f.type)](value)
            if f.name in SIGNED and fault == "a finite number >= 0" and math.isfinite(value):
                fault = None  # a height may be below the base: PLANNER_BOUNDS bound it
            if fault is not None:
                raise ApfMjValueError(f"{f.name}: expected {fault}, got {value!r}")
        for name, choices in PLANNER_CHOICES.items():
            if getattr(self, name) not in choices:
                raise ApfMjValueError(
                    f"{name}: expected one of {list(choices)}, got {getattr(self, name)!r}"
                )
        _check_bounds(self, PLANNER_BOUNDS)
        search = self.ompl_budget * self.guided_max_queries
        if search > MAX_SEARCH_TIME:
            raise ApfMjValueError(
                f"guided_max_queries: expected ompl_budget * guided_max_queries <= "
                f"{MAX_SEARCH_TIME:g} s of OMPL search per episode (it is {search:g} s), "
                f"got {self.guided_max_queries!r}"
            )

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class SimulationSettings:
    """How an episode is simulated."""

    timestep: float = 0.002  # [s] MuJoCo physics timestep
    control_period: float = 0.008  # [s] one planner step per control tick (125 Hz, as a UR CB3)
    settle_time: float = 0.5  # [s] of physics after the planner stops, for the servos to settle

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ApfMjValueError(f"{f.name}: expected a number, got {value!r}")
            if not math.isfinite(value) or value < 0:
                raise ApfMjValueError(f"{f.name}: expected a finite number >= 0, got {value!r}")
        _check_bounds(self, SIMULATION_BOUNDS)
        ratio = self.control_period / self.timestep
        if self.control_period <= 0 or abs(ratio - round(ratio)) > 1e-9:
            raise ApfMjValueError(
                "control_period: expected a positive whole multiple of timestep "
                f"({self.timestep}), got {self.control_period!r}"
            )
        if self.settle_time / self.control_period > MAX_SETTLE_TICKS:
            raise ApfMjValueError(
                f"settle_time: expected at most {MAX_SETTLE_TICKS} control periods "
                f"({MAX_SETTLE_TICKS * self.control_period:g} s), got {self.settle_time!r}"
            )

    @property
    def substeps(self) -> int:
        """Physics steps per control tick."""
        return round(self.control_period / self.timestep)

    def to_dict(self) -> dict:
        return asdict(self)


def episode_budget_fault(planner: PlannerSettings, simulation: SimulationSettings):
    """Why an episode of these settings would run too long, as (key, expected, got), or None.

    Bounds (both need the two tables): at most :data:`MAX_PHYSICS_STEPS` physics steps,
    (max_steps * control_period + settle_time) / timestep, and at most :data:`MAX_SIM_TIME`
    simulated seconds, max_steps * control_period + settle_time.
    """
    sim_time = planner.max_steps * simulation.control_period + simulation.settle_time
    steps = planner.max_steps * simulation.substeps + simulation.settle_time / simulation.timestep
    what = "planner.max_steps * simulation.control_period + simulation.settle_time"
    if sim_time > MAX_SIM_TIME:
        return (
            "planner.max_steps",
            f"{what} <= {MAX_SIM_TIME:g} s of simulated time (it is {sim_time:g} s)",
            planner.max_steps,
        )
    if steps > MAX_PHYSICS_STEPS:
        return (
            "simulation.timestep",
            f"({what}) / simulation.timestep <= {MAX_PHYSICS_STEPS:g} physics steps "
            f"(it is {steps:g})",
            simulation.timestep,
        )
    return None


def motion_budget_fault(duration: float, planner: PlannerSettings, simulation: SimulationSettings):
    """Why an episode of these settings would stop before its paths end (``duration`` [s], the
    last path's end: :attr:`apf_mj.scenario.Scenario.motion_duration`), as (key, expected,
    got), or None. The goal counts as reached at a tick that starts once every path has ended,
    and the last tick starts at ``(max_steps - 1) * control_period``, which must reach it."""
    last = (planner.max_steps - 1) * simulation.control_period
    if duration > last + 1e-9:
        return (
            "planner.max_steps",
            f"enough control ticks for the paths, which end at t = {duration:g} s (the last "
            f"tick starts at (max_steps - 1) * control_period = {last:g} s)",
            planner.max_steps,
        )
    return None
