"""One level's tasks evaluated into one output buffer, compiled (the body of tasks/kernel.py's call).

:func:`level_of` computes, for the tasks' plans (cdtsqp/tasks/plan.py), every task's error,
task matrix, gain-scaled error and norm from the tick arrays ``(v, Js)`` (docs/design.md §4);
:class:`cdtsqp.tasks.kernel.LevelKernel` packs its inputs and reads its output.
"""

from __future__ import annotations

import numpy as np

from cdtsqp.jit import njit
from cdtsqp.tasks.plan import DIFFERENCE, DISTANCE, INVARIANT, POSTURE  # else: CENTERING
from cdtsqp.tasks.trajectory_kernel import track_into

# The plan of task k: P[k] = (kind, rows, first stacked row, offset in v, slot in Js, first row in
# that slot, offset in tgt), G[k] = (gain K_k [1/s], row scale s_k, feed-forward 1/0), NC[k] = H⁻(h_des) C
# (invariant); NCd[k] = H⁻(ḣ_des) C and rate (laid out as tgt): the moving target's rate (docs/design.md §4.1).


@njit(cache=True, nogil=True)
def level_of(v, Js, theta, P, G, tgt, NC, rate, NCd, M, scaled, t, R, perm, se, sn, norms, off, buf):
    """``finite``, writing ``buf = [e (M), N (M·n), Ke (M), ‖e_k‖ (k), if scaled A (M·n), f (M), grouped]``
    (zeros on entry, cdtsqp/tasks/kernel.py's ``buf_size`` long):
    the unscaled errors and task matrices stacked, ``Ke = s_k (K_k e_k + f_k)`` and ``A = s_k N_k``
    (``G[k] = (K_k, s_k, feed-forward on)``), f_k the feed-forward of a moving target
    (docs/design.md §4.1: ``−σ H⁻(ḣ_des) C h`` for an invariant error, ``ḣ_des`` otherwise, from
    ``NCd[k] = H⁻(ḣ_des) C`` and ``rate``, laid out as ``tgt``). ``finite`` is False if any output
    is NaN or ±inf. A task k with a moving target (``R[k, 0] != 0``: a reference packed by
    tasks/trajectory_kernel.py) first gets h_des(t), ḣ_des(t) written into those inputs.
    ``grouped = [e' (M), N' (M·n)]``: e and N regrouped by ``(perm, se, sn)`` as
    tasks/grouping.py's ``_regroup`` does (its ``Grouping``), when ``perm`` is not empty (else
    absent). ``norms[off + k] = ‖e_k‖``
    too when ``off ≥ 0`` (the step's per-task norms of every level, filled in turn)."""
    n = theta.shape[0]
    K = P.shape[0]
    h, hd = np.empty(8), np.empty(8)
    for k in range(K):
        if R[k, 0] != 0.0:
            track_into(t, R[k], k, P[k, 6], G[k, 2] != 0.0, NC, NCd, tgt, rate, h, hd)
    MN = M * n
    f0 = 2 * M + MN + K + (MN if scaled else 0)
    e = buf[:M]
    N = buf[M:M + MN].reshape(M, n)
    Ke = buf[M + MN:2 * M + MN]
    err = buf[2 * M + MN:2 * M + MN + K]
    F = buf[f0:f0 + M]
    for k in range(K):
        kind, m, r0, vo, slot, jr, to = P[k, 0], P[k, 1], P[k, 2], P[k, 3], P[k, 4], P[k, 5], P[k, 6]
        if kind == INVARIANT:  # invariant error: he = NC h, e = 1 − σ he, N = σ NC J (σ = −1 when he₀ < 0)
            he0 = 0.0
            for j in range(m):
                he0 += NC[k, 0, j] * v[vo + j]
            sign = 1.0 if he0 >= 0.0 else -1.0
            for i in range(m):
                hi = 0.0
                for j in range(m):
                    hi += NC[k, i, j] * v[vo + j]
                e[r0 + i] = (1.0 if i == 0 else 0.0) - sign * hi
                if G[k, 2] != 0.0:  # f = −σ H⁻(ḣ_des) C h = −σ vec(h* ḣ_des)
                    fi = 0.0
                    for j in range(m):
                        fi += NCd[k, i, j] * v[vo + j]
                    F[r0 + i] = -sign * fi
                for j in range(m):
                    a = sign * NC[k, i, j]
                    if a != 0.0:
                        for c in range(n):
                            N[r0 + i, c] += a * Js[slot, jr + j, c]
        elif kind == DIFFERENCE:  # translation: e = p_des − p, N = J_p
            for i in range(m):
                e[r0 + i] = tgt[to + i] - v[vo + i]
                if G[k, 2] != 0.0:
                    F[r0 + i] = rate[to + i]
                for c in range(n):
                    N[r0 + i, c] = Js[slot, jr + i, c]
        elif kind == DISTANCE:  # squared distance: e = d²_des − ‖p‖², N = 2 pᵀ J_p
            d2 = 0.0
            for j in range(4):
                p = v[vo + j]
                d2 += p * p
                if p != 0.0:
                    for c in range(n):
                        N[r0, c] += p * Js[slot, jr + j, c]
            for c in range(n):
                N[r0, c] *= 2.0
            e[r0] = tgt[to] - d2
            if G[k, 2] != 0.0:
                F[r0] = rate[to]
        elif kind == POSTURE:  # posture: e = Θ_des − Θ, N = I
            for i in range(n):
                e[r0 + i] = tgt[to + i] - theta[i]
                N[r0 + i, i] = 1.0
                if G[k, 2] != 0.0:
                    F[r0 + i] = rate[to + i]
        else:  # CENTERING: joint-limit centring: d = Θ − Θ̄, e = −½ d·d, N = dᵀ
            s = 0.0
            for c in range(n):
                d = theta[c] - tgt[to + c]
                s += d * d
                N[r0, c] = d
            e[r0] = -0.5 * s
        gain, sw = G[k, 0], G[k, 1]
        acc = 0.0
        for i in range(r0, r0 + m):
            acc += e[i] * e[i]
            Ke[i] = sw * (gain * e[i] + F[i]) if scaled else gain * e[i] + F[i]
        err[k] = np.sqrt(acc)
        if off >= 0:
            norms[off + k] = err[k]
    total = 0.0
    for i in range(2 * M + MN + K):
        total += buf[i]
    if scaled:
        A = buf[2 * M + MN + K:2 * M + 2 * MN + K].reshape(M, n)
        for k in range(K):
            sw = G[k, 1]
            for i in range(P[k, 2], P[k, 2] + P[k, 1]):
                for c in range(n):
                    A[i, c] = sw * N[i, c]
    if perm.shape[0] > 0:
        grouped = buf[f0 + M:f0 + 2 * M + MN]
        for i in range(M):
            p = perm[i]
            grouped[i] = se[i] * e[p]
            for c in range(n):
                grouped[M + i * n + c] = sn[i] * N[p, c]
    return np.isfinite(total)
