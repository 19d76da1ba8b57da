"""The strict QP's level-1 SVD seeded by the previous tick's singular directions (docs/design.md §5.4).

Level 1 of the strict shortcut is ``M = A₁ Z`` in the coordinates y of level 0's null-space basis
Z (k columns, rows of ``Zt``). Z comes from level 0's warm SVD: its span moves a little each tick,
but its columns may come in another order (the n − m round-off null directions of a wide level 0
are sorted by noise) or rotate within it, so the previous tick's level-1 V, in y coordinates, is
no seed. Carried in joint space instead, as the directions ``w_i = Z v_i`` (rows of ``W``, k×n),
they are re-expressed in this tick's basis, ``S = W Ztᵀ`` (k×k), and made orthonormal by
Gram–Schmidt (twice: orthonormal to round-off, as the one-sided Jacobi sweeps need their V to
be); a direction that left the span (its projection shorter than ``KEEP``) or a changed k gives
V = I, the cold start. The sweeps then converge to the same tolerance from either seed (about
half as many on the NAO tray's priority level 1): the same SVD to round-off, not the same bits.
"""

from __future__ import annotations

import numpy as np

from cdtsqp.control.jacobi import abt
from cdtsqp.jit import njit

KEEP = 0.5  # shortest projection of a carried direction onto the new span that still seeds  [1]


@njit(cache=True, nogil=True)
def carried_seed(W: np.ndarray, count: np.ndarray, Zt: np.ndarray) -> np.ndarray:
    """Level 1's Jacobi seed (k×k, rows orthonormal) from the carried directions ``W[:count[0]]``
    (joint space) and this tick's basis ``Zt`` (k×n); the identity when ``count[0] != k`` or a
    direction does not project onto the span by ``KEEP``."""
    k = Zt.shape[0]
    if count[0] != k or k == 0:
        return np.eye(k)
    S = abt(W[:k], Zt)  # W Ztᵀ: the carried directions in this tick's basis
    for rnd in range(2):  # Gram–Schmidt twice ("twice is enough")
        for i in range(k):
            for p in range(i):
                dot = 0.0
                for c in range(k):
                    dot += S[i, c] * S[p, c]
                for c in range(k):
                    S[i, c] -= dot * S[p, c]
            nrm = 0.0
            for c in range(k):
                nrm += S[i, c] * S[i, c]
            nrm = np.sqrt(nrm)
            if not nrm > (KEEP if rnd == 0 else 0.5):  # (NaN too)
                return np.eye(k)
            for c in range(k):
                S[i, c] /= nrm
    return S


@njit(cache=True, nogil=True)
def carry(W: np.ndarray, count: np.ndarray, V1: np.ndarray, Zt: np.ndarray) -> None:
    """Keep level 1's right singular vectors (rows of ``V1``, k×k) as joint-space directions
    ``W[:k] = V1 Zt`` for the next tick's :func:`carried_seed`; ``count[0] = k``."""
    k = Zt.shape[0]
    W[:k] = abt(V1, Zt.T)  # V1 Zt
    count[0] = k


def carried_state(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Empty carried directions for an n-joint robot: ``(W (n, n), count [0])``."""
    return np.zeros((n, n)), np.zeros(1, dtype=np.int64)
