"""One strict QP level with active bounds, solved in a compiled call (docs/design.md §5.8).

A strict level's QP (cdtsqp/control/qp.py) is diagonal in the right singular vectors of its
matrix (cdtsqp/control/strict_kernel.py ``level_diagonal``): with ``x = Vᵀ z``,

    min ½ Σ h_i z_i² − cᵀz    s.t.   lo ≤ G z ≤ hi,

G the level's constraint rows in those coordinates (the box on level 0, ``Z y`` on level 1).
:func:`active_set_qp` is the primal active-set method on it: from a feasible point, solve the
equality-constrained problem on the working set W (range space: ``z = (c + G_Wᵀ μ)/h``,
``(G_W H⁻¹ G_Wᵀ) μ = t_W − G_W H⁻¹ c``, one step of refinement), step towards it until a row
blocks (added to W), and at the working set's optimum drop the row whose multiplier has the
wrong sign; stop when none has. H is positive definite, so the solution is unique: it is what
daqp and quadprog (the active-set solvers) return, to round-off. Tested against them
(tests/test_strict_kernel.py). It gives up (ok False) rather than guess: a Schur complement
that is not positive definite, or more iterations than MAX_ITER_FACTOR·(rows + k) + 10 (the
caller then runs the solvers).
"""

from __future__ import annotations

import numpy as np

from cdtsqp.jit import njit

MAX_ITER_FACTOR = 4  # iterations allowed per row and coordinate before giving up  [1]
PIVOT_TOL = 1e-13  # a Cholesky pivot below this × the largest diagonal entry: the rows are dependent  [1]
BLOCK_TOL = 1e-13  # |G_j p| ≤ this × ‖G_j‖·‖p‖: the step does not move row j (it cannot block)  [1]
MULT_TOL = 1e-12  # a multiplier counts as of the wrong sign below −this × max|c|  [1]


@njit(cache=True, nogil=True)
def _cholesky(S: np.ndarray) -> bool:
    """S = L Lᵀ in place (lower triangle; the upper is left as is); False when a pivot is not positive."""
    n = S.shape[0]
    top = 0.0
    for i in range(n):
        top = max(top, S[i, i])
    for j in range(n):
        d = S[j, j]
        for k in range(j):
            d -= S[j, k] * S[j, k]
        if not d > PIVOT_TOL * top:
            return False
        d = np.sqrt(d)
        S[j, j] = d
        for i in range(j + 1, n):
            a = S[i, j]
            for k in range(j):
                a -= S[i, k] * S[j, k]
            S[i, j] = a / d
    return True


@njit(cache=True, nogil=True)
def _solve(L: np.ndarray, r: np.ndarray) -> np.ndarray:
    """x with L Lᵀ x = r."""
    n = r.shape[0]
    y = r.copy()
    for i in range(n):
        for k in range(i):
            y[i] -= L[i, k] * y[k]
        y[i] /= L[i, i]
    for i in range(n - 1, -1, -1):
        for k in range(i + 1, n):
            y[i] -= L[k, i] * y[k]
        y[i] /= L[i, i]
    return y


@njit(cache=True, nogil=True)
def _working_optimum(h, c, G, W, t, nw):
    """``(z, μ, ok)``: the minimiser of ½Σh z² − cᵀz on ``G_W z = t_W`` (W: the first nw of ``W``)."""
    k = h.shape[0]
    z = c / h
    mu = np.zeros(nw)
    if nw == 0:
        return z, mu, True
    S = np.empty((nw, nw))
    r = np.empty(nw)
    for a in range(nw):
        ga = G[W[a]]
        for b in range(a + 1):
            gb = G[W[b]]
            acc = 0.0
            for i in range(k):
                acc += ga[i] * gb[i] / h[i]
            S[a, b] = acc
        acc = 0.0
        for i in range(k):
            acc += ga[i] * z[i]
        r[a] = t[a] - acc
    if not _cholesky(S):
        return z, mu, False
    for _ in range(2):  # the solve, then one step of refinement on the rows' residual
        dmu = _solve(S, r)
        for a in range(nw):
            mu[a] += dmu[a]
            ga = G[W[a]]
            for i in range(k):
                z[i] += ga[i] * dmu[a] / h[i]
        for a in range(nw):
            ga = G[W[a]]
            acc = 0.0
            for i in range(k):
                acc += ga[i] * z[i]
            r[a] = t[a] - acc
    return z, mu, True


@njit(cache=True, nogil=True)
def active_set_qp(h, c, G, lo, hi, z0, start):
    """``(z, ok, iterations)``: ``min ½Σ h_i z_i² − cᵀz`` s.t. ``lo ≤ G z ≤ hi`` from the feasible
    ``z0``; ``start[j]`` = −1 / +1 puts row j in the first working set at its lower / upper side
    (rows z0 lies on), 0 leaves it out. ``h > 0`` (k), ``G`` (m, k); ±inf sides are no bound."""
    m, k = G.shape
    z = z0.copy()
    W = np.empty(k, dtype=np.int64)  # the working set: row indices ...
    side = np.empty(k)  # ... +1 at the lower side, −1 at the upper (the sign a multiplier must have)
    t = np.empty(k)  # ... and the bound each is held at
    inW = np.zeros(m, dtype=np.bool_)
    nw = 0
    for j in range(m):
        if start[j] != 0 and nw < k:
            W[nw], side[nw], t[nw] = j, -start[j], (lo[j] if start[j] < 0 else hi[j])
            inW[j] = True
            nw += 1
    cmax = 0.0
    for i in range(k):
        cmax = max(cmax, abs(c[i]))
    tol = MULT_TOL * max(cmax, 1e-300)
    norms = np.empty(m)
    for j in range(m):
        acc = 0.0
        for i in range(k):
            acc += G[j, i] * G[j, i]
        norms[j] = np.sqrt(acc)
    for it in range(MAX_ITER_FACTOR * (m + k) + 10):
        zw, mu, ok = _working_optimum(h, c, G, W, t, nw)
        if not ok:
            return z, False, it
        p = zw - z
        pn = 0.0
        for i in range(k):
            pn += p[i] * p[i]
        pn = np.sqrt(pn)
        alpha, block, bside = 1.0, -1, 0.0
        for j in range(m):
            if inW[j]:
                continue
            gp = gz = 0.0
            for i in range(k):
                gp += G[j, i] * p[i]
                gz += G[j, i] * z[i]
            if abs(gp) <= BLOCK_TOL * norms[j] * pn:
                continue
            if gp < 0.0 and lo[j] > -np.inf:
                a = max((lo[j] - gz) / gp, 0.0)
                if a < alpha:
                    alpha, block, bside = a, j, 1.0
            elif gp > 0.0 and hi[j] < np.inf:
                a = max((hi[j] - gz) / gp, 0.0)
                if a < alpha:
                    alpha, block, bside = a, j, -1.0
        if block < 0:  # the working set's optimum is feasible: optimal unless a multiplier says leave
            z = zw
            drop, worst = -1, -tol
            for a in range(nw):
                if side[a] * mu[a] < worst:
                    drop, worst = a, side[a] * mu[a]
            if drop < 0:
                return z, True, it + 1
            inW[W[drop]] = False
            for a in range(drop, nw - 1):
                W[a], side[a], t[a] = W[a + 1], side[a + 1], t[a + 1]
            nw -= 1
        else:
            for i in range(k):
                z[i] += alpha * p[i]
            if nw == k:
                return z, False, it + 1  # (cannot happen with independent rows: give up rather than guess)
            W[nw], side[nw], t[nw] = block, bside, (lo[block] if bside > 0 else hi[block])
            inW[block] = True
            nw += 1
    return z, False, MAX_ITER_FACTOR * (m + k) + 10
