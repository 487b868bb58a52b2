"""Planner and simulation settings: frozen dataclasses, validated, with the defaults in one place.

Scenario files set any of these fields in their ``[planner]`` and ``[simulation]`` tables; what a
file leaves out takes the default below. Each field's comment says its unit and where the paper
uses it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

__all__ = ["FIELD_VARIANTS", "REPULSION_PROFILES", "PlannerSettings", "SimulationSettings"]

FIELD_VARIANTS = ("radial", "literal")
REPULSION_PROFILES = ("continuous", "paper", "firas")
ALGORITHMS = ("apf", "apf-khatib", "mink")
IMPLEMENTATIONS = ("fast", "reference")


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
    # mink baseline: FrameTask gains and the collision-avoidance limit (see mink_planner.py)
    mink_position_cost: float = 1.0
    mink_orientation_cost: float = 0.5
    mink_min_distance: float = 0.01  # [m] minimum_distance_from_collisions
    mink_detection_distance: float = 0.1  # [m] collision_detection_distance
    avoid_floor: bool = True  # repel links 2-6 from the floor plane z = 0 too ...
    floor_influence_distance: float = 0.03  # [m] ... within this clearance

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type in ("float", float):
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ValueError(f"{f.name}: expected a number, got {value!r}")
                if not math.isfinite(value) or value < 0:
                    raise ValueError(f"{f.name}: expected a finite number >= 0, got {value!r}")
            elif f.type in ("int", int):
                if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                    raise ValueError(f"{f.name}: expected a whole number >= 1, got {value!r}")
            elif f.type in ("bool", bool):
                if not isinstance(value, bool):
                    raise ValueError(f"{f.name}: expected true or false, got {value!r}")
        if self.repulsion_profile not in REPULSION_PROFILES:
            raise ValueError(
                f"repulsion_profile: expected one of {list(REPULSION_PROFILES)}, "
                f"got {self.repulsion_profile!r}"
            )
        for name, choices in (("algorithm", ALGORITHMS), ("implementation", IMPLEMENTATIONS)):
            if getattr(self, name) not in choices:
                raise ValueError(
                    f"{name}: expected one of {list(choices)}, got {getattr(self, name)!r}"
                )
        if self.gantry_field not in FIELD_VARIANTS:
            raise ValueError(
                f"gantry_field: expected one of {list(FIELD_VARIANTS)}, got {self.gantry_field!r}"
            )
        for name in (
            "step_size",
            "influence_distance",
            "position_tolerance",
            "orientation_tolerance",
            "minimum_threshold",
        ):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name}: expected a number > 0, got {getattr(self, name)!r}")
        if self.minimum_horizon < 3:
            raise ValueError("minimum_horizon: expected a whole number >= 3")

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
                raise ValueError(f"{f.name}: expected a number, got {value!r}")
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"{f.name}: expected a finite number >= 0, got {value!r}")
        if self.timestep <= 0:
            raise ValueError(f"timestep: expected a number > 0, got {self.timestep!r}")
        ratio = self.control_period / self.timestep
        if self.control_period <= 0 or abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(
                "control_period: expected a positive whole multiple of timestep "
                f"({self.timestep}), got {self.control_period!r}"
            )

    @property
    def substeps(self) -> int:
        """Physics steps per control tick."""
        return round(self.control_period / self.timestep)

    def to_dict(self) -> dict:
        return asdict(self)
