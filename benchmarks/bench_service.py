"""Round-trip latency of the controller service on loopback: NAO tray task, QP-SRI, 200 Hz, 1 kHz, 2 kHz.

Run: ``python benchmarks/bench_service.py [--ticks 20000] [--rates 200 1000 2000] [--transport tcp udp ipc]
[--moving [plain] [full]] [--spin-us 0 800] [--warm-us 0 500] [--realtime 20] [--json]``.

For each rate (and ``--transport``: tcp://127.0.0.1, udp://127.0.0.1, ipc://; a free port) it
starts ``cdtsqp serve`` (a subprocess) on a copy
of tasks/nao_tray.yaml whose dt is the period (so the controller's velocity box matches the
rate), opens one session and plays the robot in closed loop (Θ += q̇ dt), sending a tick every
period on a fixed schedule. Round trip = ``Client.tick`` from before encoding the request to the
decoded command (client send → command received). ``compute`` is the service's time for the
control step (kinematics to q̇), ``service`` its time from reading the frame to the reply built
(compute + decoding, checks, logging); ``transport`` = round trip − service is ZeroMQ (or the
UDP socket), the kernel, the service's reply encoding and the client's encoding/decoding.
``--moving``: every tick streams the tray's absolute pose on a 1 cm circle (``plain``: the
service's fast path; ``full``: the same target with ``timing: quintic``, its default, which
sends the tick through the full validation: the two side by side, same run).

**In-service against in-process, same run:** the client holds the same ControlStep (same spec,
same controller) and, after every block of ``--block`` ticks, replays that block's Θ through it
back to back, as ``cdtsqp bench`` times a tick; it checks that its q̇ equals the service's
(bit for bit: the same controller on the same inputs) and prints both medians and their ratio.
The load average and the yardstick (LAPACK SVD of a 13×10 matrix, ``cdtsqp bench``) are printed
with the figures. ``--spin-us`` runs the service with ``serve --spin-us`` (after a reply, poll
without sleeping for up to that long: the core and its caches stay warm; several values run one
after the other per rate). ``--warm-us`` runs it with ``serve --warm-us`` (a warm-up step of the
session's controller that long before each tick is due: cdtsqp/service/warmup.py). ``--realtime P`` runs the service (``serve --realtime``) and this
client under SCHED_FIFO priority P (needs root or CAP_SYS_NICE).
"""

from __future__ import annotations

import argparse
import json
import os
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

from cdtsqp.analysis.bench import yardstick_us
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.service.client import Client
from cdtsqp.service.host import set_realtime

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "tasks" / "nao_tray.yaml"


def _spec_at(rate: float, directory: Path) -> Path:
    data = yaml.safe_load(SPEC.read_text())
    data.update(dt=1.0 / rate, output=str(directory))
    path = directory / f"nao_tray_{rate:g}hz.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


BINDS = {"tcp": "tcp://127.0.0.1:*", "udp": "udp://127.0.0.1:*", "ipc": "ipc://{dir}/serve.sock"}


def _serve(spec: Path, controller: str, realtime: int | None, spin_us: int = 0,
           transport: str = "tcp", warm_us: int = 0) -> tuple[subprocess.Popen, str]:
    cmd = [sys.executable, "-c", "from cdtsqp.cli.main import app; app()", "serve", str(spec), "--bind",
           BINDS[transport].format(dir=spec.parent), "--controller", controller, "--no-log", "--quiet", "--timeout", "30",
           "--spin-us", str(spin_us), "--warm-us", str(warm_us)]
    cmd += ["--realtime", str(realtime)] if realtime is not None else []
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, cwd=ROOT)
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    line = proc.stdout.readline() if sel.select(timeout=60) else ""
    if not line.startswith("listening on "):
        proc.kill()
        raise RuntimeError("cdtsqp serve did not start (see its stderr above)")
    return proc, line.split()[2]


#: --moving: the tray's absolute pose on a circle of CIRCLE_M [m] in the horizontal plane, one turn per CIRCLE_S [s]
CIRCLE_M, CIRCLE_S = 0.01, 2.0


def moving_target(s, t: float, full: bool = False) -> dict:
    """The tray_pose target at time t [s]: the spec's, its position on the --moving circle.
    ``full``: with ``timing: quintic`` (the default, so the same target) added, which the
    service's fast path does not take: the tick then goes through the full validation."""
    base = next(ts.target for ts in s.spec.tasks if ts.name == "tray_pose")
    x, y, z = base.position
    a = 2 * np.pi * t / CIRCLE_S
    target = {"position": [x + CIRCLE_M * float(np.cos(a)), y + CIRCLE_M * float(np.sin(a)), z], "rpy": list(base.rpy)}
    return {"tray_pose": {**target, "timing": "quintic"} if full else target}


def bench(rate: float, ticks: int, controller: str, warmup: int, directory: Path, realtime: int | None = None,
          spin_us: int = 0, block: int = 200, transport: str = "tcp", moving: str | None = None,
          warm_us: int = 0) -> dict:
    """Round-trip and compute times [µs] of ``ticks`` ticks sent at ``rate`` [Hz], and the same
    ControlStep's tick in this process on the same Θ (replayed back to back after each block).
    ``moving`` ("plain" or "full"): every tick carries a tray_pose target (:func:`moving_target`);
    the in-process replay sets the same target (``ControlStep.set_target``, untimed) before each step."""
    spec = _spec_at(rate, directory)
    s = load_scenario(spec)
    local = s.control_step(controller)  # the service's controller, in this process
    proc, endpoint = _serve(spec, controller, realtime, spin_us, transport, warm_us)
    aim = (lambda t: moving_target(s, t, moving == "full")) if moving else (lambda t: None)

    def local_tick(theta, t):
        for name, target in (aim(t) or {}).items():
            local.set_target(name, target, theta)
        return local(theta)

    period = 1.0 / rate  # [s]
    rtt, compute, service, inproc = (np.empty(ticks) for _ in range(4))
    late, mismatch = 0, 0.0
    qs, qdots = np.empty((block, s.robot.n)), np.empty((block, s.robot.n))
    load0 = os.getloadavg()[0]
    try:
        with Client(endpoint, timeout=5) as c:
            c.hello(s.robot.name, s.robot.joint_names)
            if realtime is not None:
                set_realtime(realtime)  # after the client's ZeroMQ threads exist
            q = s.theta0.copy()
            for k in range(warmup):
                cmd = c.tick(q, k * period, aim(k * period))
                local_tick(q, k * period)  # the local step follows the same Θ sequence (its state matches the service's)
                q = np.clip(q + cmd.qdot * period, s.robot.q_min, s.robot.q_max)
            start, wall = time.perf_counter(), 0.0
            for k0 in range(0, ticks, block):
                n = min(block, ticks - k0)
                for j in range(n):
                    k = k0 + j
                    wait = start + j * period - time.perf_counter()
                    if wait > 0:
                        time.sleep(wait)
                    else:
                        late += 1
                    targets = aim((warmup + k) * period)
                    t0 = time.perf_counter_ns()
                    cmd = c.tick(q, (warmup + k) * period, targets)
                    rtt[k] = (time.perf_counter_ns() - t0) * 1e-3
                    compute[k], service[k] = cmd.compute_us, cmd.service_us
                    qs[j], qdots[j] = q, cmd.qdot
                    q = np.clip(q + cmd.qdot * period, s.robot.q_min, s.robot.q_max)
                wall += time.perf_counter() - start
                for j in range(n):  # the same ticks in this process, back to back (as the bench runs them)
                    theta = qs[j].copy()
                    for name, target in (aim((warmup + k0 + j) * period) or {}).items():
                        local.set_target(name, target, theta)
                    t0 = time.perf_counter_ns()
                    res = local(theta)
                    inproc[k0 + j] = (time.perf_counter_ns() - t0) * 1e-3
                    mismatch = max(mismatch, float(np.abs(res.command.qdot - qdots[j]).max()))
                start = time.perf_counter() + period  # the next block keeps the period
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(60)
    stats = lambda a: {"p50": float(np.median(a)), "p99": float(np.percentile(a, 99)), "max": float(a.max())}
    return {"rate_hz": rate, "ticks": ticks, "controller": controller, "realtime": realtime, "spin_us": spin_us,
            "warm_us": warm_us, "transport": transport, "moving": moving,
            "round_trip_us": stats(rtt),
            "compute_us": stats(compute), "service_us": stats(service), "transport_us": stats(rtt - service),
            "in_process_us": stats(inproc), "step_ratio": float(np.median(compute) / np.median(inproc)),
            "qdot_mismatch": mismatch, "late_sends": late, "achieved_hz": ticks / wall,
            "load": [load0, os.getloadavg()[0]]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=20000)
    parser.add_argument("--rates", type=float, nargs="+", default=[200.0, 1000.0, 2000.0], help="[Hz]")
    parser.add_argument("--controller", default="qp-sri")
    parser.add_argument("--warmup", type=int, default=200)
    parser.add_argument("--block", type=int, default=200, help="ticks between in-process replays")
    parser.add_argument("--realtime", type=int, default=None, help="SCHED_FIFO priority of service and client")
    parser.add_argument("--spin-us", type=int, nargs="+", default=[0],
                        help="the service's --spin-us; several values run one after the other per rate")
    parser.add_argument("--warm-us", type=int, nargs="+", default=[0],
                        help="the service's --warm-us (a warm-up step this long before each tick); several values "
                             "run one after the other per rate")
    parser.add_argument("--transport", nargs="+", default=["tcp"], choices=sorted(BINDS),
                        help="the service's --bind scheme (loopback); several run one after the other per rate")
    parser.add_argument("--moving", nargs="*", choices=["plain", "full"], default=None,
                        help="every tick carries a new tray_pose target (its position on a "
                             f"{CIRCLE_M * 100:g} cm circle, one turn per {CIRCLE_S:g} s): plain (the default: the "
                             "fast path) and/or full (the same target with timing: quintic, the full validation)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of the table")
    args = parser.parse_args()
    yard = yardstick_us()
    with tempfile.TemporaryDirectory() as tmp:
        moving = [None] if args.moving is None else (args.moving or ["plain"])
        rows = [bench(r, args.ticks, args.controller, args.warmup, Path(tmp), args.realtime, spin, args.block, tr, mv, warm)
                for r in args.rates for tr in args.transport for spin in args.spin_us for warm in args.warm_us
                for mv in moving]
    yard_end = yardstick_us()
    if args.json:
        print(json.dumps({"spec": str(SPEC), "loopback": True, "yardstick_us": [yard, yard_end], "results": rows},
                         indent=2))
        return
    rt = f", SCHED_FIFO {args.realtime}" if args.realtime is not None else ""
    rt += ", a tray_pose target every tick (--moving)" if args.moving is not None else ""
    t = Table(title=f"cdtsqp serve round trip on loopback: nao_tray, {args.controller}, {args.ticks} ticks per rate{rt}; "
                    f"yardstick {yard:.1f} / {yard_end:.1f} µs (start / end)")
    for col in ("rate [Hz]", "transport", "targets", "spin [µs]", "warm [µs]", "round trip p50 / p99 / max [µs]", "compute p50 / p99 [µs]",
                "in-process step p50 / p99 [µs]", "in-service ÷ in-process", "service p50 / p99 [µs]",
                "transport p50 / p99 [µs]", "late sends", "achieved [Hz]", "load"):
        t.add_column(col, justify="right")
    for r in rows:
        a, c, i, v, x = (r[k] for k in ("round_trip_us", "compute_us", "in_process_us", "service_us", "transport_us"))
        t.add_row(f"{r['rate_hz']:g}", r["transport"], r["moving"] or "none", str(r["spin_us"]), str(r["warm_us"]), f"{a['p50']:.0f} / {a['p99']:.0f} / {a['max']:.0f}",
                  f"{c['p50']:.0f} / {c['p99']:.0f}", f"{i['p50']:.0f} / {i['p99']:.0f}", f"{r['step_ratio']:.2f}",
                  f"{v['p50']:.0f} / {v['p99']:.0f}", f"{x['p50']:.0f} / {x['p99']:.0f}", str(r["late_sends"]),
                  f"{r['achieved_hz']:.1f}", f"{r['load'][0]:.1f}–{r['load'][1]:.1f}")
    Console(width=220).print(t)
    worst = max(r["qdot_mismatch"] for r in rows)
    print(f"in-process q̇ against the service's: largest difference {worst:.1e} rad/s (the same controller on the same Θ)")


if __name__ == "__main__":
    main()
