"""The local-minimum detector of Section 3, shared by every planner (apf, its compiled twin,
apf-khatib and the mink baseline).

"A local minimum is detected when the standard deviation of the joint angles over a horizon
falls below a threshold." Over the last ``horizon`` configurations, |std(q)| (the norm of the
per-joint standard deviations) is compared with what a straight motion at the same mean step
length would give, ``mean_step * horizon / sqrt(12)`` (the spread of points evenly spaced on a
line); below the fraction ``threshold`` of it the planner is trapped. Scaling by the mean step
makes the test work while the step shrinks near the goal (the paper gives no threshold).

The arithmetic is :mod:`apf_mj.kernels.window` (compiled; the compiled planner calls it inside
its step, the others through this class), on running sums: O(n) per step.
"""

from __future__ import annotations

import numpy as np

from .kernels import window
from .kernels.layout import WINDOW

__all__ = ["LocalMinimumDetector"]


class LocalMinimumDetector:
    """A window of the last ``horizon`` joint configurations (n joints each).

    Args:
        horizon: H, configurations in the window (``minimum_horizon``), >= 3.
        njoints: n.
        threshold: the fraction of a straight motion's spread below which it is trapped
            (``minimum_threshold``).
    """

    def __init__(self, horizon: int, njoints: int, threshold: float):
        if horizon < 3:
            raise ValueError(f"horizon: expected a whole number >= 3, got {horizon}")
        self.horizon = int(horizon)
        self.threshold = float(threshold)
        self.meta = np.zeros(1, WINDOW)
        self.qs = np.zeros((self.horizon, njoints))
        self.steps = np.zeros(self.horizon)
        self.sums = np.zeros((3, njoints))

    @property
    def arrays(self) -> tuple:
        """(meta, qs, steps, sums): the window as the compiled step takes it."""
        return self.meta, self.qs, self.steps, self.sums

    @property
    def full(self) -> bool:
        return int(self.meta[0]["count"]) >= self.horizon

    def clear(self) -> None:
        """Forget the window (the planner does when an escape starts and when it ends)."""
        window.clear(self.meta, self.sums)

    def push(self, q) -> None:
        """Add the configuration q [rad], shape (n,)."""
        window.push(self.meta, self.qs, self.steps, self.sums, np.asarray(q, dtype=float))

    def trapped(self) -> bool:
        """Whether the full window's spread is below the threshold (False until full)."""
        return bool(window.trapped(self.meta, self.qs, self.steps, self.sums, self.threshold))
