"""Inverses of a task matrix N, always through its SVD (paper §III-C, docs/design.md §4, §5.1).

Every method is a filter on the singular triplets of ``N = Σ σ_i u_i v_iᵀ``:

    N⁺ b = Σ_i φ_i v_i (u_iᵀ b),   φ_i = σ_i / (σ_i² + λ_i²)

never the written ``Nᵀ(NNᵀ + …)⁻¹``: with 13 rows of rank 10, ``NNᵀ`` has near-zero eigenvalues
and that form loses about six digits (docs/design.md §5.1).

Only the first ``dof`` triplets are *intrinsic* (``dof`` = sum of the primitives' DOF, capped by
min(m, n)); the ones past ``dof`` are structural zeros of unit (dual) quaternion constraints.
They are dropped by every method (for pinv/tsvd dividing by them would explode; for DLS/SRI they
would add noise of order σ_struct/λ² ≈ 1e-8) and never count as σ_min (docs/design.md §4).

The null-space projector returned with every inversion is the *orthogonal* projector
``P = V_null V_nullᵀ`` onto the complement of the directions the inverse acts on
(pinv: the numerical rank; tsvd: the kept triplets; DLS/SRI: the undamped pinv's rank), i.e.
``P = I − N⁺N`` for pinv/tsvd exactly and for DLS/SRI with the limit λ → 0. The damped
``I − N⁺N`` is not a projector: it leaks ``λ²/(σ²+λ²)`` of every task direction into the null
space, and ``(N_s P)⁺`` in law (8) then amplifies that leak back by ``(σ²+λ²)/λ²``, so the
secondary task overrides the main one (see closed_form.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Union

import numpy as np
from scipy.linalg import lapack

from cdtsqp.errors import InputError, NumericalError
from cdtsqp.jit import njit

# Relative rank tolerance of the Moore–Penrose inverse: σ_i ≤ RCOND·σ_1 counts as zero  # [1]
RCOND = 1e-12


def _check(cls: str, field: str, value: float, ok: bool, expected: str) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and ok):
        raise InputError(f"{cls} parameters", field, expected, repr(value))


@dataclass(frozen=True)
class Pinv:
    """Moore–Penrose pseudo-inverse: φ_i = 1/σ_i on the intrinsic triplets above rcond·σ_1."""

    rcond: float = RCOND  # relative rank tolerance [1]

    def __post_init__(self) -> None:
        _check("pinv", "rcond", self.rcond, 0 <= self.rcond < 1, "0 ≤ rcond < 1")


@dataclass(frozen=True)
class Tsvd:
    """Truncated SVD: triplets with σ_i < threshold are dropped, the others inverted."""

    threshold: float  # [unit of N]

    def __post_init__(self) -> None:
        _check("tsvd", "threshold", self.threshold, self.threshold > 0, "threshold > 0")


@dataclass(frozen=True)
class Dls:
    """Damped least squares: λ_i = λ on every intrinsic direction."""

    lam: float  # λ_DLS  [unit of N]

    def __post_init__(self) -> None:
        _check("dls", "lambda", self.lam, self.lam > 0, "λ > 0")


@dataclass(frozen=True)
class Sri:
    """Singularity-robust inverse, eq. (11): adaptive λ_SRI on the σ_min direction, β on all.

    λ_SRI = 0 if σ_min ≥ μ, else (1 − (σ_min/μ)²) λ_Max; λ_i² = β² + λ_SRI² [i = min].
    The paper prints ``N_taskᵀ(N_task N_taskᵀ + λ_SRI² u_min u_minᵀ + β²I)⁻¹ N_task``: the
    trailing ``N_task`` is stray (it would make an n×n operator, not an inverse); the inverse is
    the same expression without it, which is what the SVD filter above computes.
    """

    lambda_max: float  # λ_Max  [unit of N]
    mu: float  # μ, width of the singular region  [unit of N]
    beta: float = 0.0  # β, constant damping on all directions  [unit of N]

    def __post_init__(self) -> None:
        _check("sri", "lambda_max", self.lambda_max, self.lambda_max > 0, "λ_Max > 0")
        _check("sri", "mu", self.mu, self.mu > 0, "μ > 0")
        _check("sri", "beta", self.beta, self.beta >= 0, "β ≥ 0")


Method = Union[Pinv, Tsvd, Dls, Sri]


class Svd(NamedTuple):
    """``N = U diag(s) Vt[:k]`` with k = min(m, n); Vt is always the full n×n basis."""

    U: np.ndarray  # (m, k)
    s: np.ndarray  # (k,) descending
    Vt: np.ndarray  # (n, n)


def svd(N: np.ndarray) -> Svd:
    """SVD of N through LAPACK dgesvd (numpy's gufunc adds its own overhead)."""
    m, n = N.shape
    full = m < n  # the null-space basis needs all n right singular vectors
    U, s, Vt, info = lapack.dgesvd(N, compute_uv=1, full_matrices=int(full))
    if info != 0:  # not converged (or non-finite input): numpy's driver, then give up
        try:
            U, s, Vt = np.linalg.svd(N, full_matrices=full)
        except np.linalg.LinAlgError as exc:
            raise NumericalError(-1, f"SVD of a {m}×{n} task matrix failed: {exc}") from exc
    return Svd(U, s, Vt)  # U is (m, min(m, n)) either way: full only when m < n


def singular_values(N: np.ndarray) -> np.ndarray:
    """Singular values of N, descending (LAPACK dgesvd without vectors: about half of ``svd``)."""
    _, s, _, info = lapack.dgesvd(N, compute_uv=0)
    if info != 0:
        try:
            s = np.linalg.svd(N, compute_uv=False)
        except np.linalg.LinAlgError as exc:
            raise NumericalError(-1, f"SVD of a {N.shape[0]}×{N.shape[1]} task matrix failed: {exc}") from exc
    return s


@njit(cache=True, nogil=True)
def sri_lambda(sigma_min: float, lambda_max: float, mu: float) -> float:
    """λ_SRI of eq. (11): 0 outside the singular region σ_min ≥ μ, else (1 − (σ_min/μ)²) λ_Max  [unit of N]."""
    if sigma_min >= mu:
        return 0.0
    return (1.0 - (sigma_min / mu) ** 2) * lambda_max


def sri_damping(sigma_min: float, params: Sri) -> float:
    """λ_SRI of eq. (11) for ``params``  [unit of N]."""
    return sri_lambda(float(sigma_min), params.lambda_max, params.mu)


class Inversion(NamedTuple):
    """One inversion of N: ``N⁺ = Vt[:r]ᵀ diag(gains) U[:, :r]ᵀ`` plus what the laws need."""

    U: np.ndarray  # (m, r) left singular vectors acted on
    gains: np.ndarray  # (r,) φ_i = σ_i/(σ_i² + λ_i²)  [1/unit of N]
    Vt: np.ndarray  # (r, n) right singular vectors acted on
    s: np.ndarray  # all singular values of N, descending  [unit of N]
    sigma_min: float  # intrinsic σ_min = σ_dof  [unit of N]
    damping: float  # λ on the v_min direction: λ_DLS, λ_SRI (without β), 0  [unit of N]
    v_min: np.ndarray  # (n,) right singular vector of σ_min
    u_min: np.ndarray  # (m,) left singular vector of σ_min
    V_null: np.ndarray  # (n, n − r_P) orthonormal basis of the projector's range, P = V_null V_nullᵀ

    def apply(self, b: np.ndarray) -> np.ndarray:
        """``N⁺ b`` in O((m+n) r) without forming N⁺ (:func:`filtered_product`)."""
        return filtered_product(self.U, self.gains, self.Vt, _f64(b))

    def matrix(self) -> np.ndarray:
        """``N⁺`` (n, m), for tests and reports (the laws use ``apply``)."""
        return (self.Vt.T * self.gains) @ self.U.T

    def projector(self) -> np.ndarray:
        """``P`` (n, n): orthogonal projector onto the null space the inverse leaves free."""
        return self.V_null @ self.V_null.T


def intrinsic_index(dof: int, m: int, n: int) -> int:
    """Number of intrinsic singular values: dof capped by min(m, n) (1-based index of σ_min)."""
    if type(dof) is int and dof >= 1:  # the per-tick case, first
        return min(dof, m, n)
    if int(dof) != dof or dof < 1:
        raise InputError("task terms", "dof", "an integer ≥ 1", repr(dof))
    return min(int(dof), m, n)


# The methods as numbers, for the compiled filter: (kind, p0, p1, p2)
PINV, TSVD, DLS, SRI = 0, 1, 2, 3


def method_code(method: Method) -> tuple[int, float, float, float]:
    """``(kind, p0, p1, p2)`` of ``method``: pinv (rcond), tsvd (threshold), DLS (λ), SRI (λ_Max, μ, β)."""
    if isinstance(method, Sri):
        return SRI, method.lambda_max, method.mu, method.beta
    if isinstance(method, Dls):
        return DLS, method.lam, 0.0, 0.0
    if isinstance(method, Pinv):
        return PINV, method.rcond, 0.0, 0.0
    if isinstance(method, Tsvd):
        return TSVD, method.threshold, 0.0, 0.0
    raise TypeError(f"unknown inversion method {method!r}")  # pragma: no cover - typed union


@njit(cache=True, nogil=True)
def filter_code(s: np.ndarray, d: int, kind: int, p0: float, p1: float, p2: float):
    """:func:`filter_gains` for a method given by :func:`method_code` (compiled)."""
    sd = s[:d]
    if kind == DLS:
        return sd / (sd * sd + p0 * p0), d, p0
    if kind == SRI:  # λ_SRI of eq. (11) on σ_min = σ_d; λ_min² = β² + λ_SRI², β² elsewhere
        s_min = s[d - 1]
        lam = sri_lambda(s_min, p0, p1)
        den = sd * sd + p2 * p2
        den[d - 1] = s_min * s_min + (p2 * p2 + lam * lam)
        gains = np.zeros(d)
        for i in range(d):  # (σ = 0 with β = 0 outside the singular region cannot happen; guard anyway)
            if den[i] > 0.0:
                gains[i] = sd[i] / den[i]
        return gains, d, lam
    r = 0
    if kind == PINV:
        if s[0] > 0.0:
            for i in range(d):
                r += sd[i] > p0 * s[0]
    else:  # TSVD: descending, so the kept ones are a prefix
        for i in range(d):
            r += sd[i] >= p0 and sd[i] > 0.0  # (a threshold of 0 must not invert σ = 0)
    return 1.0 / sd[:r], r, 0.0


def filter_gains(s: np.ndarray, d: int, method: Method) -> tuple[np.ndarray, int, float]:
    """The filter factors of ``method`` on the intrinsic singular values ``s[:d]``.

    Returns ``(gains, r, damping)``: φ_1..φ_r (the triplets the inverse acts on, a prefix),
    r, and λ on the v_min direction (λ_DLS, λ_SRI without β, 0)  [1/unit of N], [1], [unit of N].
    """
    return filter_code(np.ascontiguousarray(s, dtype=np.float64), d, *method_code(method))


@njit(cache=True, nogil=True)
def filtered_product(U: np.ndarray, gains: np.ndarray, Vt: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``Σ_{i<r} v_i φ_i (u_iᵀ b)`` with r = len(gains): ``N⁺ b`` for ``N⁺ = V diag(φ) Uᵀ`` (compiled).

    U (m, ≥ r) and Vt (≥ r, n) are the singular vectors, ``gains`` the filter factors φ of the
    first r triplets. The one product behind law (7) (:func:`law7`), ``Inversion.apply`` and the
    QP's unconstrained optimum on an SVD (cdtsqp/control/optimum.py, there φ_i = σ_i/h_i).
    """
    n = Vt.shape[1]
    x = np.zeros(n)
    for i in range(gains.shape[0]):
        c = 0.0
        for k in range(U.shape[0]):
            c += U[k, i] * b[k]
        c *= gains[i]
        for k in range(n):
            x[k] += c * Vt[i, k]
    return x


@njit(cache=True, nogil=True)
def law7(U: np.ndarray, s: np.ndarray, Vt: np.ndarray, d: int, kind: int, p0: float, p1: float, p2: float,
         b: np.ndarray):
    """Law (7), ``q̇ = N⁺ K e``, on the SVD ``N = U diag(s) Vt`` with N⁺ by the method
    ``(kind, p0, p1, p2)`` (:func:`method_code`) on the d intrinsic triplets (compiled).

    Returns ``(N⁺ b, σ_min, damping)`` [rad/s for b = K e], [unit of N], [unit of N]. The only
    implementation of law (7): :func:`apply_inverse` calls it on LAPACK's SVD, and
    :meth:`cdtsqp.control.jacobi.WarmSvd.apply` inside the same compiled call as the warm SVD.
    """
    gains, r, damping = filter_code(s, d, kind, p0, p1, p2)
    return filtered_product(U, gains, Vt, b), s[d - 1], damping


def _f64(b: np.ndarray) -> np.ndarray:
    """b as float64 (one compiled signature for the kernels; no copy when it already is)."""
    return b if b.dtype.type is np.float64 else b.astype(np.float64)


class Applied(NamedTuple):
    """``N⁺ b`` and what a Command reports of the inversion that made it."""

    x: np.ndarray  # (n,) N⁺ b  [rad/s for b = K e]
    sigma_min: float  # intrinsic σ_min = σ_dof  [unit of N]
    damping: float  # λ on the v_min direction  [unit of N]


def apply_inverse(N: np.ndarray, dof: int, method: Method, b: np.ndarray, factors: Svd | None = None) -> Applied:
    """``N⁺ b`` for the (m, n) task matrix N of intrinsic rank ``dof``: :func:`law7` (the same as
    ``invert(N, dof, method).apply(b)`` without building the Inversion).

    ``factors`` reuses an SVD already computed for N (e.g. by :class:`cdtsqp.control.jacobi.WarmSvd`).
    """
    m, n = N.shape
    d = intrinsic_index(dof, m, n)
    U, s, Vt = factors if factors is not None else svd(N)
    x, sigma_min, damping = law7(U, s, Vt, d, *method_code(method), _f64(b))
    return Applied(x, float(sigma_min), float(damping))


def invert(N: np.ndarray, dof: int, method: Method, factors: Svd | None = None) -> Inversion:
    """Invert the (m, n) task matrix N of intrinsic rank ``dof`` with ``method``.

    ``factors`` reuses an SVD already computed for N (one SVD per level and tick).
    """
    m, n = N.shape
    d = intrinsic_index(dof, m, n)
    U, s, Vt = factors if factors is not None else svd(N)
    gains, r, damping = filter_gains(s, d, method)
    if isinstance(method, (Pinv, Tsvd)):
        r_p = r  # the projector leaves free exactly what the inverse does not act on
    else:  # numerical rank of the undamped intrinsic part: the projector of DLS/SRI
        r_p = int(np.count_nonzero(s[:d] > RCOND * s[0])) if s[0] > 0 else 0
    return Inversion(
        U=U[:, :r],
        gains=gains,
        Vt=Vt[:r],
        s=s,
        sigma_min=float(s[d - 1]),
        damping=float(damping),
        v_min=Vt[d - 1],
        u_min=U[:, d - 1],
        V_null=Vt[r_p:].T,
    )
