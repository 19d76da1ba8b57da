"""The control step after an idle gap: why a step in ``cdtsqp serve`` costs more than back to back.

Run: ``python benchmarks/bench_idle.py [--spec tasks/nao_tray.yaml] [--controller qp-sri]
[--gaps 0 0.2 1 5] [--ticks 300] [--lead 0.3] [--rounds 2]``.

One process, one ControlStep in closed loop on the spec's episode (restarted from Θ₀ every
``--restart`` ticks). Before each timed step the process waits ``gap`` [ms]:

- ``sleep``: ``time.sleep`` (as a service blocked on its socket);
- ``spin``: a loop on ``time.perf_counter`` (as ``serve --spin-us``: the core stays busy);
- ``warm``: sleeps, then ``--lead`` [ms] before the step runs a *second* ControlStep of the same
  spec on the same Θ (its result dropped), so the step's code and the model's data are back in
  the caches without touching the timed step's state (warm starts, x_r branch).

Modes and gaps are interleaved in ``--rounds`` rounds; the table gives each median and its ratio
to the back-to-back step (gap 0) of the same round, with the load and the yardstick. On a quiet
machine the ratios stay near 1; on a shared one, the other processes evict the step's working set
within a few milliseconds, whether the process sleeps or spins (docs/protocol.md, "Latency").
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from cdtsqp.analysis.bench import yardstick_us
from cdtsqp.scenario.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
MODES = ("sleep", "spin", "warm")


def _wait(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def timed_steps(step, shadow, thetas: np.ndarray, gap: float, mode: str, lead: float) -> np.ndarray:
    """Times [µs] of ``step`` on each Θ of ``thetas``, each after a ``gap`` [s] spent as ``mode`` says."""
    out = np.empty(len(thetas))
    for i, theta in enumerate(thetas):
        if gap > 0 and mode == "spin":
            _wait(gap)
        elif gap > 0:
            warm = mode == "warm" and lead < gap
            time.sleep(gap - lead if warm else gap)
            if warm:
                end = time.perf_counter() + lead
                shadow(theta)
                _wait(max(end - time.perf_counter(), 0.0))
        t0 = time.perf_counter_ns()
        step(theta)
        out[i] = (time.perf_counter_ns() - t0) * 1e-3
    return out


def episode(s, controller: str, ticks: int) -> np.ndarray:
    """Θ of ``ticks`` closed-loop ticks of the spec's episode (the states the timed steps see)."""
    step = s.control_step(controller)
    q, out = s.theta0.copy(), np.empty((ticks, s.robot.n))
    for k in range(ticks):
        out[k] = q
        q = np.clip(q + step(q).command.qdot * s.dt, s.robot.q_min, s.robot.q_max)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(ROOT / "tasks" / "nao_tray.yaml"))
    ap.add_argument("--controller", default="qp-sri")
    ap.add_argument("--gaps", type=float, nargs="+", default=[0.2, 1.0, 5.0], help="[ms] (0, back to back, is always run)")
    ap.add_argument("--ticks", type=int, default=300, help="timed steps per mode, gap and round")
    ap.add_argument("--lead", type=float, default=0.3, help="[ms] warm: the second step this long before the timed one")
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    s = load_scenario(args.spec)
    thetas = episode(s, args.controller, args.ticks)
    step, shadow = s.control_step(args.controller), s.control_step(args.controller)
    for theta in thetas:  # both warm (compiled, solver set up) before anything is timed
        step(theta), shadow(theta)
    yard, load0 = yardstick_us(), os.getloadavg()[0]
    gaps = [g for g in args.gaps if g > 0]
    med: dict[tuple[float, str], list[float]] = {}
    for _ in range(args.rounds):
        base = float(np.median(timed_steps(step, shadow, thetas, 0.0, "sleep", 0.0)))
        med.setdefault((0.0, "back to back"), []).append(base)
        for gap in gaps:
            for mode in MODES:
                t = float(np.median(timed_steps(step, shadow, thetas, gap * 1e-3, mode, args.lead * 1e-3)))
                med.setdefault((gap, mode), []).append(t)
                med.setdefault((gap, mode + " ÷"), []).append(t / base)
    table = Table(title=f"{Path(args.spec).name}, {args.controller}: the step after an idle gap, {args.ticks} steps "
                        f"per cell and round; yardstick {yard:.1f} / {yardstick_us():.1f} µs, load "
                        f"{load0:.1f}–{os.getloadavg()[0]:.1f}")
    table.add_column("gap [ms]", justify="right")
    table.add_column("mode")
    table.add_column("step p50 per round [µs]", justify="right")
    table.add_column("÷ back to back, same round", justify="right")
    table.add_row("0", "back to back", " / ".join(f"{v:.0f}" for v in med[(0.0, "back to back")]), "1")
    for gap in gaps:
        for mode in MODES:
            table.add_row(f"{gap:g}", mode + (f" (lead {args.lead:g} ms)" if mode == "warm" else ""),
                          " / ".join(f"{v:.0f}" for v in med[(gap, mode)]),
                          " / ".join(f"{v:.2f}" for v in med[(gap, mode + ' ÷')]))
    Console(width=160).print(table)


if __name__ == "__main__":
    main()
