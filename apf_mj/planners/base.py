"""What every planner shares: the :class:`Planner` interface, :class:`StepInfo`, and the table
of repulsive fields the APF planners act on.

A planner plans in joint space, one step at a time, from the configuration it was reset to; the
episode loop (:mod:`apf_mj.episode`) sends each step's ``q`` to the position servos.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..checks import check_index, check_vector
from ..errors import ApfMjTypeError
from ..fields import RepulsiveField, make_field
from ..obstacles import Floor, Obstacle
from ..settings import PlannerSettings

__all__ = ["Planner", "PlannerField", "StepInfo", "check_obstacle_update", "field_table"]


@dataclass
class StepInfo:
    """What one planner step saw and did."""

    q: np.ndarray  # q_{n+1} [rad], shape (njoints,)
    position_error: float  # [m], at q_n
    orientation_error: float  # [rad], at q_n
    reached: bool  # q_n is within both tolerances (q_{n+1} = q_n then)
    n_critical: int
    min_clearance: float  # smallest sampled surface clearance at q_n [m] (inf: no obstacle)
    local_minimum: bool = False  # a local minimum was detected at this step
    escaping: bool = False  # the escape force acted at this step
    escape_started: bool = False  # ... and this step started a new escape
    trapped: bool = False  # a local minimum that can no longer be escaped: the planner gives up
    self_clearance: float = float("inf")  # smallest self-collision clearance at q_n [m]
    n_moving: int = 0  # critical points of moving obstacles (counted in n_critical too)


@runtime_checkable
class Planner(Protocol):
    """The interface of every planner (apf in both implementations, apf-khatib, mink, ompl).

    A planner that gives up for a reason other than a local minimum (the ompl baseline: no path)
    may say why in an attribute ``trap_reason`` (a sentence); the episode reports it.
    """

    q: np.ndarray  # the planner's joint configuration [rad], shape (njoints,)

    def reset(self, q0) -> None:
        """Start planning from q0 [rad] (clamped to the joint ranges)."""

    def step(self) -> StepInfo:
        """One step from ``q``; advances ``q`` unless the goal is reached."""

    def set_goal(self, goal) -> None:
        """Plan toward ``goal`` (a TCP :class:`~apf_mj.pose.Pose`) from the next step on."""

    def set_obstacle(self, index: int, obstacle, velocity=None) -> None:
        """Obstacle ``index`` is now ``obstacle`` (moved), moving at ``velocity`` [m/s]."""

    @property
    def local_minima(self) -> int:
        """Local minima detected since the last reset."""

    @property
    def escapes(self) -> int:
        """Escape forces started since the last reset."""


def check_obstacle_update(obstacles, index: int, obstacle, velocity) -> np.ndarray:
    """Check a planner's ``set_obstacle(index, obstacle, velocity)``; returns the velocity as a
    float array (3,) [m/s] (zeros for None). ApfMjIndexError (an IndexError and a ValueError),
    ApfMjTypeError or ApfMjValueError otherwise (:mod:`apf_mj.checks`)."""
    check_index(index, len(obstacles), "obstacle index", "obstacles")
    if type(obstacle) is not type(obstacles[index]):
        raise ApfMjTypeError(
            f"obstacle {index} is a {type(obstacles[index]).__name__}, got "
            f"{type(obstacle).__name__}"
        )
    if velocity is None:
        return np.zeros(3)
    return check_vector(velocity, "velocity", 3, " [m/s]")


@dataclass(frozen=True)
class PlannerField:
    """One repulsive field the APF planner acts on.

    Attributes:
        obstacle: its obstacle (a scenario obstacle, or the floor).
        field: the repulsive field (apf_mj.fields).
        influence: rho_0 [m], the distance below which a link point is critical.
        links: which links (1..n) it acts on, booleans, shape (n,).
        counts: whether it counts for the reported clearance (the obstacles, not the floor).
    """

    obstacle: Obstacle
    field: RepulsiveField
    influence: float
    links: np.ndarray
    counts: bool

    def packed(self) -> np.ndarray:
        """This field as a :data:`apf_mj.kernels.layout.FIELD` record (the compiled planner)."""
        from ..fields import LiteralGantryField
        from ..kernels.layout import pack_field

        return pack_field(
            self.obstacle,
            literal=isinstance(self.field, LiteralGantryField),
            influence=self.influence,
            links=self.links,
            counts=self.counts,
        )


def field_table(obstacles, settings: PlannerSettings, njoints: int) -> list[PlannerField]:
    """The scenario's obstacles' fields (influence ``influence_distance``, every link), then the
    floor's with ``avoid_floor`` (influence ``floor_influence_distance``; not on link 1: the
    shoulder turns about the vertical axis and cannot move away from the floor)."""
    every = np.ones(njoints, dtype=bool)
    table = [
        PlannerField(
            o, make_field(o, settings.gantry_field), settings.influence_distance, every, True
        )
        for o in obstacles
    ]
    if settings.avoid_floor:
        floor = Floor(settings.floor_height)
        table.append(
            PlannerField(
                floor,
                make_field(floor),
                settings.floor_influence_distance,
                np.arange(1, njoints + 1) > 1,
                False,
            )
        )
    return table
