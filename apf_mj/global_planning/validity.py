"""The global planner's validity checker: is a configuration, or a straight joint-space motion,
clear of every obstacle and the floor by a margin?

A configuration q is **valid** when it is inside the joint ranges, every link capsule keeps at least
``margin`` [m] from every obstacle, and links 2..n from the floor (as the APF planner's floor field:
link 1 turns about the vertical axis and cannot approach it), and the robot's self-collision pairs
(:attr:`apf_mj.robots.Robot.self_collision_pairs`) keep at least ``self_margin``
(:data:`DEFAULT_SELF_MARGIN`, 5 mm: MuJoCo checks the same pairs). The clearances are *exact in
MuJoCo's own geometry*, computed in one compiled call (:mod:`apf_mj.kernels.validity`): a capsule's
distance to the gantry's convex sector prisms, the box and sphere geoms and the floor plane is what
``mujoco.mj_geomDistance`` returns on the composed scene (to about 1e-8 m: MuJoCo stores mesh
vertices in float32), and a self pair's is the exact capsule-capsule distance. Cheap bounds decide
most capsules first (the analytic solid lies inside MuJoCo's geometry and within ``chord_error``
of it, and its distance is 1-Lipschitz along a capsule's samples); only capsules within about half
a sample spacing of the margin need the exact kernel.

**Goal zone** (:meth:`ValidityChecker.set_goal_zone`): the margin may taper near the goal. With goal
configurations g_1..g_k, a radius rho [m] and a zone margin m_g <= ``margin``, a state q with

    d(q) = min_k sum_j R_j |q_j - g_kj| <= rho

is checked at m_g, every other state at ``margin`` (the self pairs always at ``self_margin``).
R_j is :func:`reach_bounds`, so d(q) bounds how far any point of any link's surface is from where
it is at the nearest goal configuration: inside the zone, the links are within rho of their goal
placement.

A **motion** q0 -> q1 (the straight segment OMPL plans with) is valid when its states at
``N = ceil(sum_j R_j |q1_j - q0_j| / motion_step)`` equal sub-steps all are, where R_j
(:func:`reach_bounds`) bounds the distance of any link surface point from joint j's axis. A joint
step dq then moves no link point by more than sum_j R_j |dq_j| <= ``motion_step`` (1 cm by default)
between two checked states, so every configuration in between is within half of that of a checked
one: along a valid motion the exact clearance (in MuJoCo's distances) is at least
``margin - motion_step / 2``. Each checked state of a motion is checked at its own margin (the goal
zone's within it), so a motion leaving the zone is held to ``margin`` once outside.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..clearance import CapsuleSamples
from ..kinematics import Kinematics
from ..obstacles import Floor
from ..robots import Robot

__all__ = [
    "DEFAULT_MOTION_STEP",
    "DEFAULT_SELF_MARGIN",
    "DEFAULT_SPACING",
    "ValidityChecker",
    "reach_bounds",
]

#: [m] the largest displacement of any link point between two checked states of a motion.
DEFAULT_MOTION_STEP = 0.01
#: [m] the largest sample spacing along a capsule axis (at most 5 mm of the margin is lost).
DEFAULT_SPACING = 0.01
#: [m] the clearance every self-collision pair keeps in a valid configuration. Smaller than the
#: obstacle margin: the UR wrist passes within 1-2 cm of the forearm in ordinary poses (the
#: paper's Table 4 starts).
DEFAULT_SELF_MARGIN = 0.005
#: :mod:`apf_mj.kernels.validity`, imported by the first checker (numba loads then, not here).
_KV: Any = None


def reach_bounds(robot: Robot) -> np.ndarray:
    """R_j [m], j = 1..n: a bound on the distance of any point of any link capsule's surface from
    joint j's axis, over every configuration.

    A point of link l (l >= j) lies at most sum_{i=j+1..l} |t_i| + |p| + radius from the origin
    o_j of joint frame j, which is on joint j's axis: |t_i| (sqrt(a_{i-1}^2 + d_i^2) for a DH
    row) is the length of frame i's origin offset in frame i-1 (whatever the joint angles), |p|
    the capsule end's distance from frame l's origin. Shape (n,).
    """
    n = robot.njoints
    assert robot.chain is not None
    offset = robot.chain.offset_lengths()
    out = np.zeros(n)
    for c in robot.capsules:
        tip = max(np.linalg.norm(c.p0), np.linalg.norm(c.p1)) + c.radius
        for j in range(1, c.link + 1):  # joints 1..link move this capsule
            # frames j+1..link: DH rows j..link-1 (0-based)
            r = tip + float(offset[j : c.link].sum())
            out[j - 1] = max(out[j - 1], r)
    return out


class ValidityChecker:
    """The validity of configurations and motions of one robot among ``obstacles`` (and the
    floor), with a clearance ``margin`` [m]; see the module docstring.

    Args:
        kin: the robot's kinematics on a compiled model (a scene's, or the robot's own:
            :meth:`for_robot`); the joint ranges are the model's.
        obstacles: the scenario's obstacles.
        margin: [m] the clearance every valid configuration keeps.
        spacing: [m] the largest sample spacing along a capsule axis (of the cheap bounds;
            the answers are exact whatever it is).
        motion_step: [m] the largest displacement of a link point between checked states.
        self_margin: [m] the clearance every self-collision pair keeps (None: no
            self-collision check).
        floor_height: [m] the floor plane's height (the scenario's ``planner.floor_height``).

    Attributes:
        reach: R_j of :func:`reach_bounds` [m], shape (n,).
        allowance: [m] per obstacle, then the floor: how far MuJoCo's geometry of it reaches
            beyond the exact analytic solid (the gantry's ``chord_error``), used by the cheap
            bounds that decide most capsules before the exact kernel.
        q_min, q_max: the joint ranges [rad].
        states_checked: configurations evaluated so far (states and motions' states).
    """

    def __init__(
        self,
        kin: Kinematics,
        obstacles=(),
        *,
        margin: float,
        spacing: float = DEFAULT_SPACING,
        motion_step: float = DEFAULT_MOTION_STEP,
        self_margin: float | None = DEFAULT_SELF_MARGIN,
        floor_height: float = 0.0,
    ):
        global _KV
        from ..kernels import validity as kernels
        from ..kernels.layout import (
            pack_capsules,
            pack_field,
            pack_joints,
            pack_samples,
            pack_self_pairs,
        )

        for name, v in (("margin", margin), ("spacing", spacing), ("motion_step", motion_step)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{name}: expected a finite number, got {v!r}")
        if margin < 0 or spacing <= 0 or motion_step <= 0:
            raise ValueError("margin must be >= 0, spacing and motion_step > 0 [m]")
        _KV = kernels  # the hot calls below skip an import statement each
        robot = kin.robot
        self.robot = robot
        self.kin = kin
        self.obstacles = tuple(obstacles)
        self.margin = float(margin)
        self.motion_step = float(motion_step)
        self.njoints = robot.njoints
        samples = CapsuleSamples(kin, spacing)
        every = np.ones(robot.njoints, dtype=bool)
        not_first = np.arange(1, robot.njoints + 1) > 1
        self._joints = pack_joints(robot, kin.model)
        self._capsules = pack_capsules(kin)
        self._samples = pack_samples(samples)
        self._half = np.ascontiguousarray(samples.half_spacing, dtype=float)
        self._first = np.append(samples.starts, len(samples)).astype(np.int64)
        self._fields = np.array(
            [
                pack_field(o, literal=False, influence=1.0, links=every, counts=True)
                for o in obstacles
            ]
            + [
                pack_field(
                    Floor(floor_height), literal=False, influence=1.0, links=not_first, counts=False
                )
            ]
        )
        # MuJoCo's collision geometry may add material (the gantry's prisms: chord_error)
        self.allowance = np.array(
            [float(getattr(o, "chord_error", 0.0)) for o in self.obstacles] + [0.0]
        )
        self._pairs = pack_self_pairs(robot, kin, self_margin is not None)
        self.self_margin = 0.0 if self_margin is None else float(self_margin)
        self.reach = reach_bounds(robot)
        self._zone: tuple[np.ndarray, float, float] | None = None
        self._set_args(np.zeros((0, robot.njoints)), 0.0, self.margin)
        self.q_min = self._joints["q_min"].copy()
        self.q_max = self._joints["q_max"].copy()
        self.states_checked = 0
        self.motion_valid(self.q_min, self.q_min)  # compile (or load) the kernels now
        self.nearest(self.q_min)
        self.is_valid(self.q_min)
        self.states_checked = 0

    def _set_args(self, goals: np.ndarray, radius: float, margin: float) -> None:
        self._args = (
            self._joints,
            self._capsules,
            self._samples,
            self._first,
            self._fields,
            self.allowance,
            self._half,
            self._pairs,
            self.self_margin,
            self.reach,
            np.ascontiguousarray(goals, dtype=float),
            float(radius),
            float(margin),
        )

    @classmethod
    def for_robot(cls, robot: Robot, obstacles=(), **kw) -> ValidityChecker:
        """A checker on ``robot``'s own model (no scene needed)."""
        from ..robots.mjcf import robot_spec

        model = robot_spec(robot).compile()
        return cls(Kinematics(model, robot), obstacles, **kw)

    # ---- the goal zone ------------------------------------------------------------------------
    def set_goal_zone(self, goals, radius: float = 0.0, margin: float | None = None) -> None:
        """Check the states near ``goals`` at a smaller obstacle margin (see the module
        docstring): a state q with d(q) = min_k sum_j R_j |q_j - g_kj| <= ``radius`` is valid
        when it keeps ``margin`` [m] (<= :attr:`margin`) from every obstacle and the floor,
        every other state :attr:`margin`; the self pairs keep :attr:`self_margin` everywhere.
        :meth:`is_valid`, :meth:`motion_valid` (each interpolated state at its own margin),
        :meth:`path_valid` and :meth:`margin_at` honour it, in the compiled kernels.

        Args:
            goals: goal configurations [rad], shape (k, n) or (n,) for one; None clears the
                zone (every state at :attr:`margin`).
            radius: [m] the zone's reach-metric radius, finite and >= 0.
            margin: [m] the zone's margin, finite, in [0, :attr:`margin`] (needed with goals).

        Raises:
            ValueError: on a bad shape, a non-finite value or an out-of-range radius or margin.
        """
        n = self.njoints
        if goals is None:
            self._zone = None
            self._set_args(np.zeros((0, n)), 0.0, self.margin)
            return
        g = np.array(goals, dtype=float)
        if g.ndim == 1:
            g = g[None, :]
        if g.ndim != 2 or g.shape[1] != n or g.shape[0] == 0:
            raise ValueError(f"goal zone: goals must have shape (k, {n}), got {np.shape(goals)}")
        if not np.all(np.isfinite(g)):
            raise ValueError("goal zone: goals must be finite [rad]")
        for name, v in (("radius", radius), ("margin", margin)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"goal zone: {name} must be a finite number [m], got {v!r}")
        rho, zm = float(radius), float(margin)  # type: ignore[arg-type]
        if rho < 0:
            raise ValueError(f"goal zone: radius must be >= 0 [m], got {radius!r}")
        if not 0 <= zm <= self.margin:
            raise ValueError(
                f"goal zone: margin must be in [0, {self.margin:g}] (the checker's margin) [m], "
                f"got {margin!r}"
            )
        g.setflags(write=False)
        self._zone = (g, rho, zm)
        self._set_args(g, rho, zm)

    @property
    def goal_zone(self) -> tuple[np.ndarray, float, float] | None:
        """(goals (k, n), radius [m], margin [m]) of :meth:`set_goal_zone`, or None."""
        return self._zone

    def goal_distance(self, q) -> float:
        """d(q) = min_k sum_j R_j |q_j - g_kj| [m] to the goal zone's goals (inf: no zone)."""
        from ..kernels.validity import goal_distance

        return float(goal_distance(self.reach, self._args[10], np.asarray(q, dtype=float)))

    def margin_at(self, q) -> float:
        """The obstacle margin [m] q is checked at: the goal zone's within it, else
        :attr:`margin`."""
        from ..kernels.validity import state_margin

        a = self._args
        return float(state_margin(a[9], a[10], a[11], a[12], self.margin, np.asarray(q, float)))

    # ---- configurations ----------------------------------------------------------------------
    def clearance(self, q) -> float:
        """The exact clearance [m] at q: the smallest distance of any link capsule to any
        obstacle's MuJoCo geometry (links 2..n to the floor), as ``mj_geomDistance`` gives it
        (negative: overlapping); -inf outside the joint ranges. The self-collision pairs are not
        in it (:meth:`self_clearance`)."""
        from ..kernels.validity import clearance_bound

        self.states_checked += 1
        q = np.asarray(q, dtype=float)
        return float(clearance_bound(*self._args, q, -np.inf))

    def self_clearance(self, q) -> float:
        """The smallest exact clearance [m] of the self-collision pairs at q (inf: none)."""
        from ..kernels.clearance import capsule_ends
        from ..kernels.kinematics import fk
        from ..kernels.self_collision import self_clearance

        n = self.njoints
        rot, org = np.empty((n, 3, 3)), np.empty((n, 3))
        ends = np.empty((len(self._capsules), 2, 3))
        fk(self._joints, np.asarray(q, dtype=float), rot, org)
        capsule_ends(rot, org, self._capsules, ends)
        return float(self_clearance(self._pairs, ends))

    def is_valid(self, q) -> bool:
        """Whether q is inside the joint ranges, clear of every obstacle and the floor by its
        margin (:meth:`margin_at`: :attr:`margin`, or the goal zone's) and of itself by
        :attr:`self_margin`."""
        self.states_checked += 1
        q = np.asarray(q, dtype=float)
        return bool(_KV.state_valid(*self._args, q, self.margin))

    def nearest(self, q) -> tuple[float, str, str]:
        """(clearance [m], capsule, obstacle) of the closest capsule-obstacle pair at q (the exact
        clearances of :meth:`clearance`): the obstacle as ``obstacles[j]`` or ``floor``. Compare
        it with :meth:`margin_at` (the goal zone's margin near a goal)."""
        from ..kernels.validity import pair_bounds

        out = np.empty((len(self._capsules), len(self._fields)))
        pair_bounds(*self._args, np.asarray(q, dtype=float), out)
        i, j = np.unravel_index(int(np.argmin(out)), out.shape)
        what = "floor" if j == len(self.obstacles) else f"obstacles[{j}]"
        return float(out[i, j]), self.kin.capsule_names[i], what

    # ---- motions -----------------------------------------------------------------------------
    def motion_steps(self, q0, q1) -> int:
        """Sub-steps of the motion q0 -> q1 (see the module docstring)."""
        from ..kernels.validity import motion_steps

        return int(
            motion_steps(self.reach, np.asarray(q0, float), np.asarray(q1, float), self.motion_step)
        )

    def motion_valid(self, q0, q1, *, check_start: bool = False) -> bool:
        """Whether the straight motion q0 -> q1 is valid, each checked state at its own margin
        (:meth:`margin_at`); q0 itself is checked only with ``check_start`` (a planner grows from
        valid states)."""
        q0 = np.asarray(q0, dtype=float)
        q1 = np.asarray(q1, dtype=float)
        if check_start and not self.is_valid(q0):
            return False
        ok, n = _KV.motion_valid(*self._args, q0, q1, self.margin, self.motion_step)
        self.states_checked += int(n)
        return bool(ok)

    def path_valid(self, path) -> bool:
        """Whether every waypoint and every straight motion of ``path`` (k, n) is valid."""
        path = np.asarray(path, dtype=float)
        if len(path) == 0 or not self.is_valid(path[0]):
            return False
        return all(self.motion_valid(a, b) for a, b in zip(path[:-1], path[1:]))

    def resolution(self, extent: float) -> float:
        """OMPL's state validity checking resolution (a fraction of the space's largest extent,
        ``extent`` [rad]) that keeps OMPL's own motion checks as fine as :meth:`motion_valid`:
        OMPL steps by at most ``resolution * extent`` in the Euclidean joint norm, and
        sum_j R_j |dq_j| <= |R| |dq| (Cauchy-Schwarz), so a step of motion_step / |R| moves no
        link point more than ``motion_step``."""
        return self.motion_step / float(np.linalg.norm(self.reach)) / float(extent)
