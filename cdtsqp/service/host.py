"""What the service needs from the machine it runs on: an endpoint check, real-time scheduling,
the token file and the recordings' folder, each refused with an InputError naming the option."""

from __future__ import annotations

import ipaddress
import os
import tempfile
from pathlib import Path

from cdtsqp.errors import InputError
from cdtsqp.service.protocol import MAX_TOKEN


def is_loopback(endpoint: str) -> bool:
    """True for endpoints only this machine can reach: tcp or udp on a loopback host, ipc, inproc."""
    scheme, _, rest = endpoint.partition("://")
    if scheme in ("ipc", "inproc"):
        return True
    if scheme not in ("tcp", "udp") or not rest:
        return False
    host = rest.rsplit(":", 1)[0].strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # '*', an interface name or a host name: not provably loopback


def set_realtime(priority: int) -> int:
    """Run every thread of this process under SCHED_FIFO at ``priority`` (Linux); returns how many.

    For a controller on a busy machine: ticks then preempt ordinary processes instead of waiting
    for a time slice. Threads started later inherit the policy; processes already started (the
    recording worker) keep theirs. Needs root, CAP_SYS_NICE or an rtprio limit; Linux throttles
    real-time threads to 95 % of each core by default.
    """
    if not hasattr(os, "sched_setscheduler"):
        raise InputError("--realtime", "", "Linux (SCHED_FIFO scheduling)", "this platform")
    lo, hi = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
    if not lo <= priority <= hi:
        raise InputError("--realtime", "", f"a SCHED_FIFO priority in {lo}..{hi}", str(priority))
    tids = [int(t) for t in os.listdir("/proc/self/task")]
    try:
        for tid in tids:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError:
        raise InputError("--realtime", "", "permission for SCHED_FIFO (root, CAP_SYS_NICE or an rtprio limit)") from None
    except ProcessLookupError:  # a thread ended meanwhile
        pass
    return len(tids)


def read_token(path: Path) -> str:
    """The shared secret in ``path`` (surrounding whitespace stripped), or InputError naming the file."""
    try:
        text = Path(path).read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("--token-file", "", "a readable UTF-8 file holding the token", f"{str(path)!r} ({exc})") from None
    if not 8 <= len(text) <= MAX_TOKEN:
        raise InputError("--token-file", "", f"a token of 8 to {MAX_TOKEN} characters", f"{len(text)} in {str(path)!r}")
    return text


def check_output(out: Path, what: str) -> None:
    """Recordings can be written into ``out`` (created if missing), or InputError naming it — at
    start, not when the first session closes (docs/protocol.md, "Sessions, timeouts, recordings")."""
    if out.exists() and not out.is_dir():
        raise InputError(what, "", "a directory for recordings", f"{str(out)!r}, which is a file")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".cdtsqp-write-check-"):
            pass
    except OSError as exc:
        raise InputError(what, "", "a writable directory for recordings",
                         f"{str(out)!r} ({exc.strerror or exc})") from None
