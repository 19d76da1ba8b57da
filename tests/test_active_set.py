"""The compiled active set (cdtsqp/control/active_set.py) on random QPs against daqp and quadprog.

``min ½ zᵀ diag(h) z − cᵀz`` s.t. ``lo ≤ G z ≤ hi``: h over ten decades (a strict level's
damped and regularised directions), rows with one side infinite and rows held equal (lo = hi,
a frozen joint), a feasible start. The answer must be feasible, satisfy the KKT conditions
(checked directly, not only against the solvers) and equal both solvers' answer.
"""

from __future__ import annotations

import numpy as np
import pytest

from cdtsqp.control.active_set import active_set_qp
from cdtsqp.control.solvers import DaqpSolver, QuadprogSolver

CASES = 300


def _problem(rng: np.random.Generator):
    k = int(rng.integers(1, 15))
    m = int(rng.integers(k, 22))
    h = 10.0 ** rng.uniform(-8, 2, k)
    c = rng.standard_normal(k) * 10.0 ** rng.uniform(-3, 1)
    G = rng.standard_normal((m, k))
    G /= np.linalg.norm(G, axis=1, keepdims=True)
    z0 = rng.standard_normal(k) * 0.1
    Gz = G @ z0
    lo = Gz - rng.uniform(0.0, 0.5, m)
    hi = Gz + rng.uniform(0.0, 0.5, m)
    lo[rng.uniform(size=m) < 0.2] = -np.inf
    hi[rng.uniform(size=m) < 0.2] = np.inf
    if m > 2 and rng.uniform() < 0.3:  # one row held equal (the start lies on it)
        j = int(rng.integers(m))
        lo[j] = hi[j] = Gz[j]
    return h, c, G, lo, hi, z0


def _kkt_residual(h, c, G, lo, hi, z) -> float:
    """Largest violation of stationarity with sign-correct multipliers, by least squares on the
    rows at their bounds (relative to max|c|, max|h z|)."""
    Gz = G @ z
    tol = 1e-9 * (1.0 + np.abs(Gz).max())
    at_lo, at_hi = np.abs(Gz - lo) <= tol, np.abs(Gz - hi) <= tol
    active = at_lo | at_hi
    grad = h * z - c  # = G_Aᵀ μ at the optimum, μ ≥ 0 at lo, ≤ 0 at hi
    scale = max(np.abs(c).max(), np.abs(h * z).max(), 1e-300)
    if not active.any():
        return float(np.abs(grad).max() / scale)
    mu, *_ = np.linalg.lstsq(G[active].T, grad, rcond=None)
    wrong = np.where(at_lo[active] & ~at_hi[active], np.minimum(mu, 0.0), 0.0) \
        + np.where(at_hi[active] & ~at_lo[active], np.maximum(mu, 0.0), 0.0)
    station = np.abs(G[active].T @ mu - grad).max()
    return float(max(station, np.abs(wrong).max() * np.abs(G).max()) / scale)


def test_random_qps_against_daqp_and_quadprog():
    rng = np.random.default_rng(0)
    solvers = [DaqpSolver(), QuadprogSolver()]
    iterations = []
    for _ in range(CASES):
        h, c, G, lo, hi, z0 = _problem(rng)
        z, ok, it = active_set_qp(h, c, G, lo, hi, z0, np.zeros(G.shape[0], dtype=np.int64))
        assert ok
        iterations.append(it)
        Gz = G @ z
        assert (Gz >= lo - 1e-9).all() and (Gz <= hi + 1e-9).all()
        assert _kkt_residual(h, c, G, lo, hi, z) <= 1e-7
        for solver in solvers:
            solver.reset()
            res = solver.solve(np.diag(h), -c, None, None, G, lo, hi)
            assert res.ok
            scale = max(1.0, float(np.abs(res.x).max()))
            assert np.abs(z - res.x).max() <= 1e-6 * scale, solver.name
    assert max(iterations) > 3  # (problems with several rows active were among them)


def test_start_on_the_bounds_is_the_same_answer():
    """A first working set (rows the start lies on, as level 0 passes its clipped joints) only
    changes the path, not the answer."""
    rng = np.random.default_rng(1)
    for _ in range(100):
        k = int(rng.integers(2, 15))
        h = 10.0 ** rng.uniform(-6, 2, k)
        c = rng.standard_normal(k)
        G = np.eye(k)
        lo, hi = -rng.uniform(0.01, 0.2, k), rng.uniform(0.01, 0.2, k)
        x = c / h
        start = np.where(x < lo, -1, np.where(x > hi, 1, 0)).astype(np.int64)
        z0 = np.clip(x, lo, hi)
        a, ok_a, _ = active_set_qp(h, c, G, lo, hi, z0, start)
        b, ok_b, _ = active_set_qp(h, c, G, lo, hi, np.zeros(k), np.zeros(k, dtype=np.int64))
        assert ok_a and ok_b
        # diagonal H and box rows: the answer is the clipped optimum
        np.testing.assert_allclose(a, z0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b, z0, rtol=0, atol=1e-12)


def test_gives_up_on_dependent_rows_rather_than_guess():
    """The same row twice in the first working set: dependent rows, a singular Schur complement.
    ok is False (the caller then runs the solvers), never a wrong answer."""
    h, c = np.ones(2), np.array([1.0, 0.0])
    G = np.array([[1.0, 0.0], [1.0, 0.0]])
    z0 = np.zeros(2)
    start = np.array([-1, -1], dtype=np.int64)
    _, ok, _ = active_set_qp(h, c, G, np.array([0.0, 0.0]), np.array([0.0, 0.0]), z0, start)
    assert not ok


@pytest.mark.parametrize("k", [1, 6, 14])
def test_unconstrained_optimum_when_nothing_blocks(k):
    h, c = np.linspace(1.0, 2.0, k), np.linspace(-1.0, 1.0, k)
    G = np.eye(k)
    z, ok, it = active_set_qp(h, c, G, np.full(k, -np.inf), np.full(k, np.inf), np.zeros(k),
                              np.zeros(k, dtype=np.int64))
    assert ok and it == 1
    np.testing.assert_allclose(z, c / h, rtol=1e-15)
