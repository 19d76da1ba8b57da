"""Round-trip latency of the controller service on loopback: NAO tray task, QP-SRI, 200 Hz and 1 kHz.

Run: ``python benchmarks/bench_service.py [--ticks 20000] [--rates 200 1000] [--realtime 20] [--json]``.

For each rate it starts ``cdtsqp serve`` (a subprocess, tcp://127.0.0.1, a free port) on a copy
of tasks/nao_tray.yaml whose dt is the period (so the controller's velocity box matches the
rate), opens one session and plays the robot in closed loop (Θ += q̇ dt), sending a tick every
period on a fixed schedule. Round trip = ``Client.tick`` from before encoding the request to the
decoded command (client send → command received). ``compute`` is the service's time for the
control step (kinematics to q̇), ``service`` its time from reading the frame to the reply built
(compute + decoding, checks, logging); ``transport`` = round trip − service is ZeroMQ, the
kernel and the client's encoding/decoding. ``--realtime P`` runs the service (``serve --realtime``)
and this client under SCHED_FIFO priority P (needs root or CAP_SYS_NICE): on a machine busy with
other work, ticks then preempt it instead of waiting for a time slice.
"""

from __future__ import annotations

import argparse
import json
import selectors
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from rich.console import Console
from rich.table import Table

from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.service.client import Client
from cdtsqp.service.server import set_realtime

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "tasks" / "nao_tray.yaml"


def _spec_at(rate: float, directory: Path) -> Path:
    data = yaml.safe_load(SPEC.read_text())
    data.update(dt=1.0 / rate, output=str(directory))
    path = directory / f"nao_tray_{rate:g}hz.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _serve(spec: Path, controller: str, realtime: int | None, spin_us: int = 0) -> tuple[subprocess.Popen, str]:
    cmd = [sys.executable, "-c", "from cdtsqp.cli.main import app; app()", "serve", str(spec), "--bind",
           "tcp://127.0.0.1:*", "--controller", controller, "--no-log", "--quiet", "--timeout", "30",
           "--spin-us", str(spin_us)]
    cmd += ["--realtime", str(realtime)] if realtime is not None else []
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, cwd=ROOT)
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    line = proc.stdout.readline() if sel.select(timeout=60) else ""
    if not line.startswith("listening on "):
        proc.kill()
        raise RuntimeError("cdtsqp serve did not start (see its stderr above)")
    return proc, line.split()[2]


def bench(rate: float, ticks: int, controller: str, warmup: int, directory: Path, realtime: int | None = None,
          spin_us: int = 0) -> dict:
    """Round-trip and compute times [µs] of ``ticks`` ticks sent at ``rate`` [Hz]."""
    spec = _spec_at(rate, directory)
    s = load_scenario(spec)
    proc, endpoint = _serve(spec, controller, realtime, spin_us)
    period = 1.0 / rate  # [s]
    rtt, compute, service = np.empty(ticks), np.empty(ticks), np.empty(ticks)
    late = 0
    try:
        with Client(endpoint, timeout=5) as c:
            c.hello(s.robot.name, s.robot.joint_names)
            if realtime is not None:
                set_realtime(realtime)  # after the client's ZeroMQ threads exist
            q = s.theta0.copy()
            for k in range(warmup):
                q = q + c.tick(q, k * period).qdot * period
            start = time.perf_counter()
            for k in range(ticks):
                wait = start + k * period - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
                else:
                    late += 1
                t0 = time.perf_counter_ns()
                cmd = c.tick(q, (warmup + k) * period)
                rtt[k] = (time.perf_counter_ns() - t0) * 1e-3
                compute[k], service[k] = cmd.compute_us, cmd.service_us
                q = np.clip(q + cmd.qdot * period, s.robot.q_min, s.robot.q_max)
            wall = time.perf_counter() - start
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(60)
    stats = lambda a: {"p50": float(np.median(a)), "p99": float(np.percentile(a, 99)), "max": float(a.max())}
    return {"rate_hz": rate, "ticks": ticks, "controller": controller, "realtime": realtime, "spin_us": spin_us,
            "round_trip_us": stats(rtt),
            "compute_us": stats(compute), "service_us": stats(service), "transport_us": stats(rtt - service),
            "late_sends": late, "achieved_hz": ticks / wall}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=20000)
    parser.add_argument("--rates", type=float, nargs="+", default=[200.0, 1000.0], help="[Hz]")
    parser.add_argument("--controller", default="qp-sri")
    parser.add_argument("--warmup", type=int, default=200)
    parser.add_argument("--realtime", type=int, default=None, help="SCHED_FIFO priority of service and client")
    parser.add_argument("--spin-us", type=int, nargs="+", default=[0],
                        help="the service's --spin-us; several values run one after the other per rate")
    parser.add_argument("--json", action="store_true", help="print JSON instead of the table")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = [bench(r, args.ticks, args.controller, args.warmup, Path(tmp), args.realtime, spin)
                for r in args.rates for spin in args.spin_us]
    if args.json:
        print(json.dumps({"spec": str(SPEC), "loopback": True, "results": rows}, indent=2))
        return
    rt = f", SCHED_FIFO {args.realtime}" if args.realtime is not None else ""
    t = Table(title=f"cdtsqp serve round trip on loopback: nao_tray, {args.controller}, {args.ticks} ticks per rate{rt}")
    for col in ("rate [Hz]", "spin [µs]", "round trip p50 / p99 / max [µs]", "compute p50 / p99 [µs]", "service p50 / p99 [µs]",
                "transport p50 / p99 [µs]", "late sends", "achieved [Hz]"):
        t.add_column(col, justify="right")
    for r in rows:
        a, c, v, x = (r[k] for k in ("round_trip_us", "compute_us", "service_us", "transport_us"))
        t.add_row(f"{r['rate_hz']:g}", str(r["spin_us"]), f"{a['p50']:.0f} / {a['p99']:.0f} / {a['max']:.0f}", f"{c['p50']:.0f} / {c['p99']:.0f}",
                  f"{v['p50']:.0f} / {v['p99']:.0f}", f"{x['p50']:.0f} / {x['p99']:.0f}", str(r["late_sends"]),
                  f"{r['achieved_hz']:.1f}")
    Console().print(t)


if __name__ == "__main__":
    main()
