"""Null-space steps of the closed form: law (8) with a fixed secondary DLS, and gradient projection."""

from __future__ import annotations

import numpy as np
import pytest

from cdtsqp.control.base import ControlProblem
from cdtsqp.control.closed_form import ClosedFormController, gradient_step, null_space_leverage
from cdtsqp.control.config import ClosedFormConfig
from cdtsqp.control.inversions import Dls, apply_inverse, invert, svd
from cdtsqp.tasks.terms import TaskTerms

RNG = np.random.default_rng(13)


def _problem(n: int = 10, m: int = 9, rank: int = 9):
    N = RNG.standard_normal((m, n))
    e = RNG.standard_normal(m) * 0.1
    d = RNG.standard_normal(n)  # Θ − Θ̄ [rad]
    main = TaskTerms("main", e, N, 0.4, 1.0, rank)
    jl = TaskTerms("joint_limits", np.array([-0.5 * d @ d]), d[None, :], 0.2, 1.0, 1)
    return ControlProblem([[main], [jl]], None, None), N, e, d


@pytest.mark.parametrize("inversion", ["pinv", "tsvd", "dls", "sri"])
def test_gradient_projection_is_liegeois(inversion):
    """z = −k ∇s with ∇s = Θ − Θ̄, projected on the main task's null space: N P z = 0."""
    for _ in range(50):
        pb, N, e, d = _problem()
        cfg = ClosedFormConfig(inversion=inversion, null_space="gradient", threshold=1e-6)
        q = ClosedFormController("c", cfg).compute(pb).qdot
        inv = invert(N, 9, cfg.method(), svd(N))
        P = inv.V_null @ inv.V_null.T
        expected = inv.apply(0.4 * e) + P @ (-0.2 * d)
        assert np.allclose(q, expected, atol=1e-12)
        assert np.allclose(N @ (q - inv.apply(0.4 * e)), 0.0, atol=1e-10)  # the main task is not disturbed


def test_fixed_secondary_inverse_is_the_same_for_every_main_inversion():
    """secondary_inversion: dls makes (N_s P)⁺ independent of the main inversion (λ = secondary_lambda)."""
    for _ in range(50):
        pb, N, e, d = _problem()
        steps = []
        for inversion in ("pinv", "dls", "sri"):
            cfg = ClosedFormConfig(inversion=inversion, secondary_inversion="dls", secondary_lambda=0.05)
            c = ClosedFormController("c", cfg)
            q = c.compute(pb).qdot
            inv = invert(N, 9, cfg.method(), svd(N))
            q1 = inv.apply(0.4 * e)
            r = np.array([0.2 * -0.5 * d @ d]) - d[None, :] @ q1
            B = d[None, :] @ inv.V_null
            z = apply_inverse(B, 1, Dls(0.05), r).x
            assert np.allclose(q, q1 + inv.V_null @ z, atol=1e-12)
            b = float(np.linalg.norm(B))
            assert np.allclose(z, B[0] * r[0] / (b * b + 0.05 ** 2), atol=1e-12)  # DLS of a 1-row matrix
        # with no main-task error the residual is K_s e_s for all: the same step whatever the main inversion
        main = pb.levels[0][0]
        still = ControlProblem([[main._replace(e=np.zeros_like(main.e))], pb.levels[1]], None, None)
        for inversion in ("pinv", "dls", "sri"):
            cfg = ClosedFormConfig(inversion=inversion, secondary_inversion="dls", secondary_lambda=0.05)
            steps.append(ClosedFormController("c", cfg).compute(still).qdot)
        assert np.allclose(steps[0], steps[1], atol=1e-12) and np.allclose(steps[0], steps[2], atol=1e-12)
        own = ClosedFormController("c", ClosedFormConfig(inversion="pinv")).compute(still).qdot
        assert not np.allclose(own, steps[0], atol=1e-9)  # the option changes something


def test_leverage_is_zero_for_a_symmetric_gradient_and_antisymmetric_null_vector():
    n = np.r_[np.ones(5), -np.ones(5)] / np.sqrt(10)  # antisymmetric free direction
    g = np.r_[np.arange(1.0, 6.0), np.arange(1.0, 6.0)]  # symmetric gradient
    assert null_space_leverage(n[:, None], g) == pytest.approx(0.0, abs=1e-15)
    assert null_space_leverage(g[:, None] / np.linalg.norm(g), g) == pytest.approx(1.0)
    V = np.zeros((10, 1))
    assert gradient_step(V[:, :0], g[None, :], np.array([-1.0]), 0.2).shape == (10,)


def test_config_rejects_unknown_modes():
    with pytest.raises(ValueError):
        ClosedFormConfig(null_space="nope")
    with pytest.raises(ValueError):
        ClosedFormConfig(secondary_lambda=0.0)


@pytest.mark.parametrize("inversion", ["pinv", "dls", "sri"])
def test_posture_to_the_centres_is_gradient_projection_for_every_law(inversion):
    """A priority-2 posture task to Θ̄ (N = I, e = Θ̄ − Θ) gives P(−k∇s) under law (8) and the strict QP."""
    from cdtsqp.control.qp import QpController
    from cdtsqp.control.config import QpConfig

    big = np.full(10, 1e3)
    for _ in range(30):
        pb, N, e, d = _problem()
        main, jl = pb.levels[0][0], pb.levels[1][0]
        posture = TaskTerms("centre", -d, np.eye(10), jl.gain, 1.0, 10)
        grad = ClosedFormController("g", ClosedFormConfig(inversion=inversion, null_space="gradient"))
        expected = grad.compute(ControlProblem([[main], [jl]], None, None)).qdot
        law8 = ClosedFormController("p", ClosedFormConfig(inversion=inversion)).compute(
            ControlProblem([[main], [posture]], None, None)).qdot
        assert np.allclose(law8, expected, rtol=1e-6, atol=1e-9)
        if inversion != "pinv":
            qp = QpController("q", QpConfig(damping=inversion, priority="strict", shortcut=False))
            got = qp.compute(ControlProblem([[main], [posture]], -big, big)).qdot
            assert np.allclose(got, expected, rtol=1e-5, atol=1e-7)


def test_leverage_vanishes_at_mirrored_configurations_of_the_tray_task():
    """The first-order null-leverage fact (docs/design.md §5.2) on the physical tray task."""
    from types import SimpleNamespace

    from cdtsqp.analysis.leverage import leverage_series
    from cdtsqp.analysis.reproduce import PAPER_DIR
    from cdtsqp.scenario.scenario import load_scenario

    s = load_scenario(PAPER_DIR / "fig4_physical.yaml")
    r = s.robot
    mirror = np.array([1, -1, -1, -1, -1] * 2)  # left ↔ right: pitch equal, roll/yaw opposite
    qs = []
    for _ in range(20):
        left = RNG.uniform(r.q_min[:5] + 0.1, r.q_max[:5] - 0.1)
        right = left * mirror[:5]
        qs.append(np.clip(np.r_[left, right], r.q_min, r.q_max))
    qs.append(load_scenario(PAPER_DIR / "fig5_6_joint_limits.yaml").theta0)  # an uneven start
    log = SimpleNamespace(q=np.array(qs), ticks=len(qs), meta=SimpleNamespace(dt=1.0))
    _, lev = leverage_series(s, log, every=1)
    mirrored = [lv for q, lv in zip(qs[:-1], lev[:-1]) if np.allclose(q[5:], q[:5] * mirror[:5])]
    assert len(mirrored) >= 10 and max(mirrored) < 1e-6
    assert lev[-1] > 1e-3
