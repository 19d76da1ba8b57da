"""Per-stage cost of a control tick (thin wrapper of cdtsqp.analysis.bench, the code behind `cdtsqp bench`).

Run: ``python benchmarks/bench_tick.py [--ticks 2000] [--robot nao|panda ...] [--no-scaling]``.
"""

from __future__ import annotations

import argparse

from rich.console import Console

from cdtsqp.analysis.bench import ROBOTS, run_bench
from cdtsqp.analysis.bench_report import rich_tables


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=2000)
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--robot", nargs="+", default=list(ROBOTS), choices=list(ROBOTS))
    ap.add_argument("--no-scaling", action="store_true", help="skip the synthetic dual chains")
    args = ap.parse_args()
    res = run_bench(args.robot, args.ticks, args.warmup, scaling=not args.no_scaling)
    Console(width=200).print(rich_tables(res))


if __name__ == "__main__":
    main()
