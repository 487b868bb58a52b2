"""Closed-form inverse kinematics of the UR arms (UR3, UR5, UR10) from their modified-DH tables.

Convention (see :mod:`apf_mj.robots.dh`):
``^{i-1}T_i = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i)
TransZ(d_i)`` with a = (0, 0, a2, a3, 0, 0), alpha = (0, pi/2, 0, 0, pi/2, -pi/2) and
d = (d1, 0, 0, d4, d5, d6); for the paper's UR5 (:data:`UR5_DH`) a2 = -0.425 m, a3 = -0.39225 m,
d1 = 0.089159 m, d4 = 0.10915 m, d5 = 0.09465 m, d6 = 0.0823 m. The UR3 and UR10 have the same
structure with other lengths (:mod:`apf_mj.robots`): :class:`URInverseKinematics` takes them from
the table. All angles are in [rad], lengths in [m].

Derivation for this table (x_i, y_i, z_i are the axes of frame i in the base frame):

* Frame 6 sits at ``o6 = o5 + d6 y5`` with ``z6 = y5``, so the wrist centre is
  ``p5 = p6 - d6 z6``. Joints 2, 3, 4 turn about ``z2 = z3 = z4 = -y1`` and every link offset
  between frame 1 and frame 5 lies in the plane normal to y1, except ``d4`` along ``z4 = -y1``.
  Hence ``p5 . y1 = -d4`` with ``y1 = (-sin q1, cos q1, 0)``. Writing ``p5 = r (cos phi, sin phi)``
  in the xy plane, ``sin(q1 - phi) = d4 / r``, i.e.
  ``q1 = phi + atan2(d4, +-sqrt(r^2 - d4^2))``: two branches ("shoulder left/right"),
  no real solution when the wrist centre is closer than d4 to the base z axis.
* Expressed in frame 6, ``y1 = -(s5 c6, -s5 s6, c5)``. So ``cos q5 = -z6 . y1`` (equivalently
  ``-(p6 . y1 + d4) / d6``, the usual "q5 from the flange position" formula) and
  ``|sin q5| = hypot(x6 . y1, y6 . y1)``; ``q5 = atan2(+-|sin q5|, cos q5)`` gives the two
  wrist branches. Using atan2 instead of acos keeps q5 accurate near sin q5 = 0.
* ``q6 = atan2(s5 (y6 . y1), -s5 (x6 . y1))`` (only the sign of s5 matters).
* With q1, q5, q6 known, ``^1T_4 = (^0T_1)^-1 ^0T_6 (^4T_6)^-1 = RotX(pi/2) RotZ(q2 + q3 + q4)``
  plus the origin ``(a2 c2 + a3 c23, -d4, a2 s2 + a3 s23)``: a planar 2R problem.
  ``cos q3 = (x^2 + z^2 - a2^2 - a3^2) / (2 a2 a3)``, ``q3 = +-acos`` (two elbow branches),
  ``q2 = atan2(z, x) - atan2(a3 s3, a2 + a3 c3)``, and ``q4 = atan2(R14[2,0], R14[0,0]) - q2 - q3``.

That makes at most 2 x 2 x 2 = 8 solutions. Every candidate is checked with :func:`fk_flange`
(position error < 1e-7 m, largest rotation-matrix entry error < 1e-7) and dropped otherwise.

Singular wrist: when ``|sin q5| < tol`` (q5 = 0 or pi, e.g. the paper's Table 3 start
q = (4pi/3, -pi/2, 0, 0, pi, 0)) the joint-6 axis is parallel to the joint 2, 3, 4 axes, the
formula for q6 degenerates to atan2(0, 0), and the arm has a one-parameter self-motion (q6 free,
q2, q3, q4 following). The solver then fixes ``q6 = q6_free`` (default 0) and solves q2, q3, q4
for it, so a singular pose still gives valid solutions; the two q5 branches coincide and are
merged. Because joint 6 is offset from joint 4 by d5, whether that branch closes can depend on
q6_free: the Table 3 start is also fully stretched (q3 = 0), so on its shoulder branch
q6_free = 0 returns the start q itself, q6_free in (-pi, 0) two elbow solutions and
q6_free in (0, pi) none; the other shoulder branch is not singular and unaffected.

Returned angles are wrapped to [-pi, pi), de-duplicated (wrap-aware, 1e-6 rad) and sorted
lexicographically after rounding to 1e-9 rad, so the output is deterministic.
"""

from __future__ import annotations

import math

import numpy as np

from apf_mj.errors import ApfMjError
from apf_mj.robots.dh import UR5_DH, DHTable, dh_transform, fk_flange

__all__ = ["MAX_WRIST_REACH", "URInverseKinematics", "UnreachablePoseError", "wrap_angle"]


class URInverseKinematics:
    """The closed form above for one UR-type DH table (the UR3, UR5 and UR10 share it).

    ``solver(pose, q6_free=0.0, tol=1e-9)`` returns every solution, shape (k, 6), as
    :func:`~apf_mj.robots.ik.ik_all` documents; :meth:`solve` also says why when there is none.
    It is a robot's :attr:`~apf_mj.robots.Robot.ik`.

    Raises:
        ValueError: the table does not have the structure the closed form is derived for.
    """

    def __init__(self, table: DHTable, name: str = ""):
        t = table
        ok = (
            t.njoints == 6
            and t.a[0] == t.a[1] == t.a[4] == t.a[5] == 0.0
            and t.d[1] == t.d[2] == 0.0
            and t.alpha[0] == t.alpha[2] == t.alpha[3] == 0.0
            and np.isclose(t.alpha[1], np.pi / 2)
            and np.isclose(t.alpha[4], np.pi / 2)
            and np.isclose(t.alpha[5], -np.pi / 2)
            and all(o == 0.0 for o in t.offset)
            and t.a[2] != 0.0
            and t.a[3] != 0.0
        )
        if not ok:
            raise ValueError(
                "the UR closed form needs a = (0, 0, a2, a3, 0, 0), alpha = (0, pi/2, 0, 0, "
                "pi/2, -pi/2), d = (d1, 0, 0, d4, d5, d6) and no offsets"
            )
        self.table = table
        self.name = name
        self.a2, self.a3 = float(t.a[2]), float(t.a[3])
        self.d1, self.d4, self.d5, self.d6 = (float(t.d[i]) for i in (0, 3, 4, 5))
        self.alpha4, self.alpha5 = float(t.alpha[4]), float(t.alpha[5])
        #: Largest distance [m] of the wrist centre p5 from the shoulder point (0, 0, d1): the
        #: in-plane links a2, a3, d5 stretched out, plus the out-of-plane offset d4.
        self.max_wrist_reach = float(np.hypot(abs(self.a2) + abs(self.a3) + self.d5, self.d4))

    def __repr__(self) -> str:
        return f"URInverseKinematics({self.name or 'custom'})"

    def solve(self, pose, *, q6_free: float = 0.0, tol: float = 1e-9) -> tuple[np.ndarray, str]:
        """(solutions (k, 6), reason): the reason says why when k == 0, else it is empty."""
        return _solve(self, _check_pose(pose), float(q6_free), float(tol))

    def __call__(self, pose, *, q6_free: float = 0.0, tol: float = 1e-9) -> np.ndarray:
        return self.solve(pose, q6_free=q6_free, tol=tol)[0]


_UR5_IK = URInverseKinematics(UR5_DH, "ur5")
#: The UR5's largest wrist-centre reach [m] (:attr:`URInverseKinematics.max_wrist_reach`).
MAX_WRIST_REACH = _UR5_IK.max_wrist_reach

_VERIFY_POS_TOL = 1e-7  # [m]
_VERIFY_ROT_TOL = 1e-7  # largest |entry| of R_fk - R_pose
_DUP_TOL = 1e-6  # [rad], wrap-aware, every joint


class UnreachablePoseError(ApfMjError):
    """No joint configuration of the robot reaches the requested flange pose.

    Attributes:
        pose: the requested 4x4 flange transform (a copy), shape (4, 4).
        reason: why, in words (also the exception message).
    """

    def __init__(self, pose: np.ndarray, reason: str):
        self.pose = np.array(pose, dtype=float, copy=True)
        self.reason = reason
        super().__init__(reason)


def wrap_angle(q) -> np.ndarray:
    """Wrap angles [rad] to [-pi, pi); any shape."""
    return np.mod(np.asarray(q, dtype=float) + np.pi, 2.0 * np.pi) - np.pi


def _check_pose(pose) -> np.ndarray:
    t = np.asarray(pose, dtype=float)
    if t.shape != (4, 4):
        raise ValueError(f"pose must be a 4x4 homogeneous transform, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("pose contains non-finite entries")
    return t


def _inv_rigid(t: np.ndarray) -> np.ndarray:
    r = t[:3, :3]
    out = np.eye(4)
    out[:3, :3] = r.T
    out[:3, 3] = -r.T @ t[:3, 3]
    return out


def _pose_error(q: np.ndarray, t: np.ndarray, table: DHTable) -> tuple[float, float]:
    f = fk_flange(q, table)
    return (
        float(np.linalg.norm(f[:3, 3] - t[:3, 3])),
        float(np.max(np.abs(f[:3, :3] - t[:3, :3]))),
    )


# complexity 13: the closed form's three nested branches and the singular wrist, as derived
def _solve(
    c: URInverseKinematics, t: np.ndarray, q6_free: float, tol: float
) -> tuple[np.ndarray, str]:
    """All verified solutions (k, 6) of solver ``c`` and, when k == 0, the reason."""
    r06 = t[:3, :3]
    p6 = t[:3, 3]
    x6, y6, z6 = r06[:, 0], r06[:, 1], r06[:, 2]
    p5 = p6 - c.d6 * z6

    # Necessary reach condition on the wrist centre.
    dist5 = float(np.linalg.norm(p5 - np.array([0.0, 0.0, c.d1])))
    if dist5 > c.max_wrist_reach + tol:
        return np.empty((0, 6)), (
            f"pose out of reach: wrist centre p5 = p6 - d6*z6 at {dist5:.4g} m from the shoulder "
            f"(0, 0, d1 = {c.d1:g} m), the arm reaches at most {c.max_wrist_reach:.4g} m"
        )

    # q1: p5 . y1 = -d4.
    r = float(np.hypot(p5[0], p5[1]))
    if r < c.d4 - tol:
        return np.empty((0, 6)), (
            f"no real solution for q1: wrist centre at {r:.4g} m from the base z axis, less than "
            f"the shoulder offset d4 = {c.d4:g} m (pose out of reach)"
        )
    phi = math.atan2(p5[1], p5[0])
    root = math.sqrt(max(r * r - c.d4 * c.d4, 0.0))

    candidates = []
    elbow_dists = []
    for q1 in (phi + math.atan2(c.d4, root), phi + math.atan2(c.d4, -root)):
        c1, s1 = math.cos(q1), math.sin(q1)
        c5 = -(c1 * z6[1] - s1 * z6[0])  # -(z6 . y1), y1 = (-s1, c1, 0)
        xy = c1 * x6[1] - s1 * x6[0]
        yy = c1 * y6[1] - s1 * y6[0]
        abs_s5 = math.hypot(xy, yy)
        t01_inv = _inv_rigid(dh_transform(0.0, 0.0, c.d1, q1))
        for sign in (1.0, -1.0):
            q5 = math.atan2(sign * abs_s5, c5)
            if abs_s5 < tol:
                q6 = float(q6_free)  # singular wrist: q6 is free, q2, q3, q4 follow it
            else:
                q6 = math.atan2(sign * yy, -sign * xy)
            t46 = dh_transform(0.0, c.alpha4, c.d5, q5) @ dh_transform(0.0, c.alpha5, c.d6, q6)
            t14 = t01_inv @ t @ _inv_rigid(t46)
            px, pz = float(t14[0, 3]), float(t14[2, 3])
            dist2 = px * px + pz * pz
            elbow_dists.append(math.sqrt(dist2))
            c3 = (dist2 - c.a2 * c.a2 - c.a3 * c.a3) / (2.0 * c.a2 * c.a3)
            if abs(c3) > 1.0 + tol:
                continue
            c3 = min(max(c3, -1.0), 1.0)
            s3_abs = math.sqrt(1.0 - c3 * c3)
            q234 = math.atan2(t14[2, 0], t14[0, 0])
            for s3 in (s3_abs, -s3_abs):
                q3 = math.atan2(s3, c3)
                q2 = math.atan2(pz, px) - math.atan2(c.a3 * s3, c.a2 + c.a3 * c3)
                q4 = q234 - q2 - q3
                candidates.append((q1, q2, q3, q4, q5, q6))

    if not candidates:
        lo, hi = abs(abs(c.a2) - abs(c.a3)), abs(c.a2) + abs(c.a3)
        dists = ", ".join(f"{d:.4g}" for d in elbow_dists)
        return np.empty((0, 6)), (
            f"pose out of reach: the elbow cannot close for any shoulder/wrist branch (joint-4 "
            f"origin at {dists} m from the joint-2 axis; links a2, a3 reach {lo:.4g}..{hi:.4g} m)"
        )

    verified: list[np.ndarray] = []
    worst = (0.0, 0.0)
    for q in wrap_angle(candidates):
        if verified and np.any(
            np.all(np.abs(wrap_angle(np.asarray(verified) - q)) < _DUP_TOL, axis=1)
        ):
            continue  # duplicate of a solution already verified: skip the FK check
        ep, er = _pose_error(q, t, c.table)
        if ep < _VERIFY_POS_TOL and er < _VERIFY_ROT_TOL:
            verified.append(q)
        else:
            worst = max(worst, (ep, er))
    if not verified:
        return np.empty((0, 6)), (
            f"no IK candidate reproduces the pose (best errors {worst[0]:.3g} m, {worst[1]:.3g}); "
            "is the rotation block orthonormal and right-handed? (pose out of reach)"
        )

    sols = np.array(verified)
    keys = np.round(sols, 9)
    order = np.lexsort(keys.T[::-1])
    return sols[order], ""
