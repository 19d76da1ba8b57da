"""When the box and the constraint rows cannot all hold: relax the rows, never the box.

The velocity box (docs/design.md §5.3) is never empty and stays hard: it is the robot's own
limits. General rows ``lower ≤ C q̇ ≤ upper`` (collision and CDTS dampers, §5.7) can conflict
with it or with each other — a start already inside a bound asks for a rate out of it that the
box may not allow. Then the rows that may give way (``LinearConstraint.relax``: the velocity
dampers; other rows stay hard and their infeasibility gives the fallback, §5.5) are relaxed
lexicographically, in two solves:

1. the smallest relaxation: ``min ½‖s‖² + ½ ε‖q̇‖²  s.t.  lb ≤ q̇ ≤ ub,  s ≥ 0,
   lower_i − s_i ≤ C_i q̇ ≤ upper_i + s_i`` (always feasible: s large enough admits any q̇ in
   the box; ε = EPS_Q makes it strictly convex), s in the rows' units;
2. the tick's own QP with every row widened by its s_i (plus RELAX_SLACK·‖C_i‖₁, the first
   solve's tolerance): the task is served as well as it can be among the least-violating q̇.

The command carries the status ``RELAXED``; the widened rows bind the lower levels of a strict QP
and the final check.
"""

from __future__ import annotations

import numpy as np

from cdtsqp.control.solvers import QpResult, QpSolver
from cdtsqp.limits.constraint import StackedRows

RELAXED = "relaxed"  # the status of a tick whose rows were relaxed (counted by the run summary)
EPS_Q = 1e-6  # weight of ‖q̇‖² in the first solve, against ‖s‖²  [1]
RELAX_SLACK = 1e-7  # widening beyond the slack found, per joint  [rad/s]


def least_relaxation(solver: QpSolver, lb: np.ndarray, ub: np.ndarray, rows: StackedRows) -> tuple[QpResult, StackedRows]:
    """Solve 1. above with ``solver``; returns its result and the rows widened by the slacks."""
    n, m = lb.shape[0], rows.C.shape[0]
    soft = rows.relax if rows.relax is not None else np.zeros(m, dtype=bool)
    H = np.diag(np.concatenate([np.full(n, EPS_Q), np.ones(m)]))
    lo_f, up_f = np.isfinite(rows.lower), np.isfinite(rows.upper)
    eye = np.eye(m) * soft[:, None]  # a hard row gets no slack
    C = np.vstack([np.hstack([rows.C[lo_f], eye[lo_f]]), np.hstack([rows.C[up_f], -eye[up_f]])])
    cl = np.concatenate([rows.lower[lo_f], np.full(int(up_f.sum()), -np.inf)])
    cu = np.concatenate([np.full(int(lo_f.sum()), np.inf), rows.upper[up_f]])
    lbz = np.concatenate([lb, np.zeros(m)])
    ubz = np.concatenate([ub, np.where(soft, np.inf, 0.0)])
    res = solver.solve(H, np.zeros(n + m), lbz, ubz, np.ascontiguousarray(C), cl, cu)
    if not res.ok:
        return res, rows
    s = np.where(soft, np.maximum(res.x[n:], 0.0) + RELAX_SLACK * rows.scale, 0.0)
    widened = rows._replace(lower=rows.lower - s, upper=rows.upper + s)
    return res._replace(x=res.x[:n].copy(), status=RELAXED), widened
