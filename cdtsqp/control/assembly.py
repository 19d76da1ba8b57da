"""Stacking a level's tasks into preallocated arrays (the per-tick form of ``terms.stack``).

``terms.stack`` allocates with ``np.vstack`` at every call; a controller calls ``LevelStack.fill``
instead, which concatenates the blocks into buffers kept across ticks and scales their rows by
``√(w_k · extra_k)`` for the QP's least-squares form. The row scales (and the level's dof) depend
only on the layout, gains and weights, so they are computed when those change, not every tick.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np

from cdtsqp.jit import njit
from cdtsqp.tasks.terms import MergedTerms, StackedTerms, TaskTerms


@njit(cache=True, nogil=True)
def _all_finite(x: np.ndarray) -> bool:
    acc = 0.0
    for i in range(x.shape[0]):
        acc += x[i] * 0.0  # 0 for a finite entry, NaN for NaN or ±inf
    return acc == 0.0


@njit(cache=True, nogil=True)
def _terms_finite(e: np.ndarray, N: np.ndarray) -> bool:
    """No NaN or ±inf in e (m,) and N (m, n)."""
    acc = 0.0
    for i in range(N.shape[0]):
        acc += e[i] * 0.0
        for j in range(N.shape[1]):
            acc += N[i, j] * 0.0
    return acc == 0.0


def all_finite(x: np.ndarray) -> bool:
    """True when the 1-D array x holds no NaN or ±inf (one compiled pass)."""
    return _all_finite(x)


@njit(cache=True, nogil=True)
def valid_box(lb: np.ndarray, ub: np.ndarray) -> bool:
    """``lb ≤ ub`` entry by entry, no NaN (1-D arrays of one length)."""
    if lb.shape[0] != ub.shape[0]:
        return False
    for i in range(lb.shape[0]):
        if not ub[i] - lb[i] >= 0.0:
            return False
    return True


@njit(cache=True, nogil=True)
def inside(x: np.ndarray, lb: np.ndarray, ub: np.ndarray, margin: float) -> bool:
    """``lb + margin ≤ x ≤ ub − margin`` everywhere (False for NaN)."""
    for i in range(x.shape[0]):
        if not (x[i] - lb[i] >= margin and ub[i] - x[i] >= margin):
            return False
    return True


@njit(cache=True, nogil=True)
def scale_blocks(e, N, bounds, sc, outN, outKe):
    """``outN = [s_k N_k]``, ``outKe = [t_k e_k]`` for the row blocks ``bounds[k]:bounds[k + 1]``
    of e (M,) and N (M, n), ``sc = [s_1 … s_K, t_1 … t_K]``; True when no output is NaN or ±inf."""
    K = bounds.shape[0] - 1
    acc = 0.0
    for k in range(K):
        sN, sK = sc[k], sc[K + k]
        for i in range(bounds[k], bounds[k + 1]):
            x = e[i] * sK
            outKe[i] = x
            acc += x * 0.0
            for j in range(N.shape[1]):
                y = N[i, j] * sN
                outN[i, j] = y
                acc += y * 0.0
    return acc == 0.0


@njit(cache=True, nogil=True)
def block_scales(meta, scale, sc):
    """The weighted row scales of K blocks into ``sc``: ``sc[k] = s_k = √(w_k·scale_k)`` (NaN when
    that product is negative, as ``_row_scales``), ``sc[K + k] = s_k K_k``, from ``meta = [w…,
    K…, dof…]`` (a StackedTerms' meta); returns the blocks' dof Σ dof_k over w_k·scale_k > 0."""
    K = scale.shape[0]
    dof = 0
    for k in range(K):
        w = meta[k] * scale[k]
        sc[k] = np.sqrt(w) if w >= 0 else np.nan
        sc[K + k] = sc[k] * meta[K + k]
        if w > 0:
            dof += int(meta[2 * K + k])
    return dof


class StackedView(NamedTuple):
    """``N = [s_1 N_1; …]`` (m, n) and ``Ke = [s_1 K_1 e_1; …]`` (m,), views into the buffers."""

    N: np.ndarray
    Ke: np.ndarray
    dof: int  # sum of the tasks' dof, capped by n


class LevelStack:
    """Reusable buffers for one level."""

    def __init__(self) -> None:
        self._key: tuple | None = None  # (weighted, scale, per task (N.shape, e.shape, gain, weight, dof))
        self._data = np.empty(0)  # [N.ravel(); Ke]: one buffer, so one dot product checks both
        self._view = StackedView(np.empty((0, 0)), np.empty(0), 0)
        self._row_N: np.ndarray | None = None  # (m, 1) row scales √(w_k·scale_k) of N; None: all 1
        self._row_Ke = np.empty(0)  # (m,) row scales √(w_k·scale_k)·K_k of e  [1/s]
        self.raw_dof = 0  # sum of the tasks' dof (of those with weight > 0 if weighted), uncapped
        self._rows: list[int] = []  # rows of each task
        self._single: TaskTerms | None = None  # the last fill's one pre-scaled task, used as it is
        self._finite: bool | None = None  # the last fill's finiteness when it was known while filling
        self._sc = np.empty(0)  # per block: [√(w_k·scale_k)…, √(w_k·scale_k)·K_k…] (_fill_blocks)

    def fill(
        self,
        terms: Sequence[TaskTerms],
        weighted: bool = False,
        scale: Sequence[float] | None = None,
    ) -> StackedView:
        """Copy the tasks in; row block k is multiplied by √(w_k·scale_k) if weighted, else 1.

        One task with gain 1 (and weight 1 if weighted) is already in stacked form (a level merged
        by the caller, cdtsqp/tasks/kernel.py, as a MergedTerms whose form is not checked again):
        its own arrays are returned, not copied. (The dtype
        is checked by its type: numba's arrays carry their own dtype objects.)
        """
        if len(terms) == 1 and scale is None:
            t = terms[0]
            N, e = t.N, t.e
            if type(t) is MergedTerms:  # (its form guaranteed by the level kernel: no checks)
                self._single = t
                self.raw_dof = t.dof
                return StackedView(N, e, min(t.dof, N.shape[1]))
            if (t.gain == 1.0 and (t.weight == 1.0 or not weighted) and N.dtype.type is np.float64 and e.dtype.type is np.float64
                    and N.ndim == 2 and e.shape[0] == N.shape[0] and e.ndim == 1):
                self._single = t
                self.raw_dof = t.dof
                return StackedView(N, e, min(t.dof, N.shape[1]))
        self._single = None
        if type(terms) is StackedTerms and terms.intact():
            return self._fill_blocks(terms, weighted, scale)
        self._finite = None
        # what the buffers and row scales depend on
        key = (weighted, None if scale is None else list(scale),
               [(t.N.shape, t.e.shape, t.gain, t.weight, t.dof) for t in terms])
        if key != self._key:
            if self._key is None or key[2] != self._key[2]:
                self._layout(terms)
            self._row_scales(terms, weighted, scale)  # (alone when only χ moved: eq. 9 blends)
            self._key = key
        N, Ke, _ = self._view
        np.concatenate([t.N for t in terms], out=N)
        if self._row_N is not None:
            N *= self._row_N
        np.concatenate([t.e for t in terms], out=Ke)
        Ke *= self._row_Ke
        return self._view

    def _fill_blocks(self, terms: StackedTerms, weighted: bool, scale: Sequence[float] | None) -> StackedView:
        """``fill`` of a level already laid out as one pair of arrays: the same row scales and
        values, bit for bit, in one compiled pass that also checks finiteness."""
        K = len(terms)
        sc = self._sc
        if sc.shape[0] != 2 * K:
            sc = self._sc = np.empty(2 * K)
        meta = terms.meta
        if weighted:
            dof = block_scales(meta, np.ones(K) if scale is None else np.asarray(scale, dtype=np.float64), sc)
        else:
            sc[:K] = 1.0
            sc[K:] = meta[K:2 * K]
            dof = int(meta[2 * K:].sum())
        N, Ke, _ = self._view
        if N.shape != terms.N.shape:
            m, n = terms.N.shape
            self._data = np.empty(m * n + m)
            N, Ke = self._data[: m * n].reshape(m, n), self._data[m * n:]
        self._finite = scale_blocks(terms.e, terms.N, terms.bounds, sc, N, Ke)
        self._key = None  # the task-by-task path recomputes its row scales (and dof) next time
        self.raw_dof = dof
        self._view = StackedView(N, Ke, min(dof, N.shape[1]))
        return self._view

    def finite(self) -> bool:
        """True when the last ``fill`` holds no NaN or ±inf (in N or Ke)."""
        t = self._single
        if t is not None:
            return _terms_finite(t.e, t.N)
        if self._finite is not None:
            return self._finite
        return all_finite(self._data)

    def _layout(self, terms: Sequence[TaskTerms]) -> None:
        """Validate a new layout and (re)allocate the buffers."""
        if not terms:
            raise ValueError("a level needs at least one task")
        shapes = [t.N.shape for t in terms]
        n = shapes[0][1] if len(shapes[0]) == 2 else -1
        if any(len(sh) != 2 or sh[1] != n for sh in shapes):
            raise ValueError(f"task matrices of one level must all have n columns: {tuple(shapes)}")
        if any(t.e.shape != (sh[0],) for t, sh in zip(terms, shapes)):
            raise ValueError(f"each task's error must have one entry per row of N: {tuple(shapes)}")
        self._rows = [sh[0] for sh in shapes]
        m = sum(self._rows)
        if self._view.N.shape != (m, n):
            self._data = np.empty(m * n + m)
            self._view = StackedView(self._data[: m * n].reshape(m, n), self._data[m * n:], 0)

    def _row_scales(self, terms: Sequence[TaskTerms], weighted: bool, scale: Sequence[float] | None) -> None:
        """Row scales √(w_k·scale_k) of N and √(w_k·scale_k)·K_k of e, and the level's dof."""
        row_N, row_Ke, dof = [], [], 0
        for k, t in enumerate(terms):
            if weighted:
                w = t.weight * (1.0 if scale is None else scale[k])
                sw = math.sqrt(w) if w >= 0 else math.nan  # (a negative weight: non-finite terms)
                dof += t.dof if w > 0 else 0  # a zero-weight block has rank 0 (e.g. χ = 0 in eq. 9)
            else:
                sw = 1.0
                dof += t.dof
            row_N.append(sw)
            row_Ke.append(sw * t.gain)
        self._row_N = None if all(s == 1.0 for s in row_N) else np.repeat(row_N, self._rows)[:, None]
        self._row_Ke = np.repeat(row_Ke, self._rows)
        self.raw_dof = dof
        self._view = self._view._replace(dof=min(dof, self._view.N.shape[1]))
