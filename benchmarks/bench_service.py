"""Round-trip latency of the controller service on loopback: NAO tray task, QP-SRI, 200 Hz and 1 kHz.

Run: ``python benchmarks/bench_service.py [--ticks 20000] [--rates 200 1000] [--json]``.

For each rate it starts ``cdtsqp serve`` (a subprocess, tcp://127.0.0.1, a free port) on a copy
of tasks/nao_tray.yaml whose dt is the period (so the controller's velocity box matches the
rate), opens one session and plays the robot in closed loop (Θ += q̇ dt), sending a tick every
period on a fixed schedule. Round trip = ``Client.tick`` from before encoding the request to the
decoded command (client send → command received). ``compute`` is the service's own time for
the control step (kinematics to q̇), so round trip − compute is the transport and protocol cost.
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

from cdtsqp.client import Client
from cdtsqp.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "tasks" / "nao_tray.yaml"


def _spec_at(rate: float, directory: Path) -> Path:
    data = yaml.safe_load(SPEC.read_text())
    data.update(dt=1.0 / rate, output=str(directory))
    path = directory / f"nao_tray_{rate:g}hz.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _serve(spec: Path, controller: str) -> tuple[subprocess.Popen, str]:
    cmd = [sys.executable, "-c", "from cli.main import app; app()", "serve", str(spec), "--bind",
           "tcp://127.0.0.1:*", "--controller", controller, "--no-log", "--quiet", "--timeout", "30"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, cwd=ROOT)
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    if not sel.select(timeout=60):
        proc.kill()
        raise RuntimeError("cdtsqp serve did not start")
    return proc, proc.stdout.readline().split()[2]


def bench(rate: float, ticks: int, controller: str, warmup: int, directory: Path) -> dict:
    """Round-trip and compute times [µs] of ``ticks`` ticks sent at ``rate`` [Hz]."""
    spec = _spec_at(rate, directory)
    s = load_scenario(spec)
    proc, endpoint = _serve(spec, controller)
    period = 1.0 / rate  # [s]
    rtt, compute = np.empty(ticks), np.empty(ticks)
    late = 0
    try:
        with Client(endpoint, timeout=5) as c:
            c.hello(s.robot.name, s.robot.joint_names)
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
                compute[k] = cmd.compute_us
                q = np.clip(q + cmd.qdot * period, s.robot.q_min, s.robot.q_max)
            wall = time.perf_counter() - start
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(60)
    stats = lambda a: {"p50": float(np.median(a)), "p99": float(np.percentile(a, 99)), "max": float(a.max())}
    return {"rate_hz": rate, "ticks": ticks, "controller": controller, "round_trip_us": stats(rtt),
            "compute_us": stats(compute), "late_sends": late, "achieved_hz": ticks / wall}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=20000)
    parser.add_argument("--rates", type=float, nargs="+", default=[200.0, 1000.0], help="[Hz]")
    parser.add_argument("--controller", default="qp-sri")
    parser.add_argument("--warmup", type=int, default=200)
    parser.add_argument("--json", action="store_true", help="print JSON instead of the table")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = [bench(r, args.ticks, args.controller, args.warmup, Path(tmp)) for r in args.rates]
    if args.json:
        print(json.dumps({"spec": str(SPEC), "loopback": True, "results": rows}, indent=2))
        return
    t = Table(title=f"cdtsqp serve round trip on loopback: nao_tray, {args.controller}, {args.ticks} ticks per rate")
    for col in ("rate [Hz]", "round trip p50 [µs]", "p99 [µs]", "max [µs]", "compute p50 [µs]", "compute p99 [µs]",
                "late sends", "achieved [Hz]"):
        t.add_column(col, justify="right")
    for r in rows:
        a, c = r["round_trip_us"], r["compute_us"]
        t.add_row(f"{r['rate_hz']:g}", f"{a['p50']:.0f}", f"{a['p99']:.0f}", f"{a['max']:.0f}", f"{c['p50']:.0f}",
                  f"{c['p99']:.0f}", str(r["late_sends"]), f"{r['achieved_hz']:.1f}")
    Console().print(t)


if __name__ == "__main__":
    main()
