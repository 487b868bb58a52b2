"""The kernels of many episodes at once (the lockstep engine, :mod:`apf_mj.episode.batch`): one
call runs a kernel for each row of stacked per-episode arrays. Each row's arithmetic is the
single kernel's own (it is called per row), so the numbers are the same to the bit."""

from __future__ import annotations

from . import njit
from .clearance import sampled_clearance
from .geometry import capsule_distance
from .step import apf_step

__all__ = ["apf_step_rows", "capsule_distance_rows", "sampled_clearance_rows"]


@njit
def sampled_clearance_rows(joints, capsules, samples, fields, qs, out):
    """:func:`~apf_mj.kernels.clearance.sampled_clearance` at each row of qs (N, n) into out
    (N, ncap, nf), one robot and one set of fields for all rows."""
    for r in range(qs.shape[0]):
        sampled_clearance(joints, capsules, samples, fields, qs[r], out[r])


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
