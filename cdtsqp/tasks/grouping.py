"""A lower level's secondary groups as one row permutation and row scales (docs/design.md §5.3).

ControlStep's ``groups`` merge priority-2 tasks into one task each; :class:`Grouping` does it on a
level kernel's output (cdtsqp/tasks/kernel.py), inside the kernel's own call once installed.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from cdtsqp.jit import njit
from cdtsqp.tasks.kernel import LevelKernel, LevelOut
from cdtsqp.tasks.terms import StackedTerms


@njit(cache=True, nogil=True)
def _regroup(buf, M, n, perm, se, sn):
    """Rows of the level's ``e`` (M) and ``N`` (M, n) in ``buf`` taken in the order ``perm``,
    row i scaled by ``se[i]`` (e) and ``sn[i]`` (N): ``(e', N')`` of the grouped level."""
    e = np.empty(M)
    N = np.empty((M, n))
    for i in range(M):
        p = perm[i]
        e[i] = se[i] * buf[p]
        for c in range(n):
            N[i, c] = sn[i] * buf[M + p * n + c]
    return e, N


class Grouping:
    """How a lower level's tasks merge into secondary groups (ControlStep's ``groups``), as one
    row permutation and row scales: a group of several tasks is ``terms.stack(weighted=True)``
    of them, ``N = [√w_k N_k]``, ``e = [√w_k K_k e_k]``, gain 1, weight 1, dof min(Σ dof, n); a
    group of one task is that task as it is. Groups come in the order of their first task."""

    def __init__(self, kernel: LevelKernel, group_of: Sequence[str]):
        order: dict[str, list[int]] = {}
        for k, g in enumerate(group_of):
            order.setdefault(g, []).append(k)
        perm, se, sn, out = [], [], [], []
        r = 0
        for g, ks in order.items():
            r0 = r
            for k in ks:
                a, b = kernel._rows[k]
                name, gain, weight, dof = kernel._meta[k]
                sw = math.sqrt(weight) if len(ks) > 1 else 1.0
                perm.extend(range(a, b))
                se.extend([sw * gain if len(ks) > 1 else 1.0] * (b - a))
                sn.extend([sw if len(ks) > 1 else 1.0] * (b - a))
                r += b - a
            if len(ks) > 1:
                out.append((g, r0, r, 1.0, 1.0, min(sum(kernel._meta[k][3] for k in ks), kernel.n)))
            else:
                name, gain, weight, dof = kernel._meta[ks[0]]
                out.append((name, r0, r, gain, weight, dof))
        self._perm = np.array(perm, dtype=np.int64)
        self._se, self._sn = np.array(se, dtype=float), np.array(sn, dtype=float)
        self._out = out
        self._bounds = np.array([o[1] for o in out] + [r], dtype=np.int64)  # (StackedTerms)
        self._kernel = kernel
        self._meta = np.array([o[4] for o in out] + [o[3] for o in out] + [o[5] for o in out], dtype=float)
        kernel.regroup(self._perm, self._se, self._sn)  # the kernel's calls regroup from now on

    def __call__(self, out: LevelOut) -> StackedTerms:
        """The grouped level's TaskTerms (the same values as ``ControlStep._grouped(kernel.split(out))``)."""
        k = self._kernel
        g = out.grouped
        if g.shape[0] == k.M * (k.n + 1) and k._grouping[0] is self._perm:  # regrouped inside the kernel's call
            e, N = g[:k.M], g[k.M:].reshape(k.M, k.n)
        else:
            e, N = _regroup(out.buf, k.M, k.n, self._perm, self._se, self._sn)
        return StackedTerms.of_blocks(e, N, self._bounds, self._meta, self._out)
