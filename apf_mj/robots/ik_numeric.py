"""Numerical inverse kinematics of any serial revolute chain: Levenberg-Marquardt from many seeds.

:class:`NumericIK` solves a flange pose for a :class:`~apf_mj.robots.chain.Chain` of any shape
(an arm loaded from a file, or a DH arm without a closed form) with the compiled batched
Levenberg-Marquardt kernel :func:`apf_mj.kernels.ik.lm_batch`, and returns every distinct
solution it found, as the closed forms (:mod:`apf_mj.robots.ik_ur`, :mod:`apf_mj.robots.ik_sew`)
do. Units: [m] and [rad] throughout.

The solve, for a pose T* (4x4):

1. Seeds: rounds of ``seeds`` configurations, a Halton sequence (bases 2, 3, 5, ...) shifted by
   a random offset drawn from ``seed`` (a Cranley-Patterson rotation: quasi-random and
   reproducible), over each joint's *seed window*: its range, or the 2 pi wide window centred
   on it when the range is wider (angles 2 pi apart are the same pose). After each round the
   distinct converged solutions are counted; another round (the sequence's next points) runs,
   up to ``rounds`` in all, while some solution was reached from one seed only (a basin so small
   that others may have been missed: the Good-Turing estimate of the unseen), and not when no
   seed converged at all (the pose is then very likely out of reach).
2. Redundant arms (n > 6, ``redundant``): the self-motion manifold is sampled by fixing one
   joint, ``redundant_joint`` (0-based; default 2, the third joint, which for the iiwa's
   structure is the upper-arm roll that spans the arm angle), at ``redundancy_samples`` values
   evenly spread over its seed window (the midpoints of equal cells) and solving the other
   joints from ``seeds`` seeds at each value; one more batch of ``seeds`` seeds moves every
   joint, so a pose whose self-motion misses every grid value still gets solutions. That batch
   runs first: when none of its seeds converges the pose counts as out of reach and the grid is
   not solved (a sweep's unreachable goal draws then cost 1/17 of a full solve; a reachable
   pose that 64 free seeds all miss is reported unreachable). The solutions spread along the
   self-motion: one set per grid value. Without
   ``redundant`` every joint moves from every seed, and a redundant arm's solutions are wherever
   the iterations stopped on the manifold.
3. The kernel iterates each seed to |position error| < ``tol`` [m] and |rotation error| <
   ``tol`` [rad] (or gives up: :mod:`apf_mj.kernels.ik`); only converged seeds go on. The
   joint ranges are not imposed during the iteration (angles are wrapped, never clamped).
4. Each angle is brought into its joint range by adding or subtracting 2 pi where that does:
   when the range holds all of [-pi, pi] the angle is wrapped to [-pi, pi) (the closed forms'
   convention), otherwise to the 2 pi window centred on the range, the representative nearest
   the range's middle. An angle up to 1e-10 rad outside is clipped onto the limit; a
   configuration with an angle that no 2 pi shift brings inside is dropped.
5. Each candidate is checked by a forward kinematics independent of the kernel (numpy, the
   chain's matrices): its flange pose must lie within 1e-8 m and 1e-8 in every rotation-matrix
   entry of T*, else it is dropped.
6. Duplicates within 1e-6 rad in every joint are merged (the first kept), wrap-aware (modulo
   2 pi) for the joints whose range is 2 pi wide or wider, where two representatives of one
   angle can both be in range; the result is sorted lexicographically after rounding to 1e-9
   rad, so it is deterministic for a pose.

A numerical solver finds the solutions whose basins its seeds hit, and nothing guarantees that
it finds them all. For the UR5 the defaults find every solution of the closed form in 99.5 to
99.8 % of random reachable poses (``benchmarks/ik.py`` measures it); what it misses are mostly
solutions within about 1e-3 rad of a singularity (the wrist's q5 = 0), where the first-order
model fails along the near-null direction and the iteration stalls above ``tol``.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..kernels.ik import distinct, lm_batch
from .chain import Chain
from .ik_ur import _check_pose

__all__ = ["NumericIK"]

_VERIFY_POS_TOL = 1e-8  # [m]
_VERIFY_ROT_TOL = 1e-8  # largest |entry| of R_fk - R_pose
_DUP_TOL = 1e-6  # [rad]
_RANGE_SLACK = 1e-10  # [rad] clipped onto a limit
_PRIMES = (2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59, 61, 67, 71, 73, 79)
_TWO_PI = 2.0 * math.pi


def _halton(count: int, dims: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` points of the Halton sequence in [0, 1)^dims (index 1..count), shifted by a
    random vector modulo 1."""
    out = np.empty((count, dims))
    idx = np.arange(1, count + 1)
    for d in range(dims):
        b = _PRIMES[d % len(_PRIMES)]
        x = np.zeros(count)
        f = 1.0 / b
        i = idx.copy()
        while np.any(i > 0):
            x += f * (i % b)
            i //= b
            f /= b
        out[:, d] = x
    return np.mod(out + rng.random(dims), 1.0)


def _wrap(q: np.ndarray) -> np.ndarray:
    return np.mod(q + np.pi, _TWO_PI) - np.pi


def _as_flange(flange) -> tuple[float, ...] | None:
    """The flange as 12 floats (3x4, row-major), or None for the identity."""
    if flange is None:
        return None
    f = np.asarray(flange, dtype=float)
    if f.size == 16:
        f = f.reshape(4, 4)[:3, :]
    if f.size != 12 or not np.all(np.isfinite(f)):
        raise ValueError("flange must be a finite 3x4 or 4x4 transform (or 12 floats) or None")
    f = f.reshape(3, 4)
    r = f[:, :3]
    if not np.allclose(r @ r.T, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0:
        raise ValueError("flange's rotation block is not a rotation")
    if np.array_equal(f, np.eye(4)[:3, :]):
        return None
    return tuple(float(x) for x in f.ravel())


class NumericIK:
    """Every solution a multi-seed Levenberg-Marquardt finds for a flange pose (module
    docstring).

    ``solver(pose)`` returns the solutions, shape (k, n), k >= 0; :meth:`solve` also says why
    when there is none. It can be a robot's :attr:`~apf_mj.robots.Robot.ik`.

    Args:
        chain: the arm's joint transforms.
        joint_ranges: (low, high) [rad] per joint, low < high; solutions outside are dropped.
        flange: the flange frame in joint frame n (a 4x4 or 3x4 transform, or 12 floats
            row-major, as :attr:`~apf_mj.robots.Robot.flange`), or None: frame n itself.
        seeds: seeds per solve (per grid value of the redundancy parameter), >= 1.
        seed: the random offset of the quasi-random seeds (reproducible).
        max_iter: most Levenberg-Marquardt steps per seed, >= 1.
        rounds: most rounds of seeds (step 1 of the module docstring), >= 1; None: 4, or 1 for
            a redundant solve (its grid already multiplies the seeds).
        tol: convergence threshold of the position [m] and rotation [rad] error, in (0, 1e-8].
        redundant: sample the self-motion over a grid of ``redundant_joint`` values; None:
            when the chain has more than 6 joints. Needs more than 6 joints.
        redundant_joint: the fixed joint (0-based), default 2 (the third).
        redundancy_samples: the number of grid values, >= 1.
        name: for the repr.

    Attributes:
        last_time: [s] wall time of the last call (:meth:`solve` or ``__call__``); nan before.

    Raises:
        ValueError: a range that is empty or not finite, the wrong number of ranges, a bad
            flange, or an out-of-bounds parameter.
    """

    def __init__(
        self,
        chain: Chain,
        joint_ranges,
        flange=None,
        *,
        seeds: int = 64,
        seed: int = 0,
        max_iter: int = 100,
        tol: float = 1e-9,
        rounds: int | None = None,
        redundant: bool | None = None,
        redundant_joint: int = 2,
        redundancy_samples: int = 16,
        name: str = "",
    ):
        if not isinstance(chain, Chain):
            raise ValueError(f"chain must be a Chain, got {type(chain).__name__}")
        n = chain.njoints
        ranges = np.asarray(joint_ranges, dtype=float)
        if ranges.shape != (n, 2):
            raise ValueError(f"joint_ranges must have shape ({n}, 2), got {ranges.shape}")
        if not np.all(np.isfinite(ranges)) or not np.all(ranges[:, 0] < ranges[:, 1]):
            raise ValueError("every joint range must be finite, with low < high")
        if redundant is None:
            redundant = n > 6
        if rounds is None:
            rounds = 1 if redundant else 4
        if min(int(seeds), int(max_iter), int(rounds), int(redundancy_samples)) < 1:
            raise ValueError("seeds, max_iter, rounds and redundancy_samples must be >= 1")
        if not 0.0 < float(tol) <= _VERIFY_POS_TOL:
            raise ValueError(f"tol must be in (0, {_VERIFY_POS_TOL:g}], got {tol}")
        if redundant and n <= 6:
            raise ValueError(f"redundant needs more than 6 joints, the chain has {n}")
        if redundant and not 0 <= int(redundant_joint) < n:
            raise ValueError(f"redundant_joint must be in 0..{n - 1}, got {redundant_joint}")
        self.chain = chain
        self.joint_ranges: tuple[tuple[float, float], ...] = tuple(
            (float(lo), float(hi)) for lo, hi in ranges
        )
        self.flange = _as_flange(flange)
        self.seeds = int(seeds)
        self.seed = int(seed)
        self.max_iter = int(max_iter)
        self.tol = float(tol)
        self.rounds = int(rounds)
        self.redundant = bool(redundant)
        self.redundant_joint = int(redundant_joint)
        self.redundancy_samples = int(redundancy_samples)
        self.name = name
        #: [s] wall time of the last call; nan before the first.
        self.last_time = float("nan")

        self._origins = np.ascontiguousarray(chain.matrices()[:, :3, :])
        self._matrices = chain.matrices()
        self._flange4 = np.eye(4)
        if self.flange is not None:
            self._flange4[:3, :] = np.asarray(self.flange).reshape(3, 4)
        self.lower, self.upper = ranges[:, 0].copy(), ranges[:, 1].copy()
        width = self.upper - self.lower
        self._centre = 0.5 * (self.lower + self.upper)
        self._covers = (self.lower <= -np.pi) & (self.upper >= np.pi)
        self._periodic = width >= _TWO_PI - 1e-12
        self._all_periodic = np.ones(len(width), dtype=np.bool_)
        half = np.minimum(0.5 * width, np.pi)
        self._window = np.stack([self._centre - half, self._centre + half], axis=1)
        self._rounds = self._make_seeds()

    # ---- parameters --------------------------------------------------------------------------
    @classmethod
    def from_robot(cls, robot, **kw) -> NumericIK:
        """The solver of a :class:`~apf_mj.robots.Robot`'s flange poses: its chain, joint ranges
        and flange (:attr:`~apf_mj.robots.Robot.flange_matrix`), named after it; ``kw`` are
        the other keyword arguments of :class:`NumericIK`."""
        kw.setdefault("name", robot.name)
        return cls(robot.chain, robot.joint_ranges, robot.flange_matrix, **kw)

    def _key(self) -> tuple:
        return (
            self.chain,
            self.joint_ranges,
            self.flange,
            self.seeds,
            self.seed,
            self.max_iter,
            self.tol,
            self.rounds,
            self.redundant,
            self.redundant_joint if self.redundant else None,
            self.redundancy_samples if self.redundant else None,
            self.name,
        )

    def __repr__(self) -> str:
        extra = (
            f", redundant_joint={self.redundant_joint}, "
            f"redundancy_samples={self.redundancy_samples}"
            if self.redundant
            else ""
        )
        return (
            f"NumericIK({self.name or 'custom'}, n={self.chain.njoints}, seeds={self.seeds}, "
            f"seed={self.seed}, max_iter={self.max_iter}, tol={self.tol:g}, rounds={self.rounds}"
            f"{extra})"
        )

    def __eq__(self, other) -> bool:
        return isinstance(other, NumericIK) and self._key() == other._key()

    def __hash__(self) -> int:
        return hash((NumericIK, self._key()))

    # ---- seeds -------------------------------------------------------------------------------
    def _make_seeds(self) -> list[list[tuple[np.ndarray, np.ndarray, bool]]]:
        """Per round, its seed batches: (seeds (m, n) [rad], the indices of the joints that
        move, whether the batch's solutions count for the stopping rule)."""
        n = self.chain.njoints
        rng = np.random.default_rng(self.seed)
        lo, hi = self._window[:, 0], self._window[:, 1]
        everything = np.arange(n, dtype=np.int64)
        per_round = self.seeds * (self.redundancy_samples + 1 if self.redundant else 1)
        u = _halton(per_round * self.rounds, n, rng)
        rounds = []
        for r in range(self.rounds):
            base = lo + u[r * per_round : (r + 1) * per_round] * (hi - lo)
            if not self.redundant:
                rounds.append([(np.ascontiguousarray(base), everything, True)])
                continue
            j, k = self.redundant_joint, self.redundancy_samples
            grid = lo[j] + (np.arange(k) + 0.5) * (hi[j] - lo[j]) / k
            fixed = base[: self.seeds * k].copy()
            fixed[:, j] = np.repeat(grid, self.seeds)
            free = base[self.seeds * k :]
            # the free batch first: when none of its seeds converges the pose is very likely
            # out of reach, and the grid's batches are not run (a draw of a sweep's goal costs
            # 1/17 of the whole solve then)
            rounds.append(
                [
                    (np.ascontiguousarray(free), everything, False),
                    (np.ascontiguousarray(fixed), np.delete(everything, j), True),
                ]
            )
        return rounds

    # ---- the solve ---------------------------------------------------------------------------
    def _fk(self, q: np.ndarray) -> np.ndarray:
        """Flange poses (k, 4, 4) of configurations q (k, n): numpy, the chain's matrices."""
        k = q.shape[0]
        t = np.broadcast_to(np.eye(4), (k, 4, 4)).copy()
        rz = np.zeros((k, 4, 4))
        rz[:, 2, 2] = rz[:, 3, 3] = 1.0
        for i, o in enumerate(self._matrices):
            c, s = np.cos(q[:, i]), np.sin(q[:, i])
            rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1] = c, -s, s, c
            t = t @ o @ rz
        return t @ self._flange4

    def _into_ranges(self, q: np.ndarray) -> np.ndarray:
        """q (k, n) with each angle shifted by a multiple of 2 pi into its range (module
        docstring, step 4), rows with an angle that no shift brings inside dropped."""
        q = np.where(self._covers, _wrap(q), self._centre + _wrap(q - self._centre))
        lo, hi = self.lower - _RANGE_SLACK, self.upper + _RANGE_SLACK
        inside = np.all((q >= lo) & (q <= hi), axis=1)
        return np.clip(q[inside], self.lower, self.upper)

    def solve(self, pose) -> tuple[np.ndarray, str]:
        """(solutions (k, n), reason): the reason says why when k == 0, else it is empty.

        Raises:
            ValueError: pose is not a finite 4x4 array.
        """
        start = time.perf_counter()
        try:
            return self._solve(_check_pose(pose))
        finally:
            self.last_time = time.perf_counter() - start

    def _solve(self, t: np.ndarray) -> tuple[np.ndarray, str]:
        n = self.chain.njoints
        target = np.ascontiguousarray(t)
        found: list[np.ndarray] = []
        counted: list[np.ndarray] = []
        best_p = best_r = np.inf
        total = 0
        for r, batches in enumerate(self._rounds):
            for b, (seeds, active, counts) in enumerate(batches):
                q, ok, pe, re, _ = lm_batch(
                    self._origins, self._flange4, target, seeds, active, self.max_iter, self.tol
                )
                if b == 0 and not counts and not ok.any() and len(batches) > 1:
                    total += len(seeds)
                    i = int(np.argmin(pe + re))
                    best_p, best_r = float(pe[i]), float(re[i])
                    break  # the free batch found nothing: very likely out of reach
                found.append(q[ok])
                if counts:
                    counted.append(q[ok])
                i = int(np.argmin(pe + re))
                best_p, best_r = min(best_p, float(pe[i])), min(best_r, float(re[i]))
                total += len(seeds)
            if r + 1 == len(self._rounds):
                break
            hits = np.concatenate(counted) if counted else np.empty((0, n))
            if len(hits) == 0:
                break  # nothing converged: the pose is very likely out of reach
            _, seen = distinct(hits, self._all_periodic, _DUP_TOL)
            if not np.any(seen == 1):
                break  # every solution reached from two seeds or more: likely all of them
        cand = np.concatenate(found) if found else np.empty((0, n))
        if len(cand) == 0:
            rot = t[:3, :3]
            rigid = np.allclose(rot @ rot.T, np.eye(3), atol=1e-6) and np.linalg.det(rot) > 0
            why = "the pose is out of reach" if rigid else "its rotation block is not a rotation"
            return np.empty((0, n)), (
                f"no inverse-kinematics solution: none of {total} seeds converged (smallest "
                f"errors {best_p:.3g} m, {best_r:.3g} rad); {why}"
            )
        cand = self._into_ranges(cand)
        if len(cand) == 0:
            return np.empty((0, n)), "every solution of the pose violates a joint limit"
        f = self._fk(cand)
        ep = np.linalg.norm(f[:, :3, 3] - t[:3, 3], axis=1)
        er = np.abs(f[:, :3, :3] - t[:3, :3]).max(axis=(1, 2))
        good = (ep < _VERIFY_POS_TOL) & (er < _VERIFY_ROT_TOL)
        if not good.any():
            return np.empty((0, n)), (
                f"no IK candidate reproduces the pose (best errors {ep.min():.3g} m, "
                f"{er.min():.3g}); is the rotation block orthonormal and right-handed?"
            )
        cand = cand[good]
        sols = cand[distinct(np.ascontiguousarray(cand), self._periodic, _DUP_TOL)[0]]
        order = np.lexsort(np.round(sols, 9).T[::-1])
        return sols[order], ""

    def __call__(self, pose) -> np.ndarray:
        return self.solve(pose)[0]
