"""Time-parameterising a joint-space path within velocity, acceleration and jerk limits (ruckig).

The planner's path is a polyline in joint space whose straight segments were checked for
collisions, so the timed trajectory must stay on them. Each segment a -> b is followed as
q(t) = a + s(t) (b - a), with s a one-dimensional ruckig trajectory from rest at 0 to rest at 1
whose limits are the tightest of every joint's scaled to the segment, v_s = min_j v_j / |b_j - a_j|
(and the same for the acceleration and the jerk): every joint then respects |v| <= v_j,
|a| <= a_j, |j| <= j_j throughout, and the motion is exactly on the segment. Ruckig's own
phase synchronisation does the same only while the joints' limits are in proportion, and its
community edition has no intermediate waypoints (its Pro edition does); stopping at each waypoint
is what keeps the motion on the checked path. The finite differences of the sampled targets are
within the limits too (mean value theorem).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..checks import check_number, shown
from ..errors import ApfMjError, ApfMjValueError

__all__ = ["TimedPath", "require_ruckig", "time_parameterise"]


def require_ruckig():
    try:
        import ruckig
    except ImportError:
        raise ApfMjError(
            "the ompl baseline needs ruckig: pip install 'apf-mj[plan]' (or pip install ruckig)"
        ) from None
    return ruckig


@dataclass
class TimedPath:
    """A path followed in time, sampled every ``dt``.

    Attributes:
        q: joint targets [rad] at t = dt, 2 dt, ..., up to and including the end, shape (T, n);
            the last row is the path's last waypoint exactly (unless ``max_ticks`` cut it).
        dt: [s] the sampling period (the control period).
        duration: [s] of the whole motion (the sum of the segments' durations).
        segment_durations: [s] of each segment.
    """

    q: np.ndarray
    dt: float
    duration: float
    segment_durations: list

    def velocities(self, q0) -> np.ndarray:
        """Finite-difference joint speeds [rad/s] of the samples, from ``q0`` (the start)."""
        q = np.vstack([np.asarray(q0, dtype=float)[None], self.q])
        return np.diff(q, axis=0) / self.dt


# complexity 16 (mccabe 19): input checks, a Ruckig segment per waypoint pair, the tick sampling
def time_parameterise(
    path, v_max, a_max, j_max, dt: float, max_ticks: int | None = None
) -> TimedPath:
    """The polyline ``path`` (k, n) [rad] as a rest-to-rest motion along each segment in turn,
    within per-joint limits ``v_max`` [rad/s], ``a_max`` [rad/s^2], ``j_max`` [rad/s^3]
    (scalars or (n,)), sampled every ``dt`` [s] (see the module docstring).

    ``max_ticks``: sample at most this many ticks (an episode's ``max_steps``: it plays no
    more), so a slow motion cannot fill memory; the samples then stop short of the path's end
    (``duration`` is still the whole motion's)."""
    ruckig = require_ruckig()
    # (ApfMjValueError, a ValueError, for a bad path, limit or dt: apf_mj.checks)
    try:
        path = np.asarray(path, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ApfMjValueError(
            f"path: expected an array (k >= 1, n) [rad], got {shown(path)}"
        ) from None
    if path.ndim != 2 or len(path) < 1 or path.shape[1] < 1:
        raise ApfMjValueError(f"path: expected an array (k >= 1, n), got shape {path.shape}")
    if not np.isfinite(path).all():
        raise ApfMjValueError(f"path: expected finite joint angles [rad], got {shown(path)}")
    n = path.shape[1]
    limits = []
    for name, x in zip(("v_max", "a_max", "j_max"), (v_max, a_max, j_max)):
        try:
            lim = np.broadcast_to(np.asarray(x, dtype=float), (n,))
        except (TypeError, ValueError, OverflowError):
            raise ApfMjValueError(f"{name}: expected finite limits > 0, got {shown(x)}") from None
        if not (np.all(np.isfinite(lim)) and np.all(lim > 0)):
            raise ApfMjValueError(f"{name}: expected finite limits > 0, got {lim}")
        limits.append(lim)
    dt = check_number(dt, "dt", lo=0.0, open_lo=True, unit=" [s]")
    segments = []
    durations = []
    for a, b in zip(path[:-1], path[1:]):
        d = b - a
        moving = np.abs(d) > 0
        if not moving.any():
            continue
        scale = [float(np.min(lim[moving] / np.abs(d[moving]))) for lim in limits]
        otg = ruckig.Ruckig(1)
        inp = ruckig.InputParameter(1)
        inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
        inp.target_position, inp.target_velocity, inp.target_acceleration = [1.0], [0.0], [0.0]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [scale[0]], [scale[1]], [scale[2]]
        traj = ruckig.Trajectory(1)
        try:
            result = otg.calculate(inp, traj)
        except ruckig.RuckigError as exc:  # limits too extreme for its numerics
            raise ApfMjError(f"ruckig could not time a path segment: {exc}") from None
        if result not in (ruckig.Result.Working, ruckig.Result.Finished):
            raise ApfMjError(f"ruckig could not time a path segment: {result}")
        segments.append((a, d, traj))
        durations.append(float(traj.duration))
    total = float(sum(durations))
    ticks = max(1, int(np.ceil(total / dt - 1e-9)))
    complete = max_ticks is None or ticks <= max_ticks
    if not complete:
        ticks = max(1, int(max_ticks or 1))
    out = np.empty((ticks, n))
    seg, t_start = 0, 0.0
    for k in range(ticks):
        t = (k + 1) * dt
        while seg < len(segments) - 1 and t > t_start + durations[seg]:
            t_start += durations[seg]
            seg += 1
        if not segments:
            out[k] = path[-1]
            continue
        a, d, traj = segments[seg]
        s = float(traj.at_time(min(t - t_start, durations[seg]))[0][0])
        out[k] = a + min(max(s, 0.0), 1.0) * d
    if complete:
        out[-1] = path[-1]
    return TimedPath(q=out, dt=float(dt), duration=total, segment_durations=durations)
