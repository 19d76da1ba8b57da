"""Who may open a session (docs/protocol.md, "Limits"): the shared token, the per-client hello
rate (a token bucket) and the per-client session count.

A client is the peer's IP address (tcp, udp), else its ZeroMQ routing identity: the key the
transport gives. Its state is dropped once it holds no session and its bucket is full again, so
a closed session leaves nothing behind.
"""

from __future__ import annotations

import hmac
from dataclasses import dataclass

from cdtsqp.service.protocol import Status
from cdtsqp.service.session import Refused


@dataclass
class _Client:
    """One client's open sessions and hello bucket (hellos it may still send now)."""

    bucket: float
    refilled: float  # [s] monotonic time the bucket was last brought up to date
    sessions: int = 0


class Admission:
    """The service's per-client limits: ``rate`` [1/s] sustained hellos, ``burst`` at once,
    ``per_client`` open sessions, and ``token`` (None: no secret) in every hello."""

    def __init__(self, rate: float, burst: int, per_client: int, token: str | None):
        self.rate, self.burst, self.per_client, self._token = float(rate), int(burst), int(per_client), token
        self._clients: dict[bytes, _Client] = {}

    def _client(self, key: bytes, now: float) -> _Client:
        c = self._clients.get(key)
        if c is None:
            c = self._clients[key] = _Client(float(self.burst), now)
        return c

    def take_hello(self, key: bytes, now: float) -> None:
        """Spend one hello of client ``key``'s bucket (Refused RATE_LIMITED when it is empty).
        Every hello counts, refused ones too: this comes before any other check."""
        c = self._client(key, now)
        c.bucket = min(float(self.burst), c.bucket + (now - c.refilled) * self.rate)
        c.refilled = now
        if c.bucket < 1.0:
            wait = (1.0 - c.bucket) / self.rate
            raise Refused(Status.RATE_LIMITED, f"at most {self.rate:g} hellos per second from one client "
                                               f"(bursts of {self.burst}); retry in {wait:.3g} s")
        c.bucket -= 1.0

    def check_token(self, token: str | None) -> None:
        """Refused UNAUTHORIZED unless ``token`` is the service's (compared in constant time)."""
        if self._token is None:
            return
        if token is None or not hmac.compare_digest(token.encode("utf-8", "surrogatepass"),
                                                    self._token.encode("utf-8", "surrogatepass")):
            raise Refused(Status.UNAUTHORIZED, "the service's token in hello.token (serve --token-file); "
                                               + ("it is missing" if token is None else "it does not match"))

    def check_room(self, key: bytes, now: float) -> None:
        """Refused CLIENT_LIMIT when client ``key`` already holds ``per_client`` sessions."""
        if self._client(key, now).sessions >= self.per_client:  # (in-process callers skip take_hello)
            raise Refused(Status.CLIENT_LIMIT, f"at most {self.per_client} open sessions per "
                                               "client (peer address); close one first")

    def opened(self, key: bytes, now: float) -> None:
        """Client ``key`` holds one more session."""
        self._client(key, now).sessions += 1

    def closed(self, key: bytes) -> None:
        """Client ``key`` holds one session fewer."""
        c = self._clients.get(key)
        if c is not None:
            c.sessions -= 1

    def forget_idle(self, now: float) -> None:
        """Drop every client that holds no session and whose bucket has refilled (its state
        would be the same as a new client's)."""
        full = self.burst / self.rate
        for key in [k for k, c in self._clients.items() if c.sessions <= 0 and now - c.refilled >= full]:
            del self._clients[key]

    def __len__(self) -> int:
        """Clients with state kept (tests: nothing is left behind)."""
        return len(self._clients)
