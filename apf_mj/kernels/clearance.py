"""Compiled link samples and clearances (the numpy reference is :mod:`apf_mj.clearance`)."""

from __future__ import annotations

import numpy as np

from . import njit
from .geometry import distance
from .kinematics import fk

__all__ = ["capsule_ends", "observe", "points_on", "sample_points", "sampled_clearance"]


@njit
def capsule_ends(rot, org, capsules, ends):
    """World end points [m] of every capsule axis (``capsules``: a
    :data:`~apf_mj.kernels.layout.CAPSULE` array) from the frames ``rot``, ``org`` of
    :func:`~apf_mj.kernels.kinematics.fk`, into ends (ncap, 2, 3)."""
    for c in range(capsules.shape[0]):
        cap = capsules[c]
        f = cap.frame
        for k in range(3):
            ends[c, 0, k] = (
                org[f, k]
                + rot[f, k, 0] * cap.p0[0]
                + rot[f, k, 1] * cap.p0[1]
                + rot[f, k, 2] * cap.p0[2]
            )
            ends[c, 1, k] = (
                org[f, k]
                + rot[f, k, 0] * cap.p1[0]
                + rot[f, k, 1] * cap.p1[1]
                + rot[f, k, 2] * cap.p1[2]
            )


@njit
def sample_points(rot, org, capsules, samples, pts):
    """World positions [m] of the capsule-axis samples (CapsuleSamples.points) into pts (m, 3).

    ``samples``: a :data:`~apf_mj.kernels.layout.SAMPLE` array.
    """
    ends = np.empty((capsules.shape[0], 2, 3))
    capsule_ends(rot, org, capsules, ends)
    points_on(ends, samples, pts)


@njit
def points_on(ends, samples, pts):
    """World positions [m] of the ``samples`` on the capsule axes ``ends`` (ncap, 2, 3)."""
    for i in range(samples.shape[0]):
        s = samples[i]
        for k in range(3):
            pts[i, k] = ends[s.capsule, 0, k] + s.t * (
                ends[s.capsule, 1, k] - ends[s.capsule, 0, k]
            )


@njit
def sampled_clearance(joints, capsules, samples, fields, q, out):
    """Per capsule and field, the smallest sampled surface clearance [m] at q: out (ncap, nf)."""
    n = joints.shape[0]
    rot = np.empty((n, 3, 3))
    org = np.empty((n, 3))
    fk(joints, q, rot, org)
    pts = np.empty((samples.shape[0], 3))
    sample_points(rot, org, capsules, samples, pts)
    _sampled(pts, samples, fields, out)


@njit
def observe(joints, capsules, samples, fields, tcp, q, out, ends, tcp_out):
    """What an episode's observers need of one measured configuration q, from one forward
    kinematics: :func:`sampled_clearance` into out (ncap, nf) (the same numbers), the capsules'
    axes into ends (ncap, 2, 3) (:func:`capsule_ends`) and the TCP position [m] into tcp_out
    (3,), where ``tcp`` (3,) is the TCP in the last joint frame."""
    n = joints.shape[0]
    rot = np.empty((n, 3, 3))
    org = np.empty((n, 3))
    fk(joints, q, rot, org)
    capsule_ends(rot, org, capsules, ends)
    pts = np.empty((samples.shape[0], 3))
    points_on(ends, samples, pts)
    _sampled(pts, samples, fields, out)
    for k in range(3):
        tcp_out[k] = (
            org[n - 1, k]
            + rot[n - 1, k, 0] * tcp[0]
            + rot[n - 1, k, 1] * tcp[1]
            + rot[n - 1, k, 2] * tcp[2]
        )


@njit
def _sampled(pts, samples, fields, out):
    """The smallest sampled surface clearance per capsule and field of the points ``pts``."""
    out[:, :] = np.inf
    for i in range(samples.shape[0]):
        s = samples[i]
        for f in range(fields.shape[0]):
            fd = fields[f]
            d = distance(fd.kind, fd.prm, pts[i, 0], pts[i, 1], pts[i, 2]) - s.radius
            if d < out[s.capsule, f]:
                out[s.capsule, f] = d
