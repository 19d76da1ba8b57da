"""The paper's closed-form laws (7), (8), (9–10) on tray-like random problems."""

from __future__ import annotations

import numpy as np
import pytest
from taskgen import make_problem, secondary_task

from cdtsqp.control.base import ControlProblem
from cdtsqp.control.config import ClosedFormConfig
from cdtsqp.control.factory import make_controller
from cdtsqp.errors import InputError
from cdtsqp.tasks.terms import TaskTerms, stack

N_CASES = 200
INVERSIONS = ("pinv", "tsvd", "dls", "sri")


def ctrl(inversion: str, **kw):
    return make_controller("cf", {"type": "closed_form", "inversion": inversion, **kw})


def rel(a, b) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def test_law7_pinv_gives_the_least_squares_task_velocity():
    rng = np.random.default_rng(11)
    for i in range(N_CASES):
        p = make_problem(rng, n=10 if i % 2 else 14)
        c = ctrl("pinv").compute(p)
        st = stack(p.levels[0])
        # N q̇ is the projection of K e on range(N): ė = −K e on every achievable direction
        U = np.linalg.svd(st.N, full_matrices=False)[0][:, :10]
        assert rel(st.N @ c.qdot, U @ (U.T @ st.Ke)) < 1e-10
        assert not c.fallback and c.status == "ok"
        # minimum norm: no component in the null space of N (n = 14)
        assert rel(c.qdot, np.linalg.pinv(st.N, rcond=1e-10) @ st.Ke) < 1e-9


def test_law8_matches_the_textbook_formula_with_pinv():
    rng = np.random.default_rng(12)
    for _ in range(N_CASES):
        p = make_problem(rng, n=14, n_secondary=1)
        c = ctrl("pinv").compute(p)
        st, s = stack(p.levels[0]), p.levels[1][0]
        Np = np.linalg.pinv(st.N, rcond=1e-10)
        P = np.eye(14) - Np @ st.N
        q1 = Np @ st.Ke
        z = np.linalg.pinv(s.N @ P, rcond=1e-10) @ (s.gain * s.e - s.N @ q1)  # (10), typo fixed
        assert rel(c.qdot, q1 + P @ z) < 1e-8


@pytest.mark.parametrize("inversion", INVERSIONS)
def test_secondary_task_never_disturbs_the_main_task(inversion):
    rng = np.random.default_rng(13)
    for i in range(N_CASES // 4):
        p = make_problem(rng, n=14, n_secondary=1 + i % 2, sigma_min=1e-3 if i % 3 == 0 else None)
        main_only = ControlProblem(p.levels[:1], p.lb, p.ub)
        c, c0 = ctrl(inversion).compute(p), ctrl(inversion).compute(main_only)
        N = stack(p.levels[0]).N
        dN = N @ (c.qdot - c0.qdot)
        if inversion == "tsvd":  # truncated directions are released to the secondary task
            U, s = np.linalg.svd(N, full_matrices=False)[:2]
            kept = U[:, s >= ClosedFormConfig().threshold]
            dN = kept.T @ dN
        assert np.linalg.norm(dN) < 1e-10 * max(1.0, np.linalg.norm(c.qdot))
        assert c.sigma_min == c0.sigma_min and c.damping == c0.damping


def test_law8_achieves_a_feasible_secondary_task():
    rng = np.random.default_rng(14)
    for _ in range(N_CASES):
        p = make_problem(rng, n=14, n_secondary=1, secondary_rows=int(rng.integers(1, 5)))
        c = ctrl("pinv").compute(p)
        s = p.levels[1][0]
        assert rel(s.N @ c.qdot, s.gain * s.e) < 1e-8  # null space of dim 4 ≥ rows


def test_no_null_space_means_no_secondary_motion():
    rng = np.random.default_rng(15)
    for inversion in INVERSIONS:
        for _ in range(N_CASES // 4):
            p = make_problem(rng, n=10, n_secondary=2)
            c = ctrl(inversion).compute(p)
            c0 = ctrl(inversion).compute(ControlProblem(p.levels[:1], p.lb, p.ub))
            # (law (7) is one compiled call, law (9) goes through the Inversion: the same sums,
            # rounded in another order)
            assert rel(c.qdot, c0.qdot) < 1e-14


def test_law9_blends_linearly_in_chi():
    rng = np.random.default_rng(16)
    for _ in range(N_CASES):
        p = make_problem(rng, n=14, n_secondary=2)
        a, b = p.levels[1]
        one = lambda t: ctrl("sri").compute(ControlProblem([p.levels[0], [t]], p.lb, p.ub)).qdot
        q_a, q_b = one(a), one(b)
        for chi in (0.0, 1.0, float(rng.uniform())):
            q = ctrl("sri").compute(p._replace(chi=chi)).qdot
            assert rel(q, chi * q_a + (1 - chi) * q_b) < 1e-10


def test_inversion_choice_is_the_configured_one():
    rng = np.random.default_rng(17)
    p = make_problem(rng, n=10, sigma_min=1e-3)
    dls, sri, pinv = ctrl("dls", **{"lambda": 1e-2}).compute(p), ctrl("sri").compute(p), ctrl("pinv").compute(p)
    assert dls.damping == 1e-2 and pinv.damping == 0.0
    assert sri.damping == pytest.approx((1 - (1e-3 / 1e-2) ** 2) * 1e-2)
    assert np.linalg.norm(pinv.qdot) > np.linalg.norm(sri.qdot) > 0
    assert np.linalg.norm(pinv.qdot) > np.linalg.norm(dls.qdot) > 0


def test_non_finite_terms_give_a_zero_fallback_never_nan():
    rng = np.random.default_rng(18)
    p = make_problem(rng, n=10)
    bad = p.levels[0][0]._replace(e=np.array([np.nan, 0, 0, 0]))
    c = ctrl("sri").compute(ControlProblem([[bad] + p.levels[0][1:]], p.lb, p.ub))
    assert c.fallback and np.all(c.qdot == 0) and "non-finite" in c.status


def test_level_shape_errors():
    rng = np.random.default_rng(19)
    p = make_problem(rng, n=14, n_secondary=2)
    three = ControlProblem([p.levels[0], p.levels[1] + [secondary_task(rng, 14)]], p.lb, p.ub)
    with pytest.raises(InputError):
        ctrl("pinv").compute(three)
    with pytest.raises(InputError):
        ctrl("pinv").compute(ControlProblem([p.levels[0], p.levels[1], p.levels[1]], p.lb, p.ub))
    with pytest.raises(InputError):
        ctrl("pinv").compute(p._replace(chi=1.5))
    with pytest.raises(InputError):
        ctrl("pinv").compute(ControlProblem([[]], p.lb, p.ub))


def test_config_validation():
    from pydantic import ValidationError

    for bad in ({"lambda": 0.0}, {"mu": -1.0}, {"beta": -1e-4}, {"threshold": 0.0}, {"inversion": "svd"}, {"gain": 1}):
        with pytest.raises(ValidationError):
            ClosedFormConfig(**bad)
    assert ClosedFormConfig(**{"lambda": 1e-3}).lambda_ == 1e-3


def test_posture_task_identity_matrix():
    """A joint posture task (N = I, dof = n) is a plain TaskTerms too: q̇ = K e exactly."""
    e = np.linspace(-0.2, 0.3, 7)
    t = TaskTerms("posture", e, np.eye(7), 2.0, 1.0, 7)
    for inversion in ("pinv", "tsvd"):
        c = ctrl(inversion).compute(ControlProblem([[t]], -np.ones(7), np.ones(7)))
        assert np.allclose(c.qdot, 2.0 * e, rtol=1e-14)
