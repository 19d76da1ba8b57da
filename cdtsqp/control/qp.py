"""The QP path: the paper's damped laws as a QP with hard joint limits, soft or strict priorities
(docs/design.md §5.3–5.6).

One level's QP, on the weighted stack ``A = [√w_k N_k]``, ``b = [√w_k K_k e_k]``:

    min ½‖A q̇ − b‖² + ½ q̇ᵀ D q̇   s.t.  lb ≤ q̇ ≤ ub,  cl ≤ C q̇ ≤ cu,    i.e.  H = AᵀA + D,  g = −Aᵀb,

with D = λ²I (dls), λ_SRI² v_min v_minᵀ + β²I (sri, λ_SRI by eq. (11)) or 0 (none); unconstrained,
its optimum is the closed-form DLS / SRI law (§5.4). Soft: every level in one QP, level-1 weights
times χ and 1 − χ (eq. (9)). Strict: levels in sequence, level ℓ > 0 as ``q̇ = q̇_prev + Z y`` in the
null space of the levels above, its box and rows relaxed to contain y = 0 and widened by
STRICT_SLACK, with the regulariser ``ε₁ I + ε₂ W Wᵀ`` where H would be singular (§5.3).

Shortcut (``QpConfig.shortcut``, §5.4): when the unconstrained optimum satisfies the box and every
row with a margin, no solver runs; two strict levels without rows, and one soft DLS / SRI level,
are one compiled call (cdtsqp/control/strict_qp.py), with the compiled active set where a level
leaves the box. ``reference=True`` always takes the solver path written here, the reference the
compiled one is tested against. A failed, non-finite or infeasible solution is never returned: the
configured fallback is (§5.6); rows that may give way are relaxed first (control/relax.py, §5.7).
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from cdtsqp.control.assembly import LevelStack, all_finite, valid_box
from cdtsqp.control.base import Command, ControlProblem, check_levels, zero_command
from cdtsqp.control.config import QpConfig
from cdtsqp.control.damping import LevelWork, add_damping, level_work
from cdtsqp.control.inversions import (
    Dls,
    Sri,
    apply_inverse,
    intrinsic_index,
    singular_values,
    svd,
)
from cdtsqp.control.jacobi import WarmSvd
from cdtsqp.control.optimum import (  # noqa: F401 - SHORTCUT_MARGIN: re-exported, part of the QP's policy
    BOUND_TOL,
    EPS_NULL,
    EPS_REG,
    SHORTCUT_MARGIN,
    STRICT_SLACK,
    admissible,
    fused_optimum,
    optimum_from_cholesky,
    optimum_from_svd,
)
from cdtsqp.control.relax import RELAXED, least_relaxation
from cdtsqp.control.solvers import DaqpSolver, QpResult, QpSolver, make_solver
from cdtsqp.control.strict_qp import box_level, compiled_levels, strict_shortcut
from cdtsqp.errors import InputError
from cdtsqp.limits.constraint import (
    StackedRows,
    rows_inside,
    stack_rows,
    worst_violation,
)
from cdtsqp.tasks.terms import TaskTerms

BAD_BOX = "invalid velocity box (need lb ≤ ub, shape (n,))"
RELAX_LEVEL = -1  # the solver slot of the relaxed QP (control/relax.py)


def _marked(cmd: Command, status: str) -> Command:
    """A solved command keeps the status RELAXED when its rows were relaxed (the summary counts it)."""
    return cmd._replace(status=RELAXED) if status == RELAXED and not cmd.fallback else cmd


class QpController:
    """Soft or strict prioritised QP on a stateful solver (one per level, warm-started)."""

    uses_bounds = True  # reads ControlProblem.lb/ub
    uses_constraints = True  # enforces ControlProblem.constraints (general rows lower ≤ C q̇ ≤ upper)
    weighted = True  # rows scaled by √w: the least-squares form of Σ w‖N q̇ − K e‖²

    def __init__(self, name: str, config: QpConfig, solver_factory: Callable[[], QpSolver] | None = None,
                 reference: bool = False):
        self.name = name
        self.config = config
        self.reference = reference  # True: strict levels and active bounds always through the Python path below (the reference)
        self.shortcut_ticks = 0  # strict ticks solved without a solver (cdtsqp/control/strict_qp.py)
        self.active_set_ticks = 0  # ticks with an active bound solved by the compiled active set (same module)
        self.method = config.method()  # None, Dls or Sri
        self._factory = solver_factory or (lambda: make_solver(config.solver, config.tolerance))
        self._fallback = Dls(config.lambda_)
        m = self.method
        # H is singular on a redundant level without damping, or with SRI's β = 0: regularised
        self._needs_reg = m is None or (isinstance(m, Sri) and m.beta == 0)
        # one DLS or SRI level: its unconstrained optimum is one compiled call (optimum.fused_optimum)
        self._fused = config.shortcut and isinstance(m, (Dls, Sri)) and not self._needs_reg
        self.reset()

    def reset(self) -> None:
        self._solvers: dict[int, QpSolver] = {}
        self._stacks: dict[int, LevelStack] = {}
        self._H: dict[int, LevelWork] = {}
        self._svd = WarmSvd()  # the first level's SVD, seeded by the previous tick's

    # -- pieces -------------------------------------------------------------------------------
    def _solver(self, level: int) -> QpSolver:
        if level not in self._solvers:
            self._solvers[level] = self._factory()
        return self._solvers[level]

    def _run(self, level: int, H, g, lb, ub, C=None, cl=None, cu=None, cond: float = math.inf) -> QpResult:
        """The level's solver; an exception (some raise on bad data, clarabel panics) is a failure.
        ``cond`` (an upper bound of cond(H), inf if unknown) goes to daqp, which then may skip
        its refinement step."""
        solver = self._solver(level)
        try:
            if cond < math.inf and isinstance(solver, DaqpSolver):
                return solver.solve(H, g, lb, ub, C, cl, cu, cond=cond)
            return solver.solve(H, g, lb, ub, C, cl, cu)
        except (KeyboardInterrupt, SystemExit):
            raise
        except BaseException as exc:  # noqa: BLE001 - pyo3 panics derive from BaseException
            solver.reset()
            return QpResult(np.zeros(0), False, f"{solver.name} raised {type(exc).__name__}: {exc}", 0.0, 0)

    def _stack(self, level: int) -> LevelStack:
        stack = self._stacks.get(level)
        if stack is None:
            stack = self._stacks[level] = LevelStack()
        return stack

    def _damping(self, s: np.ndarray, Vt: np.ndarray | None, d: int, w: LevelWork,
                 null_reg: bool = True) -> tuple[float, float, tuple, float]:
        """D (and the regulariser) added to ``w.H`` (cdtsqp/control/damping.py ``add_damping``)."""
        return add_damping(self.method, s, Vt, d, w, null_reg)

    def _work(self, key: int, k: int) -> LevelWork:
        w = self._H.get(key)
        if w is None or w.H.shape[0] != k:
            w = self._H[key] = level_work(k)
        return w

    @staticmethod
    def _scales(level: int, terms: list[TaskTerms], chi: float) -> list[float] | None:
        if level == 1 and len(terms) == 2:
            return [chi, 1.0 - chi]
        return None

    # -- the tick -----------------------------------------------------------------------------
    def compute(self, problem: ControlProblem) -> Command:
        check_levels(problem, max_secondary=None)
        lb, ub = problem.lb, problem.ub
        levels = [lv for lv in problem.levels if lv]
        n = levels[0][0].N.shape[1]
        if not (lb.ndim == ub.ndim == 1 and lb.shape[0] == n and valid_box(lb, ub)):  # (NaN bounds fail too)
            return self._finish_fallback(None, None, lb, ub, n, BAD_BOX)
        rows = None
        if problem.constraints:
            try:
                rows = stack_rows(problem.constraints, n)
            except InputError as exc:
                return self._finish_fallback(None, None, lb, ub, n, f"invalid constraint rows: {exc}")
        if self.config.priority == "soft" or len(levels) == 1:
            return self._soft(levels, problem, lb, ub, n, rows)
        first, filled = None, ()
        if rows is None and len(levels) == 2 and self.config.shortcut and not self.reference:
            cmd, filled = strict_shortcut(self, levels, problem.chi, lb, ub)
            if isinstance(cmd, Command):
                return cmd
            first = cmd  # level 0 solved by the kernel (or None): the solver path goes on from there
        return self._strict(levels, problem, lb, ub, n, rows, first, filled)

    def _soft(self, levels, problem, lb, ub, n, rows: StackedRows | None) -> Command:
        if len(levels) == 1:
            terms, scale = levels[0], None
        else:
            terms, scale = [], []
            for ell, lv in enumerate(levels):
                sc = self._scales(ell, lv, problem.chi)
                terms.extend(lv)
                scale.extend(sc if sc is not None else [1.0] * len(lv))
        stack = self._stack(0)
        A, b, _ = stack.fill(terms, weighted=True, scale=scale)
        if not stack.finite():
            return self._finish_fallback(None, None, lb, ub, n, "non-finite task terms")
        if len(levels) == 1:
            A0, b0, dof0 = A, b, stack.raw_dof
        else:
            m0 = sum(t.N.shape[0] for t in levels[0])
            A0, b0, dof0 = A[:m0], b[:m0], sum(t.dof for t in levels[0] if t.weight > 0)
        # the shortcut's three routes to −H⁻¹g (cdtsqp/control/optimum.py): fused (one DLS / SRI level),
        # from the SVD made for D (one level with the regulariser), from a Cholesky solve (a merged stack)
        fused = self._fused and len(levels) == 1
        if fused:
            x, sigma_min, lam = fused_optimum(self._svd, A0, dof0, self.method, b)
            if admissible(x, lb, ub, rows):
                return Command(x, sigma_min, lam, "ok", False, 0.0, 0)
            if rows is None and compiled_levels(self):  # a bound active: the compiled active set
                cmd = box_level(self, A0, b0, dof0, lb, ub)
                if cmd is not None:
                    return cmd
        d0 = intrinsic_index(dof0, A0.shape[0], n)
        needs_reg = self._needs_reg
        if isinstance(self.method, Sri) or (needs_reg and len(levels) == 1):
            U0, s, Vt = self._svd(A0)
        else:  # σ_min only (for the record): singular values alone are half the cost
            U0, s, Vt = None, singular_values(A0), None
        single = Vt is not None and len(levels) == 1  # H = V diag(h) Vᵀ: the SVD gives −H⁻¹g
        if self.config.shortcut and single and not fused:  # (the fused call already tried this optimum)
            x, lam = optimum_from_svd(U0, s, Vt, b, d0, self.method)
            if admissible(x, lb, ub, rows):  # (finite and inside: _finish would return it as is)
                return Command(x, float(s[d0 - 1]), lam, "ok", False, 0.0, 0)
        w = self._work(0, n)
        np.dot(A.T, A, out=w.H)  # (BLAS syrk: exactly symmetric)
        sigma_min, lam, _, cond = self._damping(s, Vt, d0, w, null_reg=len(levels) == 1)
        if len(levels) > 1:
            cond = math.inf  # the lower levels' rows are in H too: the SVD of A0 does not bound it
        g = np.dot(A.T, b)
        g *= -1.0  # g = −Aᵀb
        if self.config.shortcut and not single and not needs_reg:
            # H ≥ λ²I or β²I: cond ≤ ≈1e8 (with ε₁ alone, −H⁻¹g would be round-off: left to the solver)
            x = optimum_from_cholesky(w.H, g)
            if x is not None and admissible(x, lb, ub, rows):
                return Command(x, sigma_min, lam, "ok", False, 0.0, 0)
        if rows is None:
            res = self._run(0, w.H, g, lb, ub, cond=cond)
        else:
            res = self._run(0, w.H, g, lb, ub, rows.C, rows.lower, rows.upper, cond=cond)
            if not res.ok and rows.relax is not None:  # rows in conflict: relax the dampers (control/relax.py)
                res, rows = self._relax(w.H, g, lb, ub, rows, res)
        if not res.ok:
            return self._finish_fallback(A0, b0, lb, ub, n, res.status, d0, res.solve_us)
        cmd = self._finish(res.x, A0, b0, lb, ub, sigma_min, lam, res.status, res.solve_us, res.iterations, d0, rows)
        return _marked(cmd, res.status)

    def _strict(self, levels, problem, lb, ub, n, rows: StackedRows | None, first: tuple | None = None,
                filled: Sequence = ()) -> Command:
        """The strict levels in sequence; ``first = (q̇₀, Z, σ_min, λ, d₀)`` is level 0 already
        solved without the solver (cdtsqp/control/strict_qp.py), else level 0 is solved here;
        ``filled``: the first levels' stacks as the shortcut already filled them this tick."""
        solve_us, iters = 0.0, 0
        qdot = None
        Z = None  # orthonormal basis of the null space of the levels above (n, k)
        sigma0 = lam0 = 0.0
        A0 = b0 = None
        d0 = 1
        status = "ok"
        relaxed = False
        for ell, lv in enumerate(levels):
            stack = self._stack(ell)
            A, b, dof = filled[ell] if ell < len(filled) else \
                stack.fill(lv, weighted=True, scale=self._scales(ell, lv, problem.chi))
            if ell > 0 and dof == 0:
                continue  # every task of this level has zero weight: nothing to solve
            if not stack.finite():
                return self._finish_fallback(A0, b0, lb, ub, n, f"non-finite task terms at level {ell}", d0, solve_us)
            if ell == 0:
                A0, b0 = A, b
                M, r = A, b
                if first is not None:
                    qdot, Z, sigma0, lam0, d0 = first
                    continue
            else:
                if Z.shape[1] == 0:
                    break  # no freedom left for the lower levels
                M = A @ Z  # (m, k): the level in the coordinates y of the remaining null space
                r = b - A @ qdot
            k = M.shape[1]
            d = intrinsic_index(dof, M.shape[0], k)
            U, s, Vt = svd(M)
            if ell == 0 and self.config.shortcut:
                x, lam = optimum_from_svd(U, s, Vt, r, d, self.method)
                if admissible(x, lb, ub, rows):  # level 0 solved without the solver
                    sigma0, lam0, d0 = float(s[d - 1]), lam, d
                    qdot, Z = x, Vt[d:].T
                    continue
            w = self._work(ell, k)
            H = w.H
            np.dot(M.T, M, out=H)
            sigma, lam, (eps1, eps2, W_reg), cond = self._damping(s, Vt, d, w)
            g = np.dot(M.T, r)
            g *= -1.0  # g = −Mᵀr
            if ell == 0:
                sigma0, lam0, d0 = sigma, lam, d
                if rows is None:
                    res = self._run(0, H, g, lb, ub, cond=cond)
                else:
                    res = self._run(0, H, g, lb, ub, rows.C, rows.lower, rows.upper, cond=cond)
                    if not res.ok and rows.relax is not None:  # relaxed rows (control/relax.py) bind the lower levels
                        res, rows = self._relax(H, g, lb, ub, rows, res)
                        relaxed = res.ok
            else:
                if eps1 > 0:  # gradient of the regulariser at y = 0: minimum-norm q̇ overall
                    zq = Z.T @ qdot
                    g += eps1 * zq
                    if W_reg is not None:
                        g += eps2 * (W_reg @ (W_reg.T @ zq))
                cl = np.minimum(lb - qdot, 0.0) - STRICT_SLACK
                cu = np.maximum(ub - qdot, 0.0) + STRICT_SLACK
                if rows is None:
                    res = self._run(ell, H, g, None, None, Z, cl, cu)
                else:  # the general rows on q̇_prev + Z y, relaxed and widened as the box rows
                    Cq = rows.C @ qdot
                    slack = STRICT_SLACK * rows.scale
                    res = self._run(ell, H, g, None, None, np.vstack([Z, rows.C @ Z]),
                                    np.concatenate([cl, np.minimum(rows.lower - Cq, 0.0) - slack]),
                                    np.concatenate([cu, np.maximum(rows.upper - Cq, 0.0) + slack]))
            solve_us += res.solve_us
            iters += res.iterations
            if not res.ok:
                return self._finish_fallback(A0, b0, lb, ub, n, f"level {ell}: {res.status}", d0, solve_us)
            status = res.status
            qdot = res.x if ell == 0 else qdot + Z @ res.x
            W = Vt[d:].T  # directions of this level's coordinates it leaves free
            Z = W if ell == 0 else Z @ W
        cmd = self._finish(qdot, A0, b0, lb, ub, sigma0, lam0, status, solve_us, iters, d0, rows)
        return _marked(cmd, RELAXED if relaxed else status)

    # -- results ------------------------------------------------------------------------------
    def _finish(self, x, A0, b0, lb, ub, sigma, lam, status, solve_us, iters, d0,
                rows: StackedRows | None = None) -> Command:
        # x clipped into the box (lb ≤ ub was checked in compute); dx = 0 unless x is outside
        # the box by more than ~1e-162, or non-finite (then dx·dx is inf or NaN)
        y = np.maximum(x, lb)
        np.minimum(y, ub, out=y)
        dx = y - x
        if dx.dot(dx) == 0.0:  # the common case: x finite and (numerically) inside the box
            if rows is not None:
                return self._check_rows(y, rows, A0, b0, lb, ub, sigma, lam, status, solve_us, iters, d0)
            return Command(y, sigma, lam, "ok", False, solve_us, iters)  # the solver's word is in fallbacks only
        n = x.shape[0]
        if not all_finite(x):
            return self._finish_fallback(A0, b0, lb, ub, n, f"non-finite solution ({status})", d0, solve_us)
        viol = float(np.maximum(lb - x, x - ub).max())  # the largest violation
        if not viol <= BOUND_TOL:
            return self._finish_fallback(A0, b0, lb, ub, n, f"solution leaves the box by {viol:.2e} ({status})", d0, solve_us)
        x = np.minimum(np.maximum(x, lb), ub)  # within BOUND_TOL: clipped into the box
        if rows is not None:
            return self._check_rows(x, rows, A0, b0, lb, ub, sigma, lam, status, solve_us, iters, d0)
        return Command(x, sigma, lam, "ok", False, solve_us, iters)

    def _check_rows(self, x, rows: StackedRows, A0, b0, lb, ub, sigma, lam, status, solve_us, iters, d0) -> Command:
        """x if it satisfies every general row to BOUND_TOL (as a per-joint change of q̇), else the fallback."""
        if rows_inside(rows.C, x, rows.lower, rows.upper, rows.scale, -BOUND_TOL):  # (one compiled pass)
            return Command(x, sigma, lam, "ok", False, solve_us, iters)
        viol, i = worst_violation(rows, x)
        if not viol <= BOUND_TOL:
            why = f"solution violates constraint {rows.names[rows.index[i]]!r} by {viol:.2e} rad/s ({status})"
            return self._finish_fallback(A0, b0, lb, ub, n=x.shape[0], why=why, d0=d0, solve_us=solve_us)
        return Command(x, sigma, lam, "ok", False, solve_us, iters)

    def _relax(self, H, g, lb, ub, rows: StackedRows, failed: QpResult) -> tuple[QpResult, StackedRows]:
        """control/relax.py: the least relaxation of the rows (its own solver), then this level's QP
        again on the widened rows (the box holds). Returns the result, status RELAXED, and those rows."""
        solver = self._solver(RELAX_LEVEL)
        try:
            first, widened = least_relaxation(solver, lb, ub, rows)
        except (KeyboardInterrupt, SystemExit):
            raise
        except BaseException as exc:  # noqa: BLE001 - as in _run
            solver.reset()
            return failed._replace(status=f"{failed.status}; relaxation raised {type(exc).__name__}"), rows
        if not first.ok:
            return failed._replace(status=f"{failed.status}; relaxation: {first.status}"), rows
        res = self._run(0, H, g, lb, ub, widened.C, widened.lower, widened.upper)
        us = failed.solve_us + first.solve_us + res.solve_us
        if not res.ok:
            return res._replace(status=f"{failed.status}; relaxed: {res.status}", solve_us=us), rows
        return res._replace(status=RELAXED, solve_us=us, iterations=res.iterations + first.iterations), widened

    def _finish_fallback(self, A0, b0, lb, ub, n, why, d0=1, solve_us=0.0) -> Command:
        if self.config.fallback == "zero" or A0 is None:
            c = zero_command(n, f"fallback zero: {why}")
            return c._replace(solve_us=solve_us)
        try:  # law (7) with DLS, clipped to the box (the general rows are not enforced)
            law = apply_inverse(A0, d0, self._fallback, b0)
            q = np.minimum(np.maximum(law.x, lb), ub)
        except Exception:  # any numerical failure of the fallback itself: stand still
            q = None
        if q is None or not all_finite(q):
            return zero_command(n, f"fallback zero (dls failed): {why}")._replace(solve_us=solve_us)
        return Command(q, law.sigma_min, law.damping, f"fallback dls: {why}", True, solve_us)
