"""The APF planner step compiled with numba: the same algorithm as :mod:`apf_mj.planner`.

:class:`APFPlanner` is the readable reference (numpy, MuJoCo's ``mj_kinematics``); a step costs
~200 us, nearly all of it numpy's per-call overhead on arrays of 3 to 80 elements.
:class:`FastAPFPlanner` runs the whole step (the modified-DH kinematics of Eq. (1), the
attraction, the critical points, every field, Eqs. (13)-(17), the local-minimum window and the
escape) in one compiled function with no allocation. Tests hold it to the reference: the same
decisions and joint trajectories to 1e-9 rad over whole episodes.

Obstacles are packed into arrays: a field kind and 16 parameters per field.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from .dh import UR5_DH
from .fields import FloorField, LiteralGantryField, RadialGantryField, SphereField
from .planner import APFPlanner, StepInfo

__all__ = ["FastAPFPlanner", "numba_available"]

try:
    import numba

    _njit = numba.njit(cache=True, fastmath=False, nogil=True)
except ImportError:  # pragma: no cover - numba is a dependency
    numba = None

    def _njit(f):
        return f


SPHERE, GANTRY_RADIAL, GANTRY_LITERAL, FLOOR = 0, 1, 2, 3
_MIN_CLEAR = 1e-3  # apf_mj.fields.MIN_CLEARANCE
_TIE = 1e-9  # apf_mj.planner._TIE


def numba_available() -> bool:
    return numba is not None


# ---------------------------------------------------------------------------------------------
# Kernels
@_njit
def _fk(q, a, alpha, d, rot, pos):
    """Eq. (1): world rotation (6, 3, 3) and origin (6, 3) of DH frames 1..6."""
    r = np.eye(3)
    p = np.zeros(3)
    for i in range(6):
        ct, st = math.cos(q[i]), math.sin(q[i])
        ca, sa = math.cos(alpha[i]), math.sin(alpha[i])
        # ^{i-1}T_i, as printed before Eq. (1)
        m00, m01, m02 = ct, -st, 0.0
        m10, m11, m12 = st * ca, ct * ca, -sa
        m20, m21, m22 = st * sa, ct * sa, ca
        tx, ty, tz = a[i], -d[i] * sa, d[i] * ca
        np0 = p[0] + r[0, 0] * tx + r[0, 1] * ty + r[0, 2] * tz
        np1 = p[1] + r[1, 0] * tx + r[1, 1] * ty + r[1, 2] * tz
        np2 = p[2] + r[2, 0] * tx + r[2, 1] * ty + r[2, 2] * tz
        nr = np.empty((3, 3))
        for k in range(3):
            nr[k, 0] = r[k, 0] * m00 + r[k, 1] * m10 + r[k, 2] * m20
            nr[k, 1] = r[k, 0] * m01 + r[k, 1] * m11 + r[k, 2] * m21
            nr[k, 2] = r[k, 0] * m02 + r[k, 1] * m12 + r[k, 2] * m22
        r = nr
        p[0], p[1], p[2] = np0, np1, np2
        rot[i] = r
        pos[i] = p


@_njit
def _mat2quat(r, out):
    """Unit quaternion (w, x, y, z) of a rotation matrix, w >= 0 (as mju_mat2Quat)."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0:
        out[0] = 0.5 * math.sqrt(1 + tr)
        out[1] = 0.25 * (r[2, 1] - r[1, 2]) / out[0]
        out[2] = 0.25 * (r[0, 2] - r[2, 0]) / out[0]
        out[3] = 0.25 * (r[1, 0] - r[0, 1]) / out[0]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        out[1] = 0.5 * math.sqrt(1 + r[0, 0] - r[1, 1] - r[2, 2])
        out[0] = 0.25 * (r[2, 1] - r[1, 2]) / out[1]
        out[2] = 0.25 * (r[0, 1] + r[1, 0]) / out[1]
        out[3] = 0.25 * (r[0, 2] + r[2, 0]) / out[1]
    elif r[1, 1] > r[2, 2]:
        out[2] = 0.5 * math.sqrt(1 - r[0, 0] + r[1, 1] - r[2, 2])
        out[0] = 0.25 * (r[0, 2] - r[2, 0]) / out[2]
        out[1] = 0.25 * (r[0, 1] + r[1, 0]) / out[2]
        out[3] = 0.25 * (r[1, 2] + r[2, 1]) / out[2]
    else:
        out[3] = 0.5 * math.sqrt(1 - r[0, 0] - r[1, 1] + r[2, 2])
        out[0] = 0.25 * (r[1, 0] - r[0, 1]) / out[3]
        out[1] = 0.25 * (r[0, 2] + r[2, 0]) / out[3]
        out[2] = 0.25 * (r[1, 2] + r[2, 1]) / out[3]
    n = math.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2 + out[3] ** 2)
    s = 1.0 / n if out[0] >= 0 else -1.0 / n
    for k in range(4):
        out[k] *= s


@_njit
def _distance(kind, prm, x, y, z):
    """Signed distance [m] of a point to field ``kind``'s obstacle (see _pack)."""
    if kind == SPHERE:
        dx, dy, dz = x - prm[0], y - prm[1], z - prm[2]
        return math.sqrt(dx * dx + dy * dy + dz * dz) - prm[3]
    if kind == FLOOR:
        return z - prm[0]
    # gantry: local = R^T (p - c); rectangle [rin, rout] x [-hz, hz] in (r, z)
    dx, dy, dz = x - prm[0], y - prm[1], z - prm[2]
    lx = prm[3] * dx + prm[6] * dy + prm[9] * dz
    ly = prm[4] * dx + prm[7] * dy + prm[10] * dz
    lz = prm[5] * dx + prm[8] * dy + prm[11] * dz
    r = math.sqrt(lx * lx + ly * ly)
    rc, hr, hz = prm[15], 0.5 * (prm[13] - prm[12]), prm[14]
    qr = abs(r - rc) - hr
    qz = abs(lz) - hz
    if qr > 0.0 or qz > 0.0:
        return math.hypot(max(qr, 0.0), max(qz, 0.0))
    return max(qr, qz)


@_njit
def _force(kind, prm, x, y, z, clear, radius, k_rep, out):
    """Repulsive force (world) of field ``kind`` at a critical point, into out (3,)."""
    mag = k_rep / max(clear, _MIN_CLEAR)
    if kind == SPHERE:
        vx, vy, vz = x - prm[0], y - prm[1], z - prm[2]
        n = math.sqrt(vx * vx + vy * vy + vz * vz)
        if n > 0.0:
            out[0], out[1], out[2] = mag * vx / n, mag * vy / n, mag * vz / n
        else:
            out[0], out[1], out[2] = mag, 0.0, 0.0
        return
    if kind == FLOOR:
        out[0], out[1], out[2] = 0.0, 0.0, mag
        return
    dx, dy, dz = x - prm[0], y - prm[1], z - prm[2]
    lx = prm[3] * dx + prm[6] * dy + prm[9] * dz
    ly = prm[4] * dx + prm[7] * dy + prm[10] * dz
    lz = prm[5] * dx + prm[8] * dy + prm[11] * dz
    r = math.sqrt(lx * lx + ly * ly)
    rin, rout, hz = prm[12], prm[13], prm[14]
    fx = fy = fz = 0.0
    radial = True
    if kind == GANTRY_LITERAL:
        outside = abs(lz) > hz
        region = 0
        if not outside and r < rin:
            region = 1
        elif outside and r >= rin:
            region = 2
        elif outside and r < rin:
            region = 3
        if region != 0:
            radial = False
            r_eff = rin - radius
            ex = -k_rep / max(r_eff - lx, _MIN_CLEAR)  # Eq. (20)
            ey = -k_rep / max(r_eff - ly, _MIN_CLEAR)
            gap = max(abs(lz) - hz - radius, _MIN_CLEAR)
            ez = (1.0 if lz > 0 else (-1.0 if lz < 0 else 0.0)) * k_rep / gap  # Eq. (21)
            if region == 1:
                fx, fy = ex, ey
            elif region == 2:
                fz = ez
            else:  # Eq. (24)
                fx, fy, fz = ex, ey, ez
    if radial:  # the gradient of the meridian rectangle distance
        rc, hr = prm[15], 0.5 * (rout - rin)
        sr = 1.0 if r >= rc else -1.0
        sz = 1.0 if lz >= 0.0 else -1.0
        qr = abs(r - rc) - hr
        qz = abs(lz) - hz
        if qr <= 0.0 and qz <= 0.0:
            gr = 1.0 if qr >= qz else 0.0
            gz = 0.0 if qr >= qz else 1.0
        else:
            gr = max(qr, 0.0)
            gz = max(qz, 0.0)
        n = math.sqrt(gr * gr + gz * gz)
        gr, gz = sr * gr / n, sz * gz / n
        if r > 0.0:
            ux, uy = lx / r, ly / r
        else:
            ux, uy = 1.0, 0.0
        fx, fy, fz = mag * gr * ux, mag * gr * uy, mag * gz
    # Eq. (25): back to the world frame, F = R F_local
    out[0] = prm[3] * fx + prm[4] * fy + prm[5] * fz
    out[1] = prm[6] * fx + prm[7] * fy + prm[8] * fz
    out[2] = prm[9] * fx + prm[10] * fy + prm[11] * fz


@_njit
def _step(
    q,
    dh_a,
    dh_alpha,
    dh_d,
    cap_p0,
    cap_p1,
    cap_link,
    sample_cap,
    sample_t,
    sample_radius,
    link_index,
    fkind,
    fprm,
    finfl,
    flinks,
    n_obstacles,
    goal_pos,
    goal_quat,
    prm,
    q_min,
    q_max,
    win_q,
    win_steps,
    wsum,
    wsumsq,
    wlast,
    istate,
    fstate,
    esc_dir,
    q_out,
    info,
):
    """One planner step; mirrors APFPlanner.step. See _pack for the argument layout."""
    (
        k_att_p,
        k_att_o,
        k_rep,
        tol_p,
        tol_o,
        slow_d,
        slow_a,
        fade_d,
        fade_a,
        step_size,
        profile,
        min_thr,
        escape_on,
        max_escapes,
        escape_steps,
        escape_gain,
    ) = (
        prm[0],
        prm[1],
        prm[2],
        prm[3],
        prm[4],
        prm[5],
        prm[6],
        prm[7],
        prm[8],
        prm[9],
        prm[10],
        prm[11],
        prm[12],
        prm[13],
        prm[14],
        prm[15],
    )
    paper_weights, k_firas = prm[16], prm[17]
    gain = 1.0 if profile == 2.0 else k_rep
    rot = np.empty((6, 3, 3))
    org = np.empty((6, 3))
    _fk(q, dh_a, dh_alpha, dh_d, rot, org)
    fp = org[5]
    quat = np.empty(4)
    _mat2quat(rot[5], quat)
    # attraction, Eqs. (8)-(11)
    dpx, dpy, dpz = goal_pos[0] - fp[0], goal_pos[1] - fp[1], goal_pos[2] - fp[2]
    pos_err = math.sqrt(dpx * dpx + dpy * dpy + dpz * dpz)
    qc0, qc1, qc2, qc3 = quat[0], quat[1], quat[2], quat[3]
    if goal_quat[0] * qc0 + goal_quat[1] * qc1 + goal_quat[2] * qc2 + goal_quat[3] * qc3 < 0:
        qc0, qc1, qc2, qc3 = -qc0, -qc1, -qc2, -qc3
    ef, fx_, fy_, fz_ = goal_quat[0], goal_quat[1], goal_quat[2], goal_quat[3]
    eo0 = qc0 * fx_ - ef * qc1 - (fy_ * qc3 - fz_ * qc2)
    eo1 = qc0 * fy_ - ef * qc2 - (fz_ * qc1 - fx_ * qc3)
    eo2 = qc0 * fz_ - ef * qc3 - (fx_ * qc2 - fy_ * qc1)
    dot = abs(
        goal_quat[0] * quat[0]
        + goal_quat[1] * quat[1]
        + goal_quat[2] * quat[2]
        + goal_quat[3] * quat[3]
    )
    ng = math.sqrt(goal_quat[0] ** 2 + goal_quat[1] ** 2 + goal_quat[2] ** 2 + goal_quat[3] ** 2)
    nq = math.sqrt(quat[0] ** 2 + quat[1] ** 2 + quat[2] ** 2 + quat[3] ** 2)
    ang_err = 2.0 * math.acos(min(1.0, dot / (ng * nq)))
    wrench = np.array(
        [k_att_p * dpx, k_att_p * dpy, k_att_p * dpz, k_att_o * eo0, k_att_o * eo1, k_att_o * eo2]
    )
    jf = np.empty((6, 6))  # flange Jacobian [J_v; J_w]
    for j in range(6):
        zx, zy, zz = rot[j, 0, 2], rot[j, 1, 2], rot[j, 2, 2]
        rx, ry, rz = fp[0] - org[j, 0], fp[1] - org[j, 1], fp[2] - org[j, 2]
        jf[0, j] = zy * rz - zz * ry
        jf[1, j] = zz * rx - zx * rz
        jf[2, j] = zx * ry - zy * rx
        jf[3, j], jf[4, j], jf[5, j] = zx, zy, zz
    torque = np.zeros(6)
    for j in range(6):
        s = 0.0
        for k in range(6):
            s += jf[k, j] * wrench[k]
        torque[j] = s
    # samples on the capsule axes
    pts = np.empty((sample_cap.shape[0], 3))
    _sample_points(rot, org, cap_p0, cap_p1, cap_link, sample_cap, sample_t, pts)
    m = sample_cap.shape[0]
    reached = pos_err <= tol_p and ang_err <= tol_o
    # critical points and repulsion, Eqs. (12)-(15)
    nf = fkind.shape[0]
    min_clear = np.inf
    clear = np.empty(m)
    t_rep = np.zeros(6)
    alpha = np.zeros(6)
    f_rep = np.zeros(3)
    force = np.empty(3)
    n_crit = 0
    width = link_index.shape[1]
    for f in range(nf):
        for i in range(m):
            clear[i] = (
                _distance(fkind[f], fprm[f], pts[i, 0], pts[i, 1], pts[i, 2]) - sample_radius[i]
            )
            if f < n_obstacles and clear[i] < min_clear:
                min_clear = clear[i]
        for lk in range(6):
            low = np.inf
            for w in range(width):
                idx = link_index[lk, w]
                if idx < m and clear[idx] < low:
                    low = clear[idx]
            best = np.inf
            bi = -1
            for w in range(width):  # the first sample within _TIE of the minimum (as planner.py)
                idx = link_index[lk, w]
                if idx < m and clear[idx] <= low + _TIE:
                    best = clear[idx]
                    bi = idx
                    break
            if bi < 0 or not (best < finfl[f]) or not flinks[f, lk]:
                continue
            n_crit += 1
            if reached:
                continue
            x, y, z = pts[bi, 0], pts[bi, 1], pts[bi, 2]
            _force(fkind[f], fprm[f], x, y, z, best, sample_radius[bi], gain, force)
            if profile == 1.0:  # continuous
                sc = 1.0 - max(best, 0.0) / finfl[f]
                force[0] *= sc
                force[1] *= sc
                force[2] *= sc
            elif profile == 2.0:  # FIRAS
                rho = max(best, _MIN_CLEAR)
                sc = k_firas * (1.0 / rho - 1.0 / finfl[f]) / rho
                force[0] *= sc
                force[1] *= sc
                force[2] *= sc
            f_rep[0] += force[0]
            f_rep[1] += force[1]
            f_rep[2] += force[2]
            inv = 1.0 / max(best, 1e-3)
            for j in range(lk + 1):  # Eq. (7): joints after the link do not move the point
                zx, zy, zz = rot[j, 0, 2], rot[j, 1, 2], rot[j, 2, 2]
                rx, ry, rz = x - org[j, 0], y - org[j, 1], z - org[j, 2]
                j0 = zy * rz - zz * ry
                j1 = zz * rx - zx * rz
                j2 = zx * ry - zy * rx
                t_rep[j] += j0 * force[0] + j1 * force[1] + j2 * force[2]
                if paper_weights > 0.5:
                    alpha[j] += (abs(j0) + abs(j1) + abs(j2)) * inv
    info[0], info[1], info[2] = pos_err, ang_err, min_clear
    istate[6] = n_crit
    if reached:
        for j in range(6):
            q_out[j] = q[j]
        istate[7] = 1
        istate[8] = 0
        istate[9] = 0
        istate[10] = 0
        istate[11] = 0
        return
    istate[7] = 0
    scale = min(1.0, max(pos_err / slow_d, ang_err / slow_a))
    fade = 1.0
    if fade_d > 0 and fade_a > 0:
        fade = min(1.0, max(pos_err / fade_d, ang_err / fade_a)) ** 2
    if paper_weights < 0.5:
        for j in range(6):
            alpha[j] = 1.0
    for j in range(6):
        torque[j] = torque[j] + fade * alpha[j] * t_rep[j]
    # local minimum over the window (istate: n, i, escape_left, escapes, local_minima, has_last)
    size = win_q.shape[0]
    local_min = 0
    trapped = 0
    started = 0
    if istate[2] == 0 and istate[0] >= size:
        n = size
        oldest = win_steps[istate[1]]
        mean_step = (fstate[0] - oldest) / max(n - 1, 1)
        is_trapped = False
        if mean_step < 1e-12:
            is_trapped = True
        else:
            var = 0.0
            for j in range(6):
                mean = wsum[j] / n
                var += max(wsumsq[j] / n - mean * mean, 0.0)
            is_trapped = math.sqrt(var) < min_thr * (mean_step * size / math.sqrt(12.0))
        if is_trapped:
            local_min = 1
            istate[4] += 1
            if escape_on > 0.5 and istate[3] < max_escapes:
                fa = np.array([k_att_p * dpx, k_att_p * dpy, k_att_p * dpz])
                na = max(math.sqrt(fa[0] ** 2 + fa[1] ** 2 + fa[2] ** 2), 1e-12)
                u = fa / na
                e1 = f_rep - (f_rep[0] * u[0] + f_rep[1] * u[1] + f_rep[2] * u[2]) * u
                if math.sqrt(e1[0] ** 2 + e1[1] ** 2 + e1[2] ** 2) < 1e-9:
                    if abs(u[2]) < 0.9:
                        ref = np.array([0.0, 0.0, 1.0])
                    else:
                        ref = np.array([1.0, 0.0, 0.0])
                    e1 = np.array(
                        [
                            u[1] * ref[2] - u[2] * ref[1],
                            u[2] * ref[0] - u[0] * ref[2],
                            u[0] * ref[1] - u[1] * ref[0],
                        ]
                    )
                e1 = e1 / math.sqrt(e1[0] ** 2 + e1[1] ** 2 + e1[2] ** 2)
                e2 = np.array(
                    [
                        u[1] * e1[2] - u[2] * e1[1],
                        u[2] * e1[0] - u[0] * e1[2],
                        u[0] * e1[1] - u[1] * e1[0],
                    ]
                )
                k = istate[3] % 4
                sgn = 1.0 if k == 0 or k == 2 else -1.0
                src = e1 if k < 2 else e2
                esc_dir[0], esc_dir[1], esc_dir[2] = sgn * src[0], sgn * src[1], sgn * src[2]
                istate[2] = int(escape_steps)
                istate[3] += 1
                istate[0] = 0  # clear the window
                istate[1] = 0
                istate[5] = 0
                fstate[0] = 0.0
                for j in range(6):
                    wsum[j] = 0.0
                    wsumsq[j] = 0.0
                started = 1
            else:
                trapped = 1
    escaping = 1 if istate[2] > 0 else 0
    if escaping:
        na = k_att_p * pos_err
        fe0, fe1, fe2 = (
            escape_gain * na * esc_dir[0],
            escape_gain * na * esc_dir[1],
            escape_gain * na * esc_dir[2],
        )
        for j in range(6):
            torque[j] += jf[0, j] * fe0 + jf[1, j] * fe1 + jf[2, j] * fe2
        istate[2] -= 1
        if istate[2] == 0:
            istate[0] = 0
            istate[1] = 0
            istate[5] = 0
            fstate[0] = 0.0
            for j in range(6):
                wsum[j] = 0.0
                wsumsq[j] = 0.0
    norm = 0.0
    for j in range(6):
        norm += torque[j] * torque[j]
    norm = math.sqrt(norm)
    for j in range(6):
        q_out[j] = q[j]
    if norm > 1e-12 and trapped == 0:
        for j in range(6):
            v = q[j] + step_size * scale * torque[j] / norm  # Eqs. (16), (17)
            q_out[j] = min(max(v, q_min[j]), q_max[j])
    # push q_out into the window
    i = istate[1]
    step = 0.0
    if istate[5] == 1:
        s2 = 0.0
        for j in range(6):
            s2 += (q_out[j] - wlast[j]) ** 2
        step = math.sqrt(s2)
    if istate[0] >= size:
        for j in range(6):
            wsum[j] -= win_q[i, j]
            wsumsq[j] -= win_q[i, j] * win_q[i, j]
        fstate[0] -= win_steps[i]
    for j in range(6):
        win_q[i, j] = q_out[j]
        wsum[j] += q_out[j]
        wsumsq[j] += q_out[j] * q_out[j]
        wlast[j] = q_out[j]
    win_steps[i] = step
    fstate[0] += step
    istate[5] = 1
    istate[1] = (i + 1) % size
    istate[0] += 1
    istate[8] = local_min
    istate[9] = escaping
    istate[10] = started
    istate[11] = trapped


@_njit
def _sample_points(rot, org, cap_p0, cap_p1, cap_link, sample_cap, sample_t, pts):
    """World positions of the capsule-axis samples (CapsuleSamples.points) into pts (m, 3)."""
    ncap = cap_p0.shape[0]
    ends = np.empty((ncap, 2, 3))
    for c in range(ncap):
        lk = cap_link[c] - 1
        for e in range(2):
            src = cap_p0[c] if e == 0 else cap_p1[c]
            for k in range(3):
                ends[c, e, k] = (
                    org[lk, k]
                    + rot[lk, k, 0] * src[0]
                    + rot[lk, k, 1] * src[1]
                    + rot[lk, k, 2] * src[2]
                )
    for i in range(sample_cap.shape[0]):
        c = sample_cap[i]
        t = sample_t[i]
        for k in range(3):
            pts[i, k] = ends[c, 0, k] + t * (ends[c, 1, k] - ends[c, 0, k])


@_njit
def _sampled(
    q,
    dh_a,
    dh_alpha,
    dh_d,
    cap_p0,
    cap_p1,
    cap_link,
    sample_cap,
    sample_t,
    sample_radius,
    fkind,
    fprm,
    out,
):
    """Per capsule and obstacle, the smallest sampled surface clearance: out (ncap, nobs)."""
    rot = np.empty((6, 3, 3))
    org = np.empty((6, 3))
    _fk(q, dh_a, dh_alpha, dh_d, rot, org)
    pts = np.empty((sample_cap.shape[0], 3))
    _sample_points(rot, org, cap_p0, cap_p1, cap_link, sample_cap, sample_t, pts)
    out[:, :] = np.inf
    for i in range(sample_cap.shape[0]):
        c = sample_cap[i]
        for f in range(fkind.shape[0]):
            d = _distance(fkind[f], fprm[f], pts[i, 0], pts[i, 1], pts[i, 2]) - sample_radius[i]
            if d < out[c, f]:
                out[c, f] = d


_INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0


@_njit
def _golden(kind, prm, a, d, lo, hi, tol):
    """Golden-section minimum of the distance along a + s d on [lo, hi] (obstacles/gantry.py)."""
    f_lo = _distance(kind, prm, a[0] + lo * d[0], a[1] + lo * d[1], a[2] + lo * d[2])
    f_hi = _distance(kind, prm, a[0] + hi * d[0], a[1] + hi * d[1], a[2] + hi * d[2])
    best = min(f_lo, f_hi)
    c = hi - _INV_PHI * (hi - lo)
    e = lo + _INV_PHI * (hi - lo)
    fc = _distance(kind, prm, a[0] + c * d[0], a[1] + c * d[1], a[2] + c * d[2])
    fe = _distance(kind, prm, a[0] + e * d[0], a[1] + e * d[1], a[2] + e * d[2])
    while hi - lo > tol:
        if fc <= fe:
            hi, e, fe = e, c, fc
            c = hi - _INV_PHI * (hi - lo)
            fc = _distance(kind, prm, a[0] + c * d[0], a[1] + c * d[1], a[2] + c * d[2])
        else:
            lo, c, fc = c, e, fe
            e = lo + _INV_PHI * (hi - lo)
            fe = _distance(kind, prm, a[0] + e * d[0], a[1] + e * d[1], a[2] + e * d[2])
    return min(best, min(fc, fe))


@_njit
def _capsule_distance(kind, prm, a, b, radius):
    """Exact capsule-obstacle distance [m]: the same method as the Obstacle classes."""
    d = b - a
    if kind == SPHERE:
        dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        t = 0.0
        if dd > 0.0:
            t = ((prm[0] - a[0]) * d[0] + (prm[1] - a[1]) * d[1] + (prm[2] - a[2]) * d[2]) / dd
            t = min(1.0, max(0.0, t))
        return _distance(kind, prm, a[0] + t * d[0], a[1] + t * d[1], a[2] + t * d[2]) - radius
    if kind == FLOOR:
        return min(a[2], b[2]) - prm[0] - radius
    length = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    if length == 0.0:
        return _distance(kind, prm, a[0], a[1], a[2]) - radius
    n = int(min(2049, max(17, math.ceil(length / 0.002) + 1)))
    f = np.empty(n)
    for i in range(n):
        t = i / (n - 1)
        f[i] = _distance(kind, prm, a[0] + t * d[0], a[1] + t * d[1], a[2] + t * d[2])
    ib = 0
    for i in range(1, n):
        if f[i] < f[ib]:
            ib = i
    spacing = length / (n - 1)
    tol = 1e-9 / length
    best = f[ib]
    # the best sample's bracket, and up to 3 other local sample minima within one spacing
    found = 0
    for i in range(-1, n):
        k = ib if i == -1 else i
        if i >= 0:
            if i == ib or found >= 3 or not f[i] < f[ib] + spacing:
                continue
            left = f[i - 1] if i > 0 else np.inf
            right = f[i + 1] if i < n - 1 else np.inf
            if not (f[i] < left and f[i] <= right):
                continue
            found += 1
        lo = max(k - 1, 0) / (n - 1)
        hi = min(k + 1, n - 1) / (n - 1)
        best = min(best, _golden(kind, prm, a, d, lo, hi, tol))
    return best - radius


def _capsule_ends(model, kin):
    """Capsule axis end points in their link frames, in Kinematics.capsule_segments' order."""
    g = kin._cap_geom
    axis = np.array([_quat_to_mat(model.geom_quat[i])[:, 2] for i in g])
    half = model.geom_size[g, 1][:, None]
    return model.geom_pos[g] - half * axis, model.geom_pos[g] + half * axis


def _pack_obstacle(o, literal: bool = False) -> tuple[int, np.ndarray]:
    from .obstacles import Floor, Gantry, Sphere

    p = np.zeros(16)
    if isinstance(o, Sphere):
        p[:3], p[3] = o.center, o.radius
        return SPHERE, p
    if isinstance(o, Floor):
        p[0] = o.height
        return FLOOR, p
    if isinstance(o, Gantry):
        p[:3] = o.center
        p[3:12] = np.asarray(o.rotation).reshape(9)  # row-major R: columns = local axes
        p[12], p[13], p[14] = o.bore_radius, o.outer_radius, o.length / 2
        p[15] = 0.5 * (o.bore_radius + o.outer_radius)
        return (GANTRY_LITERAL if literal else GANTRY_RADIAL), p
    raise TypeError(f"no compiled distance for {type(o).__name__}")


class SampledClearance:
    """Compiled per-capsule sampled and exact clearances for
    :class:`apf_mj.clearance.ClearanceMonitor`."""

    def __init__(self, kin, samples, obstacles):
        if numba is None:
            raise ImportError("numba")
        packed = [_pack_obstacle(o) for o in obstacles]
        self._fkind = np.array([k for k, _ in packed], dtype=np.int64)
        self._fprm = np.array([p for _, p in packed]).reshape(len(packed), 16)
        self._p0, self._p1 = _capsule_ends(kin.model, kin)
        self._link = kin.capsule_link.astype(np.int64)
        self._cap = samples.capsule.astype(np.int64)
        self._t = samples._t[:, 0].copy()
        self._radius = samples.radius.copy()
        self._dh = (np.array(UR5_DH.a), np.array(UR5_DH.alpha), np.array(UR5_DH.d))
        self._out = np.empty((len(self._p0), len(packed)))

    def exact(self, p0, p1, radius: float, j: int) -> float:
        """Exact clearance [m] of one capsule (world end points) to obstacle j."""
        return float(
            _capsule_distance(
                self._fkind[j],
                self._fprm[j],
                np.asarray(p0, float),
                np.asarray(p1, float),
                float(radius),
            )
        )

    def __call__(self, q) -> np.ndarray:
        a, alpha, d = self._dh
        _sampled(
            np.asarray(q, dtype=float),
            a,
            alpha,
            d,
            self._p0,
            self._p1,
            self._link,
            self._cap,
            self._t,
            self._radius,
            self._fkind,
            self._fprm,
            self._out,
        )
        return self._out.copy()


# ---------------------------------------------------------------------------------------------
class FastAPFPlanner(APFPlanner):
    """:class:`~apf_mj.planner.APFPlanner` with its step compiled (same arguments, same results).

    The first instance in a process compiles the kernel (a few seconds; cached on disk by numba
    afterwards).
    """

    def __init__(self, model: mujoco.MjModel, obstacles, goal, settings):
        super().__init__(model, obstacles, goal, settings)
        self._pack(model)
        self._reset_state()

    def reset(self, q0) -> None:
        super().reset(q0)
        if hasattr(self, "_istate"):
            self._reset_state()

    @property
    def local_minima(self) -> int:
        return int(self._istate[4]) if hasattr(self, "_istate") else self._lm

    @local_minima.setter
    def local_minima(self, v) -> None:
        self._lm = v
        if hasattr(self, "_istate"):
            self._istate[4] = v

    @property
    def escapes(self) -> int:
        return int(self._istate[3]) if hasattr(self, "_istate") else self._esc

    @escapes.setter
    def escapes(self, v) -> None:
        self._esc = v
        if hasattr(self, "_istate"):
            self._istate[3] = v

    def _reset_state(self) -> None:
        h = self.settings.minimum_horizon
        self._win_q = np.zeros((h, 6))
        self._win_steps = np.zeros(h)
        self._wsum = np.zeros(6)
        self._wsumsq = np.zeros(6)
        self._wlast = np.zeros(6)
        self._istate = np.zeros(12, dtype=np.int64)
        self._fstate = np.zeros(1)
        self._esc_dir = np.zeros(3)
        self._q_out = np.zeros(6)
        self._info = np.zeros(3)

    def _pack(self, model) -> None:
        s = self.settings
        kin = self.kin
        self._cap_p0, self._cap_p1 = _capsule_ends(model, kin)
        self._cap_link = kin.capsule_link.astype(np.int64)
        smp = self.samples
        self._sample_cap = smp.capsule.astype(np.int64)
        self._sample_t = smp._t[:, 0].copy()
        self._sample_radius = smp.radius.copy()
        self._link_index = smp.link_index.astype(np.int64)
        kinds, prms = [], []
        for f in self.fields:
            if not isinstance(f, (SphereField, FloorField, RadialGantryField, LiteralGantryField)):
                raise TypeError(f"FastAPFPlanner has no kernel for {type(f).__name__}")
            kind, p = _pack_obstacle(f.obstacle, literal=isinstance(f, LiteralGantryField))
            kinds.append(kind)
            prms.append(p)
        self._fkind = np.array(kinds, dtype=np.int64)
        self._fprm = np.array(prms).reshape(len(kinds), 16)
        self._finfl = np.array(self._influence, dtype=float)
        self._flinks = np.array(self._field_links, dtype=np.bool_).reshape(len(kinds), 6)
        self._prm = np.array(
            [
                s.k_att_position,
                s.k_att_orientation,
                s.k_rep,
                s.position_tolerance,
                s.orientation_tolerance,
                s.slow_down_distance,
                s.slow_down_angle,
                s.repulsion_fade_distance,
                s.repulsion_fade_angle,
                s.step_size,
                {"paper": 0.0, "continuous": 1.0, "firas": 2.0}[s.repulsion_profile],
                s.minimum_threshold,
                1.0 if s.escape else 0.0,
                float(s.max_escapes),
                float(s.escape_steps),
                s.escape_gain,
                1.0 if s.paper_weights else 0.0,
                s.k_firas,
            ]
        )
        self._dh = (np.array(UR5_DH.a), np.array(UR5_DH.alpha), np.array(UR5_DH.d))

    def step(self) -> StepInfo:
        a, alpha, d = self._dh
        _step(
            self.q,
            a,
            alpha,
            d,
            self._cap_p0,
            self._cap_p1,
            self._cap_link,
            self._sample_cap,
            self._sample_t,
            self._sample_radius,
            self._link_index,
            self._fkind,
            self._fprm,
            self._finfl,
            self._flinks,
            self._n_obstacles,
            self.goal_pos,
            self.goal_quat,
            self._prm,
            self.q_min,
            self.q_max,
            self._win_q,
            self._win_steps,
            self._wsum,
            self._wsumsq,
            self._wlast,
            self._istate,
            self._fstate,
            self._esc_dir,
            self._q_out,
            self._info,
        )
        st = self._istate
        reached = bool(st[7])
        if not reached:
            self.q = self._q_out.copy()
            self.steps += 1
        self._escape_left = int(st[2])
        return StepInfo(
            q=self.q.copy(),
            position_error=float(self._info[0]),
            orientation_error=float(self._info[1]),
            reached=reached,
            n_critical=int(st[6]),
            min_clearance=float(self._info[2]),
            local_minimum=bool(st[8]),
            escaping=bool(st[9]),
            escape_started=bool(st[10]),
            trapped=bool(st[11]),
        )


def _quat_to_mat(q) -> np.ndarray:
    m = np.empty(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, dtype=float))
    return m.reshape(3, 3)
