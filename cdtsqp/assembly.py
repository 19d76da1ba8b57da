"""Stacking a level's tasks into preallocated arrays (the per-tick form of ``terms.stack``).

``terms.stack`` allocates with ``np.vstack`` at every call; a controller calls ``LevelStack.fill``
instead, which copies each block into buffers kept across ticks (reallocated only when the
layout of the level changes) and scales it by ``√(w_k · extra_k)`` for the QP's least-squares form.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

from cdtsqp.terms import TaskTerms


class StackedView(NamedTuple):
    """``N = [s_1 N_1; …]`` (m, n) and ``Ke = [s_1 K_1 e_1; …]`` (m,), views into the buffers."""

    N: np.ndarray
    Ke: np.ndarray
    dof: int  # sum of the tasks' dof, capped by n


class LevelStack:
    """Reusable buffers for one level."""

    def __init__(self) -> None:
        self._layout: tuple = ()
        self._N = np.empty((0, 0))
        self._Ke = np.empty(0)

    def fill(
        self,
        terms: Sequence[TaskTerms],
        weighted: bool = False,
        scale: Sequence[float] | None = None,
    ) -> StackedView:
        """Copy the tasks in; row block k is multiplied by √(w_k·scale_k) if weighted, else 1."""
        layout = tuple(t.N.shape for t in terms)
        if layout != self._layout:
            n = layout[0][1]
            if any(sh[1] != n or len(sh) != 2 for sh in layout):
                raise ValueError(f"task matrices of one level must all have n columns: {layout}")
            m = sum(sh[0] for sh in layout)
            self._N = np.empty((m, n))
            self._Ke = np.empty(m)
            self._layout = layout
        N, Ke = self._N, self._Ke
        r0 = 0
        dof = 0
        for k, t in enumerate(terms):
            r1 = r0 + t.N.shape[0]
            if weighted:
                w = t.weight * (1.0 if scale is None else scale[k])
                sw = float(np.sqrt(w))
                np.multiply(t.N, sw, out=N[r0:r1])
                np.multiply(t.e, sw * t.gain, out=Ke[r0:r1])
                dof += t.dof if w > 0 else 0  # a zero-weight block has rank 0 (e.g. χ = 0 in eq. 9)
            else:
                N[r0:r1] = t.N
                np.multiply(t.e, t.gain, out=Ke[r0:r1])
                dof += t.dof
            r0 = r1
        return StackedView(N, Ke, min(dof, N.shape[1]))
