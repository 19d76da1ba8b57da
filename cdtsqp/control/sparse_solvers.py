"""The sparse-input QP solvers (osqp, clarabel): dense H and C written into fixed CSC patterns.

Each is set up once per problem structure, then updated and solved, warm-started (docs/design.md
§5.6). ``make_solver`` (cdtsqp/control/solvers.py) runs them on the whitened QP.
"""

from __future__ import annotations

import time

import numpy as np

from cdtsqp.control.solver_base import QpResult, _key, _Stateful

BIG_IPM = 1e9  # stand-in for ±inf in clarabel, whose interior point scaling dislikes 1e20  [rad/s]


def _triu_pattern(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Dense upper triangle in CSC order: (rows, cols, indptr)."""
    cols = np.concatenate([np.full(j + 1, j) for j in range(n)])
    rows = np.concatenate([np.arange(j + 1) for j in range(n)])
    indptr = np.concatenate([[0], np.cumsum(np.arange(1, n + 1))])
    return rows, cols, indptr


def _stack_pattern(n: int, box: bool, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSC pattern of [I (if box); C (dense m×n)]: (rows, cols, indptr)."""
    rows, cols = [], []
    for j in range(n):
        if box:
            rows.append([j])
            cols.append([j])
        rows.append(np.arange(m) + (n if box else 0))
        cols.append(np.full(m, j))
    per = (1 if box else 0) + m
    return np.concatenate(rows), np.concatenate(cols), np.arange(n + 1) * per


class _Sparse(_Stateful):
    """Shared data layout of the sparse-input solvers (osqp, clarabel): dense patterns in CSC."""

    def _patterns(self, n: int, box: bool, m: int):
        import scipy.sparse as spa

        self._pr, self._pc, pp = _triu_pattern(n)
        self._ar, self._ac, ap = _stack_pattern(n, box, m)
        self._Afull = np.zeros(((n if box else 0) + m, n))
        if box:
            self._Afull[:n] = np.eye(n)
        P = spa.csc_matrix((np.zeros(self._pr.size), self._pr, pp), shape=(n, n))
        A = spa.csc_matrix((np.zeros(self._ar.size), self._ar, ap), shape=self._Afull.shape)
        return P, A

    def _data(self, H, C, box: bool):
        n = H.shape[0]
        if C is not None:
            self._Afull[(n if box else 0):] = C
        return H[self._pr, self._pc], self._Afull[self._ar, self._ac]


class OsqpSolver(_Sparse):
    """osqp.OSQP: setup once with dense CSC patterns, then update(q, l, u, Px, Ax) + solve."""

    name = "osqp"

    def solve(self, H, g, lb, ub, C=None, cl=None, cu=None) -> QpResult:
        import osqp

        key = _key(g, lb, C)
        box = lb is not None
        l = np.concatenate([p for p in (lb, cl) if p is not None])
        u = np.concatenate([p for p in (ub, cu) if p is not None])
        t0 = time.perf_counter_ns()
        if key != self._key:
            P, A = self._patterns(g.shape[0], box, key[2])
            P.data[:], A.data[:] = self._data(H, C, box)
            s = osqp.OSQP()
            s.setup(P, g, A, l, u, eps_abs=self.tolerance, eps_rel=self.tolerance, warm_starting=True,
                    polishing=False, verbose=False, max_iter=20000, adaptive_rho=True)
            self._s, self._key = s, key
        else:
            Px, Ax = self._data(H, C, box)
            self._s.update(q=g, l=l, u=u, Px=Px, Ax=Ax if C is not None else None)
        res = self._s.solve(raise_error=False)
        ok = res.info.status_val == osqp.SolverStatus.OSQP_SOLVED
        return self._done(res.x, ok, str(res.info.status), t0, res.info.iter)


CLARABEL_MIN_TOL = 1e-9  # below it clarabel stalls (InsufficientProgress) on ~1 % of tray QPs  [1]


class ClarabelSolver(_Sparse):
    """clarabel.DefaultSolver: built once (presolve off so data may be updated), then update + solve.

    Constraints as ``[I; −I; C; −C] x + s = [ub; −lb; cu; −cl]``, s ≥ 0.
    """

    name = "clarabel"

    def solve(self, H, g, lb, ub, C=None, cl=None, cu=None) -> QpResult:
        import clarabel

        key = _key(g, lb, C)
        box = lb is not None
        Ct = None if C is None else np.vstack([C, -C])
        b = np.clip(np.concatenate([p for p in (ub, None if lb is None else -lb, cu, None if cl is None else -cl)
                                    if p is not None]), -BIG_IPM, BIG_IPM)
        if box:  # [I; −I] as the "C" of a box-free pattern keeps one layout for both cases
            Ct = np.vstack([np.eye(g.shape[0]), -np.eye(g.shape[0])] + ([] if Ct is None else [Ct]))
        t0 = time.perf_counter_ns()
        if key != self._key:
            P, A = self._patterns(g.shape[0], False, Ct.shape[0])
            P.data[:], A.data[:] = self._data(H, Ct, False)
            st = clarabel.DefaultSettings()
            st.verbose, st.presolve_enable, st.input_sparse_dropzeros = False, False, False
            tol = max(self.tolerance, CLARABEL_MIN_TOL)
            st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = tol
            st.tol_ktratio = max(tol, 1e-10)
            self._s = clarabel.DefaultSolver(P, g, A, b, [clarabel.NonnegativeConeT(b.shape[0])], st)
            self._key = key
        else:
            Px, Ax = self._data(H, Ct, False)
            self._s.update(P=Px, q=g, A=Ax, b=b)
        sol = self._s.solve()
        ok = sol.status in (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved)
        return self._done(np.asarray(sol.x), ok, str(sol.status), t0, sol.iterations)
