"""`cdtsqp bench`: the dual-Panda tick with collision constraints against the same tick without.

tasks/panda_swap.yaml (every capsule of arm 1 against every capsule of arm 2, 121 pairs, active
within 12 cm) under its QP controller: the closed-loop run with the constraint gives the
configurations; then, on those Θ in order, the ControlStep with the constraint and one without are
timed tick by tick, interleaved, so both see the same load. Reported: median / p99 [µs] of both,
the ratio of the medians, the median number of active pairs (rows passed to the QP) and the
median cost of the constraint's rows alone. Only ticks with at least ``min_active`` active pairs
are counted.
"""

from __future__ import annotations

import gc
import time

import numpy as np

from cdtsqp.data import TASKS_DIR
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.sim import make_simulator

SPEC = "panda_swap.yaml"


def _stat(us: np.ndarray) -> dict[str, float]:
    return {"median": float(np.median(us)), "p99": float(np.percentile(us, 99))} if us.size else {}


def constraint_bench(ticks: int = 2000, warmup: int = 200, min_active: int = 10) -> dict:
    """Tick with and without the arm–arm capsule constraint (module docstring); a JSON-able dict."""
    s = load_scenario(TASKS_DIR / SPEC)
    name = next(n for n, c in s.spec.controllers.items() if c.type == "qp")
    k = s.constraints[0]
    step = s.control_step(name)
    sim = make_simulator(s.robot, {"type": "kinematic"})
    theta = sim.reset(s.theta0)
    path, active = [], []
    for i in range(ticks + warmup):  # the configurations of the constrained run (looped past its end)
        if i % s.ticks == 0:
            step.reset()
            theta = sim.reset(s.theta0)
        path.append(theta)
        res = step(theta)
        active.append(int(np.count_nonzero(k.margins < k.damper.influence)))
        theta = sim.step(res.command.qdot, s.dt)
    active = np.array(active)
    cons = list(s.constraints)
    with_c = s.control_step(name)
    s.constraints.clear()
    without = s.control_step(name)
    s.constraints.extend(cons)
    clock = time.perf_counter_ns
    t_with, t_without, t_rows = (np.empty(len(path)) for _ in range(3))
    for i in np.argsort(-active)[:20]:  # compile every path of the constrained tick before timing
        with_c(path[i])
        without(path[i])
    with_c.reset()
    without.reset()
    gc.collect()
    for i, th in enumerate(path):
        if i % s.ticks == 0:
            with_c.reset()
            without.reset()
        t0 = clock()
        res = with_c(th)
        t1 = clock()
        without(th)
        t2 = clock()
        k.rows(res.cdts, th)
        t3 = clock()
        t_with[i], t_without[i], t_rows[i] = (t1 - t0) * 1e-3, (t2 - t1) * 1e-3, (t3 - t2) * 1e-3
    keep = np.arange(len(path)) >= warmup
    keep &= active >= min_active
    a, b = t_with[keep], t_without[keep]
    return {"spec": SPEC, "controller": name, "pairs": len(k.entries), "ticks": int(keep.sum()),
            "min_active": min_active, "active_pairs_median": float(np.median(active[keep])) if keep.any() else 0.0,
            "with": _stat(a), "without": _stat(b), "rows": _stat(t_rows[keep]),
            "ratio_median": float(np.median(a) / np.median(b)) if keep.any() else None}
