"""Samples per second of `cdtsqp sweep` for 1 and 2 workers, on the local pool (and on Ray if
it is installed): the throughput a study of N samples can expect on this machine.

Run: ``python benchmarks/bench_sweep.py [--spec tasks/nao_tray.yaml] [-c cf-sri -c qp-sri]
[--samples 40] [--workers 1 --workers 2] [--engine local --engine ray]``. Each case is a fresh
sweep of ``--samples`` samples (each sample = one full run per controller, no recording) into
a new temporary folder, timed from the call to :func:`cdtsqp.sweep.sweep.run_sweep` to its
Parquet file (the report is not drawn). The figure includes the engine's start-up (forking the
local pool; starting a local Ray instance), which a long sweep amortises, so it is also given
without it: the rate between the first and the last finished sample.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from cdtsqp.sweep.sweep import run_sweep

ROOT = Path(__file__).resolve().parents[1]


def case(spec: Path, samples: int, workers: int, engine: str, controllers: list[str] | None) -> dict:
    stamps: list[float] = []

    def progress(p) -> None:
        if p.done > len(stamps):
            stamps.append(time.perf_counter())

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = run_sweep(spec, samples, controllers=controllers, out=Path(tmp) / "s", engine=engine,
                        workers=workers, report=False, progress=progress)
        wall = time.perf_counter() - t0
    steady = (len(stamps) - 1) / (stamps[-1] - stamps[0]) if len(stamps) > 1 and stamps[-1] > stamps[0] else None
    return {"engine": engine, "workers": workers, "samples": samples, "runs": res.rows, "wall": wall,
            "rate": samples / wall, "steady": steady, "failed": res.failed_runs}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", type=Path, default=ROOT / "tasks" / "nao_tray.yaml")
    ap.add_argument("-c", "--controller", action="append", default=None)
    ap.add_argument("--samples", type=int, default=40)
    ap.add_argument("--workers", type=int, action="append", default=None)
    ap.add_argument("--engine", action="append", default=None, choices=("local", "ray"))
    a = ap.parse_args()
    engines = a.engine or ["local"] + (["ray"] if _has_ray() else [])
    print(f"{a.spec.name}, {a.samples} samples, controllers: {', '.join(a.controller or ['all'])}; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"{'engine':6s} {'workers':>7s} {'wall [s]':>9s} {'samples/s':>10s} {'steady samples/s':>17s} {'failed runs':>12s}")
    for engine in engines:
        for w in a.workers or [1, 2]:
            r = case(a.spec, a.samples, w, engine, a.controller)
            steady = f"{r['steady']:.2f}" if r["steady"] else "—"
            print(f"{engine:6s} {w:7d} {r['wall']:9.1f} {r['rate']:10.2f} {steady:>17s} {r['failed']:12d}", flush=True)


def _has_ray() -> bool:
    try:
        import ray  # noqa: F401
    except ImportError:
        return False
    return True


if __name__ == "__main__":
    main()
