"""Per-solver cost of one QP-SRI tick on a stream of smoothly varying tray-like problems.

n = 10 joints, the 13-row tray level (two 4-row orientation blocks with a structural zero, a
4-row translation block, a distance row), a velocity box from velocity_box with the joints
swinging near their limits so that bounds switch on and off. For each solver: median and p99
of the whole compute() [µs], split into solve (inside the solver) and assembly (everything
else: stacking, SVD, H, g, checks). The closed-form SRI law is timed on the same stream.

    /work/venv/bin/python benchmarks/bench_solvers.py [--ticks 3000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from rich.console import Console
from rich.table import Table

from cdtsqp.control.base import ControlProblem
from cdtsqp.control.factory import make_controller
from cdtsqp.control.solvers import NATIVE
from cdtsqp.limits.velocity_box import velocity_box
from cdtsqp.tasks.terms import TaskTerms


def stream(ticks: int, n: int = 10, dt: float = 0.005, seed: int = 0):
    """Smoothly varying tray-like problems (the structure stays exact at every tick)."""
    rng = np.random.default_rng(seed)
    M0, M1 = rng.standard_normal((2, 13, n)) * 0.3
    u0, u1 = rng.standard_normal((2, 2, 4))
    e0, e1 = rng.standard_normal((2, 13)) * 0.05
    q_min, q_max = -np.ones(n), np.ones(n)
    v_max = np.full(n, 1.0)
    phase = rng.uniform(0, 2 * np.pi, n)
    for k in range(ticks):
        t = k * dt
        c, s = np.cos(0.7 * t), np.sin(0.7 * t)
        M = c * M0 + s * M1
        blocks = []
        for i, r0 in enumerate((0, 4)):
            u = c * u0[i] + s * u1[i]
            u /= np.linalg.norm(u)
            blocks.append((np.eye(4) - np.outer(u, u)) @ M[r0:r0 + 4])
        tr = M[8:12].copy()
        tr[0] = 0.0
        e = c * e0 + s * e1
        terms = [TaskTerms("rel_orientation", e[0:4], blocks[0], 1.0, 1.0, 3),
                 TaskTerms("abs_orientation", e[4:8], blocks[1], 1.0, 1.0, 3),
                 TaskTerms("abs_translation", e[8:12], tr, 1.0, 1.0, 3),
                 TaskTerms("rel_distance", e[12:13], M[12:13], 1.0, 1.0, 1)]
        q = 0.98 * np.sin(0.5 * t + phase)  # joints swing close to their limits
        lb, ub = velocity_box(q, q_min, q_max, v_max, dt, 0.5)
        yield ControlProblem([terms], lb, ub)


def measure(ctrl, problems) -> tuple[np.ndarray, np.ndarray, int]:
    total, solve = np.empty(len(problems)), np.empty(len(problems))
    fb = 0
    for i, p in enumerate(problems):
        t0 = time.perf_counter_ns()
        cmd = ctrl.compute(p)
        total[i] = (time.perf_counter_ns() - t0) * 1e-3
        solve[i] = cmd.solve_us
        fb += cmd.fallback
    return total, solve, fb


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=3000)
    ap.add_argument("--warmup", type=int, default=200)
    args = ap.parse_args()
    problems = list(stream(args.ticks + args.warmup))
    ref = make_controller("ref", {"type": "qp", "solver": "quadprog", "shortcut": False})
    refs = [ref.compute(p).qdot for p in problems]
    active = np.mean([np.sum(np.isclose(q, p.lb) | np.isclose(q, p.ub)) for q, p in zip(refs, problems)])

    from scipy.linalg import lapack

    A = problems[0].levels[0][0].N
    A13 = np.vstack([t.N for t in problems[0].levels[0]])
    svd_us = np.empty(2000)
    for i in range(svd_us.size):
        t0 = time.perf_counter_ns()
        lapack.dgesvd(A13, compute_uv=1, full_matrices=0)
        svd_us[i] = (time.perf_counter_ns() - t0) * 1e-3
    rows = [("calibration: one 13×10 SVD", svd_us, np.zeros_like(svd_us), 0, float("nan"))]
    del A
    cf = make_controller("cf", {"type": "closed_form", "inversion": "sri"})
    tot, _, _ = measure(cf, problems)
    tot = tot[args.warmup:]
    rows.append(("closed_form sri", tot, np.zeros_like(tot), 0, float("nan")))
    for name in list(NATIVE) + ["qpsolvers:daqp", "qpsolvers:quadprog"]:
        ctrl = make_controller(name, {"type": "qp", "damping": "sri", "solver": name, "shortcut": False})
        tot, sol, fb = measure(ctrl, problems)
        err = max(np.max(np.abs(ctrl.compute(p).qdot - r)) for p, r in zip(problems[-200:], refs[-200:]))
        rows.append((f"qp sri {name}", tot[args.warmup:], sol[args.warmup:], fb, err))

    table = Table(title=f"one tick, n=10, 13 rows, {args.ticks} ticks, {active:.1f} bounds active on average [µs]")
    for col in ("controller", "total med", "total p99", "solve med", "solve p99", "assembly med", "fallbacks",
                "max |q̇ − quadprog| (last 200)"):
        table.add_column(col, justify="right" if col != "controller" else "left")
    for name, tot, sol, fb, err in rows:
        asm = tot - sol
        table.add_row(name, f"{np.median(tot):.1f}", f"{np.percentile(tot, 99):.1f}", f"{np.median(sol):.1f}",
                      f"{np.percentile(sol, 99):.1f}", f"{np.median(asm):.1f}", str(fb),
                      "" if np.isnan(err) else f"{err:.1e}")
    Console(width=170).print(table)


if __name__ == "__main__":
    main()
