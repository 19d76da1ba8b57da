"""QP path: equals the closed-form laws when no bound is active, agrees across solvers, keeps
the velocity box, never returns a failed solve."""

from __future__ import annotations

import numpy as np
import pytest
from taskgen import make_problem, tight_box

from cdtsqp.control.base import ControlProblem
from cdtsqp.control.config import QpConfig
from cdtsqp.control.factory import make_controller
from cdtsqp.control.qp import QpController
from cdtsqp.control.solvers import (
    EXACT,
    NATIVE,
    PROXQP_MAX_ITER,
    QpResult,
    available_solvers,
    make_solver,
)
from cdtsqp.errors import InputError
from cdtsqp.limits.velocity_box import velocity_box

N_CASES = 200
SOLVERS = tuple(NATIVE)
TOL = {s: (1e-7 if s in EXACT else 1e-5) for s in SOLVERS}


def rel(a, b) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def qp(**kw) -> QpController:
    """A QP controller that always calls its solver (no shortcut), unless told otherwise."""
    return make_controller("qp", {"type": "qp", "shortcut": False, **kw})


def cf(inversion: str, **kw):
    return make_controller("cf", {"type": "closed_form", "inversion": inversion, **kw})


def problems(seed: int, n_cases: int = N_CASES, **kw):
    """Tray-like problems, n = 10 and 14, a third of them near a singularity (σ_min < μ)."""
    rng = np.random.default_rng(seed)
    return [make_problem(rng, n=10 if i % 2 else 14, sigma_min=10 ** rng.uniform(-4, -1) if i % 3 == 0 else None, **kw)
            for i in range(n_cases)]


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("damping", ["dls", "sri"])
def test_unconstrained_qp_equals_closed_form(solver, damping):
    ps = problems(31)
    c = qp(damping=damping, solver=solver)  # one controller across the stream: warm starts in use
    ref = cf(damping)
    worst, active = 0.0, 0
    for p in ps:
        a, b = c.compute(p), ref.compute(p)
        assert not a.fallback, a.status
        worst = max(worst, rel(a.qdot, b.qdot))
        assert a.sigma_min == pytest.approx(b.sigma_min, rel=1e-12)
        assert a.damping == pytest.approx(b.damping, rel=1e-12, abs=1e-300)
        active += b.damping > 0
    assert worst < TOL[solver]
    if damping == "sri":
        assert active > N_CASES // 10  # the adaptive damping was exercised


@pytest.mark.parametrize("solver", SOLVERS)
def test_strict_priority_without_damping_equals_law8(solver):
    rng = np.random.default_rng(32)
    c = qp(damping="none", solver=solver, priority="strict")
    ref = cf("pinv")
    for i in range(N_CASES if solver in EXACT else N_CASES // 4):
        # n = 14: a 4-dim null space; level 1 with 1 to 4 rows has full row rank in it
        p = make_problem(rng, n=14, n_secondary=1, secondary_rows=1 + i % 4)
        a, b = c.compute(p), ref.compute(p)
        assert not a.fallback, a.status
        assert rel(a.qdot, b.qdot) < (1e-6 if solver in EXACT else 1e-3)


def test_strict_keeps_the_main_task_optimal_under_active_bounds():
    rng = np.random.default_rng(33)
    for _ in range(N_CASES // 2):
        p = make_problem(rng, n=14, n_secondary=1, secondary_rows=2)
        free = cf("sri").compute(p).qdot
        box = tight_box(rng, free, share=0.3)
        p = p._replace(lb=box[0], ub=box[1])
        main = qp(solver="quadprog").compute(ControlProblem(p.levels[:1], *box))
        strict = qp(solver="quadprog", priority="strict").compute(p)
        A = np.vstack([t.N for t in p.levels[0]])
        # the level below moved only where the main task (its intrinsic part) does not see it,
        # up to the STRICT_SLACK (1e-7 rad/s) that keeps degenerate levels solvable
        assert np.linalg.norm(A @ (strict.qdot - main.qdot)) < 1e-6 * max(1, np.linalg.norm(main.qdot))
        assert np.all(strict.qdot >= box[0] - 1e-9) and np.all(strict.qdot <= box[1] + 1e-9)


@pytest.mark.parametrize("priority", ["soft", "strict"])
@pytest.mark.parametrize("solver", SOLVERS + ("qpsolvers:daqp",))
def test_every_solver_matches_the_reference_with_active_bounds(solver, priority):
    """Same QP, bounds active: exact solvers agree with quadprog to 1e-7. Iterative solvers are
    only as good as their active-set guess: 1e-3 in soft mode; in strict mode (general rows,
    degenerate when joints are pinned) they fail often and are checked loosely: not for strict."""
    rng = np.random.default_rng(34)
    ref_ctrl = qp(solver="quadprog", priority=priority)
    c = qp(solver=solver, priority=priority)
    exact = solver in EXACT or solver == "qpsolvers:daqp"
    n_active = n_fallback = 0
    errs = []
    for i in range(N_CASES // 2):
        p = make_problem(rng, n=10 if i % 2 else 14, n_secondary=1 + i % 2)
        box = tight_box(rng, cf("sri").compute(p).qdot)
        p = p._replace(lb=box[0], ub=box[1])
        ref, out = ref_ctrl.compute(p), c.compute(p)
        assert not ref.fallback, ref.status
        assert np.all(out.qdot >= box[0] - 1e-9) and np.all(out.qdot <= box[1] + 1e-9)
        n_active += int(np.sum(np.isclose(ref.qdot, box[0], atol=1e-9) | np.isclose(ref.qdot, box[1], atol=1e-9)))
        if out.fallback:
            n_fallback += 1
            continue
        errs.append(rel(out.qdot, ref.qdot))
    assert n_active > N_CASES // 2  # bounds were really active
    if priority == "soft":  # osqp may stop at 'solved inaccurate' once (its tolerance is 1e-10)
        assert n_fallback <= (0 if exact else 1)
        assert max(errs) < (1e-7 if exact else 1e-3)
    elif exact:  # daqp reports a false infeasibility on a few degenerate strict levels
        assert n_fallback <= N_CASES // 2 // 20
        assert max(errs) < (1e-7 if solver in EXACT else 1e-5)  # qpsolvers' daqp: no refinement
    else:
        assert n_fallback <= N_CASES // 2 // 3
        assert np.median(errs) < 1e-4


def test_soft_two_secondary_tasks_weighted_by_chi():
    rng = np.random.default_rng(35)
    for _ in range(N_CASES // 4):
        p = make_problem(rng, n=14, n_secondary=2)
        a, b = p.levels[1]
        for chi in (0.0, 1.0):
            only = ControlProblem([p.levels[0], [a if chi == 1.0 else b]], p.lb, p.ub)
            q_blend = qp(solver="daqp").compute(p._replace(chi=chi)).qdot
            q_one = qp(solver="daqp").compute(only).qdot
            assert rel(q_blend, q_one) < 1e-7  # a 0-weight task is zero rows, not absent


def test_velocity_box_is_never_empty_and_drives_back():
    rng = np.random.default_rng(36)
    n = 10
    for _ in range(N_CASES * 5):
        q_min = rng.uniform(-3, 0, n)
        q_max = q_min + rng.uniform(0, 3, n)  # zero-width ranges included below
        q_max[rng.uniform(size=n) < 0.1] = q_min[rng.uniform(size=n) < 1.0][:1]
        q_max = np.maximum(q_max, q_min)
        q = rng.uniform(q_min - 2, q_max + 2)  # about half of the joints outside
        v_max = rng.uniform(0.1, 5, n)
        dt, gamma = float(rng.uniform(1e-3, 2e-2)), float(rng.uniform(0.05, 1))
        lb, ub = velocity_box(q, q_min, q_max, v_max, dt, gamma)
        assert np.all(lb <= ub)
        assert np.all(-v_max <= lb) and np.all(ub <= v_max)
        assert np.all(ub[q > q_max] < 0) and np.all(lb[q < q_min] > 0)
        inside = (q >= q_min) & (q <= q_max)
        assert np.all(lb[inside] <= 0) and np.all(ub[inside] >= 0)


@pytest.mark.parametrize("priority", ["soft", "strict"])
@pytest.mark.parametrize("solver", SOLVERS)
def test_qp_respects_the_box_and_drives_an_outside_joint_back(solver, priority):
    rng = np.random.default_rng(37)
    c = qp(solver=solver, priority=priority)
    fallbacks = 0
    for i in range(N_CASES // 4):
        p = make_problem(rng, n=10 if i % 2 else 14, n_secondary=1)
        n = p.lb.shape[0]
        q_min, q_max = -np.ones(n), np.ones(n)
        q = rng.uniform(-0.9, 0.9, n)
        j = int(rng.integers(n))
        q[j] = 1.3 if i % 2 else -1.3  # one joint outside its range: pinned at ∓v_max
        lb, ub = velocity_box(q, q_min, q_max, np.full(n, 0.5), 0.005, 0.5)
        out = c.compute(p._replace(lb=lb, ub=ub))
        fallbacks += out.fallback
        assert np.all(out.qdot >= lb - 1e-9) and np.all(out.qdot <= ub + 1e-9)  # fallback too
        assert out.qdot[j] * np.sign(q[j]) < 0  # back towards the range
    if solver in EXACT and (priority == "soft" or solver == "quadprog"):
        assert fallbacks == 0
    if solver == "proxqp":  # a solve is bounded: at its defaults (10000 × 1500 iterations) one of these took 9 s
        qps = [getattr(s, "inner", s)._qp for s in c._solvers.values()]  # iterative solvers run whitened
        assert {q.settings.max_iter_in for q in qps} == {PROXQP_MAX_ITER[1]}
        assert {q.settings.max_iter for q in qps} == {PROXQP_MAX_ITER[0]}


class Failing:
    name = "failing"

    def __init__(self, mode: str):
        self.mode = mode

    def reset(self) -> None:
        pass

    def solve(self, H, g, lb, ub, C=None, cl=None, cu=None) -> QpResult:
        if self.mode == "raise":
            raise RuntimeError("boom")
        if self.mode == "nan":  # claims success, returns NaN
            return QpResult(np.full(g.shape[0], np.nan), True, "solved", 1.0, 1)
        if self.mode == "outside":
            return QpResult(ub + 1.0, True, "solved", 1.0, 1)
        return QpResult(np.zeros(0), False, "mock failure", 1.0, 1)


@pytest.mark.parametrize("mode", ["fail", "raise", "nan", "outside"])
@pytest.mark.parametrize("fallback", ["dls", "zero"])
@pytest.mark.parametrize("priority", ["soft", "strict"])
def test_solver_failure_gives_the_fallback_never_nan(mode, fallback, priority):
    rng = np.random.default_rng(38)
    cfg = QpConfig(solver="daqp", fallback=fallback, priority=priority, shortcut=False)
    c = QpController("qp", cfg, solver_factory=lambda: Failing(mode))
    for _ in range(20):
        p = make_problem(rng, n=14, n_secondary=1)
        box = tight_box(rng, cf("dls").compute(p).qdot)
        out = c.compute(p._replace(lb=box[0], ub=box[1]))
        assert out.fallback and np.all(np.isfinite(out.qdot))
        assert fallback in out.status
        if fallback == "zero":
            assert np.all(out.qdot == 0)
        else:  # the closed-form DLS of the main level, clipped to the box
            ref = np.clip(cf("dls").compute(ControlProblem(p.levels[:1], *box)).qdot, *box)
            assert rel(out.qdot, ref) < 1e-12


@pytest.mark.parametrize("solver", SOLVERS)
def test_nan_in_H_is_a_failed_solve(solver):
    rng = np.random.default_rng(39)
    s = make_solver(solver)
    n = 10
    M = rng.standard_normal((13, n))
    H = M.T @ M + 1e-3 * np.eye(n)
    g = rng.standard_normal(n)
    assert s.solve(H, g, -np.ones(n), np.ones(n)).ok
    H[2, 3] = H[3, 2] = np.nan
    try:
        res = s.solve(H, g, -np.ones(n), np.ones(n))
        assert not res.ok
    except Exception:  # a solver may raise instead; the controller turns that into a failure
        pass


def test_nan_task_terms_fall_back_to_zero():
    rng = np.random.default_rng(40)
    p = make_problem(rng, n=10)
    bad = p.levels[0][1]._replace(N=np.full_like(p.levels[0][1].N, np.nan))
    out = qp().compute(ControlProblem([[p.levels[0][0], bad]], p.lb, p.ub))
    assert out.fallback and np.all(out.qdot == 0) and "non-finite" in out.status


def test_unknown_solver_names_list_the_available_ones():
    from pydantic import ValidationError

    with pytest.raises(InputError) as e:
        make_solver("cplex-nope")
    assert "daqp" in str(e.value) and "quadprog" in str(e.value)
    with pytest.raises(ValidationError) as e2:
        QpConfig(solver="cplex-nope")
    assert "daqp" in str(e2.value)
    assert set(SOLVERS) <= set(available_solvers())


def test_config_validation():
    from pydantic import ValidationError

    for bad in ({"lambda": 0.0}, {"mu": 0.0}, {"beta": -1.0}, {"limit_gain": 0.0}, {"limit_gain": 1.5},
                {"tolerance": 0.0}, {"priority": "lexi"}, {"fallback": "hold"}, {"damping": "tsvd"}):
        with pytest.raises(ValidationError):
            QpConfig(**bad)
    cfg = QpConfig()
    assert (cfg.solver, cfg.damping, cfg.priority, cfg.fallback, cfg.limit_gain) == ("daqp", "sri", "soft", "dls", 0.5)
