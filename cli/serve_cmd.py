"""`cdtsqp serve`: run a spec's controllers as a service that robots talk to over ZeroMQ."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Optional

import typer
from cdtsqp.cli.common import Spec, spec_path, user_errors
from rich.console import Console

# The defaults of cdtsqp.service.server.DEFAULT_BIND and cdtsqp.service.protocol.MAX_FRAME, spelt
# here so that `cdtsqp --help` need not import the service (ZeroMQ, the scenario); a test checks
# that they agree.
DEFAULT_BIND = "tcp://127.0.0.1:5555"
MAX_FRAME = 64 * 1024


def serve(
    spec: Spec,
    bind: Annotated[str, typer.Option("--bind", help="endpoint to listen on: tcp://HOST:PORT or ipc://PATH "
                                                     "(ZeroMQ), udp://127.0.0.1:PORT (datagrams, loopback only, "
                                                     "the lowest latency); PORT * picks a free one")] = DEFAULT_BIND,
    allow_remote: Annotated[bool, typer.Option("--allow-remote", help="allow a --bind address other than "
                                                                      "loopback (anyone who reaches it can command)")] = False,
    controller: Annotated[Optional[str], typer.Option("--controller", "-c", help="default controller of a "
                                                      "session (default: the spec's first)")] = None,
    timeout: Annotated[float, typer.Option("--timeout", help="close a session idle for this long, in seconds")] = 10.0,
    max_sessions: Annotated[int, typer.Option("--max-sessions", min=1, help="most sessions open at once")] = 32,
    max_frame: Annotated[int, typer.Option("--max-frame", min=256, help="largest request frame, in bytes")] = MAX_FRAME,
    max_sessions_per_client: Annotated[int, typer.Option("--max-sessions-per-client", min=1, help="most sessions "
                                                         "one client (peer address) holds at once")] = 16,
    hello_rate: Annotated[float, typer.Option("--hello-rate", min=0.001, help="hellos per second one client may "
                                              "send, sustained")] = 20.0,
    hello_burst: Annotated[int, typer.Option("--hello-burst", min=1, help="hellos one client may send at once")] = 40,
    token_file: Annotated[Optional[Path], typer.Option("--token-file", help="file holding a shared secret every "
                                                       "hello must carry (use it with --allow-remote)")] = None,
    output: Annotated[Optional[Path], typer.Option("--out", "--output", help="recording directory (default: "
                                                                             "the spec's output)", metavar="DIR")] = None,
    no_log: Annotated[bool, typer.Option("--no-log", help="write no recordings")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="no per-session lines on stderr")] = False,
    realtime: Annotated[Optional[int], typer.Option("--realtime", help="run under SCHED_FIFO at this priority "
                                                    "(1-99; Linux, needs root or CAP_SYS_NICE)")] = None,
    spin_us: Annotated[int, typer.Option("--spin-us", min=0, max=100_000, help="after each reply, poll without "
                                         "sleeping for up to this many µs (keeps a core busy; 0: off)")] = 0,
    warm_us: Annotated[int, typer.Option("--warm-us", min=0, max=100_000, help="this many µs before a session's "
                                         "next tick is due, run its controller once (result dropped) to bring "
                                         "the caches back; for rates of 500 Hz and less (0: off)")] = 0,
) -> None:
    """Serve a spec's controllers over ZeroMQ or UDP + MessagePack (protocol: docs/protocol.md).

    Prints one line `listening on ENDPOINT` on stdout when ready; SIGINT/SIGTERM stop it after
    every open session's recording is written (exit 0).
    """
    from cdtsqp.scenario.scenario import load_scenario
    from cdtsqp.service.host import is_loopback, read_token, set_realtime
    from cdtsqp.service.protocol import PROTOCOL_VERSION
    from cdtsqp.service.server import Service, ServiceConfig

    err = Console(stderr=True, highlight=False)
    with user_errors():
        s = load_scenario(spec_path(spec))
        token = read_token(token_file) if token_file is not None else None
        cfg = ServiceConfig(bind=bind, allow_remote=allow_remote, controller=controller, timeout=timeout,
                            max_sessions=max_sessions, max_frame=max_frame, record=not no_log, output=output,
                            max_sessions_per_client=max_sessions_per_client, hello_rate=hello_rate,
                            hello_burst=hello_burst, token=token, spin_us=spin_us,
                            warm_us=warm_us)
        service = Service(s, cfg, log=None if quiet else (lambda m: err.print(m, markup=False, soft_wrap=True)))
        if realtime is not None:
            try:
                set_realtime(realtime)
            except Exception:
                service.close()
                raise
    where = "" if is_loopback(service.endpoint) else "  [not loopback: reachable from the network]"
    if where and token_file is None:
        err.print("warning: --allow-remote without --token-file: anyone who reaches the port can command",
                  markup=False, soft_wrap=True)
    typer.echo(f"listening on {service.endpoint} (protocol v{PROTOCOL_VERSION}, spec {spec}, "
               f"default controller {service.default_controller}){where}")
    sys.stdout.flush()
    report = service.serve()
    closed = ", ".join(f"{n} {why}" for why, n in report.closed.items()) or "none"
    err.print(f"stopped: {report.sessions} sessions (closed: {closed}), {report.ticks} ticks, "
              f"{sum(report.errors.values())} error replies, {len(report.recordings)} recordings written"
              + (f", {report.warm_ups} warm-up steps" if report.warm_ups else "")
              + (f"; control step p50 / p99 / max {report.compute_us['p50']:.0f} / {report.compute_us['p99']:.0f} / "
                 f"{report.compute_us['max']:.0f} µs" if report.compute_us else ""),
              markup=False, soft_wrap=True)
    for f in report.failed_recordings:
        err.print(f"recording not written: {f}", markup=False, soft_wrap=True)
    if report.failed_recordings:
        raise typer.Exit(1)
