"""Clearances between the robot's link capsules and the obstacles, from the analytic distances.

:class:`CapsuleSamples` lays points along every capsule axis (the planner's critical-point
candidates). :class:`ClearanceMonitor` tracks the exact minimum clearance over an episode cheaply:
the sampled distances bound each capsule's exact distance from below (the distance is 1-Lipschitz,
so between samples it cannot drop by more than half a spacing), and the exact capsule distance is
computed only for capsules whose bound is below the episode's minimum so far.
"""

from __future__ import annotations

import numpy as np

from .kinematics import Kinematics
from .obstacles import Obstacle

__all__ = ["CapsuleSamples", "ClearanceMonitor", "capsule_clearances", "min_clearance"]


class CapsuleSamples:
    """Points every ``spacing`` [m] along each capsule axis of ``kin``'s robot (>= 2 per capsule).

    At most :attr:`MAX_PER_CAPSULE` samples per capsule (ValueError beyond: a spacing of 1e-9 m
    would take gigabytes); the planner's ``sample_spacing`` >= 1 mm keeps the UR5 below 500.

    Attributes:
        capsule: capsule index of each sample, shape (m,).
        link: link (1..n) of each sample, shape (m,); n = ``kin.njoints``.
        radius: capsule radius at each sample [m], shape (m,).
        half_spacing: half the sample spacing of each capsule [m], shape (ncapsules,).
        link_index: (n, w) indices into the samples of each link, padded with m (a sentinel).
    """

    #: Largest number of samples along one capsule.
    MAX_PER_CAPSULE = 10_000

    def __init__(self, kin: Kinematics, spacing: float):
        spacing = float(spacing)
        if not (np.isfinite(spacing) and spacing > 0):
            raise ValueError(f"sample spacing: expected a finite number > 0 [m], got {spacing!r}")
        n = kin.njoints
        kin.update(np.zeros(n))
        segs = kin.capsule_segments()
        lengths = np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1)
        wanted = np.ceil(lengths / spacing) + 1  # float: no int overflow for a tiny spacing
        if wanted.max() > self.MAX_PER_CAPSULE:
            raise ValueError(
                f"sample spacing: {spacing!r} m puts {wanted.max():.3g} samples on a "
                f"{lengths.max():.3f} m capsule, more than {self.MAX_PER_CAPSULE}"
            )
        counts = np.maximum(2, wanted.astype(int))
        self.kin = kin
        self.capsule = np.repeat(np.arange(len(counts)), counts)
        self.t = np.concatenate([np.linspace(0.0, 1.0, n) for n in counts])
        """Position of each sample along its capsule's axis, 0 (p0) to 1 (p1), shape (m,)."""
        self.radius = kin.capsule_radius[self.capsule]
        self.link = kin.capsule_link[self.capsule]
        self.half_spacing = 0.5 * lengths / (counts - 1)
        self.starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        per_link = [np.flatnonzero(self.link == lk) for lk in range(1, n + 1)]
        width = max(len(p) for p in per_link)
        self.link_index = np.full((n, width), len(self.capsule))
        for i, p in enumerate(per_link):
            self.link_index[i, : len(p)] = p

    def __len__(self) -> int:
        return len(self.capsule)

    def points(self) -> np.ndarray:
        """World positions [m] of the samples at the last ``kin.update``, shape (m, 3)."""
        segs = self.kin.capsule_segments()
        a = segs[self.capsule, 0]
        return a + self.t[:, None] * (segs[self.capsule, 1] - a)


class CompiledClearance:
    """The monitor's sampled and exact clearances, compiled (:mod:`apf_mj.kernels.clearance`,
    :func:`apf_mj.kernels.geometry.capsule_distance`): the same numbers as the numpy path."""

    def __init__(self, kin: Kinematics, samples: CapsuleSamples, obstacles):
        from .kernels.layout import pack_capsules, pack_field, pack_joints, pack_samples

        robot = kin.robot
        every = np.ones(robot.njoints, dtype=bool)
        self._joints = pack_joints(robot, kin.model)
        self._capsules = pack_capsules(kin)
        self._samples = pack_samples(samples)
        self._fields = np.array(
            [
                pack_field(o, literal=False, influence=1.0, links=every, counts=True)
                for o in obstacles
            ]
        )
        self._out = np.empty((len(robot.capsules), len(obstacles)))
        self._tcp = np.ascontiguousarray(robot.tcp_matrix[:3, 3], dtype=float)

    def observe_rows(self, qs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`observe` at each row of qs (N, n), in one compiled call: (N, ncap, nobs),
        (N, ncap, 2, 3), (N, 3)."""
        from .kernels.batch import observe_rows

        n = qs.shape[0]
        out = np.empty((n, *self._out.shape))
        ends = np.empty((n, self._out.shape[0], 2, 3))
        tcps = np.empty((n, 3))
        observe_rows(
            self._joints, self._capsules, self._samples, self._fields, self._tcp, qs, out, ends,
            tcps,
        )  # fmt: skip
        return out, ends, tcps

    def __call__(self, q) -> np.ndarray:
        """Per capsule and obstacle, the smallest sampled clearance [m] at q: (ncap, nobs)."""
        from .kernels.clearance import sampled_clearance

        sampled_clearance(
            self._joints,
            self._capsules,
            self._samples,
            self._fields,
            np.asarray(q, dtype=float),
            self._out,
        )
        return self._out.copy()

    def set_obstacle(self, j: int, obstacle) -> None:
        """Obstacle j is now ``obstacle`` (the same kind, moved)."""
        prm = np.asarray(obstacle.pack(), dtype=float)
        self._fields["prm"][j] = 0.0
        self._fields["prm"][j, : prm.size] = prm

    def exact(self, p0, p1, radius: float, j: int, obstacle=None) -> float:
        """Exact clearance [m] of one capsule (world end points) to obstacle j (or to
        ``obstacle``, of obstacle j's kind, where it was then)."""
        from .kernels.geometry import capsule_distance

        f = self._fields[j]
        prm = f["prm"]
        if obstacle is not None:
            prm = np.zeros_like(prm)
            packed = np.asarray(obstacle.pack(), dtype=float)
            prm[: packed.size] = packed
        a, b = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
        return float(capsule_distance(f["kind"], prm, a, b, float(radius)))

    def exact_rows(self, ends, radii, js, obstacles_then, obstacles_now) -> np.ndarray:
        """:meth:`exact` of many capsules at once (one compiled call): axes ``ends`` (k, 2, 3),
        radii (k,), obstacle indices js (k,), each row's obstacles where they were then
        (``obstacles_then[k]``; those that are ``obstacles_now``'s use the packed fields)."""
        from .kernels.batch import capsule_distance_rows

        k = len(js)
        prms = np.empty((k, self._fields["prm"].shape[1]))
        for r in range(k):
            j = int(js[r])
            o = obstacles_then[r][j]
            if o is obstacles_now[j]:
                prms[r] = self._fields["prm"][j]
            else:
                packed = np.asarray(o.pack(), dtype=float)
                prms[r] = 0.0
                prms[r, : packed.size] = packed
        out = np.empty(k)
        a = np.ascontiguousarray(ends[:, 0])
        b = np.ascontiguousarray(ends[:, 1])
        kinds = self._fields["kind"][np.asarray(js, dtype=int)]
        capsule_distance_rows(kinds, prms, a, b, np.asarray(radii, dtype=float), out)
        return out


#: Candidates of the exact search evaluated at a time (ClearanceMonitor._exact_search).
_CHUNK = 32


class ClearanceMonitor:
    """The exact minimum link-obstacle clearance over an episode's configurations.

    Call :meth:`update` with each configuration q [rad]; it returns that configuration's
    sampled clearance at once and stores, per capsule, a lower bound of its exact clearance (the
    sampled minimum minus half a sample spacing: the distance is 1-Lipschitz along the axis).
    :attr:`minimum` then evaluates exact capsule distances lazily, in increasing order of those
    bounds, and stops when the next bound exceeds the best exact value: the exact minimum over
    every configuration seen, for a handful of exact evaluations.
    """

    def __init__(self, kin: Kinematics, obstacles, spacing: float = 0.02):
        self.kin = kin
        self.obstacles = tuple(obstacles)
        self.samples = CapsuleSamples(kin, spacing)
        self._fast = None
        if self.obstacles:
            from . import kernels

            if kernels.available():
                self._fast = CompiledClearance(kin, self.samples, self.obstacles)
        self.reset()

    def set_obstacle(self, j: int, obstacle) -> None:
        """Obstacle j is now ``obstacle`` (moved): later configurations are measured to it,
        earlier ones keep theirs."""
        obstacles = list(self.obstacles)
        obstacles[j] = obstacle
        self.obstacles = tuple(obstacles)
        if self._fast is not None:
            self._fast.set_obstacle(j, obstacle)

    def reset(self) -> None:
        self._obs: list[tuple] = []  # the obstacles where they were, per configuration
        self._qs: list[np.ndarray] = []
        self._frames: list = []  # the capsules' frames per configuration, or None
        self._segments: list = []  # ... or their axes, or None
        self._bounds: list[np.ndarray] = []
        self._result: tuple[float, str, int] | None = None

    def per_capsule(self, q) -> np.ndarray:
        """Sampled clearance [m] of each capsule to each obstacle at q, shape (ncap, nobs)."""
        if self._fast is not None:
            return self._fast(q)
        self.kin.update(q)
        pts = self.samples.points()
        s = self.samples
        return np.stack(
            [np.minimum.reduceat(o.distance(pts) - s.radius, s.starts) for o in self.obstacles],
            axis=1,
        )

    def update(self, q, per_cap=None, frames=None, segments=None) -> float:
        """Account for configuration q [rad]; returns its sampled minimum clearance [m].
        ``per_cap``: :meth:`per_capsule` at q, computed already (the lockstep engine computes
        it for many episodes in one call); ``frames``: the capsules' frames at q
        (:meth:`~apf_mj.kinematics.Kinematics.capsule_frames`, where the caller's kinematics
        is at q), or ``segments``: the capsules' axes at q (ncap, 2, 3), kept so that the exact
        search needs no kinematics again."""
        if not self.obstacles:
            return np.inf
        if per_cap is None:
            per_cap = self.per_capsule(q)
        self._obs.append(self.obstacles)
        self._qs.append(np.array(q, dtype=float))
        self._frames.append(frames)
        self._segments.append(segments)
        self._bounds.append(per_cap - self.samples.half_spacing[:, None])
        self._result = None
        return float(per_cap.min())

    def measure_rows(self, qs) -> list[tuple]:
        """Per row of qs (N, n), what :meth:`add` keeps and an episode's observers read, from
        one compiled call (:meth:`CompiledClearance.observe_rows`): (lower bounds (ncap, nobs),
        capsule axes (ncap, 2, 3), TCP position (3,), sampled minimum [m]). The single-episode
        engine (N = 1) and the lockstep both measure through here: the same numbers to the
        bit. Needs the compiled clearance (:attr:`compiled`)."""
        assert self._fast is not None, "measure_rows needs the compiled clearance"
        out, ends, tcps = self._fast.observe_rows(qs)
        bounds = out - self.samples.half_spacing[None, :, None]
        mins = out.reshape(out.shape[0], -1).min(axis=1).tolist()
        return list(zip(bounds, ends, tcps, mins))

    @property
    def compiled(self) -> bool:
        """Whether the compiled clearance measures (:meth:`measure_rows`)."""
        return self._fast is not None

    def add(self, q, bounds, segments, sampled: float) -> float:
        """Account for configuration q [rad] (kept as given: not copied) measured by
        :meth:`measure_rows` (its lower ``bounds``, capsule axes ``segments`` and ``sampled``
        minimum); returns ``sampled``."""
        self._obs.append(self.obstacles)
        self._qs.append(q)
        self._frames.append(None)
        self._segments.append(segments)
        self._bounds.append(bounds)
        self._result = None
        return sampled

    def _exact(self) -> tuple[float, str, int]:
        if self._result is None:
            self._result = self._exact_search()
        return self._result

    def _exact_search(self) -> tuple[float, str, int]:
        """The exact minimum: the stored lower bounds in ascending order, each candidate's exact
        clearance until a bound reaches the best found. Candidates are evaluated a chunk at a
        time (their exact clearances in one compiled call, each configuration's capsules once);
        a candidate of a chunk past the stop has a clearance >= its bound >= the best, so it
        changes nothing: the result is the one-at-a-time search's."""
        best, cap, obs = np.inf, "", -1
        if not self._bounds:
            return best, cap, obs
        bounds = np.stack(self._bounds)  # (T, ncap, nobs)
        flat = bounds.ravel()
        order = np.argsort(flat, kind="stable")
        frames = axes = None
        if all(a is not None for a in self._segments):  # every configuration's capsule axes
            axes = np.stack(self._segments)
        elif all(f is not None for f in self._frames):  # every configuration's capsule frames
            frames = (
                np.stack([f[0] for f in self._frames]),
                np.stack([f[1] for f in self._frames]),
            )
        segments: dict[int, np.ndarray] = {}  # configuration -> its capsules' axes
        start = 0
        while start < len(order) and flat[order[start]] < best:
            chunk = order[start : start + _CHUNK]
            chunk = chunk[flat[chunk] < best]
            start += _CHUNK
            t, i, j = np.unravel_index(chunk, bounds.shape)
            if axes is not None:
                ends = axes[t, i]
            elif frames is not None:
                ends = self.kin.segments_from_frames(frames[0][t, i], frames[1][t, i], i)
            else:
                for tk in t:
                    if tk not in segments:
                        self.kin.update(self._qs[tk])
                        segments[tk] = self.kin.capsule_segments()
                ends = np.array([segments[tk][ik] for tk, ik in zip(t, i)])
            d = self._exact_many(t, i, j, ends)
            for k in range(len(chunk)):
                if flat[chunk[k]] >= best:
                    return float(best), cap, obs
                if d[k] < best:
                    best, cap, obs = d[k], self.kin.capsule_names[i[k]], int(j[k])
        return float(best), cap, obs

    def _exact_many(self, t, i, j, ends) -> np.ndarray:
        """Exact clearances [m] of capsules ``i`` (axes ``ends``: (k, 2, 3)) of configurations
        ``t`` to obstacles ``j`` where they were then."""
        if self._fast is not None:
            return self._fast.exact_rows(
                ends, self.kin.capsule_radius[i], j, [self._obs[tk] for tk in t], self.obstacles
            )
        out = np.empty(len(t))
        for k in range(len(t)):
            o = self._obs[t[k]][j[k]]
            r = self.kin.capsule_radius[i[k]]
            p0, p1 = ends[k, 0], ends[k, 1]
            out[k] = (
                self._fast.exact(p0, p1, r, j[k], o if o is not self.obstacles[j[k]] else None)
                if self._fast is not None
                else o.capsule_distance(p0, p1, r)
            )
        return out

    @property
    def minimum(self) -> float:
        """The exact minimum clearance [m] over every configuration seen (inf: none)."""
        return self._exact()[0]

    @property
    def capsule(self) -> str:
        """The capsule where :attr:`minimum` was found."""
        return self._exact()[1]

    @property
    def obstacle(self) -> int:
        """The obstacle index where :attr:`minimum` was found."""
        return self._exact()[2]


def capsule_clearances(kin: Kinematics, obstacles) -> np.ndarray:
    """Signed surface-to-surface distance [m] of every capsule to every obstacle.

    Uses the frames of the last :meth:`Kinematics.update`. Shape (ncapsules, nobstacles);
    negative where a capsule penetrates an obstacle.
    """
    segs = kin.capsule_segments()
    out = np.empty((len(segs), len(obstacles)))
    for j, obstacle in enumerate(obstacles):
        for i, (p0, p1) in enumerate(segs):
            out[i, j] = obstacle.capsule_distance(p0, p1, kin.capsule_radius[i])
    return out


def min_clearance(kin: Kinematics, obstacles: tuple[Obstacle, ...]) -> tuple[float, str, int]:
    """(smallest clearance [m], name of that capsule, index of that obstacle); inf when none."""
    if not obstacles:
        return float("inf"), "", -1
    c = capsule_clearances(kin, obstacles)
    i, j = np.unravel_index(int(np.argmin(c)), c.shape)
    return float(c[i, j]), kin.capsule_names[i], int(j)
