"""One APF step, compiled: the algorithm of :class:`apf_mj.planners.apf.APFPlanner`, in order.

:func:`apf_step` composes these kernels, each the compiled twin of a part of the numpy planner:

1. :func:`attract` - Eqs. (8)-(11) at the TCP (the flange without a tool): the attractive wrench
   and its torque;
2. :func:`repel` - the critical points (per field and link, the sample with the smallest
   surface clearance, within the field's influence distance), their forces (Eq. 12 and its
   profiles; Eqs. 20, 21, 24 for the literal gantry field), the torques of Eq. (13) and the
   weights of Eq. (15);
3. the self-collision repulsion (:mod:`apf_mj.kernels.self_collision`), the joint-limit term
   and, for a redundant arm, the null-space projection (:mod:`apf_mj.kernels.joint_limits`);
4. the local-minimum test (:mod:`.window`) and :func:`start_escape` (Section 3);
5. Eq. (14), the normalised step of Eqs. (16)-(17) with the slow-down near the goal, the joint
   clamp, and the window update.

The data are named layouts (:mod:`apf_mj.kernels.layout`); :ref:`paper-decisions` and
apf_mj/planners/apf.py's docstring explain every choice.
"""

from __future__ import annotations

import math

import numpy as np

from ..fields.base import TIE  # [m] samples this close to a link's nearest one are tied
from ..fields.gantry import literal_force
from . import njit
from . import profile as prof
from . import window as win
from .clearance import capsule_ends, points_on
from .geometry import distance, normal
from .joint_limits import joint_limit_torque, null_space_project
from .kinematics import add_point_torque, fk, point_jacobian, tcp_frame
from .self_collision import self_clearance, self_repel

__all__ = ["apf_step", "attract", "repel", "start_escape"]

#: The task has 6 dimensions (position and orientation): arms with more joints are redundant.
TASK_DIM = 6


@njit
def attract(p, pos, quat, jac, wrench, torque):
    """Eqs. (8)-(11): the wrench [F; M] (6,) and its joint torque J^T [F; M] (n,).

    Returns (position error [m], orientation error [rad]). Eq. (10) is used with the restoring
    sign (apf_mj/rotations.py), the current quaternion flipped into the goal's hemisphere.
    """
    g, gq = p.goal_pos, p.goal_quat
    dpx, dpy, dpz = g[0] - pos[0], g[1] - pos[1], g[2] - pos[2]
    pos_err = math.sqrt(dpx * dpx + dpy * dpy + dpz * dpz)
    c0, c1, c2, c3 = quat[0], quat[1], quat[2], quat[3]
    if gq[0] * c0 + gq[1] * c1 + gq[2] * c2 + gq[3] * c3 < 0:
        c0, c1, c2, c3 = -c0, -c1, -c2, -c3
    ef, fx, fy, fz = gq[0], gq[1], gq[2], gq[3]
    eo0 = c0 * fx - ef * c1 - (fy * c3 - fz * c2)
    eo1 = c0 * fy - ef * c2 - (fz * c1 - fx * c3)
    eo2 = c0 * fz - ef * c3 - (fx * c2 - fy * c1)
    dot = abs(gq[0] * quat[0] + gq[1] * quat[1] + gq[2] * quat[2] + gq[3] * quat[3])
    ng = math.sqrt(gq[0] ** 2 + gq[1] ** 2 + gq[2] ** 2 + gq[3] ** 2)
    nq = math.sqrt(quat[0] ** 2 + quat[1] ** 2 + quat[2] ** 2 + quat[3] ** 2)
    ang_err = 2.0 * math.acos(min(1.0, dot / (ng * nq)))
    kp, ko = p.k_att_position, p.k_att_orientation
    wrench[0], wrench[1], wrench[2] = kp * dpx, kp * dpy, kp * dpz  # Eq. (8)
    wrench[3], wrench[4], wrench[5] = ko * eo0, ko * eo1, ko * eo2  # Eq. (9)
    for j in range(jac.shape[1]):  # Eq. (11)
        s = 0.0
        for k in range(6):
            s += jac[k, j] * wrench[k]
        torque[j] = s
    return pos_err, ang_err


@njit
def _field_force(fd, x, y, z, clear, radius, p, out):
    """The force of field ``fd`` at a critical point, with the profile applied (Eq. 12)."""
    gain = prof.gain(p)
    if fd.literal == 1:
        literal_force(fd.prm, x, y, z, radius, gain, out)  # Eqs. (20), (21), (24)
    else:
        normal(fd.kind, fd.prm, x, y, z, out)  # away from the obstacle
        mag = gain / max(clear, prof.MIN_CLEARANCE)  # Eq. (12), sign corrected
        out[0] *= mag
        out[1] *= mag
        out[2] *= mag
    sc = prof.scale(p, clear, fd.influence)
    out[0] *= sc
    out[1] *= sc
    out[2] *= sc


# complexity 16: a numba kernel, the critical point per link and per field kind in one pass
@njit
def repel(p, fields, samples, link_index, rot, org, pts, skip_forces, t_rep, alpha, f_rep, t_mov):
    """Critical points and their repulsion (Eqs. 12, 13, 15) at the sampled points ``pts``.

    Adds into ``t_rep`` (n,) the torques of the standing obstacles, into ``t_mov`` (n,) those of
    the moving ones (a field with ``moving`` set: never faded near the goal), into ``alpha`` (n,)
    the Eq. (15) weights and into ``f_rep`` (3,) the summed force; with ``skip_forces`` (at the
    goal) a standing obstacle's points are only counted. A moving field's critical point has the
    clearance it will have ``lookahead`` seconds on if the obstacle keeps its velocity v,
    d_e = d - tau max(0, v . n) (n: the outward normal at the point;
    :ref:`moving`), so a link is critical within rho_0 + tau |v|. Returns (number of critical
    points, smallest sampled clearance to an obstacle [m], critical points of moving fields).
    """
    m = samples.shape[0]
    nlinks = link_index.shape[0]
    width = link_index.shape[1]
    clear = np.empty(m)
    force = np.empty(3)
    nrm = np.empty(3)
    min_clear = np.inf
    n_crit = 0
    n_mov = 0
    for f in range(fields.shape[0]):
        fd = fields[f]
        moving = fd.moving == 1
        reach = fd.influence
        if moving:
            v = fd.vel
            reach = fd.influence + p.lookahead * math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        for i in range(m):
            clear[i] = (
                distance(fd.kind, fd.prm, pts[i, 0], pts[i, 1], pts[i, 2]) - samples[i].radius
            )
            if fd.obstacle == 1 and clear[i] < min_clear:
                min_clear = clear[i]
        for lk in range(nlinks):
            if not (fd.links >> lk) & 1:
                continue
            low = np.inf
            for w in range(width):
                idx = link_index[lk, w]
                if idx < m and clear[idx] < low:
                    low = clear[idx]
            best = np.inf
            bi = -1
            for w in range(width):  # the first sample within TIE of the minimum (as planner.py)
                idx = link_index[lk, w]
                if idx < m and clear[idx] <= low + TIE:
                    best = clear[idx]
                    bi = idx
                    break
            if bi < 0 or not best < reach:
                continue
            x, y, z = pts[bi, 0], pts[bi, 1], pts[bi, 2]
            if moving:  # the clearance lookahead seconds on: d_e = d - tau max(0, v . n)
                normal(fd.kind, fd.prm, x, y, z, nrm)
                closing = fd.vel[0] * nrm[0] + fd.vel[1] * nrm[1] + fd.vel[2] * nrm[2]
                if closing > 0.0:
                    best = best - p.lookahead * closing
                if not best < fd.influence:
                    continue
                n_mov += 1
            n_crit += 1
            if skip_forces and not moving:
                continue
            _field_force(fd, x, y, z, best, samples[bi].radius, p, force)
            f_rep[0] += force[0]
            f_rep[1] += force[1]
            f_rep[2] += force[2]
            inv = 1.0 / max(best, 1e-3)
            add_point_torque(rot, org, lk, x, y, z, force, inv, t_mov if moving else t_rep, alpha)
    return n_crit, min_clear, n_mov


@njit
def start_escape(st, f_att, f_rep, escape_steps):
    """Section 3's escape force direction, perpendicular to F_att: the part of the summed
    repulsive force perpendicular to it (away from the obstacle), or a horizontal perpendicular
    when there is none; successive escapes cycle through +-that direction and +-F_att x it."""
    na = max(math.sqrt(f_att[0] ** 2 + f_att[1] ** 2 + f_att[2] ** 2), 1e-12)
    u = f_att / na
    e1 = f_rep - (f_rep[0] * u[0] + f_rep[1] * u[1] + f_rep[2] * u[2]) * u
    if math.sqrt(e1[0] ** 2 + e1[1] ** 2 + e1[2] ** 2) < 1e-9:
        ref = np.array([0.0, 0.0, 1.0]) if abs(u[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        e1 = np.array(
            [
                u[1] * ref[2] - u[2] * ref[1],
                u[2] * ref[0] - u[0] * ref[2],
                u[0] * ref[1] - u[1] * ref[0],
            ]
        )
    e1 = e1 / math.sqrt(e1[0] ** 2 + e1[1] ** 2 + e1[2] ** 2)
    e2 = np.array(
        [u[1] * e1[2] - u[2] * e1[1], u[2] * e1[0] - u[0] * e1[2], u[0] * e1[1] - u[1] * e1[0]]
    )
    k = st.escapes % 4
    sign = 1.0 if k == 0 or k == 2 else -1.0
    src = e1 if k < 2 else e2
    for c in range(3):
        st.escape_dir[c] = sign * src[c]
    st.escape_left = escape_steps
    st.escapes += 1


# complexity 23: a numba kernel, one step's stages inlined (a call per stage costs per step)
@njit
def apf_step(q, q_out, joints, capsules, samples, link_index, fields, pairs, params, state, window):
    """One planner step from q (n,) into q_out (n,); ``state`` (a STATE record array) holds the
    escape between steps and receives what this step saw. ``pairs`` are the robot's
    self-collision pairs (a SELF_PAIR array, empty: none); ``window`` is the local-minimum
    detector's (meta, qs, steps, sums)."""
    p = params[0]
    st = state[0]
    meta, qs, steps, sums = window
    n = joints.shape[0]
    rot = np.empty((n, 3, 3))
    org = np.empty((n, 3))
    fk(joints, q, rot, org)
    quat = np.empty(4)
    tcp = np.empty(3)  # the TCP: the flange's placement in frame n and the tool's offset
    tcp_frame(rot, org, p, tcp, quat)
    jac = np.empty((6, n))
    point_jacobian(rot, org, tcp, jac)
    wrench = np.empty(6)
    torque = np.empty(n)
    pos_err, ang_err = attract(p, tcp, quat, jac, wrench, torque)
    ends = np.empty((capsules.shape[0], 2, 3))
    capsule_ends(rot, org, capsules, ends)
    pts = np.empty((samples.shape[0], 3))
    points_on(ends, samples, pts)
    reached = pos_err <= p.position_tolerance and ang_err <= p.orientation_tolerance
    t_rep = np.zeros(n)
    t_mov = np.zeros(n)  # the moving obstacles' repulsion: not faded near the goal
    alpha = np.zeros(n)
    f_rep = np.zeros(3)
    n_crit, min_clear, n_mov = repel(
        p, fields, samples, link_index, rot, org, pts, reached, t_rep, alpha, f_rep, t_mov
    )
    # At the goal the arm holds (q_{n+1} = q_n) unless a moving obstacle comes within reach:
    # then it moves away from that one alone (the standing ones' repulsion is faded out there).
    hold = reached and n_mov == 0
    st.position_error, st.orientation_error, st.min_clearance = pos_err, ang_err, min_clear
    st.n_critical = n_crit
    st.n_moving = n_mov
    st.reached = 1 if hold else 0
    st.local_minimum = st.escaping = st.escape_started = st.trapped = 0
    st.n_self = st.n_limit = 0
    for j in range(n):
        q_out[j] = q[j]
    if hold:  # q_{n+1} = q_n
        st.self_clearance = self_clearance(pairs, ends)
        return
    # Self-collision (Eqs. 12, 13 between link pairs) and joint limits (Eq. 12 in joint space)
    st.n_self, st.self_clearance = self_repel(
        pairs, capsules, ends, rot, org, p.self_influence, p, t_rep, alpha
    )
    t_lim = np.empty(n)
    st.n_limit = joint_limit_torque(joints, q, p.k_joint_limit, p.joint_limit_distance, t_lim)
    # Eq. (14): T = T_att + fade * alpha_rep * T_rep (element-wise), alpha_att = 1
    scale = min(1.0, max(pos_err / p.slow_down_distance, ang_err / p.slow_down_angle))
    fade = 1.0
    if p.fade_distance > 0 and p.fade_angle > 0:
        fade = min(1.0, max(pos_err / p.fade_distance, ang_err / p.fade_angle)) ** 2
    if st.subgoal_mode == 1:  # apf-guided, following a global path: a joint-space attraction
        for j in range(n):
            torque[j] = p.k_att_joint * (st.subgoal[j] - q[j])
        scale = 1.0  # full steps and full repulsion until the last stretch (Cartesian again)
        fade = 1.0
    # the secondary terms z: weighted repulsion (Eqs. 13, 15) and the joint-limit term, faded
    # near the goal; for a redundant arm also their null-space part k_N (I - J^+ J) z, unfaded
    # (docs/planner.md, "Redundancy")
    # near the goal; for a redundant arm also their null-space part k_N (I - J^+ J) z, unfaded
    # (docs/planner.md, "Redundancy"); the moving obstacles' weighted repulsion z_m is never
    # faded, and its share of the torque sets the step at least:
    # s >= |z_m| / (|T_att + fade z| + |z_m|)
    z = np.empty(n)
    z_m = np.empty(n)
    for j in range(n):
        a = alpha[j] if p.paper_weights == 1 else 1.0
        z[j] = a * t_rep[j] + t_lim[j]
        z_m[j] = a * t_mov[j]
    ns = np.zeros(n)  # not faded near the goal: it does not move the TCP
    if n > TASK_DIM and p.null_space_gain > 0 and st.subgoal_mode == 0:
        if n_mov > 0:
            zs = np.empty(n)
            for j in range(n):
                zs[j] = z[j] + z_m[j]
            null_space_project(jac, zs, ns)
        else:
            null_space_project(jac, z, ns)
    for j in range(n):
        torque[j] = torque[j] + fade * z[j] + p.null_space_gain * ns[j]
    if n_mov > 0:
        n0 = 0.0
        nm = 0.0
        for j in range(n):
            n0 += torque[j] * torque[j]
            nm += z_m[j] * z_m[j]
            torque[j] += z_m[j]
        n0, nm = math.sqrt(n0), math.sqrt(nm)
        if nm > 0.0:
            scale = max(scale, nm / (n0 + nm))
    # Section 3: the local-minimum test, then the escape force
    if st.escape_left == 0 and win.trapped(meta, qs, steps, sums, p.minimum_threshold):
        st.local_minimum = 1
        st.local_minima += 1
        if p.escape == 1 and st.escapes < p.max_escapes:
            start_escape(st, wrench[:3], f_rep, p.escape_steps)
            win.clear(meta, sums)
            st.escape_started = 1
        else:
            st.trapped = 1
    if st.escape_left > 0:
        st.escaping = 1
        mag = p.escape_gain * p.k_att_position * pos_err  # escape_gain |F_att|
        fe0, fe1, fe2 = (mag * st.escape_dir[0], mag * st.escape_dir[1], mag * st.escape_dir[2])
        for j in range(n):
            torque[j] += jac[0, j] * fe0 + jac[1, j] * fe1 + jac[2, j] * fe2
        st.escape_left -= 1
        if st.escape_left == 0:
            win.clear(meta, sums)
    # Eqs. (16)-(17): dq = C s T / |T|, clamped to the joint ranges
    norm = 0.0
    for j in range(n):
        norm += torque[j] * torque[j]
    norm = math.sqrt(norm)
    if norm > 1e-12 and st.trapped == 0:
        for j in range(n):
            v = q[j] + p.step_size * scale * torque[j] / norm
            q_out[j] = min(max(v, joints[j].q_min), joints[j].q_max)
    win.push(meta, qs, steps, sums, q_out)
