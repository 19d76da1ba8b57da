"""QP solvers by name, each through its own stateful API, behind one small interface.

Every solver answers ``min ½ xᵀHx + gᵀx  s.t.  lb ≤ x ≤ ub (box, optional),  cl ≤ C x ≤ cu
(optional)`` with dense H. The native wrappers keep their workspace across ticks (set up once,
then update + solve, warm-started from the previous tick where the solver can), because
qpsolvers rebuilds the solver at every call and drops warm starts
(docs/design.md §5.6). A change of dimensions re-runs the setup. Any other solver
qpsolvers knows goes through ``qpsolvers.solve_qp`` (``"qpsolvers:<name>"`` forces that path).

Iterative solvers (proxqp, osqp, clarabel, piqp) run at ``tolerance`` (QpConfig default 1e-10): at their
defaults they are off by 1e-3 rad/s (docs/design.md §5.6). Even at 1e-9 their error is about
tolerance/λ_min(H), and a redundant level damped by λ = 1e-4 has λ_min(H) = 1e-8: measured on
200 tray-like problems, osqp was off by up to 0.2 and proxqp by 2e-2 (relative). ``make_solver``
therefore runs the native iterative solvers on the whitened QP (``Whitened``: H = I, the box as
general rows), which brings all four within 7e-6 of the closed form. daqp and quadprog are
active-set and exact; they get H as is.
"""

from __future__ import annotations

import functools
import math
import time
import warnings

import numpy as np

from cdtsqp.control.assembly import all_finite
from cdtsqp.control.solver_base import QpResult, QpSolver, _key, _Stateful
from cdtsqp.control.sparse_solvers import ClarabelSolver, OsqpSolver
from cdtsqp.errors import InputError

BIG = 1e20  # stand-in for ±inf where a solver needs finite bounds  [rad/s]
EXACT = ("daqp", "quadprog")  # active-set solvers: exact once the active set is right
PROXQP_MAX_ITER = (1000, 50)  # proxqp's outer and inner iterations per solve (then the §5.6 fallback)  [1]
REFINE_COND = 1e6  # daqp refines unless cond(H) ≤ this is known (its error ≈ cond·eps·10 ≤ 2e-9)  [1]


class DaqpSolver(_Stateful):
    """daqp.Model: setup once, then update(H, f, A, bounds) + solve (keeps the active set).

    daqp works on an explicit inverse Cholesky factor, so its error grows as cond(H)·eps·O(10):
    1.6e-7 relative on a redundant level with λ = 1e-4 (cond 1e8). One step of iterative
    refinement therefore follows a solve: the correction δ of ``min ½δᵀHδ + (Hx + g)ᵀδ`` on the
    shifted bounds, warm-started on the same active set (one iteration), which brings it
    back to the level of a backward-stable solve (1e-9). The step is skipped when the caller
    vouches for ``cond(H) ≤ REFINE_COND`` (argument ``cond``): the error is then ≤ 1e-9 anyway.
    daqp takes ±inf bounds as "no bound", so the box goes in as is.
    """

    name = "daqp"

    def __init__(self, tolerance: float = 1e-9, refine: bool = True):
        super().__init__(tolerance)
        self.refine = refine

    def solve(self, H, g, lb, ub, C=None, cl=None, cu=None, cond: float = math.inf) -> QpResult:
        """``cond``: an upper bound of cond(H) [1] if the caller knows one (inf: refine)."""
        key = _key(g, lb, C)
        if C is None:  # box only: no concatenation (the hot path)
            bu, bl = ub, lb
        else:
            bu = np.minimum(np.concatenate([p for p in (ub, cu) if p is not None]), BIG)
            bl = np.maximum(np.concatenate([p for p in (lb, cl) if p is not None]), -BIG)
        t0 = time.perf_counter_ns()
        if key != self._key:
            import daqp

            n = g.shape[0]
            self._model = daqp.Model()
            self._model.settings = {"primal_tol": 1e-9, "eps_prox": 0.0}
            ef, _ = self._model.setup(H, g, C if C is not None else np.zeros((0, n)), bu, bl,
                                      np.zeros(bu.shape[0], dtype=np.int32))
            self._key = key
        else:
            ef = self._model.update(H=H, f=g, A=C, bupper=bu, blower=bl)
        if ef < 0:
            return self._done(None, False, f"daqp setup/update exitflag {ef}", t0, 0)
        model = self._model
        x, _, ef, info = model.solve()
        it = info["iterations"]
        if self.refine and cond > REFINE_COND and ef > 0 and all_finite(x):
            ax = x if C is None else (np.concatenate([x, C @ x]) if lb is not None else C @ x)
            r = np.dot(H, x)
            r += g  # the gradient at x: the refinement's linear term
            if model.update(f=r, bupper=bu - ax, blower=bl - ax) >= 0:
                dx, _, ef2, info2 = model.solve()
                if ef2 > 0 and all_finite(dx):
                    x = x + dx
                    it += info2["iterations"]
        return self._done(x, ef > 0, f"daqp exitflag {ef}", t0, it, fresh=True)  # daqp returns new arrays


class ProxqpSolver(_Stateful):
    """proxsuite.proxqp.dense.QP: init once, then update + solve, warm start from the last result."""

    name = "proxqp"

    def solve(self, H, g, lb, ub, C=None, cl=None, cu=None) -> QpResult:
        from proxsuite import proxqp

        key = _key(g, lb, C)
        box = lb is not None
        l_box = np.clip(lb, -BIG, BIG) if box else None
        u_box = np.clip(ub, -BIG, BIG) if box else None
        l = np.clip(cl, -BIG, BIG) if C is not None else None
        u = np.clip(cu, -BIG, BIG) if C is not None else None
        t0 = time.perf_counter_ns()
        if key != self._key:
            qp = proxqp.dense.QP(g.shape[0], 0, key[2], box)
            s = qp.settings
            s.eps_abs, s.eps_rel, s.verbose = self.tolerance, 0.0, False
            s.max_iter, s.max_iter_in = PROXQP_MAX_ITER  # a tick's bound (its defaults, 10000 × 1500, took 9 s)
            s.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            if box:
                qp.init(H, g, None, None, C, l, u, l_box, u_box)
            else:
                qp.init(H, g, None, None, C, l, u)
            self._qp, self._key = qp, key
        elif box:
            self._qp.update(H=H, g=g, C=C, l=l, u=u, l_box=l_box, u_box=u_box)
        else:
            self._qp.update(H=H, g=g, C=C, l=l, u=u)
        self._qp.solve()
        info = self._qp.results.info
        ok = info.status == proxqp.QPSolverOutput.PROXQP_SOLVED
        return self._done(self._qp.results.x, ok, str(info.status).split(".")[-1], t0, info.iter)


class QuadprogSolver(_Stateful):
    """quadprog.solve_qp (Goldfarb–Idnani, stateless): rows ``x ≥ lb, −x ≥ −ub, Cx ≥ cl, −Cx ≥ −cu``;
    a pair with lo = hi (a joint pinned by velocity_box) is one equality row instead, since two
    opposite active rows are linearly dependent and make quadprog fail. For a box with no pinned
    joint (the usual tick) the rows ``[I, −I]`` are kept across calls."""

    name = "quadprog"

    def __init__(self, tolerance: float = 1e-9):
        super().__init__(tolerance)
        self._G_box = np.zeros((0, 0))  # [I, −I] (n, 2n): the box rows, as columns

    def solve(self, H, g, lb, ub, C=None, cl=None, cu=None) -> QpResult:
        import quadprog

        n = g.shape[0]
        if C is None and lb is not None and np.count_nonzero(lb == ub) == 0:  # box only, none pinned
            if self._G_box.shape != (n, 2 * n):
                self._G_box = np.hstack([np.eye(n), -np.eye(n)])
            G, meq = self._G_box, 0
            b = np.concatenate([lb, ub])
            np.negative(b[n:], out=b[n:])
            np.minimum(np.maximum(b, -BIG, out=b), BIG, out=b)
        else:
            M = [np.eye(n)] if lb is not None else []
            lo = [lb] if lb is not None else []
            hi = [ub] if lb is not None else []
            if C is not None:
                M.append(C)
                lo.append(cl)
                hi.append(cu)
            M, lo, hi = np.vstack(M), np.concatenate(lo), np.concatenate(hi)
            eq = lo == hi
            ineq = ~eq
            G = np.vstack([M[eq], M[ineq], -M[ineq]]).T
            b = np.clip(np.concatenate([lo[eq], lo[ineq], -hi[ineq]]), -BIG, BIG)
            meq = int(eq.sum())
        t0 = time.perf_counter_ns()
        try:
            x, _, _, it, _, _ = quadprog.solve_qp(H, -g, G, b, meq)
        except ValueError as exc:  # infeasible, or H not positive definite
            return self._done(None, False, f"quadprog: {exc}", t0, 0)
        return self._done(x, True, "quadprog solved", t0, int(it[0]), fresh=True)  # a new array


class PiqpSolver(_Stateful):
    """piqp.DenseSolver: setup once, then update + solve (takes ±inf bounds natively)."""

    name = "piqp"

    def solve(self, H, g, lb, ub, C=None, cl=None, cu=None) -> QpResult:
        import piqp

        key = _key(g, lb, C)
        Hf = np.asfortranarray(H)
        Cf = None if C is None else np.asfortranarray(C)
        t0 = time.perf_counter_ns()
        if key != self._key:
            s = piqp.DenseSolver()
            s.settings.eps_abs = s.settings.eps_rel = self.tolerance
            s.settings.verbose = False
            s.setup(Hf, g, None, None, Cf, cl, cu, lb, ub)
            self._s, self._key = s, key
        else:
            self._s.update(P=Hf, c=g, G=Cf, h_l=cl, h_u=cu, x_l=lb, x_u=ub)
        st = self._s.solve()
        return self._done(self._s.result.x, st == piqp.PIQP_SOLVED, str(st), t0, self._s.result.info.iter)


def _tolerance_kwargs(backend: str, tol: float) -> dict:
    """qpsolvers keyword arguments that set an iterative backend's tolerances (none for others)."""
    if backend in ("osqp", "piqp", "proxqp"):
        return {"eps_abs": tol, "eps_rel": tol if backend != "proxqp" else 0.0}
    if backend == "clarabel":
        return {"tol_gap_abs": tol, "tol_gap_rel": tol, "tol_feas": tol}
    return {}


class QpsolversSolver(_Stateful):
    """Any solver qpsolvers knows, through ``qpsolvers.solve_qp`` (stateless; x of the last tick
    as initvals)."""

    def __init__(self, backend: str, tolerance: float = 1e-9):
        super().__init__(tolerance)
        self.backend = backend
        self.name = f"qpsolvers:{backend}"
        self._x: np.ndarray | None = None

    def reset(self) -> None:
        self._x = None

    def solve(self, H, g, lb, ub, C=None, cl=None, cu=None) -> QpResult:
        import qpsolvers

        G = h = None
        if C is not None:  # G x ≤ h: the finite upper rows as C, the finite lower rows as −C
            up, lo = np.isfinite(cu), np.isfinite(cl)
            G, h = np.vstack([C[up], -C[lo]]), np.concatenate([cu[up], -cl[lo]])
            if h.shape[0] == 0:
                G = h = None
        init = self._x if self._x is not None and self._x.shape == g.shape else None
        t0 = time.perf_counter_ns()
        try:
            with warnings.catch_warnings():  # dense-to-sparse conversion notices, once per call
                warnings.simplefilter("ignore")
                x = qpsolvers.solve_qp(H, g, G, h, lb=lb, ub=ub, solver=self.backend, initvals=init,
                                       **_tolerance_kwargs(self.backend, self.tolerance))
        except Exception as exc:  # qpsolvers raises several types (ProblemError, SolverError, ...)
            return self._done(None, False, f"{self.backend}: {exc}", t0, 0)
        res = self._done(x, x is not None, "solved" if x is not None else "no solution", t0, 0)
        self._x = res.x if res.ok else None
        return res


NATIVE = {c.name: c for c in (DaqpSolver, ProxqpSolver, OsqpSolver, QuadprogSolver, ClarabelSolver, PiqpSolver)}


@functools.cache
def _qpsolvers_installed() -> tuple[str, ...]:
    import qpsolvers

    return tuple(sorted(qpsolvers.available_solvers))


def available_solvers() -> list[str]:
    """Every name ``make_solver`` accepts: native wrappers, other qpsolvers backends, and
    ``qpsolvers:<name>`` for each installed backend."""
    inst = _qpsolvers_installed()
    return list(NATIVE) + [s for s in inst if s not in NATIVE] + [f"qpsolvers:{s}" for s in inst]


def make_solver(name: str, tolerance: float = 1e-9) -> QpSolver:
    """A fresh solver instance by name; an unknown name is an InputError listing the known ones."""
    if name in NATIVE:
        solver = NATIVE[name](tolerance)
        return solver if name in EXACT else Whitened(solver)
    backend = name.removeprefix("qpsolvers:")
    if backend in _qpsolvers_installed():
        return QpsolversSolver(backend, tolerance)
    raise InputError("qp controller config", "solver", "one of " + ", ".join(available_solvers()), repr(name))


class Whitened:
    """An iterative solver run on the whitened QP: with ``H = L Lᵀ`` and ``q̇ = L⁻ᵀ x`` the
    objective becomes ``½‖x‖² + (L⁻¹g)ᵀx`` and the box ``lb ≤ L⁻ᵀ x ≤ ub`` general rows.

    Iterative solvers stop on residuals, so their error in x is about tolerance/λ_min(H); on a
    redundant level with λ = 1e-4 that is tolerance·1e8 (0.1 rad/s at 1e-9). Whitened, H is I
    and the error in q̇ drops to about tolerance/√λ_min(H). QPs with a box are whitened, with
    their general rows (ControlProblem.constraints) if any: on tray problems with an active row
    proxqp went from 3e-2 to 5e-8 relative error and osqp to 9e-7. QPs without a box (strict
    lower levels, rows ``Z``) pass through: their whitened rows ``C L⁻ᵀ`` are ill-conditioned and
    the solvers failed more often (measured). The interior-point solvers (clarabel, piqp) stay
    inaccurate (≈0.1–0.5 relative) with an active general row on a redundant level whose H has
    β² = 1e-8 eigenvalues, whitened or not (qpsolvers' own calls too): use daqp or quadprog there.
    """

    def __init__(self, inner: QpSolver):
        self.inner = inner
        self.name = inner.name

    def reset(self) -> None:
        self.inner.reset()

    def solve(self, H, g, lb, ub, C=None, cl=None, cu=None) -> QpResult:
        from scipy.linalg import solve_triangular

        if C is not None and lb is None:  # strict lower levels' rows: measured worse whitened, pass through
            return self.inner.solve(H, g, lb, ub, C, cl, cu)
        n = g.shape[0]
        t0 = time.perf_counter_ns()
        try:
            L = np.linalg.cholesky(H)
        except np.linalg.LinAlgError:
            return QpResult(np.zeros(0), False, f"{self.name}: H not positive definite", 0.0, 0)
        T = solve_triangular(L, np.eye(n), lower=True).T  # L⁻ᵀ (upper triangular)
        rows = ([T] if lb is not None else []) + ([C @ T] if C is not None else [])
        lo = np.concatenate([p for p in (lb, cl) if p is not None])
        hi = np.concatenate([p for p in (ub, cu) if p is not None])
        prep = (time.perf_counter_ns() - t0) * 1e-3
        res = self.inner.solve(np.eye(n), T.T @ g, None, None, np.vstack(rows), lo, hi)
        x = T @ res.x if res.ok else res.x
        return res._replace(x=x, solve_us=res.solve_us + prep)
