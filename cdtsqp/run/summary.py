"""What a run achieved, in numbers: convergence per task, conditioning, limits, timing, a verdict.

``summarize`` is a pure function of a :class:`~cdtsqp.run.runlog.RunLog`, so the summary of a run and
the summary of its recording read back are equal (the recording stores float64 exactly).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from rich.table import Table
from rich.text import Text

from cdtsqp.run.anomalies import anomalies
from cdtsqp.run.constraint_summary import ConstraintSummary, constraint_summaries, constraint_warnings
from cdtsqp.run.runlog import SUCCESS_STATUSES, RunLog

LIMIT_EPS = 1e-9  # [rad], [rad/s] slack before a sample counts as a limit violation


def _f(x: float) -> float | None:
    """A float, or None where it is not finite (keeps NaN out of results and JSON)."""
    x = float(x)
    return x if math.isfinite(x) else None


def _finite_stat(a: np.ndarray, fn) -> float | None:
    a = a[np.isfinite(a)]
    return _f(fn(a)) if a.size else None


@dataclass(frozen=True)
class TaskSummary:
    """Convergence of one task: the error norm against its tolerance (same unit)."""

    name: str
    final_error: float | None  # error norm at the last tick; None if no tick or not finite
    tolerance: float
    converge_time: float | None  # [s] since the first tick, after which ‖e‖ ≤ tol to the end
    converged: bool


@dataclass(frozen=True)
class Summary:
    """Metrics of one run; ``to_dict()`` gives the JSON form."""

    spec_name: str
    controller: str
    simulator: str
    ticks: int
    sim_time: float  # [s] ticks × dt
    tasks: tuple[TaskSummary, ...]
    converged: bool  # every task converged
    sigma_min_min: float | None  # [1] smallest σ_min over the run
    damping_max: float | None  # [1]
    damping_mean: float | None  # [1]
    qdot_max: float | None  # [rad/s] largest |q̇| over joints and ticks
    qdot_max_joint: str | None
    stop_events: dict[str, int]  # joint -> number of False→True transitions of at_stop
    stop_events_total: int
    position_violations: dict[str, int]  # joint -> ticks whose command q + q̇ dt leaves [q_min, q_max] (further) by > 1e-9
    position_violations_total: int  # [joint-ticks]: the per-joint counts summed (a tick may count several times)
    max_penetration: float | None  # [rad] farthest the measured q was outside its range
    velocity_violations: dict[str, int]  # joint -> ticks with |q̇| > v_max + 1e-9
    velocity_violations_total: int  # [joint-ticks]
    solver_failures: int  # ticks whose status is not in SUCCESS_STATUSES
    fallbacks: int  # ticks that used the safe fallback command
    status_counts: dict[str, int]
    tick_us_median: float | None  # [µs]
    tick_us_p99: float | None  # [µs]
    solve_us_median: float | None  # [µs]
    solve_us_p99: float | None  # [µs]
    warnings: int  # events of level "warn"
    errors: int  # events of level "error"
    verdict: str
    # One sentence per way the run misbehaved though it ran (velocity bursts above the limits,
    # commands past the position limits); the numbers above stay as measured.
    warnings_text: tuple[str, ...] = ()
    position_violation_ticks: int = 0  # [ticks] with at least one joint commanded past its position range
    velocity_violation_ticks: int = 0  # [ticks] with at least one |q̇| above its limit
    anomalies: tuple[str, ...] = ()  # chattering, velocity bursts, still decaying (cdtsqp/run/anomalies.py)
    # Per task after the spec's settle time: rms/max of ‖e‖, and for a moving pose or translation
    # position_rms/position_max [m] against the reference (cdtsqp/run/tracking.py).
    tracking: dict[str, dict[str, float | None]] = field(default_factory=dict)
    # per constraint of the spec: min margin, ticks active / violated (run/constraint_summary.py)
    constraints: tuple[ConstraintSummary, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (no NaN: missing values are None)."""
        d = asdict(self)
        d["tasks"] = [asdict(t) for t in self.tasks]
        d["constraints"] = [asdict(c) for c in self.constraints]
        d["warnings_text"] = list(self.warnings_text)
        d["anomalies"] = list(self.anomalies)
        return d


def _converge_index(e: np.ndarray, tol: float) -> int | None:
    """First index after which e ≤ tol holds to the end; None if the last sample is above."""
    above = np.flatnonzero(~(e <= tol))  # NaN counts as above
    if above.size == 0:
        return 0
    last = int(above[-1])
    return None if last == len(e) - 1 else last + 1


def _per_joint(names: tuple[str, ...], counts: np.ndarray) -> dict[str, int]:
    return {j: int(c) for j, c in zip(names, counts)}


def summarize(log: RunLog, tracking: dict[str, dict[str, float | None]] | None = None) -> Summary:
    """Compute the run's metrics (see :class:`Summary`); ``tracking``: the run's tracking metrics
    (cdtsqp/run/tracking.py), default the ones its metadata holds."""
    m, T = log.meta, log.ticks
    t = log.t
    tasks = []
    for j, name in enumerate(m.task_names):
        e = np.ascontiguousarray(log.err[:, j])
        tol = m.tolerances[name]
        idx = _converge_index(e, tol) if T else None
        tasks.append(TaskSummary(
            name=name, final_error=_f(e[-1]) if T else None, tolerance=tol,
            converge_time=None if idx is None else float(t[idx] - t[0]), converged=idx is not None))

    q, qdot = log.q, log.qdot
    absqd = np.abs(qdot)
    if T and absqd.size and np.isfinite(absqd).any():
        flat = int(np.nanargmax(absqd))
        qdot_max, qdot_joint = _f(absqd.flat[flat]), m.joint_names[flat % absqd.shape[1]]
    else:
        qdot_max, qdot_joint = None, None

    stop = log.at_stop
    stops = (stop[1:] & ~stop[:-1]).sum(axis=0) if T > 1 else np.zeros(len(m.joint_names), int)
    # A position violation is a command that would take a joint past its range, further out than
    # it already is (q + q̇ dt): what the controller asked for, not how far a soft MuJoCo stop
    # yields under gravity (that is max_penetration, on the measured q).
    out_now = np.maximum(np.maximum(m.q_min - q, q - m.q_max), 0.0)
    q_next = q + qdot * m.dt
    out_next = np.maximum(q_next - m.q_max, m.q_min - q_next)
    pos_bad = out_next > out_now + LIMIT_EPS
    pos_v = pos_bad.sum(axis=0)
    penetration = _f(out_now.max()) if out_now.size else None
    vel_bad = absqd > m.v_max + LIMIT_EPS
    vel_v = vel_bad.sum(axis=0)

    codes = np.bincount(log.status, minlength=len(log.status_names)) if T else []
    status_counts = {log.status_names[c]: int(n) for c, n in enumerate(codes) if n}
    failures = sum(n for s, n in status_counts.items() if s not in SUCCESS_STATUSES)

    tick_us, solve_us = np.ascontiguousarray(log.tick_us), np.ascontiguousarray(log.solve_us)
    levels = [e.level for e in log.events]
    fields = dict(
        spec_name=m.spec_name, controller=m.controller, simulator=m.simulator, ticks=T,
        sim_time=float(T * m.dt), tasks=tuple(tasks), converged=bool(tasks) and all(
            x.converged for x in tasks),
        sigma_min_min=_finite_stat(np.ascontiguousarray(log.sigma_min), np.min),
        damping_max=_finite_stat(np.ascontiguousarray(log.damping), np.max),
        damping_mean=_finite_stat(np.ascontiguousarray(log.damping), np.mean),
        qdot_max=qdot_max, qdot_max_joint=qdot_joint,
        stop_events=_per_joint(m.joint_names, stops), stop_events_total=int(np.sum(stops)),
        position_violations=_per_joint(m.joint_names, pos_v),
        position_violations_total=int(pos_v.sum()), max_penetration=penetration,
        velocity_violations=_per_joint(m.joint_names, vel_v),
        velocity_violations_total=int(vel_v.sum()),
        solver_failures=int(failures), fallbacks=int(log.fallback.sum()),
        status_counts=status_counts,
        tick_us_median=_finite_stat(tick_us, np.median),
        tick_us_p99=_finite_stat(tick_us, lambda a: np.percentile(a, 99)),
        solve_us_median=_finite_stat(solve_us, np.median),
        solve_us_p99=_finite_stat(solve_us, lambda a: np.percentile(a, 99)),
        warnings=levels.count("warn"), errors=levels.count("error"))
    cons = constraint_summaries(log)
    return Summary(**fields, verdict=_verdict(log, tuple(tasks)),
                   warnings_text=_misbehaviour(log, absqd, vel_v, pos_v, penetration)
                   + tuple(constraint_warnings(log, cons, status_counts)), constraints=cons,
                   position_violation_ticks=int(pos_bad.any(axis=1).sum()) if T else 0,
                   velocity_violation_ticks=int(vel_bad.any(axis=1).sum()) if T else 0,
                   anomalies=anomalies(log), tracking=dict(m.tracking if tracking is None else tracking))


def _worst(names: tuple[str, ...], counts: np.ndarray, k: int = 3) -> str:
    order = [i for i in np.argsort(-counts, kind="stable")[:k] if counts[i]]
    more = ", ..." if int(np.count_nonzero(counts)) > k else ""
    return ", ".join(f"{names[i]}×{int(counts[i])}" for i in order) + more


def _misbehaviour(log: RunLog, absqd: np.ndarray, vel_v: np.ndarray, pos_v: np.ndarray,
                  penetration: float | None) -> tuple[str, ...]:
    """Warnings for a run that ran but broke the robot's limits (closed-form laws do not enforce
    them): |q̇| above v_max, and commands that would take a joint past its position range."""
    m, out = log.meta, []
    out += [e.text for e in log.events if e.tick == 0 and e.level == "warn" and "at the initial pose" in e.text]
    if int(vel_v.sum()):
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.where(np.isfinite(absqd), absqd, np.inf) / m.v_max
        top = np.where(np.isfinite(absqd), absqd, -1.0)  # the largest finite |q̇| (the summary's qdot_max)
        tick, j = divmod(int(np.argmax(top)), absqd.shape[1])
        text = (f"velocity burst: |q̇| {absqd[tick, j]:.3g} rad/s on {m.joint_names[j]} at tick {tick} "
                f"({ratio[tick, j]:.3g}× its limit {m.v_max[j]:.3g} rad/s)")
        rt, rj = divmod(int(np.argmax(ratio)), absqd.shape[1])
        if (rt, rj) != (tick, j):
            text += f", up to {ratio[rt, rj]:.3g}× the limit on {m.joint_names[rj]} (tick {rt})"
        out.append(text + f"; {int(vel_v.sum())} joint-ticks above the velocity limits "
                          f"({_worst(m.joint_names, vel_v)})")
    if int(pos_v.sum()):
        pen = f"; measured q up to {penetration:.3g} rad outside its range" if (penetration or 0) > LIMIT_EPS else ""
        out.append(f"joint-limit violations: {int(pos_v.sum())} joint-ticks commanded past the position limits "
                   f"({_worst(m.joint_names, pos_v)}){pen}")
    return tuple(out)


def _verdict(log: RunLog, tasks: tuple[TaskSummary, ...]) -> str:
    """One line: "converged in 1.23 s" or "did not converge: task X error 0.03 > tol 0.001"."""
    if log.ticks == 0:
        return "no ticks recorded"
    if not tasks:
        text = f"ran {log.ticks} ticks (no tasks)"
    elif all(x.converged for x in tasks):
        text = f"converged in {max(x.converge_time for x in tasks):.3g} s"
    else:
        def badness(x: TaskSummary) -> float:  # not converged ⇒ final error > tol (or NaN)
            if x.converged:
                return -1.0
            if x.final_error is None:
                return math.inf
            return x.final_error / x.tolerance if x.tolerance > 0 else math.inf
        w = max(tasks, key=badness)
        err = "non-finite" if w.final_error is None else f"{w.final_error:.3g}"
        text = f"did not converge: task {w.name} error {err} > tol {w.tolerance:.3g}"
    stops = [e for e in log.events if e.level == "error"]
    if stops:
        first = min(stops, key=lambda e: e.tick)  # the earliest; ties keep logging order
        text += f" (stopped at tick {first.tick}: {first.text})"
    return text


def _fmt(x: Any) -> str:
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def _nonzero(d: dict[str, int]) -> str:
    return ", ".join(f"{j}×{c}" for j, c in d.items() if c)


def summary_table(summaries: list[Summary], titles: list[str]) -> Table:
    """Rich table with one column per run (for `inspect A.rrd B.rrd` and `compare`)."""
    table = Table(title="run summary", show_lines=False)
    table.add_column("metric", style="bold")
    for title in titles:
        table.add_column(Text(title), overflow="fold")

    def row(label: str, get) -> None:  # Text: labels like "[s]" are not Rich markup
        table.add_row(Text(label), *(Text(get(s)) for s in summaries))

    row("spec", lambda s: s.spec_name)
    row("controller", lambda s: s.controller)
    row("simulator", lambda s: s.simulator)
    row("verdict", lambda s: s.verdict)
    row("ticks", lambda s: _fmt(s.ticks))
    row("simulated time [s]", lambda s: _fmt(s.sim_time))
    names: list[str] = []
    for s in summaries:
        names += [x.name for x in s.tasks if x.name not in names]
    for name in names:
        def task(s: Summary, name=name) -> TaskSummary | None:
            return next((x for x in s.tasks if x.name == name), None)
        row(f"{name}: final ‖e‖ / tol", lambda s, f=task: "—" if f(s) is None else
            f"{_fmt(f(s).final_error)} / {_fmt(f(s).tolerance)}")
        row(f"{name}: converged at [s]", lambda s, f=task: "—" if f(s) is None else
            (_fmt(f(s).converge_time) if f(s).converged else "never"))
    row("min σ_min", lambda s: _fmt(s.sigma_min_min))
    row("damping max / mean", lambda s: f"{_fmt(s.damping_max)} / {_fmt(s.damping_mean)}")
    row("max |q̇| [rad/s]", lambda s: _fmt(s.qdot_max) + (f" ({s.qdot_max_joint})"
                                                           if s.qdot_max_joint else ""))
    row("mechanical stops", lambda s: f"{s.stop_events_total} {_nonzero(s.stop_events)}".strip())
    row("position-limit violations [ticks]", lambda s: _fmt(s.position_violation_ticks))
    row("position-limit violations [joint-ticks]",
        lambda s: f"{s.position_violations_total} {_nonzero(s.position_violations)}".strip())
    row("max measured penetration [rad]", lambda s: _fmt(s.max_penetration))
    row("velocity-limit violations [ticks]", lambda s: _fmt(s.velocity_violation_ticks))
    row("velocity-limit violations [joint-ticks]",
        lambda s: f"{s.velocity_violations_total} {_nonzero(s.velocity_violations)}".strip())
    cnames: list[str] = []
    for s in summaries:
        cnames += [c.name for c in s.constraints if c.name not in cnames]
    for name in cnames:
        def con(s: Summary, name=name) -> ConstraintSummary | None:
            return next((c for c in s.constraints if c.name == name), None)
        row(f"{name}: min margin", lambda s, f=con: "—" if f(s) is None else
            f"{_fmt(f(s).min_margin)} {f(s).unit}" + ("" if f(s).enforced else " (not enforced)"))
        row(f"{name}: ticks active / violated", lambda s, f=con: "—" if f(s) is None else
            f"{f(s).ticks_active} / {f(s).ticks_violated}")
    row("solver failures / fallbacks", lambda s: f"{s.solver_failures} / {s.fallbacks}")
    row("solver status", lambda s: ", ".join(f"{k}: {v}" for k, v in s.status_counts.items()))
    row("tick µs median / p99", lambda s: f"{_fmt(s.tick_us_median)} / {_fmt(s.tick_us_p99)}")
    row("solve µs median / p99", lambda s: f"{_fmt(s.solve_us_median)} / {_fmt(s.solve_us_p99)}")
    row("warnings / errors", lambda s: f"{s.warnings} / {s.errors}")
    row("limit warnings", lambda s: "; ".join(w.split(" (")[0] for w in s.warnings_text) or "none")
    row("anomaly flags", lambda s: "; ".join(w.split(":")[0] for w in s.anomalies) or "none")
    return table
