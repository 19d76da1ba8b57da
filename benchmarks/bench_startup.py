"""Start-up time of the command line: `cdtsqp --help`, `--version` and `validate`, each as a fresh process.

Run: ``python benchmarks/bench_startup.py [--runs 10]``. Every command runs once untimed (warm-up:
byte-code and numba caches), then ``--runs`` times; the table gives the median, min and max wall
time and the median CPU time (user + system of the child), which a busy machine inflates less.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

ROOT = Path(__file__).resolve().parents[1]
CASES = (["--help"], ["--version"], ["validate", "tasks/nao_tray.yaml"])


def cdtsqp_command() -> list[str]:
    """The installed `cdtsqp` script beside this interpreter, else the app through ``python -c``."""
    script = Path(sys.executable).with_name("cdtsqp")
    if script.is_file() and os.access(script, os.X_OK):
        return [str(script)]
    found = shutil.which("cdtsqp")
    return [found] if found else [sys.executable, "-c", "from cdtsqp.cli.main import app; app()"]


def time_once(argv: list[str]) -> tuple[float, float]:
    """(wall, cpu) seconds of one run of ``argv`` (output discarded; a failure raises)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(argv, cwd=ROOT, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10, help="timed runs per command (after one warm-up)")
    args = ap.parse_args()
    base = cdtsqp_command()
    table = Table(title=f"cdtsqp start-up, {args.runs} runs each (s)")
    for col in ("command", "wall median", "wall min", "wall max", "cpu median"):
        table.add_column(col, justify="left" if col == "command" else "right")
    for case in CASES:
        argv = base + case
        time_once(argv)
        walls, cpus = zip(*(time_once(argv) for _ in range(args.runs)))
        table.add_row("cdtsqp " + " ".join(case), f"{statistics.median(walls):.3f}", f"{min(walls):.3f}",
                      f"{max(walls):.3f}", f"{statistics.median(cpus):.3f}")
    Console().print(table)


if __name__ == "__main__":
    main()
