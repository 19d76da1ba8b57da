"""Min/max-preserving decimation of plotted curves (docs/design.md §7, the reports).

A 3000-tick run drawn point by point costs matplotlib more than the run itself; a figure a few
hundred pixels wide cannot show more than ~1500 points per curve anyway. :func:`minmax_indices`
splits a curve into equal buckets and keeps, per bucket, the sample where it is smallest and the
one where it is largest (plus the first and last sample), so a one-tick burst survives and the
envelope of a chattering curve is drawn exactly. Non-finite samples are never picked over finite
ones in their bucket; a bucket with no finite sample keeps one (a gap stays a gap).
"""

from __future__ import annotations

import numpy as np

POINTS = 1500  # [samples] per curve at most


def minmax_indices(y: np.ndarray, points: int = POINTS) -> np.ndarray:
    """Sorted indices into ``y`` (T,) keeping each bucket's min and max; all of them if T ≤ ``points``."""
    y = np.asarray(y, dtype=float).reshape(-1)
    T = y.size
    if points < 4:
        raise ValueError(f"minmax_indices: points must be at least 4, got {points}")
    if T <= points:
        return np.arange(T)
    buckets = (points - 2) // 2
    size = -(-T // buckets)  # ceil
    pad = np.full(buckets * size, np.nan)
    pad[:T] = y
    pad = pad.reshape(buckets, size)
    finite = np.isfinite(pad)
    lo = np.where(finite, pad, np.inf).argmin(axis=1)
    hi = np.where(finite, pad, -np.inf).argmax(axis=1)
    base = np.arange(buckets) * size
    idx = np.concatenate(([0, T - 1], base + lo, base + hi))
    return np.unique(idx[idx < T])


def decimate(t: np.ndarray, y: np.ndarray, points: int = POINTS) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) reduced to at most ``points`` samples by :func:`minmax_indices` (copies, same order)."""
    t, y = np.asarray(t), np.asarray(y)
    idx = minmax_indices(y, points)
    return t[idx], y[idx]
