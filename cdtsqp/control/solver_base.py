"""What every QP solver wrapper shares: the result type, the interface, and the set-up-once state.

The wrappers themselves are in cdtsqp/control/solvers.py (active-set and dense) and
cdtsqp/control/sparse_solvers.py (osqp, clarabel); docs/design.md §5.6 says why each keeps
its workspace across ticks.
"""

from __future__ import annotations

import time
from typing import NamedTuple, Protocol

import numpy as np

from cdtsqp.control.assembly import all_finite


class QpResult(NamedTuple):
    """One solve: x is only meaningful when ok."""

    x: np.ndarray
    ok: bool  # solved, and x finite
    status: str  # the solver's own status string
    solve_us: float  # wall time of update + solve (setup on the first call)  [µs]
    iterations: int


class QpSolver(Protocol):
    name: str

    def solve(
        self,
        H: np.ndarray,
        g: np.ndarray,
        lb: np.ndarray | None,
        ub: np.ndarray | None,
        C: np.ndarray | None = None,
        cl: np.ndarray | None = None,
        cu: np.ndarray | None = None,
    ) -> QpResult: ...

    def reset(self) -> None: ...


def _finite(x: np.ndarray) -> bool:
    return all_finite(x) if x.ndim == 1 else bool(np.isfinite(x).all())


def _key(g, lb, C) -> tuple:
    return (g.shape[0], lb is not None, 0 if C is None else C.shape[0])


class _Stateful:
    """Common part: remembers the problem structure and re-sets-up when it changes."""

    name = "?"

    def __init__(self, tolerance: float = 1e-9):
        self.tolerance = tolerance
        self._key: tuple | None = None

    def reset(self) -> None:
        self._key = None

    def _done(self, x, ok: bool, status: str, t0: int, it: int, fresh: bool = False) -> QpResult:
        """The result; x is copied unless ``fresh`` (a new float64 array nobody else holds):
        some solvers return views of their workspace, which the next solve overwrites."""
        us = (time.perf_counter_ns() - t0) * 1e-3
        if x is not None and not fresh:
            x = np.array(x, dtype=float)
        ok = bool(ok) and x is not None and _finite(x)
        if not ok:
            self._key = None  # a failed workspace is not reused
        return QpResult(x if x is not None else np.zeros(0), ok, status, us, int(it))
