"""Analytic inverse kinematics of a 7-axis spherical-shoulder / elbow / spherical-wrist arm
(the KUKA LBR iiwa, :mod:`apf_mj.robots.iiwa7`) over its arm angle.

Structure (modified DH, :mod:`apf_mj.robots.dh`; ``^{i-1}T_i = RotX(alpha_{i-1}) TransX(a_{i-1})
RotZ(theta_i) TransZ(d_i)``): a = 0, alpha = (0, -pi/2, pi/2, pi/2, -pi/2, -pi/2, pi/2),
d = (d1, 0, d3, 0, d5, 0, d7), no offsets. Axes 1, 2, 3 meet at the shoulder S = (0, 0, d1)
(frames 1 and 2 share their origin), axis 4 passes through the elbow E (frames 3 and 4), axes 5,
6, 7 meet at the wrist W (frames 5 and 6), and the flange lies d7 along axis 7:
``W = p - d7 z7``. All angles are in [rad], lengths in [m].

Derivation (x_i, y_i, z_i are the axes of frame i in the base frame, c_i = cos q_i, s_i = sin q_i):

* Elbow (q4): ``|SE| = d3``, ``|EW| = d5`` and ``|SW|^2 = d3^2 + d5^2 + 2 d3 d5 c4`` (q4 = 0 is
  the stretched arm), so ``q4 = s_e acos(c4)`` with the elbow sign s_e = +-1. No solution when
  ``|SW|`` is beyond ``d3 + d5`` or below ``|d3 - d5|``.
* Arm angle (psi): with the wrist fixed, E lies on the circle about the axis u = SW / |SW| with
  centre ``S + d3 cos(beta) u`` and radius ``d3 sin(beta)``, ``cos(beta) = (d3^2 + |SW|^2 -
  d5^2) / (2 d3 |SW|)``. psi is the elbow's angle on that circle, right-handed about u, measured
  from the circle's highest point (the reference direction n0 is world z less its component
  along u; world x when SW is vertical). This is the 7th, redundant, coordinate: each psi gives
  its own elbow position. At psi = 0 or pi the elbow lies in the vertical plane through S and W,
  i.e. q3 = 0 or pi: the usual reference plane of the iiwa's arm angle (q3 = 0).
* Shoulder (q1, q2): the upper arm S -> E points along ``z3 = -y2 = (c1 s2, s1 s2, c2)``, so for
  ``e = (E - S) / d3``: ``q2 = atan2(s_s hypot(e_x, e_y), e_z)`` with the shoulder sign s_s =
  +-1, and ``q1 = atan2(s_s e_y, s_s e_x)``. When the elbow is straight above the shoulder
  (s2 = 0) axes 1 and 3 coincide and q1 = atan2(0, 0) = 0; q3 takes the rest.
* Upper-arm roll (q3): the forearm E -> W is ``d5 (c4 z3 - s4 x3)`` with ``x3 = c3 x2 + s3 z2``,
  ``x2 = (c1 c2, s1 c2, -s2)``, ``z2 = (-s1, c1, 0)``. So for ``w = (W - E) / d5``:
  ``q3 = atan2(-s_e (w . z2), -s_e (w . x2))``. The two elbow signs give the same elbow point
  with q3 differing by pi. Stretched arm (|s4| < tol): E is the same for every psi and q3 is
  free; the solver then takes the sampled psi values as q3.
* Wrist (q5, q6, q7): ``M = RotX(pi/2) R04^T R = RotZ(q5) RotX(-pi/2) RotZ(q6) RotX(pi/2)
  RotZ(q7)``, whose last column is ``(c5 s6, s5 s6, c6)`` and last row ``(-s6 c7, s6 s7, c6)``:
  ``q6 = atan2(s_w hypot(M02, M12), M22)`` with the wrist sign s_w = +-1, ``q5 = atan2(s_w M12,
  s_w M02)``, ``q7 = atan2(s_w M21, -s_w M20)``. Singular wrist (|s6| < tol, axes 5 and 7
  aligned): q5 = 0 and ``q7 = atan2(M10, M00)``.

So a pose has, for each sampled arm angle, up to 2 x 2 x 2 = 8 solutions (shoulder, elbow, wrist
signs). :class:`SEWInverseKinematics` samples ``n_psi`` arm angles (default 16, psi_k = -pi + 2 pi
k / n_psi), i.e. up to 8 n_psi candidates, and keeps those that

* lie within the joint ranges (angles wrapped to [-pi, pi) first; the iiwa's ranges are all
  narrower than +-pi, so each joint has at most one representative),
* reproduce the pose through :func:`apf_mj.robots.dh.fk_flange` (position error < 1e-7 m, largest
  rotation-matrix entry error < 1e-7; this also drops non-rigid rotation blocks),
* differ from every solution kept before by at least 1e-6 rad in some joint (wrap-aware).

The result is sorted lexicographically after rounding to 1e-9 rad, so it is deterministic. It is
empty, shape (0, 7), when the wrist centre is out of reach or every candidate violates a joint
limit. This is the analytic route throughout; no numerical iteration.
"""

from __future__ import annotations

import math

import numpy as np

from .dh import DHTable, fk_frames
from .ik_ur import _check_pose

__all__ = ["SEW_ALPHA", "SEWInverseKinematics"]

#: The twists alpha_{i-1} [rad] the closed form is derived for (the iiwa's).
SEW_ALPHA = (0.0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, np.pi / 2)

_VERIFY_POS_TOL = 1e-7  # [m]
_VERIFY_ROT_TOL = 1e-7  # largest |entry| of R_fk - R_pose
_DUP_TOL = 1e-6  # [rad], wrap-aware, every joint
_SIGNS = np.array([(s, e, w) for s in (1.0, -1.0) for e in (1.0, -1.0) for w in (1.0, -1.0)])


def _wrap(q: np.ndarray) -> np.ndarray:
    return np.mod(q + np.pi, 2.0 * np.pi) - np.pi


def _batch_fk(table: DHTable, q: np.ndarray) -> np.ndarray:
    """^0T_n of many configurations q (k, n) at once, shape (k, 4, 4): the DH chain of
    :func:`apf_mj.robots.dh.fk_flange`, joint by joint, for all rows together."""
    k = q.shape[0]
    t = np.broadcast_to(np.eye(4), (k, 4, 4)).copy()
    for i in range(table.njoints):
        th = q[:, i] + table.offset[i]
        ct, st = np.cos(th), np.sin(th)
        ca, sa = math.cos(table.alpha[i]), math.sin(table.alpha[i])
        a, d = table.a[i], table.d[i]
        m = np.zeros((k, 4, 4))
        m[:, 0, 0], m[:, 0, 1], m[:, 0, 3] = ct, -st, a
        m[:, 1, 0], m[:, 1, 1], m[:, 1, 2], m[:, 1, 3] = st * ca, ct * ca, -sa, -d * sa
        m[:, 2, 0], m[:, 2, 1], m[:, 2, 2], m[:, 2, 3] = st * sa, ct * sa, ca, d * ca
        m[:, 3, 3] = 1.0
        t = t @ m
    return t


def _rotz(q: np.ndarray) -> np.ndarray:
    """RotZ of each angle, shape (k, 3, 3)."""
    c, s = np.cos(q), np.sin(q)
    r = np.zeros((q.shape[0], 3, 3))
    r[:, 0, 0], r[:, 0, 1], r[:, 1, 0], r[:, 1, 1], r[:, 2, 2] = c, -s, s, c, 1.0
    return r


_RX_POS = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # RotX(pi/2)
_RX_NEG = _RX_POS.T  # RotX(-pi/2)


class SEWInverseKinematics:
    """The arm-angle closed form above for one table of the iiwa's structure.

    ``solver(pose)`` returns every solution found, shape (k, 7) (see the module docstring); it
    is the robot's :attr:`~apf_mj.robots.Robot.ik`, called by :func:`apf_mj.robots.ik.ik_all`.

    Args:
        table: the modified-DH table (a = 0, alpha = :data:`SEW_ALPHA`, d = (d1, 0, d3, 0, d5,
            0, d7), no offsets).
        joint_ranges: (low, high) [rad] per joint, within [-pi, pi]; solutions outside are
            dropped.
        n_psi: the number of sampled arm angles (>= 1).
        name: for the repr.
        tol: numerical slack: the stretched-elbow and singular-wrist tests (|sin| < tol), and
            the reach test (|cos q4| up to 1 + tol is clipped).

    Raises:
        ValueError: the table does not have that structure, the ranges are not 7 pairs within
            [-pi, pi], or n_psi < 1.
    """

    def __init__(
        self,
        table: DHTable,
        joint_ranges,
        *,
        n_psi: int = 16,
        name: str = "",
        tol: float = 1e-9,
    ):
        t = table
        ok = (
            t.njoints == 7
            and all(a == 0.0 for a in t.a)
            and all(math.isclose(x, y, abs_tol=1e-12) for x, y in zip(t.alpha, SEW_ALPHA))
            and t.d[1] == t.d[3] == t.d[5] == 0.0
            and all(t.d[i] > 0.0 for i in (0, 2, 4, 6))
            and all(o == 0.0 for o in t.offset)
        )
        if not ok:
            raise ValueError(
                "the SEW closed form needs a = 0, alpha = (0, -pi/2, pi/2, pi/2, -pi/2, -pi/2, "
                "pi/2), d = (d1, 0, d3, 0, d5, 0, d7) with d1, d3, d5, d7 > 0 and no offsets"
            )
        ranges = np.asarray(joint_ranges, dtype=float)
        if ranges.shape != (7, 2):
            raise ValueError(f"joint_ranges must have shape (7, 2), got {ranges.shape}")
        if np.any(ranges < -np.pi) or np.any(ranges > np.pi):
            # the candidates are wrapped to [-pi, pi): a wider range would lose representatives
            raise ValueError("joint_ranges must lie within [-pi, pi]")
        if int(n_psi) < 1:
            raise ValueError(f"n_psi must be >= 1, got {n_psi}")
        self.table = table
        self.name = name
        self.n_psi = int(n_psi)
        self.tol = float(tol)
        self.lower, self.upper = ranges[:, 0].copy(), ranges[:, 1].copy()
        self.d1, self.d3, self.d5, self.d7 = (float(t.d[i]) for i in (0, 2, 4, 6))
        #: The sampled arm angles [rad], shape (n_psi,).
        self.psi = -np.pi + 2.0 * np.pi * np.arange(self.n_psi) / self.n_psi

    def __repr__(self) -> str:
        return f"SEWInverseKinematics({self.name or 'custom'}, n_psi={self.n_psi})"

    # ---- the arm angle ---------------------------------------------------------------------
    def _circle(self, w: np.ndarray):
        """(u, centre, radius, n0, m0) of the elbow circle for wrist centre w, or None when
        |SW| is out of the elbow's range."""
        s = np.array([0.0, 0.0, self.d1])
        v = w - s
        length = float(np.linalg.norm(v))
        d3, d5 = self.d3, self.d5
        if not abs(d3 - d5) - self.tol <= length <= d3 + d5 + self.tol or length < self.tol:
            return None
        u = v / length
        cb = min(max((d3 * d3 + length * length - d5 * d5) / (2.0 * d3 * length), -1.0), 1.0)
        centre = s + d3 * cb * u
        radius = d3 * math.sqrt(max(1.0 - cb * cb, 0.0))
        n0 = np.array([0.0, 0.0, 1.0]) - u[2] * u
        if np.linalg.norm(n0) < 1e-9:  # SW vertical: measure psi from world x instead
            n0 = np.array([1.0, 0.0, 0.0]) - u[0] * u
        n0 /= np.linalg.norm(n0)
        return u, centre, radius, n0, np.cross(u, n0), length

    def arm_angle(self, q) -> float:
        """The arm angle psi [rad] of configuration q (7,) in this solver's convention; q3 when
        the arm is stretched (its elbow circle is a point); nan when |SW| is out of range."""
        q = np.asarray(q, dtype=float)
        frames = fk_frames(q, self.table)
        e, w = frames[2][:3, 3], frames[4][:3, 3]
        c = self._circle(w)
        if c is None:
            return float("nan")
        _, centre, radius, n0, m0, _ = c
        if radius < self.tol:
            return float(_wrap(np.array(q[2])))
        r = e - centre
        return float(math.atan2(r @ m0, r @ n0))

    # ---- the solutions ---------------------------------------------------------------------
    def candidates(self, pose, psi=None) -> np.ndarray:
        """Every branch at every arm angle, before the range, FK and duplicate checks: shape
        (8 k, 7) for k arm angles (``psi`` [rad], default :attr:`psi`), wrapped to [-pi, pi);
        (0, 7) when the wrist centre is out of reach."""
        t = np.asarray(pose, dtype=float)
        rot, p = t[:3, :3], t[:3, 3]
        w = p - self.d7 * rot[:, 2]
        c = self._circle(w)
        if c is None:
            return np.empty((0, 7))
        u, centre, radius, n0, m0, length = c
        d3, d5 = self.d3, self.d5
        psi = self.psi if psi is None else np.atleast_1d(np.asarray(psi, dtype=float))
        c4 = min(max((length * length - d3 * d3 - d5 * d5) / (2.0 * d3 * d5), -1.0), 1.0)
        s4_abs = math.sqrt(max(1.0 - c4 * c4, 0.0))
        stretched = s4_abs < self.tol or radius < self.tol

        k = psi.shape[0]
        # a stretched (or fully folded) arm has a point for its elbow circle: E = the centre
        elbow = centre + radius * (np.outer(np.cos(psi), n0) + np.outer(np.sin(psi), m0))
        # every (psi, sign triple): rows psi-major
        e = np.repeat((elbow - np.array([0.0, 0.0, self.d1])) / d3, 8, axis=0)  # (8k, 3)
        signs = np.tile(_SIGNS, (k, 1))
        ss, se, sw = signs[:, 0], signs[:, 1], signs[:, 2]
        psi_rows = np.repeat(psi, 8)

        q2 = np.arctan2(ss * np.hypot(e[:, 0], e[:, 1]), e[:, 2])
        q1 = np.arctan2(ss * e[:, 1], ss * e[:, 0])
        q4 = np.arctan2(se * s4_abs, c4)
        c1, s1, c2, s2 = np.cos(q1), np.sin(q1), np.cos(q2), np.sin(q2)
        x2 = np.stack([c1 * c2, s1 * c2, -s2], axis=1)
        z2 = np.stack([-s1, c1, np.zeros_like(s1)], axis=1)
        fw = (w - np.repeat(elbow, 8, axis=0)) / d5
        if stretched:
            q3 = psi_rows.copy()  # q3 is free: the sampled values
        else:
            q3 = np.arctan2(
                -se * np.einsum("ij,ij->i", fw, z2), -se * np.einsum("ij,ij->i", fw, x2)
            )

        # R04 = RotZ(q1) RotX(-pi/2) RotZ(q2) RotX(pi/2) RotZ(q3) RotX(pi/2) RotZ(q4)
        r04 = (
            _rotz(q1) @ _RX_NEG @ _rotz(q2) @ _RX_POS @ _rotz(q3) @ _RX_POS @ _rotz(q4)
        )  # (8k, 3, 3)
        m = _RX_POS @ np.swapaxes(r04, 1, 2) @ rot
        q6 = np.arctan2(sw * np.hypot(m[:, 0, 2], m[:, 1, 2]), m[:, 2, 2])
        q5 = np.arctan2(sw * m[:, 1, 2], sw * m[:, 0, 2])
        q7 = np.arctan2(sw * m[:, 2, 1], -sw * m[:, 2, 0])
        singular = np.abs(np.sin(q6)) < self.tol
        if singular.any():
            q5[singular] = 0.0
            q7[singular] = np.arctan2(m[singular, 1, 0], m[singular, 0, 0])
        return _wrap(np.stack([q1, q2, q3, q4, q5, q6, q7], axis=1))

    def solve(self, pose, psi=None) -> tuple[np.ndarray, str]:
        """(solutions (k, 7), reason): the reason says why when k == 0, else it is empty.
        ``psi`` [rad]: the arm angles to sample (default :attr:`psi`)."""
        t = _check_pose(pose)
        cand = self.candidates(t, psi)
        if len(cand) == 0:
            w = t[:3, 3] - self.d7 * t[:3, 2]
            dist = float(np.linalg.norm(w - np.array([0.0, 0.0, self.d1])))
            lo, hi = abs(self.d3 - self.d5), self.d3 + self.d5
            return np.empty((0, 7)), (
                f"pose out of reach: wrist centre p - d7*z7 at {dist:.4g} m from the shoulder "
                f"(0, 0, d1 = {self.d1:g} m), the arm spans {lo:.4g}..{hi:.4g} m"
            )
        inside = np.all((cand >= self.lower) & (cand <= self.upper), axis=1)
        cand = cand[inside]
        if len(cand) == 0:
            return np.empty((0, 7)), "every solution of the pose violates a joint limit"
        f = _batch_fk(self.table, cand)
        ep = np.linalg.norm(f[:, :3, 3] - t[:3, 3], axis=1)
        er = np.abs(f[:, :3, :3] - t[:3, :3]).max(axis=(1, 2))
        good = (ep < _VERIFY_POS_TOL) & (er < _VERIFY_ROT_TOL)
        if not good.any():
            return np.empty((0, 7)), (
                f"no IK candidate reproduces the pose (best errors {ep.min():.3g} m, "
                f"{er.min():.3g}); is the rotation block orthonormal and right-handed?"
            )
        cand = cand[good]
        kept: list[np.ndarray] = []
        for q in cand:
            if kept and np.any(np.all(np.abs(_wrap(np.asarray(kept) - q)) < _DUP_TOL, axis=1)):
                continue
            kept.append(q)
        sols = np.array(kept)
        order = np.lexsort(np.round(sols, 9).T[::-1])
        return sols[order], ""

    def __call__(self, pose, psi=None) -> np.ndarray:
        return self.solve(pose, psi)[0]
