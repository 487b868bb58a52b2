"""Planner and simulation settings: frozen dataclasses, validated, with the defaults in one place.

Scenario files set any of these fields in their ``[planner]`` and ``[simulation]`` tables; what a
file leaves out takes the default below. Each field's comment says its unit and where the paper
uses it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

__all__ = ["PlannerSettings", "SimulationSettings", "FIELD_VARIANTS"]

FIELD_VARIANTS = ("radial", "literal")


@dataclass(frozen=True)
class PlannerSettings:
    """Settings of the APF planner (Section 2.2). Units in brackets."""

    k_att_position: float = 1.0  # k_att,p of Eq. (8) [1/m of force per m]
    k_att_orientation: float = 0.5  # k_att,o of Eq. (9)
    k_rep: float = 0.02  # k_rep of Eqs. (12), (20)-(24)
    influence_distance: float = 0.1  # [m] rho_0: a link point nearer than this is critical
    step_size: float = 0.01  # [rad] C of Eq. (16): the largest joint step
    slow_down_distance: float = 0.05  # [m] the step shrinks linearly below this goal error
    points_per_capsule: int = 8  # samples along each capsule axis for the critical points
    gantry_field: str = "radial"  # "radial" (symmetric) or "literal" (Eqs. (20), (24) as printed)
    position_tolerance: float = 0.005  # [m]
    orientation_tolerance: float = 0.02  # [rad]
    max_steps: int = 4000
    escape: bool = True  # add the perpendicular escape force (Section 3)
    minimum_horizon: int = 40  # [steps] window of the joint-spread test for a local minimum
    minimum_threshold: float = 1e-3  # [rad] std of the joints over the horizon below this
    escape_steps: int = 60  # [steps] how long the escape force acts once triggered
    escape_gain: float = 1.0  # escape force magnitude relative to |F_att|
    max_escapes: int = 10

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
        if self.points_per_capsule < 2:
            raise ValueError("points_per_capsule: expected a whole number >= 2")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class SimulationSettings:
    """How an episode is simulated."""

    timestep: float = 0.002  # [s] MuJoCo physics timestep
    control_period: float = 0.002  # [s] one planner step per control tick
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
