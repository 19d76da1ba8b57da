"""The strict closed-form laws (8)–(10) in one compiled call per tick (docs/design.md §5).

The same computation as :class:`cdtsqp.control.closed_form.ClosedFormController`'s Python path
(``invert`` + ``law8`` / ``law9`` / ``gradient_step``), which stays the reference
(``tests/test_strict_kernel.py`` checks them equal to 1e-10 on random configurations):

    q̇ = N⁺ K e + Σ_j c_j V_null (N_j V_null)⁺ (K_j e_j − N_j N⁺ K e),    c = (1) or (χ, 1 − χ)

with N⁺ by the main method on the warm Jacobi SVD of N (:func:`cdtsqp.control.jacobi.jacobi_svd`,
tall or wide N, seeded by the previous tick's V), ``P = V_null V_nullᵀ`` the orthogonal
projector of cdtsqp/control/inversions.py, and ``(N_j V_null)⁺`` by the secondary method on a
cold Jacobi SVD of the small ``N_j V_null`` (or σ = ‖b‖ for one row). ``gradient`` replaces the
step by ``V_null V_nullᵀ K_j N_jᵀ r_j`` (Liégeois; r_j = sign(e_j) for one row, e_j otherwise).

Anything the kernel cannot do as the reference would (a sweep that does not converge, a
non-finite value anywhere) returns ok = False: the controller then runs the Python path, which
reports it (fallbacks, zero commands) exactly as before.
"""

from __future__ import annotations

import numpy as np

from cdtsqp.control.active_set import active_set_qp
from cdtsqp.control.assembly import block_scales, scale_blocks
from cdtsqp.control.carried import carried_seed, carry
from cdtsqp.control.inversions import PINV, RCOND, TSVD, filter_code, filtered_product
from cdtsqp.control.jacobi import MAX_SWEEPS, TOL, abt, jacobi_svd
from cdtsqp.jit import njit

# rank tolerance of (N_s P)⁺: N_s V_null counts as zero when max|N_s V_null| ≤ SECONDARY_RCOND·max|N_s|  [1]
SECONDARY_RCOND = 1e-10


@njit(cache=True, nogil=True)
def _finite(x: np.ndarray) -> bool:
    acc = 0.0
    for i in range(x.shape[0]):
        acc += x[i] * 0.0
    return acc == 0.0


@njit(cache=True, nogil=True)
def _absmax(A: np.ndarray) -> float:
    acc = 0.0
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            acc = max(acc, abs(A[i, j]))
    return acc


@njit(cache=True, nogil=True)
def _av(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``A x`` by loops."""
    y = np.zeros(A.shape[0])
    for i in range(A.shape[0]):
        acc = 0.0
        for k in range(A.shape[1]):
            acc += A[i, k] * x[k]
        y[i] = acc
    return y


@njit(cache=True, nogil=True)
def _atv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``Aᵀ x`` by loops."""
    y = np.zeros(A.shape[1])
    for i in range(A.shape[0]):
        for k in range(A.shape[1]):
            y[k] += A[i, k] * x[i]
    return y


@njit(cache=True, nogil=True)
def null_step(Vn: np.ndarray, Ns: np.ndarray, rs: np.ndarray, dof: int,
              kind: int, p0: float, p1: float, p2: float):
    """``(P z, ok)`` with ``z = (N_s P)⁺ r_s`` = ``V_null (N_s V_null)⁺ r_s`` (closed_form.null_space_step).

    ``Vn`` (k, n) holds the rows of V_nullᵀ; the inverse is the method ``(kind, p0, p1, p2)`` on
    the ``min(dof, m_s, k)`` intrinsic triplets of ``B = N_s V_null``  [rad/s]."""
    k, n = Vn.shape
    ms = Ns.shape[0]
    out = np.zeros(n)
    if k == 0:
        return out, True
    B = abt(Ns, Vn)  # (m_s, k)
    if _absmax(B) <= SECONDARY_RCOND * _absmax(Ns):
        return out, True  # no component in the free directions
    d = min(dof, ms, k)
    if ms == 1:  # σ = ‖b‖, u = 1, v = b/‖b‖: no sweeps
        acc = 0.0
        for c in range(k):
            acc += B[0, c] * B[0, c]
        sigma = np.sqrt(acc)
        U = np.ones((1, 1))
        s = np.full(1, sigma)
        Vt = B / sigma
    else:
        U, s, Vt, ok = jacobi_svd(B, np.eye(k), TOL, MAX_SWEEPS, False, True)
        if not ok:
            return out, False
    gains, r, _ = filter_code(s, d, kind, p0, p1, p2)
    y = filtered_product(U, gains, Vt, rs)
    for c in range(k):
        for i in range(n):
            out[i] += y[c] * Vn[c, i]
    return out, True


@njit(cache=True, nogil=True)
def gradient(Vn: np.ndarray, Ns: np.ndarray, e: np.ndarray, gain: float) -> np.ndarray:
    """``P z`` with ``z = K_s N_sᵀ r``, r = sign(e) for one row, e otherwise (closed_form.gradient_step)  [rad/s]."""
    k, n = Vn.shape
    r = e.copy()
    if Ns.shape[0] == 1:
        r[0] = 1.0 if e[0] > 0.0 else (-1.0 if e[0] < 0.0 else 0.0 * e[0])  # np.sign (NaN stays NaN)
    z = gain * _atv(Ns, r)
    out = np.zeros(n)
    if k == 0:
        return out
    return _atv(Vn, _av(Vn, z))


@njit(cache=True, nogil=True)
def _secondary(Vn, q1, Nj, ej, gj, dj, grad, skind, sp0, sp1, sp2):
    """One secondary task's ``P z``: gradient projection, or law (8)'s step on the residual
    ``K_s e_s − N_s N⁺ K e``; ``(P z, ok)``."""
    if grad:
        return gradient(Vn, Nj, ej, gj), True
    return null_step(Vn, Nj, gj * ej - _av(Nj, q1), dj, skind, sp0, sp1, sp2)


@njit(cache=True, nogil=True)
def strict_law(N, Ke, Vt_state, reorth, d, kind, p0, p1, p2,
               N1, e1, g1, d1, N2, e2, g2, d2, nsec, chi, grad, skind, sp0, sp1, sp2):
    """Laws (8), (9–10) or gradient projection on the main level ``N q̇ = K e`` (intrinsic rank d)
    and ``nsec`` (1 or 2) secondary tasks ``(N_j, e_j, K_j, dof_j)``, χ of eq. (9), in one call.

    Returns ``(q̇, ok, σ_min, λ on v_min)`` [rad/s], [1], [unit of N], [unit of N]; on ok the
    warm seed ``Vt_state`` is overwritten by this tick's V (else left as it was)."""
    n = N.shape[1]
    zero = np.zeros(n)
    U, s, Vt, ok = jacobi_svd(N, Vt_state, TOL, MAX_SWEEPS, reorth, True)
    if not ok:
        return zero, False, 0.0, 0.0
    gm, r, damping = filter_code(s, d, kind, p0, p1, p2)
    q1 = filtered_product(U, gm, Vt, Ke)
    if kind == PINV or kind == TSVD:
        rp = r  # the projector leaves free exactly what the inverse does not act on
    else:  # numerical rank of the undamped intrinsic part (inversions.invert)
        rp = 0
        if s[0] > 0.0:
            for i in range(d):
                rp += s[i] > RCOND * s[0]
    Vn = Vt[rp:]
    step1, good1 = _secondary(Vn, q1, N1, e1, g1, d1, grad, skind, sp0, sp1, sp2)
    if nsec == 1:
        q = q1 + step1
    else:
        step2, good2 = _secondary(Vn, q1, N2, e2, g2, d2, grad, skind, sp0, sp1, sp2)
        good1 = good1 and good2
        q = q1 + chi * step1 + (1.0 - chi) * step2
    if not good1:
        return zero, False, 0.0, 0.0
    if not _finite(q):
        return zero, False, 0.0, 0.0
    Vt_state[:, :] = Vt
    return q, True, s[d - 1], damping


# ---------------------------------------------------------------------------- the strict QP
NONE, QP_DLS, QP_SRI = 0, 1, 2  # the QP's damping (QpController.method: None, Dls, Sri)
DONE, LEVEL0, DECLINED, NONFINITE1 = 0, 1, 2, 3  # strict_qp: both levels solved; level 0 only; neither;
# (strict_qp_stacked) level 1 not finite, nothing solved


@njit(cache=True, nogil=True)
def level_diagonal(U, s, Vt, r, d, damping, lam, lam_max, mu, beta, zq, eps_reg, eps_null):
    """``(h, c, λ on v_min)``: one strict level's QP (cdtsqp/control/qp.py) in the basis of its
    right singular vectors, ``min ½ Σ h_i z_i² − cᵀz`` with ``y = Vtᵀ z``: the QP
    ``min ½‖M y − r‖² + ½ yᵀ D y`` plus, where D leaves H singular (none, sri with β = 0), the
    regulariser ``½ (q̇_prev + Z y)ᵀ Z R Zᵀ (q̇_prev + Z y)``, ``R = ε₁ I + ε₂ W Wᵀ`` with
    ``zq = Zᵀ q̇_prev`` (0 on level 0), from M's SVD ``U diag(s) Vt`` (Vt: all k rows).

    ``h_i = σ_i² + floor + λ_SRI² [i = d] + ε₂ [i > d]`` and
    ``c_i = σ_i u_iᵀ r − ε₁ v_iᵀ zq − ε₂ [i > d] v_iᵀ zq``: the same D, ε₁ and ε₂ as
    QpController._damping (optimum.optimum_from_svd, with the regulariser's linear term of a lower level)."""
    k = Vt.shape[0]
    p = s.shape[0]
    lam_v = 0.0  # extra λ² on v_d (sri)
    eps1 = eps2 = 0.0
    if damping == QP_DLS:
        floor, lam_out = lam * lam, lam
    else:
        floor = 0.0
        lam_out = 0.0
        if damping == QP_SRI:
            if s[d - 1] < mu:
                lam_out = (1.0 - (s[d - 1] / mu) ** 2) * lam_max
            lam_v = lam_out * lam_out
            floor = beta * beta
        if floor == 0.0:
            ss = 0.0
            for i in range(p):
                ss += s[i] * s[i]
            eps1 = eps_reg * max((ss + lam_v) / k, 1e-300)
            floor = eps1
            if d < k:
                eps2 = eps_null * s[0] * s[0]
    h = np.empty(k)
    c = np.empty(k)
    for i in range(k):
        hi = floor + (s[i] * s[i] if i < p else 0.0)
        if i == d - 1:
            hi += lam_v
        if i >= d:
            hi += eps2
        ci = 0.0
        if i < p:
            for j in range(U.shape[0]):
                ci += U[j, i] * r[j]
            ci *= s[i]
        if eps1 > 0.0:
            vz = 0.0
            for j in range(k):
                vz += Vt[i, j] * zq[j]
            ci -= (eps1 + (eps2 if i >= d else 0.0)) * vz
        h[i], c[i] = hi, ci
    return h, c, lam_out


@njit(cache=True, nogil=True)
def _inside(x, lb, ub, margin):
    for i in range(x.shape[0]):
        if not (x[i] - lb[i] >= margin and ub[i] - x[i] >= margin):
            return False
    return True


@njit(cache=True, nogil=True)
def _level0_box(h, c, Vt, q, lb, ub):
    """``(q̇, ok, iterations)``: level 0's QP on the box ``lb ≤ Vtᵀ z ≤ ub`` by the active set
    (cdtsqp/control/active_set.py), from its optimum ``q = Vtᵀ (c / h)`` clipped into the box,
    the clipped joints in the first working set."""
    n = Vt.shape[1]
    q = q.copy()
    start = np.zeros(n, dtype=np.int64)
    for j in range(n):
        if q[j] < lb[j]:
            q[j], start[j] = lb[j], -1
        elif q[j] > ub[j]:
            q[j], start[j] = ub[j], 1
    z, ok, it = active_set_qp(h, c, Vt.T.copy(), lb, ub, _av(Vt, q), start)
    return _atv(Vt, z), ok, it


@njit(cache=True, nogil=True)
def _level1_rows(h, c, V1, Zt, q, lb, ub, slack):
    """``(Z y, ok, iterations)``: level 1's QP on the rows ``lb − q̇₀ ≤ Z y ≤ ub − q̇₀``, relaxed to
    contain y = 0 and widened by ``slack`` (cdtsqp/control/qp.py), by the active set from y = 0."""
    n = Zt.shape[1]
    lo = np.empty(n)
    hi = np.empty(n)
    for j in range(n):
        lo[j] = min(lb[j] - q[j], 0.0) - slack
        hi[j] = max(ub[j] - q[j], 0.0) + slack
    k = h.shape[0]
    G = abt(Zt.T.copy(), V1)  # Z Vt₁ᵀ (n, k): row j of Z in the level's singular basis (y = Vt₁ᵀ z)
    z, ok, it = active_set_qp(h, c, G, lo, hi, np.zeros(k), np.zeros(n, dtype=np.int64))
    return _atv(Zt, _atv(V1, z)), ok, it


@njit(cache=True, nogil=True)
def _positive(h):
    for i in range(h.shape[0]):
        if not h[i] > 0.0:
            return False
    return True


@njit(cache=True, nogil=True)
def _into_box(q, lb, ub, tol):
    """q clipped into the box, and whether it was inside it by ``tol`` (QpController._finish)."""
    out = q.copy()
    for i in range(q.shape[0]):
        if q[i] < lb[i]:
            if lb[i] - q[i] > tol:
                return out, False
            out[i] = lb[i]
        elif q[i] > ub[i]:
            if q[i] - ub[i] > tol:
                return out, False
            out[i] = ub[i]
    return out, True


@njit(cache=True, nogil=True)
def strict_qp(A0, b0, d0, Vt_state, reorth, W1, n1, A1, b1, dof1, lb, ub,
              damping, lam, lam_max, mu, beta, eps_reg, eps_null, margin, slack, bound_tol, bounds):
    """The strict QP of two levels on the box (cdtsqp/control/qp.py) in one call.

    Level 0: its optimum from the warm SVD of A0; level 1 (``dof1`` > 0, skipped if 0): the
    projected ``M = A1 Z`` (Z = level 0's V past its rank d0), ``r = b1 − A1 q̇``, its optimum from
    a Jacobi SVD of M seeded by the directions ``(W1, n1)`` carried from the last call
    (cdtsqp/control/carried.py, which keeps this call's), with the level's own damping, ``q̇ += Z y``. A level's optimum inside the box
    by ``margin`` is its QP solution; otherwise (``bounds`` True) the level's QP is solved by the
    active set (cdtsqp/control/active_set.py), else declined. Returns
    ``(q̇, code, σ_min, λ, iterations)``: code DONE (q̇ the command, clipped into the box as
    QpController._finish does), LEVEL0 (q̇ level 0's solution: level 1 is left to the solver) or
    DECLINED (a sweep, an active set or a value failed: the solver path runs from level 0).
    Unless DECLINED, ``Vt_state`` holds A0's new V (its right singular vectors, rows)."""
    n = A0.shape[1]
    zero = np.zeros(n)
    U, s, Vt, ok = jacobi_svd(A0, Vt_state, TOL, MAX_SWEEPS, reorth, True)
    if not ok:
        return zero, DECLINED, 0.0, 0.0, 0
    h, c, lam0 = level_diagonal(U, s, Vt, b0, d0, damping, lam, lam_max, mu, beta, np.zeros(n), eps_reg, eps_null)
    q = _atv(Vt, c / h)
    iters = 0
    if not _finite(q):
        return zero, DECLINED, 0.0, 0.0, 0
    if not _inside(q, lb, ub, margin):
        if not (bounds and _positive(h)):
            return zero, DECLINED, 0.0, 0.0, 0
        q, ok, iters = _level0_box(h, c, Vt, q, lb, ub)
        if not (ok and _finite(q)):
            return zero, DECLINED, 0.0, 0.0, 0
    sigma0 = s[d0 - 1]
    Vt_state[:, :] = Vt
    if dof1 > 0 and d0 < n:
        Zt = Vt[d0:]  # (k, n): rows = the null-space basis Z of level 0
        k = Zt.shape[0]
        M = abt(A1, Zt)  # (m1, k)
        r = b1 - _av(A1, q)
        d1 = min(dof1, M.shape[0], k)
        U1, s1, V1, ok1 = jacobi_svd(M, carried_seed(W1, n1, Zt), TOL, MAX_SWEEPS, False, True)
        if not ok1:
            n1[0] = 0  # (the next call starts cold)
            return q, LEVEL0, sigma0, lam0, iters
        carry(W1, n1, V1, Zt)
        zq = _av(Zt, q)
        h1, c1, _ = level_diagonal(U1, s1, V1, r, d1, damping, lam, lam_max, mu, beta, zq, eps_reg, eps_null)
        q1 = q + _atv(Zt, _atv(V1, c1 / h1))
        if not (_finite(q1) and _inside(q1, lb, ub, margin)):
            if not (bounds and _positive(h1)):
                return q, LEVEL0, sigma0, lam0, iters
            step, ok1, it1 = _level1_rows(h1, c1, V1, Zt, q, lb, ub, slack)
            if not ok1:
                return q, LEVEL0, sigma0, lam0, iters
            q1 = q + step
            iters += it1
            if not _finite(q1):
                return q, LEVEL0, sigma0, lam0, iters
        q = q1
    q, ok = _into_box(q, lb, ub, bound_tol)
    if not ok:
        return zero, DECLINED, 0.0, 0.0, 0
    return q, DONE, sigma0, lam0, iters


@njit(cache=True, nogil=True)
def strict_qp_stacked(A0, b0, d0, Vt_state, reorth, W1, n1, e1, N1, blocks1, meta1, scale1, lb, ub, damping, par,
                      bounds):
    """:func:`strict_qp` with level 1 as its unscaled row blocks (a StackedTerms, cdtsqp/tasks/terms.py):
    ``A1 = [s_k N_k]``, ``b1 = [s_k K_k e_k]`` with ``s_k = √(w_k·scale1_k)`` (rows
    ``blocks1[k]:blocks1[k + 1]``, ``meta1 = [w…, K…, dof…]``) and its dof Σ dof_k over
    ``w_k·scale1_k > 0``, bit for bit the weighted ``LevelStack.fill`` (cdtsqp/control/assembly.py);
    ``par = (λ_DLS, λ_Max, μ, β, eps_reg, eps_null, margin, slack, bound_tol)``. Code NONFINITE1
    (nothing solved, ``Vt_state`` untouched) when that dof is > 0 and A1 or b1 holds NaN or ±inf."""
    K = blocks1.shape[0] - 1
    m, n = N1.shape
    sc = np.empty(2 * K)
    dof = block_scales(meta1, scale1, sc)  # (as LevelStack's weighted fill)
    A1 = np.empty((m, n))
    b1 = np.empty(m)
    finite = scale_blocks(e1, N1, blocks1, sc, A1, b1)
    if dof > 0 and not finite:
        return np.zeros(A0.shape[1]), NONFINITE1, 0.0, 0.0, 0
    return strict_qp(A0, b0, d0, Vt_state, reorth, W1, n1, A1, b1, min(dof, n), lb, ub, damping, par[0], par[1], par[2],
                     par[3], par[4], par[5], par[6], par[7], par[8], bounds)
