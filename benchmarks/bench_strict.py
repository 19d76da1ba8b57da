"""The strict path compiled against its Python reference, interleaved in one process.

Run: ``python benchmarks/bench_strict.py [--ticks 1500] [--block 50] [--case SPEC:CONTROLLER ...]``.

Per case (a shipped scenario and one of its strict controllers), two closed-loop kinematic
episodes from the spec's start, ``Θ ← Θ + dt q̇``: one with the controller as shipped (laws
(8)–(10) in one compiled call, cdtsqp/control/strict_kernel.py; the strict QP's solver skipped
when no bound is active, cdtsqp/control/strict_qp.py) and one with ``reference=True`` (the
Python path). They alternate in blocks of ``--block`` ticks so both see the same phases of a
noisy machine; the table gives the median tick [µs] (``ControlStep`` call: tasks, law) and the
ratio compiled ÷ reference of this run, the compiled tick ÷ the soft NAO tray tick
(``tasks/nao_tray.yaml`` closed-form SRI, a third episode interleaved in the same blocks: issue
17's "nao_tray_priority ≤ 100 µs" was set where that tick took 52–55 µs, i.e. ≈ 1.9× it), plus
the largest difference of the compiled command
from the reference's at the same Θ over the first block (a third, untimed reference step fed
the compiled episode's Θ: the two episodes themselves drift apart where the law is sensitive).
"""

from __future__ import annotations

import argparse
import gc
import statistics
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from cdtsqp.control.step import ControlStep
from cdtsqp.scenario.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
CASES = [("nao_tray_priority", "cf-sri"), ("nao_tray_priority", "cf-dls"), ("nao_tray_priority", "cf-pinv"),
         ("nao_tray_priority", "qp-sri"), ("panda_box", "qp-sri"), ("panda_box", "cf-sri"),
         ("nao_tray", "cf-sri")]


class Episode:
    def __init__(self, spec: str, controller: str, reference: bool):
        sc = load_scenario(ROOT / "tasks" / f"{spec}.yaml")
        self.step: ControlStep = sc.control_step(controller)
        self.step.controller.reference = reference
        self.theta = sc.theta0.copy()
        self.dt = sc.dt
        self.q: list[float] = []

    def tick(self, shadow: ControlStep | None = None) -> float:
        t0 = time.perf_counter()
        qdot = self.step(self.theta).command.qdot
        us = (time.perf_counter() - t0) * 1e6
        if shadow is not None:
            ref = shadow(self.theta).command.qdot
            self.q.append(float(np.abs(qdot - ref).max()) / max(1.0, float(np.abs(ref).max())))
        self.theta = self.theta + self.dt * qdot
        return us


def run_case(spec: str, controller: str, ticks: int, block: int, warmup: int = 100) -> dict:
    fast, ref = Episode(spec, controller, False), Episode(spec, controller, True)
    for _ in range(warmup):  # (compiles)
        fast.tick(), ref.tick()
    fast = Episode(spec, controller, False)
    ref = Episode(spec, controller, True)
    shadow = Episode(spec, controller, True).step
    soft = Episode("nao_tray", "cf-sri", False)
    for _ in range(warmup):
        soft.tick()
    soft = Episode("nao_tray", "cf-sri", False)
    times = {"fast": [], "ref": [], "soft": []}
    gc.disable()
    try:
        for b in range(0, ticks, block):
            for name, ep in (("fast", fast), ("ref", ref), ("soft", soft)):
                times[name].extend(ep.tick(shadow if b == 0 and ep is fast else None) for _ in range(block))
    finally:
        gc.enable()
    diff = max(fast.q)
    mf, mr, ms = (statistics.median(times[k]) for k in ("fast", "ref", "soft"))
    return {"case": f"{spec} {controller}", "compiled_us": mf, "reference_us": mr, "ratio": mf / mr,
            "soft_us": ms, "per_soft": mf / ms, "diff": diff}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=1500)
    ap.add_argument("--block", type=int, default=50)
    ap.add_argument("--case", action="append", metavar="SPEC:CONTROLLER",
                    help="only this case (repeatable), e.g. nao_tray_priority:qp-sri; run with another tree's "
                         "Python to time that tree on the same cases")
    args = ap.parse_args()
    cases = [tuple(c.split(":", 1)) for c in args.case] if args.case else CASES
    t = Table("case", "compiled [µs]", "reference [µs]", "ratio", "soft NAO tick [µs]", "compiled ÷ soft NAO",
              "max |Δq̇| (first block, relative)")
    for spec, ctrl in cases:
        r = run_case(spec, ctrl, args.ticks, args.block)
        t.add_row(r["case"], f"{r['compiled_us']:.1f}", f"{r['reference_us']:.1f}", f"{r['ratio']:.2f}",
                  f"{r['soft_us']:.1f}", f"{r['per_soft']:.2f}", f"{r['diff']:.1e}")
    Console(width=160).print(t)


if __name__ == "__main__":
    main()
