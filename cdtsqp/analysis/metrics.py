"""The comparison metrics of one run, recomputed from its RunLog alone (so from its recording too).

One row per controller in ``compare`` reports: time to converge and steady-state error per task,
min σ_min, max |q̇|, mechanical-stop events, limit violations, fallbacks, tick time. Everything
is a pure function of the log: the metrics of a run and of its recording read back are equal.

Definitions (also printed in every report):
- converge time: the first tick after which ‖e‖ ≤ tolerance until the end [s]; None = never.
  Objectives (priority-2 tasks without a tolerance) have none.
- steady-state error: the median of ‖e‖ over the last STEADY_FRACTION of the ticks (≥ 1 tick),
  in the task's unit; the median ignores the odd noisy tick of a MuJoCo run.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from cdtsqp.run.runlog import RunLog, RunMeta
from cdtsqp.run.summary import summarize

STEADY_FRACTION = 0.1  # share of the run, at its end, that counts as steady state  [1]



def _f(x: Any) -> float | None:
    """A finite float, or None."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


@dataclass(frozen=True)
class TaskMetrics:
    """One task of one run."""

    name: str
    unit: str  # unit of ‖e‖
    tolerance: float | None  # None for an objective (no tolerance)
    converge_time: float | None  # [s]; None = did not converge (or an objective)
    steady_state_error: float | None  # median ‖e‖ over the steady-state window, task unit
    final_error: float | None  # ‖e‖ at the last tick, task unit


@dataclass(frozen=True)
class RunMetrics:
    """One controller's row of a comparison."""

    controller: str
    simulator: str
    ticks: int
    converged: bool  # every task with a tolerance converged
    converge_time: float | None  # [s] the slowest task's; None if one did not converge
    tasks: tuple[TaskMetrics, ...]
    sigma_min_min: float | None  # [unit of N] smallest intrinsic σ_min of the main level
    sigma_min_median: float | None  # [unit of N]
    qdot_max: float | None  # [rad/s] largest |q̇_j| over joints and ticks
    stop_events: int  # False→True transitions of at_stop, all joints
    joints_at_stops: tuple[str, ...]  # joints that hit a stop at least once
    position_violations: int  # [joint-ticks] commands taking a joint (further) past its range, > 1e-9 rad
    max_penetration: float | None  # [rad] farthest the measured q was outside its range
    velocity_violations: int  # [joint-ticks] |q̇| > v_max + 1e-9 rad/s
    fallbacks: int  # [ticks] the safe fallback command was used
    solver_failures: int  # [ticks] solver status not "ok"
    tick_us_median: float | None  # [µs]
    tick_us_p99: float | None  # [µs]
    stopped: str | None  # why the run stopped early, or None
    # per constraint: min margin, ticks active / violated, enforced (cdtsqp/run/constraint_summary.py)
    constraints: tuple = ()
    position_violation_ticks: int = 0  # [ticks] with at least one position violation
    velocity_violation_ticks: int = 0  # [ticks] with at least one velocity violation

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["constraints"] = {c.name: {k: v for k, v in asdict(c).items() if k != "name"} for c in self.constraints}
        d["tasks"] = {t.name: {k: v for k, v in asdict(t).items() if k != "name"} for t in self.tasks}
        d["joints_at_stops"] = list(self.joints_at_stops)
        return d


def task_unit(meta: RunMeta, name: str) -> str:
    """Unit of a task's error norm (:meth:`RunMeta.task_unit`)."""
    return meta.task_unit(name)


def scenario_units(scenario) -> dict[str, str]:
    """Unit of ‖e‖ for every task of a Scenario (each task's own ``unit``)."""
    return {t.name: t.unit for t in scenario.tasks}


def steady_window(ticks: int) -> slice:
    """The ticks that count as steady state: the last STEADY_FRACTION of them (≥ 1)."""
    k = max(1, int(math.ceil(STEADY_FRACTION * ticks)))
    return slice(max(0, ticks - k), ticks)


def steady_state(values: np.ndarray) -> float | None:
    """Median of a per-tick series over the steady-state window (None when empty/non-finite)."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return None
    w = v[steady_window(v.shape[0])]
    w = w[np.isfinite(w)]
    return _f(np.median(w)) if w.size else None


def run_metrics(log: RunLog, stopped: str | None = None, units: dict[str, str] | None = None) -> RunMetrics:
    """The comparison row of one run (pure function of the log)."""
    s = summarize(log)
    m = log.meta
    tasks = []
    for j, ts in enumerate(s.tasks):
        tol = ts.tolerance if math.isfinite(ts.tolerance) else None
        unit = (units or {}).get(ts.name) or task_unit(m, ts.name)
        tasks.append(TaskMetrics(
            name=ts.name, unit=unit, tolerance=tol,
            converge_time=ts.converge_time if (tol is not None and ts.converged) else None,
            steady_state_error=steady_state(log.err[:, j]) if log.ticks else None,
            final_error=ts.final_error))
    scored = [t for t in tasks if t.tolerance is not None]
    converged = bool(scored) and all(t.converge_time is not None for t in scored) and log.ticks > 0
    sig = np.asarray(log.sigma_min)
    sig = sig[np.isfinite(sig)]
    if stopped is None:
        errs = [e.text for e in log.events if e.level == "error"]
        stopped = errs[0] if errs else None
    return RunMetrics(
        controller=m.controller, simulator=m.simulator, ticks=log.ticks, converged=converged,
        converge_time=max(t.converge_time for t in scored) if converged else None,
        tasks=tuple(tasks),
        sigma_min_min=s.sigma_min_min, sigma_min_median=_f(np.median(sig)) if sig.size else None,
        qdot_max=s.qdot_max, stop_events=s.stop_events_total,
        joints_at_stops=tuple(j for j, c in s.stop_events.items() if c),
        position_violations=s.position_violations_total,
        max_penetration=getattr(s, "max_penetration", None),
        velocity_violations=s.velocity_violations_total,
        fallbacks=s.fallbacks, solver_failures=s.solver_failures,
        tick_us_median=s.tick_us_median, tick_us_p99=s.tick_us_p99, stopped=stopped,
        constraints=s.constraints,
        position_violation_ticks=s.position_violation_ticks, velocity_violation_ticks=s.velocity_violation_ticks)


def csv_header(rows: list[RunMetrics]) -> list[str]:
    """Column names (with units) of metrics.csv for these rows."""
    names: list[tuple[str, str]] = []
    for r in rows:
        for t in r.tasks:
            if (t.name, t.unit) not in names:
                names.append((t.name, t.unit))
    cols = ["controller", "simulator", "ticks", "converged", "converge time [s]"]
    for n, u in names:
        cols += [f"{n}: converge time [s]", f"{n}: steady-state error [{u}]", f"{n}: final error [{u}]"]
    cons: list[tuple[str, str]] = []
    for r in rows:
        cons += [(c.name, c.unit) for c in r.constraints if (c.name, c.unit) not in cons]
    tail = [col for n, u in cons for col in (f"{n}: min margin [{u}]", f"{n}: violated [ticks]")]
    return cols + ["min sigma_min [1]", "median sigma_min [1]", "max |qdot| [rad/s]", "stop events",
                   "position violations [ticks]", "position violations [joint-ticks]", "max penetration [rad]",
                   "velocity violations [ticks]", "velocity violations [joint-ticks]",
                   "fallbacks [ticks]",
                   "solver failures [ticks]", "tick median [us]", "tick p99 [us]"] + tail


def csv_row(r: RunMetrics, header: list[str]) -> list[Any]:
    """One metrics.csv row in the order of ``header`` (empty cell = none / not applicable)."""
    by_task = {t.name: t for t in r.tasks}
    vals: dict[str, Any] = {
        "controller": r.controller, "simulator": r.simulator, "ticks": r.ticks,
        "converged": r.converged, "converge time [s]": r.converge_time,
        "min sigma_min [1]": r.sigma_min_min, "median sigma_min [1]": r.sigma_min_median,
        "max |qdot| [rad/s]": r.qdot_max, "stop events": r.stop_events,
        "position violations [ticks]": r.position_violation_ticks,
        "position violations [joint-ticks]": r.position_violations, "max penetration [rad]": r.max_penetration,
        "velocity violations [ticks]": r.velocity_violation_ticks,
        "velocity violations [joint-ticks]": r.velocity_violations, "fallbacks [ticks]": r.fallbacks,
        "solver failures [ticks]": r.solver_failures, "tick median [us]": r.tick_us_median,
        "tick p99 [us]": r.tick_us_p99}
    for c in r.constraints:
        vals[f"{c.name}: min margin [{c.unit}]"] = c.min_margin
        vals[f"{c.name}: violated [ticks]"] = c.ticks_violated
    for col in header:
        if col in vals:
            continue
        if ": " in col and col.split(": ", 1)[0] in by_task:
            t = by_task[col.split(": ", 1)[0]]
            kind = col.split(": ", 1)[1]
            vals[col] = (t.converge_time if kind.startswith("converge") else
                         t.steady_state_error if kind.startswith("steady") else t.final_error)
    return ["" if vals.get(c) is None else vals[c] for c in header]
