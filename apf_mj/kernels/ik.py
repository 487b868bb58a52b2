"""Compiled numerical inverse kinematics of a serial revolute chain: batched Levenberg-Marquardt.

The chain is the general one of :mod:`apf_mj.robots.chain`: ``origins`` (n, 3, 4) holds the fixed
transforms O_i, frame i = frame i-1 O_i RotZ(q_i), and ``flange`` (4, 4) places the flange in
frame n. For a target flange pose T* = (R*, p*) the error of a configuration q with flange pose
(R, p) is the 6-vector

    e(q) = [p* - p ; log(R* R^T)]

(position [m], then the rotation vector [rad] of the world-frame rotation that carries R onto
R*), and the geometric Jacobian J (6, n) of the flange frame (columns (z_j x (p - o_j); z_j))
is its first-order model, de ~ -J dq. Each seed runs damped least squares with adaptive damping
(Levenberg's): the step solves ``(J_a^T J_a + lam I) dq_a = J_a^T e`` over the active joints a
(the others stay at their seed values: the redundancy parameter of
:class:`apf_mj.robots.ik_numeric.NumericIK`); a step that lowers ``|e|^2`` is taken and lam shrinks
(x 1/3, at least 1e-12), one that does not is refused and lam grows (x 4). A step that would
move a joint by more than 0.5 rad is scaled down to that (so a seed is drawn into a nearby basin
rather than thrown across the space, which gives the small basins their share of the seeds).
Angles are wrapped to [-pi, pi) after each step, never clamped: the joint ranges are applied by
the caller, at the end.

A seed stops when both the position error [m] and the rotation error [rad] are below ``tol``
x 1e-3 (one Gauss-Newton step past ``tol``, near machine precision), when a taken step moves no
joint by more than 1e-14 rad, or after 8 slow steps in a row (refused, or keeping more than 90 %
of ``|e|^2``: a local minimum of ``|e|^2``, the pose is out of reach from there), when lam
exceeds 1e12 (no descent left), or after ``max_iter`` steps. It has converged when both errors
are below ``tol`` at the end. Everything here is in [m] and [rad].
"""

from __future__ import annotations

import math

import numpy as np

from . import njit

__all__ = ["distinct", "flange_pose", "lm_batch", "pose_error"]

_LAM0 = 1e-2  # initial damping
_LAM_MIN = 1e-12
_LAM_MAX = 1e12
_LAM_DOWN = 1.0 / 3.0
_LAM_UP = 4.0
_MAX_STEP = 0.5  # [rad] the largest joint move of one step (a longer step is scaled down)
_STALL = 1e-14  # [rad] a taken step this small: stuck
_SLOW = 0.9  # a step that keeps more than this fraction of |e|^2 (or is refused) is slow ...
_SLOW_STEPS = 8  # ... and this many slow steps in a row: stuck at a local minimum


@njit
def flange_pose(origins, flange, q, rot, org, frot, fpos):
    """Frames 1..n (rotations ``rot`` (n, 3, 3), origins ``org`` (n, 3)) and the flange pose
    (``frot`` (3, 3), ``fpos`` (3,)) at joint angles q (n,), all in the base frame, written in
    place: ^0T_i = ^0T_{i-1} O_i RotZ(q_i), flange = ^0T_n ``flange``."""
    r = np.eye(3)
    p = np.zeros(3)
    nr = np.empty((3, 3))
    for i in range(origins.shape[0]):
        o = origins[i]
        ct, st = math.cos(q[i]), math.sin(q[i])
        for k in range(3):
            org[i, k] = p[k] + r[k, 0] * o[0, 3] + r[k, 1] * o[1, 3] + r[k, 2] * o[2, 3]
            r0 = r[k, 0] * o[0, 0] + r[k, 1] * o[1, 0] + r[k, 2] * o[2, 0]
            r1 = r[k, 0] * o[0, 1] + r[k, 1] * o[1, 1] + r[k, 2] * o[2, 1]
            nr[k, 0] = r0 * ct + r1 * st
            nr[k, 1] = r1 * ct - r0 * st
            nr[k, 2] = r[k, 0] * o[0, 2] + r[k, 1] * o[1, 2] + r[k, 2] * o[2, 2]
        for k in range(3):
            p[k] = org[i, k]
            for c in range(3):
                r[k, c] = nr[k, c]
                rot[i, k, c] = nr[k, c]
    for k in range(3):
        fpos[k] = p[k] + r[k, 0] * flange[0, 3] + r[k, 1] * flange[1, 3] + r[k, 2] * flange[2, 3]
        for c in range(3):
            frot[k, c] = r[k, 0] * flange[0, c] + r[k, 1] * flange[1, c] + r[k, 2] * flange[2, c]


@njit
def pose_error(target, frot, fpos, err):
    """The 6-vector ``err`` = [p* - p; log(R* R^T)] of the flange (``frot``, ``fpos``) against
    ``target`` (4, 4) (module docstring); returns ``|e|^2``. The rotation vector's angle is in
    [0, pi]; near pi its axis comes from the symmetric part of R* R^T."""
    m = np.empty((3, 3))
    for k in range(3):
        err[k] = target[k, 3] - fpos[k]
        for c in range(3):
            m[k, c] = (
                target[k, 0] * frot[c, 0] + target[k, 1] * frot[c, 1] + target[k, 2] * frot[c, 2]
            )
    vx, vy, vz = m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]
    s = 0.5 * math.sqrt(vx * vx + vy * vy + vz * vz)  # sin(theta)
    c = 0.5 * (m[0, 0] + m[1, 1] + m[2, 2] - 1.0)  # cos(theta)
    th = math.atan2(s, c)
    if c > 0.0 or s > 1e-4:
        f = 0.5 * th / s if s > 1e-300 else 0.5
        err[3], err[4], err[5] = f * vx, f * vy, f * vz
    else:  # theta near pi: (M + M^T) / 2 - cos(theta) I = (1 - cos(theta)) a a^T
        k = 0
        if m[1, 1] > m[k, k]:
            k = 1
        if m[2, 2] > m[k, k]:
            k = 2
        d = 1.0 - c
        ak = math.sqrt(max((m[k, k] - c) / d, 1e-300))
        a = np.empty(3)
        for j in range(3):
            a[j] = ak if j == k else (m[j, k] + m[k, j]) / (2.0 * d * ak)
        if a[0] * vx + a[1] * vy + a[2] * vz < 0.0:
            th = -th
        n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
        for j in range(3):
            err[3 + j] = th * a[j] / n
    total = 0.0
    for k in range(6):
        total += err[k] * err[k]
    return total


@njit
def _jacobian(rot, org, fpos, active, jac):
    """Columns of the geometric flange Jacobian for the active joints: jac (6, len(active))."""
    for a in range(active.shape[0]):
        j = active[a]
        zx, zy, zz = rot[j, 0, 2], rot[j, 1, 2], rot[j, 2, 2]
        rx, ry, rz = fpos[0] - org[j, 0], fpos[1] - org[j, 1], fpos[2] - org[j, 2]
        jac[0, a] = zy * rz - zz * ry
        jac[1, a] = zz * rx - zx * rz
        jac[2, a] = zx * ry - zy * rx
        jac[3, a], jac[4, a], jac[5, a] = zx, zy, zz


# complexity 14: the normal equations, their Cholesky factor and the two triangular solves, as
# plain loops (the kernel allocates nothing per step)
@njit
def _damped_step(jac, err, lam, a_mat, rhs, dq):
    """dq = (J^T J + lam I)^-1 J^T e by Cholesky; False when the matrix is not positive
    definite in floating point (then the caller raises lam)."""
    m = jac.shape[1]
    for i in range(m):
        s = 0.0
        for k in range(6):
            s += jac[k, i] * err[k]
        rhs[i] = s
        for j in range(i + 1):
            s = 0.0
            for k in range(6):
                s += jac[k, i] * jac[k, j]
            a_mat[i, j] = s
        a_mat[i, i] += lam
    # in place: lower triangle of a_mat becomes L, A = L L^T
    for j in range(m):
        s = a_mat[j, j]
        for k in range(j):
            s -= a_mat[j, k] * a_mat[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        a_mat[j, j] = d
        for i in range(j + 1, m):
            s = a_mat[i, j]
            for k in range(j):
                s -= a_mat[i, k] * a_mat[j, k]
            a_mat[i, j] = s / d
    for i in range(m):  # L y = rhs
        s = rhs[i]
        for k in range(i):
            s -= a_mat[i, k] * dq[k]
        dq[i] = s / a_mat[i, i]
    for i in range(m - 1, -1, -1):  # L^T dq = y
        s = dq[i]
        for k in range(i + 1, m):
            s -= a_mat[k, i] * dq[k]
        dq[i] = s / a_mat[i, i]
    return True


@njit
def _wrap(x):
    """x [rad] wrapped to [-pi, pi)."""
    return (x + math.pi) % (2.0 * math.pi) - math.pi


@njit
def _norms(err):
    ep = math.sqrt(err[0] * err[0] + err[1] * err[1] + err[2] * err[2])
    er = math.sqrt(err[3] * err[3] + err[4] * err[4] + err[5] * err[5])
    return ep, er


# complexity 17: one Levenberg-Marquardt loop per seed, its accept / refuse branches and the
# stopping rules of the module docstring
@njit
def lm_batch(origins, flange, target, seeds, active, max_iter, tol):
    """Levenberg-Marquardt from every seed (module docstring).

    Args:
        origins: (n, 3, 4) the chain's fixed joint transforms O_i.
        flange: (4, 4) the flange frame in joint frame n.
        target: (4, 4) the flange pose to reach, in the base frame.
        seeds: (m, n) start configurations [rad]; the joints not in ``active`` keep their seed
            values.
        active: (k,) int64 indices of the joints that move (k >= 1).
        max_iter: most steps per seed (taken or refused).
        tol: convergence threshold of both |position error| [m] and |rotation error| [rad].

    Returns:
        (q (m, n) final angles [rad] (active joints wrapped to [-pi, pi)), converged (m,) bool,
        position error (m,) [m], rotation error (m,) [rad], steps (m,) int64 taken).
    """
    n = origins.shape[0]
    m = seeds.shape[0]
    k = active.shape[0]
    q_out = seeds.copy()
    ok = np.zeros(m, dtype=np.bool_)
    pos_err = np.empty(m)
    rot_err = np.empty(m)
    steps = np.zeros(m, dtype=np.int64)
    rot = np.empty((n, 3, 3))
    org = np.empty((n, 3))
    frot = np.empty((3, 3))
    fpos = np.empty(3)
    err = np.empty(6)
    err_try = np.empty(6)
    jac = np.empty((6, k))
    a_mat = np.empty((k, k))
    rhs = np.empty(k)
    dq = np.empty(k)
    q = np.empty(n)
    q_try = np.empty(n)
    stop = tol * 1e-3
    for s in range(m):
        for i in range(n):
            q[i] = seeds[s, i]
        flange_pose(origins, flange, q, rot, org, frot, fpos)
        cost = pose_error(target, frot, fpos, err)
        _jacobian(rot, org, fpos, active, jac)
        lam = _LAM0
        taken = 0
        slow = 0
        for _ in range(max_iter):
            ep, er = _norms(err)
            if ep < stop and er < stop:
                break
            if slow >= _SLOW_STEPS:
                break
            if not _damped_step(jac, err, lam, a_mat, rhs, dq):
                lam *= _LAM_UP
                slow += 1
                if lam > _LAM_MAX:
                    break
                continue
            for i in range(n):
                q_try[i] = q[i]
            big = 0.0
            for a in range(k):
                big = max(big, abs(dq[a]))
            scale = _MAX_STEP / big if big > _MAX_STEP else 1.0
            for a in range(k):
                q_try[active[a]] = _wrap(q[active[a]] + scale * dq[a])
            flange_pose(origins, flange, q_try, rot, org, frot, fpos)
            cost_try = pose_error(target, frot, fpos, err_try)
            if cost_try < cost:
                slow = slow + 1 if cost_try > _SLOW * cost else 0
                for i in range(n):
                    q[i] = q_try[i]
                for i in range(6):
                    err[i] = err_try[i]
                cost = cost_try
                _jacobian(rot, org, fpos, active, jac)
                lam = max(lam * _LAM_DOWN, _LAM_MIN)
                taken += 1
                if big < _STALL:
                    break
            else:
                slow += 1
                lam *= _LAM_UP
                if lam > _LAM_MAX:
                    break
        ep, er = _norms(err)
        for i in range(n):
            q_out[s, i] = q[i]
        pos_err[s] = ep
        rot_err[s] = er
        ok[s] = ep < tol and er < tol
        steps[s] = taken
    return q_out, ok, pos_err, rot_err, steps


@njit
def distinct(q, periodic, tol):
    """The rows of q (m, n) [rad] to keep, in order, and how many rows each stands for: a row
    whose every joint lies within ``tol`` [rad] of a row kept before it is a duplicate of the
    first such row. Where ``periodic[j]`` is true the difference of joint j is taken modulo
    2 pi (wrap-aware). Returns (indices (k,) int64, counts (k,) int64)."""
    m, n = q.shape
    keep = np.empty(m, dtype=np.int64)
    counts = np.zeros(m, dtype=np.int64)
    count = 0
    for s in range(m):
        dup = False
        for t in range(count):
            r = keep[t]
            same = True
            for j in range(n):
                d = q[s, j] - q[r, j]
                if periodic[j]:
                    d = _wrap(d)
                if abs(d) >= tol:
                    same = False
                    break
            if same:
                counts[t] += 1
                dup = True
                break
        if not dup:
            keep[count] = s
            counts[count] = 1
            count += 1
    return keep[:count], counts[:count]
