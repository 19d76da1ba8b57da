"""WarmSvd (one-sided Jacobi, warm-started) against LAPACK's SVD: cold, along real trajectories,
and its fallbacks."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from taskgen import tray_matrix

from cdtsqp.control.inversions import Dls, Pinv, Sri, Tsvd, apply_inverse, svd
from cdtsqp.control.jacobi import WarmSvd
from cdtsqp.errors import NumericalError
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.run.runner import run
from cdtsqp.scenario.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def check_factors(N: np.ndarray, f, ref, tol: float = 1e-13) -> None:
    U, s, Vt = f
    k = s.size
    assert U.shape == ref.U.shape and s.shape == ref.s.shape and Vt.shape == ref.Vt.shape
    assert np.all(np.diff(s) <= 0)  # descending
    assert np.abs(s - ref.s).max() <= tol * ref.s[0]
    assert np.abs(U.T @ U - np.eye(k)).max() < 1e-12
    assert np.abs(Vt @ Vt.T - np.eye(Vt.shape[0])).max() < 1e-12
    assert np.abs((U * s) @ Vt[:k] - N).max() <= tol * ref.s[0]


def test_cold_start_equals_lapack_on_random_task_matrices():
    rng = np.random.default_rng(5)
    for i in range(200):
        if i % 3 == 2:  # a plain tall matrix
            N = rng.standard_normal((int(rng.integers(7, 20)), 7))
        else:  # the 13-row tray level, n = 10 (full rank) or 12 (two zero singular values)
            N = tray_matrix(rng, (10, 12)[i % 3], sigma_min=10 ** rng.uniform(-5, -1) if i % 2 else None)
        w = WarmSvd()
        check_factors(N, w(N), svd(N))
        assert w.fallbacks == 0


def test_warm_start_along_a_real_run_stays_exact():
    """The NAO tray run (fig. 2 of the paper): 2000 ticks, each SVD seeded by the previous one."""

    sc = load_scenario(ROOT / "tasks/paper/fig2_dls_vs_sri.yaml")
    log = run(sc, "cf-dls").log
    step = sc.control_step("cf-dls")
    w = WarmSvd()
    for theta in log.q[::2]:
        c = step.tracker.update(arm_poses(sc.robot, theta))
        N = np.vstack([t.N for t in step.problem(c, theta)[0].levels[0]])
        check_factors(N, w(N), svd(N), tol=1e-14)
    assert w.fallbacks == 0 and w.calls == len(log.q[::2])


def test_a_jump_between_unrelated_matrices_still_converges():
    rng = np.random.default_rng(6)
    w = WarmSvd()
    for _ in range(50):  # each seed is useless for the next matrix: the sweeps start over
        N = tray_matrix(rng, 10)
        check_factors(N, w(N), svd(N))
    assert w.fallbacks == 0


@pytest.mark.parametrize("case", ["wide", "nan", "zero column", "not converged"])
def test_falls_back_to_lapack(case):
    rng = np.random.default_rng(7)
    N = tray_matrix(rng, 10)
    w = WarmSvd(max_sweeps=1) if case == "not converged" else WarmSvd()
    if case == "wide":
        N = N[:4]
    elif case == "nan":
        N = N.copy()
        N[3, 4] = np.nan
    elif case == "zero column":
        N = N.copy()
        N[:, 2] = 0.0
    if case == "nan":  # LAPACK is asked, and says it (as svd() always did)
        with pytest.raises(NumericalError, match="SVD"):
            w(N)
        M = tray_matrix(rng, 10)
        check_factors(M, w(M), svd(M))  # and the next finite matrix is fine
        return
    f = w(N)
    ref = svd(N)
    assert np.allclose(f.s, ref.s, rtol=0, atol=1e-13)
    assert np.abs((f.U * f.s) @ f.Vt[: f.s.size] - N).max() < 1e-13
    if case != "wide":
        assert w.fallbacks == 1


def test_reset_forgets_the_seed():
    rng = np.random.default_rng(8)
    N = tray_matrix(rng, 10)
    a = WarmSvd()
    a(tray_matrix(rng, 10))
    a.reset()
    assert np.array_equal(a(N).s, WarmSvd()(N).s)  # after reset: the same as a fresh one


@pytest.mark.parametrize("method", [Pinv(), Tsvd(3e-2), Dls(1e-3), Sri(1e-2, 1e-2, 1e-4), Sri(1e-2, 1e-2, 0.0)])
def test_apply_is_apply_inverse(method):
    """Law (7) in one compiled call equals the LAPACK path, tall and wide, near singularities too."""
    rng = np.random.default_rng(9)
    w = WarmSvd()
    for i in range(100):
        n = 10 if i % 4 else 14  # 13×14: wide, LAPACK path
        N = tray_matrix(rng, n, sigma_min=10 ** rng.uniform(-5, -1) if i % 3 == 0 else None)
        b = rng.standard_normal(N.shape[0])
        ref = apply_inverse(N, 10, method, b)
        out = w.apply(N, 10, method, b)
        assert np.linalg.norm(out.x - ref.x) <= 1e-9 * max(np.linalg.norm(ref.x), 1.0)
        assert math.isclose(out.sigma_min, ref.sigma_min, rel_tol=1e-9, abs_tol=1e-14)
        assert math.isclose(out.damping, ref.damping, rel_tol=1e-9, abs_tol=1e-14)
    assert w.fallbacks == 0
