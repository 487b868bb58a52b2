"""Compiled joint-limit repulsion and the null-space projection of redundant arms.

The numpy reference is :mod:`apf_mj.joint_limits`; tests hold the two together.

Joint limits (the paper's future work, "a part that limits joints violation"): Eq. (12)'s form in
joint space. A joint j nearer than rho_q (``joint_limit_distance`` [rad]) to a limit of its
range [q_min, q_max] is pushed away from it by

    T_lim,j = k_q (1 / max(d, 1 mm rad) - 1 / rho_q),   d = q_j - q_min (+) or q_max - q_j (-),

with k_q = ``k_joint_limit``: the continuous profile's k / d (1 - d / rho_q), which vanishes at
rho_q and grows without bound at the limit. The clamp to the range (Eq. 17) stays as the last
guard.

Null space (arms with more joints than the task's 6 dimensions): a joint-space direction z
moves the TCP by J z; its part N z with N = I - J^+ J (J^+ the damped pseudo-inverse
J^T (J J^T + lambda^2 I)^-1, lambda = :data:`NULL_SPACE_DAMPING`) moves the joints without moving
the TCP, to first order (J N z = lambda^2 (J J^T + lambda^2 I)^-1 J z, about 0).
"""

from __future__ import annotations

import math

import numpy as np

from . import njit

__all__ = ["NULL_SPACE_DAMPING", "joint_limit_torque", "null_space_project"]

#: lambda of the damped pseudo-inverse [m or rad]: keeps N bounded at singular configurations
#: (the iiwa's q = 0 stretches the arm straight up).
NULL_SPACE_DAMPING = 1e-2
_MIN_DISTANCE = 1e-3  # [rad]


@njit
def joint_limit_torque(joints, q, k, influence, out):
    """T_lim (see the module docstring) into ``out`` (n,); returns how many joints are within
    ``influence`` [rad] of a limit. ``joints`` is a JOINT array (its q_min, q_max)."""
    count = 0
    for j in range(q.shape[0]):
        out[j] = 0.0
        if k <= 0.0:
            continue
        lo = q[j] - joints[j].q_min
        hi = joints[j].q_max - q[j]
        if lo < influence:
            out[j] += k * (1.0 / max(lo, _MIN_DISTANCE) - 1.0 / influence)
            count += 1
        if hi < influence:
            out[j] -= k * (1.0 / max(hi, _MIN_DISTANCE) - 1.0 / influence)
            count += 1
    return count


# complexity 14: a numba kernel, the Cholesky solve written out in loops (no allocation)
@njit
def null_space_project(jac, z, out):
    """out = z - J^T (J J^T + lambda^2 I)^-1 J z for the 6 x n Jacobian ``jac`` (a Cholesky
    solve of the 6 x 6 system)."""
    m = jac.shape[0]
    n = jac.shape[1]
    a = np.empty((m, m))
    b = np.empty(m)
    lam2 = NULL_SPACE_DAMPING * NULL_SPACE_DAMPING
    for r in range(m):
        s = 0.0
        for j in range(n):
            s += jac[r, j] * z[j]
        b[r] = s
        for c in range(r + 1):
            s = 0.0
            for j in range(n):
                s += jac[r, j] * jac[c, j]
            a[r, c] = s + (lam2 if r == c else 0.0)
    # Cholesky A = L L^T in place (lower triangle), then L y = b, L^T x = y
    for r in range(m):
        for c in range(r + 1):
            s = a[r, c]
            for k in range(c):
                s -= a[r, k] * a[c, k]
            a[r, c] = math.sqrt(s) if r == c else s / a[c, c]
    for r in range(m):
        s = b[r]
        for k in range(r):
            s -= a[r, k] * b[k]
        b[r] = s / a[r, r]
    for r in range(m - 1, -1, -1):
        s = b[r]
        for k in range(r + 1, m):
            s -= a[k, r] * b[k]
        b[r] = s / a[r, r]
    for j in range(n):
        s = 0.0
        for r in range(m):
            s += jac[r, j] * b[r]
        out[j] = z[j] - s
