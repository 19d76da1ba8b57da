"""The floor under the service's transport: a bare echo of a command-sized frame, per transport.

Run: ``python benchmarks/bench_transport.py [--ticks 3000] [--rates 200 1000 2000] [--transport tcp ipc udp]``.

A subprocess echoes every frame it receives, through the service's own listener
(:mod:`cdtsqp.service.transport`: a ZeroMQ ROUTER, or a UDP socket); this process sends a
700-byte frame (a command reply's size) every period through the client's link and times send →
echo received. No MessagePack, no control step: what is left of ``bench_service.py``'s
``transport`` column above this is encoding, decoding and the Python around them. Prints p50 /
p99 / max [µs] per transport and rate, with the load.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from cdtsqp.service.transport import connect, listen

BINDS = {"tcp": "tcp://127.0.0.1:*", "udp": "udp://127.0.0.1:*", "ipc": "ipc://{dir}/echo.sock"}


def _echo(bind: str) -> None:
    link = listen(bind, 65536)
    print(link.endpoint, flush=True)
    while True:
        if link.wait(50):
            while (got := link.receive()) is not None:
                link.send(got.reply_to, got.payload)


def bench(transport: str, rate: float, ticks: int, directory: str, warmup: int = 200) -> dict:
    proc = subprocess.Popen([sys.executable, __file__, "--serve", BINDS[transport].format(dir=directory)],
                            stdout=subprocess.PIPE, text=True)
    try:
        link = connect(proc.stdout.readline().strip())
        frame, period, rtt = os.urandom(700), 1.0 / rate, np.empty(ticks)
        start = time.perf_counter()
        for k in range(warmup + ticks):
            wait = start + k * period - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            t0 = time.perf_counter_ns()
            link.send(frame)
            while not link.wait(1000):
                pass
            link.receive()
            if k >= warmup:
                rtt[k - warmup] = (time.perf_counter_ns() - t0) * 1e-3
        link.close()
    finally:
        proc.kill()
        proc.wait()
    return {"transport": transport, "rate_hz": rate, "p50": float(np.median(rtt)),
            "p99": float(np.percentile(rtt, 99)), "max": float(rtt.max())}


def main() -> None:
    if len(sys.argv) == 3 and sys.argv[1] == "--serve":
        return _echo(sys.argv[2])
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=3000)
    parser.add_argument("--rates", type=float, nargs="+", default=[200.0, 1000.0, 2000.0], help="[Hz]")
    parser.add_argument("--transport", nargs="+", default=["tcp", "ipc", "udp"], choices=sorted(BINDS))
    args = parser.parse_args()
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        rows = [bench(tr, r, args.ticks, tmp) for r in args.rates for tr in args.transport]
    print(f"bare echo of a 700-byte frame, {args.ticks} per rate; load {load0:.1f}–{os.getloadavg()[0]:.1f}")
    for r in rows:
        print(f"  {r['rate_hz']:>6g} Hz  {r['transport']:>3}  round trip p50 / p99 / max "
              f"{r['p50']:.0f} / {r['p99']:.0f} / {r['max']:.0f} µs")


if __name__ == "__main__":
    main()
