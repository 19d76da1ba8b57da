"""The events panel of a recording: what the run logged, and what its log shows, each at its time.

Two TextLog entities (docs/design.md §7):

- ``/log`` holds the run's own events (``RunLog.events``: mechanical stops, solver fallbacks, NaN
  stops, initial contacts); the reader gives them back as the log's events.
- ``/log/analysis`` holds events derived from the log when the file is written, so a reviewer
  sees them on the timeline without running the analysis: each task's convergence (the first
  tick of its final stay within tolerance, the summary's ``converge_time``), each constraint's
  violations (an interval of margins below −VIOLATION_EPS: its first tick and its worst
  margin) and the anomaly flags of :mod:`cdtsqp.run.anomalies`, each at the tick it names.
  They are a view, not data: the reader does not read them back.

Both entities carry the tick and the seconds (``sim_time``) timelines.
"""

from __future__ import annotations

import math

import numpy as np
import rerun as rr
from rerun.chunk import Chunk

from cdtsqp.recording import layout as L
from cdtsqp.run import anomalies as A
from cdtsqp.run.constraint_summary import VIOLATION_EPS
from cdtsqp.run.runlog import Event, RunLog

_LEVELS = {"info": rr.TextLogLevel.INFO, "warn": rr.TextLogLevel.WARN, "error": rr.TextLogLevel.ERROR}


def converged(log: RunLog) -> list[Event]:
    """One info event per task with a finite tolerance that ends within it: at the first tick
    from which its error stays ≤ tolerance to the end of the run."""
    out = []
    for j, name in enumerate(log.meta.task_names):
        tol = log.meta.tolerances[name]
        e = log.err[:, j]
        if not math.isfinite(tol) or not log.ticks or not e[-1] <= tol:
            continue
        above = np.flatnonzero(~(e <= tol))
        k = int(above[-1]) + 1 if above.size else 0
        out.append(Event(k, "info", f"{name} converged: ‖e‖ ≤ {tol:g} from t = {log.t[k] - log.t[0]:.3f} s on"))
    return out


def violations(log: RunLog) -> list[Event]:
    """One warn event per interval of ticks in which a constraint's margin is below −VIOLATION_EPS."""
    out = []
    for j, (name, info) in enumerate(log.meta.constraints.items()):
        if log.margin.shape[1] <= j:
            continue
        a = log.margin[:, j]
        bad = np.isfinite(a) & (a < -VIOLATION_EPS)
        edges = np.diff(np.concatenate([[0], bad.astype(np.int8), [0]]))
        for k0, k1 in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
            out.append(Event(int(k0), "warn", f"constraint {name} violated for {k1 - k0} tick(s): "
                                              f"margin down to {a[k0:k1].min():.3g} {info.get('unit', '')}".rstrip()))
    return out


def anomaly_events(log: RunLog) -> list[Event]:
    """The anomaly flags of :func:`cdtsqp.run.anomalies.anomalies`, each at the tick it names: a
    chattering window's start, a velocity burst's tick, the last tick of a still-decaying run."""
    if not log.ticks:
        return []
    out = []
    for text in A.anomalies(log):
        if text.startswith("chattering"):
            k = int(np.searchsorted(log.t - log.t[0], A.chatter_rate(log)[2] - 1e-9))
        elif text.startswith("velocity burst"):
            over = np.abs(log.qdot) / log.meta.v_max
            k = int(np.unravel_index(int(np.argmax(over)), over.shape)[0])
        else:
            k = log.ticks - 1
        out.append(Event(min(max(k, 0), log.ticks - 1), "warn", f"anomaly: {text}"))
    return out


def derived(log: RunLog) -> list[Event]:
    """Every derived event of ``log``, by tick."""
    return sorted(converged(log) + violations(log) + anomaly_events(log), key=lambda e: e.tick)


def _chunk(path: str, log: RunLog, ev: list[Event]) -> list[Chunk]:
    if not ev:
        return []
    ticks = np.array([e.tick for e in ev])
    inside = (ticks >= 0) & (ticks < log.ticks)  # at a logged tick: the same sim_time as its data
    sim = np.where(inside, log.t[np.clip(ticks, 0, max(log.ticks - 1, 0))] if log.ticks else 0.0,
                   ticks * log.meta.dt)
    return [Chunk.from_columns(path, [rr.TimeColumn(L.TICK, sequence=ticks),
                                      rr.TimeColumn(L.SIM_TIME, duration=sim)],
                               rr.TextLog.columns(text=[e.text for e in ev],
                                                  level=[_LEVELS[e.level] for e in ev]))]


def event_chunks(log: RunLog) -> list[Chunk]:
    """The chunks of ``/log`` (the run's events) and ``/log/analysis`` (derived ones)."""
    return _chunk(L.LOG, log, list(log.events)) + _chunk(L.LOG_ANALYSIS, log, derived(log))
