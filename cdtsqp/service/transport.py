"""How requests reach the service and replies leave it: ZeroMQ or UDP datagrams, the same frames.

Every transport carries one MessagePack map per message (:mod:`cdtsqp.service.protocol`):

- ``tcp://HOST:PORT``, ``ipc://PATH``: ZeroMQ, the service a ROUTER, a client a DEALER (or REQ).
  The default; the only transport for another machine (``--allow-remote``).
- ``udp://HOST:PORT``: one request per datagram, the reply a datagram to the sender's address.
  Loopback only: no ZeroMQ I/O threads between the process and the kernel, so a round trip
  costs two wake-ups instead of six (docs/protocol.md, "Latency"). A datagram has no connection,
  so a reply could be sent to a forged source address; on loopback no one can forge one.

``PORT`` may be ``*`` (a free port; the listener's ``endpoint`` names it).
"""

from __future__ import annotations

import ipaddress
import select
import socket
from collections.abc import Callable
from typing import Any, NamedTuple

import zmq

from cdtsqp.errors import InputError
from cdtsqp.service.protocol import HARD_FRAME_LIMIT, FrameError, Status

#: Largest UDP payload over IPv4 [bytes] (65535 − IP and UDP headers).
MAX_DATAGRAM = 65507


class Incoming(NamedTuple):
    """One request as a transport received it."""

    payload: bytes | None  # the request frame; None when ``error`` says why there is none
    error: FrameError | None  # a message that is not one frame, or a datagram above max_frame
    reply_to: Any  # where the reply goes (the transport's own address form)
    client: Callable[[], bytes]  # the client's key for the per-client limits (docs/protocol.md, "Limits")


def parse_udp(endpoint: str, option: str = "--bind") -> tuple[socket.AddressFamily, str, int]:
    """``udp://HOST:PORT`` as (address family, host, port); PORT ``*`` is 0 (a free one). InputError else."""
    rest = endpoint.partition("://")[2]
    host, sep, port = rest.rpartition(":")
    host = host.strip("[]")
    host = "127.0.0.1" if host == "localhost" else host
    try:
        addr = ipaddress.ip_address(host)
        num = 0 if port == "*" else int(port)
        if not sep or not 0 <= num <= 65535 or (num == 0 and port != "*"):
            raise ValueError
    except ValueError:
        raise InputError(option, "", "udp://HOST:PORT with HOST an IP address (or localhost) and PORT "
                                     "1-65535 or *", repr(endpoint)) from None
    return (socket.AF_INET6 if addr.version == 6 else socket.AF_INET), host, num


# ------------------------------------------------------------------ the service's side


class ZmqListener:
    """A ZeroMQ ROUTER bound to ``bind`` (tcp://, ipc://)."""

    def __init__(self, bind: str):
        self._ctx = zmq.Context()
        self.socket = self._ctx.socket(zmq.ROUTER)
        self.socket.setsockopt(zmq.MAXMSGSIZE, HARD_FRAME_LIMIT)  # above it ZeroMQ drops the peer
        self.socket.setsockopt(zmq.LINGER, 1000)  # [ms] replies already sent still leave on close
        try:
            self.socket.bind(bind)
        except zmq.ZMQError as exc:
            self.close()
            raise InputError("--bind", "", "a free endpoint to bind (tcp://HOST:PORT, ipc://PATH, "
                                           "udp://127.0.0.1:PORT)", f"{bind!r} ({exc})") from None
        self.endpoint: str = self.socket.getsockopt_string(zmq.LAST_ENDPOINT)

    def wait(self, timeout_ms: int) -> bool:
        """True when a request is queued (waits up to ``timeout_ms`` [ms])."""
        return bool(self.socket.poll(timeout_ms))

    def receive(self) -> Incoming | None:
        """The next queued request, or None when none is queued."""
        try:
            zframes = self.socket.recv_multipart(zmq.NOBLOCK, copy=False)
        except zmq.Again:
            return None
        frames = [f.bytes for f in zframes]
        ident, body = frames[0], frames[1:]
        envelope = [ident, b""] if len(body) >= 2 and body[0] == b"" else [ident]
        client = lambda: _zmq_client(zframes[-1], ident)  # noqa: E731 — only hellos need it
        if len(body) - (len(envelope) - 1) != 1:
            why = f"one frame per message (a DEALER) or an empty delimiter and one frame (a REQ); got {len(body)} frames"
            return Incoming(None, FrameError(Status.BAD_FRAME, why), envelope, client)
        return Incoming(body[-1], None, envelope, client)

    def send(self, reply_to: Any, data: bytes) -> None:
        """Send a reply; dropped when the peer is gone or not reading."""
        try:
            self.socket.send_multipart(reply_to + [data], zmq.NOBLOCK)
        except zmq.Again:
            pass

    def close(self) -> None:
        """Stop receiving; replies already sent still leave (LINGER)."""
        self.socket.close()
        self._ctx.term()


def _zmq_client(frame: zmq.Frame, ident: bytes) -> bytes:
    """The client a request comes from: the peer's IP address (tcp), else its routing identity."""
    try:
        addr = frame.get("Peer-Address")
    except (zmq.ZMQError, AttributeError, TypeError):
        addr = None
    return b"addr:" + addr.encode() if addr else b"id:" + ident


class UdpListener:
    """A UDP socket bound to ``bind`` (udp://HOST:PORT); ``max_frame`` [bytes]: larger datagrams
    are answered FRAME_TOO_LARGE with their true size."""

    def __init__(self, bind: str, max_frame: int):
        family, host, port = parse_udp(bind)
        self.socket = socket.socket(family, socket.SOCK_DGRAM)
        try:
            self.socket.bind((host, port))
        except OSError as exc:
            self.socket.close()
            raise InputError("--bind", "", "a free endpoint to bind", f"{bind!r} ({exc.strerror or exc})") from None
        self.socket.setblocking(False)
        bound = self.socket.getsockname()
        self.endpoint = f"udp://{'[' + bound[0] + ']' if family == socket.AF_INET6 else bound[0]}:{bound[1]}"
        self.max_frame = max_frame
        self._buf = bytearray(min(max_frame, 65535) + 1)  # no UDP payload is longer (MSG_TRUNC tells its size)
        self._view = memoryview(self._buf)
        self._poll = select.poll()
        self._poll.register(self.socket.fileno(), select.POLLIN)

    def wait(self, timeout_ms: int) -> bool:
        """True when a datagram is queued (waits up to ``timeout_ms`` [ms])."""
        return bool(self._poll.poll(timeout_ms))

    def receive(self) -> Incoming | None:
        """The next queued datagram, or None when none is queued."""
        try:  # MSG_TRUNC: n is the datagram's true size, even when it does not fit the buffer
            n, addr = self.socket.recvfrom_into(self._buf, 0, socket.MSG_TRUNC)
        except OSError:  # BlockingIOError: nothing queued (another error: nothing to answer either)
            return None
        client = lambda: b"addr:" + addr[0].encode()  # noqa: E731
        if n > self.max_frame:
            why = f"frame of {n} bytes; at most {self.max_frame} bytes"
            return Incoming(None, FrameError(Status.FRAME_TOO_LARGE, why), addr, client)
        return Incoming(bytes(self._view[:n]), None, addr, client)

    def send(self, reply_to: Any, data: bytes) -> None:
        """Send a reply datagram; dropped when the kernel cannot take it now."""
        try:
            self.socket.sendto(data, reply_to)
        except OSError:
            pass

    def close(self) -> None:
        self.socket.close()


def listen(bind: str, max_frame: int) -> ZmqListener | UdpListener:
    """The listener for ``bind``'s scheme (udp:// or ZeroMQ's)."""
    return UdpListener(bind, max_frame) if bind.startswith("udp://") else ZmqListener(bind)


# ------------------------------------------------------------------ the client's side


class ZmqLink:
    """A client's DEALER socket connected to ``endpoint``."""

    def __init__(self, endpoint: str, context: zmq.Context | None = None):
        self.socket = (context or zmq.Context.instance()).socket(zmq.DEALER)
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.connect(endpoint)

    def send(self, data: bytes) -> None:
        self.socket.send(data)

    def wait(self, timeout_ms: int) -> bool:
        return bool(self.socket.poll(timeout_ms))

    def receive(self) -> bytes:
        return self.socket.recv()

    def close(self) -> None:
        self.socket.close(0)


class UdpLink:
    """A client's UDP socket connected to ``endpoint`` (it then hears only that address).
    OSError from send or receive: the caller says what it means (nothing listening, too large)."""

    def __init__(self, endpoint: str):
        family, host, port = parse_udp(endpoint, "endpoint")
        self.socket = socket.socket(family, socket.SOCK_DGRAM)
        self.socket.connect((host, port))
        self.socket.setblocking(False)
        self._poll = select.poll()
        self._poll.register(self.socket.fileno(), select.POLLIN)

    def send(self, data: bytes) -> None:
        self.socket.send(data)

    def wait(self, timeout_ms: int) -> bool:
        return bool(self._poll.poll(timeout_ms))

    def receive(self) -> bytes:
        return self.socket.recv(MAX_DATAGRAM + 1)

    def close(self) -> None:
        self.socket.close()


def connect(endpoint: str, context: zmq.Context | None = None) -> ZmqLink | UdpLink:
    """The client's link for ``endpoint``'s scheme (udp:// or ZeroMQ's)."""
    return UdpLink(endpoint) if endpoint.startswith("udp://") else ZmqLink(endpoint, context)
