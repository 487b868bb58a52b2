"""The kernels of many episodes at once (the lockstep engine, :mod:`apf_mj.episode.batch`): one
call runs a kernel for each row of stacked per-episode arrays. Each row's arithmetic is the
single kernel's own (it is called per row), so the numbers are the same to the bit."""

from __future__ import annotations

from . import njit
from .clearance import observe
from .geometry import capsule_distance
from .step import apf_step

__all__ = [
    "apf_step_rows",
    "capsule_distance_rows",
    "exact_rows",
    "observe_rows",
]


@njit
def observe_rows(joints, capsules, samples, fields, tcp, qs, out, ends, tcps):
    """:func:`~apf_mj.kernels.clearance.observe` at each row of qs (N, n) into out (N, ncap,
    nf), ends (N, ncap, 2, 3) and tcps (N, 3), one robot and one set of fields for all rows."""
    for r in range(qs.shape[0]):
        observe(joints, capsules, samples, fields, tcp, qs[r], out[r], ends[r], tcps[r])


@njit
def apf_step_rows(
    rows, q, q_out, joints, capsules, samples, link_index, fields, pairs, params, state, meta,
    qs, steps, sums,
):  # fmt: skip
    """:func:`~apf_mj.kernels.step.apf_step` for each episode ``rows[k]`` of stacked
    per-episode arrays (q, q_out: (N, n); fields: (N, nf); params, state, meta: (N,); the
    local-minimum windows qs, steps, sums: (N, ...)); the robot's arrays are shared."""
    for k in range(rows.shape[0]):
        i = rows[k]
        apf_step(
            q[i],
            q_out[i],
            joints,
            capsules,
            samples,
            link_index,
            fields[i],
            pairs,
            params[i : i + 1],
            state[i : i + 1],
            (meta[i : i + 1], qs[i], steps[i], sums[i]),
        )


@njit
def capsule_distance_rows(kinds, prms, p0s, p1s, radii, out):
    """:func:`~apf_mj.kernels.geometry.capsule_distance` of each row: the capsule (p0s[k],
    p1s[k], radii[k]) to the obstacle of kind kinds[k] with parameters prms[k], into out[k]."""
    for k in range(out.shape[0]):
        out[k] = capsule_distance(kinds[k], prms[k], p0s[k], p1s[k], radii[k])


@njit
def exact_rows(state0, states, sensors, sensor_adr, limit_adr, lo, hi, duration, exact):
    """Per row of a lockstep tick (:mod:`apf_mj.episode.batch`), whether its physics was exact
    into exact (N,): no contact sensor (``sensor_adr`` into sensors (N, k, nsensordata)) found
    anything after any of its k steps, its time advanced by ``duration`` (no MuJoCo reset:
    states (N, k, nstate) start with the time, then qpos), and its limited joints (qpos
    addresses ``limit_adr``) stayed strictly inside (lo, hi) after every step. A NaN fails the
    sensor and limit checks, as numpy's comparisons do."""
    n, k = states.shape[0], states.shape[1]
    for r in range(n):
        ok = True
        for s in range(k):
            for a in sensor_adr:
                if sensors[r, s, a] != 0.0:
                    ok = False
        expected = state0[r, 0] + duration
        if abs(states[r, k - 1, 0] - expected) > 1e-9 + 1e-12 * abs(expected):
            ok = False
        for s in range(k):
            for j in range(limit_adr.shape[0]):
                q = states[r, s, 1 + limit_adr[j]]
                if not (q > lo[j] and q < hi[j]):
                    ok = False
        exact[r] = ok
