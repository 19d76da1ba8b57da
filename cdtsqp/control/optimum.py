"""The QP's unconstrained optimum ``−H⁻¹g``, one function per route, and when it is the QP's solution.

A level's QP (cdtsqp/control/qp.py) is ``min ½ q̇ᵀH q̇ + gᵀq̇`` with ``H = AᵀA + D`` positive
definite, so its unconstrained optimum ``−H⁻¹g`` is its solution whenever it satisfies every
constraint: :func:`admissible` checks the box with the margin SHORTCUT_MARGIN and each general
row ``lower ≤ C q̇ ≤ upper`` (cdtsqp/limits/constraint.py) with SHORTCUT_MARGIN·‖C_i‖₁ (the
change of row i when q̇ moves by SHORTCUT_MARGIN per joint). Then the solver is skipped (the
"shortcut", QpConfig.shortcut). Which route computes the optimum depends on what H is:

- :func:`fused_optimum`: one soft level with D = λ²I (dls) or β²I + λ_SRI² v_min v_minᵀ, β > 0
  (sri). By the push-through identity −H⁻¹g is law (7) with the DLS / SRI inverse, computed on
  the level's warm SVD in one compiled call (``WarmSvd.apply``), on its intrinsic triplets
  (past them σ is a structural zero: the optimum has no component there in exact arithmetic).
- :func:`optimum_from_svd`: H is ``MᵀM + D`` of the level's own M, whose SVD is at hand (strict
  level 0; one soft level with damping none or sri with β = 0, where the regulariser
  ``ε₁I + ε₂WWᵀ`` of the QP acts): H is diagonal in M's right singular vectors, so the optimum
  is the filtered product of law (7) over every triplet with φ_i = σ_i/h_i.
- :func:`optimum_from_cholesky`: a merged soft stack (several levels: no SVD of the stack) with
  λ²I or β²I in D, so cond(H) ≤ ≈1e8: a Cholesky solve with one step of refinement. With ε₁
  alone (damping none) −H⁻¹g would be round-off: that case is left to the solver.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from cdtsqp.control.assembly import inside
from cdtsqp.control.inversions import Applied, Dls, Method, Sri, filtered_product, sri_damping
from cdtsqp.control.jacobi import WarmSvd
from cdtsqp.limits.constraint import StackedRows, rows_inside

EPS_REG = 1e-12  # isotropic regulariser where H is singular, relative to trace(AᵀA)/n  [1]
EPS_NULL = 1e-6  # regulariser on the level's own null directions W, relative to σ_1²  [1]
SHORTCUT_MARGIN = 1e-12  # distance to a constraint under which the unconstrained optimum is not trusted  [rad/s]
STRICT_SLACK = 1e-7  # widening of the rows lb − q̇ ≤ Z y ≤ ub − q̇ (clipped away at the end, cdtsqp/control/qp.py)  [rad/s]
BOUND_TOL = 1e-6  # largest box (or row) violation accepted, the box's clipped  [rad/s]


def admissible(x: np.ndarray, lb: np.ndarray, ub: np.ndarray, rows: StackedRows | None) -> bool:
    """True when the unconstrained optimum x is the QP's solution: inside the box by
    SHORTCUT_MARGIN and inside every general row by SHORTCUT_MARGIN·‖C_i‖₁ (False for NaN)."""
    if not inside(x, lb, ub, SHORTCUT_MARGIN):
        return False
    return rows is None or rows_inside(rows.C, x, rows.lower, rows.upper, rows.scale, SHORTCUT_MARGIN)


def fused_optimum(svd: WarmSvd, A: np.ndarray, dof: int, method: Dls | Sri, b: np.ndarray) -> Applied:
    """``−H⁻¹g`` of one soft level ``H = AᵀA + D``, ``g = −Aᵀb``, D the DLS / SRI damping with
    λ > 0 or β > 0: law (7) ``A⁺ b`` with ``A⁺`` = DLS / SRI, on the warm SVD of A (one compiled
    call), with σ_min and λ on v_min  [rad/s], [unit of A], [unit of A]."""
    return svd.apply(A, dof, method, b)


def optimum_from_svd(U: np.ndarray, s: np.ndarray, Vt: np.ndarray, b: np.ndarray, d: int,
                     method: Method | None) -> tuple[np.ndarray, float]:
    """``(−H⁻¹g, λ on v_min)`` for the level's own ``H = MᵀM + D`` (plus the QP's regulariser
    where H would be singular), ``g = −Mᵀb``, from M's SVD ``U diag(s) Vt`` without forming H.

    In the basis V, ``H = diag(h_i)``, ``h_i = σ_i² + floor + λ² [i = d] + ε₂ [i > d]`` and
    ``−g = V diag(σ) Uᵀ b``, so ``q̇ = Σ v_i (σ_i/h_i)(u_iᵀ b)`` over every triplet (the
    closed-form DLS / SRI law when all triplets are intrinsic); directions past min(m, n) have
    g = 0, so q̇ has no component there. D is that of ``method``: dls λ²I (floor λ², no extra
    λ); sri β²I + λ_SRI² v_d v_dᵀ; none 0. Where D leaves H singular (none, or sri with β = 0)
    the regulariser is that of ``QpController._damping``: floor ε₁ = EPS_REG·tr(H)/k with
    tr H = Σσ² + λ², and ε₂ = EPS_NULL·σ_1² on the directions past d.
    """
    k = Vt.shape[0]
    lam = eps2 = 0.0
    if isinstance(method, Dls):  # D = λ²I: λ on every direction, none extra on v_min
        floor, lam_out = method.lam * method.lam, method.lam
    else:
        floor = 0.0
        if isinstance(method, Sri):
            lam = sri_damping(float(s[d - 1]), method)
            floor = method.beta * method.beta
        if floor == 0.0:  # none, or sri with β = 0
            floor = EPS_REG * max((float(np.dot(s, s)) + lam * lam) / k, 1e-300)
            if d < k:
                eps2 = EPS_NULL * float(s[0]) ** 2
        lam_out = lam
    h = s * s
    h += floor
    if lam > 0:
        h[d - 1] += lam * lam
    if eps2 > 0 and d < s.shape[0]:
        h[d:] += eps2
    return filtered_product(U, s / h, Vt, b), lam_out


def optimum_from_cholesky(H: np.ndarray, g: np.ndarray) -> np.ndarray | None:
    """``−H⁻¹g`` by Cholesky with one step of iterative refinement (H up to cond 1e8 gives
    ≈1e-16·cond before the step, backward-stable after it); None if H is not positive definite.
    For a merged soft stack with λ²I or β²I in D (no SVD of the stack to use)."""
    c, info = lapack.dpotrf(H)
    if info != 0:
        return None
    x, info = lapack.dpotrs(c, g)
    if info != 0:
        return None
    x *= -1.0
    r = np.dot(H, x)
    r += g  # H x + g: the residual of H x = −g
    dx, info = lapack.dpotrs(c, r)
    x -= dx
    return x
