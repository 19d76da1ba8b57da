"""The damping D of a QP level, and the regulariser where H would be singular, added to H in place.

D is λ²I (dls) or λ_SRI² v_min v_minᵀ + β²I (sri, λ_SRI by eq. (11) from the level's σ_min);
with damping none, or sri with β = 0, a redundant level's H is singular and the regulariser
``ε₁ I + ε₂ W Wᵀ`` is added instead (cdtsqp/control/qp.py, docs/design.md §5.3). Where H is the
level's own ``MᵀM + D`` its spectrum is known from M's SVD, so :func:`cond_bound` bounds cond(H)
(daqp may then skip its refinement step, cdtsqp/control/solvers.py).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from cdtsqp.control.inversions import Dls, Method, Sri, sri_damping
from cdtsqp.control.optimum import EPS_NULL, EPS_REG

NO_REG = (0.0, 0.0, None)  # (ε₁, ε₂, W): no regulariser


class LevelWork(NamedTuple):
    """Per-level buffers kept across ticks."""

    H: np.ndarray  # (k, k) the level's Hessian
    diag: np.ndarray  # a view on H's diagonal
    vv: np.ndarray  # (k, k) scratch for λ_SRI² v vᵀ


def cond_bound(s: np.ndarray, d: int, k: int, floor: float, lam2: float) -> float:
    """Upper bound of cond(H) for ``H = MᵀM + D``, M with k columns, singular values s (descending,
    σ_i = 0 past len(s)), intrinsic index d, D = floor·I + lam2·v_d v_dᵀ (dls: λ², 0; sri: β², λ_SRI²).
    In the basis of M's right singular vectors H is diagonal, ``σ_i² + floor + lam2 [i = d]``."""
    last = float(s[k - 1]) if s.shape[0] >= k else 0.0  # σ_k
    low = last * last + floor
    if d == k and lam2 > 0:  # σ_k is the damped one: σ_{k−1}² + floor may be lower
        low = low + lam2 if k == 1 else min(low + lam2, float(s[k - 2]) ** 2 + floor)
    return (float(s[0]) ** 2 + floor + lam2) / low


def level_work(k: int) -> LevelWork:
    """Buffers for a level with k unknowns."""
    H = np.empty((k, k))
    return LevelWork(H, H.reshape(-1)[:: k + 1], np.empty((k, k)))


def add_damping(method: Method | None, s: np.ndarray, Vt: np.ndarray | None, d: int, w: LevelWork,
                null_reg: bool = True) -> tuple[float, float, tuple, float]:
    """Add D of ``method`` (and the regulariser where H would be singular) to H = w.H in place,
    from the level's singular values s, right singular vectors Vt and intrinsic index d.

    Returns (σ_min, λ on v_min, reg, cond) with reg = (ε₁, ε₂, W) of the regulariser
    ``ε₁ I + ε₂ W Wᵀ`` added (ε₁ = 0 if none), W = the level's directions past its rank, and
    cond an upper bound of cond(H) when H is MᵀM + D of the level's own M (inf otherwise).
    """
    H, diag = w.H, w.diag
    k = H.shape[0]
    sigma_min = float(s[d - 1]) if d > 0 else 0.0
    m = method
    if isinstance(m, Dls):
        lam2 = m.lam * m.lam
        diag += lam2
        return sigma_min, m.lam, NO_REG, cond_bound(s, d, k, lam2, 0.0)
    lam = 0.0
    if isinstance(m, Sri):
        lam = sri_damping(sigma_min, m)
        if lam > 0:  # H += λ_SRI² v vᵀ, through a preallocated k×k buffer
            v, vv = Vt[d - 1], w.vv
            np.multiply.outer(v, v, out=vv)
            vv *= lam * lam
            H += vv
        if m.beta > 0:
            beta2 = m.beta * m.beta
            diag += beta2
            return sigma_min, lam, NO_REG, cond_bound(s, d, k, beta2, lam * lam)
    # none (or sri with β = 0): H is singular on a redundant level
    eps1 = EPS_REG * max(float(diag.sum()) / k, 1e-300)
    diag += eps1
    if Vt is None or d >= k or not null_reg:
        return sigma_min, lam, (eps1, 0.0, None), math.inf
    W = Vt[d:].T
    eps2 = EPS_NULL * float(s[0]) ** 2
    H += eps2 * (W @ W.T)
    return sigma_min, lam, (eps1, eps2, W), math.inf
