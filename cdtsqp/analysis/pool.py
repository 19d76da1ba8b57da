"""Independent runs of one `cdtsqp reproduce` in worker processes (docs/design.md §7, reproduce).

Each job is a pure function of the scenarios built before the pool starts: run scenario ``s`` under
controller ``c`` (:func:`cdtsqp.run.runner.run`), or the bounded-IK check of a target
(:func:`cdtsqp.scenario.reach.check_reach`), and for a plotted run its main error along u_min. On Linux the workers fork from the caller after the
scenarios are built, so they start warm (modules imported, compiled kernels loaded) and need
nothing pickled but the job's index; a finished job sends back the RunLog (or the Reach), which
pickles. Results arrive as they finish, so the caller writes one experiment's report while the
workers run the next. ``workers=1`` runs everything in this process, in order (same numbers: the
same code on the same inputs).
"""

from __future__ import annotations

import multiprocessing as mp
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple

from cdtsqp.run.runlog import RunLog
from cdtsqp.scenario.scenario import Scenario


class Job(NamedTuple):
    kind: str  # "run" | "reach"
    scenario: Scenario
    controller: str = ""  # for "run"
    umin: bool = False  # "run": also the main error along u_min (cdtsqp.analysis.paper_figures)


class Done(NamedTuple):
    index: int  # into the job list
    log: RunLog | None  # "run": the run's log
    stopped: str | None  # "run": why it stopped early, or None
    reach: Any = None  # "reach": the Reach
    umin: Any = None  # "run" with ``umin``: its UminSeries


_JOBS: Sequence[Job] = ()  # the forked workers read their jobs here (set before the pool starts)


def _do(i: int, on_tick: Callable[[int], None] | None = None) -> Done:
    job = _JOBS[i]
    if job.kind == "reach":
        from cdtsqp.scenario.reach import check_reach

        return Done(i, None, None, check_reach(job.scenario))
    from cdtsqp.run.runner import run

    r = run(job.scenario, job.controller, on_tick=on_tick)
    if not (job.umin and r.log.ticks):
        return Done(i, r.log, r.stopped)
    from cdtsqp.analysis.paper_figures import umin_component

    return Done(i, r.log, r.stopped, umin=umin_component(job.scenario, r.log))


def run_jobs(jobs: Sequence[Job], workers: int = 2,
             on_start: Callable[[int], Callable[[int], None] | None] | None = None) -> Iterator[Done]:
    """Yield every job's result as it finishes (in job order when ``workers`` is 1).

    ``on_start(i)`` may return a per-tick callback; in worker processes it is called when the result
    arrives (the tick callback then gets the last tick only)."""
    global _JOBS
    _JOBS = list(jobs)
    try:
        if workers <= 1 or len(jobs) <= 1 or not sys.platform.startswith("linux"):
            for i in range(len(jobs)):
                yield _do(i, on_start(i) if on_start else None)
            return
        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("fork")) as pool:
            pending = {pool.submit(_do, i) for i in range(len(jobs))}  # all submitted: workers fork now
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in sorted(done, key=lambda f: f.result().index):
                    d = f.result()
                    tick = on_start(d.index) if on_start else None
                    if tick is not None and d.log is not None and d.log.ticks:
                        tick(d.log.ticks - 1)
                    yield d
    finally:
        _JOBS = ()


def _write_bundle(logs: list[RunLog], path: Path, title: str, model_path: Path | None) -> Path:
    from cdtsqp.recording.bundle import write_bundle

    return write_bundle(logs, path, title=title, model_path=model_path)


@contextmanager
def bundle_writer(background: bool = True) -> Iterator[Callable[..., Path]]:
    """``write(logs, path, title, model_path) -> path`` for the experiments' runs.rrd.

    In the background (one forked process, started here, before any run pool) the caller draws the
    next figures while the recording is encoded; leaving the block waits for every file and raises
    the first error. Not in the background: :func:`cdtsqp.recording.bundle.write_bundle` at once."""
    if not background or not sys.platform.startswith("linux"):
        yield _write_bundle
        return
    pending: list[Future] = []
    with ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("fork")) as pool:
        pool.submit(int).result()  # fork now, from a process without other pools' threads

        def write(logs: list[RunLog], path: Path, title: str, model_path: Path | None) -> Path:
            pending.append(pool.submit(_write_bundle, list(logs), Path(path), title, model_path))
            return Path(path)

        yield write
        for f in pending:
            f.result()
