"""Warm-up steps: a session's controller run once just before its next tick is due.

Between two ticks at 200 Hz the other processes of a shared machine evict the control step's code
and data from the caches, and the next step then costs 2.7–4.5× a step run back to back (one
shared machine, 2026-12-18), whether the service slept or spun meanwhile
(``benchmarks/bench_idle.py``; docs/protocol.md, "Latency").
With ``serve --warm-us LEAD`` the service learns each session's tick period from its arrivals and,
``LEAD`` µs before the next tick is due, runs the session's controller once on a second
ControlStep (its result dropped) at the last Θ, then polls without sleeping until the tick arrives
(at most ``LEAD`` µs past its due time). The session's own step — its warm starts, its x_r branch,
its log — is not touched: the commands are the same bit for bit (tests/test_service_warmup.py).

It costs a step and up to two leads of one core per tick; a session whose period is shorter than
two leads (no idle gap to fill) gets no warm-up. Pick ``LEAD`` above the step's own time (a tick
that arrives during a warm-up waits for it).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

import numpy as np

#: Gaps between arrivals a session's period is the median of [1] (a robot's pause is one long gap).
GAPS = 9


class Pace:
    """When a session's next tick is due, from its arrivals (perf_counter seconds).

    A tick is read late when the service was busy or slow to wake, never early: the period is the
    median of the last GAPS gaps, and the next tick is expected at the earliest time any arrival
    since the last pause (or change of rate) puts it, ``min_i a_i + (n − i)·period``."""

    def __init__(self) -> None:
        self.period: float | None = None  # [s] median time between ticks
        self.next: float | None = None  # [s] when the next tick is expected
        self.warmed = True  # the next tick already had its warm-up (or none is wanted yet)
        self._gaps: list[float] = []
        self._run: list[float] = []  # arrivals on one schedule (since the last pause or change of rate)

    def arrived(self, now: float) -> None:
        """A tick arrived at ``now`` [s] (and was accepted)."""
        run, gaps = self._run, self._gaps
        if run:
            gap = now - run[-1]
            gaps.append(gap)
            if len(gaps) > GAPS:
                del gaps[0]
            self.period = p = sorted(gaps)[len(gaps) // 2]
            if not 0.5 * p <= gap <= 1.5 * p:
                run.clear()  # a pause or a new rate: a new schedule starts here
            elif len(run) >= GAPS:
                del run[0]
        run.append(now)
        if self.period is not None:
            n = len(run)
            self.next = min(t + (n - i) * self.period for i, t in enumerate(run))
        self.warmed = False

    def due(self, lead: float) -> float | None:
        """When [s] the next tick's warm-up should start, or None (no period yet, done, or no gap)."""
        if self.warmed or self.period is None or self.period < 2 * lead:
            return None
        return self.next - lead


class WarmStep:
    """The second ControlStep of a session, run only to warm the caches (see the module docstring)."""

    def __init__(self, step: Callable[[np.ndarray], object]):
        self._step = step  # a ControlStep of its own (never the session's)
        self.count = 0  # warm-up steps run
        self.failed: str | None = None  # why warm-ups stopped (the step raised), else None

    def __call__(self, theta: np.ndarray) -> bool:
        """Run the step at ``theta``; False when it raised (then this and every later call does nothing)."""
        if self.failed is not None:
            return False
        try:
            self._step(theta)
        except Exception as exc:  # noqa: BLE001 — a warm-up never takes the service down; the tick will say
            self.failed = f"{type(exc).__name__}: {exc}"
            return False
        self.count += 1
        return True


def next_warm_up(sessions: Iterable, lead: float) -> tuple[float, object] | None:
    """(start time [s], session) of the earliest warm-up due among ``sessions`` (those with a
    ``pace`` and a ``warm_step``), or None."""
    best = None
    for s in sessions:
        if s.warm_step is None or s.warm_step.failed is not None or s.last_q is None:
            continue
        t = s.pace.due(lead)
        if t is not None and (best is None or t < best[0]):
            best = (t, s)
    return best


def warm_up(session, lead: float, queued: Callable[[], bool]) -> bool:
    """Run ``session``'s warm-up step at its last Θ, then poll ``queued`` without sleeping until a
    request is queued or ``lead`` [s] past the tick's due time. False when the step raised (the
    session's warm-ups are then off)."""
    pace = session.pace
    pace.warmed = True
    if time.perf_counter() > pace.next - 0.5 * lead:
        return True  # woken too late: a warm-up now could still be running when the tick arrives
    if not session.warm_step(session.last_q):
        return False
    end = pace.next + lead
    while not queued() and time.perf_counter() < end:
        pass
    return True
