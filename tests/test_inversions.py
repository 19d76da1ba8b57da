"""SVD inversions against their textbook definitions, on tray-like random task matrices."""

from __future__ import annotations

import numpy as np
import pytest
from taskgen import orientation_block, tray_matrix

from cdtsqp.control.inversions import Dls, Pinv, Sri, Tsvd, invert, sri_damping
from cdtsqp.errors import InputError

N_CASES = 200


def cases(seed: int, n_cases: int = N_CASES, sigma_min_range=(None,)):
    """(N, dof) pairs: the 13-row tray level for n = 10 and 14, and single orientation blocks."""
    rng = np.random.default_rng(seed)
    for i in range(n_cases):
        kind = i % 4
        if kind == 0:
            yield tray_matrix(rng, 10), 10
        elif kind == 1:
            yield tray_matrix(rng, 14), 10
        elif kind == 2:
            yield tray_matrix(rng, 10, sigma_min=10 ** rng.uniform(-4, -1)), 10
        else:
            yield orientation_block(rng, 10), 3


def rel(a, b) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def test_pinv_is_moore_penrose_on_the_intrinsic_part():
    for N, dof in cases(1):
        inv = invert(N, dof, Pinv())
        ref = np.linalg.pinv(N, rcond=1e-10)  # drops the structural zeros (~1e-16)
        assert rel(inv.matrix(), ref) < 1e-9
        # Penrose conditions
        X = inv.matrix()
        assert np.allclose(N @ X @ N, N, atol=1e-10 * np.linalg.norm(N))
        assert np.allclose(X @ N @ X, X, atol=1e-8 * np.linalg.norm(X))


def test_sigma_min_is_the_intrinsic_singular_value_not_a_structural_zero():
    for N, dof in cases(2):
        s = np.linalg.svd(N, compute_uv=False)
        inv = invert(N, dof, Pinv())
        assert inv.sigma_min == pytest.approx(s[dof - 1], rel=1e-12)
        assert inv.sigma_min > 1e-6  # structural zeros are ~1e-16
        if N.shape[0] == 4:  # orientation block: σ_4 is the structural zero
            assert s[3] < 1e-12 * s[0]
        assert np.allclose(N @ inv.v_min, inv.sigma_min * inv.u_min, atol=1e-12)


def test_dls_matches_textbook_form_when_well_conditioned():
    lam = 1e-2  # large enough that Nᵀ(NNᵀ+λ²I)⁻¹ is itself accurate
    for N, dof in cases(3):
        inv = invert(N, dof, Dls(lam))
        m = N.shape[0]
        ref = N.T @ np.linalg.inv(N @ N.T + lam**2 * np.eye(m))
        assert rel(inv.matrix(), ref) < 1e-8
        assert inv.damping == lam


def test_sri_matches_textbook_form_and_eq11():
    rng = np.random.default_rng(4)
    for N, dof in cases(5):
        mu = float(10 ** rng.uniform(-3, -0.5))
        p = Sri(lambda_max=1e-1, mu=mu, beta=1e-2)
        inv = invert(N, dof, p)
        smin = inv.sigma_min
        lam = 0.0 if smin >= mu else (1 - (smin / mu) ** 2) * p.lambda_max
        assert inv.damping == pytest.approx(lam, abs=1e-15)
        u = inv.u_min
        m = N.shape[0]
        # the paper's formula without its stray trailing N_task
        ref = N.T @ np.linalg.inv(N @ N.T + lam**2 * np.outer(u, u) + p.beta**2 * np.eye(m))
        assert rel(inv.matrix(), ref) < 1e-8


def test_sri_damping_zero_outside_and_eq11_inside():
    p = Sri(lambda_max=1e-2, mu=1e-2, beta=1e-4)
    for smin in np.concatenate([np.geomspace(1e-8, 1, 200), [1e-2]]):
        lam = sri_damping(float(smin), p)
        if smin >= p.mu:
            assert lam == 0.0
        else:
            assert lam == pytest.approx((1 - (smin / p.mu) ** 2) * p.lambda_max)
            assert 0 < lam <= p.lambda_max
    # continuous at μ and maximal at σ_min = 0
    assert sri_damping(p.mu * (1 - 1e-9), p) < 1e-10
    assert sri_damping(0.0, p) == p.lambda_max


def test_sri_damps_only_the_min_direction():
    rng = np.random.default_rng(6)
    for _ in range(N_CASES):
        N = tray_matrix(rng, 10, sigma_min=1e-3)
        p = Sri(lambda_max=1e-2, mu=1e-2, beta=0.0)
        inv = invert(N, 10, p)
        s = inv.s[:10]
        assert inv.damping > 0
        # undamped on every other direction, damped on σ_min
        assert np.allclose(inv.gains[:-1], 1 / s[:-1], rtol=1e-12)
        assert inv.gains[-1] == pytest.approx(s[-1] / (s[-1] ** 2 + inv.damping**2))


def test_tsvd_drops_small_singular_values():
    rng = np.random.default_rng(7)
    for N, dof in cases(8):
        thr = float(10 ** rng.uniform(-3, -0.5))
        inv = invert(N, dof, Tsvd(thr))
        U, s, Vt = np.linalg.svd(N, full_matrices=False)
        keep = [i for i in range(dof) if s[i] >= thr]
        ref = sum((np.outer(Vt[i], U[:, i]) / s[i] for i in keep), np.zeros((N.shape[1], N.shape[0])))
        assert rel(inv.matrix(), ref) < 1e-10 or (not keep and np.allclose(inv.matrix(), 0))
        assert inv.U.shape[1] == len(keep)


def test_apply_equals_matrix_product_and_projector_is_orthogonal():
    rng = np.random.default_rng(9)
    for N, dof in cases(10):
        for method in (Pinv(), Tsvd(1e-2), Dls(1e-3), Sri(1e-2, 1e-2, 1e-4)):
            inv = invert(N, dof, method)
            b = rng.standard_normal(N.shape[0])
            assert rel(inv.apply(b), inv.matrix() @ b) < 1e-12
            P = inv.projector()
            assert np.allclose(P, P.T, atol=1e-14)
            assert np.allclose(P @ P, P, atol=1e-12)
            if not isinstance(method, Tsvd):  # null space of the intrinsic part of N
                assert np.linalg.norm(N @ P) < 1e-12 * np.linalg.norm(N)
                assert P.shape[0] - np.trace(P) == pytest.approx(min(dof, N.shape[0]), abs=1e-9)


@pytest.mark.parametrize(
    "make",
    [lambda: Tsvd(0.0), lambda: Dls(0.0), lambda: Dls(-1.0), lambda: Dls(float("nan")),
     lambda: Sri(0.0, 1e-2), lambda: Sri(1e-2, 0.0), lambda: Sri(1e-2, 1e-2, -1e-4), lambda: Pinv(1.5)],
)
def test_parameters_are_validated(make):
    with pytest.raises(InputError):
        make()


def test_dof_must_be_positive():
    with pytest.raises(InputError):
        invert(np.eye(3), 0, Pinv())
