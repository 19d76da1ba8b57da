"""Warm-up ticks: the control step's caches are warm when a robot's next tick arrives.

Measured on the project's 2-core machine (docs/protocol.md, "Latency"; ``benchmarks/bench_service.py``):
a control step that runs 1 ms after the previous one takes 1.5–1.9× what it takes back to back
(``cdtsqp bench``), whether the process slept or spun in between — the other processes and the
other core evict the step's code and data from the shared caches — and 1.1× when the same step
ran once more just before it. So with ``serve --warm-us LEAD`` the service learns each session's
tick period from the arrivals (a running mean), wakes ``LEAD`` µs before the next tick is due
and runs the session's controller once on a shadow copy (its own state, the session's tasks,
the last tick's Θ; the result is dropped), then polls its socket without sleeping until the
tick arrives, for at most 1.5 × LEAD in all (sleeping again would let the caches go cold again),
then blocks. It costs one extra control step per tick and at most 1.5 × LEAD of polling, never
an unbounded busy loop; the session's own commands are unchanged (the shadow shares no state
with it: ``tests/test_service_fast.py``).
"""

from __future__ import annotations

import select
import time

import zmq

from cdtsqp.service.session import Session

#: Longest tick interval [s] that is learned (a longer pause is not a control period).
MAX_PERIOD = 0.25
#: Weight of a new interval in the running mean of a session's period [1].
ALPHA = 0.125


class WarmUp:
    """When to run a warm-up step, and for which session (the one that ticked last)."""

    def __init__(self, lead_us: int):
        self.lead = lead_us * 1e-6  # [s] wake this long before the next tick is due
        self.session: Session | None = None
        self.due: float | None = None  # [s] perf_counter time of the next warm-up, or None

    def arrived(self, s: Session, now: float) -> None:
        """A tick of session ``s`` was answered; it arrived at ``now`` [s] (perf_counter)."""
        last, s.arrival = s.arrival, now
        if last is not None and 0.0 < now - last < MAX_PERIOD:
            dt = now - last
            s.interval = dt if s.interval is None else s.interval + ALPHA * (dt - s.interval)
        if s.interval is not None and s.interval > 1.5 * self.lead:
            self.session, self.due = s, now + s.interval - self.lead
        else:  # ticks come faster than the lead (or no period yet): nothing to warm
            self.session, self.due = None, None

    def run(self, open_sessions: dict[str, Session], sock: zmq.Socket) -> None:
        """The warm-up step of the session due (if it is still open), then a bounded spin until
        its tick arrives (at most until half a lead after it was due: sleeping again would let
        the caches go cold again)."""
        s, self.session, self.due = self.session, None, None
        if s is not None and open_sessions.get(s.id) is s:
            until = time.perf_counter() + 1.5 * self.lead
            s.prewarm()
            while not sock.poll(0) and time.perf_counter() < until:
                pass


def wait(sock: zmq.Socket, fd: int, timeout: float) -> bool:
    """True when ``sock`` has a message to read, waiting at most ``timeout`` [s] (sub-millisecond;
    zmq's own poll counts whole milliseconds). ``fd`` is the socket's ZMQ_FD, which signals that
    its events may have changed: they are read again after every wake-up."""
    if sock.getsockopt(zmq.EVENTS) & zmq.POLLIN:
        return True
    if timeout > 0:
        select.select([fd], [], [], timeout)
    return bool(sock.getsockopt(zmq.EVENTS) & zmq.POLLIN)


def now() -> float:
    """The clock the warm-up schedule uses [s]."""
    return time.perf_counter()
