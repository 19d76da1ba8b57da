"""Python client of the controller service, for robot bridges (and ``cdtsqp run --via``).

::

    with Client("tcp://127.0.0.1:5555", timeout=0.5) as c:
        c.hello("nao_h25", joint_names)
        while running:
            cmd = c.tick(q_measured, t)      # cmd.qdot [rad/s], never NaN
            robot.send_velocities(cmd.qdot)

One socket — a ZeroMQ DEALER for ``tcp://`` and ``ipc://``, a UDP socket for ``udp://`` (loopback,
the lowest latency: docs/protocol.md, "Latency") — and one request in flight at a time. Every request carries a ``ref`` that the
reply echoes, so a late reply to a request that timed out is recognised and dropped. Error
replies raise :class:`ServiceError` (with the :class:`~cdtsqp.service.protocol.Status` code), a missing
reply raises :class:`ServiceTimeout`; a FALLBACK or SAFE_STOP command is a normal reply whose
``fallback`` is True.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
import zmq
from pydantic import BaseModel

from cdtsqp.errors import CdtsqpError, InputError
from cdtsqp.service.protocol import PROTOCOL_VERSION, Status, decode, encode
from cdtsqp.service.transport import connect


class ServiceError(CdtsqpError):
    """The service refused a request (``status``: the reply's code) or could not be reached."""

    def __init__(self, endpoint: str, status: Status | int | None, message: str):
        self.endpoint, self.message = endpoint, message
        try:
            self.status: Status | int | None = Status(status) if status is not None else None
        except ValueError:  # a code from a newer service
            self.status = status
        code = f" ({getattr(self.status, 'name', self.status)})" if status is not None else ""
        super().__init__(f"{endpoint}{code}: {message}")


class ServiceTimeout(ServiceError):
    """No reply within the client's timeout (service not running, stopped, or overloaded)."""

    def __init__(self, endpoint: str, what: str, timeout: float):
        super().__init__(endpoint, None, f"no reply to {what} within {timeout:g} s — is `cdtsqp serve` running there?")


class ServiceCommand(NamedTuple):
    """A ``command`` reply: q̇ and the diagnostics it was computed with."""

    seq: int
    qdot: np.ndarray  # (n,) [rad/s]
    status: Status  # OK, FALLBACK or SAFE_STOP
    fallback: bool
    task_errors: dict[str, float]  # task -> ‖e‖ (task's unit)
    sigma_min: float  # [unit of N]
    damping: float  # [unit of N]
    chi: float  # [1]
    solver_status: str
    compute_us: float  # [µs] in the service, kinematics to q̇
    service_us: float  # [µs] in the service, frame read to reply built (round trip − this = transport)
    solve_us: float  # [µs]
    iterations: int
    x1: np.ndarray  # (8,) unit dual quaternions
    x2: np.ndarray
    x_a: np.ndarray
    x_r: np.ndarray


class Goodbye(NamedTuple):
    ticks: int  # ticks the session computed
    recording: str | None  # where the service writes the session's recording


def _target_map(targets: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v.model_dump(exclude_none=True) if isinstance(v, BaseModel) else dict(v) for k, v in targets.items()}


class Client:
    """A connection to ``cdtsqp serve`` at ``endpoint``; ``timeout`` [s] per request."""

    def __init__(self, endpoint: str, timeout: float = 1.0, context: zmq.Context | None = None):
        self.endpoint, self.timeout = endpoint, float(timeout)
        try:
            self._link = connect(endpoint, context)
        except (InputError, OSError, zmq.ZMQError) as exc:
            raise ServiceError(endpoint, None, f"not an endpoint to connect to: tcp://HOST:PORT, ipc://PATH or "
                                               f"udp://HOST:PORT ({exc})") from None
        self._refs = itertools.count(1)
        self.session: str | None = None
        self.welcome: dict[str, Any] = {}
        self.seq = -1  # last tick's sequence number

    # ------------------------------------------------------------------ plumbing

    def request(self, message: dict[str, Any]) -> dict[str, Any]:
        """Send one message (a ``ref`` is added) and return its reply map, error replies included."""
        ref = next(self._refs)
        link = self._link
        try:
            link.send(encode({**message, "ref": ref}))
            deadline = time.monotonic() + self.timeout
            while True:
                left = deadline - time.monotonic()
                if left <= 0 or not link.wait(max(int(left * 1000), 1)):
                    if time.monotonic() < deadline:
                        continue
                    raise ServiceTimeout(self.endpoint, message.get("type", "the request"), self.timeout)
                try:
                    frame = link.receive()
                except BlockingIOError:  # woken without a datagram (udp)
                    continue
                reply = decode(frame, max_frame=1 << 30)
                got = reply.get("ref")
                if got == ref or (got is None and reply.get("type") == "error"):
                    return reply
                # a late reply to an earlier request that timed out: drop it
        except ConnectionRefusedError:  # udp: the kernel says no socket listens on that port
            raise ServiceError(self.endpoint, None, "nothing listens there (connection refused) — is "
                                                    "`cdtsqp serve` running there?") from None
        except OSError as exc:  # udp: a request larger than a datagram, or the network said no
            raise ServiceError(self.endpoint, None, f"request not sent ({exc.strerror or exc})") from None

    def _ok(self, message: dict[str, Any], expect: str) -> dict[str, Any]:
        reply = self.request(message)
        if reply.get("type") != expect:
            raise ServiceError(self.endpoint, reply.get("status"), str(reply.get("error", f"unexpected reply {reply.get('type')!r}")))
        return reply

    def _session(self) -> str:
        if self.session is None:
            raise ServiceError(self.endpoint, None, "no open session: call hello() first")
        return self.session

    # ------------------------------------------------------------------ protocol

    def hello(self, robot: str, joint_names: Sequence[str], controller: str | None = None,
              token: str | None = None) -> str:
        """Open a session for ``robot`` (its joints in Θ order); returns the session id.
        ``token``: the service's shared secret, when it runs with ``--token-file``."""
        msg: dict[str, Any] = {"type": "hello", "version": PROTOCOL_VERSION, "robot": robot,
                               "joint_names": list(joint_names)}
        if controller is not None:
            msg["controller"] = controller
        if token is not None:
            msg["token"] = token
        self.welcome = self._ok(msg, "welcome")
        self.session, self.seq = self.welcome["session"], -1
        return self.session

    def tick(self, q: np.ndarray | Sequence[float], t: float, targets: Mapping[str, Any] | None = None,
             seq: int | None = None) -> ServiceCommand:
        """Send measured Θ [rad] at robot time t [s]; returns the command (seq: default last + 1)."""
        seq = self.seq + 1 if seq is None else int(seq)
        msg: dict[str, Any] = {"type": "tick", "session": self._session(), "seq": seq, "t": float(t),
                               "q": np.asarray(q, dtype=np.float64).tolist()}
        if targets:
            msg["targets"] = _target_map(targets)
        r = self._ok(msg, "command")
        if r["seq"] != seq or r["session"] != self.session:
            raise ServiceError(self.endpoint, None, f"reply for session {r['session']} seq {r['seq']}, "
                                                    f"expected {self.session} seq {seq}")
        self.seq = seq
        d = r["diagnostics"]
        return ServiceCommand(seq, np.array(r["qdot"]), Status(r["status"]), r["fallback"], d["task_errors"],
                              d["sigma_min"], d["damping"], d["chi"], d["solver_status"], d["compute_us"],
                              d["service_us"], d["solve_us"], d["iterations"], np.array(d["x1"]), np.array(d["x2"]),
                              np.array(d["x_a"]), np.array(d["x_r"]))

    def set_targets(self, targets: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """New targets (task -> spec-style target map or Target), applied from the next tick on."""
        r = self._ok({"type": "set_targets", "session": self._session(), "targets": _target_map(targets)}, "ack")
        return {k: np.array(v) for k, v in r["targets"].items()}

    def bye(self) -> Goodbye:
        """Close the session (the service writes its recording)."""
        r = self._ok({"type": "bye", "session": self._session()}, "goodbye")
        self.session = None
        return Goodbye(r["ticks"], r["recording"])

    def close(self) -> None:
        """Close the socket (without bye: the session then times out on the service)."""
        self._link.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            if self.session is not None:
                self.bye()
        except ServiceError:
            pass
        finally:
            self.close()
