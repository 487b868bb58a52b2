"""The local-minimum test of Section 3, compiled: the joint spread over a horizon.

"A local minimum is detected when the standard deviation of the joint angles over a horizon
falls below a threshold." Over the last H configurations, |std(q)| is compared with what a
straight motion at the same mean step length would give, step * H / sqrt(12); below the fraction
``threshold`` of it the planner is trapped. Scaling by the mean step makes the test work while
the step shrinks near the goal. Running sums make :func:`push` and :func:`trapped` O(n).

The window is four arrays (see :class:`apf_mj.local_minimum.LocalMinimumDetector`): ``meta``, a
:data:`~apf_mj.kernels.layout.WINDOW` record; ``qs`` (H, n), the configurations; ``steps``
(H,), the step length that led to each; ``sums`` (3, n), rows sum, sum of squares and the last q.
"""

from __future__ import annotations

import math

from . import njit

__all__ = ["clear", "push", "trapped"]

_SUM, _SUMSQ, _LAST = 0, 1, 2  # the rows of ``sums``


@njit
def clear(meta, sums):
    """Forget the window (after an escape starts and after it ends)."""
    m = meta[0]
    m.count = 0
    m.head = 0
    m.has_last = 0
    m.step_sum = 0.0
    for j in range(sums.shape[1]):
        sums[_SUM, j] = 0.0
        sums[_SUMSQ, j] = 0.0


@njit
def push(meta, qs, steps, sums, q):
    """Add configuration q (n,) to the window, dropping the oldest once it is full."""
    m = meta[0]
    size = qs.shape[0]
    n = qs.shape[1]
    i = m.head
    step = 0.0
    if m.has_last == 1:
        s2 = 0.0
        for j in range(n):
            s2 += (q[j] - sums[_LAST, j]) ** 2
        step = math.sqrt(s2)
    if m.count >= size:
        for j in range(n):
            sums[_SUM, j] -= qs[i, j]
            sums[_SUMSQ, j] -= qs[i, j] * qs[i, j]
        m.step_sum -= steps[i]
    for j in range(n):
        qs[i, j] = q[j]
        sums[_SUM, j] += q[j]
        sums[_SUMSQ, j] += q[j] * q[j]
        sums[_LAST, j] = q[j]
    steps[i] = step
    m.step_sum += step
    m.has_last = 1
    m.head = (i + 1) % size
    m.count += 1


@njit
def trapped(meta, qs, steps, sums, threshold):
    """Whether the full window's joint spread is below ``threshold`` times a straight motion's
    (False until the window is full)."""
    m = meta[0]
    size = qs.shape[0]
    if m.count < size:
        return False
    mean_step = (m.step_sum - steps[m.head]) / max(size - 1, 1)  # the oldest step excluded
    if mean_step < 1e-12:
        return True  # not moving at all
    var = 0.0
    for j in range(qs.shape[1]):
        mean = sums[_SUM, j] / size
        var += max(sums[_SUMSQ, j] / size - mean * mean, 0.0)
    return math.sqrt(var) < threshold * (mean_step * size / math.sqrt(12.0))
