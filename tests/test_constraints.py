"""General rows ``lower ≤ C q̇ ≤ upper`` (cdtsqp/limits/constraint.py) on the QP path: the solution
equals an independent reference solve, the rows hold, the shortcut declines when a row would be
violated and is taken when it is slack, strict priorities carry the rows to the lower levels, the
closed form ignores them, and bad rows are reported."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from taskgen import make_problem

from cdtsqp.control.base import ControlProblem
from cdtsqp.control.factory import make_controller
from cdtsqp.control.qp import STRICT_SLACK, QpController
from cdtsqp.control.solvers import make_solver
from cdtsqp.errors import InputError
from cdtsqp.limits.constraint import FixedRows, LinearConstraint, check_rows, stack_rows
from cdtsqp.tasks.terms import stack

N_CASES = 40
LAM = 1e-4  # QpConfig's default λ_DLS


def rel(a, b) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def reference_qp(H: np.ndarray, g: np.ndarray, G: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``argmin ½xᵀHx + gᵀx s.t. G x ≤ h`` (H positive definite, a few rows) by trying every
    active set with a dense KKT solve: independent of every solver and of the controller."""
    n = g.shape[0]
    for k in range(G.shape[0] + 1):
        for act in itertools.combinations(range(G.shape[0]), k):
            Ga = G[list(act)]
            K = np.block([[H, Ga.T], [Ga, np.zeros((k, k))]])
            sol = np.linalg.solve(K, np.concatenate([-g, h[list(act)]]))
            x, mu = sol[:n], sol[n:]
            scale = 1e-9 * (1.0 + np.abs(h))
            if np.all(mu >= -1e-9 * (1.0 + np.abs(mu).max(initial=0.0))) and np.all(G @ x <= h + scale):
                return x
    raise AssertionError("no active set satisfies the KKT conditions")


def cutting_rows(rng, x_free: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """m random rows, each violated by ``x_free``, half as upper bounds and half as lower ones."""
    n = x_free.shape[0]
    C = rng.standard_normal((m, n))
    v = C @ x_free
    gap = 0.2 * np.abs(v) + 0.05
    upper_side = rng.uniform(size=m) < 0.5
    lower = np.where(upper_side, -np.inf, v + gap)
    upper = np.where(upper_side, v - gap, np.inf)
    return C, lower, upper


def as_G_h(C, lower, upper):
    """``lower ≤ C x ≤ upper`` as ``G x ≤ h`` (finite sides only)."""
    up, lo = np.isfinite(upper), np.isfinite(lower)
    return np.vstack([C[up], -C[lo]]), np.concatenate([upper[up], -lower[lo]])


def holds(rows: LinearConstraint, x: np.ndarray, tol: float) -> bool:
    """Every row within tol·‖C_i‖₁ (a per-joint change of q̇ of tol would fix it)."""
    Cx = rows.C @ x
    t = tol * np.abs(rows.C).sum(axis=1)
    return bool(np.all(Cx >= rows.lower - t) and np.all(Cx <= rows.upper + t))


class Spy:
    """A solver that records its calls: ``calls`` holds True for a level-0 call (the box as bounds)."""

    def __init__(self, inner, calls: list):
        self.inner, self.calls, self.name = inner, calls, inner.name

    def reset(self):
        self.inner.reset()

    def solve(self, H, g, lb, ub, C=None, cl=None, cu=None):
        self.calls.append(lb is not None)
        return self.inner.solve(H, g, lb, ub, C, cl, cu)


def spied(cfg: dict) -> tuple[QpController, list]:
    calls: list = []
    from cdtsqp.control.config import QpConfig

    c = QpConfig(**{"type": "qp", **cfg})
    return QpController("spy", c, lambda: Spy(make_solver(c.solver, c.tolerance), calls)), calls


# -- the solution -------------------------------------------------------------------------------

@pytest.mark.parametrize("solver,tol", [("daqp", 1e-7), ("quadprog", 1e-7), ("proxqp", 1e-5), ("osqp", 1e-5)])
def test_active_rows_give_the_reference_solution(solver, tol):
    """One soft DLS level (the fused route) with 1–2 rows that cut through its optimum."""
    rng = np.random.default_rng(81)
    ctrl, calls = spied({"damping": "dls", "solver": solver})
    free = make_controller("free", {"type": "qp", "damping": "dls"})
    for i in range(N_CASES if solver in ("daqp", "quadprog") else N_CASES // 4):
        p = make_problem(rng, n=10 if i % 2 else 14)
        x_free = free.compute(p).qdot
        rows = LinearConstraint("cut", *cutting_rows(rng, x_free, 1 + i % 2), "rad/s")
        before = len(calls)
        out = ctrl.compute(p._replace(constraints=(rows,)))
        assert not out.fallback, out.status
        assert len(calls) == before + 1 and out.solve_us > 0  # the shortcut declined: the solver ran
        st = stack(p.levels[0])
        H = st.N.T @ st.N + LAM * LAM * np.eye(st.N.shape[1])
        ref = reference_qp(H, -st.N.T @ st.Ke, *as_G_h(*rows[1:4]))
        assert rel(out.qdot, ref) < tol, i
        assert rel(out.qdot, x_free) > 1e-3  # the rows did change the answer
        assert holds(rows, out.qdot, 1e-9 if solver in ("daqp", "quadprog") else 1e-6)


# the routes to the unconstrained optimum (cdtsqp/control/optimum.py) and the problems they serve
ROUTES = {
    "fused": ({"damping": "sri", "priority": "soft"}, 0),
    "svd": ({"damping": "none", "priority": "soft"}, 0),
    "cholesky": ({"damping": "sri", "priority": "soft"}, 1),
    "svd-strict": ({"damping": "sri", "priority": "strict"}, 1),
}


@pytest.mark.parametrize("route", list(ROUTES))
def test_the_shortcut_checks_the_rows(route):
    """A cutting row: every route declines (level 0 is solved) and the result equals the solver's;
    a slack row: the route is taken (no level-0 solve) and the command is that without the row."""
    cfg, n_sec = ROUTES[route]
    rng = np.random.default_rng(82)
    ctrl, calls = spied({**cfg, "solver": "daqp"})
    plain, plain_calls = spied({**cfg, "solver": "daqp"})
    ref = make_controller("ref", {"type": "qp", **cfg, "solver": "quadprog", "shortcut": False})
    strict = cfg["priority"] == "strict"
    main = make_controller("main", {"type": "qp", **cfg, "priority": "soft"})
    taken = declined = 0
    for i in range(N_CASES):
        p = make_problem(rng, n=14, n_secondary=n_sec)
        a0 = len(plain_calls)
        x_free = plain.compute(p).qdot
        if True in plain_calls[a0:]:  # (a case the shortcut does not take anyway)
            continue
        # the optimum the route computes: of the merged problem (soft), of level 0 (strict)
        x0 = main.compute(ControlProblem(p.levels[:1], p.lb, p.ub)).qdot if strict else x_free
        cut = i % 2 == 0
        if cut:
            rows = LinearConstraint("cut", *cutting_rows(rng, x0, 1), "rad/s")
        else:  # a row with room on both sides of the optimum (and of the strict solution)
            C = rng.standard_normal((1, 14))
            v, v0 = float(C[0] @ x_free), float(C[0] @ x0)
            rows = LinearConstraint("slack", C, np.array([min(v, v0) - 0.1]), np.array([max(v, v0) + 0.1]), "rad/s")
        c0 = len(calls)
        out = ctrl.compute(p._replace(constraints=(rows,)))
        level0 = True in calls[c0:]
        assert not out.fallback, out.status
        if cut:
            declined += 1
            assert level0, i  # the unconstrained optimum violates the row: the solver must run
            if n_sec == 0:
                assert out.solve_us > 0 and out.iterations > 0
            assert rel(out.qdot, ref.compute(p._replace(constraints=(rows,))).qdot) < 1e-6, i
            assert holds(rows, out.qdot, STRICT_SLACK * 1.01)
        else:
            taken += 1
            assert not level0, i
            if n_sec == 0 or cfg["priority"] == "soft":
                assert out.solve_us == 0.0 and out.iterations == 0
                assert np.array_equal(out.qdot, x_free)  # the same route as without the row: same bits
            else:  # the lower level has the row too (slack there as well): same solution
                assert rel(out.qdot, x_free) < 1e-7
            assert holds(rows, out.qdot, 0.0)
    assert taken >= N_CASES // 4 and declined >= N_CASES // 4


@pytest.mark.parametrize("solver", ["daqp", "quadprog"])
def test_strict_priority_keeps_the_row_on_the_lower_level(solver):
    """A row that the main level's optimum satisfies but the secondary task would break: level 0
    takes the shortcut, level 1 respects the row, the main task's residual is untouched."""
    rng = np.random.default_rng(83)
    ctrl, calls = spied({"damping": "sri", "priority": "strict", "solver": solver})
    free = make_controller("free", {"type": "qp", "damping": "sri", "priority": "strict"})
    main = make_controller("main", {"type": "qp", "damping": "sri"})
    other = make_controller("other", {"type": "qp", "damping": "sri", "priority": "strict",
                                      "solver": "quadprog" if solver == "daqp" else "daqp", "shortcut": False})
    checked = 0
    for i in range(N_CASES):
        p = make_problem(rng, n=14, n_secondary=1, secondary_rows=1 + i % 3)
        q_main = main.compute(ControlProblem(p.levels[:1], p.lb, p.ub)).qdot
        q_full = free.compute(p).qdot
        step = q_full - q_main  # what the secondary level adds (in the main level's null space)
        if np.linalg.norm(step) < 1e-3:
            continue
        # c·q̇ ≤ c·q_main + 0.3 c·step: room at level 0, a cut for level 1
        c = step / np.linalg.norm(step) + 0.1 * rng.standard_normal(14)
        if c @ step <= 0:
            continue
        rows = LinearConstraint("cut", c[None], np.array([-np.inf]), np.array([c @ q_main + 0.3 * (c @ step)]))
        c0 = len(calls)
        out = ctrl.compute(p._replace(constraints=(rows,)))
        assert not out.fallback, out.status
        assert True not in calls[c0:] and len(calls) == c0 + 1  # level 0: shortcut; level 1: solved
        assert holds(rows, out.qdot, STRICT_SLACK * 1.01)
        assert rel(out.qdot, q_full) > 1e-3  # the row did change the answer
        st = stack(p.levels[0])
        assert rel(st.N @ out.qdot, st.N @ q_main) < 1e-8  # strict: the main task is not disturbed
        assert rel(out.qdot, other.compute(p._replace(constraints=(rows,))).qdot) < 1e-6
        checked += 1
    assert checked >= N_CASES // 2


def test_rows_through_qpsolvers_keep_only_finite_sides():
    """qpsolvers' G x ≤ h gets the finite sides only (an infinite h would be rejected or ignored)."""
    rng = np.random.default_rng(84)
    a = make_controller("a", {"type": "qp", "damping": "dls", "solver": "qpsolvers:quadprog", "shortcut": False})
    b = make_controller("b", {"type": "qp", "damping": "dls", "solver": "quadprog", "shortcut": False})
    for i in range(10):
        p = make_problem(rng, n=10)
        rows = LinearConstraint("cut", *cutting_rows(rng, b.compute(p).qdot, 2))
        q = p._replace(constraints=(rows,))
        x, y = a.compute(q), b.compute(q)
        assert not x.fallback, x.status
        assert rel(x.qdot, y.qdot) < 1e-7


# -- the closed form and the fallbacks ------------------------------------------------------------

@pytest.mark.parametrize("inversion", ["sri", "dls", "pinv"])
def test_closed_form_ignores_rows(inversion):
    rng = np.random.default_rng(85)
    cfg = {"type": "closed_form", "inversion": inversion}
    a, b = make_controller("a", cfg), make_controller("b", cfg)
    assert a.uses_constraints is False and make_controller("q", {"type": "qp"}).uses_constraints is True
    for i in range(10):
        p = make_problem(rng, n=14, n_secondary=i % 3)
        x = b.compute(p).qdot
        rows = LinearConstraint("cut", *cutting_rows(rng, x, 2))
        y = a.compute(p._replace(constraints=(rows,)))
        assert np.array_equal(y.qdot, x) and not y.fallback
        assert not holds(rows, y.qdot, 0.0)  # (the rows were there to be violated)


@pytest.mark.parametrize("fallback", ["dls", "zero"])
def test_infeasible_rows_give_the_configured_fallback(fallback):
    rng = np.random.default_rng(86)
    p = make_problem(rng, n=10)
    n = 10
    lb, ub = -np.ones(n), np.ones(n)
    C = np.ones((1, n))  # Σ q̇ ≥ 2n: impossible inside the box |q̇_i| ≤ 1
    q = p._replace(lb=lb, ub=ub, constraints=(LinearConstraint("sum", C, np.array([2.0 * n]), np.array([np.inf])),))
    for solver in ("daqp", "quadprog"):
        out = make_controller("q", {"type": "qp", "solver": solver, "fallback": fallback}).compute(q)
        assert out.fallback and out.status.startswith(f"fallback {fallback}")
        assert np.all(lb <= out.qdot) and np.all(out.qdot <= ub)
        if fallback == "zero":
            assert not out.qdot.any()


def test_invalid_rows_give_a_fallback_saying_why():
    rng = np.random.default_rng(87)
    p = make_problem(rng, n=10)
    bad = LinearConstraint("wrong width", np.ones((1, 9)), np.zeros(1), np.ones(1))
    out = make_controller("q", {"type": "qp"}).compute(p._replace(constraints=(bad,)))
    assert out.fallback and "invalid constraint rows" in out.status and "wrong width" in out.status
    assert not out.qdot.any()


# -- LinearConstraint / FixedRows -----------------------------------------------------------------

@pytest.mark.parametrize("case,field", [
    ("C 1-D", "C"), ("C wrong n", "C"), ("C inf", "C"), ("lower shape", "lower"), ("upper shape", "upper"),
    ("lower NaN", "lower"), ("upper NaN", "upper"), ("lower > upper", "lower/upper[1]"),
    ("lower +inf", "lower/upper[0]"), ("upper -inf", "lower/upper[0]"), ("not numeric", "C/lower/upper"),
])
def test_linear_constraint_validation(case, field):
    C, lo, hi = np.ones((2, 3)), np.zeros(2), np.ones(2)
    if case == "C 1-D":
        C = np.ones(3)
    elif case == "C wrong n":
        C = np.ones((2, 4))
    elif case == "C inf":
        C[1, 2] = np.inf
    elif case == "lower shape":
        lo = np.zeros(3)
    elif case == "upper shape":
        hi = np.ones((2, 1))
    elif case == "lower NaN":
        lo[0] = np.nan
    elif case == "upper NaN":
        hi[1] = np.nan
    elif case == "lower > upper":
        lo[1] = 2.0
    elif case == "lower +inf":
        lo[0], hi[0] = np.inf, np.inf
    elif case == "upper -inf":
        lo[0], hi[0] = -np.inf, -np.inf
    elif case == "not numeric":
        C = [["a", "b", "c"]]
    r = LinearConstraint("coupling", C, lo, hi, "m/s")
    with pytest.raises(InputError) as err:
        check_rows(r, 3)
    assert err.value.field == field and "'coupling'" in str(err.value)
    with pytest.raises(InputError):
        stack_rows([r], 3)  # (the controller's per-tick path says the same)
    if case not in ("C wrong n", "not numeric"):
        with pytest.raises(InputError):
            FixedRows("coupling", C, lo, hi)


def test_valid_rows_and_fixed_rows():
    C = np.array([[1.0, -1.0, 0.0], [0.0, 1.0, 1.0]])
    lo, hi = np.array([0.0, -np.inf]), np.array([0.0, 0.5])  # q̇_0 = q̇_1; q̇_1 + q̇_2 ≤ 0.5
    f = FixedRows("coupling", C, lo, hi)
    C[0, 0] = 7.0  # the caller's array may change afterwards
    r = f.rows(None, np.zeros(3))
    assert r.name == f.name == "coupling" and r.unit == f.unit == "rad/s"
    assert r.C[0, 0] == 1.0 and r is f.rows()
    s = stack_rows([r, LinearConstraint("speed", np.ones((1, 3)), np.array([-1.0]), np.array([1.0]), "m/s")], 3)
    assert s.C.shape == (3, 3) and s.names == ("coupling", "speed") and list(s.index) == [0, 0, 1]
    np.testing.assert_array_equal(s.scale, [2.0, 2.0, 3.0])
    # and the QP keeps the coupling exactly (an equality row)
    rng = np.random.default_rng(88)
    p = make_problem(rng, n=10)
    Cq = np.zeros((1, 10))
    Cq[0, 0], Cq[0, 1] = 1.0, -1.0
    eq = FixedRows("coupling", Cq, [0.0], [0.0])
    out = make_controller("q", {"type": "qp", "solver": "quadprog"}).compute(p._replace(constraints=(eq.rows(),)))
    assert not out.fallback, out.status
    assert abs(out.qdot[0] - out.qdot[1]) < 1e-12
