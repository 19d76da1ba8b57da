"""``run_sweep``: N samples of a spec, each a full run under every chosen controller, on a local
process pool or on Ray, written to one folder (resumable) and summed up in a Parquet file and a
report (docs/design.md §7, "Sweeps").
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from cdtsqp.errors import InputError
from cdtsqp.recording.paths import safe_name
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.scenario.spec import load_sweep_file
from cdtsqp.scenario.sweep_spec import DEFAULT_SWEEP, SweepSpec
from cdtsqp.sweep.engines import ENGINES, execute
from cdtsqp.sweep.sampler import Sampler
from cdtsqp.sweep.store import SweepStore
from cdtsqp.sweep.worker import SweepJob

MAX_SAMPLES = 10_000_000
DEFAULT_TIMEOUT = 300.0  # [s] wall time per run


@dataclass
class SweepProgress:
    """Where a sweep stands (what a progress bar shows)."""

    total: int  # samples asked for
    done: int  # samples finished (resumed ones included)
    failed_runs: int  # runs (sample × controller) that did not complete, this session
    resumed: int  # samples found finished in the folder at the start
    started: float = field(default_factory=time.perf_counter)


@dataclass
class SweepResult:
    out: Path
    parquet: Path
    rows: int  # samples × controllers
    samples: int
    controllers: tuple[str, ...]
    resumed: int  # samples already finished in the folder (not run again)
    computed: int  # samples run by this call
    failed_runs: int  # of the computed ones
    seconds: float  # [s] wall time of this call
    report: dict[str, Path]


def default_out(spec_name: str, seed: int) -> Path:
    """``logs/sweep-<spec>-seed<S>``: the same command resumes the same folder."""
    return Path("logs") / f"sweep-{spec_name}-seed{seed}"


def prepare_job(spec: str | Path, *, seed: int = 0, controllers: list[str] | None = None,
                sweep: SweepSpec | str | Path | None = None, timeout: float = DEFAULT_TIMEOUT,
                record_dir: Path | None = None) -> SweepJob:
    """The sweep as data, every input checked (SpecError / InputError before any sample runs).

    ``sweep``: a SweepSpec, a sweep file, or None for the spec's ``sweep:`` block (or, without one,
    the default: the initial Θ within ±0.1 rad of the spec's)."""
    from cdtsqp.data import find_spec

    path = find_spec(str(spec))
    scenario = load_scenario(path)
    source = str(path)
    if sweep is None:
        sweep = scenario.spec.sweep or DEFAULT_SWEEP
    elif not isinstance(sweep, SweepSpec):
        source = str(sweep)
        sweep = load_sweep_file(sweep)
    Sampler(scenario, sweep, source)  # every name and range checked against the robot and the tasks
    names = controllers or list(scenario.spec.controllers)
    for n in names:
        if n not in scenario.spec.controllers:
            raise InputError("--controller", "", f"a controller of {path}: {', '.join(scenario.spec.controllers)}",
                             repr(n))
        safe_name(n, str(path), "controllers")
    if len(set(names)) != len(names):
        raise InputError("--controller", "", "each controller once", ", ".join(names))
    if not (timeout >= 0 and timeout < float("inf")):
        raise InputError("--timeout", "", "a wall time per run ≥ 0 s (0: none)", repr(timeout))
    base = scenario.spec.model_dump(mode="json", by_alias=True) | {"sweep": None}
    return SweepJob(spec=base, spec_path=str(path), sweep=sweep.model_dump(mode="json"), controllers=tuple(names),
                    seed=int(seed), timeout=float(timeout), record_dir=str(record_dir) if record_dir else None)


def run_sweep(spec: str | Path, samples: int, *, seed: int = 0, controllers: list[str] | None = None,
              out: str | Path | None = None, engine: str = "local", workers: int | None = None,
              address: str | None = None, record: bool = False, timeout: float = DEFAULT_TIMEOUT,
              sweep: SweepSpec | str | Path | None = None, force: bool = False, report: bool = True,
              progress: Callable[[SweepProgress], None] | None = None) -> SweepResult:
    """Run ``samples`` samples of ``spec`` (a file or a shipped spec's name) under ``controllers``
    (default: all of the spec's), each sample's parameters drawn from ``seed`` and its index.

    ``out`` (default :func:`default_out`) holds one file per finished sample, ``results.parquet``
    and the report; a folder of the same sweep is resumed (finished samples are not run again).
    ``engine``: "local" (``workers`` processes, default one per core) or "ray" (``address`` of a
    cluster, or a local instance with ``workers`` CPUs). ``record`` keeps each run's recording in
    ``out/runs``. ``timeout`` [s] bounds each run's wall time (0: none). ``progress`` is called
    with a :class:`SweepProgress` after every finished sample and at least every 0.5 s.
    """
    t0 = time.perf_counter()
    if isinstance(samples, bool) or not isinstance(samples, int) or not 0 < samples <= MAX_SAMPLES:
        raise InputError("--samples", "", f"a whole number of samples in [1, {MAX_SAMPLES}]", repr(samples))
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        raise InputError("--seed", "", "a whole number ≥ 0 (below 2**63)", repr(seed))
    if engine not in ENGINES:
        raise InputError("--engine", "", f"one of {', '.join(ENGINES)}", repr(engine))
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InputError("--workers", "", "a whole number of workers ≥ 1", repr(workers))
    job = prepare_job(spec, seed=seed, controllers=controllers, sweep=sweep, timeout=timeout)
    name = str(job.spec["name"])
    folder = Path(out) if out is not None else default_out(name, seed)
    if record:
        job = SweepJob(**{**job.__dict__, "record_dir": os.path.abspath(folder / "runs")})
    store = SweepStore(folder, job, force)
    done = store.done(samples)
    todo = [i for i in range(samples) if i not in done]
    state = SweepProgress(total=samples, done=len(done), failed_runs=0, resumed=len(done))
    tell = (lambda: progress(state)) if progress is not None else None
    if tell:
        tell()
    for result in execute(job, todo, engine, workers, address, idle=tell):
        store.save(result)
        state.done += 1
        state.failed_runs += sum(1 for r in result["rows"] if not r["ok"])
        if tell:
            tell()
    parquet = store.write_parquet(samples)
    files: dict[str, Path] = {}
    if report:
        from cdtsqp.sweep.report import sweep_report

        files = sweep_report(folder)
    return SweepResult(folder, parquet, samples * len(job.controllers), samples, job.controllers, len(done),
                       len(todo), state.failed_runs, time.perf_counter() - t0, files)
