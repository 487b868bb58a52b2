"""What an episode produces: its :class:`EpisodeResult` (one row of a sweep) and, when asked,
its :class:`Trajectory` (one row per control tick); the outcomes and the tracking figures."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Literal, get_args

import numpy as np

__all__ = [
    "MODES",
    "OUTCOMES",
    "Mode",
    "Outcome",
    "STEP_TIME_KEYS",
    "TRACKING_WARMUP",
    "EpisodeResult",
    "Trajectory",
    "timing",
    "tracking_figures",
]

#: How an episode ended: :attr:`EpisodeResult.outcome` (a type alias; :data:`OUTCOMES` lists
#: its values, in this order).
Outcome = Literal[
    "reached",
    "local_minimum",
    "step_budget",
    "collision",
    "diverged",
    "start_in_collision",
    "goal_in_collision",
    "unreachable",
]
Outcome.__doc__ = (
    "How an episode ended (EpisodeResult.outcome): one of OUTCOMES, 'reached', 'local_minimum', "
    "'step_budget', 'collision', 'diverged', 'start_in_collision', 'goal_in_collision', "
    "'unreachable'."
)
OUTCOMES: tuple[Outcome, ...] = get_args(Outcome)
#: How an episode is simulated (:func:`apf_mj.episode.run_episode`'s ``mode``): "physics"
#: (MuJoCo dynamics) or "kinematic" (the planned configurations, contacts checked).
Mode = Literal["physics", "kinematic"]
Mode.__doc__ = (
    "How an episode is simulated (run_episode's mode): 'physics' (MuJoCo dynamics) or "
    "'kinematic' (the arm put at each planned configuration, contacts checked)."
)
MODES: tuple[Mode, ...] = get_args(Mode)
#: The statistics of one planner step in :attr:`EpisodeResult.planner_step_us` [us].
STEP_TIME_KEYS = ("p50", "p98", "p99", "mean", "max")
#: [s] the tracking error's percentiles leave out the first second (the arm catching up).
TRACKING_WARMUP = 1.0
#: [s] the largest lag :func:`tracking_figures` looks for.
MAX_LAG = 2.0


@dataclass
class Trajectory:
    """An episode's time series, one row per control tick (and per settle tick)."""

    time: list = field(default_factory=list)  # [s]
    q: list = field(default_factory=list)  # measured joints [rad], (njoints,) each
    target: list = field(default_factory=list)  # planner targets [rad], (njoints,) each
    flange: list = field(default_factory=list)  # measured flange position [m], (3,) each
    tcp: list = field(default_factory=list)  # measured TCP position [m] (the flange's origin
    # when the robot carries no tool), (3,) each
    clearance: list = field(default_factory=list)  # sampled min clearance [m]
    contacts: list = field(default_factory=list)  # robot-obstacle contacts at the tick
    goal: list = field(default_factory=list)  # the goal position at the tick [m], (3,) each
    goal_quat: list = field(default_factory=list)  # ... and its orientation (w, x, y, z)
    obstacles: list = field(default_factory=list)  # each obstacle's centre [m], (k, 3) each
    events: list = field(default_factory=list)  # (time, "local_minimum" | "escape" | ...)
    njoints: int | None = None  # the robot's joints (None: from the first row)

    def joint_count(self) -> int:
        """The robot's number of joints: :attr:`njoints`, else the length of the first q."""
        if self.njoints is not None:
            return self.njoints
        return len(self.q[0]) if self.q else 0

    def arrays(self) -> dict[str, np.ndarray]:
        """The series as arrays: time (n,), q (n, njoints), target (n, njoints), flange (n, 3),
        ..."""
        return {
            k: np.asarray(getattr(self, k))
            for k in (
                "time",
                "q",
                "target",
                "flange",
                "tcp",
                "clearance",
                "contacts",
                "goal",
                "goal_quat",
                "obstacles",
            )
        }

    def write_csv(self, path, episode: int = 0, *, append: bool = False) -> None:
        """Write (or append) the series as CSV with a header: one row per tick (columns q1..qn
        and target1..targetn for the robot's n joints, then the flange, the TCP, the clearance,
        the contacts, the goal pose ``goal_x, goal_y, goal_z, goal_qw, goal_qx, goal_qy,
        goal_qz`` and each obstacle's centre ``obstacle0_x, obstacle0_y, obstacle0_z, ...``)."""
        import csv

        n = self.joint_count()
        k = len(self.obstacles[0]) if self.obstacles else 0
        cols = (
            ["episode", "time"]
            + [f"q{i}" for i in range(1, n + 1)]
            + [f"target{i}" for i in range(1, n + 1)]
            + ["flange_x", "flange_y", "flange_z", "tcp_x", "tcp_y", "tcp_z", "clearance"]
            + ["contacts"]
            + (["goal_x", "goal_y", "goal_z"] if self.goal else [])
            + (["goal_qw", "goal_qx", "goal_qy", "goal_qz"] if self.goal_quat else [])
            + [f"obstacle{j}_{c}" for j in range(k) for c in "xyz"]
        )
        mode = "a" if append else "w"
        with open(path, mode, newline="") as fh:
            w = csv.writer(fh)
            if not append or fh.tell() == 0:
                w.writerow(cols)
            tcps = self.tcp if len(self.tcp) == len(self.time) else self.flange
            m = len(self.time)
            goals = self.goal if len(self.goal) == m else [()] * m
            quats = self.goal_quat if len(self.goal_quat) == m else [()] * m
            obs = self.obstacles if len(self.obstacles) == m else [np.empty((0, 3))] * m
            for t, q, tg, fl, tp, c, n, g, gq, o in zip(
                self.time,
                self.q,
                self.target,
                self.flange,
                tcps,
                self.clearance,
                self.contacts,
                goals,
                quats,
                obs,
            ):
                w.writerow(
                    [
                        episode,
                        f"{t:.4f}",
                        *(f"{x:.6f}" for x in q),
                        *(f"{x:.6f}" for x in tg),
                        *(f"{x:.6f}" for x in fl),
                        *(f"{x:.6f}" for x in tp),
                        f"{c:.6f}",
                        int(n),
                        *(f"{x:.6f}" for x in g),
                        *(f"{x:.6f}" for x in gq),
                        *(f"{x:.6f}" for x in np.ravel(o)),
                    ]
                )


@dataclass
class EpisodeResult:
    """What an episode did. Every field is in ``apf-mj run --json`` (:ref:`episode-fields`)."""

    scenario: str
    start_index: int
    mode: str  # one of MODES (Mode)
    outcome: Outcome  # one of OUTCOMES
    reason: str
    steps: int  # planner steps taken
    sim_time: float  # [s] simulated (physics mode) or steps * control_period
    final_position_error: float  # [m] of the measured TCP (the flange without a tool) at the end
    final_orientation_error: float  # [rad]
    contacts: int  # robot-obstacle contacts MuJoCo reported, summed over physics steps
    contact_steps: int  # physics steps with at least one such contact
    first_contact_time: float | None  # [s]
    floor_contacts: int
    self_contacts: int  # contacts between two of the robot's own links (self-collision)
    min_clearance: float  # [m] exact, over the episode's measured configurations
    min_clearance_link: str
    max_tracking_error: float  # [rad] largest |target - measured| over the episode
    local_minima: int
    escapes: int
    path_length: float  # [m] of the measured TCP
    planner_step_us: dict = field(metadata={"keys": STEP_TIME_KEYS})  # [us] of one step
    wall_time: float  # [s]
    start_q: list = field(metadata={"per_joint": True})
    final_q: list = field(metadata={"per_joint": True})
    global_queries: int = 0  # global (oracle) queries the planner made (apf-guided; else 0)
    # Tracking a moving goal (a [goal_path]; None otherwise): the TCP-to-goal distance over the
    # ticks after the first second, p50 and p95 [m], and the lag [s] (tracking_figures)
    tracking_error_p50: float | None = None
    tracking_error_p95: float | None = None
    tracking_lag: float | None = None
    #: ticks that ended after their deadline in a run paced to the wall clock (None: not paced)
    missed_ticks: int | None = None

    def to_dict(self) -> dict:
        d = asdict(self)
        for k, v in d.items():  # JSON has no inf/nan
            if isinstance(v, float) and not math.isfinite(v):
                d[k] = None
        return d

    @property
    def success(self) -> bool:
        return self.outcome == "reached"

    @classmethod
    def flat_columns(cls, njoints: int, exclude=()) -> list[str]:
        """The fields as flat columns, in field order (a sweep's CSV columns): a dict field NAME
        as NAME_KEY for each key its metadata declares (``planner_step_us_p50``...), a per-joint
        list NAME as NAME1..NAMEn for ``njoints`` joints, any other field as its name."""
        cols: list[str] = []
        for f in fields(cls):
            if f.name in exclude:
                continue
            if "keys" in f.metadata:
                cols += [f"{f.name}_{k}" for k in f.metadata["keys"]]
            elif f.metadata.get("per_joint"):
                cols += [f"{f.name}{j}" for j in range(1, njoints + 1)]
            else:
                cols.append(f.name)
        return cols

    def flat(self, exclude=()) -> dict:
        """This result as one flat row in :meth:`flat_columns`' names (:meth:`to_dict`'s values)."""
        d = self.to_dict()
        out: dict = {}
        for f in fields(self):
            if f.name in exclude:
                continue
            v = d[f.name]
            if "keys" in f.metadata:
                out.update({f"{f.name}_{k}": v.get(k) for k in f.metadata["keys"]})
            elif f.metadata.get("per_joint"):
                out.update({f"{f.name}{j}": x for j, x in enumerate(v, 1)})
            else:
                out[f.name] = v
        return out


def timing(samples_ns) -> dict:
    """The statistics :data:`STEP_TIME_KEYS` [us] of step times given in ns."""
    if not samples_ns:
        return dict.fromkeys(STEP_TIME_KEYS)
    a = np.asarray(samples_ns, dtype=float) / 1000.0
    p50, p98, p99 = np.percentile(a, (50, 98, 99))
    return {
        "p50": float(p50),
        "p98": float(p98),
        "p99": float(p99),
        "mean": float(a.mean()),
        "max": float(a.max()),
    }


def tracking_figures(times, tcp, goal_position, warmup: float = TRACKING_WARMUP) -> dict:
    """How well the TCP tracked a moving goal: ``{"p50", "p95", "lag"}``.

    Args:
        times: tick times [s], shape (m,).
        tcp: the measured TCP positions [m], shape (m, 3).
        goal_position: the goal's :class:`~apf_mj.paths.Path3` (vectorised), or its position
            as a function of time [s] -> (3,) [m].
        warmup: ticks before this time [s] are left out (the arm catching up).

    Returns:
        p50 and p95 of |tcp(t) - goal(t)| [m] over the ticks from ``warmup`` on, and the lag
        [s]: the delay tau in [0, MAX_LAG] (a grid of the tick spacing) that minimises the mean of
        |tcp(t) - goal(t - tau)| over the same ticks. None each when no tick is that late.
    """
    t = np.asarray(times, dtype=float)
    p = np.asarray(tcp, dtype=float)
    keep = t >= warmup
    if not keep.any():
        return {"p50": None, "p95": None, "lag": None}
    t, p = t[keep], p[keep]
    from ..paths import Path3

    if isinstance(goal_position, Path3):
        at = goal_position.positions_at
    else:

        def at(ts):
            return np.array([goal_position(x) for x in ts])

    err = np.linalg.norm(p - at(t), axis=1)
    p50, p95 = np.percentile(err, (50, 95))
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    lags = np.arange(0.0, MAX_LAG + 1e-12, dt) if dt > 0 else np.zeros(1)
    means = [float(np.linalg.norm(p - at(t - lag), axis=1).mean()) for lag in lags]
    return {"p50": float(p50), "p95": float(p95), "lag": float(lags[int(np.argmin(means))])}
