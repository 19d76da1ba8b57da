"""The SVD of a task matrix that changes a little each tick: one-sided Jacobi, warm-started.

LAPACK's dgesvd of the NAO tray task's 13×10 matrix is most of a closed-form tick, whatever the
driver, because it starts from scratch. A control loop's task matrix barely moves
between ticks, so its previous right singular vectors ``V`` nearly diagonalise it: the columns of
``B = N V`` are almost orthogonal, and Hestenes' one-sided Jacobi method (rotate pairs of columns
of B until every pair is orthogonal, accumulating the rotations into V) converges in two or three
sweeps instead of seven. At convergence ``B = U Σ`` column by column, so ``N = U Σ Vᵀ`` with
the singular values to high relative accuracy (Demmel & Veselić 1992).

:class:`WarmSvd` returns the same :class:`~cdtsqp.control.inversions.Svd` as
:func:`cdtsqp.control.inversions.svd` (singular values descending; vectors equal up to sign, or up to a
rotation within a cluster of equal σ), and falls back to LAPACK — re-seeding V from it — when N
is not finite, has a zero column in B, or the sweeps do not converge. A wide N is swept cold
(from V = I, no state: its results are the same bits whatever the history). The strict kernels
(cdtsqp/control/strict_kernel.py) sweep wide levels too, with :meth:`seed` / :meth:`accept`
(the NAO tray's priority main level: 5 rows, 10 joints): :func:`jacobi_svd` sweeps the n
columns, n − m of which converge to round-off null directions, which gives the full n×n basis
the null-space projector needs. The kernel is
compiled by numba (cached on disk after its first use).
"""

from __future__ import annotations

import math

import numpy as np

from cdtsqp.control.inversions import (
    Applied,
    Method,
    Svd,
    apply_inverse,
    intrinsic_index,
    law7,
    method_code,
    svd,
)
from cdtsqp.jit import njit

# A pair of columns counts as orthogonal when |bᵢ·bⱼ| ≤ TOL·‖bᵢ‖‖bⱼ‖ (≈ LAPACK dgesvj's m·ε)  [1]
TOL = 1e-14
MAX_SWEEPS = 12  # a warm start needs 2–4; a cold one (V = I) about 7
RESEED_EVERY = 4096  # calls between restarts from V = I (bounds the drift of Vᵀ V from I)
REORTH_EVERY = 8  # calls between Newton–Schulz steps on the seed (drift of VᵀV from I stays < 1e-14)
# Round-off floor of a column of B = N V, per row/column of N, relative to ‖N‖_F (≈ 4 ε)  [1]
FLOOR = 1e-15
ANGLE = 1e-16  # a rotation by less than this is not made (wide or rank-deficient N, jacobi_svd)  [rad]


# fastmath: reassociation and FMA only (lets the dot products vectorise); NaN/inf checks still hold.
_FAST = {"reassoc", "contract"}


@njit(cache=True, nogil=True, fastmath=_FAST)
def _sweeps(Bt: np.ndarray, Vt: np.ndarray, tol: float, max_sweeps: int, floor2: float = 0.0,
            angle: float = 0.0) -> int:
    """Orthogonalise the rows of ``Bt`` (n×m, in place) by plane rotations, applied to ``Vt``.

    The rows are the columns of ``B = N V`` (row layout: the inner loops run over contiguous
    memory). A pair of rows both of squared norm ≤ ``floor2`` is left alone: two null
    directions at round-off level (a wide or rank-deficient N) that no rotation makes
    "orthogonal" relative to their own norms (and any basis of the null space will do). A
    pair is also done when its rotation angle would be ≤ ``angle`` (``|g| ≤ angle·max(a, b)``):
    a null row of a wide N can never be orthogonal to the real ones relative to its own norm
    (m real columns span all of Rᵐ), only negligible to them (LAPACK's normwise accuracy). Returns the number of sweeps (the last one rotates
    nothing), or −1 when not converged or when a non-finite number appears.
    """
    n, m = Bt.shape
    d = np.empty(n)  # squared row norms, updated by each rotation (recomputed every sweep)
    for sweep in range(max_sweeps):
        for i in range(n):
            acc = 0.0
            for k in range(m):
                acc += Bt[i, k] * Bt[i, k]
            d[i] = acc
        rotated = False
        for i in range(n - 1):
            for j in range(i + 1, n):
                g = 0.0
                for k in range(m):
                    g += Bt[i, k] * Bt[j, k]
                a, b = d[i], d[j]
                if not np.isfinite(g + a + b):
                    return -1
                if abs(g) <= tol * np.sqrt(a * b) or g == 0.0 or max(a, b) <= floor2 or abs(g) <= angle * max(a, b):
                    continue
                rotated = True
                zeta = (b - a) / (2.0 * g)  # the rotation that zeroes g (Rutishauser's form)
                if abs(zeta) > 1e150:
                    t = 0.5 / zeta
                else:
                    t = 1.0 / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                    if zeta < 0.0:
                        t = -t
                c = 1.0 / np.sqrt(1.0 + t * t)
                s = c * t
                d[i] = a - t * g
                d[j] = b + t * g
                for k in range(m):
                    bi, bj = Bt[i, k], Bt[j, k]
                    Bt[i, k] = c * bi - s * bj
                    Bt[j, k] = s * bi + c * bj
                for k in range(n):
                    vi, vj = Vt[i, k], Vt[j, k]
                    Vt[i, k] = c * vi - s * vj
                    Vt[j, k] = s * vi + c * vj
        if not rotated:
            return sweep + 1
    return -1


@njit(cache=True, nogil=True)
def abt(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A Bᵀ`` by loops (for the small matrices here a BLAS call costs more than the product)."""
    p, q, r = A.shape[0], B.shape[0], A.shape[1]
    C = np.empty((p, q))
    for i in range(p):
        for j in range(q):
            acc = 0.0
            for k in range(r):
                acc += A[i, k] * B[j, k]
            C[i, j] = acc
    return C


@njit(cache=True, nogil=True)
def _newton_schulz(Vt: np.ndarray) -> np.ndarray:
    """``1.5 Vt − 0.5 (Vt Vtᵀ) Vt`` by loops (the seed pulled back to orthogonal)."""
    G = abt(Vt, Vt)
    n, p = Vt.shape
    out = np.empty((n, p))
    for i in range(n):
        for j in range(p):
            acc = 0.0
            for k in range(n):
                acc += G[i, k] * Vt[k, j]
            out[i, j] = 1.5 * Vt[i, j] - 0.5 * acc
    return out


@njit(cache=True, nogil=True)
def _descending(s: np.ndarray) -> np.ndarray:
    """Indices that sort s descending (insertion sort, stable: n is a few tens at most)."""
    n = s.shape[0]
    order = np.arange(n)
    for i in range(1, n):
        o = order[i]
        j = i - 1
        while j >= 0 and s[order[j]] < s[o]:
            order[j + 1] = order[j]
            j -= 1
        order[j + 1] = o
    return order


@njit(cache=True, nogil=True)
def _warm_svd(N: np.ndarray, Vt_prev: np.ndarray, tol: float, max_sweeps: int, reorth: bool):
    """``(U, s, Vt, ok)`` of N by Jacobi from the rows of ``Vt_prev``; sorted descending.

    Tall N (m ≥ n): a zero column of B makes ok False (LAPACK then completes the basis). Wide N
    (m < n): :func:`jacobi_svd` with the round-off floor (its null directions are expected)."""
    m, n = N.shape
    return jacobi_svd(N, Vt_prev, tol, max_sweeps, reorth, m < n)


@njit(cache=True, nogil=True)
def jacobi_svd(N: np.ndarray, Vt_prev: np.ndarray, tol: float, max_sweeps: int, reorth: bool, floored: bool):
    """``(U, s, Vt, ok)`` of the (m, n) matrix N, any shape, as :func:`cdtsqp.control.inversions.svd`:
    U (m, k), s (k,) descending, Vt (n, n), k = min(m, n); Jacobi from the rows of ``Vt_prev``.

    ``floored``: columns of B = N V with norm ≤ FLOOR·max(m, n)·‖N‖_F are round-off null
    directions (a wide N has n − m of them, a rank-deficient one more): rotations leave their
    pairs alone and their u, where one is due (i < k), completes U to an orthonormal basis (as LAPACK
    does). Without it (the tall main level's historical path) such a column makes ok False."""
    m, n = N.shape
    # A Newton–Schulz step, V ← V (3I − VᵀV)/2, pulls the seed back to orthogonal: the rounding
    # of each tick's rotations would otherwise add up over ticks (≈1e-12 in σ after 2000 ticks;
    # with a step every REORTH_EVERY ticks it stays below 1e-14).
    Vt = _newton_schulz(Vt_prev) if reorth else Vt_prev.copy()
    Bt = abt(Vt, N)  # (N V)ᵀ
    floor = 0.0
    if floored:
        fro = 0.0
        for i in range(m):
            for j in range(n):
                fro += N[i, j] * N[i, j]
        floor = FLOOR * max(m, n) * np.sqrt(fro)
    ok = _sweeps(Bt, Vt, tol, max_sweeps, floor * floor, ANGLE if floored else 0.0) > 0
    s = np.empty(n)
    for i in range(n):
        acc = 0.0
        for k in range(m):
            acc += Bt[i, k] * Bt[i, k]
        s[i] = np.sqrt(acc)
        if not floored and not s[i] > 1e-290:  # a zero column: its u is undefined (LAPACK completes the basis)
            ok = False
    if not np.isfinite(floor):
        ok = False
    order = _descending(s)
    kk = min(m, n)
    U = np.zeros((m, kk))
    Vt_sorted = np.empty((n, n))
    s_sorted = np.empty(kk)
    missing = False
    for c in range(n):
        o = order[c]
        for k in range(n):
            Vt_sorted[c, k] = Vt[o, k]
        if c >= kk:
            continue
        s_sorted[c] = s[o]
        if floored and not s[o] > max(floor, 1e-290):
            missing = True  # completed below, once every other u is in place
            continue
        inv = 1.0 / s[o] if ok else 0.0
        for k in range(m):
            U[k, c] = Bt[o, k] * inv
    if missing and ok:
        _complete(U, s_sorted, max(floor, 1e-290))
    return U, s_sorted, Vt_sorted, ok


@njit(cache=True, nogil=True)
def _complete(U: np.ndarray, s: np.ndarray, floor: float) -> None:
    """Fill the columns of U whose σ ≤ floor with unit vectors orthogonal to the others
    (Gram–Schmidt, twice, on the coordinate axes), in place."""
    m, k = U.shape
    w = np.empty(m)
    for c in range(k):
        if s[c] > floor:
            continue
        for axis in range(m):
            w[:] = 0.0
            w[axis] = 1.0
            for _ in range(2):
                for p in range(k):
                    if p == c or (s[p] <= floor and p > c):
                        continue  # (columns still to be completed are zero)
                    dot = 0.0
                    for i in range(m):
                        dot += U[i, p] * w[i]
                    for i in range(m):
                        w[i] -= dot * U[i, p]
            nrm = 0.0
            for i in range(m):
                nrm += w[i] * w[i]
            nrm = np.sqrt(nrm)
            if nrm > 0.5:
                for i in range(m):
                    U[i, c] = w[i] / nrm
                break


@njit(cache=True, nogil=True)
def _warm_apply(N, Vt_state, tol, max_sweeps, reorth, d, kind, p0, p1, p2, rhs):
    """:func:`cdtsqp.control.inversions.law7` on the warm SVD of N, in one compiled call:
    ``(N⁺ rhs, ok, σ_min, damping)`` with N⁺ by the method ``(kind, p0, p1, p2)``
    (:func:`cdtsqp.control.inversions.method_code`), the SVD seeded by ``Vt_state``, which is
    overwritten by the new V when ok (one array less to hand back)."""
    U, s, Vt, ok = _warm_svd(N, Vt_state, tol, max_sweeps, reorth)
    if not ok:
        return np.zeros(N.shape[1]), False, 0.0, 0.0
    Vt_state[:, :] = Vt
    x, sigma_min, damping = law7(U, s, Vt, d, kind, p0, p1, p2, rhs)
    return x, True, sigma_min, damping


class WarmSvd:
    """``svd(N)`` for a sequence of slowly changing N, seeded by the previous call's V.

    One instance per task level and controller (it is state, like a QP warm start): ``reset()``
    forgets it. ``calls``/``fallbacks`` count how often LAPACK had to step in.
    """

    def __init__(self, tol: float = TOL, max_sweeps: int = MAX_SWEEPS, reseed_every: int = RESEED_EVERY):
        self.tol, self.max_sweeps, self.reseed_every = tol, max_sweeps, reseed_every
        self._Vt: np.ndarray | None = None  # the previous call's right singular vectors (rows), owned here
        self._age = 0
        self._method: Method | None = None  # the last method and its method_code
        self._code = (0, 0.0, 0.0, 0.0)
        self.calls = 0
        self.fallbacks = 0

    def reset(self) -> None:
        self._Vt, self._age = None, 0

    def _seed(self, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(N as float64, the seed Vt)``; the seed is I at the start and every reseed_every calls."""
        self.calls += 1
        Vt = self._Vt
        if Vt is None or Vt.shape[0] != N.shape[1] or self._age >= self.reseed_every:
            Vt, self._age = np.eye(N.shape[1]), 0
        return (N if N.dtype.type is np.float64 else N.astype(np.float64)), Vt

    def _fallback(self, N: np.ndarray) -> Svd:
        """LAPACK's SVD (raises NumericalError if it fails too), which also re-seeds V."""
        self.fallbacks += 1
        U, s, Vt = svd(N)
        self._Vt, self._age = (np.array(Vt, order="C") if math.isfinite(s.sum()) else None), 0  # (own copy)
        return Svd(U, s, Vt)

    def apply(self, N: np.ndarray, dof: int, method: Method, b: np.ndarray) -> Applied:
        """Law (7), ``N⁺ b`` as :func:`cdtsqp.control.inversions.apply_inverse`, on the warm SVD (one
        compiled call; a wide N on a cold sweep; LAPACK's SVD and the same
        :func:`~cdtsqp.control.inversions.law7` when the sweeps fail)."""
        m, n = N.shape
        d = intrinsic_index(dof, m, n)
        if m < n:  # wide: a cold sweep (stateless: the same bits whatever the history)
            return apply_inverse(N, dof, method, b, self(N))
        N, Vt = self._seed(N)
        if method is not self._method:
            self._method, self._code = method, method_code(method)
        x, ok, sigma_min, damping = _warm_apply(N, Vt, self.tol, self.max_sweeps, self._age % REORTH_EVERY == 0,
                                                d, *self._code, np.ascontiguousarray(b, dtype=np.float64))
        if ok:  # (Vt now holds this call's V)
            self._Vt = Vt
            self._age += 1
            return Applied(x, sigma_min, damping)
        return apply_inverse(N, dof, method, b, self._fallback(N))

    def seed(self, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(N as float64, the seed Vt)`` for a compiled caller that runs :func:`jacobi_svd` itself
        (cdtsqp/control/strict_kernel.py); it hands the new V back with :meth:`accept`."""
        return self._seed(N)

    def withdraw(self) -> None:
        """The last :meth:`seed` was not used (its caller solved nothing): it does not count as a call."""
        self.calls -= 1

    def accept(self, Vt: np.ndarray) -> None:
        """The compiled caller's converged V (its own array) seeds the next call."""
        self._Vt = Vt
        self._age += 1

    @property
    def reorth(self) -> bool:
        """Whether the next call's seed gets its Newton–Schulz step."""
        return self._age % REORTH_EVERY == 0

    def __call__(self, N: np.ndarray) -> Svd:
        if N.shape[0] < N.shape[1]:  # wide: a cold sweep from V = I, no state kept (LAPACK if it fails)
            self.calls += 1
            N = N if N.dtype.type is np.float64 else N.astype(np.float64)
            U, s, Vt, ok = jacobi_svd(N, np.eye(N.shape[1]), self.tol, self.max_sweeps, False, True)
            if not ok:
                self.fallbacks += 1
                return svd(N)
            return Svd(U, s, Vt)
        N, Vt = self._seed(N)
        U, s, Vt, ok = _warm_svd(N, Vt, self.tol, self.max_sweeps, self._age % REORTH_EVERY == 0)
        if not ok:
            return self._fallback(N)
        self._Vt = Vt.copy()  # (apply overwrites the state in place; the caller keeps this Vt)
        self._age += 1
        return Svd(U, s, Vt)
