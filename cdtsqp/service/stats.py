"""The service's control-step times over a whole run, in constant memory.

A session's log holds every tick's compute time, but its segments leave for the recording worker
(and a service may run for days), so the times are also counted in a histogram of log-spaced bins,
merged over segments and sessions: quantiles to within one bin (< 1 %), never reported low.
"""

from __future__ import annotations

import math

import numpy as np

#: bin edges [µs]: 0.1 µs … 100 s, each bin 1 % wider than the one before (one more bin past each end)
EDGES = np.geomspace(0.1, 1e8, int(math.log(1e9) / math.log(1.01)) + 1)


class StepTimes:
    """Counts of control-step times [µs] in the bins of ``EDGES``, with their exact maximum."""

    def __init__(self) -> None:
        self.counts = np.zeros(EDGES.shape[0] + 1, dtype=np.int64)
        self.max = -math.inf  # [µs]

    @property
    def ticks(self) -> int:
        """How many times were counted."""
        return int(self.counts.sum())

    def add(self, us: np.ndarray) -> None:
        """Count the times ``us`` [µs] (NaN ones are left out)."""
        us = np.asarray(us, dtype=float)
        us = us[~np.isnan(us)]
        if us.size:
            self.counts += np.bincount(np.searchsorted(EDGES, us), minlength=self.counts.shape[0])
            self.max = max(self.max, float(us.max()))

    def merge(self, other: StepTimes) -> None:
        """Add ``other``'s counts to these."""
        self.counts += other.counts
        self.max = max(self.max, other.max)

    def quantile(self, q: float) -> float:
        """The ``q`` quantile [µs] (0 < q ≤ 1), as the upper edge of its bin (never below the true
        value, above it by < 1 %, and at most the maximum); NaN when nothing was counted."""
        n = self.ticks
        if n == 0:
            return math.nan
        k = int(np.searchsorted(np.cumsum(self.counts), math.ceil(q * n)))
        return min(float(EDGES[k]) if k < EDGES.shape[0] else math.inf, self.max)

    def summary(self) -> dict[str, float]:
        """``{"ticks", "p50", "p99", "max"}`` [µs] (empty when nothing was counted)."""
        if not self.ticks:
            return {}
        return {"ticks": self.ticks, "p50": self.quantile(0.5), "p99": self.quantile(0.99), "max": self.max}
