"""The controller service behind ``cdtsqp serve``: robots send joint positions, get q̇ back.

One listening socket (ZeroMQ ROUTER, or UDP on loopback: :mod:`cdtsqp.service.transport`) and a
single-threaded event loop: each request frame is decoded
(:mod:`cdtsqp.service.protocol`), dispatched to its :class:`~cdtsqp.service.session.Session` and answered before
the next one is read, so a tick's reply never waits on anything but the ticks queued before it.
Sessions idle longer than ``timeout`` are closed by a sweep between requests. Recordings are
written by a worker process (:mod:`cdtsqp.recording.writer`), off the tick path; shutdown (``stop()``, SIGINT, SIGTERM) stops
reading requests, closes every session and waits for every recording before returning, so a
stopped service loses no tick it answered.

Limits (docs/protocol.md, "Limits"): the token, the per-client hello rate and session count
are :class:`~cdtsqp.service.admission.Admission`'s. A closed session leaves nothing behind in
this process once its log is handed to the writer.
"""

from __future__ import annotations

import gc
import math
import secrets
import signal
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, NamedTuple

from pydantic import ValidationError

from cdtsqp.data.numbers import OUT_OF_RANGE
from cdtsqp.errors import InputError
from cdtsqp.recording.writer import RecordingWriter
from cdtsqp.run.runlog import RunLog
from cdtsqp.scenario.scenario import Scenario
from cdtsqp.service.admission import Admission
from cdtsqp.service.host import check_output, is_loopback
from cdtsqp.service.protocol import (
    MAX_FRAME,
    PROTOCOL_VERSION,
    REQUESTS,
    SUPPORTED_VERSIONS,
    Bye,
    FrameError,
    Hello,
    SetTargets,
    Status,
    Tick,
    decode,
    encode,
    non_finite_field,
)
from cdtsqp.service.fastpath import FastTick, fast_tick
from cdtsqp.service.session import Refused, Session
from cdtsqp.service.stats import StepTimes
from cdtsqp.service.transport import Incoming, listen
from cdtsqp.service.warmup import next_warm_up, warm_up

DEFAULT_BIND = "tcp://127.0.0.1:5555"


@dataclass(frozen=True)
class ServiceConfig:
    """How the service runs; every field has a ``cdtsqp serve`` option."""

    bind: str = DEFAULT_BIND
    allow_remote: bool = False  # binding a non-loopback address must be asked for
    controller: str | None = None  # default controller of a session (None: the spec's first)
    timeout: float = 10.0  # [s] a session that sends nothing for this long is closed
    max_sessions: int = 32
    max_frame: int = MAX_FRAME  # [bytes] largest request decoded
    record: bool = True  # write a Rerun recording per session
    output: Path | None = None  # recording directory (None: the spec's output)
    segment_ticks: int = 1_000_000  # a session's log is written and restarted every this many ticks
    poll_ms: int = 50  # [ms] longest wait between sweeps / stop checks
    spin_us: int = 0  # [µs] after a reply, poll without sleeping this long before blocking (0: block at once)
    warm_us: int = 0  # [µs] run a session's controller this long before its next tick is due (service/warmup.py; 0: off)
    max_sessions_per_client: int = 16  # sessions one client (peer IP, else routing identity) may hold
    hello_rate: float = 20.0  # [1/s] hellos one client may send, sustained (token bucket)
    hello_burst: int = 40  # hellos one client may send at once (bucket size)
    token: str | None = field(default=None, repr=False)  # shared secret every hello must carry (None: none)


# pydantic error types of a finite number past a bound (cdtsqp/data/numbers.py)
_BEYOND_BOUND = {"less_than", "less_than_equal", "greater_than", "greater_than_equal", OUT_OF_RANGE}


class ServiceReport(NamedTuple):
    """What a service did, returned when it stops."""

    sessions: int  # sessions opened
    closed: dict[str, int]  # reason (bye, timeout, shutdown) -> sessions
    ticks: int  # commands computed
    errors: dict[str, int]  # Status name -> error replies
    recordings: list[Path]  # recordings written
    failed_recordings: list[str]  # "path: why" for recordings that could not be written
    warm_ups: int = 0  # warm-up steps run (serve --warm-us)
    compute_us: dict[str, float] = {}  # the control step over every tick: ticks, p50, p99, max [µs] (service/stats.py)


@dataclass
class _Counts:
    sessions: int = 0
    ticks: int = 0
    closed: dict[str, int] = field(default_factory=dict)
    errors: dict[str, int] = field(default_factory=dict)
    warm_ups: int = 0
    step_times: StepTimes = field(default_factory=StepTimes)


class Service:
    """A controller service for one scenario (see the module docstring). Binds on construction."""

    def __init__(self, scenario: Scenario, config: ServiceConfig = ServiceConfig(),
                 log: Callable[[str], None] | None = None):
        if config.bind.startswith("udp://") and not is_loopback(config.bind):
            raise InputError("--bind", "", "udp:// on a loopback address such as udp://127.0.0.1:5555 (a datagram "
                                           "has no connection: use tcp:// with --allow-remote for another machine)",
                             repr(config.bind))
        if not config.allow_remote and not is_loopback(config.bind):
            raise InputError("--bind", "", "a loopback endpoint such as tcp://127.0.0.1:5555 "
                                           "(another address needs --allow-remote)", repr(config.bind))
        controllers = list(scenario.spec.controllers)
        if config.controller is not None and config.controller not in controllers:
            raise InputError("--controller", "", f"a controller of {scenario.path}: {', '.join(controllers)}",
                             repr(config.controller))
        if not (config.timeout > 0 and math.isfinite(config.timeout)):
            raise InputError("--timeout", "", "a finite session timeout > 0 (seconds)", repr(config.timeout))
        if not (config.hello_rate > 0 and math.isfinite(config.hello_rate)):
            raise InputError("--hello-rate", "", "a finite hello rate > 0 (per second)", repr(config.hello_rate))
        if config.hello_burst < 1 or config.max_sessions_per_client < 1:
            raise InputError("--hello-burst/--max-sessions-per-client", "", "at least 1",
                             f"{config.hello_burst}/{config.max_sessions_per_client}")
        if not 0 <= config.warm_us <= 100_000 or not 0 <= config.spin_us <= 100_000:
            raise InputError("--warm-us/--spin-us", "", "0 to 100000 µs", f"{config.warm_us}/{config.spin_us}")
        if config.token is not None and not config.token:
            raise InputError("--token-file", "", "a non-empty token", "an empty one")
        self.scenario, self.config = scenario, config
        self.default_controller = config.controller or controllers[0]
        self.output = Path(config.output) if config.output is not None else Path(scenario.spec.output)
        if config.record:
            check_output(self.output, "--output" if config.output is not None else f"{scenario.path}: output")
        self.sessions: dict[str, Session] = {}
        self._admission = Admission(config.hello_rate, config.hello_burst, config.max_sessions_per_client, config.token)
        self._log = log or (lambda _msg: None)
        self._stop = threading.Event()
        self._counts = _Counts()
        self.transport = listen(config.bind, config.max_frame)  # tcp://, ipc:// (ZeroMQ) or udp://
        self.endpoint: str = self.transport.endpoint
        self._writer = RecordingWriter(scenario.robot.model_path) if config.record else None

    # ------------------------------------------------------------------ loop

    def stop(self) -> None:
        """Ask the loop to finish (safe from another thread or a signal handler)."""
        self._stop.set()

    def serve(self, handle_signals: bool = True) -> ServiceReport:
        """Serve until stop() or SIGINT/SIGTERM; then close every session and write its recording."""
        previous = {}
        if handle_signals and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, lambda *_: self._stop.set())
        sweep_every = min(self.config.timeout / 4, 0.25)  # [s]
        next_sweep = time.monotonic() + sweep_every
        link, spin_s, lead = self.transport, self.config.spin_us * 1e-6, self.config.warm_us * 1e-6
        gc.freeze()  # what exists now (models, solvers) is never collected: shorter GC pauses on ticks
        try:
            while not self._stop.is_set():
                timeout, due = self.config.poll_ms, None
                if lead > 0 and (due := next_warm_up(self.sessions.values(), lead)) is not None:
                    timeout = min(timeout, max(int((due[0] - time.perf_counter()) * 1000), 0))  # [ms], rounded down
                if link.wait(timeout):
                    for _ in range(256):  # drain what is queued, then sweep
                        incoming = link.receive()
                        if incoming is None:
                            break
                        self._serve_one(incoming)
                        if self._stop.is_set():
                            break
                    if spin_s > 0:  # stay on the CPU until the next request or spin_us: no wake-up, warm caches
                        deadline = time.perf_counter() + spin_s
                        while not link.wait(0) and time.perf_counter() < deadline:
                            pass
                elif due is not None and time.perf_counter() >= due[0] - 1e-3:  # within the poll's 1 ms grain
                    self._warm_up(due[1], lead)
                now = time.monotonic()
                if now >= next_sweep:
                    self._sweep(now)
                    next_sweep = now + sweep_every
        except BaseException:
            self._shutdown()
            raise
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        return self._shutdown()

    def _warm_up(self, s: Session, lead: float) -> None:
        """Session ``s``'s warm-up step before its next tick (:mod:`cdtsqp.service.warmup`)."""
        if not warm_up(s, lead, lambda: self.transport.wait(0)):
            self._log(f"session {s.id}: warm-up steps off ({s.warm_step.failed})")

    def _serve_one(self, incoming: Incoming) -> None:
        t0 = time.perf_counter_ns()
        if incoming.error is not None:  # not one frame (ZeroMQ), a datagram above max_frame (udp)
            reply = self._error(incoming.error.status, str(incoming.error), None)
        else:
            reply = self._reply(incoming.payload, incoming.client)
            if reply["type"] == "command":
                reply["diagnostics"]["service_us"] = (time.perf_counter_ns() - t0) * 1e-3
        try:
            sock_reply = encode(reply)
        except Exception as exc:  # noqa: BLE001 — should not happen; never leave a request unanswered
            sock_reply = encode(self._error(Status.INTERNAL, f"reply not encodable ({exc})", None))
        self.transport.send(incoming.reply_to, sock_reply)

    # ------------------------------------------------------------------ requests

    def _reply(self, payload: bytes, client: Callable[[], bytes] = lambda: b"") -> dict[str, Any]:
        raw: dict[str, Any] | None = None
        try:
            raw = decode(payload, self.config.max_frame)
            kind = raw.get("type")
            if kind == "tick":  # the hot path: a plainly well-formed tick skips the model (fastpath.fast_tick)
                fast = fast_tick(raw)
                if fast is not None:
                    return self._tick(fast, time.monotonic())
            model = REQUESTS.get(kind) if isinstance(kind, str) else None
            if model is None:
                raise Refused(Status.UNKNOWN_TYPE, f"'type' one of {', '.join(REQUESTS)}, got {kind!r}")
            now = time.monotonic()
            key = b""
            if model is Hello:  # the rate limit first: every hello counts, refused ones too
                key = client()
                self._admission.take_hello(key, now)
                if raw.get("version") not in SUPPORTED_VERSIONS or isinstance(raw.get("version"), bool):
                    raise Refused(Status.VERSION_MISMATCH, f"protocol version {PROTOCOL_VERSION} (or 1), "
                                                           f"got {raw.get('version')!r}")
            elif model is Tick or model is SetTargets:  # NaN/inf get their own code, whatever the models say
                bad = non_finite_field(raw)
                if bad is not None:
                    raise Refused(Status.NON_FINITE, f"finite numbers; '{bad}' is NaN or ±inf")
            try:
                msg = model.model_validate(raw)
            except ValidationError as exc:
                # a finite number past a bound of the models (the workspace, rpy, ...) is OUT_OF_RANGE
                beyond = all(e["type"] in _BEYOND_BOUND for e in exc.errors()) and model is not Hello
                raise Refused(Status.OUT_OF_RANGE if beyond else Status.BAD_MESSAGE, _validation_text(exc)) from None
            if isinstance(msg, Tick):
                return self._tick(msg, now)
            if isinstance(msg, Hello):
                return self._hello(msg, now, key)
            if isinstance(msg, SetTargets):
                return {**self._session(msg.session).set_targets(msg.targets, now), "ref": msg.ref}
            assert isinstance(msg, Bye)
            s = self._session(msg.session)
            self._close(s, "bye")
            return {"type": "goodbye", "status": int(Status.OK), "session": s.id, "ticks": s.ticks,
                    "recording": str(s.segment_path(s.segment_no)) if s.written else None, "ref": msg.ref}
        except FrameError as exc:
            return self._error(exc.status, str(exc), raw)
        except Refused as exc:
            return self._error(exc.status, str(exc), raw)
        except Exception as exc:  # noqa: BLE001 — a bug must not take the other sessions down
            self._log(f"internal error: {traceback.format_exc()}")
            return self._error(Status.INTERNAL, f"internal error ({type(exc).__name__}: {exc})", raw)

    def _tick(self, msg: Tick | FastTick, now: float) -> dict[str, Any]:
        s = self._session(msg.session)
        reply = s.tick(msg, now)
        self._counts.ticks += 1
        if s.segments:
            self._write_all(s.full_segments())
        return reply

    def _error(self, status: Status, why: str, raw: dict[str, Any] | None) -> dict[str, Any]:
        self._counts.errors[status.name] = self._counts.errors.get(status.name, 0) + 1
        raw = raw or {}

        def echo(key: str, kind: type) -> Any:
            v = raw.get(key)
            return v if isinstance(v, kind) and not isinstance(v, bool) and (
                kind is not int or 0 <= v < 2**63) and (kind is not str or len(v) <= 64) else None

        return {"type": "error", "status": int(status), "error": why, "request": echo("type", str),
                "session": echo("session", str), "seq": echo("seq", int), "ref": echo("ref", int)}

    def _session(self, sid: str) -> Session:
        s = self.sessions.get(sid)
        if s is None:
            raise Refused(Status.UNKNOWN_SESSION, f"an open session id; {sid!r} is not one "
                                                  "(never opened, closed by bye, or timed out)")
        return s

    def _hello(self, msg: Hello, now: float, key: bytes = b"") -> dict[str, Any]:
        self._admission.check_token(msg.token)
        r = self.scenario.robot
        if msg.robot != r.name or tuple(msg.joint_names) != tuple(r.joint_names):
            raise Refused(Status.ROBOT_MISMATCH, f"robot {r.name!r} with joints [{', '.join(r.joint_names)}] "
                                                 f"(spec {self.scenario.path}); got robot {msg.robot!r} with "
                                                 f"joints [{', '.join(msg.joint_names)}]")
        controllers = list(self.scenario.spec.controllers)
        name = msg.controller or self.default_controller
        if name not in controllers:
            raise Refused(Status.UNKNOWN_CONTROLLER, f"a controller of the spec: {', '.join(controllers)}; got {name!r}")
        if len(self.sessions) >= self.config.max_sessions:
            raise Refused(Status.SERVICE_FULL, f"at most {self.config.max_sessions} open sessions; close one first")
        self._admission.check_room(key, now)
        sid = secrets.token_hex(8)
        stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
        path = self.output / f"{self.scenario.name}-{name}-{sid}-{stamp}.rrd" if self.config.record else None
        s = Session(sid, self.scenario, name, path, self.config.segment_ticks, now, warm=self.config.warm_us > 0)
        s.client = key
        self._admission.opened(key, now)
        self.sessions[sid] = s
        self._counts.sessions += 1
        self._log(f"session {sid} opened: controller {name}" + (f", recording {path}" if path else ""))
        return {"type": "welcome", "status": int(Status.OK), "session": sid, "version": PROTOCOL_VERSION,
                "robot": r.name, "joint_names": list(r.joint_names), "controller": name,
                "controllers": controllers, "task_names": s.task_names, "dt": self.scenario.dt,
                "timeout": self.config.timeout, "max_frame": self.config.max_frame,
                "recording": str(path) if path else None, "ref": msg.ref}

    # ------------------------------------------------------------------ sessions and recordings

    def _close(self, s: Session, reason: str) -> None:
        del self.sessions[s.id]
        self._admission.closed(s.client)
        self._counts.closed[reason] = self._counts.closed.get(reason, 0) + 1
        self._counts.warm_ups += s.warm_ups
        self._write_all(s.close())
        self._counts.step_times.merge(s.step_times)
        t = s.step_times.summary()
        self._log(f"session {s.id} closed ({reason}) after {s.ticks} ticks"
                  + (f", control step p50 / p99 / max {t['p50']:.0f} / {t['p99']:.0f} / {t['max']:.0f} µs" if t else "")
                  + ("" if s.written or s.recording is None else ", no tick: no recording"))

    def _sweep(self, now: float) -> None:
        limit = now - self.config.timeout
        for s in [s for s in self.sessions.values() if s.last_seen < limit]:
            self._close(s, "timeout")
        self._admission.forget_idle(now)

    def _write_all(self, logs: list[tuple[RunLog, Path]]) -> None:
        if self._writer is not None:
            for log, path in logs:
                self._writer.submit(log, path)

    def close(self) -> ServiceReport:
        """Shut down without serving (serve() does this itself when it returns)."""
        return self._shutdown()

    def _shutdown(self) -> ServiceReport:
        self.transport.close()  # stop accepting: nothing more is read; replies sent still leave
        for s in list(self.sessions.values()):
            self._close(s, "shutdown")
        done = self._writer.close() if self._writer is not None else None
        c = self._counts
        return ServiceReport(c.sessions, dict(c.closed), c.ticks, dict(c.errors),
                             done.written if done else [], done.failed if done else [], c.warm_ups,
                             c.step_times.summary())


def _validation_text(exc: ValidationError) -> str:
    parts = []
    for e in exc.errors()[:3]:
        loc = ".".join(str(p) for p in e["loc"]) or "(message)"
        parts.append(f"field '{loc}': {e['msg']}")
    more = f" ({exc.error_count() - 3} more)" if exc.error_count() > 3 else ""
    return "a valid message; " + "; ".join(parts) + more
